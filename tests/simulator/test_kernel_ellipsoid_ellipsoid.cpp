// Ellipsoid-ellipsoid kernel against an independent long-double reference.
//
// Reference (shares no code with the kernel): the midway point is found on the one-parameter curve
// x(t) = argmin (1 - t) F_A + t F_B, t in [0, 1], by pure bisection on the sign of F_A - F_B (which
// rises monotonically along it), in long double, each point by the adjugate 3x3 inverse, until the
// bracket cannot shrink further; the kernel instead runs Newton on the 4x4 system in double. From
// the reference midway point the normal, the support functions and support points are computed in
// long double from the body-frame semi-axes. The sign of the overlap is checked independently too:
// F_A = F_B < 0 at the reference point (a point inside both bodies) or > 0 (then the plane through
// it with normal n separates them).
//
// Compared in the world frame: delta and p relative to the larger bounding radius L, n absolutely,
// to 1e-9, with zero failures allowed, and the sign of delta always.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <iomanip>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "contact.hpp"
#include "gap_bound_tally.hpp"
#include "random.hpp"
#include "kernel_ellipsoid_ellipsoid.hpp"
#include "shape.hpp"

using namespace tumbler;

namespace {

using LD = long double;
using V3L = std::array<LD, 3>;
using M3L = std::array<std::array<LD, 3>, 3>;

constexpr double kAspectRatios[] = {0.1, 0.2, 0.5, 0.8, 1.25, 2.0, 2.5, 4.0};
constexpr int kPosesPerAspectRatio = 100000;
constexpr double kTol = 1e-9;

// ---- long-double reference ------------------------------------------------------------------

M3L rotation_ld(const Eigen::Quaterniond& qd) {
  LD w = qd.w(), x = qd.x(), y = qd.y(), z = qd.z();
  const LD n = std::sqrt(w * w + x * x + y * y + z * z);
  w /= n, x /= n, y /= n, z /= n;
  return M3L{{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
              {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
              {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}}};
}

struct BodyL {
  M3L rot;  // body -> world
  V3L axes;
  V3L c;
  M3L m;  // R diag(axes^-2) R^T
  BodyL(const ShapeDesc& s, const Pose& p) : rot(rotation_ld(p.q)), axes{s.a, s.b, s.c} {
    for (int i = 0; i < 3; ++i) c[i] = p.x[i];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        m[i][j] = 0;
        for (int k = 0; k < 3; ++k) m[i][j] += rot[i][k] * rot[j][k] / (axes[k] * axes[k]);
      }
  }
  LD f(const V3L& x) const {  // shape function at a world point
    V3L d{x[0] - c[0], x[1] - c[1], x[2] - c[2]};
    LD s = 0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) s += d[i] * m[i][j] * d[j];
    return s - 1;
  }
  // Support function h(u) = |D R^T u| about c, and the support point.
  LD support(const V3L& u, V3L& point) const {
    V3L b{}, w{};
    LD h2 = 0;
    for (int k = 0; k < 3; ++k) {
      for (int i = 0; i < 3; ++i) b[k] += rot[i][k] * u[i];
      h2 += axes[k] * axes[k] * b[k] * b[k];
    }
    const LD h = std::sqrt(h2);
    for (int k = 0; k < 3; ++k) w[k] = axes[k] * axes[k] * b[k] / h;
    for (int i = 0; i < 3; ++i) point[i] = c[i] + rot[i][0] * w[0] + rot[i][1] * w[1] + rot[i][2] * w[2];
    return h;
  }
};

