// Scene parsing: the paper's drum as built in, overrides, the exact round trip of the resolved
// document, the example scenes in data/scenes/, and one test per class of bad input.
// Expected values are computed here from the formulas with literal numbers (design.md §2), not by
// calling the parser's helpers.
#include "scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <string>
#include <vector>

namespace tumbler {
namespace {

constexpr double kPi = 3.14159265358979323846;

Scene builtin() { return parse_scene(builtin_drum_toml(), "<builtin:drum>"); }

std::string temp_path(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(testing::TempDir()) / "tumbler_scene";
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = temp_path(name);
  std::ofstream(path) << text;
  return path;
}

// The SceneError message of loading `text` from a file `name`, or a test failure.
std::string error_of(const std::string& name, const std::string& text, const Overrides& ov = {}) {
  const std::string path = write_temp(name, text);
  try {
    load_scene(path, ov);
  } catch (const SceneError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no SceneError for " << name << ":\n" << text;
  return "";
}

void expect_contains(const std::string& msg, std::initializer_list<std::string> parts) {
  for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
}

// name, key, "allowed": what every value error must say.
void expect_value_error(const std::string& name, const std::string& text, const std::string& key) {
  const std::string msg = error_of(name, text);
  expect_contains(msg, {name, key, "allowed"});
}

void expect_same_model(const Model& a, const Model& b) {
  ASSERT_EQ(a.n_species(), b.n_species());
  for (int s = 0; s < a.n_species(); ++s) {
    const Species &x = a.species[s], &y = b.species[s];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.shape, y.shape);
    EXPECT_EQ(x.radius, y.radius);
    EXPECT_EQ(x.density, y.density);
    EXPECT_EQ(x.mass, y.mass);
    EXPECT_EQ(x.inertia, y.inertia);
    EXPECT_EQ(x.fixed, y.fixed);
  }
  ASSERT_EQ(a.laws.size(), b.laws.size());
  for (std::size_t i = 0; i < a.laws.size(); ++i) {
    EXPECT_EQ(a.laws[i].kn, b.laws[i].kn);
    EXPECT_EQ(a.laws[i].gamma_n, b.laws[i].gamma_n);
    EXPECT_EQ(a.laws[i].kt, b.laws[i].kt);
    EXPECT_EQ(a.laws[i].gamma_t, b.laws[i].gamma_t);
    EXPECT_EQ(a.laws[i].mu, b.laws[i].mu);
  }
  EXPECT_EQ(a.domain.lo, b.domain.lo);
  EXPECT_EQ(a.domain.hi, b.domain.hi);
  EXPECT_EQ(a.domain.periodic, b.domain.periodic);
  EXPECT_EQ(a.gravity, b.gravity);
  EXPECT_EQ(a.dt, b.dt);
  EXPECT_EQ(a.skin, b.skin);
  EXPECT_EQ(a.max_overlap, b.max_overlap);
  EXPECT_EQ(a.wall.centre, b.wall.centre);
  EXPECT_EQ(a.wall.omega, b.wall.omega);
  EXPECT_EQ(a.schedule.insert_count, b.schedule.insert_count);
  EXPECT_EQ(a.schedule.insert_speed, b.schedule.insert_speed);
  EXPECT_EQ(a.schedule.settle_min_time, b.schedule.settle_min_time);
  EXPECT_EQ(a.schedule.settle_max_time, b.schedule.settle_max_time);
  EXPECT_EQ(a.schedule.settle_ke, b.schedule.settle_ke);
  EXPECT_EQ(a.schedule.run_time, b.schedule.run_time);
  EXPECT_EQ(a.output.interval, b.output.interval);
  EXPECT_EQ(a.output.start, b.output.start);
  EXPECT_EQ(a.output.end, b.output.end);
  EXPECT_EQ(a.output.contacts, b.output.contacts);
  EXPECT_EQ(a.output.contacts_every, b.output.contacts_every);
  EXPECT_EQ(a.output.contacts_start, b.output.contacts_start);
  EXPECT_EQ(a.output.tracks_every, b.output.tracks_every);
  EXPECT_EQ(a.output.tracks_start, b.output.tracks_start);
  EXPECT_EQ(a.output.precision, b.output.precision);
  EXPECT_EQ(a.output.decimals, b.output.decimals);
  EXPECT_EQ(a.output.checkpoint_interval_wall, b.output.checkpoint_interval_wall);
  EXPECT_EQ(a.output.progress_interval_wall, b.output.progress_interval_wall);
  EXPECT_EQ(a.drum_radius, b.drum_radius);
  EXPECT_EQ(a.seed, b.seed);
  EXPECT_EQ(a.scene_kind, b.scene_kind);
  EXPECT_EQ(a.resolved_toml, b.resolved_toml);
}

void expect_same_state(const State& a, const State& b) {
  ASSERT_EQ(a.n(), b.n());
  EXPECT_EQ(a.n_bulk, b.n_bulk);
  EXPECT_EQ(a.species, b.species);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.v, b.v);
  EXPECT_EQ(a.w, b.w);
  EXPECT_EQ(a.x_ref, b.x_ref);
  EXPECT_EQ(a.stage, b.stage);
  EXPECT_EQ(a.time, b.time);
}

// Parse the resolved document again: the same Model (and initial State), bit for bit.
void expect_round_trip(const Scene& s) {
  const Scene again = parse_scene(s.model.resolved_toml, "resolved.toml");
  expect_same_model(s.model, again.model);
  expect_same_state(s.initial, again.initial);
  EXPECT_EQ(again.model.scene_text, s.model.resolved_toml);
  EXPECT_EQ(again.model.scene_path, "resolved.toml");
}

// A box with three species, explicit particles in mixed order (two overlapping fixed ones) and
// random insertion of two species.
const std::string kBox = R"(kind = "box"
seed = 3
[gravity]
g = [0, 0, 0]
[box]
lo = [0, 0, 0]
hi = [10, 8, 6]
periodic = [true, false, true]
end_time = 5
output_start = 1
[[species]]
name = "small"
radius = 0.25
[[species]]
name = "big"
radius = 0.5
density = 2
[[species]]
name = "wall"
radius = 0.5
fixed = true
[[particles]]
species = "wall"
position = [1, 0.5, 1]
[[particles]]
species = "small"
position = [3, 4, 3]
velocity = [1, 0, 0]
[[particles]]
species = "wall"
position = [1.5, 0.5, 1]
[[particles]]
species = "big"
position = [9.8, 4, 3]
angular_velocity = [0, 1, 0]
orientation = [0.7071067811865476, 0, 0.7071067811865476, 0]
[[insert]]
species = "small"
count = 20
speed = 0.5
[[insert]]
species = "big"
count = 5
speed = 0.5
)";

