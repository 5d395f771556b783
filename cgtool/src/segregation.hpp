// Segregation index S (design.md §6, after Arntz et al. 2008, 2014; docs/theory.md §6).
//
//   M̃ = Σ_ν ∫ ρ φ^ν ln φ^ν dr,   M = M̃ / M̃_mixed,   M̃_mixed = Σ_ν Φ̄^ν ln Φ̄^ν ∫ ρ dr,
// with Φ̄^ν = ∫ρ^ν / ∫ρ the overall fraction: M = 1 when mixed, 0 when fully segregated.
// The direction: the mean distance of the reference constituent ("spheres", else the first)
// from the centre of circulation, d̄_s = ∫ρ^s |r − r_c| / ∫ρ^s, against that of the bulk, d̄.
// Spheres in the core (d̄_s < d̄): S = M − 1 ≤ 0; at the periphery: S = 1 − M ≥ 0.
// Centre of circulation r_c: in a rotating scene the bed point (ρ ≥ half the bed density) of
// least speed |u| (the eye of the circulation); in a scene without rotation (or without
// velocities) the bed's centre of mass.
#pragma once

#include "grid.hpp"

#include <string>
#include <vector>

namespace tumbler::cg {

struct SegregationResult {
  double S = 0, M = 0;
  double centre[3] = {0, 0, 0};
  double d_ref = 0, d_bulk = 0;
};

// rho: [nc][G] partial densities; u: [G × 3] barycentric velocity (may be empty);
// reference: index of the constituent whose direction defines the sign.
SegregationResult segregation_index(const Grid& g, const std::vector<std::vector<double>>& rho,
                                    const std::vector<double>& u, int reference, bool rotating);

// Mean and standard error of the mean (NaN with fewer than 2 values).
void mean_sem(const std::vector<double>& v, double& mean, double& sem);

}  // namespace tumbler::cg
