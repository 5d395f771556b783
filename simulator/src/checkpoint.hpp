// Checkpoints: the complete State (and the scene it belongs to) in one HDF5 file, written
// atomically (to a temporary name, then renamed), so a run killed while writing one keeps the
// previous checkpoint. Resuming from a checkpoint continues bit-identically (same thread count).
#pragma once

#include "model.hpp"
#include "state.hpp"
#include "trajectory.hpp"

#include <string>

namespace tumbler {

// `pending`: the trajectory writer's held frames (none before the trajectory is opened).
void write_checkpoint(const std::string& path, const Model& model, const State& state,
                      const PendingFrames* pending = nullptr);

struct Checkpoint {
  std::string resolved_toml;  // model.resolved_toml at the time of writing: parse it to get the Model
  std::string scene_text;     // original scene text
  std::string scene_path;
  State state;
  bool has_pending = false;  // whether the trajectory writer's held frames were saved
  PendingFrames pending;
};
Checkpoint read_checkpoint(const std::string& path);

}  // namespace tumbler