V3L solve3(const M3L& a, const V3L& b) {  // adjugate / determinant
  const LD c00 = a[1][1] * a[2][2] - a[1][2] * a[2][1], c01 = a[1][2] * a[2][0] - a[1][0] * a[2][2],
           c02 = a[1][0] * a[2][1] - a[1][1] * a[2][0];
  const LD det = a[0][0] * c00 + a[0][1] * c01 + a[0][2] * c02;
  const M3L inv{{{c00, a[0][2] * a[2][1] - a[0][1] * a[2][2], a[0][1] * a[1][2] - a[0][2] * a[1][1]},
                 {c01, a[0][0] * a[2][2] - a[0][2] * a[2][0], a[0][2] * a[1][0] - a[0][0] * a[1][2]},
                 {c02, a[0][1] * a[2][0] - a[0][0] * a[2][1], a[0][0] * a[1][1] - a[0][1] * a[1][0]}}};
  V3L x{};
  for (int i = 0; i < 3; ++i) x[i] = (inv[i][0] * b[0] + inv[i][1] * b[1] + inv[i][2] * b[2]) / det;
  return x;
}

struct RefResult {
  LD delta, f;
  V3L n, p, x;
};

RefResult reference(const BodyL& A, const BodyL& B) {
  const auto point = [&](LD t) {
    M3L m;
    V3L rhs{};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) {
        m[i][j] = (1 - t) * A.m[i][j] + t * B.m[i][j];
        rhs[i] += (1 - t) * A.m[i][j] * A.c[j] + t * B.m[i][j] * B.c[j];
      }
    return solve3(m, rhs);
  };
  LD lo = 0, hi = 1;
  for (int it = 0; it < 20000; ++it) {
    const LD mid = (lo + hi) / 2;
    if (!(mid > lo && mid < hi)) break;
    const V3L x = point(mid);
    (A.f(x) < B.f(x) ? lo : hi) = mid;
  }
  RefResult r;
  r.x = point((lo + hi) / 2);
  r.f = (A.f(r.x) + B.f(r.x)) / 2;
  V3L g{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) g[i] += A.m[i][j] * (r.x[j] - A.c[j]);
  const LD gn = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
  for (int i = 0; i < 3; ++i) r.n[i] = g[i] / gn;
  V3L sa, sb;
  const V3L mn{-r.n[0], -r.n[1], -r.n[2]};
  const LD ha = A.support(r.n, sa), hb = B.support(mn, sb);
  LD proj = 0;
  for (int i = 0; i < 3; ++i) proj += (B.c[i] - A.c[i]) * r.n[i];
  r.delta = ha + hb - proj;
  for (int i = 0; i < 3; ++i) r.p[i] = (sa[i] + sb[i]) / 2;
  return r;
}

// ---- random poses ---------------------------------------------------------------------------

double support_d(const ShapeDesc& s, const Pose& p, const Vec3& u) {
  const Vec3 b = p.q.toRotationMatrix().transpose() * u;
  return Vec3(s.a * b[0], s.b * b[1], s.c * b[2]).norm();
}

// B placed along a random direction u so that the projections on u overlap by a target in
// [-0.5, 0.5] of the smallest semi-axis (85 %), or its centre uniformly within the bounding
// radius of A's centre (15 %, deep).
struct Case {
  Pose pa, pb;
};
Case random_case(const ShapeDesc& ea, const ShapeDesc& eb, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> gauss;
  Case c;
  c.pa.x = Vec3(6 * u(rng) - 3, 6 * u(rng) - 3, 6 * u(rng) - 3);
  c.pa.q = random_rotation(rng);
  c.pb.q = random_rotation(rng);
  const Vec3 dir = Vec3(gauss(rng), gauss(rng), gauss(rng)).normalized();
  if (u(rng) < 0.15) {
    c.pb.x = c.pa.x + dir * ea.bounding_radius() * std::cbrt(u(rng));
  } else {
    const double smin = std::min({ea.a, ea.b, ea.c, eb.a, eb.b, eb.c});
    const double target = (u(rng) - 0.5) * smin;
    c.pb.x = c.pa.x + dir * (support_d(ea, c.pa, dir) + support_d(eb, c.pb, dir) - target);
  }
  return c;
}

struct Errors {
  double delta = 0, n = 0, p = 0;
  bool sign_ok = true, ref_ok = true;
};

