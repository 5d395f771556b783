// bench-drum: time steps of a drum of any size, from a filled state cached once (issue 6).
//
// bench-sim times the paper drum only; the benchmark suite's simulator sections need smaller and
// larger drums, other skins and other time steps from one filled state. This driver takes the
// drum's scene keys as `--set section.key=value` (the same overrides as tumbler-sim), fills the
// drum (insert, settle to the scene's kinetic-energy threshold, rotate for --warmup time units),
// and caches that state as a checkpoint named by a hash of the overrides and the warm-up in
// --cache, with a JSON note of how it was made next to it. Later runs with the same overrides
// start from the cache. It then times --steps steps with the given --skin and --dt-fraction (Δt =
// t_c / K; the fill always uses the scene's Δt) and prints, as its last line, a JSON object:
// ms_per_step, list builds, contacts, particles, the state timed and how long the fill took.
// --warmup 0 times the state right after settling; --settle-max caps the settle stage (for the
// largest drums), and the JSON says whether settling reached the threshold. --trajectory FILE
// writes a frame of the timed steps every --frame-interval time units (no contacts), in the format
// of tumbler-sim (docs/trajectory-format.md), for tumbler-cg; the time spent writing is included.
#include "checkpoint.hpp"
#include "scene.hpp"
#include "simulation.hpp"
#include "trajectory.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <omp.h>
#include <toml++/toml.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>

using namespace tumbler;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The nominal collision time of a parsed scene (after defaults and overrides).
double collision_time(const Model& m) {
  const toml::table t = toml::parse(m.resolved_toml);
  const auto tc = t["contact"]["collision_time"].value<double>();
  if (!tc) throw std::runtime_error("the resolved scene has no contact.collision_time");
  return *tc;
}

