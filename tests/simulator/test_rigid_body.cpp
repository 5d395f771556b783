// Torque-free rotation of a symmetric top against its analytic solution (e.g. Landau & Lifshitz,
// Mechanics §33): the symmetry axis e3 precesses about the fixed angular momentum L at
// Omega_p = |L| / I_perp, keeping a fixed angle with L; energy and L are conserved.
#include "rigid_body.hpp"
#include "shape_inertia_fixture.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

using namespace tumbler;

namespace {

struct TopResult {
  double precession_error;  // |measured angle - Omega_p T| / (Omega_p T)
  double nutation;          // largest change of the angle between e_sym and L (rad)
  double energy_drift;      // largest |E/E0 - 1|
  double momentum_drift;    // largest |L - L0| / |L0| (world frame)
};

using FreeRotation = void (*)(Quat&, const Vec3&, const Vec3&, double);

// A prolate spheroid (AR = 2.5 of the paper): symmetry axis = body x. `rotate`: the free
// rotation of each step (rotation_step's, exact for this top, or the splitting).
TopResult spin_top(double dt, long steps, FreeRotation rotate = nullptr) {
  const double ar = 2.5, m = 1.0;
  const double a = std::pow(ar, 2.0 / 3.0) / 2.0, b = std::pow(ar, -1.0 / 3.0) / 2.0;
  const Vec3 inertia = tumbler::testing::spheroid_inertia(m, a, b);  // (I_sym, I_perp, I_perp)
  // Spin mostly about the symmetry axis, tilted by 0.4 rad: L not along a principal axis.
  Quat q(Eigen::AngleAxisd(0.4, Vec3::UnitY()));
  const Vec3 w_body(3.0, 0.7, 0.0);
  Vec3 L = q * Vec3(inertia.x() * w_body.x(), inertia.y() * w_body.y(), inertia.z() * w_body.z());
  const Vec3 L0 = L;
  const double E0 = rotational_energy(q, inertia, L);
  const Vec3 l_hat = L0.normalized();
  const double omega_p = L0.norm() / inertia.y();

  auto axis = [&] { return (q * Vec3::UnitX()).eval(); };
  // Angle of the symmetry axis around L, unwrapped, in a frame (u, v) perpendicular to L.
  const Vec3 u = (axis() - axis().dot(l_hat) * l_hat).normalized(), v = l_hat.cross(u);
  const double cone0 = std::acos(axis().dot(l_hat));
  double phase = 0, last = 0, nutation = 0, e_drift = 0, l_drift = 0;
  for (long k = 0; k < steps; ++k) {
    if (rotate) rotate(q, inertia, L, dt);
    else rotation_step(q, L, inertia, Vec3::Zero(), dt);
    const Vec3 e = axis();
    const double ang = std::atan2(e.dot(v), e.dot(u));
    double d = ang - last;
    if (d > std::numbers::pi) d -= 2 * std::numbers::pi;
    if (d < -std::numbers::pi) d += 2 * std::numbers::pi;
    phase += d;
    last = ang;
    nutation = std::max(nutation, std::abs(std::acos(std::clamp(e.dot(l_hat), -1.0, 1.0)) - cone0));
    e_drift = std::max(e_drift, std::abs(rotational_energy(q, inertia, L) / E0 - 1.0));
    l_drift = std::max(l_drift, (L - L0).norm() / L0.norm());
  }
  const double expect = omega_p * dt * static_cast<double>(steps);
  return {std::abs(phase - expect) / expect, nutation, e_drift, l_drift};
}

}  // namespace

TEST(RigidBody, SymmetricTopPrecessesAtAnalyticRate) {
  // The spheroid is a symmetric top, whose free rotation is exact: what is left is round-off.
  ASSERT_EQ(symmetry_axis(tumbler::testing::spheroid_inertia(1.0, 0.9, 0.4)), 0);
  const TopResult r = spin_top(1e-3, 100000);
  std::printf("top, dt = 1e-3, 1e5 steps: precession error %.2e, nutation %.2e rad, |dE/E| %.2e, |dL/L| %.2e\n",
              r.precession_error, r.nutation, r.energy_drift, r.momentum_drift);
  EXPECT_LT(r.precession_error, 1e-11);
  EXPECT_LT(r.nutation, 1e-11);  // the cone angle stays fixed
  EXPECT_LT(r.energy_drift, 1e-12);
  EXPECT_LT(r.momentum_drift, 1e-12);  // torque free: L is untouched up to round-off
}

