// Spheroids in the simulator against analytic results and conservation laws (issue 3):
// head-on collisions along principal axes, torque-free precession, an elastic gas, a spheroid
// coming to rest on a plane, and AR = 1 spheroids against spheres.
#include "integrator.hpp"
#include "neighbor.hpp"
#include "pair_kernels.hpp"
#include "rigid_body.hpp"
#include "sim_fixtures.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

using namespace tumbler;
using namespace tumbler::testing;

namespace {

using Quat = Eigen::Quaterniond;
const Quat kIdentity = Quat::Identity();
const Quat kSymAxisAlongY(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3::UnitZ()));  // body x -> world y

// ---- head-on collisions ------------------------------------------------------------------

// Head-on collisions through the fixtures' driver (sim_fixtures.hpp), the touch inside a step
// (phase), as in test_contact.cpp.
HeadOnCollision collide(const Model& m, int s0, int s1, const Quat& q0, const Quat& q1, double D, double v0,
                        double v1, double phase) {
  const HeadOnCollision c = head_on_collision(m, s0, s1, q0, q1, D, v0, v1, phase);
  EXPECT_TRUE(c.ended) << "collision did not end";
  return c;
}

double analytic_tc(const ContactLaw& l, double m_eff) {
  const double eta = l.gamma_n / (2 * m_eff);
  return std::numbers::pi / std::sqrt(l.kn / m_eff - eta * eta);
}

}  // namespace

TEST(SpheroidCollision, HeadOnAlongPrincipalAxesMatchesAnalytic) {
  const double tc = 0.05, ar = 2.5, r = 0.5;
  const double a = r * std::cbrt(ar * ar), b = r / std::cbrt(ar);
  for (double e : {0.5, 0.9}) {
    const ContactLaw law = law_from(e, tc, 0.5, 0.5);
    const Model m = box_model({spheroid("p", ar, r, 1.0), spheroid("q", ar, r, 1.0), sphere("wall", 0.5, 1.0, true)},
                              law, tc / 50, Vec3(-5, -5, -5), Vec3(5, 5, 5), {false, false, false}, Vec3::Zero(), 10.0);
    struct Case {
      const char* name;
      int s1;
      Quat q0, q1;
      double D;
    };
    const Case cases[] = {{"tip-tip", 1, kIdentity, kIdentity, 2 * a},
                          {"side-side", 1, kSymAxisAlongY, kSymAxisAlongY, 2 * b},
                          {"tip-side", 1, kIdentity, kSymAxisAlongY, a + b},
                          {"tip-fixed sphere", 2, kIdentity, kIdentity, a + 0.5},
                          {"side-fixed sphere", 2, kSymAxisAlongY, kIdentity, b + 0.5}};
    for (const Case& c : cases) {
      const bool fixed = c.s1 == 2;
      const double m_eff = fixed ? 1.0 : 0.5;
      // The law was built for m_eff = 0.5; with a fixed partner the analytic e and t_c follow
      // from the same kn, gamma_n with m_eff = 1.
      const double tc_ref = analytic_tc(law, m_eff);
      const double e_ref = std::exp(-law.gamma_n / (2 * m_eff) * tc_ref);
      double err_t = 0, err_e = 0, spin = 0;
      for (double phase : {0.0, 0.29, 0.5, 0.83}) {
        const HeadOnCollision col = collide(m, 0, c.s1, c.q0, c.q1, c.D, 1.0, fixed ? 0.0 : 0.3, phase);
        err_t = std::max(err_t, std::abs(col.duration / tc_ref - 1));
        err_e = std::max(err_e, std::abs(col.restitution / e_ref - 1));
        spin = std::max(spin, col.spin);
      }
      std::printf("e = %.1f %-18s: t_c error %.2e, e error %.2e, spin %.1e\n", e, c.name, err_t, err_e, spin);
      EXPECT_LT(err_t, 1e-3) << c.name << " e = " << e;
      EXPECT_LT(err_e, 1e-3) << c.name << " e = " << e;
      EXPECT_LT(spin, 1e-9) << c.name;  // central impact: no torque
    }
  }
}

// ---- torque-free precession through the simulator's integrator ----------------------------

