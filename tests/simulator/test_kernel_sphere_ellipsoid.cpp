// Sphere-ellipsoid kernel against an independent brute-force reference.
//
// Reference (shares no code with the kernel): in long double, the body-frame sphere centre y is
// compared with a (theta, phi) grid of surface samples x = (a cos t, b sin t cos p, c sin t sin p);
// the samples are grouped by octant, and the best sample of every octant whose distance is within
// the grid's covering radius of the overall best is polished by Newton's method on the full
// Lagrange system x + t D x = y, x.Dx = 1 (D = diag(1/e_i^2), 4x4, Gaussian elimination, with
// backtracking). The nearest polished point wins. Octants matter because the two closest points of
// an interior point near the ellipsoid's medial surface (which lies in coordinate planes) are
// mirror images: one per octant, so neither is missed. The reference is itself checked: its
// distance may not exceed the best sample's, and for outside points generated along a known
// normal it must return the known foot point.
//
// The kernel is compared in the world frame: overlap delta, normal n and contact point p, to 1e-9
// relative to the body size (the ellipsoid's bounding radius), with zero failures allowed.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iomanip>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "contact.hpp"
#include "gap_bound_tally.hpp"
#include "random.hpp"
#include "kernel_sphere_ellipsoid.hpp"
#include "shape.hpp"

using namespace tumbler;

namespace {

using LD = long double;
using V3L = std::array<LD, 3>;

constexpr double kAspectRatios[] = {0.1, 0.2, 0.5, 0.8, 1.25, 2.0, 2.5, 4.0};
constexpr int kPosesPerAspectRatio = 100000;
constexpr double kTol = 1e-9;

// ---- long-double reference ------------------------------------------------------------------

struct RotL {
  LD m[3][3];  // body -> world
  V3L apply(const V3L& v) const {
    return {m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
            m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
            m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2]};
  }
  V3L apply_transpose(const V3L& v) const {
    return {m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
            m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
            m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2]};
  }
};

