// The trajectory file: HDF5, H5MD 1.1 where it has a place, schema version 1.1
// (docs/trajectory-format.md has the table; keep the two in step).
//
// Layout: /h5md (H5MD metadata), /tumbler (scene, run parameters, species), /particles/bulk and
// /particles/wall (H5MD particle groups; bulk position/velocity/angular_velocity/orientation as H5MD
// time-dependent elements {step, time, value}), /observables/wall_angle and wall_omega (the
// wall's rigid rotation per frame), /contacts (custom: flat rows plus per-frame offsets).
//
// Surviving SIGKILL. A run may be killed at any instant; the file must then open (no SWMR, no
// "file open for write" flag: default, earliest format bounds) and yield its complete frames.
//  1. A frame is written in the order contacts rows, contact offset, particle values, wall
//     angle/omega, and all step/time datasets last, then H5Fflush(GLOBAL). A frame f is complete
//     when every per-frame dataset has more than f records and /contacts/offset more than f + 1;
//     there is no frame counter (an attribute would rewrite metadata in place).
//  2. The file is opened with metadata-cache evictions off (h5::Access::Append), so metadata
//     reaches the disk only inside H5Fflush (the superblock, with the file's end, last). There is
//     no chunk cache: every chunk is written, and entered in the chunk index, inside H5Dwrite, and
//     a flush writes the raw data it still holds (the sieve buffer) before any metadata. So
//     between two flushes the disk only gains raw data beyond the end it records, or unfiltered
//     chunks updated in place (old bytes unchanged), and a frame whose chunks are all indexed on
//     disk has all its values there. (The metadata cache only grows, so every kCycleFrames
//     frames the writer closes and reopens the file right after a flush.)
//  3. Nothing referenced on disk is freed and reused during a run: nothing is compressed, so every
//     chunk keeps its size and address while it fills, a frame at a time (about kValueChunkBytes
//     of per-particle values, 1024 frames of the 1-D series, kRowChunk contact rows). (HDF5 frees
//     a rewritten compressed chunk and may reallocate it over bytes the on-disk index still
//     points to.)
//  4. A kill during the metadata writes of a flush can leave the newest frame half indexed
//     (extents grown, chunk not in the index, or in the index but beyond the recorded end).
//     Readers check, from the last frame down, that a chunk lookup finds every chunk holding the
//     frame's records and that one element of each can be read, and count only frames that pass.
//  5. No metadata write is torn. The kernel copies a write page by page and a kill stops it
//     between two pages, so a B-tree node written across pages could be left with a new header
//     and old entries, which breaks lookups of frames finished long before. Every allocation is
//     aligned to a 4096-byte page (h5::Access::Append) and every chunk-index node fits in one
//     (kIstoreK); object headers and the superblock are smaller. The kill-point test in
//     tests/simulator/test_trajectory.cpp replays a frame's writes, stopping after each and at
//     each page boundary inside each.
//  6. What is left: the chunk index of this format is a v1 B-tree, and appending to it splits
//     nodes now and then; a split moves existing entries (a leaf split the last one, as the
//     transfer list sets the right split ratio to 1; a root split the whole root, at 2 * kIstoreK
//     + 1 and (2 * kIstoreK)^2 + 1 chunks) and the flush writes nodes in address order, the old
//     node before the new one. A kill inside such a flush loses the last finished frame (leaf
//     split) or, for a root split, every frame before it (readers check frame 0 as well and then
//     report none). Big chunks make splits rare (the first root split after about 2700 frames at
//     2000 particles and 4000 contacts a frame). Only SWMR (latest format, with the
//     open-for-write flag readers must open around) removes this; see docs/trajectory-format.md.
// reopen() cuts every per-frame dataset to the checkpoint's frame count (contact rows to
// offset[frames]) and flushes before anything new is written, so freed space is unreferenced.
// It does so in place only when the last flush completed; a half-flushed file is rebuilt from its
// complete frames first (see cleanly_flushed()).
#include "trajectory.hpp"

#include "h5.hpp"

#include <algorithm>
#include <filesystem>
#include <optional>
#include <stdexcept>

