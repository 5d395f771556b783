// Kernels: normalisation and the closed-form line integral against high-order quadrature.
#include "kernel.hpp"
#include "lucy_simd.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <vector>

namespace {

using tumbler::cg::Kernel;
using tumbler::cg::KernelType;

// Gauss–Legendre nodes/weights on [-1, 1] (Newton on the Legendre polynomial, long double).
void gauss_legendre(int n, std::vector<long double>& x, std::vector<long double>& w) {
  x.resize(n);
  w.resize(n);
  for (int i = 0; i < n; ++i) {
    long double z = std::cos(std::numbers::pi_v<long double> * (i + 0.75L) / (n + 0.5L)), dp = 0;
    for (int it = 0; it < 100; ++it) {
      long double p0 = 1, p1 = z;
      for (int k = 2; k <= n; ++k) {
        long double p2 = ((2 * k - 1) * z * p1 - (k - 1) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      dp = n * (z * p1 - p0) / (z * z - 1);
      long double dz = p1 / dp;
      z -= dz;
      if (std::fabs(dz) < 1e-19L) break;
    }
    x[i] = z;
    w[i] = 2 / ((1 - z * z) * dp * dp);
  }
}

// ∫₀¹ ψ(|v − s w|) ds by composite 40-point Gauss–Legendre with breakpoints where the kernel is
// not smooth along the segment (the cut-off crossings and the foot of the perpendicular).
double quadrature(const Kernel& k, const std::vector<double>& v, const std::vector<double>& w) {
  const int dim = static_cast<int>(v.size());
  long double ww = 0, vw = 0, vv = 0;
  for (int a = 0; a < dim; ++a) {
    ww += (long double)w[a] * w[a];
    vw += (long double)v[a] * w[a];
    vv += (long double)v[a] * v[a];
  }
  std::vector<long double> br = {0, 1};
  const long double s0 = vw / ww, t2 = vv - vw * vw / ww, c2 = k.cutoff2();
  if (s0 > 0 && s0 < 1) br.push_back(s0);
  if (t2 < c2) {
    const long double h = std::sqrt((c2 - t2) / ww);
    for (long double s : {s0 - h, s0 + h})
      if (s > 0 && s < 1) br.push_back(s);
  }
  std::sort(br.begin(), br.end());
  std::vector<long double> x, wt;
  gauss_legendre(40, x, wt);
  long double sum = 0;
  for (std::size_t b = 0; b + 1 < br.size(); ++b) {
    const int sub = 8;
    for (int q = 0; q < sub; ++q) {
      const long double a = br[b] + (br[b + 1] - br[b]) * q / sub, e = br[b] + (br[b + 1] - br[b]) * (q + 1) / sub;
      for (int i = 0; i < 40; ++i) {
        const long double s = 0.5L * (a + e) + 0.5L * (e - a) * x[i];
        long double r2 = 0;
        for (int d = 0; d < dim; ++d) {
          const long double dd = v[d] - s * w[d];
          r2 += dd * dd;
        }
        long double psi = 0;
        if (r2 < c2) {
          const long double q2 = r2 / c2, qq = std::sqrt(q2);
          psi = k.type() == KernelType::Lucy ? k.norm() * (1 + 3 * qq) * std::pow(1 - qq, 3)
                                             : k.norm() * std::exp(-r2 / (2 * (k.cutoff() / 3.0L) * (k.cutoff() / 3.0L)));
        }
        sum += 0.5L * (e - a) * wt[i] * psi;
      }
    }
  }
  return static_cast<double>(sum);
}

// ∫ψ over the plane / space by radial Gauss quadrature (ψ is radial).
double radial_integral(const Kernel& k) {
  std::vector<long double> x, w;
  gauss_legendre(60, x, w);
  long double s = 0;
  const long double c = k.cutoff();
  for (int i = 0; i < 60; ++i) {
    const long double r = 0.5L * c * (x[i] + 1);
    const long double shell = k.dim() == 2 ? 2 * std::numbers::pi_v<long double> * r : 4 * std::numbers::pi_v<long double> * r * r;
    s += 0.5L * c * w[i] * shell * k.value_r2(static_cast<double>(r * r));
  }
  return static_cast<double>(s);
}

TEST(Kernel, LucyAndGaussianIntegrateToOne) {
  for (auto type : {KernelType::Lucy, KernelType::Gaussian})
    for (int dim : {2, 3})
      for (double c : {0.5, 1.0, 2.5}) {
        Kernel k(type, c, dim);
        EXPECT_NEAR(radial_integral(k), 1.0, 1e-13) << Kernel::type_name(type) << " dim " << dim << " c " << c;
      }
}

TEST(Kernel, LucyValueIsThePolynomial) {
  Kernel k(KernelType::Lucy, 1.0, 2);
  EXPECT_DOUBLE_EQ(k.value_r2(0.0), 5.0 / std::numbers::pi);
  const double q = 0.3;
  EXPECT_NEAR(k.value_r2(q * q), 5.0 / std::numbers::pi * (1 + 3 * q) * std::pow(1 - q, 3), 1e-15);
  EXPECT_EQ(k.value_r2(1.0), 0.0);
  EXPECT_EQ(k.value_r2(1.5), 0.0);
}

struct Case {
  const char* what;
  std::vector<double> v, w;  // v = g − a (grid point relative to the segment start), w = segment
};

// Segments inside, crossing and outside the cut-off, long and short, 2D and 3D.
std::vector<Case> cases(int dim) {
  if (dim == 2)
    return {{"inside", {0.1, 0.05}, {0.3, -0.2}},
            {"inside, through the point", {0.1, 0.1}, {0.3, 0.3}},
            {"crossing once", {0.6, 0.1}, {-0.7, 0.4}},
            {"crossing twice", {0.2, 0.9}, {2.0, 0.1}},
            {"crossing, grazing", {0.0, 0.97}, {1.5, 0.0}},
            {"outside", {1.3, 0.2}, {0.2, 0.1}},
            {"outside, line passes inside", {2.0, 0.0}, {0.3, 0.0}},
            {"long", {-1.5, 0.3}, {4.0, -0.1}},
            {"short", {0.4, -0.3}, {2e-3, 1e-3}}};
  return {{"inside", {0.1, 0.05, -0.2}, {0.3, -0.2, 0.1}},
          {"crossing once", {0.6, 0.1, 0.2}, {-0.7, 0.4, 0.3}},
          {"crossing twice", {0.2, 0.5, 0.6}, {2.0, 0.1, -0.2}},
          {"outside", {1.3, 0.2, 0.4}, {0.2, 0.1, 0.0}},
          {"through the point", {0.2, -0.1, 0.3}, {0.4, -0.2, 0.6}},
          {"long", {-1.5, 0.3, 0.1}, {4.0, -0.1, 0.2}}};
}

TEST(Kernel, ClosedFormLineIntegralMatchesQuadrature) {
  for (auto type : {KernelType::Lucy, KernelType::Gaussian})
    for (int dim : {2, 3})
      for (double c : {1.0, 0.7}) {
        Kernel k(type, c, dim);
        for (const Case& cs : cases(dim)) {
          const double closed = k.line(cs.v.data(), cs.w.data());
          const double ref = quadrature(k, cs.v, cs.w);
          EXPECT_NEAR(closed, ref, 1e-12 * k.norm())
              << Kernel::type_name(type) << " dim " << dim << " c " << c << ": " << cs.what;
          if (std::string(cs.what).rfind("outside", 0) == 0 && c == 1.0) {
            EXPECT_EQ(closed, 0.0) << cs.what;
          }
          if (c == 1.0 && (std::string(cs.what) == "inside" || std::string(cs.what).find("crossing") == 0)) {
            EXPECT_GT(closed, 0.0) << cs.what;
          }
        }
      }
}

TEST(Kernel, SplitLineIsTheTwoPartsSeparately) {
  // The two sides of a contact between constituents are the two parts of one segment.
  for (auto type : {KernelType::Lucy, KernelType::Gaussian})
    for (int dim : {2, 3}) {
      Kernel k(type, 1.0, dim);
      for (const Case& cs : cases(dim)) {
        for (double alpha : {0.3, 0.5, 0.9}) {
          double len2 = 0, vw = 0, vv = 0;
          for (int a = 0; a < dim; ++a) {
            len2 += cs.w[a] * cs.w[a];
            vw += cs.v[a] * cs.w[a];
            vv += cs.v[a] * cs.v[a];
          }
          const double len = std::sqrt(len2), u0 = vw / len, t2 = std::max(0.0, vv - u0 * u0), lm = alpha * len;
          if (lm < 1e-3 || len - lm < 1e-3) continue;
          double i1, i2;
          k.split(t2, -u0, lm - u0, len - u0, vv, vv - 2 * u0 * lm + lm * lm, vv - 2 * u0 * len + len * len, i1, i2);
          std::vector<double> w1(dim), v2(dim), w2(dim);
          for (int a = 0; a < dim; ++a) {
            w1[a] = alpha * cs.w[a];
            v2[a] = cs.v[a] - alpha * cs.w[a];
            w2[a] = (1 - alpha) * cs.w[a];
          }
          EXPECT_NEAR(i1 / lm, quadrature(k, cs.v, w1), 1e-12 * k.norm()) << cs.what << " alpha " << alpha;
          EXPECT_NEAR(i2 / (len - lm), quadrature(k, v2, w2), 1e-12 * k.norm()) << cs.what << " alpha " << alpha;
        }
      }
    }
}

TEST(Kernel, VectorisedLucyIntervalEqualsTheScalarOne) {
  // The branch-free form used in the contact-stress loops (lucy_simd.hpp) against
  // Kernel::segment, on random segments and points inside, across and outside the cut-off.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.6, 1.6);
  for (double c : {1.0, 0.6})
    for (int dim : {2, 3}) {
      Kernel k(KernelType::Lucy, c, dim);
      const double ic2 = 1 / (c * c), ic3 = ic2 / c, ic4 = ic2 * ic2;
      int inside = 0;
      for (int n = 0; n < 20000; ++n) {
        const double t2 = std::pow(std::abs(u(rng)), 2) * c * c, ua = u(rng) * c, ub = ua + std::abs(u(rng)) * c;
        const double ref = k.segment(t2, ua, ub, t2 + ua * ua, t2 + ub * ub);
        const double vec = k.norm() * tumbler::cg::simd::lucy_interval(t2, ua, ub, t2 + ua * ua, t2 + ub * ub, c, c * c,
                                                                        ic2, ic3, ic4);
        ASSERT_NEAR(vec, ref, 1e-14 * k.norm() * c) << "t2 " << t2 << " ua " << ua << " ub " << ub;
        inside += ref != 0.0;
      }
      EXPECT_GT(inside, 2000);
    }
  for (double x : {1e-300, 1e-20, 0.3, 0.7071067811865476, 1.0, 1.4142135623730951, 1.5, 2.0, 7.3, 1e100, 1e300})
    EXPECT_NEAR(tumbler::cg::simd::log_pos(x), std::log(x), 4e-16 * std::max(1.0, std::abs(std::log(x)))) << x;
}

TEST(Kernel, LineIntegralOfAZeroSegmentIsTheKernel) {
  Kernel k(KernelType::Lucy, 1.0, 3);
  const double v[3] = {0.2, 0.3, -0.1}, w[3] = {0, 0, 0};
  EXPECT_NEAR(k.line(v, w), k.value_r2(0.04 + 0.09 + 0.01), 1e-15);
}

TEST(Kernel, RejectsBadWidthAndType) {
  EXPECT_THROW(Kernel(KernelType::Lucy, 0.0, 2), std::exception);
  EXPECT_THROW(Kernel(KernelType::Lucy, -1.0, 2), std::exception);
  EXPECT_THROW(Kernel::parse_type("box"), std::exception);
}

}  // namespace