RotL rotation_ld(const Eigen::Quaterniond& qd) {
  LD w = qd.w(), x = qd.x(), y = qd.y(), z = qd.z();
  const LD n = std::sqrt(w * w + x * x + y * y + z * z);
  w /= n, x /= n, y /= n, z /= n;
  return RotL{{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
               {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
               {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}}};
}

LD norm3(const V3L& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

// Solves the 4x4 system A x = b in place by Gaussian elimination with partial pivoting.
bool solve4(LD A[4][4], LD b[4]) {
  for (int col = 0; col < 4; ++col) {
    int piv = col;
    for (int r = col + 1; r < 4; ++r)
      if (std::fabs(A[r][col]) > std::fabs(A[piv][col])) piv = r;
    if (A[piv][col] == 0) return false;
    if (piv != col) {
      for (int c = 0; c < 4; ++c) std::swap(A[col][c], A[piv][c]);
      std::swap(b[col], b[piv]);
    }
    for (int r = col + 1; r < 4; ++r) {
      const LD f = A[r][col] / A[col][col];
      for (int c = col; c < 4; ++c) A[r][c] -= f * A[col][c];
      b[r] -= f * b[col];
    }
  }
  for (int r = 3; r >= 0; --r) {
    for (int c = r + 1; c < 4; ++c) b[r] -= A[r][c] * b[c];
    b[r] /= A[r][r];
  }
  return true;
}

class Reference {
 public:
  struct Result {
    LD d = 0;         // signed distance (> 0 outside)
    V3L q{};          // closest surface point, body frame
    V3L n_out{};      // outward unit normal at q
    bool ok = false;  // a polished candidate converged and beat every sample
  };

  explicit Reference(const ShapeDesc& s) : e_{s.a, s.b, s.c} {
    for (int i = 0; i < 3; ++i) inv2_[i] = 1 / (e_[i] * e_[i]);
    build_grid();
  }

  Result closest(const V3L& y) const {
    const double yd[3] = {double(y[0]), double(y[1]), double(y[2])};
    double best[8];
    int best_i[8];
    double global = std::numeric_limits<double>::infinity();
    for (int b = 0; b < 8; ++b) {
      best[b] = std::numeric_limits<double>::infinity();
      best_i[b] = -1;
      for (int i = begin_[b]; i < begin_[b + 1]; ++i) {
        const double dx = px_[i] - yd[0], dy = py_[i] - yd[1], dz = pz_[i] - yd[2];
        const double d2 = dx * dx + dy * dy + dz * dz;
        if (d2 < best[b]) best[b] = d2, best_i[b] = i;
      }
      global = std::min(global, best[b]);
    }
    const double reach = std::sqrt(global) + 1.5 * cover_;
    Result res;
    LD res_dist = std::numeric_limits<LD>::infinity();
    for (int b = 0; b < 8; ++b) {
      if (best_i[b] < 0 || best[b] > reach * reach) continue;
      V3L x{px_[best_i[b]], py_[best_i[b]], pz_[best_i[b]]};
      if (!polish(y, x)) continue;
      const V3L diff{y[0] - x[0], y[1] - x[1], y[2] - x[2]};
      const LD dist = norm3(diff);
      if (dist < res_dist) res_dist = dist, res.q = x, res.ok = true;
    }
    if (!res.ok) return res;
    // The polished minimum can never be worse than the best sample.
    if (res_dist > std::sqrt(static_cast<LD>(global)) * (1 + 1e-12L) + 1e-15L) res.ok = false;
    const V3L g{res.q[0] * inv2_[0], res.q[1] * inv2_[1], res.q[2] * inv2_[2]};
    const LD gn = norm3(g);
    for (int i = 0; i < 3; ++i) res.n_out[i] = g[i] / gn;
    const LD f = y[0] * y[0] * inv2_[0] + y[1] * y[1] * inv2_[1] + y[2] * y[2] * inv2_[2] - 1;
    res.d = f < 0 ? -res_dist : res_dist;
    return res;
  }

 private:
  void build_grid() {
    constexpr int nt = 16, np = 32;
    std::vector<std::array<double, 3>> pts[8];
    std::vector<std::array<double, 3>> grid(nt * np);
    for (int j = 0; j < nt; ++j) {
      for (int k = 0; k < np; ++k) {
        const double t = (j + 0.5) * std::numbers::pi / nt,
                     p = (k + 0.5) * 2 * std::numbers::pi / np;
        const std::array<double, 3> x{double(e_[0]) * std::cos(t),
                                      double(e_[1]) * std::sin(t) * std::cos(p),
                                      double(e_[2]) * std::sin(t) * std::sin(p)};
        grid[j * np + k] = x;
        pts[(x[0] < 0) | ((x[1] < 0) << 1) | ((x[2] < 0) << 2)].push_back(x);
      }
    }
    const auto dist = [](const std::array<double, 3>& u, const std::array<double, 3>& v) {
      return std::hypot(u[0] - v[0], u[1] - v[1], u[2] - v[2]);
    };
    cover_ = 0;  // bound on the distance from any surface point to its nearest sample
    for (int j = 0; j + 1 < nt; ++j) {
      for (int k = 0; k < np; ++k) {
        const int k1 = (k + 1) % np;
        cover_ = std::max({cover_, dist(grid[j * np + k], grid[(j + 1) * np + k1]),
                           dist(grid[j * np + k1], grid[(j + 1) * np + k])});
      }
    }
    for (int k = 0; k < np; ++k) {  // polar caps: pole to first / last ring
      cover_ = std::max(cover_,
                        dist({double(e_[0]), 0, 0}, grid[k]) + dist(grid[k], grid[(k + 1) % np]));
      cover_ =
          std::max(cover_, dist({-double(e_[0]), 0, 0}, grid[(nt - 1) * np + k]) +
                               dist(grid[(nt - 1) * np + k], grid[(nt - 1) * np + (k + 1) % np]));
    }
    begin_[0] = 0;
    for (int b = 0; b < 8; ++b) {
      for (const auto& x : pts[b]) px_.push_back(x[0]), py_.push_back(x[1]), pz_.push_back(x[2]);
      begin_[b + 1] = static_cast<int>(px_.size());
    }
  }

  // Newton on x + t D x - y = 0, (x.Dx - 1)/2 = 0 from a surface sample; true when converged.
  bool polish(const V3L& y, V3L& x) const {
    const auto residual = [&](const V3L& xx, LD t, LD r[4]) {
      LD f = 0;
      for (int i = 0; i < 3; ++i) {
        r[i] = xx[i] + t * xx[i] * inv2_[i] - y[i];
        f += xx[i] * xx[i] * inv2_[i];
      }
      r[3] = (f - 1) / 2;
      return std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3]);
    };
    const V3L g{x[0] * inv2_[0], x[1] * inv2_[1], x[2] * inv2_[2]};
    LD t = ((y[0] - x[0]) * g[0] + (y[1] - x[1]) * g[1] + (y[2] - x[2]) * g[2]) /
           (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
    const LD scale = std::max({e_[0], e_[1], e_[2], norm3(y)});
    LD r[4];
    LD rn = residual(x, t, r);
    for (int it = 0; it < 80; ++it) {
      LD A[4][4] = {};
      LD b[4];
      for (int i = 0; i < 3; ++i) {
        A[i][i] = 1 + t * inv2_[i];
        A[i][3] = x[i] * inv2_[i];
        A[3][i] = x[i] * inv2_[i];
        b[i] = -r[i];
      }
      b[3] = -r[3];
      if (!solve4(A, b)) return rn <= 1e-14L * scale;
      LD step = 1;
      V3L xn;
      LD tn, rnn = 0;
      for (int half = 0; half < 40; ++half, step /= 2) {
        for (int i = 0; i < 3; ++i) xn[i] = x[i] + step * b[i];
        tn = t + step * b[3];
        rnn = residual(xn, tn, r);
        if (rnn < rn || rnn == 0) break;
      }
      const LD dx = step * std::max({std::fabs(b[0]), std::fabs(b[1]), std::fabs(b[2])});
      x = xn, t = tn, rn = rnn;
      if (dx <= 1e-17L * scale && rn <= 1e-17L * scale) return true;
      if (rnn >= rn && rn <= 1e-18L * scale) return true;  // at the rounding floor
    }
    return rn <= 1e-14L * scale;  // ill-conditioned (points with a circle of closest points)
  }

  LD e_[3];
  LD inv2_[3];
  std::vector<double> px_, py_, pz_;  // samples grouped by octant
  int begin_[9] = {};
  double cover_ = 0;
};

// Spheroid reference (b = c, symmetry axis body x): the closest point lies in the meridian plane
// through the axis and y, so the search is over one angle: the half ellipse
// P(th) = (a cos th, b sin th), th in [0, pi], in the plane's (axial, radial) coordinates (u, rho).
// Dense samples, then the best sample on each side of the equator (the two candidates of points
// near the medial disk or axis) is polished by bracketed Newton on g(th) = (P - Y).P' in long
// double, with golden-section search as the fallback when the bracket shows no sign change.
class MeridianReference {
 public:
  using Result = Reference::Result;

  explicit MeridianReference(const ShapeDesc& s) : a_(s.a), b_(s.b) {
    for (int j = 0; j < kN; ++j) {
      const double th = std::numbers::pi * j / (kN - 1);
      su_[j] = s.a * std::cos(th), sr_[j] = s.b * std::sin(th);
      if (j > 0) cover_ = std::max(cover_, std::hypot(su_[j] - su_[j - 1], sr_[j] - sr_[j - 1]));
    }
  }

  Result closest(const V3L& y) const {
    const LD u = y[0], rho = std::hypot(y[1], y[2]);
    const double ud = double(u), rd = double(rho);
    double best[2] = {1e300, 1e300};
    int best_j[2] = {0, kN - 1};
    for (int j = 0; j < kN; ++j) {
      const double du = su_[j] - ud, dr = sr_[j] - rd, d2 = du * du + dr * dr;
      const int side = 2 * j >= kN - 1 ? 1 : 0;
      if (d2 < best[side]) best[side] = d2, best_j[side] = j;
    }
    Result res;
    LD res_dist = std::numeric_limits<LD>::infinity(), th_best = 0;
    const double reach = std::sqrt(std::min(best[0], best[1])) + 1.5 * cover_;
    for (int side = 0; side < 2; ++side) {
      if (best[side] > reach * reach) continue;  // cannot hold the minimum
      const LD th = polish(u, rho, best_j[side]);
      const LD dist = std::hypot(a_ * std::cos(th) - u, b_ * std::sin(th) - rho);
      if (dist < res_dist) res_dist = dist, th_best = th;
    }
    res.ok =
        res_dist <= std::sqrt(static_cast<LD>(std::min(best[0], best[1]))) * (1 + 1e-12L) + 1e-15L;
    const LD ey = rho > 0 ? y[1] / rho : 1, ez = rho > 0 ? y[2] / rho : 0;
    const LD c = std::cos(th_best), sn = std::sin(th_best);
    res.q = {a_ * c, b_ * sn * ey, b_ * sn * ez};
    const LD gu = c / a_, gr = sn / b_, gn = std::hypot(gu, gr);
    res.n_out = {gu / gn, gr / gn * ey, gr / gn * ez};
    const LD f = (u / a_) * (u / a_) + (rho / b_) * (rho / b_) - 1;
    res.d = f < 0 ? -res_dist : res_dist;
    return res;
  }

 private:
  static constexpr int kN = 513;

  LD g(LD u, LD rho, LD th, LD* dg) const {
    const LD c = std::cos(th), s = std::sin(th);
    const LD pu = a_ * c - u, pr = b_ * s - rho;  // P - Y
    const LD du = -a_ * s, dr = b_ * c;           // P'
    if (dg) *dg = du * du + dr * dr + pu * (-a_ * c) + pr * (-b_ * s);
    return pu * du + pr * dr;
  }

  LD polish(LD u, LD rho, int j) const {
    const LD h = std::numbers::pi_v<LD> / (kN - 1);
    LD lo = std::max<LD>(0, (j - 1) * h), hi = std::min<LD>(std::numbers::pi_v<LD>, (j + 1) * h);
    const LD glo = g(u, rho, lo, nullptr), ghi = g(u, rho, hi, nullptr);
    if (glo == 0) return lo;
    if (ghi == 0) return hi;
    if (glo > 0 || ghi < 0) return golden(u, rho, lo, hi);  // no sign change: be safe
    LD th = j * h;
    for (int it = 0; it < 100; ++it) {
      LD dg;
      const LD gv = g(u, rho, th, &dg);
      if (gv < 0)
        lo = th;
      else if (gv > 0)
        hi = th;
      else
        return th;
      LD next = th - gv / dg;
      if (!(next > lo && next < hi)) next = (lo + hi) / 2;
      if (std::fabs(next - th) < 1e-19L || hi - lo < 1e-19L) return next;
      th = next;
    }
    return th;
  }

  LD golden(LD u, LD rho, LD lo, LD hi) const {
    const auto dist = [&](LD th) {
      return std::hypot(a_ * std::cos(th) - u, b_ * std::sin(th) - rho);
    };
    const LD k = (std::sqrt(LD(5)) - 1) / 2;
    LD x1 = hi - k * (hi - lo), x2 = lo + k * (hi - lo), f1 = dist(x1), f2 = dist(x2);
    while (hi - lo > 1e-18L) {
      if (f1 < f2)
        hi = x2, x2 = x1, f2 = f1, x1 = hi - k * (hi - lo), f1 = dist(x1);
      else
        lo = x1, x1 = x2, f1 = f2, x2 = lo + k * (hi - lo), f2 = dist(x2);
    }
    return (lo + hi) / 2;
  }

  LD a_, b_;
  double su_[kN], sr_[kN];
  double cover_ = 0;  // largest spacing of neighbouring samples
};

// ---- random poses ---------------------------------------------------------------------------

struct Case {
  Pose pose;
  Vec3 s;  // sphere centre, world
  double r;
  bool known_foot;  // generated along an outward normal: the closest point is `foot` (body)
  Vec3 foot;
};

// Sphere centre near touching (target overlap in [-0.3, 0.3], placed along the outward normal at a
// random surface point) or, with probability 0.15, deep: uniformly inside the ellipsoid.
Case random_case(const ShapeDesc& e, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> gauss;
  Case c;
  c.pose.x = Vec3(6 * u(rng) - 3, 6 * u(rng) - 3, 6 * u(rng) - 3);
  c.pose.q = random_rotation(rng);
  c.r = 0.25 + 0.25 * u(rng);
  const Vec3 axes(e.a, e.b, e.c);
  Vec3 dir(gauss(rng), gauss(rng), gauss(rng));
  dir.normalize();
  Vec3 body;
  c.known_foot = false;
  if (u(rng) < 0.15) {
    body = axes.cwiseProduct(dir) * std::cbrt(u(rng));
  } else {
    const Vec3 foot = axes.cwiseProduct(dir);
    const Vec3 n = foot.cwiseQuotient(axes.cwiseProduct(axes)).normalized();
    const double d = c.r - (0.6 * u(rng) - 0.3);
    body = foot + d * n;
    c.known_foot = d > 0;
    c.foot = foot;
  }
  c.s = c.pose.x + c.pose.q.toRotationMatrix() * body;
  return c;
}

struct Errors {
  double delta = 0, n = 0, p = 0;
};

// Kernel vs reference for one case, errors relative to the body size. False if the reference
// itself failed (did not converge, or disagreed with a known foot point).
template <class Ref>
bool compare(const Case& c, const ShapeDesc& e, const Ref& ref, const ContactGeometry& g,
             Errors& err) {
  const RotL rot = rotation_ld(c.pose.q);
  const V3L rel{LD(c.s[0]) - c.pose.x[0], LD(c.s[1]) - c.pose.x[1], LD(c.s[2]) - c.pose.x[2]};
  const V3L y = rot.apply_transpose(rel);
  const typename Ref::Result rr = ref.closest(y);
  if (!rr.ok) return false;
  const LD size = e.bounding_radius();
  if (c.known_foot) {
    const V3L dq{rr.q[0] - c.foot[0], rr.q[1] - c.foot[1], rr.q[2] - c.foot[2]};
    if (norm3(dq) > 1e-12L * size) return false;
  }
  const V3L n_out = rot.apply(rr.n_out);
  const V3L qw = rot.apply(rr.q);
  err = Errors{};
  err.delta = double(std::fabs((LD(c.r) - rr.d) - LD(g.delta)) / size);
  for (int i = 0; i < 3; ++i) {
    const LD p = (LD(c.pose.x[i]) + qw[i] + LD(c.s[i]) - LD(c.r) * n_out[i]) / 2;
    err.n = std::max(err.n, double(std::fabs(-n_out[i] - LD(g.n[i]))));
    err.p = std::max(err.p, double(std::fabs(p - LD(g.point[i])) / size));
  }
  return true;
}

// ---- tests ----------------------------------------------------------------------------------

TEST(KernelSphereEllipsoid, MatchesBruteForceReference) {
  std::mt19937_64 rng(20261213);
  for (const double ar : kAspectRatios) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const MeridianReference ref(e);
    KernelStats stats;
    Errors worst;
    int failures = 0, ref_failures = 0, contacts = 0, swap_failures = 0, broad_failures = 0;
    for (int i = 0; i < kPosesPerAspectRatio; ++i) {
      const Case c = random_case(e, rng);
      const ContactGeometry g = sphere_ellipsoid(c.s, c.r, e, c.pose, &stats);
      ASSERT_TRUE(std::isfinite(g.delta) && g.n.allFinite() && g.point.allFinite());
      Errors err;
      if (!compare(c, e, ref, g, err)) {
        ++ref_failures;
        continue;
      }
      worst.delta = std::max(worst.delta, err.delta);
      worst.n = std::max(worst.n, err.n);
      worst.p = std::max(worst.p, err.p);
      if (err.delta > kTol || err.n > kTol || err.p > kTol) {
        if (++failures <= 5) {
          const Vec3 y = c.pose.q.toRotationMatrix().transpose() * (c.s - c.pose.x);
          ADD_FAILURE() << std::setprecision(17) << "AR " << ar << " case " << i
                        << ": errors delta " << err.delta << " n " << err.n << " p " << err.p
                        << "; body-frame centre " << y.transpose() << ", kernel delta " << g.delta
                        << " r " << c.r;
        }
      }
      const ContactGeometry h = ellipsoid_sphere(e, c.pose, c.s, c.r);
      if (!(h.delta == g.delta && h.n == -g.n && h.point == g.point)) ++swap_failures;
      if (g.delta > 0) {
        ++contacts;
        if (!sphere_ellipsoid_may_touch(c.s, c.r, e, c.pose)) ++broad_failures;
      }
    }
    std::printf(
        "AR %5.2f: %d poses (%d in contact), worst rel. error delta %.2e n %.2e p %.2e; "
        "iterations mean %.2f max %d, safeguard steps %llu, capped %llu\n",
        ar, kPosesPerAspectRatio, contacts, worst.delta, worst.n, worst.p, stats.mean_iterations(),
        stats.max_iterations, static_cast<unsigned long long>(stats.safeguard_steps),
        static_cast<unsigned long long>(stats.capped));
    EXPECT_EQ(failures, 0) << "AR " << ar;
    EXPECT_EQ(ref_failures, 0) << "AR " << ar << ": the reference itself failed";
    EXPECT_EQ(swap_failures, 0) << "AR " << ar;
    EXPECT_EQ(broad_failures, 0) << "AR " << ar;
    EXPECT_EQ(stats.capped, 0u);
  }
}

