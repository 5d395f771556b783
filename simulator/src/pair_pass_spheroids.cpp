// The passes of pairs with a spheroid (pair_pass.hpp).
#include "pair_pass.hpp"
#include "pair_pass_impl.hpp"

namespace tumbler::detail {

ForceCounters sphere_spheroid_pass(const Model& model, State& state, const Predicted& pred,
                                   const std::vector<int>* indices, PairForces& out) {
  return pair_pass<PairType::SphereSpheroid>(model, state, pred, indices, out);
}

ForceCounters spheroid_spheroid_pass(const Model& model, State& state, const Predicted& pred,
                                     const std::vector<int>* indices, PairForces& out) {
  return pair_pass<PairType::SpheroidSpheroid>(model, state, pred, indices, out);
}

}  // namespace tumbler::detail
