// Streaming reader of trajectory files (docs/trajectory-format.md, schema 1.x, any x >= 0).
//
// Design:
// - `TrajectoryMeta` is everything constant in a file (species, particles, box, gravity, wall
//   rotation); `open_trajectory` checks the schema version and what the file must carry, and
//   counts the complete frames by the document's rules 1 and 2 (extents, then a chunk lookup
//   and a one-element read of every chunk holding the frame, from the last frame down; frame 0
//   too). Nothing here grows with the number of frames: the frame times are looked up by a
//   binary search with one-element reads.
// - `FrameBatch` holds a few consecutive frames (optionally strided), read with one hyperslab
//   read per dataset, so the cost per HDF5 call is spread over the batch. Memory is the batch
//   size times one frame.
// - Orientation (format 1.1) is not needed and not read.
#pragma once

#include "h5io.hpp"

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tumbler::cg {

using Vec3 = std::array<double, 3>;

struct TrajectoryMeta {
  std::string path;
  int version_major = 0, version_minor = 0;
  std::string scene_kind;  // "drum" or "box"
  double dt = 0, wall_omega = 0, drum_radius = 0, output_interval = 0;
  Vec3 gravity{}, wall_centre{};
  std::vector<std::string> species_name;
  std::vector<int> species_fixed;
  std::vector<double> species_density, species_mass;
  int n_bulk = 0, n_fixed = 0;
  std::vector<int> bulk_species;    // [n_bulk]
  std::vector<double> bulk_mass;    // [n_bulk]
  Vec3 box_lo{}, box_edges{};
  std::array<bool, 3> periodic{};
  bool contacts_written = false;
  std::int64_t frames = 0;  // complete frames
};

// One or more frames: values are record-major (frame, particle, component).
struct FrameBatch {
  std::int64_t first = 0, count = 0, stride = 1;
  std::vector<double> time;        // [count]
  std::vector<double> position;    // [count, n_bulk, 3]
  std::vector<double> velocity;    // [count, n_bulk, 3]
  std::vector<std::int64_t> row0;  // [count + 1]: frame k's contacts are rows row0[k] .. row0[k+1]-1 of the batch
  std::vector<std::int32_t> ci, cj;
  std::vector<double> point, force;  // [rows, 3]
};

class TrajectoryReader {
 public:
  // Opens and validates (throws InputError naming the file and what is wrong).
  explicit TrajectoryReader(const std::string& path);
  ~TrajectoryReader();
  TrajectoryReader(const TrajectoryReader&) = delete;
  TrajectoryReader& operator=(const TrajectoryReader&) = delete;

  const TrajectoryMeta& meta() const { return meta_; }
  double frame_time(std::int64_t f) const;
  // First frame with time >= t (frames if none).
  std::int64_t first_frame_at_or_after(double t) const;
  // Reads frames first, first + stride, ... (count of them); contacts only if `contacts`.
  void read(std::int64_t first, std::int64_t count, std::int64_t stride, bool contacts, FrameBatch& out) const;

 private:
  struct Series;
  void read_meta();
  std::int64_t complete_frames() const;
  bool frame_readable(std::int64_t f) const;
  TrajectoryMeta meta_;
  std::unique_ptr<h5io::Reader> file_;
  std::unique_ptr<Series> s_;
};

}  // namespace tumbler::cg
