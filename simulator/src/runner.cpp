#include "runner.hpp"

#include "checkpoint.hpp"
#include "insertion.hpp"
#include "simulation.hpp"
#include "trajectory.hpp"

#include <nlohmann/json.hpp>
#include <omp.h>

#include <array>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>

namespace tumbler {

namespace {

std::atomic<int> g_signal{0};
extern "C" void on_signal(int sig) { g_signal.store(sig); }

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string format_duration(double s) {
  char buf[64];
  if (s < 0 || !std::isfinite(s)) return "?";
  if (s < 120) std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 7200) std::snprintf(buf, sizeof buf, "%.0fm%02.0fs", std::floor(s / 60), std::fmod(s, 60));
  else std::snprintf(buf, sizeof buf, "%.0fh%02.0fm", std::floor(s / 3600), std::fmod(s / 60, 60));
  return buf;
}

void print_progress(const Simulation& sim, double steps_per_s) {
  const State& s = sim.state();
  const Model& m = sim.model();
  const double rot = m.wall.omega > 0 ? sim.run_time() * m.wall.omega / (2 * std::numbers::pi) : 0.0;
  const double rot_total = m.wall.omega > 0 ? m.schedule.run_time * m.wall.omega / (2 * std::numbers::pi) : 0.0;
  const double eta = steps_per_s > 0 ? static_cast<double>(sim.steps_left_in_run()) / steps_per_s : -1;
  std::fprintf(stderr, "[%s] t=%.2f", stage_name(s.stage), s.time);
  if (s.stage == Stage::Settle) std::fprintf(stderr, " KE/(mgd)=%.2e", sim.ke_per_particle_mgd());
  if (rot_total > 0) std::fprintf(stderr, " rotations=%.3f/%.3f", rot, rot_total);
  else std::fprintf(stderr, " run=%.2f/%.2f", sim.run_time(), m.schedule.run_time);
  std::fprintf(stderr, " steps/s=%.0f contacts=%ld frames=%lld ETA%s %s\n", steps_per_s,
               sim.counters().contacts_last, static_cast<long long>(s.frames_written[0]),
               s.stage == Stage::Settle ? " (run stage, after settling)" : "",
               format_duration(eta).c_str());
}

void print_stage_table(const Simulation& sim, double wall) {
  const StageTimes& t = sim.times();
  const double steps = std::max<double>(1.0, static_cast<double>(sim.counters().steps));
  std::fprintf(stderr, "\n%-28s %10s %12s %7s\n", "stage", "seconds", "ms/step", "share");
  for (int k = 0; k < static_cast<int>(Timer::Count); ++k)
    std::fprintf(stderr, "%-28s %10.3f %12.5f %6.1f%%\n", kTimerNames[k], t.seconds[k],
                 1e3 * t.seconds[k] / steps, wall > 0 ? 100.0 * t.seconds[k] / wall : 0.0);
  const double other = wall - t.total();
  std::fprintf(stderr, "%-28s %10.3f %12.5f %6.1f%%\n", "other", other, 1e3 * other / steps,
               wall > 0 ? 100.0 * other / wall : 0.0);
  std::fprintf(stderr, "%-28s %10.3f %12.5f\n\n", "total", wall, 1e3 * wall / steps);
  for (int k = 1; k < kPairTypeCount; ++k) {
    const KernelCounters& kc = sim.counters().kernel[k];
    if (kc.calls == 0) continue;
    std::fprintf(stderr, "%-18s kernel calls %llu, mean iterations %.2f, max %d, fallbacks %llu, failures %llu\n",
                 kPairTypeNames[k], static_cast<unsigned long long>(kc.calls),
                 static_cast<double>(kc.iterations) / static_cast<double>(kc.calls), kc.max_iterations,
                 static_cast<unsigned long long>(kc.fallbacks), static_cast<unsigned long long>(kc.failures));
  }
}

nlohmann::json summary_json(const Simulation& sim, double wall, int threads, bool resumed,
                            std::int64_t first_step) {
  const RunCounters& c = sim.counters();
  const State& s = sim.state();
  nlohmann::json j;
  j["steps"] = c.steps;
  j["wall_seconds"] = wall;
  j["ms_per_step"] = c.steps > 0 ? 1e3 * wall / static_cast<double>(c.steps) : 0.0;
  j["threads"] = threads;
  nlohmann::json st;
  for (int k = 0; k < static_cast<int>(Timer::Count); ++k) st[kTimerNames[k]] = sim.times().seconds[k];
  st["other"] = wall - sim.times().total();
  j["stage_seconds"] = st;
  j["resumed"] = resumed;
  j["first_step"] = first_step;
  j["last_step"] = s.step;
  j["simulated_time"] = s.time;
  j["stage"] = stage_name(s.stage);
  j["n_bulk"] = s.n_bulk;
  j["n_fixed"] = s.n() - s.n_bulk;
  nlohmann::json frames;
  for (int k = 0; k < kStreamCount; ++k) frames[kStreamNames[k]] = s.frames_written[static_cast<std::size_t>(k)];
  j["frames_written"] = frames;
  j["neighbour_list_builds"] = c.list_builds;
  j["contacts_mean"] = c.steps > 0 ? c.contacts_sum / static_cast<double>(c.steps) : 0.0;
  j["contacts_last"] = c.contacts_last;
  // Overlaps are relative to the smallest semi-axis of the two bodies (spheres: the smaller radius).
  j["max_overlap_over_radius"] = c.max_overlap;  // in the stage now current (the run, at the end)
  if (c.max_overlap_settle >= 0) j["max_overlap_over_radius_settle"] = c.max_overlap_settle;
  nlohmann::json kernels;
  for (int k = 1; k < kPairTypeCount; ++k) {  // the iterative kernels
    const KernelCounters& kc = c.kernel[k];
    kernels[kPairTypeNames[k]] = {
        {"calls", kc.calls},
        {"mean_iterations", kc.calls ? static_cast<double>(kc.iterations) / static_cast<double>(kc.calls) : 0.0},
        {"max_iterations", kc.max_iterations},
        {"fallbacks", kc.fallbacks},
        {"failures", kc.failures},
        {"iteration_histogram", kc.histogram}};  // [k]: calls with k iterations; last: 32 or more
  }
  j["pair_kernels"] = kernels;
  if (c.kernel_failure_first_step >= 0) j["pair_kernel_first_failure_step"] = c.kernel_failure_first_step;
  if (c.settle_end_time >= 0) {
    j["settle"] = {{"duration", c.settle_end_time},
                   {"ke_per_particle_mgd", c.settle_end_ke},
                   {"reached_max_time", c.settle_hit_max}};
  }
  if (!sim.failure().empty()) j["failure"] = sim.failure();
  j["dt"] = sim.model().dt;
  j["seed"] = sim.model().seed;
  return j;
}

}  // namespace