TEST(KernelSphereEllipsoid, WarmStartSavesIterationsAndKeepsTheResult) {
  // The root find started from the multiplier of the solve one time step before (the sphere moved
  // by ~1e-3 of its size, the ellipsoid turned by ~1e-3 rad): the reference's contact to the same
  // tolerance, the cold solve's to round-off, in fewer iterations. A guess outside the bracket
  // (far off, or of the wrong sign) falls back to the cold start.
  std::mt19937_64 rng(7);
  std::normal_distribution<double> gauss;
  for (const double ar : kAspectRatios) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const MeridianReference ref(e);
    KernelStats cold, warm;
    double worst_ref = 0.0, worst_cold = 0.0;
    int failures = 0;
    for (int i = 0; i < 10000; ++i) {
      Case c = random_case(e, rng);
      double t = std::numeric_limits<double>::quiet_NaN();
      sphere_ellipsoid(c.s, c.r, e, c.pose, nullptr, &t);
      c.s += 1e-3 * Vec3(gauss(rng), gauss(rng), gauss(rng));
      c.pose.q = (c.pose.q * Eigen::Quaterniond(1.0, 5e-4 * gauss(rng), 5e-4 * gauss(rng), 5e-4 * gauss(rng)))
                     .normalized();
      c.known_foot = false;  // moved off the generated foot point
      const ContactGeometry gc = sphere_ellipsoid(c.s, c.r, e, c.pose, &cold);
      const ContactGeometry gw = sphere_ellipsoid(c.s, c.r, e, c.pose, &warm, &t);
      for (const double bad : {1e6, -1e6, std::numeric_limits<double>::quiet_NaN()}) {
        double guess = bad;
        const ContactGeometry gb = sphere_ellipsoid(c.s, c.r, e, c.pose, nullptr, &guess);
        failures += !(gb.delta == gc.delta && gb.n == gc.n && gb.point == gc.point);
      }
      Errors err;
      if (!compare(c, e, ref, gw, err)) continue;
      worst_ref = std::max({worst_ref, err.delta, err.n, err.p});
      const double size = e.bounding_radius();
      worst_cold = std::max({worst_cold, std::abs(gw.delta - gc.delta) / size, (gw.n - gc.n).cwiseAbs().maxCoeff(),
                             (gw.point - gc.point).cwiseAbs().maxCoeff() / size});
    }
    std::printf("AR %5.2f warm start: iterations mean %.2f (cold %.2f), max %d (cold %d); against the "
                "reference %.1e, against cold %.1e\n",
                ar, warm.mean_iterations(), cold.mean_iterations(), warm.max_iterations, cold.max_iterations,
                worst_ref, worst_cold);
    EXPECT_LT(warm.mean_iterations(), cold.mean_iterations()) << "AR " << ar;
    EXPECT_LE(worst_ref, kTol) << "AR " << ar;
    EXPECT_LE(worst_cold, 1e-12) << "AR " << ar;
    EXPECT_EQ(failures, 0) << "AR " << ar << ": a guess outside the bracket changed the result";
    EXPECT_EQ(warm.capped + cold.capped, 0u);
  }
}