Errors compare(const ShapeDesc& ea, const ShapeDesc& eb, const Case& c,
               const EllipsoidPairContact& k) {
  const BodyL A(ea, c.pa), B(eb, c.pb);
  const RefResult r = reference(A, B);
  Errors e;
  const LD L = std::max(ea.bounding_radius(), eb.bounding_radius());
  e.delta = double(std::fabs(r.delta - LD(k.g.delta)) / L);
  for (int i = 0; i < 3; ++i) {
    e.n = std::max(e.n, double(std::fabs(r.n[i] - LD(k.g.n[i]))));
    e.p = std::max(e.p, double(std::fabs(r.p[i] - LD(k.g.point[i])) / L));
  }
  // Independent sign: the reference point is inside both (f < 0) or the reference delta (the
  // separation of the supporting planes) agrees with f's sign.
  e.ref_ok = (r.f < 0) == (r.delta > 0);
  e.sign_ok = (k.g.delta > 0) == (r.delta > 0);
  return e;
}

// ---- tests ----------------------------------------------------------------------------------

TEST(KernelEllipsoidEllipsoid, MatchesReference) {
  std::mt19937_64 rng(20261213);
  EllipsoidPairStats all;
  for (const double ar : kAspectRatios) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    EllipsoidPairStats stats;
    Errors worst;
    int failures = 0, sign_failures = 0, ref_failures = 0, contacts = 0, broad_failures = 0;
    int swap_failures = 0;
    double swap_worst = 0;
    for (int i = 0; i < kPosesPerAspectRatio; ++i) {
      const Case c = random_case(e, e, rng);
      const EllipsoidPairContact k = ellipsoid_ellipsoid(e, c.pa, e, c.pb, nullptr, &stats);
      ASSERT_TRUE(std::isfinite(k.g.delta) && k.g.n.allFinite() && k.g.point.allFinite());
      const Errors err = compare(e, e, c, k);
      if (!err.ref_ok) ++ref_failures;
      if (!err.sign_ok) ++sign_failures;
      worst.delta = std::max(worst.delta, err.delta);
      worst.n = std::max(worst.n, err.n);
      worst.p = std::max(worst.p, err.p);
      if (err.delta > kTol || err.n > kTol || err.p > kTol) {
        if (++failures <= 5)
          ADD_FAILURE() << std::setprecision(17) << "AR " << ar << " case " << i << ": delta "
                        << err.delta << " n " << err.n << " p " << err.p << " kernel delta "
                        << k.g.delta << " fallback " << k.used_fallback;
      }
      const EllipsoidPairContact s = ellipsoid_ellipsoid(e, c.pb, e, c.pa);
      const double sw = std::max({std::abs(s.g.delta - k.g.delta), (s.g.n + k.g.n).cwiseAbs().maxCoeff(),
                                  (s.g.point - k.g.point).cwiseAbs().maxCoeff()}) / e.bounding_radius();
      swap_worst = std::max(swap_worst, sw);
      if (sw > kTol) ++swap_failures;
      if (k.g.delta > 0) {
        ++contacts;
        if (!ellipsoids_may_touch(e, c.pa, e, c.pb)) ++broad_failures;
      }
    }
    std::printf(
        "AR %5.2f: %d poses (%d in contact), worst error delta %.2e n %.2e p %.2e, swap %.2e; "
        "iterations mean %.2f max %d, fallbacks %llu, failures %llu\n",
        ar, kPosesPerAspectRatio, contacts, worst.delta, worst.n, worst.p, swap_worst,
        stats.mean_iterations(), stats.max_iterations,
        static_cast<unsigned long long>(stats.fallbacks),
        static_cast<unsigned long long>(stats.failures));
    EXPECT_EQ(failures, 0) << "AR " << ar;
    EXPECT_EQ(sign_failures, 0) << "AR " << ar;
    EXPECT_EQ(ref_failures, 0) << "AR " << ar;
    EXPECT_EQ(swap_failures, 0) << "AR " << ar;
    EXPECT_EQ(broad_failures, 0) << "AR " << ar;
    EXPECT_EQ(stats.failures, 0u) << "AR " << ar;
  }
}

