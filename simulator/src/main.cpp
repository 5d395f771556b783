// tumbler-sim: run a scene (the paper's drum by default) and write trajectory.h5, checkpoint.h5
// and summary.json into the output folder.
#include "checkpoint.hpp"
#include "runner.hpp"
#include "scene.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <iostream>

using namespace tumbler;

namespace {
// What a fresh run into `out` would overwrite: "" when the folder holds no checkpoint, or the
// checkpoint of a complete run; else where the interrupted run stands.
std::string interrupted_run(const std::string& out) {
  const std::string ckpt = (std::filesystem::path(out) / "checkpoint.h5").string();
  if (!std::filesystem::exists(ckpt)) return "";
  try {
    const State s = read_checkpoint(ckpt).state;
    if (s.stage == Stage::Done) return "";
    char buf[128];
    std::snprintf(buf, sizeof buf, "checkpoint.h5 at step %lld, t = %.6g", static_cast<long long>(s.step), s.time);
    return buf;
  } catch (const std::exception& e) {
    return std::string("checkpoint.h5 that this build cannot read: ") + e.what();
  }
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tumbler-sim: DEM of a bidisperse mixture in a rotating drum (or any scene file)"};
  app.set_version_flag("--version", std::string("tumbler-sim ") + TUMBLER_VERSION);
  std::string scene_path, out_dir = "run";
  std::vector<std::string> sets;
  std::string aspect_ratio;  // as typed: the scene reads and range-checks it like any override
  RunOptions opts;
  bool print_scene = false;
  app.add_option("-s,--scene", scene_path, "scene file (TOML, docs/scene.md); default: the paper's drum");
  app.add_option("--ar", aspect_ratio, "aspect ratio of the spheroids, 0.1 to 4 (drum scenes; same as --set drum.aspect_ratio=...)");
  app.add_option("--set", sets, "override a scene key, e.g. --set drum.rotations=1 (repeatable)");
  app.add_option("-o,--out", out_dir, "output folder (trajectory.h5, checkpoint.h5, summary.json); default: ./run");
  app.add_option("-j,--threads", opts.threads, "OpenMP threads (default: OMP_NUM_THREADS or all cores)")
      ->check(CLI::Range(1, 1024));
  app.add_flag("--resume", opts.resume, "continue from <out>/checkpoint.h5");
  bool force = false;
  app.add_flag("--force", force, "start afresh even where <out> holds an interrupted run (its checkpoint and trajectory are replaced)");
  app.add_option("--max-steps", opts.max_steps, "stop with a checkpoint after this many steps")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--no-trajectory", [&](std::int64_t) { opts.write_trajectory = false; }, "write no trajectory file");
  app.add_flag("-q,--quiet", opts.quiet, "no progress lines or stage table");
  app.footer("Exit codes: 0 done; 2 bad input (the message names the file, the key and the allowed range); "
             "3 stopped with a checkpoint (a signal or --max-steps: continue with --resume); 4 failure "
             "(insertion impossible, or the run became numerically unstable: failed.h5 holds the state).");
  app.add_flag("--print-scene", print_scene, "print the resolved scene (every key after defaults) and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : kExitBadInput;
  }
  opts.out_dir = out_dir;

  try {
    if (opts.resume) {
      const std::string ckpt = (std::filesystem::path(out_dir) / "checkpoint.h5").string();
      Checkpoint c = read_checkpoint(ckpt);
      Scene scene = parse_scene(c.resolved_toml, ckpt + " (resolved scene)");
      scene.model.scene_text = c.scene_text;
      scene.model.scene_path = c.scene_path;
      scene.model.resolved_toml = c.resolved_toml;
      if (c.state.stage == Stage::Done) {
        std::fprintf(stderr, "tumbler-sim: the run in %s is already complete\n", out_dir.c_str());
        return kExitOk;
      }
      return run(scene.model, std::move(c.state), opts, c.has_pending ? &c.pending : nullptr);
    }
    Overrides ov;
    for (const std::string& s : sets) {
      const auto eq = s.find('=');
      if (eq == std::string::npos || eq == 0) {
        std::fprintf(stderr, "tumbler-sim: --set expects key=value, got '%s'\n", s.c_str());
        return kExitBadInput;
      }
      ov[s.substr(0, eq)] = s.substr(eq + 1);
    }
    if (!aspect_ratio.empty()) ov["drum.aspect_ratio"] = aspect_ratio;
    Scene scene = scene_path.empty() ? parse_scene(builtin_drum_toml(), "<builtin:drum>", ov)
                                     : load_scene(scene_path, ov);
    if (print_scene) {
      std::cout << scene.model.resolved_toml;
      return kExitOk;
    }
    if (!force) {
      if (const std::string why = interrupted_run(out_dir); !why.empty()) {
        std::fprintf(stderr, "tumbler-sim: %s holds an interrupted run (%s); continue it with --resume, or start "
                             "afresh with --force (which replaces its checkpoint and trajectory)\n",
                     out_dir.c_str(), why.c_str());
        return kExitBadInput;
      }
    }
    return run(scene.model, std::move(scene.initial), opts);
  } catch (const SceneError& e) {
    std::fprintf(stderr, "tumbler-sim: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tumbler-sim: error: %s\n", e.what());
    return kExitFailure;
  }
}