namespace tumbler {

namespace {

#ifdef TUMBLER_VERSION
constexpr const char* kSoftwareVersion = TUMBLER_VERSION;
#else
constexpr const char* kSoftwareVersion = "0.1.0";
#endif

constexpr hsize_t kFrameChunk = 1024;  // frames per chunk of the 1-D per-frame series
constexpr hsize_t kRowChunk = 131072;  // contact rows per chunk
constexpr hsize_t kValueChunkBytes = 2u << 20;  // about this many bytes per chunk of a per-particle value
// The writer's metadata cache never evicts (point 2 at the top), so it grows by a few KB a frame;
// every kCycleFrames frames, right after a flush (when all of it is clean), the file is closed
// and reopened, which drops it.
constexpr std::int64_t kCycleFrames = 1000;
// Chunk-index B-tree nodes hold 2 * kIstoreK entries (default 32). A node of a rank-r dataset
// takes 24 + (2K + 1)(8 + 8(r + 1)) + 2K * 8 bytes: with K = 42 at most 4096 for r <= 3, so each
// node, aligned to a page, is written within one page, which a kill cannot tear (point 5 at the top).
constexpr unsigned kIstoreK = 42;
constexpr std::size_t btree_node_bytes(unsigned k, unsigned rank) { return 24 + (2 * k + 1) * (8 + 8 * (rank + 1)) + 2 * k * 8; }
static_assert(btree_node_bytes(kIstoreK, 3) <= 4096 && btree_node_bytes(kIstoreK + 1, 3) > 4096);

using h5::TypeOf;
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 arrays are written as [n, 3] doubles");

const double* flat(const std::vector<Vec3>& v) { return v.empty() ? nullptr : v[0].data(); }

// An H5MD time-dependent element.
struct TimeSeries {
  h5::Series step, time, value;
};

struct ContactSeries {
  h5::Series step, time, offset, i, j, point, force;
};

// Every extendable dataset of the file.
struct Layout {
  TimeSeries position, velocity, angular_velocity, orientation, wall_angle, wall_omega;
  ContactSeries contacts;