TEST(KernelEllipsoidEllipsoid, MixedAndTriaxialMatchReference) {
  std::mt19937_64 rng(77);
  const std::vector<std::pair<ShapeDesc, ShapeDesc>> pairs = {
      {spheroid_from_aspect_ratio(0.1), spheroid_from_aspect_ratio(4)},
      {spheroid_from_aspect_ratio(4), spheroid_from_aspect_ratio(1)},
      {ShapeDesc{1.0, 0.6, 0.2}, ShapeDesc{0.3, 0.5, 0.1}}};
  EllipsoidPairStats stats;
  Errors worst;
  int failures = 0;
  for (const auto& [ea, eb] : pairs) {
    for (int i = 0; i < 5000; ++i) {
      const Case c = random_case(ea, eb, rng);
      const EllipsoidPairContact k = ellipsoid_ellipsoid(ea, c.pa, eb, c.pb, nullptr, &stats);
      const Errors err = compare(ea, eb, c, k);
      worst.delta = std::max(worst.delta, err.delta);
      worst.n = std::max(worst.n, err.n);
      worst.p = std::max(worst.p, err.p);
      if (!err.sign_ok || !err.ref_ok || err.delta > kTol || err.n > kTol || err.p > kTol)
        ++failures;
    }
  }
  std::printf("mixed/triaxial: worst delta %.2e n %.2e p %.2e; iterations mean %.2f max %d, "
              "fallbacks %llu, failures %llu\n",
              worst.delta, worst.n, worst.p, stats.mean_iterations(), stats.max_iterations,
              static_cast<unsigned long long>(stats.fallbacks),
              static_cast<unsigned long long>(stats.failures));
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(stats.failures, 0u);
}

TEST(KernelEllipsoidEllipsoid, ReducesToSphereSphere) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0;
  for (int i = 0; i < 20000; ++i) {
    const double ra = 0.2 + u(rng), rb = 0.2 + u(rng);
    Pose pa{Vec3(6 * u(rng) - 3, 6 * u(rng) - 3, 6 * u(rng) - 3), random_rotation(rng)};
    const Vec3 dir = Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5).normalized();
    Pose pb{pa.x + dir * (ra + rb) * (1.6 * u(rng) + 0.01), random_rotation(rng)};
    const EllipsoidPairContact k =
        ellipsoid_ellipsoid(ShapeDesc{ra, ra, ra}, pa, ShapeDesc{rb, rb, rb}, pb);
    const ContactGeometry ref = sphere_sphere(Body{pa.x, ra}, Body{pb.x, rb});
    worst = std::max({worst, std::abs(k.g.delta - ref.delta), (k.g.n - ref.n).cwiseAbs().maxCoeff(),
                      (k.g.point - ref.point).cwiseAbs().maxCoeff()});
  }
  std::printf("sphere limit: worst difference from sphere_sphere %.2e\n", worst);
  EXPECT_LE(worst, 1e-14);
}

TEST(KernelEllipsoidEllipsoid, WarmStartSavesIterations) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> gauss;
  for (const double ar : {0.1, 0.5, 2.0, 4.0}) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    EllipsoidPairStats cold, warm;
    double worst = 0;
    for (int i = 0; i < 5000; ++i) {
      Case c = random_case(e, e, rng);
      const EllipsoidPairContact prev = ellipsoid_ellipsoid(e, c.pa, e, c.pb);
      // One time step later: B moved by ~1e-3 of its size and turned by ~1e-3 rad.
      c.pb.x += 1e-3 * Vec3(gauss(rng), gauss(rng), gauss(rng));
      c.pb.q = (c.pb.q * Eigen::Quaterniond(1.0, 5e-4 * gauss(rng), 5e-4 * gauss(rng),
                                            5e-4 * gauss(rng)))
                   .normalized();
      const EllipsoidPairContact kc = ellipsoid_ellipsoid(e, c.pa, e, c.pb, nullptr, &cold);
      const EllipsoidPairContact kw = ellipsoid_ellipsoid(e, c.pa, e, c.pb, &prev.midway, &warm);
      worst = std::max({worst, std::abs(kc.g.delta - kw.g.delta),
                        (kc.g.n - kw.g.n).cwiseAbs().maxCoeff()});
    }
    std::printf("AR %.1f warm start: iterations mean %.2f (cold %.2f), max %d (cold %d), "
                "fallbacks %llu (cold %llu), cold/warm difference %.1e\n",
                ar, warm.mean_iterations(), cold.mean_iterations(), warm.max_iterations,
                cold.max_iterations, static_cast<unsigned long long>(warm.fallbacks),
                static_cast<unsigned long long>(cold.fallbacks), worst);
    EXPECT_LT(warm.mean_iterations(), cold.mean_iterations());
    EXPECT_EQ(warm.failures + cold.failures, 0u);
    EXPECT_LE(worst, 1e-10);
  }
}

