// The drum scene end to end in the library: insertion, settling, the kinematic wall.
#include "insertion.hpp"
#include "integrator.hpp"
#include "neighbor.hpp"
#include "scene.hpp"
#include "simulation.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

using namespace tumbler;

namespace {

// A small drum (R = 6, 80 + 80 spheres) so the tests run in seconds.
Scene small_drum(const std::string& seed = "5") {
  return parse_scene(builtin_drum_toml(), "<builtin:drum>",
                     {{"drum.radius", "6"}, {"drum.n_spheres", "80"}, {"drum.n_spheroids", "80"},
                      {"drum.rotations", "0.05"}, {"drum.output_rotations", "0.01"}, {"seed", seed}});
}

}  // namespace

TEST(Drum, InsertionPlacesEveryParticleInsideWithoutOverlap) {
  const Scene sc = small_drum();
  State s = sc.initial;
  insert_particles(sc.model, s);
  ASSERT_EQ(s.n_bulk, 160);
  ASSERT_EQ(s.n() - s.n_bulk, 12 * 75);  // round(2 pi 6 / 0.5) = 75 columns, 12 rows
  int per_species[2] = {0, 0};
  for (int p = 0; p < s.n_bulk; ++p) {
    ++per_species[s.species[p]];
    const double rho = std::hypot(s.x[p].x(), s.x[p].z());
    EXPECT_LT(rho, 6.0 - 0.25 - 0.5) << p;  // clear of the wall spheres
    EXPECT_GE(s.x[p].y(), 0.0);
    EXPECT_LT(s.x[p].y(), 6.0);
  }
  EXPECT_EQ(per_species[0], 80);
  EXPECT_EQ(per_species[1], 80);
  for (int i = 0; i < s.n_bulk; ++i)  // brute force over all pairs, nearest periodic image
    for (int j = i + 1; j < s.n(); ++j) {
      const double r = sc.model.species[s.species[i]].radius + sc.model.species[s.species[j]].radius;
      ASSERT_GE(min_image(sc.model.domain, s.x[i], s.x[j]).norm(), r) << i << " " << j;
    }
}

namespace {

// Inside test of a body (sphere or spheroid) at pose (x, q): the implicit function < 1.
bool inside(const Species& s, const Vec3& x, const Eigen::Quaterniond& q, const Vec3& p) {
  const Vec3 y = q.conjugate() * (p - x);
  const Vec3 ax = s.is_sphere() ? Vec3::Constant(s.radius) : s.semi_axes;
  return y.cwiseQuotient(ax).squaredNorm() < 1.0;
}

}  // namespace

// Spheroids of the most extreme aspect ratios, as dense as the paper's drum (R = 6, 150 + 150:
// 38 % of the space a disc's centre can reach at AR 0.1, against 30 % in the paper's). Random
// sequential addition jams below this fill for flat and long bodies, so the drum is filled in
// rounds of pouring: every particle gets placed, with a unit, uniformly random orientation, and
// no particle is placed overlapping another. The overlap check is independent of the kernels the
// insertion uses: 600 points on each new body's surface, none inside a neighbour.
TEST(Drum, PoursSpheroidsWithoutOverlapAtExtremeAspectRatios) {
  for (const char* ar : {"0.1", "4"}) {
    const Scene sc = parse_scene(builtin_drum_toml(), "<builtin:drum>",
                                 {{"drum.aspect_ratio", ar}, {"drum.radius", "6"}, {"drum.n_spheres", "150"},
                                  {"drum.n_spheroids", "150"}});
    Simulation sim(sc.model, sc.initial);
    sim.advance_stage();
    int checked_up_to = 0, spheroids = 0;
    long checked = 0;
    Vec3 mean_abs_axis = Vec3::Zero();  // of the spheroids as placed
    for (int step = 0; step < 200000; ++step) {
      const State& s = sim.state();
      for (int i = checked_up_to; i < s.n_bulk; ++i) {  // the particles of the last round
        const Species& si = sc.model.species[s.species[i]];
        const Vec3 ai = si.is_sphere() ? Vec3::Constant(si.radius) : si.semi_axes;
        EXPECT_NEAR(s.q[i].norm(), 1.0, 1e-12);
        if (s.species[i] == 1) ++spheroids, mean_abs_axis += (s.q[i] * Vec3::UnitX()).cwiseAbs();
        for (int j = 0; j < s.n(); ++j) {
          if (j == i) continue;
          const Species& sj = sc.model.species[s.species[j]];
          const Vec3 d = min_image(sc.model.domain, s.x[i], s.x[j]);
          if (d.norm() >= si.radius + sj.radius) continue;
          ++checked;
          for (int u = 0; u < 20; ++u)
            for (int v = 0; v < 30; ++v) {
              const double th = std::numbers::pi * (u + 0.5) / 20, ph = 2 * std::numbers::pi * v / 30;
              const Vec3 body(ai.x() * std::cos(th), ai.y() * std::sin(th) * std::cos(ph),
                              ai.z() * std::sin(th) * std::sin(ph));
              ASSERT_FALSE(inside(sj, s.x[i] + d, s.q[j], s.x[i] + s.q[i] * body)) << ar << ": " << i << " " << j;
            }
        }
      }
      checked_up_to = s.n_bulk;
      if (s.stage != Stage::Insert) break;
      sim.step();
      sim.advance_stage();
    }
    const State& s = sim.state();
    ASSERT_NE(s.stage, Stage::Insert) << ar;
    EXPECT_EQ(s.n_bulk, 300);
    std::printf("AR %s: %d rounds of pouring, %ld close pairs checked\n", ar, s.insert_rounds, checked);
    EXPECT_GT(checked, 100) << ar;  // bounding spheres meet often: the exact test did the work
    EXPECT_EQ(spheroids, 150);
    // Uniform orientations: E|u_k| = 1/2, standard error 0.29 / sqrt(150) = 0.024.
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(mean_abs_axis[k] / spheroids, 0.5, 0.075) << ar;
  }
}

