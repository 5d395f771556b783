// The trajectory file: HDF5, H5MD 1.1 where it has a place, schema version 2.0
// (docs/trajectory-format.md has the table; keep the two in step).
//
// Layout: /h5md (H5MD metadata), /tumbler (scene, run parameters, species), /particles/bulk,
// /particles/tracks and /particles/wall (H5MD particle groups), /observables/wall_angle and
// wall_omega, /contacts (custom: flat rows plus per-frame offsets). Three streams, each a `Stream`
// below with its own frames: particles (the bulk's four elements and the two observables),
// contacts, tracks (positions only).
//
// Each stream has chunked datasets ("data": per-particle values, or contact rows), which may be
// compressed, and 1-D per-frame series ("index": step, time, offset, the observables), which are
// not. Frames are held in memory until they fill a chunk of the data; then the whole chunks are
// written, then the index of every frame whose data is now in the file, then H5Fflush. The frames
// still held go into each checkpoint (PendingFrames), so a resume writes the same chunks.
//
// Surviving SIGKILL. A run may be killed at any instant; the file must then open (no SWMR, no
// "file open for write" flag: default, earliest format bounds) and yield the complete frames of
// each stream.
//  1. A stream's frame f is complete when every index series of the stream has more than f
//     records (the offsets more than f + 1) and its data reach that far; there is no frame
//     counter (an attribute would rewrite metadata in place).
//  2. The file is opened with metadata-cache evictions off (h5::Access::Append), so metadata
//     reaches the disk only inside H5Fflush (the superblock, with the file's end, last). There is
//     no chunk cache: every chunk is written, and entered in the chunk index, inside H5Dwrite (or
//     H5Dwrite_chunk, for the chunks encoded here: scale_offset.hpp), and
//     a flush writes the raw data it still holds (the sieve buffer) before any metadata. So
//     between two flushes the disk only gains raw data beyond the end it records, or unfiltered
//     index chunks updated in place (old bytes unchanged), and a frame whose chunks are all indexed
//     on disk has all its values there. (The metadata cache only grows, so every kCycleFlushes
//     flushes the writer closes and reopens the file right after a flush.)
//  3. Nothing referenced on disk is freed and reused during a run: a data chunk is written once,
//     whole (HDF5 frees a rewritten compressed chunk and may reallocate it over bytes the on-disk
//     index still points to), and the uncompressed index chunks keep their size and address
//     while they fill in place.
//  4. A kill during the metadata writes of a flush can leave the newest frames half indexed
//     (extents grown, chunk not in the index, or in the index but beyond the recorded end).
//     Readers check, from the last frame down, that a chunk lookup finds every chunk holding the
//     frame's records and that one element of each can be read, and count only frames that pass.
//  5. No metadata write is torn. The kernel copies a write page by page and a kill stops it
//     between two pages, so a B-tree node written across pages could be left with a new header
//     and old entries, which breaks lookups of frames finished long before. Every allocation is
//     aligned to a 4096-byte page (h5::Access::Append) and every chunk-index node fits in one
//     (kIstoreK); object headers and the superblock are smaller. The kill-point test in
//     tests/simulator/test_trajectory.cpp replays a flush's writes, stopping after each and at
//     each page boundary inside each (but inside the big data chunks, written beyond the end the
//     file records).
//  6. What is left: the chunk index of this format is a v1 B-tree, and appending to it splits
//     nodes now and then; a split moves existing entries and the flush writes nodes in address
//     order, the old node before the new one. A kill inside such a flush loses the last chunk of
//     frames (leaf split) or, for a root split, every frame of the stream (readers check frame 0
//     as well and then report none). Only SWMR (latest format, with the open-for-write flag
//     readers must open around) removes this; see docs/trajectory-format.md.
// reopen() cuts every stream to the counts in the checkpoint (data at chunk boundaries, so no
// chunk is rewritten) and flushes before anything new is written, so freed space is
// unreferenced. It does so in place only when the last flush completed; a half-flushed file is
// rebuilt from its complete frames first (see cleanly_flushed()).
#include "trajectory.hpp"

#include "h5.hpp"
#include "trajectory_streams.hpp"

#include <algorithm>
#include <filesystem>
#include <limits>
#include <optional>
#include <stdexcept>