  std::vector<TimeSeries*> elements() {
    return {&position, &velocity, &angular_velocity, &orientation, &wall_angle, &wall_omega};
  }
  std::vector<h5::Series*> per_frame() {
    std::vector<h5::Series*> v;
    for (TimeSeries* e : elements())
      for (h5::Series* s : {&e->step, &e->time, &e->value}) v.push_back(s);
    v.push_back(&contacts.step);
    v.push_back(&contacts.time);
    return v;
  }
  std::vector<h5::Series*> rows() { return {&contacts.i, &contacts.j, &contacts.point, &contacts.force}; }
};

// Frames per chunk of a value with records of shape `record`: about kValueChunkBytes a chunk, and
// at least 4 frames (big drums), so that a run's chunk index stays small (its splits are what a
// kill can cost, point 6).
hsize_t value_chunk_frames(hid_t type, const std::vector<hsize_t>& record) {
  hsize_t bytes = H5Tget_size(type);
  for (hsize_t r : record) bytes *= r;
  return std::clamp<hsize_t>(kValueChunkBytes / std::max<hsize_t>(bytes, 1), 4, kFrameChunk);
}

TimeSeries create_element(h5::Group& parent, const std::string& name, hid_t value_type,
                          const std::vector<hsize_t>& record) {
  h5::Group g = parent.create_group(name);
  return {g.create_series("step", {TypeOf<std::int64_t>::file(), {}, kFrameChunk, false}),
          g.create_series("time", {TypeOf<double>::file(), {}, kFrameChunk, false}),
          // Uncompressed: shuffle + deflate saves 3.5 % on DEM data (random mantissas) and makes a
          // frame of 2000 particles + 4000 contacts 10x slower to write (4.4 vs 0.43 ms).
          g.create_series("value", {value_type, record, value_chunk_frames(value_type, record), false})};
}

TimeSeries open_element(const h5::Group& root, const std::string& path, h5::ChunkCache cache) {
  h5::Group g = root.group(path);
  return {g.series("step", cache), g.series("time", cache), g.series("value", cache)};
}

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
  g.write("scene_text", m.scene_text);
  g.write("resolved_scene", m.resolved_toml);
  write_species(g, m);
}

// Per-particle constants of particles [first, first + count), in id order (reorder.hpp).
void write_particle_constants(h5::Group& g, const Model& m, const State& s, int first, int count) {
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
  g.write("mass", mass);
  g.write("radius", radius);
}

// The time-independent part of /particles, /observables and /contacts.
void write_particles(h5::Group& root, const Model& m, const State& s) {
  const int nf = s.n() - s.n_bulk;
  h5::Group particles = root.create_group("particles");
  h5::Group bulk = particles.create_group("bulk");
  write_particle_constants(bulk, m, s, 0, s.n_bulk);
  write_box(bulk, m.domain);
  h5::Group wall = particles.create_group("wall");
  write_particle_constants(wall, m, s, s.n_bulk, nf);
  wall.write("reference_position", flat(s.x_ref) ? flat(s.x_ref) + 3 * s.n_bulk : nullptr,
             {static_cast<hsize_t>(nf), 3});
  write_box(wall, m.domain);
  root.create_group("observables");
  h5::Group contacts = root.create_group("contacts");
  contacts.set_attr("description",
                    "Contacts of each frame as flat rows: frame f has rows offset[f] .. offset[f+1]-1. "
                    "i, j: particle ids (bulk 0..n_bulk-1, wall n_bulk..n-1, wall id - n_bulk indexes "
                    "/particles/wall); point: contact point; force: total contact force on i (on j: -force).");
  contacts.set_attr("written", std::int32_t{m.output.contacts ? 1 : 0});
}

// The per-frame datasets, in the groups write_particles made. `real`: file type of the
// per-particle values and contact vectors.
Layout create_series(h5::Group& root, hid_t real, hsize_t n_bulk) {
  h5::Group bulk = root.group("particles/bulk"), obs = root.group("observables"), c = root.group("contacts");
  return Layout{create_element(bulk, "position", real, {n_bulk, 3}),
                create_element(bulk, "velocity", real, {n_bulk, 3}),
                create_element(bulk, "angular_velocity", real, {n_bulk, 3}),
                create_element(bulk, "orientation", real, {n_bulk, 4}),
                create_element(obs, "wall_angle", TypeOf<double>::file(), {}),
                create_element(obs, "wall_omega", TypeOf<double>::file(), {}),
                ContactSeries{c.create_series("step", {TypeOf<std::int64_t>::file(), {}, kFrameChunk, false}),
                              c.create_series("time", {TypeOf<double>::file(), {}, kFrameChunk, false}),
                              c.create_series("offset", {TypeOf<std::int64_t>::file(), {}, kFrameChunk, false}),
                              c.create_series("i", {TypeOf<std::int32_t>::file(), {}, kRowChunk, false}),
                              c.create_series("j", {TypeOf<std::int32_t>::file(), {}, kRowChunk, false}),
                              c.create_series("point", {real, {3}, kRowChunk, false}),
                              c.create_series("force", {real, {3}, kRowChunk, false})}};
}

Layout open_layout(const h5::Group& root, h5::ChunkCache cache) {
  h5::Group c = root.group("contacts");
  return Layout{open_element(root, "particles/bulk/position", cache),
                open_element(root, "particles/bulk/velocity", cache),
                open_element(root, "particles/bulk/angular_velocity", cache),
                open_element(root, "particles/bulk/orientation", cache),
                open_element(root, "observables/wall_angle", cache),
                open_element(root, "observables/wall_omega", cache),
                ContactSeries{c.series("step", cache), c.series("time", cache), c.series("offset", cache),
                              c.series("i", cache), c.series("j", cache), c.series("point", cache),
                              c.series("force", cache)}};
}

// Whether frame f of a file is fully on disk (see point 4 at the top).
bool frame_stored(Layout& l, hsize_t f) {
  try {
    for (h5::Series* s : l.per_frame())
      if (!s->stored(f, 1)) return false;
    if (!l.contacts.offset.stored(f, 2)) return false;
    std::int64_t o[2];
    l.contacts.offset.read_rows(f, 2, o);
    if (o[0] < 0 || o[1] < o[0]) return false;
    const auto first = static_cast<hsize_t>(o[0]), count = static_cast<hsize_t>(o[1] - o[0]);
    for (h5::Series* s : l.rows())
      if (!s->stored(first, count)) return false;
    return true;
  } catch (const h5::Error&) {
    return false;
  }
}

std::int64_t complete_frames(Layout& l) {
  hsize_t n = l.contacts.offset.size() > 0 ? l.contacts.offset.size() - 1 : 0;
  for (h5::Series* s : l.per_frame()) n = std::min(n, s->size());
  while (n > 0 && !frame_stored(l, n - 1)) --n;
  // A half-written root split of a chunk index leaves the newest frames readable and the oldest
  // not (point 6 at the top): then nothing counts.
  if (n > 0 && !frame_stored(l, 0)) n = 0;
  return static_cast<std::int64_t>(n);
}

void check_version(const h5::Group& root, const std::string& path) {
  if (!root.exists("tumbler")) throw std::runtime_error("'" + path + "' is not a tumbler trajectory (no /tumbler group)");
  std::vector<std::int32_t> v = root.group("tumbler").attr_vector<std::int32_t>("format_version");
  if (v.size() != 2 || v[0] != kTrajectoryVersionMajor)
    throw std::runtime_error("trajectory '" + path + "' has format version " +
                             (v.size() == 2 ? std::to_string(v[0]) + "." + std::to_string(v[1]) : "?") +
                             "; this build reads " + std::to_string(kTrajectoryVersionMajor) + ".x");
}

// An open trajectory for reading.
struct Reader {
  h5::File file;
  h5::Group root;
  Layout layout;
  std::int64_t frames;
};

Reader open_reader(const std::string& path) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("trajectory file '" + path + "' does not exist");
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  check_version(root, path);
  Layout l = open_layout(root, h5::ChunkCache::Read);
  const std::int64_t frames = complete_frames(l);
  return Reader{std::move(file), std::move(root), std::move(l), frames};
}