// Two bulk spheres of radius 0.5 in a periodic box of side 10, at the given x positions, after
// one fixed sphere far away (so file index and state index differ).
std::string pair_box(double x0, double x1) {
  return "kind = \"box\"\n[box]\nlo = [0, 0, 0]\nhi = [10, 10, 10]\nperiodic = [true, true, true]\n"
         "end_time = 1\n[[species]]\nname = \"s\"\nradius = 0.5\n[[species]]\nname = \"w\"\n"
         "radius = 0.5\nfixed = true\n[[particles]]\nspecies = \"w\"\nposition = [5, 5, 9]\n"
         "[[particles]]\nspecies = \"s\"\nposition = [" + std::to_string(x0) + ", 5, 5]\n"
         "[[particles]]\nspecies = \"s\"\nposition = [" + std::to_string(x1) + ", 5, 5]\n";
}

// ---------------------------------------------------------------------------------------------
// The built-in drum (design.md §2)

TEST(BuiltinDrum, ContactLawsFollowFromRestitutionAndCollisionTime) {
  const Model m = builtin().model;
  const double kn = 0.5 * (kPi * kPi + std::log(0.1) * std::log(0.1)) / (0.05 * 0.05);
  const double gn = -2.0 * 0.5 * std::log(0.1) / 0.05;
  EXPECT_NEAR(kn, 3034.0, 0.5);  // the design note's numbers
  EXPECT_NEAR(gn, 46.05, 0.01);
  ASSERT_EQ(m.n_species(), 3);
  ASSERT_EQ(m.laws.size(), 9u);
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      const ContactLaw& l = m.law(a, b);
      EXPECT_NEAR(l.kn, kn, 1e-9 * kn);
      EXPECT_NEAR(l.gamma_n, gn, 1e-9 * gn);
      EXPECT_NEAR(l.kt, 2.0 / 7.0 * kn, 1e-9 * kn);
      EXPECT_NEAR(l.gamma_t, 2.0 / 7.0 * gn, 1e-9 * gn);
      EXPECT_EQ(l.mu, 0.5);
    }
  }
}

TEST(BuiltinDrum, SpeciesAreUnitSpheresAndAFixedWall) {
  const Model m = builtin().model;
  EXPECT_EQ(m.species[0].name, "spheres");
  EXPECT_EQ(m.species[1].name, "spheroids");
  EXPECT_EQ(m.species[2].name, "wall");
  for (int s = 0; s < 2; ++s) {
    EXPECT_EQ(m.species[s].radius, 0.5);
    EXPECT_NEAR(m.species[s].mass, 1.0, 1e-12);
    EXPECT_NEAR(m.species[s].inertia, 0.4 * 0.25, 1e-12);
    EXPECT_FALSE(m.species[s].fixed);
  }
  EXPECT_EQ(m.species[2].radius, 0.25);
  EXPECT_TRUE(m.species[2].fixed);
  EXPECT_EQ(m.scene_kind, "drum");
  EXPECT_EQ(m.scene_path, "<builtin:drum>");
  EXPECT_EQ(m.seed, 1u);
}

