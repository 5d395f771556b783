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

#include <algorithm>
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
  double line_tu(double t2, double ua, double ub) const {
    return segment(t2, ua, ub, t2 + ua * ua, t2 + ub * ub);
  }
  // The same with the squared distances of the two ends, ra2 = t² + ua², rb2 = t² + ub²
  // (the hot path of the contact stress: no square root or logarithm more than needed).
  double segment(double t2, double ua, double ub, double ra2, double rb2) const {
    if (t2 >= c2_) return 0.0;
    ra2 = std::max(ra2, t2);  // r² >= t² (rounding of the callers' differences)
    rb2 = std::max(rb2, t2);
    double lo = ua, hi = ub, rlo, rhi, h = -1.0;
    if (ra2 < c2_) {
      rlo = std::sqrt(ra2);
    } else {
      // End a outside: |ua| >= h; ua > 0 means the segment starts beyond the disc.
      if (ua > 0) return 0.0;
      h = std::sqrt(c2_ - t2);
      lo = -h;
      rlo = c_;
    }
    if (rb2 < c2_) {
      rhi = std::sqrt(rb2);
    } else {
      if (ub < 0) return 0.0;
      if (h < 0) h = std::sqrt(c2_ - t2);
      hi = h;
      rhi = c_;
    }
    if (!(hi > lo)) return 0.0;
    if (type_ == KernelType::Gaussian) return gaussian_segment(t2, lo, hi);
    return norm_ * lucy_difference(t2, lo, hi, rlo, rhi);
  }

  // One line split at um: the integrals over [ua, um] and [um, ub] (not divided by length),
  // sharing t² and the middle end (the two sides of a contact between constituents).
  void split(double t2, double ua, double um, double ub, double ra2, double rm2, double rb2, double& i1,
             double& i2) const {
    i1 = i2 = 0.0;
    if (t2 >= c2_) return;
    double h = -1.0;
    // An end outside the cut-off moves to the chord's end on its side (|u| >= h there).
    auto clamp = [&](double u, double r2, double& uc, double& rc) {
      r2 = std::max(r2, t2);  // r² >= t² (rounding of the callers' differences)
      if (r2 < c2_) {
        uc = u;
        rc = std::sqrt(r2);
      } else {
        if (h < 0) h = std::sqrt(c2_ - t2);
        uc = u > 0 ? h : -h;
        rc = c_;
      }
    };
    double a, ra, m, rm, b, rb;
    clamp(ua, ra2, a, ra);
    clamp(um, rm2, m, rm);
    clamp(ub, rb2, b, rb);
    if (type_ == KernelType::Gaussian) {
      if (m > a) i1 = gaussian_segment(t2, a, m);
      if (b > m) i2 = gaussian_segment(t2, m, b);
      return;
    }
    if (m > a) i1 = norm_ * lucy_difference(t2, a, m, ra, rm);
    if (b > m) i2 = norm_ * lucy_difference(t2, m, b, rm, rb);
  }

  static KernelType parse_type(const std::string& name);  // "lucy" | "gaussian"
  static const char* type_name(KernelType t);

 private:
  double gaussian_r2(double r2) const;
  double gaussian_segment(double t2, double lo, double hi) const;
  // F(hi) − F(lo) for the Lucy antiderivative F at distance t² (inside the cut-off); the
  // asinh terms combine to one logarithm, asinh(hi/t) − asinh(lo/t) = ln(P(hi)/P(lo)) with
  // P(u) = u + r(u), written t²/(r(u) − u) for u < 0 to avoid cancellation.
  double lucy_difference(double t2, double lo, double hi, double rlo, double rhi) const {
    const double t4 = t2 * t2;
    auto poly = [&](double u, double r) {
      const double u2 = u * u, u3 = u2 * u;
      return u - 6.0 * inv_c2_ * (t2 * u + u3 * (1.0 / 3.0)) + inv_c3_ * u * (2.0 * u2 + 5.0 * t2) * r -
             3.0 * inv_c4_ * (t4 * u + (2.0 / 3.0) * t2 * u3 + u2 * u3 * 0.2);
    };
    double d = poly(hi, rhi) - poly(lo, rlo);
    if (t2 > 1e-200 * c2_ * c2_) {
      const double phi = hi >= 0 ? hi + rhi : t2 / (rhi - hi);
      const double plo = lo >= 0 ? lo + rlo : t2 / (rlo - lo);
      d += 3.0 * inv_c3_ * t4 * std::log(phi / plo);
    }
    return d;
  }
  KernelType type_;
  double c_, c2_, inv_c2_, inv_c3_, inv_c4_;
  int dim_;
  double norm_;
  double s_ = 0, inv_2s2_ = 0;  // Gaussian
};

}  // namespace tumbler::cg
