// Kernels and closed-form line integrals (kernel.hpp).
#include "kernel.hpp"

#include "errors.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace tumbler::cg {

Kernel::Kernel(KernelType type, double cutoff, int dim)
    : type_(type), c_(cutoff), c2_(cutoff * cutoff), inv_c2_(1.0 / (cutoff * cutoff)),
      inv_c3_(1.0 / (cutoff * cutoff * cutoff)), inv_c4_(inv_c2_ * inv_c2_), dim_(dim) {
  if (!(cutoff > 0) || !std::isfinite(cutoff)) throw InputError("kernel.width must be a finite number > 0");
  if (dim != 2 && dim != 3) throw InputError("kernel dimension must be 2 or 3");
  const double pi = std::numbers::pi;
  if (type == KernelType::Lucy) {
    norm_ = dim == 2 ? 5.0 / (pi * c2_) : 105.0 / (16.0 * pi * c2_ * c_);
  } else {
    s_ = cutoff / 3.0;
    inv_2s2_ = 1.0 / (2.0 * s_ * s_);
    const double e = std::exp(-c2_ * inv_2s2_);
    if (dim == 2) {
      norm_ = 1.0 / (2.0 * pi * s_ * s_ * (1.0 - e));
    } else {
      const double radial = s_ * s_ * s_ * (std::sqrt(pi / 2.0) * std::erf(c_ / (std::sqrt(2.0) * s_)) - (c_ / s_) * e);
      norm_ = 1.0 / (4.0 * pi * radial);
    }
  }
}

KernelType Kernel::parse_type(const std::string& name) {
  if (name == "lucy") return KernelType::Lucy;
  if (name == "gaussian") return KernelType::Gaussian;
  throw InputError("kernel.type = \"" + name + "\": allowed \"lucy\" or \"gaussian\"");
}

const char* Kernel::type_name(KernelType t) { return t == KernelType::Lucy ? "lucy" : "gaussian"; }

double Kernel::gaussian_r2(double r2) const { return norm_ * std::exp(-r2 * inv_2s2_); }

double Kernel::gaussian_segment(double t2, double lo, double hi) const {
  const double k = 1.0 / (std::sqrt(2.0) * s_);
  return norm_ * std::exp(-t2 * inv_2s2_) * s_ * std::sqrt(std::numbers::pi / 2.0) *
         (std::erf(hi * k) - std::erf(lo * k));
}

double Kernel::line(const double* v, const double* w) const {
  double ww = 0, vw = 0, vv = 0;
  for (int a = 0; a < dim_; ++a) {
    ww += w[a] * w[a];
    vw += v[a] * w[a];
    vv += v[a] * v[a];
  }
  const double len = std::sqrt(ww);
  if (len < 1e-3 * c_) {
    // 6-point Gauss–Legendre on [0, 1] (exact for degree 11; the segment is tiny).
    static constexpr double x[6] = {0.033765242898423987, 0.16939530676686776, 0.38069040695840156,
                                    0.61930959304159844, 0.83060469323313224, 0.96623475710157601};
    static constexpr double wt[6] = {0.085662246189585173, 0.18038078652406930, 0.23395696728634552,
                                     0.23395696728634552, 0.18038078652406930, 0.085662246189585173};
    double sum = 0;
    for (int k = 0; k < 6; ++k) {
      double r2 = 0;
      for (int a = 0; a < dim_; ++a) {
        const double d = v[a] - x[k] * w[a];
        r2 += d * d;
      }
      sum += wt[k] * value_r2(r2);
    }
    return sum;
  }
  const double u0 = vw / len;  // foot of the perpendicular from g, measured from a
  const double t2 = std::max(0.0, vv - u0 * u0);
  return segment(t2, -u0, len - u0, vv, vv - 2.0 * vw + ww) / len;
}

}  // namespace tumbler::cg