void check_frame(const Reader& r, const std::string& path, std::int64_t frame) {
  if (frame < 0 || frame >= r.frames)
    throw std::out_of_range("trajectory '" + path + "': frame " + std::to_string(frame) + " requested, " +
                            std::to_string(r.frames) + " complete frames");
}

}  // namespace

struct TrajectoryWriter::Impl {
  h5::File file;
  std::optional<Layout> layout;
  int n_bulk = 0, n_fixed = 0;
  bool with_contacts = true;
  std::int64_t frames = 0;
  std::int64_t rows = 0;   // contact rows written
  bool broken = false;     // a write failed half-way; the writer refuses further frames
  std::vector<double> quat;  // scratch: one frame of orientations as [w, x, y, z]
  std::vector<Vec3> vec;     // scratch: one frame of a bulk vector in id order

  // Close and reopen the file (after a flush: nothing is dirty, so nothing is written but what a
  // flush writes) to drop the metadata cache.
  void cycle() {
    const std::string path = file.file_name();
    layout.reset();
    file.close();
    file = h5::File::open(path, h5::Access::Append);
    layout.emplace(open_layout(file.root(), h5::ChunkCache::WriteThrough));
  }
};

TrajectoryWriter::TrajectoryWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
TrajectoryWriter::~TrajectoryWriter() = default;

std::unique_ptr<TrajectoryWriter> TrajectoryWriter::create(const std::string& path, const Model& model,
                                                           const State& state) {
  const int n = state.n();
  if (state.n_bulk < 0 || state.n_bulk > n || static_cast<int>(state.species.size()) != n ||
      static_cast<int>(state.x_ref.size()) != n)
    throw std::invalid_argument("trajectory '" + path + "': inconsistent state sizes");
  for (int s : state.species)
    if (s < 0 || s >= model.n_species())
      throw std::invalid_argument("trajectory '" + path + "': particle species out of range");
  h5::File file = h5::File::create(path, h5::Access::Append, kIstoreK);
  Layout layout = [&] {
    h5::Group root = file.root();
    write_h5md(root);
    write_tumbler(root, model);
    write_particles(root, model, state);
    const hid_t real = model.output.single_precision ? TypeOf<float>::file() : TypeOf<double>::file();
    Layout l = create_series(root, real, static_cast<hsize_t>(state.n_bulk));
    l.contacts.offset.append(std::int64_t{0});
    return l;
  }();
  file.flush();
  auto impl = std::make_unique<Impl>(Impl{std::move(file), std::move(layout), state.n_bulk, n - state.n_bulk,
                                          model.output.contacts, 0, 0, false, {}, {}});
  return std::unique_ptr<TrajectoryWriter>(new TrajectoryWriter(std::move(impl)));
}