// The solver settings (contact.solver_tolerance, contact.solver_max_iterations) are honoured: a
// cap of one iteration sends every cold solve to the bracketed fallback, which still finds the
// default solve's contact; a loose tolerance stops Newton earlier, with an overlap error bounded by
// the quadratic convergence it relies on (error ~ (tolerance L)^2 / L per step) and far below 1e-6
// of the overlap, and no tighter tolerance than the default changes the result beyond round-off.
// The batched midway points (SpheroidPairs, the drum's spheroid-spheroid pass), warm-started as
// in the drum from the solve one small step earlier (and every tenth from the centres' midpoint, a
// poor start): every lane the batch keeps agrees with the long-double reference to 1e-9 and with
// ellipsoid_ellipsoid from the same start to rounding (1e-12), with as many iterations; the lanes
// it leaves to the scalar kernel are the ones whose full Newton steps stall.
TEST(KernelEllipsoidEllipsoid, SpheroidBatchMatchesReference) {
  std::mt19937_64 rng(2027);
  std::normal_distribution<double> gauss;
  auto batch = std::make_unique<SpheroidPairs>();
  for (const double ar : kAspectRatios) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const double L = e.bounding_radius();
    std::vector<Case> cases;
    std::vector<Vec3> warm;
    for (int i = 0; i < 4000; ++i) {
      Case c = random_case(e, e, rng);
      const EllipsoidPairContact prev = ellipsoid_ellipsoid(e, c.pa, e, c.pb);
      c.pb.x += 1e-3 * Vec3(gauss(rng), gauss(rng), gauss(rng));
      c.pb.q = (c.pb.q * Eigen::Quaterniond(1.0, 5e-4 * gauss(rng), 5e-4 * gauss(rng), 5e-4 * gauss(rng))).normalized();
      cases.push_back(c);
      warm.push_back(i % 10 == 9 ? Vec3(0.5 * (c.pa.x + c.pb.x)) : prev.midway);
    }
    int failures = 0, mismatches = 0, left = 0, iteration_mismatches = 0;
    double worst = 0, worst_kernel = 0;
    for (std::size_t i0 = 0; i0 < cases.size(); i0 += SpheroidPairs::kCapacity) {
      const std::size_t i1 = std::min(cases.size(), i0 + SpheroidPairs::kCapacity);
      batch->clear();
      for (std::size_t i = i0; i < i1; ++i) {
        const Case& c = cases[i];
        batch->add(c.pb.x - c.pa.x, warm[i] - c.pa.x, spheroid_axis(c.pa.q), e.a, e.b, spheroid_axis(c.pb.q), e.a, e.b);
      }
      batch->solve();
      for (std::size_t i = i0; i < i1; ++i) {
        const int l = static_cast<int>(i - i0);
        const Case& c = cases[i];
        EllipsoidPairStats stats;
        const EllipsoidPairContact k = ellipsoid_ellipsoid(e, c.pa, e, c.pb, &warm[i], &stats);
        if (batch->scalar[l]) {
          ++left;
          continue;
        }
        EllipsoidPairContact b;
        b.g.delta = batch->delta[l];
        b.g.n = Vec3(batch->normal[0][l], batch->normal[1][l], batch->normal[2][l]);
        b.g.point = c.pa.x + Vec3(batch->point[0][l], batch->point[1][l], batch->point[2][l]);
        b.midway = c.pa.x + Vec3(batch->x[0][l], batch->x[1][l], batch->x[2][l]);
        const Errors err = compare(e, e, c, b);
        worst = std::max({worst, err.delta, err.n, err.p});
        if (!err.sign_ok || !err.ref_ok || err.delta > kTol || err.n > kTol || err.p > kTol) ++failures;
        const double diff = std::max({std::abs(k.g.delta - b.g.delta) / L, (k.g.n - b.g.n).cwiseAbs().maxCoeff(),
                                      (k.g.point - b.g.point).cwiseAbs().maxCoeff() / L,
                                      (k.midway - b.midway).cwiseAbs().maxCoeff() / L});
        worst_kernel = std::max(worst_kernel, diff);
        if (diff > 1e-12) ++mismatches;
        if (k.used_fallback || k.iterations != batch->iterations[l]) ++iteration_mismatches;
      }
    }
    std::printf("AR %5.2f: batch kept %zu of %zu (poor starts 1 in 10), worst error %.2e, against "
                "ellipsoid_ellipsoid %.2e\n",
                ar, cases.size() - static_cast<std::size_t>(left), cases.size(), worst, worst_kernel);
    EXPECT_EQ(failures, 0) << "AR " << ar;
    EXPECT_EQ(mismatches, 0) << "AR " << ar;
    EXPECT_EQ(iteration_mismatches, 0) << "AR " << ar;
  }
}