namespace tumbler {

namespace {

#ifdef TUMBLER_VERSION
constexpr const char* kSoftwareVersion = TUMBLER_VERSION;
#else
constexpr const char* kSoftwareVersion = "0.1.0";
#endif

// The writer's metadata cache never evicts (point 2 at the top), so it grows by a few KB a flush;
// every kCycleFlushes flushes, right after one (when all of it is clean), the file is closed and
// reopened, which drops it.
constexpr int kCycleFlushes = 256;
// Chunk-index B-tree nodes hold 2 * kIstoreK entries (default 32). A node of a rank-r dataset
// takes 24 + (2K + 1)(8 + 8(r + 1)) + 2K * 8 bytes: with K = 42 at most 4096 for r <= 3, so each
// node, aligned to a page, is written within one page, which a kill cannot tear (point 5 at the top).
constexpr unsigned kIstoreK = 42;
constexpr std::size_t btree_node_bytes(unsigned k, unsigned rank) { return 24 + (2 * k + 1) * (8 + 8 * (rank + 1)) + 2 * k * 8; }
static_assert(btree_node_bytes(kIstoreK, 3) <= 4096 && btree_node_bytes(kIstoreK + 1, 3) > 4096);

using h5::TypeOf;
using namespace traj;
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 arrays are written as [n, 3] doubles");

const double* flat(const std::vector<Vec3>& v) { return v.empty() ? nullptr : v[0].data(); }

// ---- the file's groups ------------------------------------------------------------------------

void write_box(h5::Group& particles, const Domain& d) {
  h5::Group box = particles.create_group("box");
  box.set_attr("dimension", std::int32_t{3});
  std::vector<std::string> boundary;
  for (bool p : d.periodic) boundary.push_back(p ? "periodic" : "none");
  box.set_attr("boundary", boundary);
  Vec3 edges = d.length();
  box.write("edges", edges.data(), {3});
  box.write("lo", d.lo.data(), {3});
}

void write_h5md(h5::Group& root) {
  h5::Group h5md = root.create_group("h5md");
  h5md.set_attr("version", std::vector<std::int32_t>{1, 1});
  h5md.create_group("author").set_attr("name", "tumbler");
  h5::Group creator = h5md.create_group("creator");
  creator.set_attr("name", "tumbler-sim");
  creator.set_attr("version", kSoftwareVersion);
}

void write_species(h5::Group& tumbler, const Model& m) {
  h5::Group g = tumbler.create_group("species");
  const auto ns = static_cast<hsize_t>(m.n_species());
  std::vector<std::string> name;
  std::vector<std::int32_t> shape, fixed;
  std::vector<double> radius, semi, expo, mass, inertia, principal, density;
  for (const Species& s : m.species) {
    name.push_back(s.name);
    shape.push_back(static_cast<std::int32_t>(s.shape));
    fixed.push_back(s.fixed ? 1 : 0);
    radius.push_back(s.radius);
    const Vec3 ax = s.axes(), in = s.principal_inertia();
    semi.insert(semi.end(), {ax.x(), ax.y(), ax.z()});
    expo.insert(expo.end(), {2.0, 2.0});
    mass.push_back(s.mass);
    inertia.push_back(s.inertia);
    principal.insert(principal.end(), {in.x(), in.y(), in.z()});
    density.push_back(s.density);
  }
  g.write("name", name);
  g.write("shape", shape);
  g.write("radius", radius);
  g.write("semi_axes", semi.data(), {ns, 3});
  g.write("exponents", expo.data(), {ns, 2});
  g.write("mass", mass);
  g.write("inertia", inertia);
  g.write("inertia_principal", principal.data(), {ns, 3});
  g.write("density", density);
  g.write("fixed", fixed);
}

void write_tumbler(h5::Group& root, const Model& m) {
  h5::Group g = root.create_group("tumbler");
  g.set_attr("format_version", std::vector<std::int32_t>{kTrajectoryVersionMajor, kTrajectoryVersionMinor});
  g.set_attr("seed", static_cast<std::uint64_t>(m.seed));
  g.set_attr("scene_path", m.scene_path);
  g.set_attr("scene_kind", m.scene_kind);
  g.set_attr("dt", m.dt);
  g.set_attr("gravity", std::vector<double>(m.gravity.data(), m.gravity.data() + 3));
  g.set_attr("wall_omega", m.wall.omega);
  g.set_attr("wall_centre", std::vector<double>(m.wall.centre.data(), m.wall.centre.data() + 3));
  g.set_attr("drum_radius", m.drum_radius);
  g.set_attr("output_interval", m.output.interval);
  g.set_attr("precision", precision_name(m.output.precision));
  g.set_attr("decimals", std::int32_t{m.output.precision == Precision::Fixed ? m.output.decimals : -1});
  g.write("scene_text", m.scene_text);
  g.write("resolved_scene", m.resolved_toml);
  write_species(g, m);
}

// A stream's schedule as attributes of its group, in absolute times.
void write_schedule(h5::Group& g, const Model& m, double run_start, Stream s) {
  const OutputSpec::Schedule sc = m.output.schedule(s);
  g.set_attr("interval", static_cast<double>(sc.every) * m.output.interval);
  g.set_attr("start", run_start + sc.start);
  g.set_attr("end", run_start + m.output.end);
}

// Per-particle constants of particles [first, first + count), in id order (reorder.hpp).
void write_particle_constants(h5::Group& g, const Model& m, const State& s, int first, int count, bool with_mass) {
  std::vector<int> slot(static_cast<std::size_t>(s.id.size()));  // slot[id]
  for (std::size_t p = 0; p < s.id.size(); ++p) slot[static_cast<std::size_t>(s.id[p])] = static_cast<int>(p);
  std::vector<std::int32_t> species;
  std::vector<double> mass, radius;
  for (int q = first; q < first + count; ++q) {
    const int p = q < s.n_bulk && !slot.empty() ? slot[static_cast<std::size_t>(q)] : q;
    const int sp = s.species[p];
    species.push_back(sp);
    mass.push_back(m.species[sp].mass);
    radius.push_back(m.species[sp].radius);
  }
  g.write("species", species);
  if (!with_mass) return;
  g.write("mass", mass);
  g.write("radius", radius);
}

// The time-independent part of /particles, /observables and /contacts. `run_start`: the absolute
// time at which the run stage began (the streams' windows count from it).
void write_particles(h5::Group& root, const Model& m, const State& s, double run_start) {
  const int nf = s.n() - s.n_bulk;
  h5::Group particles = root.create_group("particles");
  h5::Group bulk = particles.create_group("bulk");
  write_particle_constants(bulk, m, s, 0, s.n_bulk, true);
  write_box(bulk, m.domain);
  write_schedule(bulk, m, run_start, Stream::Particles);
  if (m.output.schedule(Stream::Tracks).on) {
    h5::Group tracks = particles.create_group("tracks");
    write_particle_constants(tracks, m, s, 0, s.n_bulk, false);
    write_box(tracks, m.domain);
    write_schedule(tracks, m, run_start, Stream::Tracks);
  }
  h5::Group wall = particles.create_group("wall");
  write_particle_constants(wall, m, s, s.n_bulk, nf, true);
  wall.write("reference_position", flat(s.x_ref) ? flat(s.x_ref) + 3 * s.n_bulk : nullptr,
             {static_cast<hsize_t>(nf), 3});
  write_box(wall, m.domain);
  root.create_group("observables");
  h5::Group contacts = root.create_group("contacts");
  contacts.set_attr("description",
                    "Contacts of each contact frame as flat rows: frame f has rows offset[f] .. offset[f+1]-1. "
                    "i, j: particle ids (bulk 0..n_bulk-1, wall n_bulk..n-1, wall id - n_bulk indexes "
                    "/particles/wall); point: contact point; force: total contact force on i (on j: -force).");
  contacts.set_attr("written", std::int32_t{m.output.contacts ? 1 : 0});
  write_schedule(contacts, m, run_start, Stream::Contacts);
}

}  // namespace

// ---- the writer --------------------------------------------------------------------------------

struct TrajectoryWriter::Impl {
  explicit Impl(h5::File f) : file(std::move(f)) {}
  h5::File file;
  Layout layout;
  RealStorage real;
  TrajectoryChunks chunks;
  int n_bulk = 0, n_fixed = 0;
  bool tracks = false;
  bool broken = false;    // a write failed half-way; the writer refuses further frames
  bool finished = false;  // finish() ran
  int flushes = 0;
  std::vector<double> scratch;  // one frame of a bulk vector in id order

