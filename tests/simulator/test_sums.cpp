// The per-particle sums (forces.cpp accumulate()): the implicit correction of a sphere's and of a
// spheroid's dashpots against a dense solve of its 6 x 6 system built here from the pair results,
// and the batched solves' independence of the lane a particle takes and of the particles it is
// batched with.
#include "forces.hpp"
#include "neighbor.hpp"
#include "random.hpp"
#include "sim_fixtures.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cstring>
#include <random>
#include <vector>

using namespace tumbler;
using namespace tumbler::testing;

namespace {

constexpr int kBulk = 20;  // more than two batches of 8: lanes and batch partners vary

// The bulk: spheres, or spheroids of AR 2.5 (the same volume); the posts are fixed spheres.
Model scene(bool spheroids = false) {
  const Species bulk = spheroids ? spheroid("grain", 2.5, 0.5, 1.3) : sphere("ball", 0.5, 1.3);
  return box_model({bulk, sphere("post", 0.4, 1.0, true)}, law_from(0.1, 0.05, 0.5, 0.5), 1e-3, Vec3(-10, -10, -10),
                   Vec3(90, 10, 10), {false, false, false}, Vec3(0, 0, -9.81), 1.0);
}

// Fixed spheres touching bulk particle p: 3, or (varied) from 1 to 13, more than a spheroid batch
// stages per lane (SpheroidBatch::kStaged, 8) for some.
int posts_of(int p, bool varied) { return varied ? 1 + (5 * p) % 13 : 3; }

// kBulk bulk particles 4 apart along x, in random orientations, each touching posts_of(p) fixed spheres
// along the outward normals of random points of its surface (overlap 0.02), with random
// velocities; `reversed` numbers the same bulk particles backwards. The predicted velocities
// differ from the velocities by a random kick.
struct Scene {
  State state;
  Predicted pred;
};
Scene make(const Model& m, bool reversed, bool varied = false) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto random_vec = [&] { return Vec3(u(rng), u(rng), u(rng)); };
  std::vector<P> bulk(kBulk), posts;
  std::vector<Vec3> pv(kBulk), pw(kBulk);
  const Vec3 axes = m.species[0].axes();
  const double r_post = m.species[1].radius;
  for (int p = 0; p < kBulk; ++p) {
    const Vec3 x(4.0 * p, 0.0, 0.0);
    const Eigen::Quaterniond q = m.species[0].is_sphere() ? Eigen::Quaterniond::Identity() : random_rotation(rng);
    bulk[p] = {0, x, random_vec(), random_vec(), q};
    pv[p] = bulk[p].v + 0.1 * random_vec();
    pw[p] = bulk[p].w + 0.1 * random_vec();
    for (int c = 0; c < posts_of(p, varied); ++c) {
      const Vec3 foot = axes.cwiseProduct(random_vec().normalized());  // body frame, on the surface
      const Vec3 n = foot.cwiseQuotient(axes.cwiseProduct(axes)).normalized();
      posts.push_back({1, x + q * (foot + (r_post - 0.02) * n)});
    }
  }
  std::vector<P> ps;
  Scene s;
  for (int q = 0; q < kBulk; ++q) ps.push_back(bulk[reversed ? kBulk - 1 - q : q]);
  ps.insert(ps.end(), posts.begin(), posts.end());
  s.state = make_state(m, ps);
  for (int q = 0; q < kBulk; ++q) {
    s.pred.v.push_back(pv[reversed ? kBulk - 1 - q : q]);
    s.pred.w.push_back(pw[reversed ? kBulk - 1 - q : q]);
  }
  return s;
}

// Two evaluations (the second finds every contact touching, so its dashpots enter the damping
// matrices), then the sums.
struct Sums {
  PairForces pairs;
  ParticleForces particles;
};
Sums evaluate(const Model& m, Scene& s) {
  build_list(m, s.state);
  Sums out;
  const PairType type = m.species[0].is_sphere() ? PairType::SphereSphere : PairType::SphereSpheroid;
  for (int k = 0; k < 2; ++k) {
    bound_motion(m, s.state, out.pairs);
    compute_pair_forces(m, s.state, s.pred, type, nullptr, out.pairs);
  }
  PairIncidence inc;
  inc.build(s.state);
  accumulate(m, s.state, s.pred, inc, out.pairs, out.particles);
  return out;
}