TEST(SpheroidRotation, TorqueFreePrecessionAndConservationOver1e5Steps) {
  const double ar = 2.5, r = 0.5, dt = 1e-3;
  const Species sp = spheroid("top", ar, r, 1.0);
  Model m = box_model({sp}, law_from(0.5, 0.05, 0.5, 0.5), dt, Vec3(-5, -5, -5), Vec3(5, 5, 5),
                      {false, false, false}, Vec3::Zero(), 200.0);
  const Quat q0(Eigen::AngleAxisd(0.4, Vec3::UnitY()));
  const Vec3 w0 = q0 * Vec3(3.0, 0.7, 0.0);  // mostly about the symmetry axis, tilted
  State s = make_state(m, {{0, Vec3::Zero(), Vec3::Zero(), w0, q0}});
  Simulation sim(m, s);
  sim.advance_stage();
  const Vec3 I = sp.inertia_body;
  const Vec3 L0 = angular_momentum(q0, I, w0);
  const double E0 = kinetic_energy(m, sim.state());
  const Vec3 l_hat = L0.normalized();
  auto axis = [&] { return (sim.state().q[0] * Vec3::UnitX()).eval(); };
  const Vec3 u = (axis() - axis().dot(l_hat) * l_hat).normalized(), v = l_hat.cross(u);
  double phase = 0, last = 0, e_drift = 0, l_drift = 0;
  const long steps = 100000;
  for (long k = 0; k < steps; ++k) {
    sim.step();
    const Vec3 ax = axis();
    const double ang = std::atan2(ax.dot(v), ax.dot(u));
    double d = ang - last;
    if (d > std::numbers::pi) d -= 2 * std::numbers::pi;
    if (d < -std::numbers::pi) d += 2 * std::numbers::pi;
    phase += d;
    last = ang;
    const State& st = sim.state();
    e_drift = std::max(e_drift, std::abs(kinetic_energy(m, st) / E0 - 1));
    l_drift = std::max(l_drift, (angular_momentum(st.q[0], I, st.w[0]) - L0).norm() / L0.norm());
  }
  // A symmetric top's axis precesses about L at |L| / I_perp.
  const double expect = L0.norm() / I.y() * dt * steps;
  const double err = std::abs(phase - expect) / expect;
  std::printf("precession error %.2e, |dE/E| %.2e, |dL/L| %.2e\n", err, e_drift, l_drift);
  // The free rotation of a symmetric top is exact (rigid_body.hpp): round-off, which the
  // conversions between w and L each step set (measured 7e-12 and 3e-11).
  EXPECT_LT(err, 1e-9);
  EXPECT_LT(e_drift, 1e-9);
  // L is conserved up to the round-off of turning w into L and back each step (measured 2.6e-16
  // per step, so linear in the step count).
  EXPECT_LT(l_drift, 1e-10);
  EXPECT_NEAR(sim.state().q[0].norm(), 1.0, 1e-14);
}

// ---- elastic frictionless gas ---------------------------------------------------------------

namespace {


// An elastic (e = 1), frictionless periodic gas of 30 prolate (AR 2), 30 oblate (AR 0.5) and 30
// spherical particles of equal volume, inserted at speed 1; dt = 0.001 whatever t_c.
Model gas_model(double tc) {
  Model m = box_model({spheroid("prolate", 2.0, 0.5, 1.0), spheroid("oblate", 0.5, 0.5, 1.0), sphere("ball", 0.5, 1.0)},
                      law_from(1.0, tc, 0.5, 0.0), 0.05 / 50, Vec3(0, 0, 0), Vec3(7, 7, 7), {true, true, true},
                      Vec3::Zero(), 100.0);
  m.schedule.insert_count = {30, 30, 30};
  m.schedule.insert_speed = 1.0;
  m.seed = 5;
  return m;
}

struct GasResult {
  double worst_energy_error;  // largest |E/E0 - 1|, sampled every 500 steps
  double momentum_change;
  long contact_steps;
  std::uint64_t kernel_failures, kernel_calls;
};

GasResult spheroid_gas(double tc, int steps) {
  const Model m = gas_model(tc);
  Simulation sim(m, State{});
  sim.advance_stage();
  auto momentum = [&] {
    Vec3 p = Vec3::Zero();
    for (int i = 0; i < sim.state().n_bulk; ++i) p += m.species[sim.state().species[i]].mass * sim.state().v[i];
    return p;
  };
  const double e0 = total_energy(sim.model(), sim.state());
  const Vec3 p0 = momentum();
  GasResult r{0.0, 0.0, 0, 0, 0};
  for (int k = 1; k <= steps; ++k) {
    sim.step();
    r.contact_steps += sim.counters().contacts_last;
    if (k % 500 == 0) r.worst_energy_error = std::max(r.worst_energy_error, std::abs(total_energy(sim.model(), sim.state()) / e0 - 1));
  }
  r.momentum_change = (momentum() - p0).norm();
  const KernelCounters& ee = sim.counters().kernel[static_cast<int>(PairType::SpheroidSpheroid)];
  r.kernel_failures = ee.failures;
  r.kernel_calls = ee.calls;
  return r;
}

}  // namespace

