// A whole run as a user starts it: the stage loop with trajectory output, periodic checkpoints,
// checkpoint-and-stop on SIGINT/SIGTERM, a progress line, and at the end the table of time per
// stage and summary.json beside the trajectory.
#pragma once

#include "model.hpp"
#include "state.hpp"
#include "trajectory.hpp"

#include <cstdint>
#include <string>

namespace tumbler {

struct RunOptions {
  std::string out_dir = "run";
  int threads = 0;                 // 0: OpenMP's default
  bool resume = false;             // continue from out_dir/checkpoint.h5
  std::int64_t max_steps = -1;     // stop (with a checkpoint) after this many steps; -1: no limit
  bool write_trajectory = true;
  bool quiet = false;              // no progress lines
};

// Exit codes of tumbler-sim.
inline constexpr int kExitOk = 0;
inline constexpr int kExitBadInput = 2;
inline constexpr int kExitInterrupted = 3;   // checkpoint written; continue with --resume
inline constexpr int kExitFailure = 4;

// Runs from `state` (a fresh scene, or a checkpoint's state when opts.resume, with the
// trajectory writer's held frames when the checkpoint has them). Returns an exit code.
int run(const Model& model, State state, const RunOptions& opts, const PendingFrames* pending = nullptr);

}  // namespace tumbler