  void flush() {
    file.flush();
    if (++flushes % kCycleFlushes == 0) cycle();
  }
  // Close and reopen the file (after a flush: nothing is dirty, so nothing is written but what a
  // flush writes) to drop the metadata cache; the held frames stay.
  void cycle() {
    const std::string path = file.file_name();
    PendingFrames held = held_frames(/*move=*/true);
    layout = Layout{};  // closes every dataset before the file
    file.close();
    file = h5::File::open(path, h5::Access::Append);
    h5::Group root = file.root();
    layout = open_layout(root, real, static_cast<hsize_t>(n_bulk), chunks, false, tracks);
    restore(held);
  }
  // The held frames and counts, copied (for a checkpoint) or moved out of the columns.
  PendingFrames held_frames(bool move) {
    PendingFrames p;
    for (int k = 0; k < kStreamCount; ++k) {
      StreamFiles* st = layout.stream(static_cast<Stream>(k));
      if (!st) continue;
      PendingFrames::Part& part = p.streams[static_cast<std::size_t>(k)];
      part.frames_on_disk = st->frames_on_disk, part.data_on_disk = st->data_on_disk, part.held = st->held;
      for (Column* c : st->columns())
        part.columns.push_back(move ? PendingFrames::Column{c->name(), c->integer, std::move(c->real), std::move(c->ints)}
                                    : PendingFrames::Column{c->name(), c->integer, c->real, c->ints});
    }
    return p;
  }
  // Gives the open columns the held frames and counts of `p`.
  void restore(PendingFrames& p) {
    for (int k = 0; k < kStreamCount; ++k) {
      StreamFiles* st = layout.stream(static_cast<Stream>(k));
      if (!st) continue;
      PendingFrames::Part& part = p.streams[static_cast<std::size_t>(k)];
      st->frames_on_disk = part.frames_on_disk, st->data_on_disk = part.data_on_disk, st->held = part.held;
      for (Column* c : st->columns()) {
        const auto it = std::find_if(part.columns.begin(), part.columns.end(),
                                     [&](const PendingFrames::Column& pc) { return pc.name == c->name(); });
        if (it == part.columns.end() || it->integer != c->integer)
          throw std::runtime_error("trajectory '" + file.file_name() + "': the checkpoint holds no frames for '" +
                                   c->name() + "'");
        c->real = std::move(it->real), c->ints = std::move(it->ints);
      }
      const Column& first = st->data[0];
      const std::size_t values = first.integer ? first.ints.size() : first.real.size();
      st->held_data = st->rows() ? static_cast<std::int64_t>(values / std::max<hsize_t>(first.record, 1)) : st->held;
    }
  }
  // The bulk's values of a per-particle vector in id order (reorder.hpp).
  const double* by_id(const State& s, const std::vector<Vec3>& a) {
    scratch.resize(3 * static_cast<std::size_t>(n_bulk));
    for (int p = 0; p < n_bulk; ++p) {
      const std::size_t r = 3 * static_cast<std::size_t>(s.id.empty() ? p : s.id[p]);
      for (int k = 0; k < 3; ++k) scratch[r + static_cast<std::size_t>(k)] = a[p][k];
    }
    return scratch.data();
  }
  void hold_particles(StreamFiles& st, const State& s);
  void hold_contacts(StreamFiles& st, const State& s, const std::vector<ContactRecord>& contacts);
};

TrajectoryWriter::TrajectoryWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TrajectoryWriter::~TrajectoryWriter() = default;

std::unique_ptr<TrajectoryWriter> TrajectoryWriter::create(const std::string& path, const Model& model,
                                                           const State& state, const TrajectoryChunks& chunks) {
  const int n = state.n();
  if (state.n_bulk < 0 || state.n_bulk > n || static_cast<int>(state.species.size()) != n ||
      static_cast<int>(state.x_ref.size()) != n)
    throw std::invalid_argument("trajectory '" + path + "': inconsistent state sizes");
  for (int s : state.species)
    if (s < 0 || s >= model.n_species())
      throw std::invalid_argument("trajectory '" + path + "': particle species out of range");
  auto impl = std::make_unique<Impl>(h5::File::create(path, h5::Access::Append, kIstoreK));
  impl->real = real_storage(model.output);
  impl->chunks = chunks;
  impl->n_bulk = state.n_bulk;
  impl->n_fixed = n - state.n_bulk;
  impl->tracks = model.output.schedule(Stream::Tracks).on;
  {
    h5::Group root = impl->file.root();
    write_h5md(root);
    write_tumbler(root, model);
    write_particles(root, model, state, state.stage_start_time);
    impl->layout = open_layout(root, impl->real, static_cast<hsize_t>(state.n_bulk), chunks, true, impl->tracks);
  }
  impl->file.flush();
  return std::unique_ptr<TrajectoryWriter>(new TrajectoryWriter(std::move(impl)));
}

namespace {
// Cut a stream to `frames` frames and `data` data records.
void truncate(StreamFiles& st, std::int64_t frames, std::int64_t data) {
  for (Column& c : st.index) c.series.resize(static_cast<hsize_t>(frames) + (st.rows() && &c == &st.index[0] ? 1 : 0));
  for (Column& c : st.data) c.series.resize(static_cast<hsize_t>(data));
}

// Whether a file's last flush completed, for every stream: its index series hold the same number
// of frames, its data series the same number of records (as many as the frames, for the
// particle streams), every frame checks out and the data's last chunk can be read. (The library
// writes object headers before chunk-index nodes and the superblock last, so a kill inside the
// metadata part of a flush always breaks one of these.) Only such a file is cut in place:
// pruning chunks that lie beyond the recorded end of the file, or behind a half-written index
// node, fails or corrupts the library's free-space bookkeeping.
bool cleanly_flushed(StreamFiles& st) {
  const hsize_t n = st.index.back().series.size();
  for (Column& c : st.index)
    if (c.series.size() != n + (st.rows() && &c == &st.index[0] ? 1 : 0)) return false;
  const hsize_t d = st.data[0].series.size();
  for (Column& c : st.data)
    if (c.series.size() != d || (d > 0 && !c.series.stored(d - 1, 1))) return false;
  if (!st.rows() && d != n) return false;
  return complete_frames(st) == static_cast<std::int64_t>(n);
}

// Copies the first `frames` frames and `data` data records of every stream of an open file into
// a new file `to`: the time-independent groups as they are (H5Ocopy), the per-frame datasets
// record by record, in whole chunks.
void rebuild(const h5::Group& from, Layout& l, const PendingFrames& upto, const RealStorage& real, hsize_t n_bulk,
             const TrajectoryChunks& ch, bool tracks, const std::string& to) {
  try {
    h5::File f = h5::File::create(to, h5::Access::Append, kIstoreK);
    {
      h5::Group root = f.root();
      for (const char* g : {"h5md", "tumbler"}) from.copy_to(g, root);
      h5::Group particles = root.create_group("particles");
      from.group("particles").copy_to("wall", particles);
      for (const char* group : {"bulk", "tracks"}) {
        if (!from.exists(std::string("particles/") + group)) continue;
        h5::Group g = particles.create_group(group);
        const h5::Group old = from.group(std::string("particles/") + group);
        for (const char* attr : {"interval", "start", "end"}) g.set_attr(attr, old.attr<double>(attr));
        for (const char* d : {"species", "mass", "radius", "box"})
          if (old.exists(d)) old.copy_to(d, g);
      }
      root.create_group("observables");
      h5::Group c = root.create_group("contacts");
      const h5::Group old_c = from.group("contacts");
      c.set_attr("description", old_c.attr_string("description"));
      c.set_attr("written", old_c.attr<std::int32_t>("written"));
      for (const char* attr : {"interval", "start", "end"}) c.set_attr(attr, old_c.attr<double>(attr));
      Layout n = open_layout(root, real, n_bulk, ch, true, tracks);
      n.stream(Stream::Contacts)->index[0].series.resize(0);  // the offsets are copied whole
      for (int k = 0; k < kStreamCount; ++k) {
        StreamFiles* src = l.stream(static_cast<Stream>(k));
        if (!src) continue;
        StreamFiles* dst = n.stream(static_cast<Stream>(k));
        const PendingFrames::Part& p = upto.streams[static_cast<std::size_t>(k)];
        for (std::size_t c2 = 0; c2 < src->data.size(); ++c2)
          dst->data[c2].series.append_from(src->data[c2].series, 0, static_cast<hsize_t>(p.data_on_disk));
        for (std::size_t c2 = 0; c2 < src->index.size(); ++c2)
          dst->index[c2].series.append_from(src->index[c2].series, 0,
                                            static_cast<hsize_t>(p.frames_on_disk) + (src->rows() && c2 == 0 ? 1 : 0));
      }
    }
    f.flush();
    f.close();
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(to, ec);
    throw;
  }
}

// Checks a file against a checkpoint's record of it, without changing it; rebuilds it into
// `path + ".rebuild"` when it was not cleanly flushed. Returns whether it was.
bool inspect(const std::string& path, const Model& model, const PendingFrames& pending, const TrajectoryChunks& ch) {
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  check_version(root, path);
  const bool written = root.group("contacts").attr<std::int32_t>("written") != 0;
  if (written != model.output.contacts)
    throw std::runtime_error("trajectory '" + path + "': contacts " + (written ? "are" : "are not") +
                             " written in the file but the scene says otherwise");
  const h5::Group t = root.group("tumbler");
  if (t.attr_string("precision") != precision_name(model.output.precision) ||
      (model.output.precision == Precision::Fixed && t.attr<std::int32_t>("decimals") != model.output.decimals))
    throw std::runtime_error("trajectory '" + path + "': precision of the file differs from the scene's");
  const bool tracks = root.exists("particles/tracks");
  if (tracks != model.output.schedule(Stream::Tracks).on)
    throw std::runtime_error("trajectory '" + path + "': the file " + (tracks ? "has" : "has no") +
                             " track stream but the scene says otherwise");
  const auto n_bulk = static_cast<hsize_t>(root.dataset("particles/bulk/species").dims().at(0));
  const RealStorage real = real_storage(model.output);
  Layout l = open_layout(root, real, n_bulk, ch, false, tracks);
  bool clean = true;
  for (int k = 0; k < kStreamCount; ++k) {
    StreamFiles* st = l.stream(static_cast<Stream>(k));
    if (!st) continue;
    const PendingFrames::Part& p = pending.streams[static_cast<std::size_t>(k)];
    const std::int64_t complete = complete_frames(*st);
    std::int64_t data = std::numeric_limits<std::int64_t>::max();
    for (Column& c : st->data) data = std::min(data, static_cast<std::int64_t>(c.series.size()));
    if (p.frames_on_disk < 0 || p.frames_on_disk > complete || p.data_on_disk > data ||
        p.data_on_disk % static_cast<std::int64_t>(st->chunk) != 0)
      throw std::runtime_error("trajectory '" + path + "' has " + std::to_string(complete) + " complete " +
                               kStreamNames[k] + " frames; cannot resume at frame " + std::to_string(p.frames_on_disk) +
                               " (" + std::to_string(p.data_on_disk) + " records of its chunked data)");
    clean = clean && cleanly_flushed(*st);
  }
  if (!clean) rebuild(root, l, pending, real, n_bulk, ch, tracks, path + ".rebuild");
  return clean;
}
}  // namespace

std::unique_ptr<TrajectoryWriter> TrajectoryWriter::reopen(const std::string& path, const Model& model,
                                                           const PendingFrames& pending, const TrajectoryChunks& chunks) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("trajectory file '" + path + "' does not exist");
  if (!inspect(path, model, pending, chunks)) std::filesystem::rename(path + ".rebuild", path);
  auto impl = std::make_unique<Impl>(h5::File::open(path, h5::Access::Append));
  impl->real = real_storage(model.output);
  impl->chunks = chunks;
  impl->tracks = model.output.schedule(Stream::Tracks).on;
  h5::Group root = impl->file.root();
  impl->n_bulk = static_cast<int>(root.dataset("particles/bulk/species").dims().at(0));
  impl->n_fixed = static_cast<int>(root.dataset("particles/wall/species").dims().at(0));
  impl->layout = open_layout(root, impl->real, static_cast<hsize_t>(impl->n_bulk), chunks, false, impl->tracks);
  for (int k = 0; k < kStreamCount; ++k)
    if (StreamFiles* st = impl->layout.stream(static_cast<Stream>(k))) {
      const PendingFrames::Part& p = pending.streams[static_cast<std::size_t>(k)];
      truncate(*st, p.frames_on_disk, p.data_on_disk);  // after a rebuild: no-op
    }
  PendingFrames held = pending;
  impl->restore(held);
  impl->file.flush();
  return std::unique_ptr<TrajectoryWriter>(new TrajectoryWriter(std::move(impl)));
}