// e = 1, mu = 0: a periodic box of prolate, oblate and spherical particles. Momentum is conserved
// to round-off. Energy is not exactly: a spheroid contact's force (along the midway-point normal,
// applied at the contact point) is not the gradient of the elastic energy 1/2 kn delta^2 when the
// bodies are not spheres, so each collision gains or loses a little, in proportion to the overlap
// (measured: the same with dt halved; about half with t_c / 4). The bound is on that random walk
// over 5e4 steps, and the test shows it shrinks with stiffer contacts (docs/contact-geometry.md).
TEST(SpheroidGas, ElasticFrictionlessConservesMomentumAndEnergyWithinBound) {
  const GasResult soft = spheroid_gas(0.05, 50000), stiff = spheroid_gas(0.0125, 50000);
  std::printf("spheroid gas, 5e4 steps: t_c = 0.05: worst |E/E0 - 1| %.2e, |dP| %.2e, contact-steps %ld; "
              "t_c = 0.0125: %.2e\n",
              soft.worst_energy_error, soft.momentum_change, soft.contact_steps, stiff.worst_energy_error);
  EXPECT_GT(soft.contact_steps, 50000);
  EXPECT_LT(soft.worst_energy_error, 2.5e-2);
  EXPECT_LT(stiff.worst_energy_error, 2.5e-2);
  EXPECT_LT(soft.momentum_change, 1e-11 * 90);
  EXPECT_GT(soft.kernel_calls, 0u);
  EXPECT_EQ(soft.kernel_failures, 0u);
  EXPECT_EQ(stiff.kernel_failures, 0u);
}

// The contact passes skip pairs whose surfaces are certainly apart (the gap bound of pair_pass_impl.hpp);
// they must never skip a touching pair. Brute force over all pairs with the exact kernels, every
// step of the elastic gas below. (A version that kept a pair's bound while its bounding spheres
// were apart missed a contact at step 12 501.)
TEST(SpheroidGas, SkippedPairsNeverTouch) {
  const Model m = gas_model(0.05);
  Simulation sim(m, State{});
  sim.advance_stage();
  long checks = 0, touching = 0;
  for (int k = 1; k <= 20000; ++k) {
    sim.step();
    const State& s = sim.state();
    long brute = 0;
    for (int i = 0; i < s.n_bulk; ++i)
      for (int j = i + 1; j < s.n(); ++j) {
        const Species &si = m.species[s.species[i]], &sj = m.species[s.species[j]];
        const Vec3 d = min_image(m.domain, s.x[i], s.x[j]);
        if (d.norm() >= si.radius + sj.radius) continue;
        brute += pair_geometry(si, Pose{s.x[i], s.q[i]}, sj, Pose{s.x[i] + d, s.q[j]}).delta > 0.0;
      }
    ASSERT_EQ(sim.counters().contacts_last, brute) << "step " << k;
    ++checks;
    touching += brute;
  }
  EXPECT_EQ(checks, 20000);
  EXPECT_GT(touching, 20000);  // contacts were there to miss
}

