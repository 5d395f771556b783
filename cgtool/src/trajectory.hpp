// Streaming reader of trajectory files (docs/trajectory-format.md, schema 1.x and 2.x, any minor
// version).
//
// Design:
// - `TrajectoryMeta` is everything constant in a file (species, particles, box, gravity, wall
//   rotation) and the complete frames of each stream; `TrajectoryReader` checks the schema
//   version and what the file must carry, and counts the complete frames of each stream by the
//   document's rules 1 and 2 (extents, then a chunk lookup and a one-element read of every
//   chunk holding the frame, from the last frame down; frame 0 too).
// - The CG's frames: `select_frames(contacts)` builds, once, the list of frames the run
//   averages over. In 1.x every frame holds particles and contacts (one joint frame count). In
//   2.x the particle and contact streams have frames of their own: without contacts the CG's
//   frames are the particle frames; with contacts only the particle frames whose step (an exact
//   integer) has a contact frame, paired with that contact frame. The list holds a frame index
//   per stream and the time of each CG frame (a few 100k numbers at most); nothing else grows
//   with the number of frames.
// - The window: `cover_first` .. `cover_last` are the times every stream the CG's frames come from
//   covers (2.x with contacts: the overlap of the two streams), the default window. In 2.x a window
//   reaching beyond them, or holding no CG frame, is refused (resolve() in options.cpp,
//   plan_frames() in coarse_grain.cpp) with `window_refused`'s message, which names each stream's
//   complete frames; 1.x accepts any window overlapping its frames.
// - `FrameBatch` holds a few CG frames (optionally strided). When their particle frames are
//   evenly spaced (always in 1.x, and in 2.x when contacts come every k-th particle frame) the
//   values are read with one strided hyperslab read per dataset, and the contact rows of
//   consecutive contact frames with one contiguous read, so the cost per HDF5 call is spread
//   over the batch; otherwise frame by frame. Memory is the batch size times one frame.
// - Orientation (format 1.1) is not needed and not read; 2.x counts it in the particle stream's
//   complete frames when present (rule 1 lists it).
#pragma once

#include "h5io.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace tumbler::cg {

using Vec3 = std::array<double, 3>;

// The complete frames of one stream (1.x: the joint frames, the same for both streams).
struct StreamSpan {
  std::int64_t frames = 0;
  double t_first = 0, t_last = 0;  // times of its first and last complete frame (when frames > 0)
  double interval = 0;             // the stream's time between frames
};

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
  // How exactly positions and contact points are stored: an absolute error (format 2.x "fixed":
  // 0.5 10^-decimals) and a relative one (the rounding of the stored float type).
  double stored_abs_error = 0.0, stored_rel_error = 0.0;
  StreamSpan particles;
  StreamSpan contacts;  // 2.x: counted by select_frames(true) only
  // The CG's frames (select_frames): their number, the time between consecutive ones (the
  // spacing of the frames actually used, for the window's span) and the times every stream
  // they come from covers (the default window).
  bool with_contacts = false;
  std::int64_t frames = 0;
  double frame_interval = 0;
  double cover_first = 0, cover_last = 0;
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

// Times within this of a window's ends count as inside it (times are step · dt, rounded).
inline double window_tolerance(double t_start, double t_end) {
  return 1e-9 * std::max({1.0, std::abs(t_start), std::abs(t_end)});
}

// "trajectory 'x.h5': window [a, b] <why>: particle frames .. every .., contact frames .. every
// ..; choose window.t_start/t_end within lo .. hi" for the streams the CG's frames come from.
std::string window_refused(const TrajectoryMeta& m, double t_start, double t_end, const std::string& why);

class TrajectoryReader {
 public:
  // Opens and validates (throws InputError naming the file and what is wrong).
  explicit TrajectoryReader(const std::string& path);
  ~TrajectoryReader();
  TrajectoryReader(const TrajectoryReader&) = delete;
  TrajectoryReader& operator=(const TrajectoryReader&) = delete;

  const TrajectoryMeta& meta() const { return meta_; }
  // Chooses the CG's frames: with `contacts`, only those that have contacts (2.x: pairing by
  // step). Throws InputError when there is none. Call before the functions below.
  void select_frames(bool contacts);
  // Time of CG frame k.
  double frame_time(std::int64_t k) const { return time_[static_cast<std::size_t>(k)]; }
  // First CG frame with time >= t (frames if none).
  std::int64_t first_frame_at_or_after(double t) const;
  // Reads CG frames first, first + stride, ... (count of them); contacts only if `contacts`
  // (which needs select_frames(true)).
  void read(std::int64_t first, std::int64_t count, std::int64_t stride, bool contacts, FrameBatch& out) const;

 private:
  struct Series;
  void read_meta();
  void open_particle_series();
  void open_contact_series();
  std::int64_t joint_frames() const;
  std::int64_t particle_frames() const;
  std::int64_t contact_frames() const;
  bool per_frame_readable(const std::vector<h5io::Reader::Series>& series, std::int64_t f) const;
  bool rows_readable(std::int64_t f) const;
  StreamSpan span_of(std::int64_t frames, const h5io::Reader::Series& time, const std::string& group) const;
  void pair_by_step();
  void read_values(std::int64_t first, std::int64_t count, std::int64_t stride, FrameBatch& b) const;
  void read_contacts(std::int64_t first, std::int64_t count, std::int64_t stride, FrameBatch& b) const;
  TrajectoryMeta meta_;
  std::unique_ptr<h5io::Reader> file_;
  std::unique_ptr<Series> s_;
  // Per CG frame: its particle frame, its contact frame (with contacts) and its time.
  std::vector<std::int64_t> pframe_, cframe_;
  std::vector<double> time_;
};

}  // namespace tumbler::cg