TEST(KernelSphereEllipsoid, ReducesToSphereSphere) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0;
  for (int i = 0; i < 100000; ++i) {
    const double R = 0.2 + u(rng);
    const ShapeDesc e{R, R, R};
    Pose pe{Vec3(6 * u(rng) - 3, 6 * u(rng) - 3, 6 * u(rng) - 3), random_rotation(rng)};
    const double r = 0.25 + 0.25 * u(rng);
    Vec3 dir = Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized();
    const Vec3 s = pe.x + dir * (R + r) * (1.6 * u(rng) + 0.01);  // from near the centre to a gap
    const ContactGeometry g = sphere_ellipsoid(s, r, e, pe);
    const ContactGeometry ref = sphere_sphere(Body{s, r}, Body{pe.x, R});
    worst = std::max({worst, std::abs(g.delta - ref.delta), (g.n - ref.n).cwiseAbs().maxCoeff(),
                      (g.point - ref.point).cwiseAbs().maxCoeff()});
  }
  std::printf("sphere limit: worst difference from sphere_sphere %.2e\n", worst);
  EXPECT_LE(worst, 1e-14);
}

// Points on axes, planes, at the centre, on the surface, very near and very far, for spheroids,
// a sphere, near-degenerate and triaxial ellipsoids: always finite, on the surface, consistent,
// and at the reference's distance (points with several closest points only compare distances).
TEST(KernelSphereEllipsoid, SpecialPointsAreRobust) {
  std::vector<ShapeDesc> shapes = {spheroid_from_aspect_ratio(0.1),
                                   spheroid_from_aspect_ratio(4),
                                   spheroid_from_aspect_ratio(1.0),
                                   ShapeDesc{0.7, 0.5, 0.5 * (1 + 1e-13)},
                                   ShapeDesc{0.3, 0.5, 0.5 * (1 - 1e-9)},
                                   ShapeDesc{1.0, 0.6, 0.2},
                                   ShapeDesc{0.2, 1.0, 0.6}};
  const double scales[] = {0.0, 1e-300, 1e-20, 1e-8, 0.05, 0.3, 0.999999, 1.0, 1.000001, 2.0, 1e6};
  std::vector<Vec3> dirs = {Vec3(1, 0, 0),      Vec3(0, 1, 0),          Vec3(0, 0, 1),
                            Vec3(1, 1, 0),      Vec3(1, 0, 1),          Vec3(0, 1, 1),
                            Vec3(1, 1, 1),      Vec3(-1, 2, 0),         Vec3(0, -3, 1e-12),
                            Vec3(1e-12, 0, -1), Vec3(1, 1e-200, 1e-200)};
  KernelStats stats;
  int checked = 0;
  for (const ShapeDesc& e : shapes) {
    const Reference ref3(e);
    const MeridianReference refm(e);
    // The meridian reference is exact for b = c and within 1e-13 for the nearly degenerate shape.
    const bool spheroid = std::abs(e.b - e.c) <= 1e-12 * e.b;
    const auto reference = [&](const V3L& y) {
      return spheroid ? refm.closest(y) : ref3.closest(y);
    };
    const Vec3 axes(e.a, e.b, e.c);
    for (const Vec3& dir : dirs) {
      for (const double sc : scales) {
        // Scale along the direction so that sc = 1 is on the surface.
        const Vec3 dn = dir.normalized();
        const double to_surface = 1.0 / dn.cwiseQuotient(axes).norm();
        const Vec3 y = dn * (sc * to_surface);
        const EllipsoidPoint cp = closest_point_on_ellipsoid(axes, y);
        stats.add(cp);
        ASSERT_TRUE(cp.q.allFinite() && cp.n_out.allFinite() && std::isfinite(cp.d));
        EXPECT_NEAR(cp.n_out.norm(), 1.0, 1e-15);
        EXPECT_NEAR(cp.q.cwiseQuotient(axes).squaredNorm(), 1.0, 1e-14);
        EXPECT_NEAR(std::abs(cp.d), (y - cp.q).norm(), 1e-14 * std::max(1.0, y.norm()));
        const Reference::Result rr = reference({y[0], y[1], y[2]});
        ASSERT_TRUE(rr.ok) << std::setprecision(17) << "axes " << axes.transpose() << " y "
                           << y.transpose();
        EXPECT_NEAR(cp.d, double(rr.d), 1e-12 * std::max(1.0, y.norm()))
            << "axes " << axes.transpose() << " y " << y.transpose();
        ++checked;
      }
    }
  }
  EXPECT_EQ(stats.capped, 0u);
  std::printf("special points: %d checked, iterations mean %.2f max %d\n", checked,
              stats.mean_iterations(), stats.max_iterations);
}

