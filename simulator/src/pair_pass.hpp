// The three pair passes behind compute_pair_forces (forces.hpp), one per pair type.
//
// The sphere pass is compiled in a unit of its own (pair_pass_spheres.cpp), apart from the
// spheroid passes (pair_pass_spheroids.cpp): g++ 12 inlines contact_force and project_spring into
// it only while its unit stays small (--param inline-unit-growth), and without them the AR 1 step
// took 6 % longer. The passes themselves are one template (pair_pass_impl.hpp).
#pragma once

#include "forces.hpp"

#include <vector>

namespace tumbler::detail {

ForceCounters sphere_sphere_pass(const Model& model, State& state, const Predicted& pred,
                                 const std::vector<int>* indices, PairForces& out);
ForceCounters sphere_spheroid_pass(const Model& model, State& state, const Predicted& pred,
                                   const std::vector<int>* indices, PairForces& out);
ForceCounters spheroid_spheroid_pass(const Model& model, State& state, const Predicted& pred,
                                     const std::vector<int>* indices, PairForces& out);

}  // namespace tumbler::detail