// Insert, settle, rotate for `warmup`; progress on stderr every 10 s of wall time.
nlohmann::json fill_drum(const Scene& scene, double warmup, State& out) {
  const auto t0 = Clock::now();
  Simulation fill(scene.model, scene.initial);
  fill.advance_stage();
  double run_start = -1, next_progress = 10;
  while (fill.state().stage != Stage::Done) {
    fill.step();
    fill.advance_stage();
    if (!fill.failure().empty()) throw std::runtime_error("filling failed: " + fill.failure());
    if (fill.state().stage == Stage::Run && run_start < 0) {
      run_start = fill.state().time;
      std::fprintf(stderr, "bench-drum: settled at t = %.1f (KE %.2e m g d), rotating for %.1f\n", run_start,
                   fill.ke_per_particle_mgd(), warmup);
    }
    if (run_start >= 0 && fill.state().time - run_start >= warmup) break;
    if (seconds_since(t0) > next_progress) {
      next_progress += 10;
      std::fprintf(stderr, "bench-drum: filling, %s, t = %.1f, KE %.2e m g d, %.0f s\n",
                   stage_name(fill.state().stage), fill.state().time, fill.ke_per_particle_mgd(), seconds_since(t0));
    }
  }
  out = fill.state();
  const RunCounters& c = fill.counters();
  return {{"fill_seconds", seconds_since(t0)},
          {"settle_end_time", c.settle_end_time},
          {"settle_end_ke_mgd", c.settle_end_ke},
          {"settle_hit_max", c.settle_hit_max},
          {"warmup", warmup},
          {"time", out.time}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench-drum: time steps of a drum of any size from a cached filled state"};
  std::vector<std::string> sets;
  double warmup = 40.0, skin = -1.0, dt_fraction = -1.0, settle_max = -1.0, solver_tolerance = -1.0;
  double frame_interval = 0.1;
  std::string trajectory, rebuild;
  int threads = 1, solver_cap = -1;
  std::int64_t steps = 2000;
  std::string cache = "build/bench-cache/drum";
  app.add_option("--set", sets, "scene override section.key=value (repeatable), as for tumbler-sim");
  app.add_option("--threads", threads, "OpenMP threads")->check(CLI::PositiveNumber);
  app.add_option("--steps", steps, "steps to time")->check(CLI::PositiveNumber);
  app.add_option("--warmup", warmup, "time units of rotation after settling, before timing")->check(CLI::NonNegativeNumber);
  app.add_option("--settle-max", settle_max, "cap on the settle stage (fill.settle_max_time) for the fill");
  app.add_option("--cache", cache, "folder for the filled-drum checkpoints");
  app.add_option("--skin", skin, "Verlet skin of the timed steps (default: the scene's)");
  app.add_option("--rebuild", rebuild, "list rebuild policy of the timed steps: half_skin or two_largest "
                 "(time.rebuild; default: the scene's)")->check(CLI::IsMember({"half_skin", "two_largest"}));
  app.add_option("--dt-fraction", dt_fraction, "timed steps use dt = t_c / K (default: the scene's dt)");
  app.add_option("--solver-tolerance", solver_tolerance,
                 "spheroid-spheroid Newton tolerance of the timed steps (default: the scene's)")
      ->check(CLI::Range(1e-15, 1e-2));
  app.add_option("--solver-cap", solver_cap, "spheroid-spheroid Newton iteration cap of the timed steps")
      ->check(CLI::Range(1, 1000));
  app.add_option("--trajectory", trajectory, "write the timed steps' frames to this trajectory file");
  app.add_option("--frame-interval", frame_interval, "time between frames of --trajectory")
      ->check(CLI::PositiveNumber);
  CLI11_PARSE(app, argc, argv);
  if (skin != -1.0 && !(skin > 0)) {
    std::fprintf(stderr, "bench-drum: --skin %g: must be > 0\n", skin);
    return 2;
  }
  if (dt_fraction != -1.0 && !(dt_fraction >= 5)) {
    std::fprintf(stderr, "bench-drum: --dt-fraction %g: must be >= 5 (the scene's bound dt <= t_c/5)\n", dt_fraction);
    return 2;
  }
  omp_set_num_threads(threads);

  try {
    Overrides ov;
    for (const std::string& s : sets) {
      const auto eq = s.find('=');
      if (eq == std::string::npos || eq == 0)
        throw std::runtime_error("--set " + s + ": expected section.key=value");
      ov[s.substr(0, eq)] = s.substr(eq + 1);
    }
    if (settle_max > 0) ov["fill.settle_max_time"] = std::to_string(settle_max);
    const Scene scene = parse_scene(builtin_drum_toml(), "<builtin:drum>", ov);

    std::string key;
    for (const auto& [k, v] : ov) key += k + "=" + v + ";";
    char tag[160];
    std::snprintf(tag, sizeof tag, "drum-%016zx-warm%g", std::hash<std::string>{}(key), warmup);
    fs::create_directories(cache);
    const std::string path = (fs::path(cache) / (std::string(tag) + ".h5")).string();
    const std::string note_path = (fs::path(cache) / (std::string(tag) + ".json")).string();
    State start;
    nlohmann::json fill_info;
    bool cached = false;
    if (fs::exists(path) && fs::exists(note_path)) {
      try {
        start = read_checkpoint(path).state;
        std::ifstream(note_path) >> fill_info;
        cached = fill_info.value("overrides", std::string()) == key;
        if (cached) std::fprintf(stderr, "bench-drum: starting from cached %s (t = %.1f)\n", path.c_str(), start.time);
      } catch (const std::exception& e) {  // e.g. written by an older build
        std::fprintf(stderr, "bench-drum: cannot use the cache %s (%s); filling again\n", path.c_str(), e.what());
      }
    }
    if (!cached) {
      std::fprintf(stderr, "bench-drum: filling the drum (cached afterwards in %s)\n", path.c_str());
      fill_info = fill_drum(scene, warmup, start);
      fill_info["overrides"] = key;
      write_checkpoint(path, scene.model, start);
      std::ofstream(note_path) << fill_info.dump(1) << "\n";
    }

    Model timed = scene.model;
    if (skin > 0) timed.skin = skin;
    if (!rebuild.empty())
      timed.rebuild = rebuild == "two_largest" ? Model::Rebuild::TwoLargest : Model::Rebuild::HalfSkin;
    const double tc = collision_time(scene.model);
    if (dt_fraction > 0) {
      // The simulation's clock is step * dt and the wall's angle follows the clock, so a new dt needs
      // the step count that keeps the time (to within dt/2): else the wall would jump.
      timed.dt = tc / dt_fraction;
      start.step = std::llround(start.time / timed.dt);
      start.time = static_cast<double>(start.step) * timed.dt;
    }
    if (solver_tolerance > 0) timed.solver.tolerance = solver_tolerance;
    if (solver_cap > 0) timed.solver.max_iterations = solver_cap;
    if (!trajectory.empty()) {  // particle frames only, as computed
      timed.output.contacts = false;
      timed.output.tracks_every = 0;
      timed.output.precision = Precision::Double;
    }
    Simulation sim(timed, start);
    std::unique_ptr<TrajectoryWriter> traj;
    // a frame every `every` steps, the first at the start
    const std::int64_t every = std::max<std::int64_t>(1, std::llround(frame_interval / timed.dt));
    double first_frame = start.time, last_frame = start.time;
    if (!trajectory.empty()) {
      traj = TrajectoryWriter::create(trajectory, timed, sim.state());
      traj->write_frame(Stream::Particles, sim.state());
    }
    const auto t0 = Clock::now();
    double contacts = 0;
    for (std::int64_t k = 0; k < steps; ++k) {
      sim.step();
      if (!sim.failure().empty()) throw std::runtime_error("timed steps failed at step " + std::to_string(k) + ": " + sim.failure());
      if (traj && (k + 1) % every == 0) {
        traj->write_frame(Stream::Particles, sim.state());
        last_frame = sim.state().time;
      }
      contacts += static_cast<double>(sim.counters().contacts_last);
    }
    const double wall = seconds_since(t0);
    if (traj) traj->finish();
    nlohmann::json j;
    if (traj) j["trajectory"] = {{"path", trajectory}, {"frames", traj->frames(Stream::Particles)}, {"first_time", first_frame},
                                 {"last_time", last_frame}};
    j["ms_per_step"] = 1e3 * wall / static_cast<double>(steps);
    j["threads"] = threads;
    j["steps"] = steps;
    j["dt"] = timed.dt;
    j["collision_time"] = tc;
    j["skin"] = timed.skin;
    j["rebuild"] = timed.rebuild == Model::Rebuild::TwoLargest ? "two_largest" : "half_skin";
    j["contacts"] = contacts / static_cast<double>(steps);
    j["neighbour_list_builds"] = sim.counters().list_builds;
    j["max_overlap"] = sim.counters().max_overlap;
    j["solver_tolerance"] = timed.solver.tolerance;
    j["solver_cap"] = timed.solver.max_iterations;
    const KernelCounters& ee = sim.counters().kernel[static_cast<int>(PairType::SpheroidSpheroid)];
    j["spheroid_pairs"] = {{"calls", ee.calls}, {"mean_iterations", ee.calls ? double(ee.iterations) / double(ee.calls) : 0.0},
                           {"fallbacks", ee.fallbacks}, {"failures", ee.failures}};
    j["n_bulk"] = sim.state().n_bulk;
    j["n_wall"] = sim.state().n() - sim.state().n_bulk;
    j["drum_radius"] = timed.drum_radius;
    j["from_cache"] = cached;
    j["fill"] = fill_info;
    std::printf("%s\n", j.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-drum: %s\n", e.what());
    return 2;
  }
  return 0;
}