void TrajectoryWriter::Impl::hold_particles(StreamFiles& st, const State& s) {
  if (st.kind == Stream::Tracks) {
    st.data[0].hold(by_id(s, s.x));
  } else {
    st.data[0].hold(by_id(s, s.x));
    st.data[1].hold(by_id(s, s.v));
    st.data[2].hold(by_id(s, s.w));
    scratch.resize(4 * static_cast<std::size_t>(n_bulk));
    for (int p = 0; p < n_bulk; ++p) {  // [w, x, y, z]
      const Eigen::Quaterniond& q = s.q[p];
      const std::size_t r = 4 * static_cast<std::size_t>(s.id.empty() ? p : s.id[p]);
      scratch[r] = q.w(), scratch[r + 1] = q.x(), scratch[r + 2] = q.y(), scratch[r + 3] = q.z();
    }
    st.data[3].hold(scratch.data());
    st.index[0].hold(&s.wall_angle);
    st.index[1].hold(&s.wall_omega);
  }
  for (std::size_t c = st.kind == Stream::Tracks ? 0 : 2; c < st.index.size(); c += 2) {
    st.index[c].hold(s.step);
    st.index[c + 1].hold(&s.time);
  }
  ++st.held;
  ++st.held_data;
}

void TrajectoryWriter::Impl::hold_contacts(StreamFiles& st, const State& s, const std::vector<ContactRecord>& contacts) {
  for (const ContactRecord& c : contacts) {
    st.data[0].hold(std::int64_t{c.i});
    st.data[1].hold(std::int64_t{c.j});
    st.data[2].hold(c.point.data());
    st.data[3].hold(c.force.data());
  }
  st.held_data += static_cast<std::int64_t>(contacts.size());
  st.index[0].hold(st.data_on_disk + st.held_data);
  st.index[1].hold(s.step);
  st.index[2].hold(&s.time);
  ++st.held;
}