TEST(BuiltinDrum, RotationScheduleAndOutput) {
  const Model m = builtin().model;
  const double omega = std::sqrt(0.01 / 15.0);
  EXPECT_NEAR(m.wall.omega, omega, 1e-15);
  EXPECT_NEAR(m.wall.omega, 0.02582, 1e-5);
  EXPECT_EQ(m.wall.centre, Vec3::Zero());
  EXPECT_NEAR(m.schedule.run_time, 11.5 * 2 * kPi / omega, 1e-9);
  EXPECT_NEAR(m.output.start, 10.0 * 2 * kPi / omega, 1e-9);
  EXPECT_EQ(m.output.end, m.schedule.run_time);
  // The stored streams of the paper drum (docs/benchmarks.md, "storage"): particles and contacts
  // every 0.03 over the last 1.5 turns, tracks every 0.06 over the last 5.
  EXPECT_EQ(m.output.interval, 0.03);
  EXPECT_TRUE(m.output.contacts);
  EXPECT_EQ(m.output.contacts_every, 1);
  EXPECT_EQ(m.output.contacts_start, m.output.start);
  EXPECT_EQ(m.output.tracks_every, 2);
  EXPECT_NEAR(m.output.tracks_start, 6.5 * 2 * kPi / omega, 1e-9);
  EXPECT_EQ(m.output.precision, Precision::Fixed);
  EXPECT_EQ(m.output.decimals, 2);
  EXPECT_EQ(m.schedule.insert_count, (std::vector<int>{1000, 1000, 0}));
  EXPECT_EQ(m.schedule.settle_min_time, 10.0);
  EXPECT_EQ(m.schedule.settle_max_time, 300.0);
  EXPECT_EQ(m.schedule.settle_ke, 1e-4);
  EXPECT_NEAR(m.dt, 0.001, 1e-15);
  EXPECT_EQ(m.skin, 0.1);
  EXPECT_EQ(m.gravity, Vec3(0, 0, -1));
  EXPECT_EQ(m.drum_radius, 15.0);
}

TEST(BuiltinDrum, DomainIsPeriodicOnlyAlongTheAxis) {
  const Model m = builtin().model;
  EXPECT_EQ(m.domain.periodic, (std::array<bool, 3>{false, true, false}));
  EXPECT_EQ(m.domain.lo, Vec3(-15.5, 0.0, -15.5));
  EXPECT_EQ(m.domain.hi, Vec3(15.5, 6.0, 15.5));
}

TEST(BuiltinDrum, WallIsAGridOfTouchingSpheresOnTheCylinder) {
  const State s = builtin().initial;
  ASSERT_EQ(s.n(), 12 * 188);
  EXPECT_EQ(s.n_bulk, 0);
  EXPECT_EQ(s.stage, Stage::Insert);
  EXPECT_EQ(s.time, 0.0);
  for (int i = 0; i < s.n(); ++i) {
    EXPECT_EQ(s.species[i], 2);
    EXPECT_NEAR(std::hypot(s.x[i].x(), s.x[i].z()), 15.0, 1e-12);
    EXPECT_GT(s.x[i].y(), 0.0);
    EXPECT_LT(s.x[i].y(), 6.0);
    EXPECT_EQ(s.x_ref[i], s.x[i]);
    EXPECT_EQ(s.v[i], Vec3::Zero());
    EXPECT_EQ(s.w[i], Vec3::Zero());
  }
  // Each wall sphere has four nearest neighbours (two around, two along y through the periodic
  // boundary) at the wall diameter 0.5.
  for (int i = 0; i < s.n(); ++i) {
    std::vector<double> d;
    for (int j = 0; j < s.n(); ++j) {
      if (j == i) continue;
      Vec3 dx = s.x[j] - s.x[i];
      dx.y() -= 6.0 * std::round(dx.y() / 6.0);
      d.push_back(dx.norm());
    }
    std::partial_sort(d.begin(), d.begin() + 5, d.end());
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(d[k], 0.5, 1e-2) << "particle " << i;
    EXPECT_GT(d[4], 0.6) << "particle " << i;
  }
}

TEST(BuiltinDrum, EmptySceneIsTheBuiltinDrum) {
  const Scene a = builtin(), b = parse_scene("", "empty.toml");
  expect_same_model(a.model, b.model);
  expect_same_state(a.initial, b.initial);
}

// ---------------------------------------------------------------------------------------------
// Overrides and the resolved document

