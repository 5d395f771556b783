// Binary collisions and rolling against analytic results.
#include "contact.hpp"
#include "integrator.hpp"
#include "sim_fixtures.hpp"

#include <gtest/gtest.h>

#include <cmath>

using namespace tumbler;
using namespace tumbler::testing;

namespace {

struct Collision {
  double duration;     // between the free-flight extrapolations of first touch and separation
  double restitution;  // -(relative normal speed after) / (before)
};

// Analytic linear spring-dashpot collision for reduced mass m_eff: x'' = -(k x + g x')/m_eff.
Collision analytic(const ContactLaw& l, double m_eff) {
  const double w0sq = l.kn / m_eff, eta = l.gamma_n / (2.0 * m_eff);
  const double tc = std::numbers::pi / std::sqrt(w0sq - eta * eta);
  return {tc, std::exp(-eta * tc)};
}

// Head-on collision along x of sphere 0 (moving at +v0) with sphere 1 (moving at -v1, or fixed).
// Start a non-integer number of steps before contact so the touch falls inside a step.
Collision simulate(const Model& m, bool second_fixed, double v0, double v1, double phase) {
  const double gap0 = (3.0 + phase) * m.dt * (v0 + v1);
  State s = make_state(m, {{0, Vec3(-0.5 - 0.5 * gap0, 0, 0), Vec3(v0, 0, 0)},
                           {second_fixed ? 2 : 1, Vec3(0.5 + 0.5 * gap0, 0, 0), Vec3(-v1, 0, 0)}});
  if (second_fixed) {  // a fixed partner stays put: put the mover's whole gap on its side
    s.x[0].x() = -1.0 - gap0;
    s.x[1] = s.x_ref[1] = Vec3::Zero();
  }
  s.stage = Stage::Insert;
  Simulation sim(m, s);
  sim.advance_stage();
  auto gap = [&] {
    const State& st = sim.state();
    return (st.x[1] - st.x[0]).norm() - 1.0;
  };
  auto rel_speed = [&] {
    const State& st = sim.state();
    return st.v[0].x() - st.v[1].x();  // approach speed along x
  };
  const double u_in = rel_speed();
  const double t_touch = gap0 / u_in;  // free flight before contact is exact
  bool touched = false;
  for (int k = 0; k < 100000; ++k) {
    sim.step();
    const double g = gap();
    if (g < 0) touched = true;
    if (touched && g > 0) {
      sim.step();  // one more free-flight step: velocities are final
      const double u_out = rel_speed();
      const double t_sep = sim.state().time - gap() / (-u_out);
      return {t_sep - t_touch, -u_out / u_in};
    }
  }
  ADD_FAILURE() << "collision did not end";
  return {};
}

Model collision_model(double e, double steps_per_tc) {
  const double tc = 0.05;
  const ContactLaw law = law_from(e, tc, 0.5, 0.5);
  return box_model({sphere("a", 0.5, 1.0), sphere("b", 0.5, 1.0), sphere("wall", 0.5, 1.0, true)}, law,
                   tc / steps_per_tc, Vec3(-5, -5, -5), Vec3(5, 5, 5), {false, false, false},
                   Vec3::Zero(), 10.0);
}

// Relative errors in t_c and e over 20 phases of the touch within a step: the worst, and the
// spread of the e errors (largest minus smallest).
struct PhaseScan {
  double err_t = 0, err_e = 0, spread_e = 0;
};
PhaseScan scan_phases(double e, double steps_per_tc, bool fixed) {
  const Model m = collision_model(e, steps_per_tc);
  const Collision ref = analytic(m.law(0, 1), fixed ? 1.0 : 0.5);
  PhaseScan r;
  double lo = 1, hi = -1;
  for (int k = 0; k < 20; ++k) {
    const Collision c = simulate(m, fixed, 1.0, fixed ? 0.0 : 0.3, k / 20.0);
    const double de = c.restitution / ref.restitution - 1.0;
    r.err_t = std::max(r.err_t, std::abs(c.duration / ref.duration - 1.0));
    r.err_e = std::max(r.err_e, std::abs(de));
    lo = std::min(lo, de), hi = std::max(hi, de);
  }
  r.spread_e = hi - lo;
  return r;
}

}  // namespace

