// bench-cg: coarse-grain 36 500 frames of the paper drum (2000 bulk particles, ~4 200 contacts a
// frame) into every field on --threads threads; the last line is JSON {"seconds","frames","threads"}.
//
// What it reads: a real trajectory of the paper drum (AR = 1) made once by tumbler-sim with
// drum.rotations = 0.15 and drum.output_rotations = 0.02 (fill, settle, 0.15 turns, then 0.02
// turns of frames) and the default output (163 frames every 0.03, values to 2 decimals), cached
// as <cache>/cg-drum/trajectory.h5; with --full-record the full record instead (487 frames every
// 0.01 in double precision, about 180 MB, <cache>/cg-drum-full/). A paper run's frames take half an
// hour to make, so the benchmark re-reads the
// cached frames cyclically (each cycle shifted in time) until 36 500 frames are done: every
// frame is read from the file and coarse-grained, as in a real run; the file is in the page
// cache after the first cycle. Before the main run it times field subsets on --field-frames
// frames, for the cost of each field (docs/performance.md).
#include "coarse_grain.hpp"
#include "h5io.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

namespace fs = std::filesystem;
using namespace tumbler::cg;

namespace {

std::string make_trajectory(const std::string& cache, const std::string& sim, bool full) {
  const std::string dir = (fs::path(cache) / (full ? "cg-drum-full" : "cg-drum")).string();
  const std::string path = dir + "/trajectory.h5";
  if (fs::exists(dir + "/summary.json") && fs::exists(path)) {
    std::fprintf(stderr, "bench-cg: reading cached %s\n", path.c_str());
    return path;
  }
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string output = full ? " --set output.precision=double --set output.interval=0.01" : "";
  const std::string cmd = sim + " -q -j 2 --set drum.rotations=0.15 --set drum.output_rotations=0.02" + output +
                          " -o " + dir + " > " + dir + "/sim.log 2>&1";
  std::fprintf(stderr, "bench-cg: making the drum trajectory once (cached in %s): %s\n", dir.c_str(), cmd.c_str());
  if (std::system(cmd.c_str()) != 0) {
    std::fprintf(stderr, "bench-cg: the simulator failed; see %s/sim.log\n", dir.c_str());
    std::exit(1);
  }
  return path;
}

RunResult timed(const std::string& path, std::vector<std::string> fields, int threads, std::int64_t frames) {
  Options o;
  if (!fields.empty()) {
    o.fields = std::move(fields);
    o.fields_given = true;
  }
  return coarse_grain(path, o, threads, false, frames);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench-cg: coarse-graining benchmark on the paper drum"};
  int threads = 2;
  std::int64_t frames = 36500, field_frames = 3650;
  std::string cache = std::string(TUMBLER_BINARY_DIR) + "/bench-cache";
  std::string sim = std::string(TUMBLER_BINARY_DIR) + "/simulator/tumbler-sim";
  app.add_option("--threads", threads, "threads")->check(CLI::Range(1, 256));
  app.add_option("--frames", frames, "frames to coarse-grain")->check(CLI::Range(1, 100000000));
  app.add_option("--field-frames", field_frames, "frames for the per-field timings (0: skip)");
  app.add_option("--cache", cache, "folder for the cached trajectory");
  app.add_option("--sim", sim, "tumbler-sim executable");
  bool full = false;
  app.add_flag("--full-record", full, "read the full record (double, every 0.01) instead of the default output");
  CLI11_PARSE(app, argc, argv);
  try {
    const std::string path = make_trajectory(cache, sim, full);
    {
      h5io::Reader f(path);
      const auto off = f.read_i64("/contacts/offset");
      const auto nb = f.dims("/particles/bulk/mass").at(0);
      std::printf("trajectory: %s, %zu frames, %llu bulk particles, %.0f contacts per frame\n", path.c_str(),
                  off.size() - 1, static_cast<unsigned long long>(nb),
                  static_cast<double>(off.back()) / static_cast<double>(off.size() - 1));
    }
    if (field_frames > 0) {
      std::printf("per-field cost, %lld frames, %d threads, default grid 60 x 60, Lucy c = 1:\n",
                  static_cast<long long>(field_frames), threads);
      const std::vector<std::pair<const char*, std::vector<std::string>>> sets = {
          {"density", {"density"}},
          {"density + momentum/velocity", {"velocity"}},
          {"density + velocity + kinetic stress", {"kinetic_stress"}},
          {"density + contact stress", {"contact_stress"}},
          {"all fields (incl. n, f, grad, Phi, flowing, S)", {}}};
      for (const auto& [what, f] : sets) {
        RunResult r = timed(path, f, threads, field_frames);
        std::printf("  %-48s %7.3f s  %6.3f ms/frame  (read %.2f, particles %.2f, contacts %.2f thread-s, derive %.3f s)\n",
                    what, r.seconds, 1e3 * r.seconds / static_cast<double>(r.frames), r.stage_seconds["read"],
                    r.stage_seconds["particles"], r.stage_seconds["contacts"], r.stage_seconds["derive"]);
      }
    }
    RunResult r = timed(path, {}, threads, frames);
    std::printf("main run: %lld frames (%lld distinct, re-read cyclically), all fields, %d threads: %.2f s\n",
                static_cast<long long>(r.frames), static_cast<long long>(r.window_frames), threads, r.seconds);
    for (const auto& [k, v] : r.stage_seconds) std::printf("  stage %-10s %8.3f s\n", k.c_str(), v);
    std::printf("  S per half rotation:");
    for (const auto& h : r.halves) std::printf(" %.4f", h.S);
    std::printf("\n{\"seconds\": %.3f, \"frames\": %lld, \"threads\": %d}\n", r.seconds, static_cast<long long>(r.frames),
                threads);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-cg: %s\n", e.what());
    return 1;
  }
}