TEST(Overrides, ChangeValues) {
  const Scene s = parse_scene(builtin_drum_toml(), "<builtin:drum>",
                              {{"drum.froude", "0.04"},
                               {"seed", "7"},
                               {"contact.restitution", "0.5"},
                               {"output.precision", "single"},  // a bare word is a string
                               {"gravity.g", "[0, 0, -2]"},
                               {"drum.n_spheres", "10"},
                               {"time.dt", "0.002"},
                               {"time.max_overlap", "0.25"},
                               {"contact.solver_tolerance", "1e-6"},
                               {"contact.solver_max_iterations", "12"}});
  const Model& m = s.model;
  EXPECT_EQ(m.max_overlap, 0.25);
  EXPECT_EQ(m.solver.tolerance, 1e-6);
  EXPECT_EQ(m.solver.max_iterations, 12);
  EXPECT_NEAR(m.wall.omega, std::sqrt(0.04 * 2.0 / 15.0), 1e-15);
  EXPECT_EQ(m.seed, 7u);
  EXPECT_NEAR(m.law(0, 0).kn, 0.5 * (kPi * kPi + std::log(0.5) * std::log(0.5)) / 0.0025, 1e-9);
  EXPECT_EQ(m.output.precision, Precision::Single);
  EXPECT_EQ(m.gravity, Vec3(0, 0, -2));
  EXPECT_EQ(m.schedule.insert_count, (std::vector<int>{10, 1000, 0}));
  EXPECT_EQ(m.dt, 0.002);
  expect_contains(m.resolved_toml, {"froude = 0.04", "seed = 7", "precision = \"single\""});
  EXPECT_EQ(m.scene_text, builtin_drum_toml());  // the raw text, without the overrides
}

TEST(Overrides, AddSectionsMissingFromTheFile) {
  const Model m = parse_scene("", "empty.toml", {{"fill.settle_ke", "1e-3"},
                                                 {"contact.wall_friction", "1"}}).model;
  EXPECT_EQ(m.schedule.settle_ke, 1e-3);
  EXPECT_EQ(m.law(0, 2).mu, 1.0);
  EXPECT_EQ(m.law(2, 1).mu, 1.0);
  EXPECT_EQ(m.law(0, 1).mu, 0.5);
}

TEST(Overrides, UnknownKeyIsAnError) {
  const std::string msg = error_of("ov.toml", "", {{"drum.radus", "3"}});
  expect_contains(msg, {"unknown key 'drum.radus'", "ov.toml", "did you mean 'drum.radius'?"});
  expect_contains(error_of("ov2.toml", "", {{"sed", "3"}}), {"unknown key 'sed'", "'seed'"});
}

TEST(Overrides, KeyOfTheOtherKindIsAnError) {
  expect_contains(error_of("ov3.toml", "", {{"box.end_time", "3"}}),
                  {"ov3.toml", "[box]", "allowed"});
}

TEST(Overrides, BadValueTextIsAnError) {
  expect_contains(error_of("ov4.toml", "", {{"drum.radius", "[1,"}}),
                  {"ov4.toml", "drum.radius", "allowed"});
  const std::string msg = error_of("ov5.toml", "", {{"contact.restitution", "2"}});
  expect_contains(msg, {"ov5.toml", "contact.restitution = 2 is out of range", "allowed",
                        "set by an override"});
}

TEST(Resolved, RoundTripOfTheBuiltinDrumIsExact) { expect_round_trip(builtin()); }

TEST(Resolved, RoundTripWithOverridesIsExact) {
  const Scene s = parse_scene(builtin_drum_toml(), "<builtin:drum>",
                              {{"drum.froude", "0.0123456789"},
                               {"contact.collision_time", "0.03"},
                               {"contact.friction", "0.3"},
                               {"drum.radius", "12.3"},
                               {"drum.particle_density", "1.1"},
                               {"time.max_overlap", "0.123456789"}});
  expect_round_trip(s);
  // Derived defaults are written out: dt = t_c/50, wall_friction = friction, reference mass.
  const Model again = parse_scene(s.model.resolved_toml, "r.toml").model;
  EXPECT_EQ(again.dt, 0.03 / 50);
  EXPECT_EQ(again.law(0, 2).mu, 0.3);
  EXPECT_NEAR(again.law(0, 0).kn,
              0.5 * 1.1 * (kPi / 6) * (kPi * kPi + std::log(0.1) * std::log(0.1)) / 0.0009, 1e-9);
}

TEST(Resolved, RoundTripOfABoxIsExact) { expect_round_trip(parse_scene(kBox, "box.toml")); }

TEST(Resolved, IsCompleteTomlWithEveryKey) {
  const std::string& r = builtin().model.resolved_toml;
  for (const char* key :
       {"kind =", "seed =", "[contact]", "restitution =", "collision_time =", "friction =",
        "wall_friction =", "tangential_stiffness =", "tangential_damping =", "reference_mass =",
        "[time]", "dt =", "skin =", "[gravity]", "g =", "[output]", "interval =", "contacts =",
        "precision =", "checkpoint_interval =", "progress_interval =", "[drum]", "radius =",
        "depth =", "wall_diameter =", "froude =", "aspect_ratio =", "n_spheres =",
        "n_spheroids =", "rotations =", "output_rotations =", "particle_density =", "[fill]",
        "settle_min_time =", "settle_max_time =", "settle_ke ="})
    EXPECT_NE(r.find(key), std::string::npos) << key;
  EXPECT_NE(r.find("tangential_stiffness = 0.2857142857142857\n"), std::string::npos);
}