void TrajectoryWriter::write_frame(Stream kind, const State& state, const std::vector<ContactRecord>& contacts) {
  Impl& m = *impl_;
  const std::string& path = m.file.file_name();
  if (m.broken) throw std::runtime_error("trajectory '" + path + "': an earlier frame failed to write");
  if (m.finished) throw std::logic_error("trajectory '" + path + "': frame after the end of the run");
  StreamFiles* st = m.layout.stream(kind);
  if (!st) throw std::logic_error("trajectory '" + path + "' has no " + kStreamNames[static_cast<int>(kind)] + " stream");
  if (state.n_bulk != m.n_bulk || state.n() != m.n_bulk + m.n_fixed)
    throw std::invalid_argument("trajectory '" + path + "': particle counts differ from the file's");
  for (const ContactRecord& c : contacts)
    if (c.i < 0 || c.i >= m.n_bulk || c.j < 0 || c.j >= state.n())
      throw std::invalid_argument("trajectory '" + path + "': contact with particle ids out of range");
  m.broken = true;  // until the frame is held (and its chunks, if full, written)
  if (kind == Stream::Contacts) m.hold_contacts(*st, state, contacts);
  else m.hold_particles(*st, state);
  if (st->advance(false)) m.flush();
  m.broken = false;
}

void TrajectoryWriter::finish() {
  Impl& m = *impl_;
  if (m.finished) return;
  m.broken = true;
  bool wrote = false;
  for (int k = 0; k < kStreamCount; ++k)
    if (StreamFiles* st = m.layout.stream(static_cast<Stream>(k))) wrote = st->advance(true) || wrote;
  if (wrote) m.file.flush();
  m.finished = true;
  m.broken = false;
}

PendingFrames TrajectoryWriter::pending() const { return impl_->held_frames(/*move=*/false); }

std::int64_t TrajectoryWriter::frames(Stream s) const {
  const StreamFiles* st = impl_->layout.stream(s);
  return st ? st->frames_on_disk + st->held : 0;
}

std::int64_t TrajectoryWriter::frames_on_disk(Stream s) const {
  const StreamFiles* st = impl_->layout.stream(s);
  return st ? st->frames_on_disk : 0;
}

}  // namespace tumbler