// The batched closest points on spheroids (SpheroidPoints, the drum's sphere-spheroid pass)
// against the brute-force reference to 1e-9 and against sphere_ellipsoid to rounding (1e-12), on
// random poses at every AR, every other one warm-started from the solve of a nearby point (as in
// the drum); then the special points of SpecialPointsAreRobust (centre, axis, equator, surface)
// against the meridian reference.
TEST(KernelSphereEllipsoid, SpheroidBatchMatchesReference) {
  std::mt19937_64 rng(2026);
  std::normal_distribution<double> gauss;
  auto batch = std::make_unique<SpheroidPoints>();
  const auto geometry = [&](const SpheroidPoints& b, int l, const Case& c) {
    ContactGeometry g;  // A = sphere, as sphere_ellipsoid
    const Vec3 q(b.q[0][l], b.q[1][l], b.q[2][l]), n_out(b.n_out[0][l], b.n_out[1][l], b.n_out[2][l]);
    g.delta = c.r - b.d[l];
    g.n = -n_out;
    g.point = 0.5 * (c.pose.x + q + c.s - c.r * n_out);
    return g;
  };
  KernelStats stats;
  for (const double ar : kAspectRatios) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const Reference ref(e);
    const double size = e.bounding_radius();
    int failures = 0, ref_failures = 0, mismatches = 0;
    double worst = 0, worst_kernel = 0;
    std::vector<Case> cases;
    std::vector<double> warm;
    for (int i = 0; i < 10000; ++i) {
      Case c = random_case(e, rng);
      double t = std::numeric_limits<double>::quiet_NaN();
      if (i % 2 == 1) {  // the multiplier of a point 1e-3 away
        sphere_ellipsoid(c.s + 1e-3 * Vec3(gauss(rng), gauss(rng), gauss(rng)), c.r, e, c.pose, nullptr, &t);
      }
      cases.push_back(c);
      warm.push_back(t);
    }
    for (std::size_t i0 = 0; i0 < cases.size(); i0 += SpheroidPoints::kCapacity) {
      const std::size_t i1 = std::min(cases.size(), i0 + SpheroidPoints::kCapacity);
      batch->clear();
      for (std::size_t i = i0; i < i1; ++i)
        batch->add(cases[i].s - cases[i].pose.x, spheroid_axis(cases[i].pose.q), e.a, e.b, warm[i]);
      batch->solve();
      for (std::size_t i = i0; i < i1; ++i) {
        const int l = static_cast<int>(i - i0);
        const Case& c = cases[i];
        EllipsoidPoint cp;
        cp.iterations = batch->iterations[l], cp.safeguard_steps = batch->safeguard_steps[l];
        cp.capped = batch->capped[l];
        stats.add(cp);
        const ContactGeometry g = geometry(*batch, l, c);
        Errors err;
        if (!compare(c, e, ref, g, err)) {
          ++ref_failures;
          continue;
        }
        worst = std::max({worst, err.delta, err.n, err.p});
        if (err.delta > kTol || err.n > kTol || err.p > kTol) ++failures;
        const ContactGeometry k = sphere_ellipsoid(c.s, c.r, e, c.pose);
        const double diff = std::max({std::abs(k.delta - g.delta) / size, (k.n - g.n).cwiseAbs().maxCoeff(),
                                      (k.point - g.point).cwiseAbs().maxCoeff() / size});
        worst_kernel = std::max(worst_kernel, diff);
        if (diff > 1e-12) ++mismatches;
      }
    }
    std::printf("AR %5.2f: batch worst rel. error %.2e, against sphere_ellipsoid %.2e\n", ar, worst, worst_kernel);
    EXPECT_EQ(failures, 0) << "AR " << ar;
    EXPECT_EQ(ref_failures, 0) << "AR " << ar;
    EXPECT_EQ(mismatches, 0) << "AR " << ar;
  }
  EXPECT_EQ(stats.capped, 0u);
  std::printf("batch: iterations mean %.2f max %d, safeguard steps %llu\n", stats.mean_iterations(),
              stats.max_iterations, static_cast<unsigned long long>(stats.safeguard_steps));

  // Special points, in a random pose.
  const double scales[] = {0.0, 1e-300, 1e-20, 1e-8, 0.05, 0.3, 0.999999, 1.0, 1.000001, 2.0, 1e6};
  const std::vector<Vec3> dirs = {Vec3(1, 0, 0),  Vec3(0, 1, 0),      Vec3(0, 0, 1),         Vec3(1, 1, 0),
                                  Vec3(1, 0, 1),  Vec3(1, 1, 1),      Vec3(0, -3, 1e-12),    Vec3(1e-12, 0, -1),
                                  Vec3(-1, 2, 0), Vec3(1, 1e-200, 0), Vec3(1e-200, 1, 1e-200)};
  for (const double ar : {0.1, 1.0, 4.0}) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const MeridianReference refm(e);
    const Vec3 axes(e.a, e.b, e.c);
    const Eigen::Quaterniond rot = random_rotation(rng);
    std::vector<Vec3> body;
    for (const Vec3& dir : dirs)
      for (const double sc : scales) body.push_back(dir.normalized() * (sc / dir.normalized().cwiseQuotient(axes).norm()));
    for (std::size_t i0 = 0; i0 < body.size(); i0 += SpheroidPoints::kCapacity) {
      const std::size_t i1 = std::min(body.size(), i0 + SpheroidPoints::kCapacity);
      batch->clear();
      for (std::size_t i = i0; i < i1; ++i)
        batch->add(rot * body[i], spheroid_axis(rot), e.a, e.b, std::numeric_limits<double>::quiet_NaN());
      batch->solve();
      for (std::size_t i = i0; i < i1; ++i) {
        const int l = static_cast<int>(i - i0);
        const Vec3& y = body[i];
        const Vec3 q = rot.conjugate() * Vec3(batch->q[0][l], batch->q[1][l], batch->q[2][l]);
        const Vec3 n_out = rot.conjugate() * Vec3(batch->n_out[0][l], batch->n_out[1][l], batch->n_out[2][l]);
        ASSERT_TRUE(q.allFinite() && n_out.allFinite() && std::isfinite(batch->d[l])) << "AR " << ar << " y " << y.transpose();
        EXPECT_FALSE(batch->capped[l]);
        EXPECT_NEAR(n_out.norm(), 1.0, 1e-14);
        EXPECT_NEAR(q.cwiseQuotient(axes).squaredNorm(), 1.0, 1e-13) << "AR " << ar << " y " << y.transpose();
        const Reference::Result rr = refm.closest({y[0], y[1], y[2]});
        ASSERT_TRUE(rr.ok);
        EXPECT_NEAR(batch->d[l], double(rr.d), 1e-12 * std::max(1.0, y.norm())) << "AR " << ar << " y " << y.transpose();
      }
    }
  }
}