// ---------------------------------------------------------------------------------------------
// Box scenes

TEST(Box, ParticlesBulkFirstThenFixedInFileOrder) {
  const Scene s = parse_scene(kBox, "box.toml");
  const Model& m = s.model;
  ASSERT_EQ(s.initial.n(), 4);
  EXPECT_EQ(s.initial.n_bulk, 2);
  EXPECT_EQ(s.initial.species, (std::vector<int>{0, 1, 2, 2}));
  EXPECT_EQ(s.initial.x[0], Vec3(3, 4, 3));
  EXPECT_EQ(s.initial.v[0], Vec3(1, 0, 0));
  EXPECT_EQ(s.initial.x[1], Vec3(9.8, 4, 3));
  EXPECT_EQ(s.initial.w[1], Vec3(0, 1, 0));
  EXPECT_EQ(s.initial.x[2], Vec3(1, 0.5, 1));
  EXPECT_EQ(s.initial.x[3], Vec3(1.5, 0.5, 1));
  EXPECT_EQ(s.initial.x_ref[2], s.initial.x[2]);
  EXPECT_EQ(s.initial.x_ref[3], s.initial.x[3]);
  EXPECT_EQ(s.initial.stage, Stage::Insert);

  EXPECT_EQ(m.scene_kind, "box");
  EXPECT_EQ(m.seed, 3u);
  EXPECT_NEAR(m.species[0].mass, (6 / kPi) * (4.0 / 3.0) * kPi * 0.25 * 0.25 * 0.25, 1e-15);
  EXPECT_NEAR(m.species[1].mass, 2.0 * (4.0 / 3.0) * kPi * 0.125, 1e-15);
  EXPECT_NEAR(m.species[1].inertia, 0.4 * m.species[1].mass * 0.25, 1e-15);
  EXPECT_TRUE(m.species[2].fixed);
  // reference mass: the first non-fixed species, "small"
  const double m_eff = m.species[0].mass / 2;
  EXPECT_NEAR(m.law(1, 1).kn, m_eff * (kPi * kPi + std::log(0.1) * std::log(0.1)) / 0.0025, 1e-9);
  EXPECT_EQ(m.domain.lo, Vec3(0, 0, 0));
  EXPECT_EQ(m.domain.hi, Vec3(10, 8, 6));
  EXPECT_EQ(m.domain.periodic, (std::array<bool, 3>{true, false, true}));
  EXPECT_EQ(m.schedule.insert_count, (std::vector<int>{20, 5, 0}));
  EXPECT_EQ(m.schedule.insert_speed, 0.5);
  EXPECT_EQ(m.schedule.settle_max_time, 0.0);
  EXPECT_EQ(m.schedule.run_time, 5.0);
  EXPECT_EQ(m.output.start, 1.0);
  EXPECT_EQ(m.output.end, 5.0);
  EXPECT_EQ(m.drum_radius, 0.0);
  EXPECT_EQ(m.wall.omega, 0.0);
  EXPECT_EQ(m.gravity, Vec3::Zero());
}

TEST(Box, TouchingParticlesAreAccepted) {
  EXPECT_NO_THROW(parse_scene(pair_box(4.0, 5.0), "touch.toml"));
  EXPECT_NO_THROW(parse_scene(pair_box(0.25, 9.25), "touch_periodic.toml"));
}

// ---------------------------------------------------------------------------------------------
// Bad input

TEST(BadInput, MissingFile) {
  const std::string path = temp_path("does_not_exist.toml");
  try {
    load_scene(path);
    ADD_FAILURE() << "no SceneError";
  } catch (const SceneError& e) {
    EXPECT_EQ(std::string(e.what()),
              "cannot open scene file '" + path + "': No such file or directory");
  }
}

TEST(BadInput, DirectoryInsteadOfFile) {
  const std::string dir = temp_path("a_directory.toml");
  std::filesystem::create_directories(dir);
  try {
    load_scene(dir);
    ADD_FAILURE() << "no SceneError";
  } catch (const SceneError& e) {
    expect_contains(e.what(), {"cannot open scene file", "a_directory.toml"});
  }
}

TEST(BadInput, SyntaxErrorHasLineAndColumn) {
  const std::string msg = error_of("syntax.toml", "[contact]\nrestitution = = 0.1\n");
  expect_contains(msg, {"syntax.toml", "TOML syntax error", "line 2", "column"});
}