namespace {

// Largest |E_after / E_before - 1| over oblique elastic frictionless collisions of two prolate
// spheroids (AR 2.5) in tilted orientations, at collision time tc and dt = tc / 50.
double binary_energy_error(double tc) {
  const ContactLaw law = law_from(1.0, tc, 0.5, 0.0);
  const Model m = box_model({spheroid("p", 2.5, 0.5, 1.0)}, law, tc / 50, Vec3(-8, -8, -8), Vec3(8, 8, 8),
                            {false, false, false}, Vec3::Zero(), 10.0);
  double worst = 0;
  for (int c = 0; c < 6; ++c) {
    const Quat q0(Eigen::AngleAxisd(0.3 + 0.5 * c, Vec3(0.2, 1.0, 0.4).normalized()));
    const Quat q1(Eigen::AngleAxisd(1.1 - 0.4 * c, Vec3(1.0, -0.3, 0.6).normalized()));
    const double offset = 0.1 * c;  // impact parameter
    State s = make_state(m, {{0, Vec3(-2, offset, 0.05 * c), Vec3(1, 0, 0), Vec3::Zero(), q0},
                             {0, Vec3(2, 0, 0), Vec3(-1, 0, 0), Vec3::Zero(), q1}});
    Simulation sim(m, s);
    sim.advance_stage();
    const double e0 = kinetic_energy(m, sim.state());
    bool touched = false;
    for (int k = 0; k < 400000; ++k) {
      sim.step();
      if (sim.counters().contacts_last > 0) touched = true;
      if (touched && sim.counters().contacts_last == 0) break;
    }
    EXPECT_TRUE(touched) << c;
    worst = std::max(worst, std::abs(kinetic_energy(m, sim.state()) / e0 - 1));
  }
  return worst;
}

}  // namespace

// The energy error of a spheroid collision comes from the contact definition at finite overlap,
// not from the time step: with contacts 16 times stiffer (t_c / 4, overlaps / 4) it drops about
// fourfold.
TEST(SpheroidGas, CollisionEnergyErrorShrinksWithOverlap) {
  const double soft = binary_energy_error(0.05), stiff = binary_energy_error(0.0125);
  std::printf("binary spheroid collisions: worst |dE/E| %.2e at t_c = 0.05, %.2e at t_c = 0.0125\n", soft, stiff);
  EXPECT_LT(soft, 5e-2);        // measured 2.4e-2 (AR 2.5, the paper's stiffness)
  EXPECT_LT(stiff, soft / 2.5);  // measured a factor 4.4: proportional to the overlap
}

// ---- a spheroid comes to rest on its flat side ---------------------------------------------

namespace {

struct Rest {
  double axis_z;  // |z component| of the symmetry axis
  double height;  // centre above the bed's top (z = bead radius)
  double speed;   // |v| at the end
};

// Dropped with its symmetry axis `tilt` from the horizontal onto a bed of fixed beads (radius
// 0.25, on a square grid of spacing 0.5, tops at z = 0.25), friction 0.5, e = 0.3.
Rest drop_on_bed(double ar, double tilt_deg, double t_end) {
  const double tc = 0.05, bead = 0.25;
  const ContactLaw law = law_from(0.3, tc, 0.5, 0.5);
  Model m = box_model({spheroid("body", ar, 0.5, 1.0), sphere("bead", bead, 1.0, true)}, law, tc / 50,
                      Vec3(-6, -6, -6), Vec3(6, 6, 6), {false, false, false}, Vec3(0, 0, -1), t_end);
  const Quat q(Eigen::AngleAxisd(-tilt_deg * std::numbers::pi / 180, Vec3::UnitY()) *
               Eigen::AngleAxisd(0.3, Vec3::UnitZ()));
  std::vector<P> ps{{0, Vec3(0.1, 0.2, 1.5 * m.species[0].radius + bead), Vec3::Zero(), Vec3::Zero(), q}};
  for (int i = -7; i <= 7; ++i)
    for (int j = -7; j <= 7; ++j) ps.push_back({1, Vec3(i * 2 * bead, j * 2 * bead, 0.0)});
  Simulation sim(m, make_state(m, ps));
  sim.advance_stage();
  while (sim.state().time < t_end) sim.step();
  const State& st = sim.state();
  return {std::abs((st.q[0] * Vec3::UnitX()).z()), st.x[0].z() - bead, st.v[0].norm()};
}

}  // namespace

