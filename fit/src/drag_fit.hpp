// The drag-coefficient fit: c in c φ^ν (u_n^ν − u_n) = Φ_k^ν + Φ_g^ν (design.md §7; the model and
// its signs: docs/theory.md; the method and its choices: docs/fit.md).
//
// Per flowing-layer grid point p and constituent ν the residual is linear in c,
//   r_pν(c) = c x_pν − y_pν,  x = φ^ν (u_n^ν − u_n),  y = Φ_k^ν + Φ_g^ν.
// - Positivity: c = exp(θ) and Ceres solves for θ (a log-parametrisation, so c > 0 without an
//   active bound that would invalidate the covariance). The unconstrained least-squares slope is
//   kept too (`c_ols`); if it is ≤ 0 the data contradict the model's sign and the fit says so.
// - Scale: residuals are divided by a robust noise scale s = 1.4826 · MAD (re-estimated once from
//   the robust fit's residuals), so the loss scale is in units of s (Huber 1.345: 95 % efficiency
//   for Gaussian noise) and the Ceres covariance (JᵀJ)⁻¹, which assumes unit-variance residuals,
//   is in the right units.
// - Correlation between constituents: Σ_ν φ^ν(u_n^ν − u_n) = 0 and Σ_ν Φ^ν = 0, so in a binary
//   mixture the two residuals of a grid point are (nearly) exact negatives and carry one
//   constituent's information, not two. Ceres' covariance treats all residuals as independent;
//   sigma_c_covariance multiplies its variance by the design factor
//   D = Σ_p Σ_νμ x_pν x_pμ ρ_νμ / Σ_p Σ_ν x_pν² (ρ_νμ: the measured correlation of the residuals of
//   ν and μ at the same point, ρ_νν = 1), the exact variance of a linear least-squares slope with
//   such residuals. Neighbouring grid points (within a kernel width) are correlated as well, which
//   only the bootstrap over time blocks captures.
#pragma once

#include "fields.hpp"

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace tumbler::fit {

enum class Loss { Huber, Cauchy, SoftL1, None };
Loss parse_loss(const std::string& name);  // throws std::invalid_argument naming the allowed values
std::string loss_name(Loss l);

struct FitOptions {
  Loss loss = Loss::Huber;
  double loss_scale = 1.345;  // in units of the robust residual scale s
  bool covariance = true;
};

// One residual: point p, constituent index ν, x = φ^ν(u_n^ν − u_n), y = Φ_k^ν + Φ_g^ν.
struct Sample {
  std::size_t point;
  int constituent;
  double x, y;
};

// Samples of the flowing layer from one field set; a constituent absent at a point (φ^ν = 0)
// gives no sample there; non-finite samples are skipped and counted in `skipped`.
std::vector<Sample> make_samples(const FieldSet& set, const std::vector<int>& flowing, std::size_t* skipped = nullptr);

struct FitResult {
  double c = 0.0;
  double c_ols = 0.0;                  // unconstrained least-squares slope Σxy/Σx²
  double sigma_c_covariance = 0.0;     // Ceres covariance × design factor (see top)
  double sigma_c_independent = 0.0;    // Ceres covariance alone (residuals taken as independent)
  double design_factor = 1.0;          // D above
  std::vector<std::vector<double>> constituent_correlation;  // ρ_νμ
  double residual_scale = 0.0;         // s
  double r2 = 0.0;                     // 1 − Σ(y − c x)² / Σ(y − ȳ)²
  std::size_t n_samples = 0;
  int iterations = 0;
  bool converged = false;
  bool at_bound = false;               // the data favour c <= 0: the estimate over c > 0 is c -> 0
  std::string termination;             // Ceres' termination message
  std::vector<std::string> warnings;
};

// Fits c to the samples (n_constituents: for the correlation matrix). Throws std::runtime_error
// when there are no samples or x is zero everywhere.
FitResult fit_drag(const std::vector<Sample>& samples, int n_constituents, const FitOptions& opt);

struct BootstrapResult {
  bool done = false;
  std::string note;          // why not, when not done
  int replicates = 0, failed = 0, blocks = 0;
  int at_zero = 0;           // replicates whose data favour c <= 0 (counted as c = 0)
  std::uint64_t seed = 0;
  double sigma_c = 0.0;      // standard deviation of the replicate c's
  double mean_c = 0.0, p16 = 0.0, p84 = 0.0;
};

// Resamples the time blocks with replacement (blocks@count draws, uniform, std::mt19937_64 seeded
// with `seed`), averages each field over the drawn blocks and refits; needs ≥ 2 blocks. A
// replicate whose data favour c <= 0 enters as c = 0, the constrained estimate (`at_zero`).
BootstrapResult bootstrap_blocks(const FieldsData& d, int replicates, std::uint64_t seed, const FitOptions& opt,
                                 bool progress);

// max over flowing points of |Σ_ν ρ^ν (u^ν − u)| / (ρ|u|), and where.
struct MomentumCheck {
  double max_relative = 0.0;
  std::size_t at_point = 0;
  std::size_t points = 0;
};
MomentumCheck momentum_check(const FieldsData& d);

}  // namespace tumbler::fit
