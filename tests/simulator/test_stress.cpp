// Stress tests of numerical stability (issue 6, item 2), each against an independent expectation.
//
//   NanGuard.*   (label unit)  a NaN or inf in the state stops the run with the "not finite"
//                message: through the Simulation API, and through tumbler-sim with a scene whose
//                kinetic energy overflows, which must leave no frame and no checkpoint after it.
//   Stress.*     (label slow)
//     ImpactsFarAboveTheDrumSpeeds: head-on pairs of spheres and spheroids (AR 2.5 and 0.2) at
//                relative speeds from 10 (ten times the drum's O(1) impacts) up to 10 times what
//                the linear spring can hold. Below the bound: the largest overlap against the damped
//                oscillator's closed form, the rebound e, no fallback, the pair's energy never
//                rising. Above it: the overlap guard stops the run at the first step beyond the
//                bound, before the centres pass each other.
//     DenseBedUnderThirtyGravities: a bed of spheres, rods (AR 2.5) and discs (AR 0.5) in a
//                periodic box on a plane under g = 30: it comes to rest, the floor overlaps sum to
//                the bed's weight over k_n, horizontal cuts carry the weight above them.
//     TimeStepNearTheStabilityLimit: a bed of spheres, rods (AR 2.5) and discs (AR 0.2) settled at
//                t_c/50, continued at t_c/40 .. t_c/5 (it stays at rest) and beyond the Verlet limit
//                2/omega of its stiffest pair (lightest effective mass along the normal, lever arms
//                included: a guard stops it); beds poured at t_c/20 .. t_c/5 come to rest.
// Measured figures are printed (ctest --output-on-failure / -V shows them); docs/performance.md has
// them from this machine.
#include "integrator.hpp"
#include "neighbor.hpp"
#include "sim_fixtures.hpp"
#include "sim_process.hpp"
#include "trajectory.hpp"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

using namespace tumbler;
using namespace tumbler::testing;
namespace fs = std::filesystem;