TEST(KernelEllipsoidEllipsoid, SolverSettingsAreHonoured) {
  std::mt19937_64 rng(23);
  for (const double ar : {0.2, 2.5}) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const double len = e.bounding_radius();
    EllipsoidPairStats def, capped, loose, tight;
    double err_capped = 0, err_loose = 0, err_tight = 0;
    int n = 0;
    while (n < 2000) {
      const Case c = random_case(e, e, rng);
      const EllipsoidPairContact ref = ellipsoid_ellipsoid(e, c.pa, e, c.pb, nullptr, &def);
      if (ref.g.delta <= 1e-3 * std::min({e.a, e.b, e.c})) continue;  // overlaps of at least 1e-3 of the smallest semi-axis
      ++n;
      const auto k1 = ellipsoid_ellipsoid(e, c.pa, e, c.pb, nullptr, &capped, SolverSettings{1e-8, 1});
      const auto kl = ellipsoid_ellipsoid(e, c.pa, e, c.pb, nullptr, &loose, SolverSettings{1e-3, 40});
      const auto kt = ellipsoid_ellipsoid(e, c.pa, e, c.pb, nullptr, &tight, SolverSettings{1e-12, 40});
      err_capped = std::max(err_capped, std::abs(k1.g.delta - ref.g.delta) / len);
      err_loose = std::max(err_loose, std::abs(kl.g.delta - ref.g.delta) / ref.g.delta);
      err_tight = std::max(err_tight, std::abs(kt.g.delta - ref.g.delta) / len);
    }
    std::printf("AR %.1f: iterations default %.2f, cap 1 %.2f (fallbacks %llu), tolerance 1e-3 %.2f, "
                "1e-12 %.2f; overlap errors cap 1 %.1e L, 1e-3 %.1e (relative), 1e-12 %.1e L\n",
                ar, def.mean_iterations(), capped.mean_iterations(),
                static_cast<unsigned long long>(capped.fallbacks), loose.mean_iterations(),
                tight.mean_iterations(), err_capped, err_loose, err_tight);
    EXPECT_EQ(capped.fallbacks, capped.calls);  // one iteration never converges from a cold start
    EXPECT_EQ(capped.failures + loose.failures + tight.failures, 0u);
    EXPECT_LT(err_capped, 1e-12);
    EXPECT_LT(loose.mean_iterations(), def.mean_iterations());
    EXPECT_LT(def.mean_iterations(), tight.mean_iterations());
    EXPECT_GT(err_loose, 0.0);  // it did stop earlier ...
    EXPECT_LT(err_loose, 1e-4);  // ... where Newton converges quadratically
    EXPECT_LT(err_tight, 1e-13);
  }
}

