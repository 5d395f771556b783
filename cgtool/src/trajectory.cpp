// Streaming trajectory reader (trajectory.hpp).
#include "trajectory.hpp"

#include "errors.hpp"

#include <algorithm>

namespace tumbler::cg {

namespace {
constexpr int kKnownMajor = 1;

const char* kPerFrame[] = {
    "/particles/bulk/position/step",         "/particles/bulk/position/time",
    "/particles/bulk/position/value",        "/particles/bulk/velocity/step",
    "/particles/bulk/velocity/time",         "/particles/bulk/velocity/value",
    "/particles/bulk/angular_velocity/step", "/particles/bulk/angular_velocity/time",
    "/particles/bulk/angular_velocity/value", "/observables/wall_angle/step",
    "/observables/wall_angle/time",          "/observables/wall_angle/value",
    "/observables/wall_omega/step",          "/observables/wall_omega/time",
    "/observables/wall_omega/value",         "/contacts/step",
    "/contacts/time"};
const char* kRows[] = {"/contacts/i", "/contacts/j", "/contacts/point", "/contacts/force"};
}  // namespace

struct TrajectoryReader::Series {
  std::vector<h5io::Reader::Series> per_frame;  // kPerFrame order
  h5io::Reader::Series offset;
  std::vector<h5io::Reader::Series> rows;  // kRows order
  const h5io::Reader::Series& time() const { return per_frame[1]; }
  const h5io::Reader::Series& position() const { return per_frame[2]; }
  const h5io::Reader::Series& velocity() const { return per_frame[5]; }
};

TrajectoryReader::TrajectoryReader(const std::string& path) {
  file_ = std::make_unique<h5io::Reader>(path);
  meta_.path = path;
  read_meta();
  meta_.frames = complete_frames();
  if (meta_.frames == 0)
    throw InputError("trajectory '" + path + "' has no complete frame (empty or truncated file)");
}

TrajectoryReader::~TrajectoryReader() = default;

void TrajectoryReader::read_meta() {
  const h5io::Reader& f = *file_;
  const std::string& p = meta_.path;
  if (!f.exists("/tumbler") || !f.has_attr("/tumbler", "format_version"))
    throw InputError("'" + p + "' is not a tumbler trajectory (no /tumbler@format_version)");
  auto v = f.attr_i64("/tumbler", "format_version");
  if (v.size() != 2 || v[0] != kKnownMajor)
    throw InputError("trajectory '" + p + "' has format version " +
                     (v.size() == 2 ? std::to_string(v[0]) + "." + std::to_string(v[1]) : std::string("?")) +
                     "; tumbler-cg reads " + std::to_string(kKnownMajor) + ".x (any minor version)");
  meta_.version_major = static_cast<int>(v[0]);
  meta_.version_minor = static_cast<int>(v[1]);
  for (const char* need : {"/tumbler/species/name", "/tumbler/species/density", "/tumbler/species/fixed",
                           "/tumbler/species/mass", "/particles/bulk/species", "/particles/bulk/mass",
                           "/particles/bulk/box/edges", "/particles/bulk/box/lo", "/contacts/offset"})
    if (!f.exists(need)) throw InputError("trajectory '" + p + "' lacks '" + need + "' (see docs/trajectory-format.md)");
  for (const char* need : kPerFrame)
    if (!f.exists(need)) throw InputError("trajectory '" + p + "' lacks '" + need + "' (see docs/trajectory-format.md)");
  meta_.scene_kind = f.attr_string("/tumbler", "scene_kind");
  auto scalar = [&](const char* name) {
    auto x = f.attr_f64("/tumbler", name);
    if (x.size() != 1) throw InputError("trajectory '" + p + "': /tumbler@" + name + " is not a scalar");
    return x[0];
  };
  auto vec3 = [&](const std::string& obj, const char* name, const std::vector<double>& x) {
    if (x.size() != 3) throw InputError("trajectory '" + p + "': " + obj + name + " does not have 3 elements");
    return Vec3{x[0], x[1], x[2]};
  };
  meta_.dt = scalar("dt");
  meta_.wall_omega = scalar("wall_omega");
  meta_.drum_radius = scalar("drum_radius");
  meta_.output_interval = scalar("output_interval");
  meta_.gravity = vec3("/tumbler", "@gravity", f.attr_f64("/tumbler", "gravity"));
  meta_.wall_centre = vec3("/tumbler", "@wall_centre", f.attr_f64("/tumbler", "wall_centre"));
  meta_.species_name = f.read_strings("/tumbler/species/name");
  meta_.species_density = f.read_f64("/tumbler/species/density");
  meta_.species_mass = f.read_f64("/tumbler/species/mass");
  for (auto x : f.read_i64("/tumbler/species/fixed")) meta_.species_fixed.push_back(static_cast<int>(x));
  const std::size_t ns = meta_.species_name.size();
  if (meta_.species_density.size() != ns || meta_.species_fixed.size() != ns || meta_.species_mass.size() != ns)
    throw InputError("trajectory '" + p + "': /tumbler/species datasets differ in length");
  for (double d : meta_.species_density)
    if (!(d > 0)) throw InputError("trajectory '" + p + "': /tumbler/species/density must be > 0");
  for (auto x : f.read_i64("/particles/bulk/species")) {
    if (x < 0 || static_cast<std::size_t>(x) >= ns || meta_.species_fixed[x])
      throw InputError("trajectory '" + p + "': /particles/bulk/species holds " + std::to_string(x) +
                       ", not a bulk species index in [0, " + std::to_string(ns) + ")");
    meta_.bulk_species.push_back(static_cast<int>(x));
  }
  meta_.bulk_mass = f.read_f64("/particles/bulk/mass");
  meta_.n_bulk = static_cast<int>(meta_.bulk_species.size());
  if (meta_.bulk_mass.size() != meta_.bulk_species.size())
    throw InputError("trajectory '" + p + "': /particles/bulk/mass and /species differ in length");
  meta_.n_fixed = f.exists("/particles/wall/species") ? static_cast<int>(f.dims("/particles/wall/species").at(0)) : 0;
  meta_.box_edges = vec3("/particles/bulk/box/", "edges", f.read_f64("/particles/bulk/box/edges"));
  meta_.box_lo = vec3("/particles/bulk/box/", "lo", f.read_f64("/particles/bulk/box/lo"));
  auto boundary = f.attr_strings("/particles/bulk/box", "boundary");
  if (boundary.size() != 3) throw InputError("trajectory '" + p + "': /particles/bulk/box@boundary needs 3 entries");
  for (int a = 0; a < 3; ++a) meta_.periodic[a] = boundary[a] == "periodic";
  auto written = f.attr_i64("/contacts", "written");
  meta_.contacts_written = written.size() == 1 && written[0] != 0;

  s_ = std::make_unique<Series>();
  for (const char* name : kPerFrame) s_->per_frame.push_back(f.series(name));
  s_->offset = f.series("/contacts/offset");
  for (const char* name : kRows) s_->rows.push_back(f.series(name));
  const auto nb = static_cast<hsize_t>(meta_.n_bulk);
  for (int k : {2, 5})
    if (s_->per_frame[k].record_elements() != nb * 3)
      throw InputError("trajectory '" + p + "': '" + s_->per_frame[k].name() + "' records are not [n_bulk = " +
                       std::to_string(nb) + ", 3]");
  for (int k : {2, 3})
    if (s_->rows[k].record_elements() != 3)
      throw InputError("trajectory '" + p + "': '" + s_->rows[k].name() + "' rows are not 3-vectors");
}

// Rule 2 for frame f: the chunks holding it, its two offsets and its contact rows are found by a
// chunk lookup and readable.
bool TrajectoryReader::frame_readable(std::int64_t f) const {
  const auto uf = static_cast<hsize_t>(f);
  for (const auto& s : s_->per_frame)
    if (!s.chunks_readable(uf, 1)) return false;
  if (!s_->offset.chunks_readable(uf, 2)) return false;
  std::int64_t o[2];
  try {
    s_->offset.read(uf, 2, 1, o);
  } catch (const InputError&) {
    return false;
  }
  if (o[0] < 0 || o[1] < o[0]) return false;
  for (const auto& s : s_->rows)
    if (!s.chunks_readable(static_cast<hsize_t>(o[0]), static_cast<hsize_t>(o[1] - o[0]))) return false;
  return true;
}

std::int64_t TrajectoryReader::complete_frames() const {
  // Rule 1: F = min(per-frame extents, offset extent - 1).
  hsize_t n = s_->offset.size() > 0 ? s_->offset.size() - 1 : 0;
  for (const auto& s : s_->per_frame) n = std::min(n, s.size());
  // Rule 2, from the last frame down; frame 0 too (a half-written root split loses all).
  auto f = static_cast<std::int64_t>(n);
  while (f > 0 && !frame_readable(f - 1)) --f;
  if (f > 0 && !frame_readable(0)) f = 0;
  return f;
}

double TrajectoryReader::frame_time(std::int64_t f) const {
  double t = 0;
  s_->time().read(static_cast<hsize_t>(f), 1, 1, &t);
  return t;
}

std::int64_t TrajectoryReader::first_frame_at_or_after(double t) const {
  std::int64_t lo = 0, hi = meta_.frames;  // answer in [lo, hi]
  while (lo < hi) {
    const std::int64_t mid = lo + (hi - lo) / 2;
    if (frame_time(mid) < t)
      lo = mid + 1;
    else
      hi = mid;
  }
  return lo;
}

void TrajectoryReader::read(std::int64_t first, std::int64_t count, std::int64_t stride, bool contacts,
                            FrameBatch& b) const {
  if (first < 0 || count < 0 || stride < 1 || (count > 0 && first + (count - 1) * stride >= meta_.frames))
    throw InputError("trajectory '" + meta_.path + "': frames beyond the " + std::to_string(meta_.frames) +
                     " complete ones requested");
  b.first = first;
  b.count = count;
  b.stride = stride;
  const std::size_t nb = static_cast<std::size_t>(meta_.n_bulk);
  b.time.resize(count);
  b.position.resize(count * nb * 3);
  b.velocity.resize(count * nb * 3);
  const auto uf = static_cast<hsize_t>(first), uc = static_cast<hsize_t>(count), us = static_cast<hsize_t>(stride);
  s_->time().read(uf, uc, us, b.time.data());
  s_->position().read(uf, uc, us, b.position.data());
  s_->velocity().read(uf, uc, us, b.velocity.data());
  b.row0.assign(count + 1, 0);
  if (!contacts || count == 0) {
    b.ci.clear();
    b.cj.clear();
    b.point.clear();
    b.force.clear();
    return;
  }
  // Contact rows: one read for a contiguous batch, one per frame when strided.
  std::vector<std::int64_t> off(stride == 1 ? count + 1 : 2);
  auto read_rows = [&](std::int64_t r0, std::int64_t r1) {
    const std::size_t have = b.ci.size(), n = static_cast<std::size_t>(r1 - r0);
    b.ci.resize(have + n);
    b.cj.resize(have + n);
    b.point.resize(3 * (have + n));
    b.force.resize(3 * (have + n));
    const auto ur = static_cast<hsize_t>(r0);
    s_->rows[0].read(ur, n, 1, b.ci.data() + have);
    s_->rows[1].read(ur, n, 1, b.cj.data() + have);
    s_->rows[2].read(ur, n, 1, b.point.data() + 3 * have);
    s_->rows[3].read(ur, n, 1, b.force.data() + 3 * have);
  };
  auto check = [&](std::int64_t a, std::int64_t c) {
    if (a < 0 || c < a || static_cast<hsize_t>(c) > s_->rows[0].size())
      throw InputError("trajectory '" + meta_.path + "': /contacts/offset is inconsistent near frame " +
                       std::to_string(first));
  };
  if (stride == 1) {
    s_->offset.read(uf, uc + 1, 1, off.data());
    check(off[0], off[count]);
    for (std::int64_t k = 0; k <= count; ++k) b.row0[k] = off[k] - off[0];
    // Sized once (no clear-and-grow, which would zero-fill ~14 MB per batch of the drum).
    const auto rows = static_cast<std::size_t>(off[count] - off[0]);
    b.ci.resize(rows);
    b.cj.resize(rows);
    b.point.resize(3 * rows);
    b.force.resize(3 * rows);
    const auto ur = static_cast<hsize_t>(off[0]);
    s_->rows[0].read(ur, rows, 1, b.ci.data());
    s_->rows[1].read(ur, rows, 1, b.cj.data());
    s_->rows[2].read(ur, rows, 1, b.point.data());
    s_->rows[3].read(ur, rows, 1, b.force.data());
    return;
  }
  b.ci.clear();
  b.cj.clear();
  b.point.clear();
  b.force.clear();
  for (std::int64_t k = 0; k < count; ++k) {
    s_->offset.read(static_cast<hsize_t>(first + k * stride), 2, 1, off.data());
    check(off[0], off[1]);
    read_rows(off[0], off[1]);
    b.row0[k + 1] = static_cast<std::int64_t>(b.ci.size());
  }
}

}  // namespace tumbler::cg
