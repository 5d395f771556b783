// The sphere-sphere pass, in a unit of its own (pair_pass.hpp).
#include "pair_pass.hpp"
#include "pair_pass_impl.hpp"

namespace tumbler::detail {

ForceCounters sphere_sphere_pass(const Model& model, State& state, const Predicted& pred,
                                 const std::vector<int>* indices, PairForces& out) {
  return pair_pass<PairType::SphereSphere>(model, state, pred, indices, out);
}

}  // namespace tumbler::detail