TEST(RigidBody, DriftsTopPrecessesAtAnalyticRate) {
  // The drift's form of the same exact rotation (free_rotation_top), on the same top.
  const TopResult r = spin_top(1e-3, 100000, [](Quat& q, const Vec3& inertia, const Vec3& L, double dt) {
    free_rotation_top(q, TopInertia(inertia), L, dt);
  });
  std::printf("drift's top, dt = 1e-3, 1e5 steps: precession error %.2e, nutation %.2e rad, |dE/E| %.2e\n",
              r.precession_error, r.nutation, r.energy_drift);
  EXPECT_LT(r.precession_error, 1e-11);
  EXPECT_LT(r.nutation, 1e-11);
  EXPECT_LT(r.energy_drift, 1e-12);
  EXPECT_LT(r.momentum_drift, 1e-12);
}

TEST(RigidBody, SplittingPrecessesAtSecondOrderInDt) {
  // The splitting (for bodies with three different moments) on the same top: the analytic rate
  // to O(dt^2), energy bounded.
  const TopResult r = spin_top(1e-3, 100000, free_rotation_splitting);
  std::printf("splitting, dt = 1e-3, 1e5 steps: precession error %.2e, nutation %.2e rad, |dE/E| %.2e\n",
              r.precession_error, r.nutation, r.energy_drift);
  EXPECT_LT(r.precession_error, 1e-6);
  EXPECT_LT(r.nutation, 1e-6);
  EXPECT_LT(r.energy_drift, 1e-6);  // bounded, no drift (symplectic)
  EXPECT_LT(r.momentum_drift, 1e-12);
  const TopResult coarse = spin_top(4e-3, 25000, free_rotation_splitting),
                  fine = spin_top(2e-3, 50000, free_rotation_splitting);
  EXPECT_GT(coarse.precession_error / fine.precession_error, 3.0);
  EXPECT_LT(coarse.precession_error / fine.precession_error, 5.0);
}

TEST(RigidBody, AsymmetricBodyKeepsEnergyAndAngularMomentum) {
  // Three different moments: free_rotation takes the splitting. Spun near its largest axis (a
  // stable spin) with a tilt, torque free for 1e5 steps: |L| and L exact to round-off, energy
  // bounded; and the motion converges at second order (differences of the orientation at T
  // between dt, dt/2 and dt/4 shrink 4x).
  const Vec3 inertia(0.1, 0.2, 0.3);
  ASSERT_EQ(symmetry_axis(inertia), -1);
  auto run = [&](double dt, long steps, double* e_drift) {
    Quat q(Eigen::AngleAxisd(0.3, Vec3(1.0, 1.0, 0.0).normalized()));
    const Vec3 L0 = q * Vec3(0.1 * 0.5, 0.2 * 0.4, 0.3 * 4.0);
    Vec3 L = L0;
    const double e0 = rotational_energy(q, inertia, L);
    double drift = 0.0;
    for (long k = 0; k < steps; ++k) {
      rotation_step(q, L, inertia, Vec3::Zero(), dt);
      drift = std::max(drift, std::abs(rotational_energy(q, inertia, L) / e0 - 1.0));
    }
    EXPECT_LT((L - L0).norm() / L0.norm(), 1e-12);
    if (e_drift) *e_drift = drift;
    return q;
  };
  double drift = 0.0;
  run(1e-3, 100000, &drift);
  std::printf("asymmetric body, dt = 1e-3, 1e5 steps: |dE/E| %.2e\n", drift);
  EXPECT_LT(drift, 1e-5);
  const Quat a = run(4e-3, 250, nullptr), b = run(2e-3, 500, nullptr), c = run(1e-3, 1000, nullptr);
  const double ab = a.angularDistance(b), bc = b.angularDistance(c);
  std::printf("orientation at t = 1: |q(dt) - q(dt/2)| %.2e, |q(dt/2) - q(dt/4)| %.2e rad\n", ab, bc);
  EXPECT_GT(ab / bc, 3.0);
  EXPECT_LT(ab / bc, 5.0);
}

TEST(RigidBody, TorqueChangesAngularMomentumByItsImpulse) {
  const Vec3 inertia(0.1, 0.2, 0.3);
  Quat q = Quat::Identity();
  Vec3 L = Vec3::Zero();
  const Vec3 T(0.0, 0.0, 2.0);
  for (int k = 0; k < 1000; ++k) rotation_step(q, L, inertia, T, 1e-3);
  EXPECT_NEAR((L - Vec3(0, 0, 2.0)).norm(), 0.0, 1e-12);
  // spun up about its body z axis from rest: turned by (1/2) (T/I) t^2
  const double angle = 2.0 * std::atan2(q.z(), q.w());
  EXPECT_NEAR(angle, 0.5 * (2.0 / 0.3) * 1.0, 1e-5);
}

