// Many-step dynamics against conservation laws and textbook results.
#include "insertion.hpp"
#include "integrator.hpp"
#include "neighbor.hpp"
#include "sim_fixtures.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>

using namespace tumbler;
using namespace tumbler::testing;

// A sphere launched sliding without spin on a plane (a fixed sphere of radius 1e6) slides while
// Coulomb friction mu m g decelerates it and spins it up, and rolls from t = 2 v0 / (7 mu g) on,
// at 5/7 of its launch speed (e.g. Brilliantov & Poeschel, Kinetic Theory of Granular Gases).
TEST(Rolling, SlidingSphereEndsRollingAtFiveSevenths) {
  const double e = 0.1, tc = 0.05, mu = 0.5, g = 1.0, v0 = 1.0, big = 1e6;
  const ContactLaw law = law_from(e, tc, 0.5, mu);
  Model m = box_model({sphere("ball", 0.5, 1.0), sphere("plane", big, 1.0, true)}, law, tc / 50,
                      Vec3(-10, -10, -10), Vec3(10, 10, 10), {false, false, false}, Vec3(0, 0, -g), 4.0);
  const double rest = 1.0 * g / law.kn;  // static overlap under gravity (mass 1, wall: m_eff = m)
  State s = make_state(m, {{0, Vec3(-1, 0, 0.5 - rest), Vec3(v0, 0, 0)}, {1, Vec3(0, 0, -big)}});
  Simulation sim(m, s);
  sim.advance_stage();
  const double t_roll = 2.0 * v0 / (7.0 * mu * g);
  double vx_at_half = 0;
  while (sim.state().time < 3.0) {
    sim.step();
    if (vx_at_half == 0 && sim.state().time >= 0.5 * t_roll) vx_at_half = sim.state().v[0].x();
  }
  const State& st = sim.state();
  std::printf("rolling: v at t_roll/2 %+.3e from v0 - mu g t; end v/v0 %+.3e from 5/7; w r - v %+.2e; v_z %.1e\n",
              vx_at_half - (v0 - mu * g * 0.5 * t_roll), st.v[0].x() / v0 - 5.0 / 7.0, st.w[0].y() * 0.5 - st.v[0].x(),
              st.v[0].z());
  // sliding phase: v = v0 - mu g t
  EXPECT_NEAR(vx_at_half, v0 - mu * g * 0.5 * t_roll, 2e-3);
  EXPECT_NEAR(st.v[0].x() / v0, 5.0 / 7.0, 1e-3);
  EXPECT_NEAR(st.w[0].y() * 0.5, st.v[0].x(), 1e-3);  // rolling: v = omega r
  EXPECT_NEAR(st.v[0].z(), 0.0, 1e-5);  // the plane curves: x v / R ~ 2e-6
}

namespace {

Vec3 momentum(const Model& m, const State& s) {
  Vec3 p = Vec3::Zero();
  for (int i = 0; i < s.n_bulk; ++i) p += m.species[s.species[i]].mass * s.v[i];
  return p;
}

}  // namespace

// e = 1, mu = 0: a periodic box of spheres (two sizes) conserves energy and momentum.
TEST(ElasticGas, ConservesEnergyAndMomentumOver1e5Steps) {
  const double tc = 0.05;
  ContactLaw law = law_from(1.0, tc, 0.5, 0.0);
  ASSERT_EQ(law.gamma_n, 0.0);
  Model m = box_model({sphere("small", 0.5, 1.0), sphere("large", 0.7, 2.744)}, law, tc / 50, Vec3(0, 0, 0),
                      Vec3(8, 8, 8), {true, true, true}, Vec3::Zero(), 100.0);
  m.schedule.insert_count = {120, 60};
  m.schedule.insert_speed = 1.0;
  m.seed = 3;
  State s;
  Simulation sim(m, s);
  sim.advance_stage();
  const double e0 = total_energy(sim.model(), sim.state());
  const Vec3 p0 = momentum(sim.model(), sim.state());
  double worst = 0.0;
  long collisions_seen = 0;
  for (int k = 1; k <= 100000; ++k) {
    sim.step();
    collisions_seen += sim.counters().contacts_last;
    if (k % 500 == 0) worst = std::max(worst, std::abs(total_energy(sim.model(), sim.state()) / e0 - 1.0));
  }
  const Vec3 p1 = momentum(sim.model(), sim.state());
  std::printf("elastic gas: worst |E/E0 - 1| = %.2e, contact-steps %ld, |dP| = %.2e\n", worst,
              collisions_seen, (p1 - p0).norm());
  EXPECT_GT(collisions_seen, 100000);  // the gas really collides
  EXPECT_LT(worst, 2e-3);              // Verlet's bounded energy error, O((omega dt)^2)
  EXPECT_LT((p1 - p0).norm(), 1e-11 * 180);
}