TEST(KernelSphereEllipsoid, TriaxialMatchesReference) {
  std::mt19937_64 rng(99);
  const ShapeDesc e{1.0, 0.6, 0.2};
  const Reference ref(e);
  int failures = 0;
  double worst = 0;
  for (int i = 0; i < 20000; ++i) {
    const Case c = random_case(e, rng);
    const ContactGeometry g = sphere_ellipsoid(c.s, c.r, e, c.pose);
    Errors err;
    ASSERT_TRUE(compare(c, e, ref, g, err));
    worst = std::max({worst, err.delta, err.n, err.p});
    if (err.delta > kTol || err.n > kTol || err.p > kTol) ++failures;
  }
  std::printf("triaxial (1, 0.6, 0.2): worst relative error %.2e\n", worst);
  EXPECT_EQ(failures, 0);
}

TEST(KernelSphereEllipsoid, BroadPhasePrunesFarPairs) {
  const ShapeDesc e = spheroid_from_aspect_ratio(4);  // a = 1.26, b = 0.315
  Pose pe;
  EXPECT_FALSE(sphere_ellipsoid_may_touch(Vec3(0, 2.0, 0), 0.5, e, pe));  // outside bounding sphere
  EXPECT_FALSE(sphere_ellipsoid_may_touch(Vec3(0, 1.0, 0), 0.5, e, pe));  // inside it, outside box
  EXPECT_TRUE(sphere_ellipsoid_may_touch(Vec3(0, 0.8, 0), 0.5, e, pe));   // touches
  EXPECT_TRUE(sphere_ellipsoid_may_touch(Vec3(0, 1.0, 0), 0.5, e, pe, 0.2));  // within the margin
  pe.q = Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3::UnitZ()));
  EXPECT_TRUE(sphere_ellipsoid_may_touch(Vec3(0, 1.6, 0), 0.5, e, pe));  // long axis along y now
}