TEST(Drum, InsertionDependsOnTheSeedOnly) {
  const Scene a = small_drum("5"), b = small_drum("5"), c = small_drum("6");
  State sa = a.initial, sb = b.initial, sc = c.initial;
  insert_particles(a.model, sa);
  insert_particles(b.model, sb);
  insert_particles(c.model, sc);
  for (int p = 0; p < sa.n_bulk; ++p) EXPECT_EQ(sa.x[p], sb.x[p]);
  EXPECT_NE(sa.x[0], sc.x[0]);
}

TEST(Drum, SettlesThenTurnsTheWallRigidly) {
  const Scene sc = small_drum();
  Simulation sim(sc.model, sc.initial);
  sim.advance_stage();
  while (sim.state().stage == Stage::Settle) {
    sim.step();
    sim.advance_stage();
  }
  ASSERT_EQ(sim.state().stage, Stage::Run);
  // Settled: calm, and every grain in the lower half, inside the drum.
  EXPECT_LT(sim.ke_per_particle_mgd(), sc.model.schedule.settle_ke);
  EXPECT_FALSE(sim.counters().settle_hit_max);
  for (int p = 0; p < sim.state().n_bulk; ++p) {
    EXPECT_LT(std::hypot(sim.state().x[p].x(), sim.state().x[p].z()), 6.0 - 0.25);
    EXPECT_LT(sim.state().x[p].z(), 0.0);
  }
  // Run for a while; the wall must sit exactly at R_y(omega t) x_ref with rigid-body velocity.
  const double t0 = sim.state().time, omega = sc.model.wall.omega;
  EXPECT_NEAR(omega, std::sqrt(0.01 / 6.0), 1e-15);
  for (int k = 0; k < 3000; ++k) sim.step();
  const State& s = sim.state();
  const double theta = omega * (s.time - t0);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(theta, Vec3::UnitY()).toRotationMatrix();
  double worst_x = 0, worst_v = 0;
  for (int p = s.n_bulk; p < s.n(); ++p) {
    const Vec3 expect = R * s.x_ref[p];
    worst_x = std::max(worst_x, (s.x[p] - expect).norm());
    worst_v = std::max(worst_v, (s.v[p] - omega * Vec3::UnitY().cross(expect)).norm());
    EXPECT_NEAR(s.v[p].norm(), omega * 6.0, 1e-12);
    EXPECT_EQ(s.w[p], Vec3(0, omega, 0));
  }
  EXPECT_LT(worst_x, 1e-12);
  EXPECT_LT(worst_v, 1e-12);
  // The bed is carried up on the side the bottom of the wall moves to (-x for omega > 0):
  // its centre of mass has moved to x < 0.
  double xc = 0;
  for (int p = 0; p < s.n_bulk; ++p) xc += s.x[p].x();
  EXPECT_LT(xc / s.n_bulk, -0.1);
}

// The list's skin and rebuild policy change when the list is rebuilt, never the pairs that touch:
// the pouring and settling drum (spheres only, whose contacts carry no solver warm start that list
// membership could change) ends bit-identical under half_skin, two_largest and a skin so thin that
// the list is rebuilt at every step (a reference that cannot miss a pair; it needs the contacts
// that separate by more than the skin within a step kept to their opening step, which the list
// once dropped). two_largest never rebuilds more often than half_skin.
TEST(Drum, RebuildPoliciesKeepEveryTouchingPair) {
  auto run = [](const std::string& rebuild, const std::string& skin) {
    const Scene sc = parse_scene(builtin_drum_toml(), "<builtin:drum>",
                                 {{"drum.radius", "6"}, {"drum.n_spheres", "80"}, {"drum.n_spheroids", "80"},
                                  {"time.rebuild", rebuild}, {"time.skin", skin}});
    Simulation sim(sc.model, sc.initial);
    sim.advance_stage();
    for (int k = 0; k < 3000; ++k) {
      sim.step();
      sim.advance_stage();
    }
    return std::make_pair(sim.state().x, sim.counters().list_builds);
  };
  const auto [x_half, builds_half] = run("half_skin", "0.1");
  const auto [x_two, builds_two] = run("two_largest", "0.1");
  const auto [x_ref, builds_ref] = run("half_skin", "1e-7");
  ASSERT_EQ(x_half.size(), x_ref.size());
  for (std::size_t p = 0; p < x_ref.size(); ++p) {
    EXPECT_EQ(x_half[p], x_ref[p]) << "particle " << p;
    EXPECT_EQ(x_two[p], x_ref[p]) << "particle " << p;
  }
  EXPECT_GT(builds_ref, 2500);  // the reference rebuilds at nearly every step
  EXPECT_LE(builds_two, builds_half);
  std::printf("list builds in 3000 steps: half_skin %lld, two_largest %lld, skin 1e-7 %lld\n",
              static_cast<long long>(builds_half), static_cast<long long>(builds_two),
              static_cast<long long>(builds_ref));
}