Eigen::Matrix3d cross_matrix(const Vec3& b) {
  Eigen::Matrix3d c;
  c << 0, -b.z(), b.y(), b.z(), 0, -b.x(), -b.y(), b.x(), 0;
  return c;
}

// The dense reference for bulk particle p (inertia: its world-frame inertia tensor): the pair
// forces at the guess F and their torque T, and the correction (f_d, t_d) = D dx from
// (M + h D) dx = r, with D = sum J^T G J, J = [1, -[b]x], G = gt 1 + (gn - gt) n n^T built here
// from the pair records; every pair of p must be touching (counted in `touching`).
struct Dense {
  Vec3 F = Vec3::Zero(), T = Vec3::Zero(), f_d, t_d;
};
Dense dense_correction(const Model& m, const Scene& s, const Sums& r, int p, const Eigen::Matrix3d& inertia,
                       int& touching) {
  const Species& body = m.species[s.state.species[p]];
  const double h = 0.5 * m.dt;
  Dense out;
  Eigen::Matrix<double, 6, 6> D = Eigen::Matrix<double, 6, 6>::Zero();
  for (std::size_t k = 0; k < s.state.pairs.size(); ++k) {
    if (s.state.pairs[k].i != p) continue;
    EXPECT_EQ(r.pairs.state[k], kTouching);
    ++touching;
    const PairResult& q = r.pairs.result[k];
    const Vec3 b = r.pairs.branch(k, false, body);
    const auto [damp_n, damp_t] = r.pairs.dashpots[static_cast<std::size_t>(q.dashpots)];
    out.F += q.f_open;
    out.T += b.cross(q.f_open);
    Eigen::Matrix<double, 3, 6> J;
    J << Eigen::Matrix3d::Identity(), -cross_matrix(b);
    const Eigen::Matrix3d G = damp_t * Eigen::Matrix3d::Identity() + (damp_n - damp_t) * q.normal * q.normal.transpose();
    D += J.transpose() * G * J;
  }
  Eigen::Matrix<double, 6, 6> A = h * D;
  A.topLeftCorner<3, 3>().diagonal().array() += body.mass;
  A.bottomRightCorner<3, 3>() += inertia;
  Eigen::Matrix<double, 6, 1> rhs;
  rhs << body.mass * (s.state.v[p] - s.pred.v[p] + h * m.gravity) + h * out.F,
      inertia * (s.state.w[p] - s.pred.w[p]) + h * out.T;
  const Eigen::Matrix<double, 6, 1> x = A.fullPivLu().solve(rhs);
  out.f_d = (rhs.head<3>() - body.mass * x.head<3>()) / h;
  out.t_d = (rhs.tail<3>() - inertia * x.tail<3>()) / h;
  return out;
}
// The sums of p against the reference: F - f_d and T - t_d, both for closing and opening, to 1e-12;
// and the correction matters (over 1e-3 of the force and of the torque).
void expect_corrected(const Sums& r, int p, const Dense& d) {
  const double fs = d.F.norm() + d.f_d.norm(), ts = d.T.norm() + d.t_d.norm();
  EXPECT_GT(d.f_d.norm(), 1e-3 * d.F.norm()) << p;
  EXPECT_GT(d.t_d.norm(), 1e-3 * d.T.norm()) << p;
  EXPECT_LT((r.particles.f_close[p] - (d.F - d.f_d)).norm(), 1e-12 * fs) << p;
  EXPECT_LT((r.particles.f_open[p] - (d.F - d.f_d)).norm(), 1e-12 * fs) << p;
  EXPECT_LT((r.particles.t_close[p] - (d.T - d.t_d)).norm(), 1e-12 * ts) << p;
  EXPECT_LT((r.particles.t_open[p] - (d.T - d.t_d)).norm(), 1e-12 * ts) << p;
}

}  // namespace

