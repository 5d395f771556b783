// The trajectory file (HDF5, following H5MD 1.1 where it has a place). Schema and version:
// docs/trajectory-format.md. Written frame by frame during the run stage; a run killed at any
// moment leaves a file readable up to its last complete frame.
#pragma once

#include "model.hpp"
#include "state.hpp"

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tumbler {

inline constexpr int kTrajectoryVersionMajor = 1;
inline constexpr int kTrajectoryVersionMinor = 1;  // 1.1: orientations, spheroid species

// One contact of a frame. i < j, i is a bulk particle, j bulk or fixed (wall).
struct ContactRecord {
  std::int32_t i = 0, j = 0;
  Vec3 point = Vec3::Zero();  // contact point (for i: branch b_i = point - x_i; for j likewise,
                              // with x_j taken as the periodic image nearest to x_i)
  Vec3 force = Vec3::Zero();  // total contact force on i (the force on j is -force)
};

class TrajectoryWriter {
 public:
  // Create `path` (truncating any file there) and write the per-run metadata: scene, species,
  // per-particle species and mass, the wall's reference positions.
  static std::unique_ptr<TrajectoryWriter> create(const std::string& path, const Model& model,
                                                  const State& state);
  // Reopen an existing file for a resumed run and cut every per-frame dataset to `frames` frames
  // (the count recorded in the checkpoint), so the resumed run appends exactly where it left off.
  static std::unique_ptr<TrajectoryWriter> reopen(const std::string& path, const Model& model,
                                                  std::int64_t frames);
  ~TrajectoryWriter();

  // Append one frame: bulk position, velocity, angular velocity, orientation; the wall angle; the
  // contacts.
  void write_frame(const Model& model, const State& state, const std::vector<ContactRecord>& contacts);
  // Make everything written so far durable (H5Fflush).
  void flush();
  std::int64_t frames() const;

  struct Impl;
 private:
  explicit TrajectoryWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// What a reader sees; used by the tests and by cgtool's input layer later.
struct TrajectoryInfo {
  int version_major = 0, version_minor = 0;
  std::int64_t frames = 0;  // complete frames
  int n_bulk = 0, n_fixed = 0;
  std::string scene_text;
};
TrajectoryInfo read_trajectory_info(const std::string& path);
// Bulk positions of one frame, [n_bulk].
std::vector<Vec3> read_frame_positions(const std::string& path, std::int64_t frame);
// Contacts of one frame.
std::vector<ContactRecord> read_frame_contacts(const std::string& path, std::int64_t frame);

}  // namespace tumbler