TEST(BadInput, UnknownKeySuggestsTheClosest) {
  const std::string path = write_temp("scene.toml", "[contact]\nrestitutoin = 0.5\n");
  try {
    load_scene(path);
    ADD_FAILURE() << "no SceneError";
  } catch (const SceneError& e) {
    EXPECT_EQ(std::string(e.what()), "unknown key 'contact.restitutoin' in " + path +
                                         " (did you mean 'contact.restitution'?)");
  }
}

TEST(BadInput, UnknownKeysEverywhere) {
  expect_contains(error_of("u1.toml", "[drum]\nbanana = 1\n"),
                  {"u1.toml", "unknown key 'drum.banana'", "allowed keys in [drum]"});
  expect_contains(error_of("u2.toml", "[contcat]\nrestitution = 0.5\n"),
                  {"u2.toml", "unknown key 'contcat'", "did you mean 'contact'?"});
  expect_contains(error_of("u3.toml", "[drum]\nfriction = 0.3\n"),
                  {"u3.toml", "unknown key 'drum.friction'", "did you mean 'contact.friction'?"});
  expect_contains(error_of("u4.toml", kBox + "[[species]]\nname = \"x\"\nradus = 1\n"),
                  {"u4.toml", "unknown key 'species[3].radus'", "did you mean 'species[3].radius'?"});
  expect_contains(error_of("u5.toml", kBox + "[[particles]]\nspecies = \"big\"\npositon = [5,5,5]\n"),
                  {"u5.toml", "unknown key 'particles[4].positon'", "'particles[4].position'"});
  expect_contains(error_of("u6.toml", kBox + "[[insert]]\nspecies = \"big\"\ncuont = 3\n"),
                  {"u6.toml", "unknown key 'insert[2].cuont'", "'insert[2].count'"});
}

TEST(BadInput, WrongType) {
  expect_value_error("t1.toml", "[contact]\nrestitution = \"high\"\n", "contact.restitution");
  expect_value_error("t2.toml", "[drum]\nn_spheres = 10.5\n", "drum.n_spheres");
  expect_value_error("t3.toml", "[gravity]\ng = [0, -1]\n", "gravity.g");
  expect_value_error("t4.toml", "[output]\ncontacts = 1\n", "output.contacts");
  expect_value_error("t5.toml", "contact = 3\n", "contact");
  expect_value_error("t6.toml", "kind = \"box\"\nspecies = 3\n", "species");
  expect_contains(error_of("t7.toml", "[contact]\nrestitution = \"high\"\n"), {"wrong type"});
  // integers are fine where a real number is expected
  EXPECT_EQ(parse_scene("[drum]\nradius = 20\n", "int.toml").model.drum_radius, 20.0);
}

TEST(BadInput, OutOfRangeMessage) {
  const std::string path = write_temp("scene.toml", "[contact]\nrestitution = 1.5\n");
  try {
    load_scene(path);
    ADD_FAILURE() << "no SceneError";
  } catch (const SceneError& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path + ": contact.restitution = 1.5 is out of range; allowed: "
                               "0 < restitution <= 1", 0), 0u) << msg;
  }
}

TEST(BadInput, OutOfRangeEverywhere) {
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"[contact]\ncollision_time = 0", "contact.collision_time"},
      {"[contact]\nrestitution = 0", "contact.restitution"},
      {"[contact]\nfriction = -1", "contact.friction"},
      {"[contact]\nwall_friction = -0.1", "contact.wall_friction"},
      {"[contact]\ntangential_stiffness = 1.5", "contact.tangential_stiffness"},
      {"[contact]\ntangential_damping = -0.1", "contact.tangential_damping"},
      {"[contact]\nreference_mass = 0", "contact.reference_mass"},
      {"[contact]\nsolver_tolerance = 0.5", "contact.solver_tolerance"},
      {"[contact]\nsolver_max_iterations = 0", "contact.solver_max_iterations"},
      {"[time]\ndt = 0.02", "time.dt"},
      {"[time]\nskin = 0", "time.skin"},
      {"[time]\nmax_overlap = 1.5", "time.max_overlap"},
      {"[output]\ninterval = 0", "output.interval"},
      {"[output]\nprecision = \"half\"", "output.precision"},
      {"[output]\ncheckpoint_interval = 0", "output.checkpoint_interval"},
      {"[output]\nprogress_interval = -1", "output.progress_interval"},
      {"[drum]\nradius = -1", "drum.radius"},
      {"[drum]\ndepth = 0", "drum.depth"},
      {"[drum]\nwall_diameter = 0", "drum.wall_diameter"},
      {"[drum]\nfroude = 1", "drum.froude"},
      {"[drum]\naspect_ratio = 5", "drum.aspect_ratio"},
      {"[drum]\nn_spheres = -1", "drum.n_spheres"},
      {"[drum]\nn_spheroids = -1", "drum.n_spheroids"},
      {"[drum]\nrotations = -1", "drum.rotations"},
      {"[drum]\noutput_rotations = 0", "drum.output_rotations"},
      {"[drum]\nparticle_density = 0", "drum.particle_density"},
      {"[fill]\nsettle_min_time = -1", "fill.settle_min_time"},
      {"[fill]\nsettle_max_time = 5", "fill.settle_max_time"},
      {"[fill]\nsettle_ke = 0", "fill.settle_ke"},
      {"[gravity]\ng = [0, 0, 0]", "gravity.g"},
      {"[contact]\nrestitution = nan", "contact.restitution"},
      {"seed = -1", "seed"},
      {"kind = \"cylinder\"", "kind"},
  };
  int i = 0;
  for (const auto& [text, key] : cases)
    expect_value_error("range" + std::to_string(i++) + ".toml", text + "\n", key);
  expect_contains(error_of("dt.toml", "[time]\ndt = 0.02\n"),
                  {"time.dt = 0.02 is out of range", "dt <= collision_time/5 = 0.01"});
}

