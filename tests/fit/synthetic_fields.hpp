// Synthetic fields files with the documented layout (docs/fields-format.md) and a known drag
// coefficient, for the fit's tests.
//
// The fields satisfy the balances the model rests on exactly: φ^e = 1 − φ^s, the percolation
// velocities obey Σ_ν φ^ν (u_n^ν − u_n) = 0 (so Σ_ν ρ^ν(u^ν − u) = 0 with u^ν = u + w^ν n), and
// Φ^e = −Φ^s. The measured side is Φ_k^s + Φ_g^s = c φ^s w^s + ε with Gaussian ε of standard
// deviation `noise` per time block; the window's fields are the mean of the blocks' (so the
// window's noise is noise/√blocks; with blocks = 0 the window itself gets `noise`).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tumbler::fit::testing {

enum class Defect {
  None,
  NoFlowingLayer,   // bulk/flowing 0 everywhere
  NaNInLayer,       // /fields/spheres/Phi_g NaN at one flowing point
  FormatMajor2,     // /@format_version [2, 0]
  MissingDataset,   // no /fields/spheroids/Phi_k
  BrokenMomentum,   // spheres' x velocity + `momentum_delta` at `broken_point`
  EmptyInBlock0,    // block 0: the first flowing point empty (every field of both constituents NaN)
  NaNInBlock0,      // block 0: /blocks/0/fields/spheres/Phi_g NaN at the first flowing point
};

struct SyntheticSpec {
  int nx = 40, nz = 40;
  double half_width = 15.0;        // grid over [−w, w]²
  double c = 2.0;                  // the true drag coefficient
  double noise = 1e-3;             // σ of ε per block (per window when blocks = 0)
  bool independent_noise = false;  // ε^e independent of ε^s (breaks Φ^e = −Φ^s, tests the design factor)
  int blocks = 0;
  double outlier_fraction = 0.0;   // fraction of points whose ε gets ±`outlier_size` (sign of x^s) added
  double outlier_size = 0.0;
  std::uint64_t seed = 1;
  int format_minor = 0;
  Defect defect = Defect::None;
  double momentum_delta = 0.0;
  std::size_t broken_point = 0;    // grid index (must be in the layer)
};

// What was written, for the tests' expectations.
struct SyntheticTruth {
  std::vector<int> flowing;        // per grid point
  std::vector<double> x_s;         // φ^s w^s per grid point (0 outside the layer)
  std::vector<double> phi_s, speed;  // φ^s and |u| per grid point
  double sum_x2 = 0.0;             // Σ over layer points of (x^s)²
  std::size_t layer_points = 0;
  std::size_t first_layer_point = 0;
};

SyntheticTruth write_synthetic_fields(const std::string& path, const SyntheticSpec& spec);

}  // namespace tumbler::fit::testing
