// Each stream's datasets and the complete-frame rules of docs/trajectory-format.md (rules 1 and 2),
// shared by the writer (trajectory.cpp) and the readers below; trajectory_streams.hpp.
#include "trajectory_streams.hpp"

#include "scale_offset.hpp"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <stdexcept>

namespace tumbler::traj {

namespace {

using h5::TypeOf;

constexpr hsize_t kFrameChunk = 1024;  // frames per chunk of the 1-D per-frame series
// At most this many frames per chunk of a per-particle value: a small system's frames then still
// reach the file every few seconds of a run, where a reader (or a kill) sees them.
constexpr hsize_t kMaxValueChunkFrames = 128;

// ---- the streams' datasets --------------------------------------------------------------------

// Frames per chunk of a stream whose largest per-particle record has `values` float64 values.
hsize_t frames_per_chunk(const TrajectoryChunks& ch, hsize_t values) {
  return std::clamp<hsize_t>(ch.value_bytes / std::max<hsize_t>(8 * values, 1), 4, kMaxValueChunkFrames);
}

h5::SeriesSpec index_spec(hid_t type) { return {type, {}, kFrameChunk, Filter::None, 0}; }

// Creates (`create`) or opens the datasets of stream `s` in `root`.
StreamFiles stream_files(h5::Group& root, Stream s, const RealStorage& real, hsize_t n_bulk, const TrajectoryChunks& ch,
                         bool create) {
  StreamFiles st;
  st.kind = s;
  auto column = [&](const std::string& path, const h5::SeriesSpec& spec, bool integer, hsize_t record) {
    const auto slash = path.rfind('/');
    h5::Group g = root.group(path.substr(0, slash));
    const std::string name = path.substr(slash + 1);
    return Column{create ? g.create_series(name, spec) : g.series(name, h5::ChunkCache::WriteThrough), integer, record,
                  {}, {}, spec.filter == Filter::FixedDecimals ? spec.decimals : -1};
  };
  auto element_groups = [&](const std::string& parent, const std::vector<std::string>& names) {
    if (!create) return;
    h5::Group g = root.group(parent);
    for (const std::string& n : names) g.create_group(n);
  };
  const h5::SeriesSpec i64 = index_spec(TypeOf<std::int64_t>::file()), f64 = index_spec(TypeOf<double>::file());
  auto steps_and_times = [&](const std::string& element) {
    st.index.push_back(column(element + "/step", i64, true, 1));
    st.index.push_back(column(element + "/time", f64, false, 1));
  };
  if (s == Stream::Contacts) {
    st.chunk = ch.rows;
    const h5::SeriesSpec ids{TypeOf<std::int32_t>::file(), {}, st.chunk, Filter::ScaleOffsetInt, 0};
    const h5::SeriesSpec vec{real.type, {3}, st.chunk, real.filter, real.decimals};
    st.data.push_back(column("contacts/i", ids, true, 1));
    st.data.push_back(column("contacts/j", ids, true, 1));
    st.data.push_back(column("contacts/point", vec, false, 3));
    st.data.push_back(column("contacts/force", vec, false, 3));
    st.index.push_back(column("contacts/offset", i64, true, 1));
    steps_and_times("contacts");
    return st;
  }
  const bool tracks = s == Stream::Tracks;
  const std::string group = tracks ? "particles/tracks" : "particles/bulk";
  const std::vector<std::string> elements =
      tracks ? std::vector<std::string>{"position"}
             : std::vector<std::string>{"position", "velocity", "angular_velocity", "orientation"};
  st.chunk = frames_per_chunk(ch, (tracks ? 3 : 4) * n_bulk);
  element_groups(group, elements);
  for (const std::string& e : elements) {
    const hsize_t r = e == "orientation" ? 4 : 3;
    st.data.push_back(column(group + "/" + e + "/value", {real.type, {n_bulk, r}, st.chunk, real.filter, real.decimals},
                             false, n_bulk * r));
  }
  if (!tracks) {
    element_groups("observables", {"wall_angle", "wall_omega"});
    st.index.push_back(column("observables/wall_angle/value", f64, false, 1));
    st.index.push_back(column("observables/wall_omega/value", f64, false, 1));
  }
  for (const std::string& e : elements) steps_and_times(group + "/" + e);
  if (!tracks)
    for (const char* o : {"observables/wall_angle", "observables/wall_omega"}) steps_and_times(o);
  return st;
}

}  // namespace

// The last chunk of a run, partly filled, is encoded padded with its first value, which widens no
// range (records past the extent are never read).
void Column::write_encoded(hsize_t n) {
  if (record == 0) {  // records of no values (a scene without bulk particles)
    series.resize(series.size() + n);
    return;
  }
  const hsize_t chunk = series.chunk_records();
  std::vector<double> padded;
  std::vector<unsigned char> encoded;
  for (hsize_t at = 0; at < n; at += chunk) {
    const hsize_t count = std::min(chunk, n - at);
    const double* v = real.data() + at * record;
    if (count < chunk) {
      padded.assign(chunk * record, v[0]);
      std::copy(v, v + count * record, padded.begin());
      v = padded.data();
    }
    h5::encode_scale_offset(v, chunk * record, decimals, encoded);
    series.append_encoded_chunk(encoded, count);
  }
  real.erase(real.begin(), real.begin() + static_cast<std::ptrdiff_t>(n * record));
}

Layout open_layout(h5::Group& root, const RealStorage& real, hsize_t n_bulk, const TrajectoryChunks& ch, bool create,
                   bool tracks) {
  Layout l;
  for (int k = 0; k < kStreamCount; ++k) {
    const auto s = static_cast<Stream>(k);
    if (s == Stream::Tracks && !tracks) continue;
    l.streams[static_cast<std::size_t>(k)] = stream_files(root, s, real, n_bulk, ch, create);
  }
  if (create) l.stream(Stream::Contacts)->index[0].series.append(std::int64_t{0});
  return l;
}

// ---- reading: complete frames (docs/trajectory-format.md, rules 1 and 2) ----------------------

namespace {
// The data records frame f of a stream holds, [first, first + count).
bool data_range(StreamFiles& st, hsize_t f, hsize_t& first, hsize_t& count) {
  if (!st.rows()) {
    first = f, count = 1;
    return true;
  }
  h5::Series& offset = st.index[0].series;
  if (!offset.stored(f, 2)) return false;
  std::int64_t o[2];
  offset.read_rows(f, 2, o);
  if (o[0] < 0 || o[1] < o[0]) return false;
  first = static_cast<hsize_t>(o[0]), count = static_cast<hsize_t>(o[1] - o[0]);
  return true;
}

}  // namespace

// Whether frame f of a stream is fully on disk (point 4 at the top of trajectory.cpp). A frame without contact
// rows is checked by the last row before it: a flush indexes many frames at once, so an empty
// frame among them says nothing by its own rows about whether the chunks it follows are indexed.
bool frame_stored(StreamFiles& st, hsize_t f) {
  try {
    for (Column& c : st.index)
      if (!c.series.stored(f, st.rows() && &c == &st.index[0] ? 2 : 1)) return false;
    hsize_t first = 0, count = 0;
    if (!data_range(st, f, first, count)) return false;
    if (count == 0 && first > 0) first -= 1, count = 1;
    for (Column& c : st.data)
      if (!c.series.stored(first, count)) return false;
    return true;
  } catch (const h5::Error&) {
    return false;
  }
}

namespace {
// Rule 1: the frames every index series (and the data) reaches.
std::int64_t indexed_frames(StreamFiles& st) {
  hsize_t n = std::numeric_limits<hsize_t>::max(), data = std::numeric_limits<hsize_t>::max();
  for (std::size_t c = 0; c < st.index.size(); ++c) {
    const hsize_t size = st.index[c].series.size();
    n = std::min(n, st.rows() && c == 0 ? (size > 0 ? size - 1 : 0) : size);  // the offsets: frames + 1
  }
  for (Column& c : st.data) data = std::min(data, c.series.size());
  if (!st.rows()) return static_cast<std::int64_t>(std::min(n, data));
  while (n > 0) {
    std::int64_t end = 0;
    st.index[0].series.read_rows(n, 1, &end);
    if (end >= 0 && static_cast<hsize_t>(end) <= data) break;
    --n;
  }
  return static_cast<std::int64_t>(n);
}

}  // namespace

std::int64_t complete_frames(StreamFiles& st) {
  std::int64_t n = 0;
  try {
    n = indexed_frames(st);
  } catch (const h5::Error&) {
    return 0;
  }
  while (n > 0 && !frame_stored(st, static_cast<hsize_t>(n - 1))) --n;
  // A half-written root split of a chunk index leaves the newest frames readable and the oldest
  // not (point 6 at the top): then nothing counts.
  if (n > 0 && !frame_stored(st, 0)) n = 0;
  return n;
}

void check_version(const h5::Group& root, const std::string& path) {
  if (!root.exists("tumbler")) throw std::runtime_error("'" + path + "' is not a tumbler trajectory (no /tumbler group)");
  std::vector<std::int32_t> v = root.group("tumbler").attr_vector<std::int32_t>("format_version");
  if (v.size() != 2 || v[0] != kTrajectoryVersionMajor)
    throw std::runtime_error("trajectory '" + path + "' has format version " +
                             (v.size() == 2 ? std::to_string(v[0]) + "." + std::to_string(v[1]) : "?") +
                             "; this build writes and resumes " + std::to_string(kTrajectoryVersionMajor) +
                             ".x (tumbler-cg reads 1.x too)");
}

RealStorage file_storage(const h5::Group& root) {
  const std::string p = root.group("tumbler").attr_string("precision");
  OutputSpec o;
  o.precision = p == "single" ? Precision::Single : p == "fixed" ? Precision::Fixed : Precision::Double;
  o.decimals = root.group("tumbler").attr<std::int32_t>("decimals");
  return real_storage(o);
}

}  // namespace tumbler::traj