// The broad phase's gap bound never exceeds the distance between sphere and ellipsoid (the
// reference's signed distance of the centre less r), is 0 or less where they overlap, and is
// positive for many apart pairs.
TEST(KernelSphereEllipsoid, GapBoundNeverExceedsTheDistance) {
  std::mt19937_64 rng(4243);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> gauss;
  for (const double ar : {0.1, 0.5, 2.5, 4.0}) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const Reference ref(e);
    const double L = e.bounding_radius();
    tumbler::testing::GapBoundTally tally;
    int ref_failures = 0;
    for (int i = 0; i < 2000; ++i) {
      Pose pose;
      pose.x = Vec3(6 * u(rng) - 3, 6 * u(rng) - 3, 6 * u(rng) - 3);
      pose.q = random_rotation(rng);
      const double r = 0.25 + 0.25 * u(rng);
      const Vec3 axes(e.a, e.b, e.c);
      const Vec3 foot = axes.cwiseProduct(Vec3(gauss(rng), gauss(rng), gauss(rng)).normalized());
      const Vec3 n = foot.cwiseQuotient(axes.cwiseProduct(axes)).normalized();
      const Vec3 body = foot + (r - 0.3 * e.c + 1.5 * L * u(rng)) * n;  // from overlapping to 1.5 L apart
      const Vec3 s = pose.x + pose.q.toRotationMatrix() * body;
      const Reference::Result rr = ref.closest(V3L{body[0], body[1], body[2]});
      if (!rr.ok) {
        ++ref_failures;
        continue;
      }
      tally.add(sphere_ellipsoid_gap_bound(s, r, e, pose), std::max(0.0, double(rr.d) - r), L);
    }
    EXPECT_EQ(ref_failures, 0) << "AR " << ar;
    tally.check(ar);
  }
  // Beside the long axis of a needle: the box's gap is the distance, 1 - r - b.
  const ShapeDesc e = spheroid_from_aspect_ratio(4);
  EXPECT_NEAR(sphere_ellipsoid_gap_bound(Vec3(0, 1.0, 0), 0.5, e, Pose{}), 0.5 - e.b, 1e-10);  // (less the slack)
}

TEST(KernelSphereEllipsoid, ShapeHelpers) {
  for (const double ar : kAspectRatios) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    EXPECT_NEAR(e.a / e.b, ar, 1e-14 * ar);
    EXPECT_NEAR(e.a * e.b * e.c, 0.125, 1e-15);
    EXPECT_EQ(e.bounding_radius(), std::max(e.a, e.b));
  }
  EXPECT_THROW(spheroid_from_aspect_ratio(0.0), std::invalid_argument);
  ShapeDesc box{0.5, 0.5, 0.5, 4.0, 4.0};
  EXPECT_NEAR(box.bounding_radius(), std::sqrt(0.75), 1e-15);
  EXPECT_THROW(sphere_ellipsoid(Vec3::Zero(), 0.5, box, Pose{}), std::invalid_argument);
  EXPECT_THROW(require_ellipsoid(ShapeDesc{0.0, 1.0, 1.0}), std::invalid_argument);
}

}  // namespace
