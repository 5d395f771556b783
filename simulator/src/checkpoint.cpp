// Checkpoints: every field of State, plus the scene it belongs to, in one HDF5 file.
//
// Layout: root attributes `format_version` = [1, 6] and `kind` = "tumbler-checkpoint";
// /model/{resolved_toml, scene_text, scene_path} (strings); /state/<field> one dataset per State
// field (scalars as scalar datasets, per-particle Vec3 arrays as [n, 3] float64, the Verlet pairs
// as parallel arrays pair_i, pair_j, pair_xi, pair_f_prev, pair_in_contact, pair_warm,
// pair_has_warm, pair_gap with their count n_pairs; orientations as [n, 4]). Doubles are stored as IEEE float64 little endian, which on x86-64 is the memory
// format itself, so every bit (signed zeros, NaN payloads) comes back.
//
// Adding a State field is one line in kFields below (name and member pointer, and the minor
// version that added it); the same line writes and reads it. Files of an older minor version are
// read with State's defaults for the fields they lack (spheres-only 1.0 files: identity
// orientations; pair gaps 0, i.e. evaluate; before 1.4 pair_f_prev held only the non-elastic
// part of the force: such a file resumes with a one-step O(dt^2) error in the pairs in contact;
// before 1.6 no missed drift and slots = ids). Datasets a version no longer reads (a_prev and
// alpha_prev before 1.6) are ignored. Types handled by put/get: int, bool, Stage, std::int64_t, double,
// std::string, std::vector<int>, std::vector<Vec3>, std::vector<Quaterniond>, and vectors of
// Pair members.
//
// Atomicity: the file is written to `path + ".tmp"`, closed (checked), fsync'ed and renamed over
// `path`; a kill at any point leaves the previous checkpoint intact (at worst a stale .tmp, which
// the next write truncates).
#include "checkpoint.hpp"

#include "h5.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <type_traits>

