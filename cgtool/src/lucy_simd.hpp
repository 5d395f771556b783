// Branch-free Lucy line integrals over a chunk of grid points, written so that the compiler
// vectorises the loop (`#pragma omp simd`; sqrt needs -fno-math-errno, set for tumbler_cg). The
// same formula as Kernel::segment / Kernel::split (docs/theory.md §2): ends outside the cut-off
// move to the chord's end on their side, and the asinh terms are one logarithm, here a
// vectorisable log accurate to ~1 ulp (exponent from the bits, 2 atanh series on [√½, √2)).
// Used for the contact stress, where ~80 000 such integrals are taken per frame of the drum.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>

namespace tumbler::cg::simd {

#pragma omp declare simd notinbranch
inline double log_pos(double x) {  // x > 0, finite and normal (other lanes are discarded)
  std::uint64_t bits;
  std::memcpy(&bits, &x, 8);
  const std::uint64_t ebits = (bits >> 52) | 0x4330000000000000ULL;
  double e;
  std::memcpy(&e, &ebits, 8);
  e -= 4503599627370496.0 + 1023.0;  // the unbiased exponent, exactly
  const std::uint64_t mbits = (bits & 0x000FFFFFFFFFFFFFULL) | 0x3FF0000000000000ULL;
  double m;
  std::memcpy(&m, &mbits, 8);  // m in [1, 2)
  const double mh = 0.5 * m, e1 = e + 1.0;
  e = m > 1.4142135623730951 ? e1 : e;
  m = m > 1.4142135623730951 ? mh : m;
  const double s = (m - 1.0) / (m + 1.0), s2 = s * s;  // |s| <= 0.1716
  double p = 1.0 / 23.0;
  p = p * s2 + 1.0 / 21.0;
  p = p * s2 + 1.0 / 19.0;
  p = p * s2 + 1.0 / 17.0;
  p = p * s2 + 1.0 / 15.0;
  p = p * s2 + 1.0 / 13.0;
  p = p * s2 + 1.0 / 11.0;
  p = p * s2 + 1.0 / 9.0;
  p = p * s2 + 1.0 / 7.0;
  p = p * s2 + 1.0 / 5.0;
  p = p * s2 + 1.0 / 3.0;
  const double ln2_hi = 6.93147180369123816490e-01, ln2_lo = 1.90821492927058770002e-10;
  return e * ln2_hi + (e * ln2_lo + 2.0 * s * (1.0 + s2 * p));
}

#pragma omp declare simd notinbranch
inline double lucy_poly(double u, double r, double t2, double ic2, double ic3, double ic4) {
  const double u2 = u * u, u3 = u2 * u, t4 = t2 * t2;
  return u - 6.0 * ic2 * (t2 * u + u3 * (1.0 / 3.0)) + ic3 * u * (2.0 * u2 + 5.0 * t2) * r -
         3.0 * ic4 * (t4 * u + (2.0 / 3.0) * t2 * u3 + u2 * u3 * 0.2);
}

// ∫ψ du over [ua, ub] ∩ cut-off at distance t² (ra2, rb2: squared distances of the ends), not
// divided by the length; 0 outside. Scalar version of one lane, inlined into simd loops.
#pragma omp declare simd notinbranch
inline double lucy_interval(double t2, double ua, double ub, double ra2, double rb2, double c, double c2, double ic2,
                            double ic3, double ic4) {
  // Every value is computed in every lane and then selected (no conditional arithmetic), so the
  // loop has no control flow; lanes whose values are discarded may hold inf or NaN.
  const double hh = c2 - t2 > 0.0 ? c2 - t2 : 0.0;
  const double h = std::sqrt(hh);
  ra2 = ra2 > t2 ? ra2 : t2;
  rb2 = rb2 > t2 ? rb2 : t2;
  const double sa = std::sqrt(ra2), sb = std::sqrt(rb2);
  // (No named bool masks: GCC 12 vectorises plain double selects only.)
  const double ha = ua > 0.0 ? h : -h, hb = ub > 0.0 ? h : -h;
  const double lo = ra2 < c2 ? ua : ha, rlo = ra2 < c2 ? sa : c;
  const double hi = rb2 < c2 ? ub : hb, rhi = rb2 < c2 ? sb : c;
  double d = lucy_poly(hi, rhi, t2, ic2, ic3, ic4) - lucy_poly(lo, rlo, t2, ic2, ic3, ic4);
  const double qhi = t2 / (rhi - hi), qlo = t2 / (rlo - lo);
  const double phi = hi >= 0.0 ? hi + rhi : qhi;
  const double plo = lo >= 0.0 ? lo + rlo : qlo;
  const double q = phi / plo;
  const double ratio = t2 > 1e-200 * c2 * c2 ? q : 1.0;  // t ≈ 0: the t⁴ log term vanishes
  d += 3.0 * ic3 * t2 * t2 * log_pos(ratio);
  const double inside = hi > lo ? d : 0.0;
  return t2 < c2 ? inside : 0.0;
}

}  // namespace tumbler::cg::simd