int run(const Model& model, State state, const RunOptions& opts, const PendingFrames* pending) {
  namespace fs = std::filesystem;
  fs::create_directories(opts.out_dir);
  if (opts.threads > 0) omp_set_num_threads(opts.threads);
  const int threads = omp_get_max_threads();
  const std::string traj_path = (fs::path(opts.out_dir) / "trajectory.h5").string();
  const std::string ckpt_path = (fs::path(opts.out_dir) / "checkpoint.h5").string();

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);

  Simulation sim(model, std::move(state));
  const std::int64_t first_step = sim.state().step;
  const auto t0 = Clock::now();
  try {
    sim.advance_stage();
  } catch (const InsertionError& e) {
    std::fprintf(stderr, "tumbler-sim: %s\n", e.what());
    return kExitFailure;
  }

  std::unique_ptr<TrajectoryWriter> traj;
  auto open_trajectory = [&] {
    if (traj || !opts.write_trajectory) return;
    ScopedTimer t(sim.times(), Timer::Output);
    // A checkpoint without held frames was written before the trajectory was opened.
    traj = opts.resume && pending ? TrajectoryWriter::reopen(traj_path, sim.model(), *pending)
                                  : TrajectoryWriter::create(traj_path, sim.model(), sim.state());
  };
  auto checkpoint = [&] {
    ScopedTimer t(sim.times(), Timer::Output);
    const PendingFrames held = traj ? traj->pending() : PendingFrames{};
    write_checkpoint(ckpt_path, sim.model(), sim.state(), traj ? &held : nullptr);
  };

  // Keep the last good checkpoint; save the broken state beside it for inspection.
  auto stop_on_failure = [&] {
    // The frames held were written before the failing step: they go to the file (a resume from
    // the last good checkpoint cuts them off again).
    if (traj) traj->finish();
    const std::string failed = (fs::path(opts.out_dir) / "failed.h5").string();
    write_checkpoint(failed, sim.model(), sim.state());
    const std::string last_good = fs::exists(ckpt_path) ? "The last good checkpoint is " + ckpt_path
                                                        : "No checkpoint had been written yet";
    std::fprintf(stderr, "tumbler-sim: stopped at step %lld (t = %.6g): %s. %s; the state after the "
                         "failing step is in %s\n",
                 static_cast<long long>(sim.state().step), sim.state().time, sim.failure().c_str(),
                 last_good.c_str(), failed.c_str());
    return kExitFailure;
  };

  auto last_ckpt = Clock::now(), last_progress = Clock::now();
  std::int64_t steps_at_progress = sim.counters().steps;
  // The state as given may already be broken (the checks of the first force evaluation).
  int code = sim.failure().empty() ? kExitOk : stop_on_failure();
  while (code == kExitOk) {
    if (sim.frame_due()) {
      sim.check_now();
      if (!sim.failure().empty()) {
        code = stop_on_failure();
        break;
      }
      open_trajectory();
      if (traj) {
        ScopedTimer t(sim.times(), Timer::Output);
        const std::array<bool, kStreamCount> due = sim.streams_due();
        for (int k = 0; k < kStreamCount; ++k) {
          if (!due[static_cast<std::size_t>(k)]) continue;
          const auto s = static_cast<Stream>(k);
          traj->write_frame(s, sim.state(), s == Stream::Contacts ? sim.contacts() : std::vector<ContactRecord>{});
        }
      }
      sim.mark_frame_written();
      continue;  // several frames may be due at once only if interval < dt; each is written
    }
    if (sim.state().stage == Stage::Done) break;
    if (const int sig = g_signal.load()) {
      checkpoint();
      std::fprintf(stderr, "tumbler-sim: caught signal %d at step %lld; checkpoint written to %s; "
                           "continue with --resume\n", sig, static_cast<long long>(sim.state().step),
                   ckpt_path.c_str());
      code = kExitInterrupted;
      break;
    }
    if (opts.max_steps >= 0 && sim.counters().steps >= opts.max_steps) {
      checkpoint();
      code = kExitInterrupted;
      break;
    }
    if (seconds_since(last_ckpt) >= model.output.checkpoint_interval_wall) {
      checkpoint();
      last_ckpt = Clock::now();
    }
    const Stage before = sim.state().stage;
    sim.step();
    if (!sim.failure().empty()) {
      code = stop_on_failure();
      break;
    }
    if (sim.advance_stage() != before && sim.state().stage == Stage::Run) checkpoint();
    if (!opts.quiet && seconds_since(last_progress) >= model.output.progress_interval_wall) {
      const double rate = static_cast<double>(sim.counters().steps - steps_at_progress) /
                          seconds_since(last_progress);
      print_progress(sim, rate);
      last_progress = Clock::now();
      steps_at_progress = sim.counters().steps;
    }
  }
  if (code == kExitOk) {
    if (traj) {
      ScopedTimer t(sim.times(), Timer::Output);
      traj->finish();
    }
    checkpoint();
  }
  traj.reset();
  const double wall = seconds_since(t0);

  if (!opts.quiet) print_stage_table(sim, wall);
  const nlohmann::json j = summary_json(sim, wall, threads, opts.resume, first_step);
  std::ofstream(fs::path(opts.out_dir) / "summary.json") << j.dump(2) << "\n";
  if (!opts.quiet) std::fprintf(stderr, "summary: %s\n", (fs::path(opts.out_dir) / "summary.json").c_str());
  return code;
}

}  // namespace tumbler