TEST(BadInput, SectionOfTheOtherKind) {
  expect_value_error("k1.toml", "[box]\nend_time = 1\n", "[box]");
  expect_value_error("k2.toml", "[[species]]\nname = \"a\"\nradius = 1\n", "[[species]]");
  expect_value_error("k3.toml", kBox + "[drum]\nradius = 3\n", "[drum]");
  expect_value_error("k4.toml", kBox + "[fill]\nsettle_ke = 3\n", "[fill]");
}

TEST(BadInput, OverlappingParticlesNameBothFileIndices) {
  const std::string msg = error_of("overlap.toml", pair_box(4.0, 4.75));
  expect_contains(msg, {"overlap.toml", "particles[1] and particles[2] overlap by 0.25 ", "allowed"});
  // through the periodic boundary: 0.25 and 9.875 are 0.375 apart
  expect_contains(error_of("overlap_periodic.toml", pair_box(0.25, 9.875)),
                  {"overlap_periodic.toml", "particles[1] and particles[2] overlap by 0.625 ",
                   "periodic image", "allowed"});
  // a bulk particle on a fixed one
  const std::string text = pair_box(4.0, 6.0) + "[[particles]]\nspecies = \"s\"\nposition = [5, 5, 8.5]\n";
  expect_contains(error_of("overlap_fixed.toml", text), {"particles[0] and particles[3] overlap"});
}

TEST(BadInput, UnknownSpeciesName) {
  const std::string msg =
      error_of("species.toml", kBox + "[[particles]]\nspecies = \"ball\"\nposition = [5,5,5]\n");
  expect_contains(msg, {"species.toml", "particles[4].species = \"ball\"", "allowed",
                        "\"small\", \"big\", \"wall\""});
  expect_value_error("species2.toml", kBox + "[[insert]]\nspecies = \"ball\"\ncount = 1\n",
                     "insert[2].species");
  expect_value_error("species3.toml", kBox + "[[species]]\nname = \"big\"\nradius = 1\n",
                     "species[3].name");
  expect_value_error("species4.toml", kBox + "[[insert]]\nspecies = \"wall\"\ncount = 1\n",
                     "insert[2].species");
}

TEST(BadInput, ParticleOutsideTheBox) {
  expect_value_error("outside.toml", kBox + "[[particles]]\nspecies = \"big\"\nposition = [5, 9, 3]\n",
                     "particles[4].position");
  // on a periodic axis hi itself is outside: positions are not wrapped
  const std::string msg =
      error_of("wrap.toml", kBox + "[[particles]]\nspecies = \"big\"\nposition = [10, 4, 3]\n");
  expect_contains(msg, {"wrap.toml", "particles[4].position", "not wrapped", "allowed"});
}

TEST(BadInput, MoreBoxRules) {
  std::string no_end = kBox;
  no_end.replace(no_end.find("end_time = 5"), 12, "");
  expect_contains(error_of("noend.toml", no_end), {"noend.toml", "box.end_time is required", "allowed"});
  std::string flat = kBox;
  flat.replace(flat.find("hi = [10, 8, 6]"), 15, "hi = [10, 0, 6]");
  expect_value_error("flat.toml", flat, "box.hi");
  std::string speeds = kBox;
  speeds.replace(speeds.rfind("speed = 0.5"), 11, "speed = 0.7");
  expect_contains(error_of("speeds.toml", speeds), {"speeds.toml", "insert[1].speed", "one speed", "allowed"});
  expect_value_error("quat.toml",
                     kBox + "[[particles]]\nspecies = \"big\"\nposition = [5,5,5]\norientation = [1, 0, 0, 0.1]\n",
                     "particles[4].orientation");
  expect_value_error("fixedv.toml",
                     kBox + "[[particles]]\nspecies = \"wall\"\nposition = [5,5,5]\nvelocity = [1, 0, 0]\n",
                     "particles[4].velocity");
  expect_value_error("nospecies.toml", "kind = \"box\"\n[box]\nlo = [0,0,0]\nhi = [5,5,5]\nend_time = 1\n",
                     "species");
  std::string thin = kBox;
  thin.replace(thin.find("hi = [10, 8, 6]"), 15, "hi = [2, 8, 6]");
  thin.replace(thin.find("position = [9.8, 4, 3]"), 22, "position = [1.8, 4, 3]");
  thin.replace(thin.find("position = [3, 4, 3]"), 20, "position = [0.6, 4, 3]");
  expect_value_error("thin.toml", thin, "box.hi");
}