TEST(SpheroidOnBed, ComesToRestLyingOnItsFlatSide) {
  // Prolate (AR 2.5): ends with its symmetry axis near horizontal and its centre about b above
  // the bed (standing on a tip it would be a = 0.92 up). Oblate (AR 0.4): axis near vertical,
  // centre about a up (on its rim: b = 0.68). The beads let it nestle a little (a few degrees of
  // tilt, a few hundredths lower). (On a perfectly smooth plane a prolate spheroid can rock or
  // roll for a long time: pure rolling dissipates nothing in this contact model.)
  const double r = 0.5;
  for (double tilt : {20.0, 50.0, 70.0}) {
    {
      const double ar = 2.5, a = r * std::cbrt(ar * ar), b = r / std::cbrt(ar);
      const Rest rest = drop_on_bed(ar, tilt, 20.0);
      std::printf("prolate, tilt %2.0f: |axis_z| %.3f, height %.3f (b = %.3f, a = %.3f), speed %.1e\n", tilt,
                  rest.axis_z, rest.height, b, a, rest.speed);
      EXPECT_LT(rest.axis_z, 0.15) << tilt;
      EXPECT_LT(rest.height, b + 0.02) << tilt;
      EXPECT_LT(rest.speed, 0.05) << tilt;
    }
    {
      const double ar = 0.4, a = r * std::cbrt(ar * ar), b = r / std::cbrt(ar);
      const Rest rest = drop_on_bed(ar, tilt, 20.0);
      std::printf("oblate,  tilt %2.0f: |axis_z| %.3f, height %.3f (a = %.3f, b = %.3f), speed %.1e\n", tilt,
                  rest.axis_z, rest.height, a, b, rest.speed);
      EXPECT_GT(rest.axis_z, 0.98) << tilt;
      EXPECT_LT(rest.height, a + 0.02) << tilt;
      EXPECT_LT(rest.speed, 0.01) << tilt;
    }
  }
}

// ---- AR = 1 spheroids behave like spheres -----------------------------------------------------

TEST(SpheroidUnitAspect, BehavesLikeSphereToRoundOff) {
  // Six frictional, damped particles fall on a fixed floor sphere and on each other with spin.
  // Once as spheres, once as spheroid species of AR = 1 (the spheroid kernels, the rotation
  // integrator with quaternions): the motion agrees to round-off.
  const double tc = 0.05;
  const ContactLaw law = law_from(0.5, tc, 0.5, 0.5);
  auto run = [&](bool as_spheroid) {
    const Species body = as_spheroid ? spheroid("b", 1.0, 0.5, 1.0) : sphere("b", 0.5, 1.0);
    Model m = box_model({body, sphere("floor", 50.0, 1.0, true)}, law, tc / 50, Vec3(-3, -3, -1),
                        Vec3(3, 3, 8), {false, false, false}, Vec3(0, 0, -1), 4.0);
    std::vector<P> ps;
    for (int k = 0; k < 6; ++k)
      ps.push_back({0, Vec3(0.3 * (k % 3) - 0.3, 0.2 * (k % 2), 0.6 + 1.05 * k), Vec3(0.1 * k, -0.05 * k, 0),
                    Vec3(0.5, -0.3 * k, 0.2)});
    ps.push_back({1, Vec3(0, 0, -50)});
    Simulation sim(m, make_state(m, ps));
    sim.advance_stage();
    while (sim.state().time < 4.0) sim.step();
    return sim.state();
  };
  const State a = run(false), b = run(true);
  double dx = 0, dv = 0, dw = 0;
  for (int p = 0; p < a.n_bulk; ++p) {
    dx = std::max(dx, (a.x[p] - b.x[p]).norm());
    dv = std::max(dv, (a.v[p] - b.v[p]).norm());
    dw = std::max(dw, (a.w[p] - b.w[p]).norm());
  }
  std::printf("AR = 1 spheroid vs sphere after 4000 steps: |dx| %.1e, |dv| %.1e, |dw| %.1e\n", dx, dv, dw);
  EXPECT_LT(dx, 1e-10);
  EXPECT_LT(dv, 1e-9);
  EXPECT_LT(dw, 1e-9);
  EXPECT_GT(a.w[0].norm(), 0.1);  // something happened: friction spun the particles
}

