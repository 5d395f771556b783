// The trajectory file (HDF5, following H5MD 1.1 where it has a place). Schema and version:
// docs/trajectory-format.md. Three streams (particles, contacts, tracks), each with its own frames;
// a run killed at any moment leaves a file readable up to the last complete frame of each.
#pragma once

#include "model.hpp"
#include "state.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tumbler {

inline constexpr int kTrajectoryVersionMajor = 2;
inline constexpr int kTrajectoryVersionMinor = 0;  // 2.0: streams, fixed precision, whole-chunk writes

// One contact of a frame. i < j, i is a bulk particle, j bulk or fixed (wall).
struct ContactRecord {
  std::int32_t i = 0, j = 0;
  Vec3 point = Vec3::Zero();  // contact point (for i: branch b_i = point - x_i; for j likewise,
                              // with x_j taken as the periodic image nearest to x_i)
  Vec3 force = Vec3::Zero();  // total contact force on i (the force on j is -force)
};

// Chunk sizes (docs/trajectory-format.md, "Storage"). Tests choose small ones so that a few
// frames cross chunk boundaries.
struct TrajectoryChunks {
  std::size_t value_bytes = 2u << 20;  // about this many bytes of float64 per chunk of a per-particle value
  std::uint64_t rows = 131072;         // contact rows per chunk
};

// What a writer holds in memory: each stream's frames that do not yet fill a chunk, and how much
// of the stream is in the file. A checkpoint stores it (checkpoint.hpp), so that a resumed run
// writes the same chunks as a run never interrupted.
struct PendingFrames {
  struct Column {
    std::string name;  // the dataset's path in the trajectory, e.g. "particles/bulk/position/value"
    bool integer = false;
    std::vector<double> real;        // the held records, flattened (integer = false)
    std::vector<std::int64_t> ints;  // (integer = true)
  };
  struct Part {
    std::int64_t frames_on_disk = 0;  // the stream's frames in the file
    std::int64_t data_on_disk = 0;    // records of its chunked datasets in the file (contacts: rows)
    std::int64_t held = 0;            // frames held in memory
    std::vector<Column> columns;
  };
  std::array<Part, kStreamCount> streams;
};

class TrajectoryWriter {
 public:
  // Create `path` (truncating any file there) and write the per-run metadata: scene, species,
  // per-particle species and mass, the wall's reference positions.
  static std::unique_ptr<TrajectoryWriter> create(const std::string& path, const Model& model, const State& state,
                                                  const TrajectoryChunks& chunks = {});
  // Reopen an existing file for a resumed run: cut every stream to what `pending` (from the
  // checkpoint) records as in the file, and hold its frames in memory again.
  static std::unique_ptr<TrajectoryWriter> reopen(const std::string& path, const Model& model,
                                                  const PendingFrames& pending, const TrajectoryChunks& chunks = {});
  ~TrajectoryWriter();

  // Hand over one frame of stream `s`: the particle stream takes the bulk's positions, velocities,
  // angular velocities, orientations and the wall angle; the track stream the positions; the
  // contact stream `contacts`. Frames reach the file a chunk at a time.
  void write_frame(Stream s, const State& state, const std::vector<ContactRecord>& contacts = {});
  // Write every frame still held (the partly filled last chunks). At the end of the run: the file
  // then takes no more frames.
  void finish();
  // What a checkpoint must keep.
  PendingFrames pending() const;
  std::int64_t frames(Stream s) const;          // handed over: in the file and held
  std::int64_t frames_on_disk(Stream s) const;  // in the file

  struct Impl;
 private:
  explicit TrajectoryWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// What a reader sees; used by the tests.
struct TrajectoryInfo {
  int version_major = 0, version_minor = 0;
  std::int64_t frames = 0;          // complete frames of the particle stream
  std::int64_t contact_frames = 0;  // of the contact stream
  std::int64_t track_frames = 0;    // of the track stream (0 when the file has none)
  int n_bulk = 0, n_fixed = 0;
  std::string scene_text;
};
TrajectoryInfo read_trajectory_info(const std::string& path);
// Bulk positions of one particle frame, [n_bulk] (`tracks`: of one track frame).
std::vector<Vec3> read_frame_positions(const std::string& path, std::int64_t frame, bool tracks = false);
// Contacts of one contact frame.
std::vector<ContactRecord> read_frame_contacts(const std::string& path, std::int64_t frame);
// Step of one frame of a stream.
std::int64_t read_frame_step(const std::string& path, Stream s, std::int64_t frame);

}  // namespace tumbler