namespace {
void truncate(Layout& l, hsize_t frames, hsize_t rows) {
  // Frame completeness needs every per-frame dataset, so the order here does not matter for
  // readers; steps/times first anyway, mirroring write_frame.
  for (h5::Series* s : l.per_frame()) s->resize(std::min(s->size(), frames));
  l.contacts.offset.resize(frames + 1);
  for (h5::Series* s : l.rows()) s->resize(rows);
}

// Whether a file's last flush completed: every per-frame dataset has the same length, the contact
// rows end where the last offset says, and every frame checks out. (The library writes object
// headers before chunk-index nodes and the superblock last, so a kill inside the metadata part
// of a flush always breaks one of these.) Only such a file is cut in place: pruning chunks that
// lie beyond the recorded end of the file, or behind a half-written index node, fails or
// corrupts the library's free-space bookkeeping.
bool cleanly_flushed(Layout& l, std::int64_t complete) {
  const hsize_t n = l.position.step.size();
  for (h5::Series* s : l.per_frame())
    if (s->size() != n) return false;
  if (l.contacts.offset.size() != n + 1 || static_cast<hsize_t>(complete) != n) return false;
  std::int64_t last = 0;
  l.contacts.offset.read_rows(n, 1, &last);
  for (h5::Series* s : l.rows())
    if (s->size() != static_cast<hsize_t>(last)) return false;
  return true;
}

// Copies the first `frames` frames (`rows` contact rows) of an open file into a new file `to`:
// the time-independent groups as they are (H5Ocopy), the per-frame datasets record by record.
void rebuild(const h5::Group& from, Layout& l, hsize_t frames, hsize_t rows, const std::string& to) {
  try {
    h5::File f = h5::File::create(to, h5::Access::Append, kIstoreK);
    {
      h5::Group root = f.root();
      for (const char* g : {"h5md", "tumbler"}) from.copy_to(g, root);
      h5::Group particles = root.create_group("particles");
      from.group("particles").copy_to("wall", particles);
      h5::Group bulk = particles.create_group("bulk");
      const h5::Group old_bulk = from.group("particles/bulk");
      for (const char* d : {"species", "mass", "radius", "box"}) old_bulk.copy_to(d, bulk);
      root.create_group("observables");
      h5::Group c = root.create_group("contacts");
      const h5::Group old_c = from.group("contacts");
      c.set_attr("description", old_c.attr_string("description"));
      c.set_attr("written", old_c.attr<std::int32_t>("written"));
      const hid_t real = l.position.value.element_size() == 4 ? TypeOf<float>::file() : TypeOf<double>::file();
      Layout n = create_series(root, real, l.position.value.dims().at(1));
      for (std::size_t k = 0; k < 4; ++k) n.rows()[k]->append_from(*l.rows()[k], 0, rows);
      n.contacts.offset.append_from(l.contacts.offset, 0, frames + 1);
      std::vector<h5::Series*> to_series = n.per_frame(), from_series = l.per_frame();
      for (std::size_t k = 0; k < to_series.size(); ++k) to_series[k]->append_from(*from_series[k], 0, frames);
    }
    f.flush();
    f.close();
  } catch (...) {
    std::error_code ec;
    std::filesystem::remove(to, ec);
    throw;
  }
}

// What reopen needs to know of a file, found without changing it; rebuilds it into
// `path + ".rebuild"` when it was not cleanly flushed.
struct Inspection {
  bool clean = true;
  std::int64_t rows = 0;
  int n_bulk = 0, n_fixed = 0;
};

Inspection inspect(const std::string& path, const Model& model, std::int64_t frames) {
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  check_version(root, path);
  const bool written = root.group("contacts").attr<std::int32_t>("written") != 0;
  if (written != model.output.contacts)
    throw std::runtime_error("trajectory '" + path + "': contacts " + (written ? "are" : "are not") +
                             " written in the file but the model says otherwise");
  Layout l = open_layout(root, h5::ChunkCache::Read);
  if (l.position.value.element_size() != (model.output.single_precision ? 4u : 8u))
    throw std::runtime_error("trajectory '" + path + "': precision of the file differs from the model's");
  const std::int64_t complete = complete_frames(l);
  if (frames < 0 || frames > complete)
    throw std::runtime_error("trajectory '" + path + "' has " + std::to_string(complete) +
                             " complete frames; cannot resume at frame " + std::to_string(frames));
  Inspection in;
  in.clean = cleanly_flushed(l, complete);
  l.contacts.offset.read_rows(static_cast<hsize_t>(frames), 1, &in.rows);
  in.n_bulk = static_cast<int>(root.dataset("particles/bulk/species").dims().at(0));
  in.n_fixed = static_cast<int>(root.dataset("particles/wall/species").dims().at(0));
  if (!in.clean)
    rebuild(root, l, static_cast<hsize_t>(frames), static_cast<hsize_t>(in.rows), path + ".rebuild");
  return in;
}
}  // namespace