namespace tumbler {

namespace {

constexpr std::int32_t kCheckpointMajor = 1;
constexpr std::int32_t kCheckpointMinor = 7;  // 1.1: orientations, pair warm starts; 1.2: insertion
                                              // rounds; 1.3: pair gap bounds; 1.4: pair_f_prev the
                                              // whole force; 1.5: energy guard; 1.6: the drift
                                              // missed on the last step (shift, turn), bulk ids;
                                              // a_prev, alpha_prev dropped (unused); 1.7: output
                                              // slots, frames per stream, the trajectory's held
                                              // frames (trajectory format 2)
// A checkpoint before 1.7 belongs to a format-1 trajectory, which this build cannot append to.
constexpr std::int32_t kOldestResumable = 7;
constexpr const char* kKind = "tumbler-checkpoint";

static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 arrays are written as [n, 3] doubles");

[[noreturn]] void bad(const h5::Group& g, const char* name, const std::string& what) {
  throw std::runtime_error("checkpoint '" + g.file_name() + "': " + g.child(name) + ": " + what);
}

// ---- storage of one value, by type -----------------------------------------------------------

void put(h5::Group& g, const char* n, const std::vector<Vec3>& v) {
  g.write(n, v.empty() ? nullptr : v[0].data(), {v.size(), 3});
}
void get(const h5::Group& g, const char* n, std::vector<Vec3>& v) {
  std::vector<hsize_t> d;
  std::vector<double> a = g.read<double>(n, &d);
  if (d.size() != 2 || d[1] != 3) bad(g, n, "expected an [n, 3] array");
  v.assign(d[0], Vec3::Zero());
  if (!a.empty()) std::memcpy(v[0].data(), a.data(), a.size() * sizeof(double));
}

// Quaternions as [n, 4] in Eigen's coefficient order (x, y, z, w).
static_assert(sizeof(Eigen::Quaterniond) == 4 * sizeof(double), "quaternions are written as [n, 4] doubles");
void put(h5::Group& g, const char* n, const std::vector<Eigen::Quaterniond>& v) {
  g.write(n, v.empty() ? nullptr : v[0].coeffs().data(), {v.size(), 4});
}
void get(const h5::Group& g, const char* n, std::vector<Eigen::Quaterniond>& v) {
  std::vector<hsize_t> d;
  std::vector<double> a = g.read<double>(n, &d);
  if (d.size() != 2 || d[1] != 4) bad(g, n, "expected an [n, 4] array");
  v.assign(d[0], Eigen::Quaterniond::Identity());
  if (!a.empty()) std::memcpy(v[0].coeffs().data(), a.data(), a.size() * sizeof(double));
}

template <h5::Element T>
void put(h5::Group& g, const char* n, const std::vector<T>& v) {
  g.write(n, v);
}
template <h5::Element T>
void get(const h5::Group& g, const char* n, std::vector<T>& v) {
  std::vector<hsize_t> d;
  v = g.read<T>(n, &d);
  if (d.size() != 1) bad(g, n, "expected a 1-D array");
}

template <h5::Element T>
void put(h5::Group& g, const char* n, T x) {
  g.write_scalar(n, x);
}
template <h5::Element T>
void get(const h5::Group& g, const char* n, T& x) {
  x = g.read_scalar<T>(n);
}

void put(h5::Group& g, const char* n, bool x) { put(g, n, static_cast<std::uint8_t>(x ? 1 : 0)); }
void get(const h5::Group& g, const char* n, bool& x) {
  std::uint8_t u = 0;
  get(g, n, u);
  if (u > 1) bad(g, n, "expected 0 or 1");
  x = u != 0;
}

void put(h5::Group& g, const char* n, Stage x) { put(g, n, static_cast<std::uint8_t>(x)); }
void get(const h5::Group& g, const char* n, Stage& x) {
  std::uint8_t u = 0;
  get(g, n, u);
  if (u > static_cast<std::uint8_t>(Stage::Done)) bad(g, n, "unknown stage " + std::to_string(u));
  x = static_cast<Stage>(u);
}

void put(h5::Group& g, const char* n, const std::string& s) { g.write(n, s); }
void get(const h5::Group& g, const char* n, std::string& s) { s = g.read_string(n); }

// ---- the field table -------------------------------------------------------------------------

struct Field {
  const char* name;
  void (*write)(h5::Group&, const char*, const State&);
  void (*read)(const h5::Group&, const char*, State&);
  int since = 0;  // the minor version that added it; older files keep State's default
};
constexpr Field since(int minor, Field f) {
  f.since = minor;
  return f;
}

template <auto M>
constexpr Field member(const char* name) {
  return {name, [](h5::Group& g, const char* n, const State& s) { put(g, n, s.*M); },
          [](const h5::Group& g, const char* n, State& s) { get(g, n, s.*M); }};
}

// One member of every Pair, as a parallel array (bool as uint8, so std::vector<bool> is avoided).
template <auto M>
using PairMember = std::remove_cvref_t<decltype(std::declval<Pair&>().*M)>;
template <class T>
using Stored = std::conditional_t<std::is_same_v<T, bool>, std::uint8_t, T>;

template <auto M>
constexpr Field pair_member(const char* name) {
  using T = PairMember<M>;
  return {name,
          [](h5::Group& g, const char* n, const State& s) {
            std::vector<Stored<T>> v;
            v.reserve(s.pairs.size());
            for (const Pair& p : s.pairs) v.push_back(static_cast<Stored<T>>(p.*M));
            put(g, n, v);
          },
          [](const h5::Group& g, const char* n, State& s) {
            std::vector<Stored<T>> v;
            get(g, n, v);
            if (v.size() != s.pairs.size()) bad(g, n, "length differs from n_pairs");
            for (std::size_t k = 0; k < v.size(); ++k) {
              if constexpr (std::is_same_v<T, bool>) s.pairs[k].*M = v[k] != 0;
              else s.pairs[k].*M = v[k];
            }
          }};
}

// Must precede the pair members: reading it sizes State::pairs.
constexpr Field pair_count(const char* name) {
  return {name, [](h5::Group& g, const char* n, const State& s) { put(g, n, static_cast<std::int64_t>(s.pairs.size())); },
          [](const h5::Group& g, const char* n, State& s) {
            std::int64_t c = 0;
            get(g, n, c);
            if (c < 0) bad(g, n, "negative pair count");
            s.pairs.assign(static_cast<std::size_t>(c), Pair{});
          }};
}

const Field kFields[] = {
    member<&State::species>("species"),
    member<&State::x>("x"),
    member<&State::v>("v"),
    member<&State::w>("w"),
    member<&State::a>("a"),
    member<&State::alpha>("alpha"),
    since(6, member<&State::shift>("shift")),
    since(6, member<&State::turn>("turn")),
    member<&State::x_ref>("x_ref"),
    since(1, member<&State::q>("q")),
    member<&State::n_bulk>("n_bulk"),
    since(6, member<&State::id>("id")),
    pair_count("n_pairs"),
    pair_member<&Pair::i>("pair_i"),
    pair_member<&Pair::j>("pair_j"),
    pair_member<&Pair::xi>("pair_xi"),
    pair_member<&Pair::f_prev>("pair_f_prev"),
    pair_member<&Pair::in_contact>("pair_in_contact"),
    since(1, pair_member<&Pair::warm>("pair_warm")),
    since(1, pair_member<&Pair::has_warm>("pair_has_warm")),
    since(3, pair_member<&Pair::gap>("pair_gap")),
    member<&State::x_at_build>("x_at_build"),
    member<&State::list_valid>("list_valid"),
    member<&State::step>("step"),
    member<&State::time>("time"),
    member<&State::stage>("stage"),
    member<&State::stage_start_time>("stage_start_time"),
    member<&State::wall_angle>("wall_angle"),
    member<&State::wall_omega>("wall_omega"),
    since(7, member<&State::output_slot>("output_slot")),
    since(7, member<&State::frames_written>("frames_written")),
    member<&State::rng_state>("rng_state"),
    since(2, member<&State::pending_insert>("pending_insert")),
    since(2, member<&State::insert_rounds>("insert_rounds")),
    since(5, member<&State::wall_work>("wall_work")),
    since(5, member<&State::energy_floor>("energy_floor")),
    since(5, member<&State::energy_bound>("energy_bound")),
};

// fsync a file or directory; failures to sync are reported, except on filesystems that cannot
// sync a directory (EINVAL).
void sync_path(const std::string& p, bool directory) {
  int fd = ::open(p.c_str(), O_RDONLY | (directory ? O_DIRECTORY : 0));
  if (fd < 0) throw std::runtime_error("checkpoint: cannot open '" + p + "' to sync it: " + std::strerror(errno));
  int r = ::fsync(fd);
  int err = errno;
  ::close(fd);
  if (r != 0 && !(directory && err == EINVAL))
    throw std::runtime_error("checkpoint: cannot sync '" + p + "': " + std::strerror(err));
}

// /trajectory_pending/<stream>: the trajectory writer's held frames, one dataset per column
// (named by its path in the trajectory with '/' as '|'), f64 or i64, flattened; the counts as
// attributes.
void write_pending(h5::Group& root, const PendingFrames& p) {
  h5::Group g = root.create_group("trajectory_pending");
  for (int k = 0; k < kStreamCount; ++k) {
    const PendingFrames::Part& part = p.streams[static_cast<std::size_t>(k)];
    h5::Group s = g.create_group(kStreamNames[k]);
    s.set_attr("frames_on_disk", part.frames_on_disk);
    s.set_attr("data_on_disk", part.data_on_disk);
    s.set_attr("held", part.held);
    for (const PendingFrames::Column& c : part.columns) {
      std::string name = c.name;
      std::replace(name.begin(), name.end(), '/', '|');
      if (c.integer) s.write(name, c.ints);
      else s.write(name, c.real);
      s.dataset(name).set_attr("integer", std::int32_t{c.integer ? 1 : 0});
    }
  }
}

PendingFrames read_pending(const h5::Group& root) {
  PendingFrames p;
  const h5::Group g = root.group("trajectory_pending");
  for (int k = 0; k < kStreamCount; ++k) {
    PendingFrames::Part& part = p.streams[static_cast<std::size_t>(k)];
    const h5::Group s = g.group(kStreamNames[k]);
    part.frames_on_disk = s.attr<std::int64_t>("frames_on_disk");
    part.data_on_disk = s.attr<std::int64_t>("data_on_disk");
    part.held = s.attr<std::int64_t>("held");
    for (const std::string& name : s.children()) {
      PendingFrames::Column c;
      c.name = name;
      std::replace(c.name.begin(), c.name.end(), '|', '/');
      c.integer = s.dataset(name).attr<std::int32_t>("integer") != 0;
      if (c.integer) c.ints = s.read<std::int64_t>(name);
      else c.real = s.read<double>(name);
      part.columns.push_back(std::move(c));
    }
  }
  return p;
}

void write_file(const std::string& file, const Model& model, const State& state, const PendingFrames* pending) {
  h5::File f = h5::File::create(file);
  {
    h5::Group root = f.root();
    root.set_attr("format_version", std::vector<std::int32_t>{kCheckpointMajor, kCheckpointMinor});
    root.set_attr("kind", kKind);
    h5::Group m = root.create_group("model");
    m.write("resolved_toml", model.resolved_toml);
    m.write("scene_text", model.scene_text);
    m.write("scene_path", model.scene_path);
    h5::Group s = root.create_group("state");
    for (const Field& field : kFields) field.write(s, field.name, state);
    if (pending) write_pending(root, *pending);
  }
  f.close();
}

}  // namespace

void write_checkpoint(const std::string& path, const Model& model, const State& state, const PendingFrames* pending) {
  const std::string tmp = path + ".tmp";
  try {
    write_file(tmp, model, state, pending);
    sync_path(tmp, false);
    std::filesystem::rename(tmp, path);
    std::filesystem::path dir = std::filesystem::path(path).parent_path();
    sync_path(dir.empty() ? "." : dir.string(), true);
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw;
  }
}

Checkpoint read_checkpoint(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("checkpoint file '" + path + "' does not exist");
  h5::File f = h5::File::open(path, h5::Access::Read);
  h5::Group root = f.root();
  if (!root.has_attr("format_version") || !root.has_attr("kind") || root.attr_string("kind") != kKind)
    throw std::runtime_error("'" + path + "' is not a tumbler checkpoint");
  std::vector<std::int32_t> v = root.attr_vector<std::int32_t>("format_version");
  if (v.size() == 2 && v[0] == kCheckpointMajor && v[1] >= 0 && v[1] < kOldestResumable)
    throw std::runtime_error("checkpoint '" + path + "' has format version 1." + std::to_string(v[1]) +
                             ", written with a trajectory of format 1.x, which this build cannot continue; "
                             "start the run again (without --resume), or resume it with the tumbler that wrote it");
  if (v.size() != 2 || v[0] != kCheckpointMajor || v[1] > kCheckpointMinor || v[1] < 0) {
    std::string got;
    for (std::size_t k = 0; k < v.size(); ++k) {
      if (k) got += '.';  // (not (k ? "." : "") + ...: GCC 12 warns falsely, -Wrestrict, PR 105329)
      got += std::to_string(v[k]);
    }
    throw std::runtime_error("checkpoint '" + path + "' has format version " + got + "; this build reads " +
                             std::to_string(kCheckpointMajor) + ".0 to " + std::to_string(kCheckpointMajor) +
                             "." + std::to_string(kCheckpointMinor));
  }
  Checkpoint c;
  h5::Group m = root.group("model");
  c.resolved_toml = m.read_string("resolved_toml");
  c.scene_text = m.read_string("scene_text");
  c.scene_path = m.read_string("scene_path");
  h5::Group s = root.group("state");
  for (const Field& field : kFields)
    if (field.since <= v[1]) field.read(s, field.name, c.state);
  // Fields an older file lacks: identity orientations (1.0), no missed drift (before 1.6).
  const std::size_t n = c.state.x.size();
  if (c.state.q.size() != n) c.state.q.assign(n, Eigen::Quaterniond::Identity());
  for (auto* arr : {&c.state.shift, &c.state.turn})
    if (arr->size() != n) arr->assign(n, Vec3::Zero());
  if (c.state.frames_written.size() != static_cast<std::size_t>(kStreamCount))
    bad(s, "frames_written", "expected " + std::to_string(kStreamCount) + " entries, one per stream");
  c.has_pending = root.exists("trajectory_pending");
  if (c.has_pending) c.pending = read_pending(root);
  return c;
}

}  // namespace tumbler