TEST(KernelEllipsoidEllipsoid, FallbackAndDegenerateInputs) {
  const ShapeDesc e = spheroid_from_aspect_ratio(4);
  Pose pa, pb;
  pb.x = Vec3(0.3, 0.2, 0.0);
  pb.q = Eigen::Quaterniond(Eigen::AngleAxisd(1.0, Vec3::UnitZ()));
  const EllipsoidPairContact ref = ellipsoid_ellipsoid(e, pa, e, pb);
  // A warm start far outside (or at A's centre) must still give the same contact.
  int fallbacks = 0;
  for (const Vec3& w : {Vec3(1e3, -1e3, 7.0), Vec3(0, 0, 0), Vec3(0.3, 0.2, 0.0), Vec3(NAN, 0, 0)}) {
    const EllipsoidPairContact k = ellipsoid_ellipsoid(e, pa, e, pb, &w);
    EXPECT_TRUE(k.ok);
    fallbacks += k.used_fallback;
    EXPECT_NEAR(k.g.delta, ref.g.delta, 1e-12);
    EXPECT_LE((k.g.n - ref.g.n).norm(), 1e-12);
  }
  EXPECT_GE(fallbacks, 1);  // at least the NaN warm start goes straight to the fallback
  // Coincident centres: finite, positive overlap.
  const EllipsoidPairContact k = ellipsoid_ellipsoid(e, pa, e, pa);
  EXPECT_TRUE(k.ok && std::isfinite(k.g.delta) && k.g.delta > 0);
  // Very far apart: finite, negative.
  pb.x = Vec3(1e6, 3, -2);
  const EllipsoidPairContact far = ellipsoid_ellipsoid(e, pa, e, pb);
  EXPECT_TRUE(far.ok && std::isfinite(far.g.delta) && far.g.delta < 0);
  ShapeDesc box{0.5, 0.5, 0.5, 4.0, 4.0};
  EXPECT_THROW(ellipsoid_ellipsoid(box, pa, e, pb), std::invalid_argument);
}

// The distance between two ellipsoids, independently of the kernel: for convex bodies A and B the
// set K = {x_B - x_A} has min_{k in K} n.k = n.(c_B - c_A) - h_A(n) - h_B(n) (h: support functions,
// centrally symmetric bodies), and the distance is the largest value of that over unit n when it
// is positive (the separating-plane duality); when the bodies overlap it is <= 0 for every n.
// The maximum of this concave function is found on a Fibonacci sphere of directions, then polished
// by a pattern search on the sphere, all in long double.
LD distance_reference(const BodyL& A, const BodyL& B) {
  const V3L d{B.c[0] - A.c[0], B.c[1] - A.c[1], B.c[2] - A.c[2]};
  const auto g = [&](const V3L& n) {
    V3L unused;
    return n[0] * d[0] + n[1] * d[1] + n[2] * d[2] - A.support(n, unused) - B.support(n, unused);
  };
  const auto unit = [](V3L v) {
    const LD l = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    for (LD& x : v) x /= l;
    return v;
  };
  constexpr int kDirections = 4000;
  V3L best{0, 0, 1};
  LD best_g = g(best);
  for (int k = 0; k < kDirections; ++k) {
    const LD z = 1 - (2 * k + 1) / LD(kDirections), rho = std::sqrt(1 - z * z);
    const LD phi = k * std::numbers::pi_v<LD> * (3 - std::sqrt(LD(5)));
    const V3L n{rho * std::cos(phi), rho * std::sin(phi), z};
    const LD v = g(n);
    if (v > best_g) best_g = v, best = n;
  }
  for (LD step = 0.05L; step > 1e-13L;) {
    // two tangent directions at `best`
    const V3L helper = std::fabs(best[0]) < 0.6L ? V3L{1, 0, 0} : V3L{0, 1, 0};
    V3L t1{best[1] * helper[2] - best[2] * helper[1], best[2] * helper[0] - best[0] * helper[2],
           best[0] * helper[1] - best[1] * helper[0]};
    t1 = unit(t1);
    const V3L t2{best[1] * t1[2] - best[2] * t1[1], best[2] * t1[0] - best[0] * t1[2],
                 best[0] * t1[1] - best[1] * t1[0]};
    bool moved = false;
    for (const auto& [a, b] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}, {1, 1}, {1, -1}, {-1, 1}, {-1, -1}}) {
      V3L n;
      for (int i = 0; i < 3; ++i) n[i] = best[i] + step * (a * t1[i] + b * t2[i]);
      n = unit(n);
      const LD v = g(n);
      if (v > best_g) best_g = v, best = n, moved = true;
    }
    if (!moved) step /= 2;
  }
  return best_g;
}

