// The coarse-graining run, top to bottom (one stage per function, a timer per stage):
//   open and check the trajectory → choose its frames (2.x with contacts: the particle frames
//   paired by step with contact frames) → resolve options → plan the frames (window, stride, time
//   blocks, half rotations) → stream batches of frames: read, then scatter particles and contact
//   branches onto the grid (frames of a batch in parallel, thread-private sums) → sum the time
//   segments into the whole window, each block and each half rotation → derive fields → S.
// Memory: a batch of frames plus one set of sums per time segment (blocks + half rotations)
// and per thread; only the frame list (two indices and a time a frame) grows with the number of
// frames.
#pragma once

#include "accumulate.hpp"
#include "derive.hpp"
#include "grid.hpp"
#include "options.hpp"

#include <map>
#include <string>
#include <vector>

namespace tumbler::cg {

struct HalfRotation {
  double t_start = 0, t_end = 0;  // first and last frame time
  std::int64_t frames = 0;
  double S = 0, M = 0;
};

struct RunResult {
  std::string input;
  Options options;
  Resolved resolved;
  std::string options_toml;
  Grid grid;
  Constituents constituents;
  Vec3 gravity{};
  Needs needs;
  Fields total;
  std::vector<Fields> blocks;
  std::vector<HalfRotation> halves;
  double S_mean = 0, S_sem = 0;
  std::int64_t frames = 0;
  std::int64_t window_frames = 0;  // distinct frames read (< frames when cycled)
  int threads = 1;
  double seconds = 0;
  std::map<std::string, double> stage_seconds;  // read, particles, contacts (thread-seconds), derive, ...
  std::vector<std::string> notes;               // warnings printed to stderr
};

// Runs the coarse graining; throws InputError for unusable input. `cycle_to` > 0 (the
// benchmark only): process that many frames by re-reading the window's frames cyclically, each
// cycle's times shifted by the window's length.
RunResult coarse_grain(const std::string& input, const Options& options, int threads, bool progress,
                       std::int64_t cycle_to = 0);

}  // namespace tumbler::cg