TEST(Sums, SphereCorrectionSolvesItsDampedSystem) {
  const Model m = scene();
  Scene s = make(m, false);
  const Sums r = evaluate(m, s);
  const Species& ball = m.species[0];
  int touching = 0;
  for (int p = 0; p < kBulk; ++p) {
    for (std::size_t k = 0; k < s.state.pairs.size(); ++k) {
      if (s.state.pairs[k].i != p) continue;
      // The record's branch vectors and dashpots against the geometry and the law: the contact
      // point delta/2 inside each surface on the line of centres; a post is fixed (gammas x 1).
      const int j = s.state.pairs[k].j;
      const Species& post = m.species[s.state.species[j]];
      const Vec3 d = s.state.x[j] - s.state.x[p];
      const double delta = ball.radius + post.radius - d.norm();
      const Vec3 n = d.normalized(), b_i = (ball.radius - 0.5 * delta) * n, b_j = -(post.radius - 0.5 * delta) * n;
      ASSERT_LT((r.pairs.branch(k, false, ball) - b_i).norm(), 1e-14) << "pair " << k;
      ASSERT_LT((r.pairs.branch(k, true, post) - b_j).norm(), 1e-14) << "pair " << k;
      const ContactLaw& law = m.law(s.state.species[p], s.state.species[j]);
      const auto [damp_n, damp_t] = r.pairs.dashpots[static_cast<std::size_t>(r.pairs.result[k].dashpots)];
      ASSERT_EQ(damp_n, law.gamma_n);
      ASSERT_EQ(damp_t, law.gamma_t);
    }
    expect_corrected(r, p, dense_correction(m, s, r, p, ball.inertia * Eigen::Matrix3d::Identity(), touching));
  }
  EXPECT_EQ(touching, 3 * kBulk);
}

// The same bulk particles numbered backwards: each takes another lane among other partners, and
// its sums come out the same bit for bit.
void expect_lane_independent(const Model& m, bool varied = false) {
  Scene a = make(m, false, varied), b = make(m, true, varied);
  const Sums ra = evaluate(m, a), rb = evaluate(m, b);
  for (int p = 0; p < kBulk; ++p) {
    const int q = kBulk - 1 - p;
    ASSERT_EQ(a.state.x[p], b.state.x[q]);
    EXPECT_EQ(std::memcmp(&ra.particles.f_close[p], &rb.particles.f_close[q], sizeof(Vec3)), 0) << p;
    EXPECT_EQ(std::memcmp(&ra.particles.f_open[p], &rb.particles.f_open[q], sizeof(Vec3)), 0) << p;
    EXPECT_EQ(std::memcmp(&ra.particles.t_close[p], &rb.particles.t_close[q], sizeof(Vec3)), 0) << p;
    EXPECT_EQ(std::memcmp(&ra.particles.t_open[p], &rb.particles.t_open[q], sizeof(Vec3)), 0) << p;
  }
}

TEST(Sums, SphereResultDoesNotDependOnItsLaneOrBatch) { expect_lane_independent(scene()); }

// A spheroid's correction (SpheroidBatch) against the dense solve, with its world-frame inertia
// R diag(I_body) R^T and the branch vectors of the pair records.
// (varied: from 1 to 13 contacts per spheroid, so that some lanes' staged contacts are summed
// while others' particles are still being gathered)
void expect_spheroids_corrected(bool varied) {
  const Model m = scene(true);
  Scene s = make(m, false, varied);
  const Sums r = evaluate(m, s);
  int touching = 0, expected = 0;
  for (int p = 0; p < kBulk; ++p) {
    const Eigen::Matrix3d R = s.state.q[p].toRotationMatrix();
    expect_corrected(r, p, dense_correction(m, s, r, p, R * m.species[0].inertia_body.asDiagonal() * R.transpose(),
                                            touching));
    expected += posts_of(p, varied);
  }
  EXPECT_EQ(touching, expected);
}

TEST(Sums, SpheroidCorrectionSolvesItsDampedSystem) { expect_spheroids_corrected(false); }
TEST(Sums, SpheroidCorrectionHoldsForManyContacts) { expect_spheroids_corrected(true); }

TEST(Sums, SpheroidResultDoesNotDependOnItsLaneOrBatch) {
  expect_lane_independent(scene(true));
  expect_lane_independent(scene(true), true);
}