// The broad phase's gap bound never exceeds the distance between the bodies (the conservative
// advancement of the pair passes, pair_pass_impl.hpp, skips a pair until its bound is used up),
// and is 0 or less for overlapping ones; it is positive for many apart pairs (else it would save
// nothing).
TEST(KernelEllipsoidEllipsoid, GapBoundNeverExceedsTheDistance) {
  std::mt19937_64 rng(4242);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> gauss;
  for (const double ar : {0.1, 0.5, 2.5, 4.0}) {
    const ShapeDesc e = spheroid_from_aspect_ratio(ar);
    const double L = e.bounding_radius();
    tumbler::testing::GapBoundTally tally;
    for (int i = 0; i < 400; ++i) {
      Case c;
      c.pa.x = Vec3(6 * u(rng) - 3, 6 * u(rng) - 3, 6 * u(rng) - 3);
      c.pa.q = random_rotation(rng);
      c.pb.q = random_rotation(rng);
      const Vec3 dir = Vec3(gauss(rng), gauss(rng), gauss(rng)).normalized();
      const double target = -0.5 * e.c + 1.5 * L * u(rng);  // gap of the projections on dir
      c.pb.x = c.pa.x + dir * (support_d(e, c.pa, dir) + support_d(e, c.pb, dir) + target);
      const double bound = ellipsoids_gap_bound(e, c.pa, e, c.pb);
      tally.add(bound, double(std::max(LD(0), distance_reference(BodyL(e, c.pa), BodyL(e, c.pb)))), L);
    }
    tally.check(ar);
  }
  // Parallel needles side by side: the boxes' gap is the bodies' distance, 1 - 2 b.
  const ShapeDesc e = spheroid_from_aspect_ratio(4);
  Pose pa, pb;
  pb.x = Vec3(0, 1.0, 0);
  EXPECT_NEAR(ellipsoids_gap_bound(e, pa, e, pb), 1.0 - 2 * e.b, 1e-10);  // (less the slack)
}

TEST(KernelEllipsoidEllipsoid, BroadPhasePrunesFarPairs) {
  const ShapeDesc e = spheroid_from_aspect_ratio(4);  // a = 1.26, b = 0.315
  Pose pa, pb;
  pb.x = Vec3(0, 2.6, 0);
  EXPECT_FALSE(ellipsoids_may_touch(e, pa, e, pb));  // beyond the bounding spheres
  pb.x = Vec3(0, 1.0, 0);
  EXPECT_FALSE(ellipsoids_may_touch(e, pa, e, pb));  // parallel needles side by side: boxes apart
  EXPECT_TRUE(ellipsoids_may_touch(e, pa, e, pb, 0.5));
  pb.x = Vec3(0, 0.6, 0);
  EXPECT_TRUE(ellipsoids_may_touch(e, pa, e, pb));
  pb.x = Vec3(1.5, 1.5, 0);  // crossed needles: boxes apart only along an edge-edge axis
  pb.q = Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3::UnitY()));
  EXPECT_FALSE(ellipsoids_may_touch(e, pa, e, pb));
}

}  // namespace