TEST(DrumScene, SpheroidSpeciesFromAspectRatio) {
  // Equal volume with the d = 1 spheres (so equal mass), a = AR^(2/3)/2 on the symmetry axis,
  // b = c = AR^(-1/3)/2, principal moments of a solid ellipsoid.
  for (double ar : {0.1, 0.5, 2.5, 4.0}) {
    const Model m = parse_scene(builtin_drum_toml(), "<builtin:drum>", {{"drum.aspect_ratio", std::to_string(ar)}}).model;
    const Species& s = m.species[1];
    ASSERT_EQ(s.shape, Shape::Spheroid) << ar;
    const double a = 0.5 * std::pow(ar, 2.0 / 3.0), b = 0.5 * std::pow(ar, -1.0 / 3.0);
    EXPECT_NEAR(s.semi_axes.x(), a, 1e-14);
    EXPECT_NEAR(s.semi_axes.y(), b, 1e-14);
    EXPECT_NEAR(s.semi_axes.z(), b, 1e-14);
    EXPECT_DOUBLE_EQ(s.radius, std::max(a, b));
    EXPECT_NEAR(s.mass, m.species[0].mass, 1e-13);
    EXPECT_NEAR(s.inertia_body.x(), 0.2 * s.mass * 2 * b * b, 1e-14);
    EXPECT_NEAR(s.inertia_body.y(), 0.2 * s.mass * (a * a + b * b), 1e-14);
    EXPECT_EQ(m.species[0].shape, Shape::Sphere);
  }
  // AR = 1: both constituents take the sphere path.
  EXPECT_TRUE(parse_scene(builtin_drum_toml(), "<builtin:drum>").model.all_spheres());
}

TEST(BadInput, AspectRatioOutOfRange) {
  const std::string msg = error_of("ar.toml", "[drum]\naspect_ratio = 5\n");
  expect_contains(msg, {"ar.toml", "drum.aspect_ratio", "0.1", "4"});
  expect_contains(error_of("ar2.toml", "", {{"drum.aspect_ratio", "0.05"}}), {"drum.aspect_ratio"});
}

// ---------------------------------------------------------------------------------------------
// Example scenes

TEST(ExampleScenes, AllLoad) {
  const std::filesystem::path dir = std::filesystem::path(TUMBLER_SOURCE_DIR) / "data" / "scenes";
  int n = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.path().extension() != ".toml") continue;
    SCOPED_TRACE(entry.path().string());
    EXPECT_NO_THROW({
      const Scene s = load_scene(entry.path().string());
      expect_round_trip(s);
    });
    ++n;
  }
  EXPECT_GE(n, 3);
}

TEST(ExampleScenes, DrumFileIsTheBuiltinDrum) {
  const std::string path = std::string(TUMBLER_SOURCE_DIR) + "/data/scenes/drum.toml";
  const Scene s = load_scene(path);
  expect_same_model(s.model, builtin().model);
  expect_same_state(s.initial, builtin().initial);
  EXPECT_EQ(s.model.scene_path, path);
}

TEST(ExampleScenes, TwoSpheresHeadOn) {
  const Scene s = load_scene(std::string(TUMBLER_SOURCE_DIR) + "/data/scenes/two_spheres.toml");
  ASSERT_EQ(s.initial.n(), 2);
  EXPECT_EQ(s.initial.n_bulk, 2);
  const Vec3 dx = s.initial.x[1] - s.initial.x[0];
  const Vec3 dv = s.initial.v[1] - s.initial.v[0];
  EXPECT_LT(dv.dot(dx), 0.0);                               // approaching
  EXPECT_NEAR(dv.cross(dx).norm(), 0.0, 1e-12);             // head on
  EXPECT_EQ(s.model.gravity, Vec3::Zero());
}

TEST(ExampleScenes, GasBoxIsPeriodicWithRandomInsertion) {
  const Scene s = load_scene(std::string(TUMBLER_SOURCE_DIR) + "/data/scenes/gas_box.toml");
  EXPECT_EQ(s.model.domain.periodic, (std::array<bool, 3>{true, true, true}));
  EXPECT_EQ(s.initial.n(), 0);
  ASSERT_FALSE(s.model.schedule.insert_count.empty());
  EXPECT_GT(s.model.schedule.insert_count[0], 0);
  EXPECT_GT(s.model.schedule.insert_speed, 0.0);
}

}  // namespace
}  // namespace tumbler