// An impact far beyond what the contact stiffness can hold (delta_max = v sqrt(m_eff / k_n) ~ 0.77 r
// at v = 30 per sphere) trips the overlap guard instead of letting the spheres pass through.
// A sphere squeezed between two fixed spheres (e = 1, mu = 0, no gravity) oscillates at
// omega = pi / t_c. Velocity Verlet is stable for omega dt < 2; at omega dt = 2.0002 the
// oscillation grows by x1.02 per step, slowly enough that the overlaps stay small (~3 % of the
// radius after 100 steps, far below time.max_overlap = 0.3) while the energy grows x50. The energy
// guard must stop it at the first check (step 100); the same scene at dt = t_c/50 must run clean.
TEST(Stability, EnergyGrowingWithoutInputStopsTheRun) {
  const double tc = 0.05, squeeze = 0.01, offset = 0.001;
  auto run = [&](double dt, int steps) {
    Model m = box_model({sphere("a", 0.5, 1.0), sphere("wall", 0.5, 1.0, true)}, law_from(1.0, tc, 0.5, 0.0), dt,
                        Vec3(-5, -5, -5), Vec3(5, 5, 5), {false, false, false}, Vec3::Zero(), 1e3);
    State s = make_state(m, {{0, Vec3(offset, 0, 0)}, {1, Vec3(-(1.0 - squeeze), 0, 0)}, {1, Vec3(1.0 - squeeze, 0, 0)}});
    Simulation sim(m, s);
    sim.advance_stage();
    int k = 0;
    for (; k < steps && sim.failure().empty(); ++k) sim.step();
    return std::make_pair(k, sim.failure());
  };
  const auto [steps_unstable, why] = run(2.0002 * tc / std::numbers::pi, 1000);
  EXPECT_EQ(steps_unstable, 100) << why;
  EXPECT_NE(why.find("mechanical energy rose"), std::string::npos) << why;
  EXPECT_EQ(why.find("overlap"), std::string::npos) << why;  // the energy guard, not the overlap guard
  const auto [steps_stable, fine] = run(tc / 50, 20000);
  EXPECT_EQ(steps_stable, 20000);
  EXPECT_TRUE(fine.empty()) << fine;
}

TEST(Stability, OverlapBeyondTheBoundStopsTheRun) {
  const double tc = 0.05;
  Model m = box_model({sphere("a", 0.5, 1.0)}, law_from(0.5, tc, 0.5, 0.5), tc / 50, Vec3(-5, -5, -5),
                      Vec3(5, 5, 5), {false, false, false}, Vec3::Zero(), 1.0);
  ASSERT_DOUBLE_EQ(m.max_overlap, 0.3);
  State s = make_state(m, {{0, Vec3(-0.6, 0, 0), Vec3(30, 0, 0)}, {0, Vec3(0.6, 0, 0), Vec3(-30, 0, 0)}});
  Simulation sim(m, s);
  sim.advance_stage();
  for (int k = 0; k < 200 && sim.failure().empty(); ++k) sim.step();
  EXPECT_NE(sim.failure().find("max_overlap"), std::string::npos) << sim.failure();
  // and names the pair, with positions and orientations to reproduce it
  EXPECT_NE(sim.failure().find("between particles 0 (a) at [-"), std::string::npos) << sim.failure();
  EXPECT_NE(sim.failure().find("and 1 (a) at ["), std::string::npos) << sim.failure();
  // a gentle collision does not trip it
  State calm = make_state(m, {{0, Vec3(-0.6, 0, 0), Vec3(1, 0, 0)}, {0, Vec3(0.6, 0, 0), Vec3(-1, 0, 0)}});
  Simulation ok(m, calm);
  ok.advance_stage();
  for (int k = 0; k < 200; ++k) ok.step();
  EXPECT_TRUE(ok.failure().empty()) << ok.failure();
}

// e = 0.1, mu = 0.5, spheres and spheroids (AR 2.5, 0.4) in a periodic box without gravity: a
// cooling gas whose collisions are damped, 20 time units. The pair forces are equal and opposite,
// but the implicit dashpots' correction (forces.cpp accumulate(): one Newton step per particle
// with its own damping matrix, doubled between free bodies) is not pairwise, so the total momentum
// is not kept to round-off (it was until 2026-12-13). It changes by the Newton step's residual,
// second order in dt: measured largest |P - P0| / sum m |v0| 2.5e-4 at t_c/50, 3.9e-5 at t_c/100
// (7.9e-4 at t_c/25, 1.3e-5 at t_c/200).
TEST(DampedGas, MomentumChangesOnlyAtSecondOrderInDt) {
  const double tc = 0.05;
  auto run = [&](double dt) {
    Model m = box_model({sphere("ball", 0.5, 1.0), spheroid("rod", 2.5, 0.5, 1.0), spheroid("disc", 0.4, 0.5, 1.0)},
                        law_from(0.1, tc, 0.5, 0.5), dt, Vec3(0, 0, 0), Vec3(7, 7, 7), {true, true, true},
                        Vec3::Zero(), 100.0);
    m.schedule.insert_count = {40, 40, 40};
    m.schedule.insert_speed = 1.0;
    m.seed = 11;
    Simulation sim(m, State{});
    sim.advance_stage();
    double scale = 0.0;  // sum m |v| at the start
    for (int i = 0; i < sim.state().n_bulk; ++i)
      scale += m.species[sim.state().species[i]].mass * sim.state().v[i].norm();
    const double ke0 = kinetic_energy(sim.model(), sim.state());
    const Vec3 p0 = momentum(sim.model(), sim.state());
    double worst = 0.0;
    long contact_steps = 0;
    for (int k = 1; k <= static_cast<int>(std::lround(20.0 / dt)); ++k) {
      sim.step();
      contact_steps += sim.counters().contacts_last;
      worst = std::max(worst, (momentum(sim.model(), sim.state()) - p0).norm() / scale);
    }
    std::printf("damped gas at t_c/%.0f: contact-steps %ld, KE at the end %.2e of the start, largest |P - P0| / "
                "sum m|v0| %.2e\n", tc / dt, contact_steps, kinetic_energy(sim.model(), sim.state()) / ke0, worst);
    EXPECT_GT(contact_steps, 20000);
    EXPECT_TRUE(sim.failure().empty()) << sim.failure();
    return worst;
  };
  EXPECT_LT(run(tc / 50), 1e-3);
  EXPECT_LT(run(tc / 100), 2.5e-4);
}