// The spheroid's shortcuts against the general forms: TopInertia's products against
// R diag(I) R^T and its inverse (random orientations, a prolate and an oblate top), sin_cos's
// series against libm for the small angles of a step and libm itself beyond them.
TEST(RigidBody, SymmetricTopShortcutsMatchTheGeneralForms) {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> g;
  for (const Vec3& inertia : {Vec3(0.2, 0.7, 0.7), Vec3(0.9, 0.5, 0.5)}) {
    for (int k = 0; k < 1000; ++k) {
      const Quat q = Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
      const Vec3 v(g(rng), g(rng), g(rng));
      const Eigen::Matrix3d R = q.toRotationMatrix();
      const Eigen::Matrix3d I = R * inertia.asDiagonal() * R.transpose();
      const TopInertia top(inertia);
      const Vec3 u = spheroid_axis(q);
      const Eigen::Matrix3d I_inv = R * inertia.cwiseInverse().asDiagonal() * R.transpose();
      EXPECT_LT((top.times(u, v) - I * v).norm(), 1e-14 * v.norm()) << k;  // (a few ulps)
      EXPECT_LT((top.inverse_times(u, v) - I_inv * v).norm(), 5e-14 * v.norm()) << k;
    }
  }
  std::uniform_real_distribution<double> u(-0.03125, 0.03125);
  for (int k = 0; k < 100000; ++k) {
    const double x = k == 0 ? 0.0 : k == 1 ? 1e-300 : u(rng);
    double s, c;
    sin_cos(x, s, c);
    EXPECT_LE(std::abs(s - std::sin(x)), 2.3e-16 * std::abs(std::sin(x))) << x;
    EXPECT_LE(std::abs(c - std::cos(x)), 2.3e-16) << x;
  }
  for (const double x : {0.03125, -0.5, 2.0, 100.0}) {
    double s, c;
    sin_cos(x, s, c);
    EXPECT_EQ(s, std::sin(x));
    EXPECT_EQ(c, std::cos(x));
  }
}

// The drift's scalar forms (turn_by, free_rotation_top) against the general ones (AngleAxis,
// free_rotation_symmetric) on random states: prolate and oblate tops,
// turns within a step's (the series) and far beyond it (libm), L = 0.
TEST(RigidBody, TopDriftMatchesTheGeneralForms) {
  std::mt19937_64 rng(47);
  std::normal_distribution<double> g;
  long series = 0, libm = 0;
  for (const Vec3& inertia : {Vec3(0.2, 0.7, 0.7), Vec3(0.9, 0.5, 0.5)}) {
    const TopInertia top(inertia);
    for (int k = 0; k < 20000; ++k) {
      const Quat q0 = Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
      const Vec3 v(g(rng), g(rng), g(rng));
      // |w| dt from 1e-6 to 10 rad
      const double scale = std::pow(10.0, -6.0 + 7.0 * static_cast<double>(k % 100) / 99.0);
      const Vec3 r = scale * Vec3(g(rng), g(rng), g(rng));
      Quat turned = q0, reference = (Quat(Eigen::AngleAxisd(r.norm(), r.normalized())) * q0);
      turn_by(turned, r);
      EXPECT_LT((turned.coeffs() - reference.coeffs()).norm(), 1e-15) << k;
      const double dt = 1e-3;
      const Vec3 L = k % 1000 == 0 ? Vec3::Zero() : Vec3(scale / dt * inertia.y() * v);
      Quat fast = q0, slow = q0;
      free_rotation_top(fast, top, L, dt);
      free_rotation_symmetric(0, slow, inertia, L, dt);
      // (the angles' round-off: a few ulps of the angle)
      const double angle = L.norm() * dt / inertia.y() + std::abs(spheroid_axis(q0).dot(L)) * dt / inertia.x();
      EXPECT_LT((fast.coeffs() - slow.coeffs()).norm(), 1e-15 * (1.0 + angle)) << k;
      EXPECT_NEAR(fast.norm(), 1.0, 1e-15) << k;
      (0.5 * L.norm() * dt / inertia.y() < kSeriesMax ? series : libm) += 1;
    }
  }
  EXPECT_GT(series, 10000);  // both branches taken
  EXPECT_GT(libm, 10000);
}