std::unique_ptr<TrajectoryWriter> TrajectoryWriter::reopen(const std::string& path, const Model& model,
                                                           std::int64_t frames) {
  if (!std::filesystem::exists(path)) throw std::runtime_error("trajectory file '" + path + "' does not exist");
  const Inspection in = inspect(path, model, frames);
  if (!in.clean) std::filesystem::rename(path + ".rebuild", path);
  h5::File file = h5::File::open(path, h5::Access::Append);
  Layout layout = open_layout(file.root(), h5::ChunkCache::WriteThrough);
  truncate(layout, static_cast<hsize_t>(frames), static_cast<hsize_t>(in.rows));  // after a rebuild: no-op
  file.flush();
  auto impl = std::make_unique<Impl>(Impl{std::move(file), std::move(layout), in.n_bulk, in.n_fixed,
                                          model.output.contacts, frames, in.rows, false, {}, {}});
  return std::unique_ptr<TrajectoryWriter>(new TrajectoryWriter(std::move(impl)));
}

namespace {
void append_contacts(ContactSeries& c, const std::vector<ContactRecord>& contacts) {
  const auto rows = static_cast<hsize_t>(contacts.size());
  std::vector<std::int32_t> i(rows), j(rows);
  std::vector<double> point(3 * rows), force(3 * rows);
  for (hsize_t r = 0; r < rows; ++r) {
    i[r] = contacts[r].i;
    j[r] = contacts[r].j;
    for (int k = 0; k < 3; ++k) {
      point[3 * r + k] = contacts[r].point[k];
      force[3 * r + k] = contacts[r].force[k];
    }
  }
  c.i.append(i.data(), rows);
  c.j.append(j.data(), rows);
  c.point.append(point.data(), rows);
  c.force.append(force.data(), rows);
}
}  // namespace