// ---- a disc on supports under its rim comes to rest (dashpot stability) -----------------------

// A disc (AR 0.1, e = 0.1, t_c/50) laid flat on n fixed beads on a ring under its rim. Each
// contact acts on the disc's rocking modes through a lever arm of nearly the disc radius, so the
// pair is light along its normal (inverse effective mass 1/m + rho^2/I_perp, about 5 times that of
// two spheres). The dashpots' explicit Adams-Bashforth velocity predictor is unstable there: the
// disc never came to rest (|v| ~ 3e-3 after 10 time units with 8 beads, chattering on and off its
// supports); the pair's own implicit prediction (forces.cpp, until 2026-12-13), and now the
// implicit dashpots of every touching contact (accumulate()), let it settle to round-off.
TEST(SpheroidOnSupports, DiscOnBeadsUnderItsRimComesToRest) {
  const double tc = 0.05, bead = 0.25, rho = 0.95;
  const ContactLaw law = law_from(0.1, tc, 0.5, 0.5);
  for (int n_beads : {6, 8}) {
    Model m = box_model({spheroid("disc", 0.1, 0.5, 1.0), sphere("bead", bead, 1.0, true)}, law, tc / 50,
                        Vec3(-6, -6, -6), Vec3(6, 6, 6), {false, false, false}, Vec3(0, 0, -1), 10.0);
    const Vec3 e = m.species[0].semi_axes;  // a (axis), b, b
    const double z0 = e.x() * std::sqrt(1.0 - rho * rho / (e.y() * e.y())) + bead + 0.02;  // 0.02 above
    std::vector<P> ps{{0, Vec3(0, 0, z0), Vec3::Zero(), Vec3::Zero(),
                       Eigen::Quaterniond(Eigen::AngleAxisd(-std::numbers::pi / 2 + 0.01, Vec3::UnitY()))}};
    for (int c = 0; c < n_beads; ++c) {
      const double phi = 2.0 * std::numbers::pi * c / n_beads;
      ps.push_back({1, Vec3(rho * std::cos(phi), rho * std::sin(phi), 0.0)});
    }
    Simulation sim(m, make_state(m, ps));
    sim.advance_stage();
    while (sim.state().time < 10.0) sim.step();
    const State& st = sim.state();
    std::printf("disc on %d beads: |v| %.1e, |w| %.1e, contacts %ld, largest overlap %.4f of a\n", n_beads,
                st.v[0].norm(), st.w[0].norm(), sim.counters().contacts_last, sim.counters().max_overlap);
    EXPECT_TRUE(sim.failure().empty()) << sim.failure();
    EXPECT_EQ(sim.counters().contacts_last, n_beads);  // resting on every bead
    EXPECT_LT(st.v[0].norm(), 1e-8) << n_beads << " beads";
    EXPECT_LT(st.w[0].norm(), 1e-8) << n_beads << " beads";
  }
}

// The spheroid passes and the integrator rely on every spheroid being symmetric about its x axis;
// a species that is not (here made by hand: scenes build spheroids from AR only) is refused.
TEST(SpheroidSpecies, NotSymmetricAboutItsAxisIsRefused) {
  Species lopsided = spheroid("lopsided", 2.0, 0.5, 1.0);
  lopsided.semi_axes.z() *= 0.9;
  const Model m = box_model({lopsided}, law_from(0.5, 0.05, 0.0, 0.5), 1e-3, Vec3(-5, -5, -5), Vec3(5, 5, 5),
                            {true, true, true}, Vec3::Zero(), 1.0);
  EXPECT_THROW(Simulation(m, State{}), std::invalid_argument);
  const Model ok = box_model({spheroid("grain", 2.0, 0.5, 1.0)}, law_from(0.5, 0.05, 0.0, 0.5), 1e-3,
                             Vec3(-5, -5, -5), Vec3(5, 5, 5), {true, true, true}, Vec3::Zero(), 1.0);
  EXPECT_NO_THROW(Simulation(ok, State{}));
}
