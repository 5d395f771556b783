// Coarse-graining kernels and their line integrals (design.md §5, docs/theory.md §1–2).
//
// - Lucy polynomial ψ(r) = N (1 + 3q)(1 − q)³ = N (1 − 6q² + 8q³ − 3q⁴), q = r/c < 1, with the
//   cut-off c = kernel.width (MercuryCG's setWidth convention). Normalised in the resolved
//   dimensions: N = 5/(π c²) in 2D (the x–z depth average), 105/(16 π c³) in 3D.
// - Gaussian ψ(r) = N exp(−r²/(2s²)), s = c/3, truncated at r = c and normalised over the disc or
//   ball of radius c, so that it integrates to 1 exactly like the Lucy kernel.
// - line(): ψ_line = ∫₀¹ ψ(g − a − s (b − a)) ds, the kernel integrated along a segment (the
//   branch vector of a contact), in closed form. With t the distance of g from the segment's
//   line and u the coordinate along it, r² = t² + u², and the integral runs over the part of
//   [u_a, u_b] inside the cut-off |u| < sqrt(c² − t²):
//     Lucy:     ∫ψ du = N [u − 6(t²u + u³/3)/c² + 8 I₃(u)/c³ − 3(t⁴u + 2t²u³/3 + u⁵/5)/c⁴],
//               I₃(u) = ∫(t² + u²)^{3/2} du = u (2u² + 5t²) r/8 + (3t⁴/8) asinh(u/t);
//     Gaussian: ∫ψ du = N e^{−t²/2s²} s sqrt(π/2) erf(u/(sqrt(2) s)).
//   Divided by the segment length. Segments shorter than 1e-3 c (where the difference of the
//   antiderivative loses digits) use 6-point Gauss–Legendre quadrature instead.
#pragma once

#include <cmath>
#include <string>

namespace tumbler::cg {

enum class KernelType { Lucy, Gaussian };

class Kernel {
 public:
  // `dim`: resolved dimensions, 2 (x–z) or 3.
  Kernel(KernelType type, double cutoff, int dim);

  KernelType type() const { return type_; }
  double cutoff() const { return c_; }
  double cutoff2() const { return c2_; }
  int dim() const { return dim_; }
  double norm() const { return norm_; }  // ψ(0) for Lucy

  // ψ at squared distance r2 (0 beyond the cut-off).
  double value_r2(double r2) const {
    if (r2 >= c2_) return 0.0;
    if (type_ == KernelType::Lucy) {
      const double q2 = r2 * inv_c2_, q = std::sqrt(q2);
      return norm_ * (1.0 + q2 * (-6.0 + q * (8.0 - 3.0 * q)));
    }
    return gaussian_r2(r2);
  }

  // ∫₀¹ ψ(g − a − s w) ds, in `dim` dimensions; `v` = g − a, `w` = b − a (arrays of dim values).
  double line(const double* v, const double* w) const;

  // The integral over u in [ua, ub] at distance t² from the line (no division by length).
  double line_tu(double t2, double ua, double ub) const;

  static KernelType parse_type(const std::string& name);  // "lucy" | "gaussian"
  static const char* type_name(KernelType t);

 private:
  double gaussian_r2(double r2) const;
  double antiderivative(double t2, double u, double r) const;  // Lucy, inside the cut-off
  KernelType type_;
  double c_, c2_, inv_c2_, inv_c3_, inv_c4_;
  int dim_;
  double norm_;
  double s_ = 0, inv_2s2_ = 0;  // Gaussian
};

}  // namespace tumbler::cg