namespace tumbler {

namespace {

// An open trajectory for reading.
struct Reader {
  h5::File file;
  h5::Group root;
  traj::Layout layout;
  std::array<std::int64_t, kStreamCount> frames{};
};

Reader open_reader(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("trajectory file '" + path + "' does not exist");
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  traj::check_version(root, path);
  const auto n_bulk = static_cast<hsize_t>(root.dataset("particles/bulk/species").dims().at(0));
  traj::Layout l = traj::open_layout(root, traj::file_storage(root), n_bulk, {}, false, root.exists("particles/tracks"));
  Reader r{std::move(file), std::move(root), std::move(l), {}};
  for (int k = 0; k < kStreamCount; ++k)
    if (traj::StreamFiles* st = r.layout.stream(static_cast<Stream>(k)))
      r.frames[static_cast<std::size_t>(k)] = traj::complete_frames(*st);
  return r;
}

void check_frame(const Reader& r, const std::string& path, Stream s, std::int64_t frame) {
  const std::int64_t n = r.frames[static_cast<std::size_t>(s)];
  if (frame < 0 || frame >= n)
    throw std::out_of_range("trajectory '" + path + "': " + kStreamNames[static_cast<int>(s)] + " frame " +
                            std::to_string(frame) + " requested, " + std::to_string(n) + " complete frames");
}

}  // namespace

// ---- readers for the tests ----------------------------------------------------------------------

TrajectoryInfo read_trajectory_info(const std::string& path) {
  Reader r = open_reader(path);
  TrajectoryInfo info;
  std::vector<std::int32_t> v = r.root.group("tumbler").attr_vector<std::int32_t>("format_version");
  info.version_major = v.at(0);
  info.version_minor = v.at(1);
  info.frames = r.frames[static_cast<std::size_t>(Stream::Particles)];
  info.contact_frames = r.frames[static_cast<std::size_t>(Stream::Contacts)];
  info.track_frames = r.frames[static_cast<std::size_t>(Stream::Tracks)];
  info.n_bulk = static_cast<int>(r.root.dataset("particles/bulk/species").dims().at(0));
  info.n_fixed = static_cast<int>(r.root.dataset("particles/wall/species").dims().at(0));
  info.scene_text = r.root.group("tumbler").read_string("scene_text");
  return info;
}

std::vector<Vec3> read_frame_positions(const std::string& path, std::int64_t frame, bool tracks) {
  Reader r = open_reader(path);
  const Stream s = tracks ? Stream::Tracks : Stream::Particles;
  check_frame(r, path, s, frame);
  const h5::Series& value = r.layout.stream(s)->data[0].series;
  std::vector<Vec3> x(value.dims().at(1));
  if (!x.empty()) value.read_rows(static_cast<hsize_t>(frame), 1, x[0].data());
  return x;
}

std::vector<ContactRecord> read_frame_contacts(const std::string& path, std::int64_t frame) {
  Reader r = open_reader(path);
  check_frame(r, path, Stream::Contacts, frame);
  traj::StreamFiles& c = *r.layout.stream(Stream::Contacts);
  std::int64_t o[2];
  c.index[0].series.read_rows(static_cast<hsize_t>(frame), 2, o);
  const auto first = static_cast<hsize_t>(o[0]), rows = static_cast<hsize_t>(o[1] - o[0]);
  std::vector<std::int32_t> i(rows), j(rows);
  std::vector<double> point(3 * rows), force(3 * rows);
  c.data[0].series.read_rows(first, rows, i.data());
  c.data[1].series.read_rows(first, rows, j.data());
  c.data[2].series.read_rows(first, rows, point.data());
  c.data[3].series.read_rows(first, rows, force.data());
  std::vector<ContactRecord> out(rows);
  for (hsize_t k = 0; k < rows; ++k) {
    out[k].i = i[k];
    out[k].j = j[k];
    out[k].point = Vec3(point[3 * k], point[3 * k + 1], point[3 * k + 2]);
    out[k].force = Vec3(force[3 * k], force[3 * k + 1], force[3 * k + 2]);
  }
  return out;
}

std::int64_t read_frame_step(const std::string& path, Stream s, std::int64_t frame) {
  Reader r = open_reader(path);
  check_frame(r, path, s, frame);
  traj::StreamFiles& st = *r.layout.stream(s);
  std::int64_t step = 0;
  st.index[st.rows() ? 1 : st.kind == Stream::Tracks ? 0 : 2].series.read_rows(static_cast<hsize_t>(frame), 1, &step);
  return step;
}

}  // namespace tumbler
