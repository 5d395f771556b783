// The fit's outputs: fit.json (numbers) and residuals.h5 (the residual map), docs/fit.md.
#pragma once

#include "drag_fit.hpp"
#include "fields.hpp"

#include <string>

namespace tumbler::fit {

struct FitRun {
  const FieldsData* fields = nullptr;
  FitOptions options;
  FitResult fit;
  BootstrapResult bootstrap;
  MomentumCheck momentum;
  std::size_t skipped_absent = 0;  // (point, constituent) pairs in the layer with φ^ν = 0
  std::size_t layer_points = 0;    // flowing-layer grid points
};

// Tolerance of the momentum check: Σ_ν ρ^ν u^ν = ρ u holds to rounding when cgtool builds the
// bulk fields as the sum of the constituents' (docs/fit.md).
inline constexpr double kMomentumTolerance = 1e-6;

void write_fit_json(const std::string& path, const FitRun& run);
void write_residuals(const std::string& path, const FitRun& run);

}  // namespace tumbler::fit
