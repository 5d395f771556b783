// Internals of the trajectory file shared by its writer (trajectory.cpp) and its readers
// (trajectory_streams.cpp): each stream's datasets, the frames held in memory, and the rules by
// which a reader counts a stream's complete frames (docs/trajectory-format.md). Not part of the
// public API; include trajectory.hpp instead.
#pragma once

#include "h5.hpp"
#include "trajectory.hpp"

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace tumbler::traj {

using Filter = h5::SeriesSpec::Filter;

// How the file stores a stream's floating-point data, from the scene's precision.
struct RealStorage {
  hid_t type;
  Filter filter;
  int decimals;
};
inline RealStorage real_storage(const OutputSpec& o) {
  switch (o.precision) {
    case Precision::Single: return {h5::TypeOf<float>::file(), Filter::None, -1};
    case Precision::Fixed: return {h5::TypeOf<double>::file(), Filter::FixedDecimals, o.decimals};
    case Precision::Double: break;
  }
  return {h5::TypeOf<double>::file(), Filter::None, -1};
}
inline const char* precision_name(Precision p) {
  return p == Precision::Single ? "single" : p == Precision::Fixed ? "fixed" : "double";
}

// One dataset of a stream and the records of it held in memory.
struct Column {
  h5::Series series;
  bool integer = false;    // held as int64 (steps, offsets, ids), else as double
  hsize_t record = 1;      // values per record
  std::vector<double> real;
  std::vector<std::int64_t> ints;
  int decimals = -1;       // >= 0: chunks encoded here for the scale-offset filter (scale_offset.hpp)

  std::string name() const { return series.path().substr(1); }  // without the leading '/'
  void hold(const double* v) { real.insert(real.end(), v, v + record); }
  void hold(std::int64_t v) { ints.push_back(v); }
  // Append the first n held records to the file and drop them from memory.
  void write(hsize_t n) {
    if (n == 0) return;
    if (decimals >= 0) {
      write_encoded(n);
    } else if (integer) {
      series.append(ints.data(), n);
      ints.erase(ints.begin(), ints.begin() + static_cast<std::ptrdiff_t>(n * record));
    } else {
      series.append(real.data(), n);
      real.erase(real.begin(), real.begin() + static_cast<std::ptrdiff_t>(n * record));
    }
  }
  // write() for an encoded column, a chunk at a time.
  void write_encoded(hsize_t n);
};

// A stream: chunked data columns and per-frame index columns (written in this order, the steps
// and times last). For the particle and track streams a data record is a frame; for the contact
// stream it is a row, and `offset` (the first index column) says where each frame's rows end.
struct StreamFiles {
  Stream kind = Stream::Particles;
  std::vector<Column> data, index;
  hsize_t chunk = 1;           // data records per chunk
  std::int64_t frames_on_disk = 0, data_on_disk = 0;
  std::int64_t held = 0;       // frames held
  std::int64_t held_data = 0;  // data records held

  bool rows() const { return kind == Stream::Contacts; }
  std::vector<Column*> columns() {
    std::vector<Column*> v;
    for (auto* part : {&data, &index})
      for (Column& c : *part) v.push_back(&c);
    return v;
  }
  // Frames of the held ones whose data would be in the file after `data` records are.
  std::int64_t frames_covered(std::int64_t data_total) const {
    if (!rows()) return std::min<std::int64_t>(held, data_total - data_on_disk);
    std::int64_t n = 0;  // held frames' row ends are the offset column's held values
    while (n < held && index[0].ints[static_cast<std::size_t>(n)] <= data_total) ++n;
    return n;
  }
  // Write the whole chunks held (all, if `final`) and the index of the frames they complete.
  // Returns whether anything was written.
  bool advance(bool final) {
    const std::int64_t n_data = final ? held_data : held_data / static_cast<std::int64_t>(chunk) * static_cast<std::int64_t>(chunk);
    const std::int64_t n_frames = final ? held : frames_covered(data_on_disk + n_data);
    if (n_data == 0 && n_frames == 0) return false;
    for (Column& c : data) c.write(static_cast<hsize_t>(n_data));
    for (Column& c : index) c.write(static_cast<hsize_t>(n_frames));
    data_on_disk += n_data;
    held_data -= n_data;
    frames_on_disk += n_frames;
    held -= n_frames;
    return true;
  }
};

struct Layout {
  std::array<std::optional<StreamFiles>, kStreamCount> streams;
  StreamFiles* stream(Stream s) { return streams[static_cast<std::size_t>(s)] ? &*streams[static_cast<std::size_t>(s)] : nullptr; }
};

// The streams a file has, created (`create`) or opened for writing: particles and contacts always
// (contacts without frames when the scene writes none), tracks when asked (`tracks`).
Layout open_layout(h5::Group& root, const RealStorage& real, hsize_t n_bulk, const TrajectoryChunks& ch, bool create,
                   bool tracks);
// Whether frame f of a stream is fully on disk, and the stream's complete frames (rules 1 and 2).
bool frame_stored(StreamFiles& st, hsize_t f);
std::int64_t complete_frames(StreamFiles& st);
// Throws unless `root` is a trajectory of the major version this build writes.
void check_version(const h5::Group& root, const std::string& path);
// The storage a file's /tumbler@precision and @decimals name.
RealStorage file_storage(const h5::Group& root);

}  // namespace tumbler::traj