void TrajectoryWriter::write_frame(const Model& model, const State& state,
                                   const std::vector<ContactRecord>& contacts) {
  (void)model;
  Impl& m = *impl_;
  const std::string& path = m.file.file_name();
  if (m.broken) throw std::runtime_error("trajectory '" + path + "': an earlier frame failed to write");
  if (state.n_bulk != m.n_bulk || state.n() != m.n_bulk + m.n_fixed)
    throw std::invalid_argument("trajectory '" + path + "': particle counts differ from the file's");
  if (m.with_contacts)
    for (const ContactRecord& c : contacts)
      if (c.i < 0 || c.i >= m.n_bulk || c.j < 0 || c.j >= state.n())
        throw std::invalid_argument("trajectory '" + path + "': contact with particle ids out of range");
  m.broken = true;  // until the frame is complete
  Layout& l = *m.layout;
  if (m.with_contacts) {
    append_contacts(l.contacts, contacts);
    m.rows += static_cast<std::int64_t>(contacts.size());
  }
  l.contacts.offset.append(m.rows);
  // The bulk in id order (reorder.hpp); the wall is never renumbered.
  const bool renumbered = !state.id.empty();
  auto by_id = [&](const std::vector<Vec3>& a) {
    if (!renumbered) return flat(a);
    m.vec.resize(static_cast<std::size_t>(m.n_bulk));
    for (int p = 0; p < m.n_bulk; ++p) m.vec[static_cast<std::size_t>(state.id[p])] = a[p];
    return flat(m.vec);
  };
  l.position.value.append(by_id(state.x), 1);
  l.velocity.value.append(by_id(state.v), 1);
  l.angular_velocity.value.append(by_id(state.w), 1);
  m.quat.resize(4 * static_cast<std::size_t>(m.n_bulk));
  for (int p = 0; p < m.n_bulk; ++p) {  // [w, x, y, z]
    const Eigen::Quaterniond& q = state.q[p];
    const std::size_t r = 4 * static_cast<std::size_t>(renumbered ? state.id[p] : p);
    m.quat[r] = q.w(), m.quat[r + 1] = q.x(), m.quat[r + 2] = q.y(), m.quat[r + 3] = q.z();
  }
  l.orientation.value.append(m.quat.data(), 1);
  l.wall_angle.value.append(state.wall_angle);
  l.wall_omega.value.append(state.wall_omega);
  for (TimeSeries* e : l.elements()) {
    e->step.append(state.step);
    e->time.append(state.time);
  }
  l.contacts.step.append(state.step);
  l.contacts.time.append(state.time);
  m.file.flush();
  ++m.frames;
  if (m.frames % kCycleFrames == 0) m.cycle();
  m.broken = false;
}

void TrajectoryWriter::flush() { impl_->file.flush(); }

std::int64_t TrajectoryWriter::frames() const { return impl_->frames; }

TrajectoryInfo read_trajectory_info(const std::string& path) {
  Reader r = open_reader(path);
  TrajectoryInfo info;
  std::vector<std::int32_t> v = r.root.group("tumbler").attr_vector<std::int32_t>("format_version");
  info.version_major = v.at(0);
  info.version_minor = v.at(1);
  info.frames = r.frames;
  info.n_bulk = static_cast<int>(r.root.dataset("particles/bulk/species").dims().at(0));
  info.n_fixed = static_cast<int>(r.root.dataset("particles/wall/species").dims().at(0));
  info.scene_text = r.root.group("tumbler").read_string("scene_text");
  return info;
}

std::vector<Vec3> read_frame_positions(const std::string& path, std::int64_t frame) {
  Reader r = open_reader(path);
  check_frame(r, path, frame);
  const std::vector<hsize_t> d = r.layout.position.value.dims();
  std::vector<Vec3> x(d.at(1));
  if (!x.empty()) r.layout.position.value.read_rows(static_cast<hsize_t>(frame), 1, x[0].data());
  return x;
}

std::vector<ContactRecord> read_frame_contacts(const std::string& path, std::int64_t frame) {
  Reader r = open_reader(path);
  check_frame(r, path, frame);
  ContactSeries& c = r.layout.contacts;
  std::int64_t o[2];
  c.offset.read_rows(static_cast<hsize_t>(frame), 2, o);
  const auto first = static_cast<hsize_t>(o[0]), rows = static_cast<hsize_t>(o[1] - o[0]);
  std::vector<std::int32_t> i(rows), j(rows);
  std::vector<double> point(3 * rows), force(3 * rows);
  c.i.read_rows(first, rows, i.data());
  c.j.read_rows(first, rows, j.data());
  c.point.read_rows(first, rows, point.data());
  c.force.read_rows(first, rows, force.data());
  std::vector<ContactRecord> out(rows);
  for (hsize_t k = 0; k < rows; ++k) {
    out[k].i = i[k];
    out[k].j = j[k];
    out[k].point = Vec3(point[3 * k], point[3 * k + 1], point[3 * k + 2]);
    out[k].force = Vec3(force[3 * k], force[3 * k + 1], force[3 * k + 2]);
  }
  return out;
}

}  // namespace tumbler