namespace {

constexpr double kTc = 0.05, kE = 0.1;  // the paper's contact: e = 0.1, t_c = 0.05 at m_eff = 1/2

bool finite_state(const State& s) {
  for (int p = 0; p < s.n(); ++p)
    if (!s.x[p].allFinite() || !s.v[p].allFinite() || !s.w[p].allFinite()) return false;
  return true;
}

std::uint64_t kernel_sum(const RunCounters& c, std::uint64_t KernelCounters::*field) {
  std::uint64_t n = 0;
  for (const KernelCounters& k : c.kernel) n += k.*field;
  return n;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Rotation that takes the body x axis (a spheroid's symmetry axis) onto `dir`.
Eigen::Quaterniond axis_along(const Vec3& dir) {
  return Eigen::Quaterniond::FromTwoVectors(Vec3::UnitX(), dir.normalized());
}

// Half-extent of a body along the world unit vector u (the support function of an ellipsoid).
double extent(const Species& s, const Eigen::Quaterniond& q, const Vec3& u) {
  if (s.is_sphere()) return s.radius;
  const Vec3 ub = q.conjugate() * u;  // u in the body frame
  return std::sqrt((s.semi_axes.array() * ub.array()).square().sum());
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// 1. NaN guard (unit)

// Two spheres resting against each other in a box without gravity: a NaN put into a velocity
// (or an inf into a spin) stops the run at the next check with the "not finite" message, and the
// message stays the first failure.
TEST(NanGuard, NonFiniteVelocityStopsTheRunAtTheNextCheck) {
  Model m = box_model({sphere("a", 0.5, 1.0)}, law_from(kE, kTc, 0.5, 0.5), kTc / 50, Vec3(-5, -5, -5),
                      Vec3(5, 5, 5), {false, false, false}, Vec3::Zero(), 10.0);
  const State s0 = make_state(m, {{0, Vec3(-0.5, 0, 0), Vec3(0.2, 0, 0)}, {0, Vec3(0.5, 0, 0), Vec3(-0.2, 0, 0)}});
  // At the start: the priming check (step 0) sees it.
  {
    State s = s0;
    s.v[1].y() = std::numeric_limits<double>::quiet_NaN();
    Simulation sim(m, s);
    sim.advance_stage();
    EXPECT_NE(sim.failure().find("not finite"), std::string::npos) << sim.failure();
  }
  // In the middle of a run, in a velocity and in a spin: found at the next multiple of 100 steps
  // (the guard's period, simulation.cpp), not before and not later.
  for (int which : {0, 1}) {
    Simulation sim(m, s0);
    sim.advance_stage();
    for (int k = 0; k < 150; ++k) sim.step();
    ASSERT_TRUE(sim.failure().empty()) << sim.failure();
    if (which == 0) sim.state().v[0].x() = std::numeric_limits<double>::quiet_NaN();
    else sim.state().w[1].z() = std::numeric_limits<double>::infinity();
    int steps = 0;
    while (sim.failure().empty() && steps < 1000) sim.step(), ++steps;
    EXPECT_EQ(sim.state().step, 200) << "injected at step 150";
    EXPECT_NE(sim.failure().find("kinetic energy is not finite"), std::string::npos) << sim.failure();
    const std::string first = sim.failure();
    sim.step();  // a caller that steps on does not overwrite the first failure
    EXPECT_EQ(sim.failure(), first);
  }
}


// Through tumbler-sim: scenes are finite by construction (the parser refuses inf and nan), but a
// finite scene can overflow. Contacts of t_c = 1e-150 (dt = 2e-152) keep the overflowing
// particles within 1e9 of the box (a cell index stays an int): (a) a sphere launched at 1e160 has
// an infinite kinetic energy from the start; (b) under gravity 1e308 the velocities are 2e156
// after one step and the kinetic energy is inf; the guards run every 100 steps and before every
// frame (one every 10 steps), so the run stops at step 10, before that frame. Either way: exit 4,
// the message, failed.h5, the failure in summary.json, no checkpoint written after the failure,
// and the trajectory holds only frames from before the failing step, each with finite positions
// ((a): none, and no trajectory file).
TEST(NanGuard, CliStopsOnOverflowAndWritesNothingAfterIt) {
  const fs::path d = fs::path(::testing::TempDir()) / ("tumbler_nan_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  auto scene = [](const std::string& g, const std::string& v) {
    return "kind = \"box\"\n[contact]\ncollision_time = 1e-150\n[gravity]\ng = " + g +
           "\n[output]\ninterval = 2e-151\n"
           "[box]\nlo = [-5.0, -5.0, -5.0]\nhi = [5.0, 5.0, 5.0]\nend_time = 2e-149\n"
           "[[species]]\nname = \"s\"\nradius = 0.5\n"
           "[[particles]]\nspecies = \"s\"\nposition = [-2.0, 0.0, 0.0]\nvelocity = " + v + "\n"
           "[[particles]]\nspecies = \"s\"\nposition = [2.0, 0.0, 0.0]\n";
  };
  struct Case {
    std::string name, text;
    long stop_step;  // (a): the priming check, before any step
  };
  for (const Case& c : {Case{"fast", scene("[0.0, 0.0, 0.0]", "[1e160, 0.0, 0.0]"), 0},
                        Case{"gravity", scene("[0.0, 0.0, -1e308]", "[0.0, 0.0, 0.0]"), 10}}) {
    const fs::path dir = d / c.name, out = dir / "out";
    fs::create_directories(dir);
    std::ofstream(dir / "scene.toml") << c.text;
    const int code = run_sim({"-s", (dir / "scene.toml").string(), "-o", out.string(), "-q", "-j", "1"}, dir / "log");
    const std::string log = slurp(dir / "log");
    std::printf("%s: exit %d; %s", c.name.c_str(), code, log.c_str());
    EXPECT_EQ(code, 4) << log;
    EXPECT_NE(log.find("kinetic energy is not finite"), std::string::npos) << log;
    const std::size_t at = log.find("stopped at step ");
    ASSERT_NE(at, std::string::npos) << log;
    const long stop = std::stol(log.substr(at + 16));
    EXPECT_EQ(stop, c.stop_step) << log;
    EXPECT_TRUE(fs::exists(out / "failed.h5"));
    EXPECT_FALSE(fs::exists(out / "checkpoint.h5")) << "a checkpoint of the failed state";
    const std::string summary = slurp(out / "summary.json");
    EXPECT_NE(summary.find("\"failure\": \"the kinetic energy is not finite"), std::string::npos) << summary;
    if (stop == 0) {
      EXPECT_FALSE(fs::exists(out / "trajectory.h5")) << c.name;
      continue;
    }
    const TrajectoryInfo info = read_trajectory_info((out / "trajectory.h5").string());
    // frames every 10 steps from step 0; none at or after the failing step
    EXPECT_EQ(info.frames, (stop + 9) / 10) << c.name;
    for (std::int64_t f = 0; f < info.frames; ++f)
      for (const Vec3& x : read_frame_positions((out / "trajectory.h5").string(), f))
        EXPECT_TRUE(x.allFinite()) << c.name << " frame " << f;
  }
  fs::remove_all(d);
}

// ---------------------------------------------------------------------------------------------
// 2a. Impacts far above the drum's speeds (slow)

namespace {

// The damped oscillator m_eff d'' = -k d - gamma d' from d = 0, d' = v: d(t) = (v/w) e^(-eta t)
// sin(w t), eta = gamma/(2 m_eff), w = sqrt(k/m_eff - eta^2). Its largest value, where d' = 0 at
// w t* = atan(w/eta), is v sqrt(m_eff/k) exp(-(eta/w) atan(w/eta)); the rebound is e^(-eta pi/w).
double delta_max_per_speed(const ContactLaw& l, double m_eff) {
  const double eta = l.gamma_n / (2 * m_eff), w = std::sqrt(l.kn / m_eff - eta * eta);
  return std::sqrt(m_eff / l.kn) * std::exp(-(eta / w) * std::atan(w / eta));
}
double restitution(const ContactLaw& l, double m_eff) {
  const double eta = l.gamma_n / (2 * m_eff), w = std::sqrt(l.kn / m_eff - eta * eta);
  return std::exp(-eta * std::numbers::pi / w);
}

struct Impact {
  double max_delta = 0;        // largest overlap, from the positions (extents along x)
  double e = 0;                // rebound: relative speed after / before
  double energy_rise = 0;      // largest (E - E0)/E0 of kinetic + elastic energy
  std::int64_t first_beyond = -1;  // first step whose overlap exceeds the guard's bound
  std::int64_t stop = -1;      // step at which the run stopped (-1: it did not)
  bool crossed = false;        // the centres passed each other
  bool finite = true;
  std::uint64_t fallbacks = 0, failures = 0;
  std::string failure;
};

// Bodies A (species 0) and B (species 1), mass 1 each, orientations qa, qb, meeting head on along
// x at relative speed v (each at v/2) from a gap of 1e-3. Symmetric configurations only (each
// body's extent along x is on its own axis), so the contact stays on the line of centres and
// m_eff = 1/2, with no rotation.
Impact impact(const Species& a, const Eigen::Quaterniond& qa, const Species& b, const Eigen::Quaterniond& qb,
              double v) {
  const ContactLaw law = law_from(kE, kTc, 0.5, 0.5);
  Model m = box_model({a, b}, law, kTc / 50, Vec3(-20, -20, -20), Vec3(20, 20, 20), {false, false, false},
                      Vec3::Zero(), 100.0);
  const double ha = extent(a, qa, Vec3::UnitX()), hb = extent(b, qb, Vec3::UnitX()), gap = 1e-3;
  State s0 = make_state(m, {{0, Vec3(-ha - gap / 2, 0, 0), Vec3(v / 2, 0, 0), Vec3::Zero(), qa},
                            {1, Vec3(hb + gap / 2, 0, 0), Vec3(-v / 2, 0, 0), Vec3::Zero(), qb}});
  const double bound = m.max_overlap * std::min(a.min_semi_axis(), b.min_semi_axis());
  Simulation sim(m, s0);
  sim.advance_stage();
  const double e0 = kinetic_energy(sim.model(), sim.state());
  Impact r;
  bool touched = false;
  int apart = 0;
  const int max_steps = static_cast<int>(gap / v / m.dt) + 20 * 50;
  for (int k = 0; k < max_steps && apart < 5; ++k) {
    sim.step();
    const State& s = sim.state();
    const double dist = s.x[1].x() - s.x[0].x();
    const double delta = ha + hb - dist;
    r.max_delta = std::max(r.max_delta, delta);
    if (delta > bound && r.first_beyond < 0) r.first_beyond = s.step;
    if (dist <= 0) r.crossed = true;
    if (!finite_state(s)) r.finite = false;
    const double en = kinetic_energy(sim.model(), s) + (delta > 0 ? 0.5 * law.kn * delta * delta : 0.0);
    r.energy_rise = std::max(r.energy_rise, en / e0 - 1.0);
    if (delta > 0) touched = true;
    if (touched && delta < 0) ++apart;
    if (!sim.failure().empty()) {
      r.stop = s.step;
      break;
    }
  }
  r.e = (sim.state().v[1].x() - sim.state().v[0].x()) / v;
  r.failure = sim.failure();
  r.fallbacks = kernel_sum(sim.counters(), &KernelCounters::fallbacks);
  r.failures = kernel_sum(sim.counters(), &KernelCounters::failures);
  return r;
}

}  // namespace

TEST(Stress, ImpactsFarAboveTheDrumSpeeds) {
  const Species ball = sphere("sphere", 0.5, 1.0), rod = spheroid("rod", 2.5, 0.5, 1.0),
                disc = spheroid("disc", 0.2, 0.5, 1.0);
  const Eigen::Quaterniond along_x = Eigen::Quaterniond::Identity(), along_y = axis_along(Vec3::UnitY());
  struct Config {
    const char* name;
    Species a;
    Eigen::Quaterniond qa;
    Species b;
    Eigen::Quaterniond qb;
  };
  const std::vector<Config> configs = {
      {"sphere-sphere", ball, along_x, ball, along_x},
      {"sphere-rod tip (AR 2.5)", ball, along_x, rod, along_x},
      {"sphere-disc face (AR 0.2)", ball, along_x, disc, along_x},
      {"rod-rod tips", rod, along_x, rod, along_x},
      {"rod-rod sides", rod, along_y, rod, along_y},
      {"disc-disc faces", disc, along_x, disc, along_x},
      {"disc-disc rims", disc, along_y, disc, along_y},
  };
  const ContactLaw law = law_from(kE, kTc, 0.5, 0.5);
  const double per_speed = delta_max_per_speed(law, 0.5), e_theory = restitution(law, 0.5);
  std::printf("paper contact (e = %.2f, t_c = %.2f, k_n = %.1f, gamma_n = %.2f), dt = t_c/50: delta_max = %.6f v, "
              "e = %.4f\n", kE, kTc, law.kn, law.gamma_n, per_speed, e_theory);
  EXPECT_NEAR(e_theory, kE, 1e-12);  // the law's own inversion
  for (const Config& c : configs) {
    const double s_min = std::min(c.a.min_semi_axis(), c.b.min_semi_axis());
    const double bound = 0.3 * s_min, v_star = bound / per_speed;
    std::printf("%s: smallest semi-axis %.4f, guard bound %.4f, speed limit v* = %.2f\n", c.name, s_min, bound, v_star);
    // Below: 10 (or v*/2 where v* < 20) and 0.9 v*. Above: 1.1 v*, 3 v*, 10 v*.
    std::vector<double> below = {std::min(10.0, 0.5 * v_star), 0.9 * v_star}, above = {1.1 * v_star, 3 * v_star,
                                                                                      10 * v_star};
    for (double v : below) {
      const Impact r = impact(c.a, c.qa, c.b, c.qb, v);
      const double expect = per_speed * v;
      std::printf("  v = %7.2f: max overlap %.5f (theory %.5f, %+.2e), e = %.5f (%+.2e), energy rise %.1e, "
                  "fallbacks %llu\n", v, r.max_delta, expect, r.max_delta / expect - 1, r.e, r.e / e_theory - 1,
                  r.energy_rise, static_cast<unsigned long long>(r.fallbacks));
      EXPECT_TRUE(r.failure.empty()) << c.name << " v " << v << ": " << r.failure;
      EXPECT_NEAR(r.max_delta / expect, 1.0, 5e-3) << c.name << " v " << v;
      EXPECT_NEAR(r.e / e_theory, 1.0, 1e-2) << c.name << " v " << v;
      EXPECT_LT(r.energy_rise, 1e-9) << c.name << " v " << v;  // the energy never rises
      EXPECT_EQ(r.fallbacks, 0u) << c.name << " v " << v;
      EXPECT_EQ(r.failures, 0u) << c.name << " v " << v;
      EXPECT_TRUE(r.finite && !r.crossed);
    }
    for (double v : above) {
      const Impact r = impact(c.a, c.qa, c.b, c.qb, v);
      std::printf("  v = %7.2f: stopped at step %lld (first overlap beyond the bound at step %lld), "
                  "overlap then %.4f = %.2f of the smallest semi-axis; %s\n", v, static_cast<long long>(r.stop),
                  static_cast<long long>(r.first_beyond), r.max_delta, r.max_delta / s_min,
                  r.failure.substr(0, 60).c_str());
      EXPECT_NE(r.failure.find("beyond time.max_overlap"), std::string::npos) << c.name << " v " << v << ": " << r.failure;
      EXPECT_EQ(r.stop, r.first_beyond) << c.name << " v " << v;  // at the first step beyond, not later
      EXPECT_FALSE(r.crossed) << c.name << " v " << v;
      EXPECT_TRUE(r.finite);
      EXPECT_EQ(r.failures, 0u) << c.name << " v " << v;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// 2b, 2c. Beds of mixed shapes on a plane (slow)

namespace {

constexpr double kPlaneRadius = 1e6;  // the floor: one fixed sphere this large (curvature 1e-6)

// A bed in a box periodic in x and y (side `side`), open in z, on a plane through z = 0: spheres
// (d = 1), rods of AR 2.5 and discs of AR `disc_ar`, all of the volume and mass (1) of the sphere,
// poured by the insert stage into [0, height] and left to fall under gravity g.
Model bed_model(double g, double tc, int n_each, double disc_ar, double side, double height, double dt,
                double rest_ke, std::uint64_t seed) {
  Model m = box_model({sphere("sphere", 0.5, 1.0), spheroid("rod", 2.5, 0.5, 1.0), spheroid("disc", disc_ar, 0.5, 1.0),
                       sphere("plane", kPlaneRadius, 1.0, true)},
                      law_from(kE, tc, 0.5, 0.5), dt, Vec3(0, 0, 0), Vec3(side, side, height), {true, true, false},
                      Vec3(0, 0, -g), 1e6);
  m.schedule.insert_count = {n_each, n_each, n_each, 0};
  m.seed = seed;
  // The settle stage (as a drum fills): the overlap bound is 1 while poured grains land, 0.3
  // from the run stage on, which starts once the bed is at rest (settle()).
  m.schedule.settle_min_time = 1.0;
  m.schedule.settle_max_time = 200.0;
  m.schedule.settle_ke = rest_ke;
  return m;
}
State bed_state(const Model& m) {
  const double side = m.domain.hi.x();
  return make_state(m, {{3, Vec3(side / 2, side / 2, -kPlaneRadius)}});
}
int plane_id(const State& s) { return s.n() - 1; }  // the one fixed particle, after the bulk

// Overlap of bulk particle p with the plane: its extent along -z less its height above the plane's
// surface (which sinks by (dx^2 + dy^2)/(2 R) away from the plane's centre).
double floor_overlap(const Model& m, const State& s, int p) {
  const Vec3 r = min_image(m.domain, s.x[plane_id(s)], s.x[p]);
  const double surface = -kPlaneRadius + std::sqrt(kPlaneRadius * kPlaneRadius - r.x() * r.x() - r.y() * r.y());
  return extent(m.species[s.species[p]], s.q[p], Vec3::UnitZ()) - (s.x[p].z() - surface);
}

// Step through pouring and settling until the settle stage ends (the mean kinetic energy per
// particle below schedule.settle_ke, in m g d) or max_time passes; returns the time it took (or
// -1). Stops on a failure.
double settle(Simulation& sim, double max_time) {
  const double t0 = sim.state().time;
  while (sim.state().time - t0 < max_time && sim.failure().empty()) {
    sim.step();
    if (sim.advance_stage() == Stage::Run) return sim.state().time - t0;
  }
  return -1.0;
}

}  // namespace

// A deep bed under 50 times the drum's gravity: 3 x 70 particles (spheres, rods AR 2.5, discs
// AR 0.5) in a 5 x 5 periodic box, about 8 layers. At the paper's t_c = 0.05 the static overlaps
// of such a bed exceed the overlap guard (0.3 of the smallest semi-axis) already at g = 20 with
// 6 layers (measured: 0.295), so the contacts are 6.25 times stiffer (t_c = 0.02, e = 0.1).
// At rest, statics holds exactly: the plane carries the weight N m g, and as its contacts are
// normal to it and F_n = k_n delta at rest, the floor overlaps sum to N m g / k_n. Likewise the
// contacts across a horizontal plane z = h carry the weight of the particles whose centres are
// above it (a column estimate that needs no assumption on how the stress spreads). Tolerance
// 0.5 %: what is left is the residual motion (KE < 1e-7 m g d per particle).
TEST(Stress, DenseBedUnderFiftyGravities) {
  const double g = 50.0, tc = 0.02;
  const auto t0 = std::chrono::steady_clock::now();
  Model m = bed_model(g, tc, 70, 0.5, 5.0, 16.0, tc / 50, 1e-7, 7);
  Simulation sim(m, bed_state(m));
  sim.advance_stage();
  const double t_rest = settle(sim, 100.0);
  // at rest under the run stage's bound for 50 more collision times: the guards stay silent
  for (int k = 0; k < 2500 && sim.failure().empty(); ++k) sim.step();
  const State& s = sim.state();
  const Model& mm = sim.model();
  const int nb = s.n_bulk;
  std::printf("dense bed: %d bulk particles, g = %.0f, at rest (KE < 1e-7 m g d per particle) after %.2f time "
              "units, %lld steps with 1 more time unit at rest, %ld contacts, %.1f s wall\n", nb, g, t_rest, static_cast<long long>(s.step),
              sim.counters().contacts_last, seconds_since(t0));
  ASSERT_TRUE(sim.failure().empty()) << sim.failure();
  ASSERT_GT(t_rest, 0.0) << "did not come to rest; KE " << sim.ke_per_particle_mgd();
  EXPECT_TRUE(finite_state(s));
  const double kn = mm.law(0, 0).kn, weight = nb * 1.0 * g;
  // the floor
  double sum_delta = 0, max_floor = 0, f_floor = 0;
  int n_floor = 0;
  for (int p = 0; p < nb; ++p) {
    const double d = floor_overlap(mm, s, p);
    if (d > 0) sum_delta += d, ++n_floor, max_floor = std::max(max_floor, d / mm.species[s.species[p]].min_semi_axis());
  }
  const std::vector<ContactRecord> contacts = sim.contacts();
  for (const ContactRecord& c : contacts)
    if (c.j == plane_id(s)) f_floor += c.force.z();
  std::printf("  floor: %d contacts, sum of overlaps %.6f against N m g / k_n = %.6f (%+.2e); the plane's force "
              "%.3f against N m g = %.1f; mean floor overlap %.4f, largest %.3f of the smallest semi-axis\n",
              n_floor, sum_delta, weight / kn, sum_delta * kn / weight - 1, f_floor, weight, sum_delta / n_floor,
              max_floor);
  EXPECT_NEAR(sum_delta * kn / weight, 1.0, 5e-3);
  EXPECT_NEAR(f_floor / weight, 1.0, 5e-3);
  // horizontal cuts
  double top = 0;
  for (int p = 0; p < nb; ++p) top = std::max(top, s.x[p].z());
  for (double frac : {0.25, 0.5, 0.75}) {
    const double h = frac * top;
    int above = 0;
    for (int p = 0; p < nb; ++p) above += s.x[p].z() > h;
    double carried = 0;  // upward force on the particles above h from those below
    for (const ContactRecord& c : contacts) {
      if (c.j == plane_id(s)) continue;
      const bool ia = s.x[c.i].z() > h, ja = s.x[c.j].z() > h;
      if (ia != ja) carried += ia ? c.force.z() : -c.force.z();
    }
    std::printf("  cut at z = %.2f: %d particles above, contacts carry %.2f against their weight %.1f (%+.2e)\n", h,
                above, carried, above * g, carried / (above * g) - 1);
    EXPECT_NEAR(carried / (above * g), 1.0, 5e-3) << "cut at " << h;
  }
  // the largest overlap anywhere, the kernels, the guard
  const RunCounters& c = sim.counters();
  std::printf("  largest overlap %.3f of the smallest semi-axis (guard 0.3); fallbacks %llu, failures %llu\n",
              c.max_overlap, static_cast<unsigned long long>(kernel_sum(c, &KernelCounters::fallbacks)),
              static_cast<unsigned long long>(kernel_sum(c, &KernelCounters::failures)));
  EXPECT_EQ(kernel_sum(c, &KernelCounters::failures), 0u);
  EXPECT_GT(max_floor, 0.05) << "the bed should be compressed noticeably";
}

namespace {

// Inverse effective mass of body p along the normal n through the point `point`:
// 1/m + (b x n) . I^-1 (b x n), b = point - x (0 for a fixed body).
double inverse_mass_along(const Model& m, const State& s, int p, const Vec3& point, const Vec3& n) {
  const Species& sp = m.species[s.species[p]];
  if (sp.fixed) return 0.0;
  const Vec3 bn = (point - s.x[p]).cross(n);
  const Eigen::Matrix3d r = s.q[p].toRotationMatrix();
  const Vec3 body = r.transpose() * bn;
  return 1.0 / sp.mass + (body.array().square() / sp.principal_inertia().array()).sum();
}

// The largest lever term max |b x n|^2 / I_perp of a spheroid over its surface: in a meridian plane
// the point (a cos t, b sin t) has normal ~ (cos t / a, sin t / b), and b x n is normal to that
// plane, so about an axis perpendicular to the symmetry axis (I_perp = m (a^2 + b^2) / 5).
double max_inverse_mass(const Species& sp) {
  if (sp.fixed) return 0.0;
  if (sp.is_sphere()) return 1.0 / sp.mass;
  const double a = sp.semi_axes.x(), b = sp.semi_axes.y();
  double lever = 0.0;
  for (int k = 0; k <= 100000; ++k) {
    const double t = 0.5 * std::numbers::pi * k / 100000, c = std::cos(t), s = std::sin(t);
    lever = std::max(lever, std::abs(c * s * (a / b - b / a)) / std::sqrt(c * c / (a * a) + s * s / (b * b)));
  }
  return 1.0 / sp.mass + lever * lever / sp.inertia_body.y();
}


// A bed of 3 x 40 (spheres, rods AR 2.5, discs AR 0.2) in a 5 x 5 periodic box on a plane,
// g = 1, the paper's contact, settled at t_c/50 to KE < 1e-6 m g d per particle, and the
// Verlet limit of its stiffest contact. Velocity Verlet with a linear spring is stable for
// omega dt < 2, omega = sqrt(k_n w), w the pair's inverse effective mass along the normal, lever
// arms included. The bed's stiffest pairs are disc rims (AR 0.2: a disc touched at its rim along
// its axis has w = 1/m + L^2/I_perp = 4.08/m), so its limit is near t_c/4, not the t_c/1.95 of two
// spheres.
struct RestedBed {
  Model model;
  State rest;
  double dt_limit = 0;  // 2 / sqrt(k_n w) for the bed's stiffest contact
};
RestedBed rested_bed() {
  const auto t0 = std::chrono::steady_clock::now();
  const Model m = bed_model(1.0, kTc, 40, 0.2, 5.0, 14.0, kTc / 50, 1e-6, 5);
  Simulation settled(m, bed_state(m));
  settled.advance_stage();
  const double t_rest = settle(settled, 300.0);
  EXPECT_TRUE(settled.failure().empty()) << settled.failure();
  EXPECT_GT(t_rest, 0.0) << "the bed did not come to rest at t_c/50";
  const Model& mm = settled.model();
  const State& rest = settled.state();
  const double kn = mm.law(0, 0).kn;
  std::printf("bed of %d (spheres, rods AR 2.5, discs AR 0.2) at rest after %.1f time units at t_c/50, %.1f s "
              "wall\n", rest.n_bulk, t_rest, seconds_since(t0));
  for (int a = 0; a < 3; ++a)  // over every possible contact
    for (int b = a; b < 4; ++b) {
      const double w = max_inverse_mass(mm.species[a]) + max_inverse_mass(mm.species[b]);
      std::printf("  %-6s-%-6s largest 1/m_eff %.3f: undamped Verlet limit dt < 2/sqrt(k_n w) = %.4f t_c\n",
                  mm.species[a].name.c_str(), mm.species[b].name.c_str(), w, 2 / std::sqrt(kn * w) / kTc);
    }
  double w_bed = 0;  // over the contacts of the bed
  for (const ContactRecord& c : settled.contacts()) {
    const Vec3 xj = rest.x[c.i] + min_image(mm.domain, rest.x[c.i], rest.x[c.j]);  // j's image next to i
    const ContactGeometry g = pair_geometry(mm.species[rest.species[c.i]], Pose{rest.x[c.i], rest.q[c.i]},
                                            mm.species[rest.species[c.j]], Pose{xj, rest.q[c.j]});
    w_bed = std::max(w_bed, inverse_mass_along(mm, rest, c.i, g.point, g.n) +
                                inverse_mass_along(mm, rest, c.j, g.point - xj + rest.x[c.j], g.n));
  }
  RestedBed r{mm, rest, 2 / std::sqrt(kn * w_bed)};
  std::printf("  stiffest contact of the bed: 1/m_eff %.3f, limit %.4f t_c\n", w_bed, r.dt_limit / kTc);
  return r;
}

struct Continued {
  int steps = 0;
  double ke_max = 0, moved = 0;  // largest KE per particle (m g d), largest displacement (d)
  bool finite = true;
  std::string failure;
};
// The rested bed continued at time step dt for 5 time units or until a guard stops it.
Continued continue_at(const RestedBed& bed, double dt) {
  Model m = bed.model;
  m.dt = dt;
  State s = bed.rest;
  s.energy_floor = std::numeric_limits<double>::quiet_NaN();  // the energy guard starts afresh
  Simulation sim(m, s);
  Continued r;
  const int steps = static_cast<int>(5.0 / dt);
  for (; r.steps < steps && sim.failure().empty(); ++r.steps) {
    sim.step();
    r.ke_max = std::max(r.ke_max, sim.ke_per_particle_mgd());
  }
  for (int p = 0; p < s.n_bulk; ++p)
    r.moved = std::max(r.moved, min_image(m.domain, s.x[p], sim.state().x[p]).norm());
  r.finite = finite_state(sim.state());
  r.failure = sim.failure();
  std::printf("  dt = %.4f t_c (%.2f of the limit): %d steps, KE max %.2e m g d, largest move %.2e d; %s\n",
              dt / kTc, dt / bed.dt_limit, r.steps, r.ke_max, r.moved,
              r.failure.empty() ? "no failure" : r.failure.substr(0, 70).c_str());
  return r;
}

bool guard_message(const std::string& f) {
  return f.find("mechanical energy rose") != std::string::npos || f.find("beyond time.max_overlap") != std::string::npos;
}

}  // namespace

// Beyond the Verlet limit of its stiffest contact (1.1 and 1.5 times) the bed at rest must be
// stopped by the energy or the overlap guard within 5 time units, its state still finite (what
// failed.h5 would hold); at the default t_c/50 it stays at rest (KE < 1e-4 m g d, no particle
// moving 0.05 d).
TEST(Stress, TimeStepBeyondTheStabilityLimitStopsWithAGuard) {
  const RestedBed bed = rested_bed();
  ASSERT_GT(bed.dt_limit, 1.1 * kTc / 5) << "t_c/5 should lie below the bed's Verlet limit";
  const Continued ref = continue_at(bed, kTc / 50);
  EXPECT_TRUE(ref.failure.empty()) << ref.failure;
  EXPECT_LT(ref.ke_max, 1e-4);
  EXPECT_LT(ref.moved, 0.05);
  for (double f : {1.1, 1.5}) {
    const Continued r = continue_at(bed, f * bed.dt_limit);
    EXPECT_TRUE(guard_message(r.failure)) << f << " x the limit: " << (r.failure.empty() ? "ran on" : r.failure);
    EXPECT_TRUE(r.finite) << f << " x the limit";
  }
}

// Below the Verlet limit the bed must stay at rest, and beds poured at large steps must come to
// rest. Until 2026-12-13 they did not from about t_c/30 on, far inside the Verlet limit: the
// dashpots were explicit between the contacts of a particle (tangential: Adams-Bashforth predicted
// velocities; normal: implicit per pair only), and a particle with several contacts carries the
// damping of all of them (a sphere's spin with 6 contacts is damped at c dt = 0.4 at t_c/50, 2 at
// t_c/10). Now kick() makes every dashpot implicit in v_{n+1} (docs/contact-model.md).
//  (a) the rested bed continued at t_c/40 .. t_c/5 (up to 0.78 of the Verlet limit): no guard,
//      KE below 1e-4 m g d, no particle moving 0.05 d (before: creeping from t_c/33, 0.8 d at
//      t_c/25, guards from t_c/20);
//  (b) beds poured and settled at t_c/20 and t_c/10 (spheres alone also t_c/5), spheres alone and
//      the mixed bed: at rest (KE < 1e-6 m g d per particle) within 100 time units, no guard
//      (before: spheres at t_c/20 still at 5e-3 m g d after 100 time units, the energy guard at
//      t_c/10; the mixed bed stopped by the energy guard at t_c/20, the overlap guard at t_c/10).
TEST(Stress, TimeStepBelowTheStabilityLimitStaysAtRest) {
  const RestedBed bed = rested_bed();
  for (double div : {40.0, 33.0, 25.0, 20.0, 10.0, 5.0}) {
    const double dt = kTc / div;
    const Continued r = continue_at(bed, dt);
    EXPECT_TRUE(r.failure.empty()) << "dt t_c/" << div << ": " << r.failure;
    EXPECT_LT(r.ke_max, 1e-4) << "dt t_c/" << div;
    EXPECT_LT(r.moved, 0.05) << "dt t_c/" << div;
    EXPECT_TRUE(r.finite);
  }
  for (const bool mixed : {false, true}) {
    // (the mixed bed at t_c/5 is stopped by the overlap guard while filling: grains falling onto
    // AR 0.2 discs, 5 steps per collision; not a dashpot matter)
    for (double div : mixed ? std::vector<double>{20.0, 10.0} : std::vector<double>{20.0, 10.0, 5.0}) {
      const auto t0 = std::chrono::steady_clock::now();
      Model m = bed_model(1.0, kTc, 40, 0.2, 5.0, 14.0, kTc / div, 1e-6, 5);
      if (!mixed) m.schedule.insert_count = {120, 0, 0, 0};
      m.schedule.settle_max_time = 100.0;
      Simulation sim(m, bed_state(m));
      sim.advance_stage();
      const double t_rest = settle(sim, 150.0);
      std::printf("  %s poured at t_c/%.0f: %s after %.1f time units (KE %.2e m g d), %.1f s wall; %s\n",
                  mixed ? "mixed bed" : "120 spheres", div, t_rest > 0 && !sim.counters().settle_hit_max ? "at rest" : "NOT at rest",
                  sim.counters().settle_end_time, sim.counters().settle_end_ke, seconds_since(t0),
                  sim.failure().empty() ? "no failure" : sim.failure().substr(0, 70).c_str());
      EXPECT_TRUE(sim.failure().empty()) << sim.failure();
      EXPECT_GT(t_rest, 0.0);
      EXPECT_FALSE(sim.counters().settle_hit_max) << "KE " << sim.counters().settle_end_ke;
      EXPECT_LT(sim.counters().settle_end_ke, 1e-6);
    }
  }
}