TEST(SphereKernel, GeometryOnLineOfCentres) {
  const ContactGeometry g = sphere_sphere({Vec3(0, 0, 0), 0.5}, {Vec3(0.9, 0, 0), 0.6});
  EXPECT_NEAR(g.delta, 0.2, 1e-15);
  EXPECT_NEAR((g.n - Vec3::UnitX()).norm(), 0.0, 1e-15);
  // contact point midway through the overlap: 0.5 - 0.1 from A, 0.6 - 0.1 from B
  EXPECT_NEAR(g.point.x(), 0.4, 1e-15);
  const ContactGeometry h = sphere_sphere({Vec3(0.9, 0, 0), 0.6}, {Vec3(0, 0, 0), 0.5});
  EXPECT_NEAR(h.delta, g.delta, 1e-15);
  EXPECT_NEAR((h.n + g.n).norm(), 0.0, 1e-15);
  EXPECT_NEAR((h.point - g.point).norm(), 0.0, 1e-15);
}

// Issue 2: 1e-3 at t_c/50 for every e, the paper's e = 0.1 (the strongest damping, gamma_n dt /
// m_eff ~ 0.09 per step) included. Measured worst over the phases (docs/contact-model.md): free
// t_c 5.7e-4, e 3.7e-4 at e = 0.1; 2.0e-4, 1.0e-4 at e = 0.5; fixed partner 2.2e-4, 6.8e-5 at
// e = 0.1. Verlet with the half-step velocity in the dashpot, as most DEM codes, misses e = 0.1 by
// 13 %.
namespace {
void expect_analytic_at_tc_over_50(bool fixed) {
  for (double e : {0.1, 0.5, 0.9}) {
    const PhaseScan r = scan_phases(e, 50, fixed);
    std::printf("e=%.1f %s: tc/50 err t_c %.2e e %.2e\n", e, fixed ? "fixed" : "free", r.err_t, r.err_e);
    EXPECT_LT(r.err_t, 1e-3) << "e = " << e;
    EXPECT_LT(r.err_e, 1e-3) << "e = " << e;
  }
}
}  // namespace

TEST(Collision, SphereSphereMatchesAnalyticAtTcOver50) { expect_analytic_at_tc_over_50(false); }

TEST(Collision, SphereFixedSphereMatchesAnalyticAtTcOver50) { expect_analytic_at_tc_over_50(true); }

TEST(Collision, SecondOrderAndIndependentOfWhereInAStepContactsOpenOrClose) {
  // The steps a contact closes or opens are integrated over the part of the step it exists, with
  // the drift Verlet misses there: what is left is the second-order error of the steps in
  // between, the same wherever the touch and the separation fall within a step. (Before, the
  // error in e at e = 0.1, t_c/50 ran from -5e-4 to +1.4e-3 with the phase.) At 50 steps per t_c
  // a free collision separates at the phase it touched, at 50.5 half a step later.
  for (bool fixed : {false, true}) {
    const PhaseScan r50 = scan_phases(0.1, 50, fixed), r100 = scan_phases(0.1, 100, fixed);
    std::printf("e=0.1 %s: tc/50 err t_c %.2e e %.2e (spread %.1e); tc/100 err t_c %.2e e %.2e\n",
                fixed ? "fixed" : "free", r50.err_t, r50.err_e, r50.spread_e, r100.err_t, r100.err_e);
    EXPECT_GT(r50.err_e / r100.err_e, 3.5);  // second order: 4 expected (measured 4.1)
    EXPECT_GT(r50.err_t / r100.err_t, 3.5);
    EXPECT_LT(r50.spread_e, 2e-4);  // measured 8.7e-5 free, 1.9e-5 fixed
  }
  const PhaseScan half = scan_phases(0.1, 50.5, false);
  std::printf("e=0.1 free, tc/50.5: err t_c %.2e e %.2e (spread %.1e)\n", half.err_t, half.err_e, half.spread_e);
  EXPECT_LT(half.err_e, 1e-3);
  EXPECT_LT(half.spread_e, 2e-4);
}
