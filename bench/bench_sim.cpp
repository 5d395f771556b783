// bench-sim: time steps of the paper drum from a filled, rotating state.
//
// The first run fills the drum (insert, settle) and rotates it for --warmup time units so a
// flowing layer exists, then caches that state as a checkpoint (build/bench-cache/); later runs
// start from the cache. It then times --steps steps, writing the trajectory frames the scene's
// default output keys ask for (particle, contact and track frames at their intervals, into
// <cache>/bench-sim-trajectory.h5; --no-output: none), prints the table of time per stage (the
// writing is the "output" stage) and, as its last line, a JSON object with ms_per_step, the output
// stage's ms_per_step and share, threads, steps, contacts. On 2 threads or more
// it also measures the host's core-to-core round trip before and after (core_latency.hpp): the
// 2-thread step depends on it.
#include "checkpoint.hpp"
#include "core_latency.hpp"
#include "scene.hpp"
#include "simulation.hpp"
#include "trajectory.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <omp.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>

using namespace tumbler;

int main(int argc, char** argv) {
  CLI::App app{"bench-sim: time steps of the paper drum"};
  double ar = 1.0, warmup = 40.0;
  int threads = 2;
  std::int64_t steps = 20000;
  std::string cache = "build/bench-cache";
  double skin = -1.0;
  bool no_output = false;
  app.add_option("--ar", ar, "spheroid aspect ratio");
  app.add_option("--threads", threads, "OpenMP threads");
  app.add_option("--steps", steps, "steps to time");
  app.add_option("--warmup", warmup, "time units of rotation before timing (when filling)");
  app.add_option("--cache", cache, "folder for the filled-drum checkpoint");
  app.add_option("--skin", skin, "Verlet skin for the timed steps (default: the scene's)");
  app.add_flag("--no-output", no_output, "write no trajectory frames during the timed steps");
  CLI11_PARSE(app, argc, argv);
  omp_set_num_threads(threads);

  try {
    Scene scene = parse_scene(builtin_drum_toml(), "<builtin:drum>",
                              {{"drum.aspect_ratio", std::to_string(ar)}});
    namespace fs = std::filesystem;
    fs::create_directories(cache);
    char name[64];
    std::snprintf(name, sizeof name, "drum-AR%g-warm%g.h5", ar, warmup);
    const std::string path = (fs::path(cache) / name).string();
    State start;
    bool cached = false;
    if (fs::exists(path)) {
      try {
        start = read_checkpoint(path).state;
        cached = true;
        std::fprintf(stderr, "bench-sim: starting from cached %s (t = %.1f)\n", path.c_str(), start.time);
      } catch (const std::exception& e) {  // e.g. written by an older build
        std::fprintf(stderr, "bench-sim: cannot use the cache (%s); filling again\n", e.what());
      }
    }
    if (!cached) {
      std::fprintf(stderr, "bench-sim: filling the drum (cached afterwards in %s)\n", path.c_str());
      Simulation fill(scene.model, scene.initial);
      fill.advance_stage();
      double run_start = -1;
      while (fill.state().stage != Stage::Done) {
        fill.step();
        fill.advance_stage();
        if (fill.state().stage == Stage::Run && run_start < 0) {
          run_start = fill.state().time;
          std::fprintf(stderr, "bench-sim: settled at t = %.1f, rotating for %.1f\n", run_start, warmup);
        }
        if (run_start >= 0 && fill.state().time - run_start >= warmup) break;
      }
      start = fill.state();
      write_checkpoint(path, scene.model, start);
    }

    Model timed = scene.model;
    if (skin > 0) timed.skin = skin;
    Simulation sim(timed, start);
    // The frames a run writes: a slot every `every` steps, each stream on its multiple of slots.
    const OutputSpec& o = timed.output;
    const std::int64_t every = std::max<std::int64_t>(1, std::llround(o.interval / timed.dt));
    std::unique_ptr<TrajectoryWriter> traj;
    if (!no_output) {
      ScopedTimer t(sim.times(), Timer::Output);
      traj = TrajectoryWriter::create((fs::path(cache) / "bench-sim-trajectory.h5").string(), timed, sim.state());
    }
    const double round_trip_before = threads >= 2 ? bench::core_round_trip_ns() : -1.0;
    const auto t0 = std::chrono::steady_clock::now();
    double contacts = 0, pairs = 0;
    for (std::int64_t k = 0; k < steps; ++k) {
      sim.step();
      contacts += static_cast<double>(sim.counters().contacts_last);
      pairs += static_cast<double>(sim.state().pairs.size());
      if (!traj || (k + 1) % every != 0) continue;
      ScopedTimer t(sim.times(), Timer::Output);
      const std::int64_t slot = (k + 1) / every;
      traj->write_frame(Stream::Particles, sim.state());
      if (o.contacts && slot % o.contacts_every == 0) traj->write_frame(Stream::Contacts, sim.state(), sim.contacts());
      if (o.tracks_every > 0 && slot % o.tracks_every == 0) traj->write_frame(Stream::Tracks, sim.state());
    }
    if (traj) {
      ScopedTimer t(sim.times(), Timer::Output);
      traj->finish();
      traj.reset();
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double round_trip_after = threads >= 2 ? bench::core_round_trip_ns() : -1.0;
    if (round_trip_before > 0.0 && round_trip_after > 0.0)
      std::fprintf(stderr,
                   "bench-sim: core-to-core round trip %.0f ns before, %.0f ns after (the project's 2-vCPU machines: "
                   "100-170 quiet, 400-470 busy; docs/performance.md)\n",
                   round_trip_before, round_trip_after);
    const StageTimes& t = sim.times();
    std::printf("%-28s %10s %10s\n", "stage", "seconds", "ms/step");
    for (int k = 0; k < static_cast<int>(Timer::Count); ++k)
      std::printf("%-28s %10.3f %10.4f\n", kTimerNames[k], t.seconds[k], 1e3 * t.seconds[k] / steps);
    std::printf("%-28s %10.3f %10.4f\n", "total", wall, 1e3 * wall / steps);
    nlohmann::json kernels;
    for (int k = 1; k < kPairTypeCount; ++k) {
      const KernelCounters& kc = sim.counters().kernel[k];
      const double calls = static_cast<double>(kc.calls);
      kernels[kPairTypeNames[k]] = {{"calls_per_step", calls / static_cast<double>(steps)},
                                    {"ns_per_call", calls > 0 ? 1e9 * t.seconds[static_cast<int>(contact_timer(static_cast<PairType>(k)))] / calls : 0.0},
                                    {"mean_iterations", calls > 0 ? static_cast<double>(kc.iterations) / calls : 0.0},
                                    {"fallbacks", kc.fallbacks},
                                    {"failures", kc.failures}};
    }
    nlohmann::json j;
    j["ms_per_step"] = 1e3 * wall / static_cast<double>(steps);
    const double output = t.seconds[static_cast<int>(Timer::Output)];
    j["output_ms_per_step"] = 1e3 * output / static_cast<double>(steps);  // writing the trajectory frames
    j["output_share"] = wall > 0 ? output / wall : 0.0;
    j["threads"] = threads;
    j["steps"] = steps;
    j["contacts"] = contacts / static_cast<double>(steps);
    j["pairs"] = pairs / static_cast<double>(steps);  // in the neighbour list
    j["n_bulk"] = sim.state().n_bulk;
    j["n_wall"] = sim.state().n() - sim.state().n_bulk;
    j["aspect_ratio"] = ar;
    j["neighbour_list_builds"] = sim.counters().list_builds;
    if (!sim.model().all_spheres()) j["pair_kernels"] = kernels;
    if (round_trip_before > 0.0 && round_trip_after > 0.0)
      j["core_round_trip_ns"] = {round_trip_before, round_trip_after};
    std::printf("%s\n", j.dump().c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-sim: %s\n", e.what());
    return 2;
  }
  return 0;
}
