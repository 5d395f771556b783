// Streaming trajectory reader (trajectory.hpp).
#include "trajectory.hpp"

#include "errors.hpp"

#include <cstdio>
#include <numeric>
#include <stdexcept>

namespace tumbler::cg {

namespace {
constexpr int kMajorFirst = 1, kMajorLast = 2;

// The particle stream's per-frame datasets: time, position and velocity at 1, 2 and 5.
const char* kParticlePerFrame[] = {
    "/particles/bulk/position/step",         "/particles/bulk/position/time",
    "/particles/bulk/position/value",        "/particles/bulk/velocity/step",
    "/particles/bulk/velocity/time",         "/particles/bulk/velocity/value",
    "/particles/bulk/angular_velocity/step", "/particles/bulk/angular_velocity/time",
    "/particles/bulk/angular_velocity/value", "/observables/wall_angle/step",
    "/observables/wall_angle/time",          "/observables/wall_angle/value",
    "/observables/wall_omega/step",          "/observables/wall_omega/time",
    "/observables/wall_omega/value"};
// 2.x: counted with the particle stream when present (cgtool does not read it).
const char* kOrientation[] = {"/particles/bulk/orientation/step", "/particles/bulk/orientation/time",
                              "/particles/bulk/orientation/value"};
const char* kContactPerFrame[] = {"/contacts/step", "/contacts/time"};
const char* kRows[] = {"/contacts/i", "/contacts/j", "/contacts/point", "/contacts/force"};

std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", x);
  return buf;
}

// "particle frames 0.5 .. 600 every 0.05[, contact frames ...]": the streams the CG's frames use.
std::string streams_text(const TrajectoryMeta& m) {
  auto one = [](const char* name, const StreamSpan& s) {
    std::string t = name;  // appended piece by piece (GCC 12's false -Wrestrict on chained +)
    t += " frames ";
    t += num(s.t_first);
    t += " .. ";
    t += num(s.t_last);
    t += " every ";
    t += num(s.interval);
    return t;
  };
  std::string t = one("particle", m.particles);
  if (m.with_contacts && m.version_major >= 2) t += ", " + one("contact", m.contacts);
  return t;
}

// Counts complete frames by rule 2: from the last of the n that rule 1 allows down, and frame 0
// too (a half-written root split loses all).
template <class Readable>
std::int64_t count_readable(hsize_t n, Readable readable) {
  auto f = static_cast<std::int64_t>(n);
  while (f > 0 && !readable(f - 1)) --f;
  if (f > 0 && !readable(0)) f = 0;
  return f;
}

void check_increasing(const std::vector<std::int64_t>& step, const std::string& path, const char* name) {
  for (std::size_t k = 1; k < step.size(); ++k)
    if (step[k] <= step[k - 1])
      throw InputError("trajectory '" + path + "': '" + name + "' does not increase at frame " + std::to_string(k) +
                       " (" + std::to_string(step[k - 1]) + ", then " + std::to_string(step[k]) +
                       "); frames are paired by step");
}
}  // namespace

std::string window_refused(const TrajectoryMeta& m, double t_start, double t_end, const std::string& why) {
  return "trajectory '" + m.path + "': window [" + num(t_start) + ", " + num(t_end) + "] " + why + ": " +
         streams_text(m) + "; choose window.t_start/t_end within " + num(m.cover_first) + " .. " +
         num(m.cover_last);
}

struct TrajectoryReader::Series {
  // The per-frame datasets counted together: 1.x every one (particles and /contacts/step, /time),
  // 2.x those of the particle stream.
  std::vector<h5io::Reader::Series> per_frame;
  std::vector<h5io::Reader::Series> contact;  // 2.x: /contacts/step, /contacts/time
  h5io::Reader::Series offset;
  std::vector<h5io::Reader::Series> rows;  // kRows order
  const h5io::Reader::Series& step() const { return per_frame[0]; }
  const h5io::Reader::Series& time() const { return per_frame[1]; }
  const h5io::Reader::Series& position() const { return per_frame[2]; }
  const h5io::Reader::Series& velocity() const { return per_frame[5]; }
};

TrajectoryReader::TrajectoryReader(const std::string& path) {
  file_ = std::make_unique<h5io::Reader>(path);
  meta_.path = path;
  read_meta();
  open_particle_series();
  if (meta_.version_major == 1) {
    open_contact_series();
    meta_.particles = span_of(joint_frames(), s_->time(), "");
    meta_.contacts = meta_.particles;
    if (meta_.particles.frames == 0)
      throw InputError("trajectory '" + path + "' has no complete frame (empty or truncated file)");
  } else {
    meta_.particles = span_of(particle_frames(), s_->time(), "/particles/bulk");
    if (meta_.particles.frames == 0)
      throw InputError("trajectory '" + path + "' has no complete particle frame (empty or truncated file)");
  }
}

TrajectoryReader::~TrajectoryReader() = default;

void TrajectoryReader::read_meta() {
  const h5io::Reader& f = *file_;
  const std::string& p = meta_.path;
  if (!f.exists("/tumbler") || !f.has_attr("/tumbler", "format_version"))
    throw InputError("'" + p + "' is not a tumbler trajectory (no /tumbler@format_version)");
  auto v = f.attr_i64("/tumbler", "format_version");
  if (v.size() != 2 || v[0] < kMajorFirst || v[0] > kMajorLast)
    throw InputError("trajectory '" + p + "' has format version " +
                     (v.size() == 2 ? std::to_string(v[0]) + "." + std::to_string(v[1]) : std::string("?")) +
                     "; tumbler-cg reads 1.x and 2.x (any minor version)");
  meta_.version_major = static_cast<int>(v[0]);
  meta_.version_minor = static_cast<int>(v[1]);
  for (const char* need : {"/tumbler/species/name", "/tumbler/species/density", "/tumbler/species/fixed",
                           "/tumbler/species/mass", "/particles/bulk/species", "/particles/bulk/mass",
                           "/particles/bulk/box/edges", "/particles/bulk/box/lo"})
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
  meta_.stored_rel_error = f.element_size("/particles/bulk/position/value") == 4 ? 0x1p-24 : 0x1p-53;
  if (f.has_attr("/tumbler", "precision") && f.attr_string("/tumbler", "precision") == "fixed") {
    const auto d = f.attr_i64("/tumbler", "decimals");
    if (d.size() != 1 || d[0] < 0 || d[0] > 15)
      throw InputError("trajectory '" + p + "': /tumbler@decimals must be one integer in [0, 15] with precision \"fixed\"");
    meta_.stored_abs_error = 0.5 * std::pow(10.0, -static_cast<double>(d[0]));
  }
}

void TrajectoryReader::open_particle_series() {
  const h5io::Reader& f = *file_;
  const std::string& p = meta_.path;
  std::vector<const char*> names(std::begin(kParticlePerFrame), std::end(kParticlePerFrame));
  if (meta_.version_major == 1)  // one joint frame count: the contact frames are the particle frames
    names.insert(names.end(), std::begin(kContactPerFrame), std::end(kContactPerFrame));
  else if (std::all_of(std::begin(kOrientation), std::end(kOrientation), [&](const char* n) { return f.exists(n); }))
    names.insert(names.end(), std::begin(kOrientation), std::end(kOrientation));
  for (const char* need : names)
    if (!f.exists(need)) throw InputError("trajectory '" + p + "' lacks '" + need + "' (see docs/trajectory-format.md)");
  s_ = std::make_unique<Series>();
  for (const char* name : names) s_->per_frame.push_back(f.series(name));
  const auto nb = static_cast<hsize_t>(meta_.n_bulk);
  for (int k : {2, 5})
    if (s_->per_frame[k].record_elements() != nb * 3)
      throw InputError("trajectory '" + p + "': '" + s_->per_frame[k].name() + "' records are not [n_bulk = " +
                       std::to_string(nb) + ", 3]");
}

void TrajectoryReader::open_contact_series() {
  const h5io::Reader& f = *file_;
  const std::string& p = meta_.path;
  for (const char* need : {"/contacts/step", "/contacts/time", "/contacts/offset", "/contacts/i", "/contacts/j",
                           "/contacts/point", "/contacts/force"})
    if (!f.exists(need)) throw InputError("trajectory '" + p + "' lacks '" + need + "' (see docs/trajectory-format.md)");
  s_->contact.clear();
  s_->rows.clear();
  if (meta_.version_major >= 2)
    for (const char* name : kContactPerFrame) s_->contact.push_back(f.series(name));
  s_->offset = f.series("/contacts/offset");
  for (const char* name : kRows) s_->rows.push_back(f.series(name));
  for (int k : {2, 3})
    if (s_->rows[k].record_elements() != 3)
      throw InputError("trajectory '" + p + "': '" + s_->rows[k].name() + "' rows are not 3-vectors");
}

// Rule 2 for frame f of the given per-frame datasets: the chunks holding it are found by a chunk
// lookup and readable.
bool TrajectoryReader::per_frame_readable(const std::vector<h5io::Reader::Series>& series, std::int64_t f) const {
  for (const auto& s : series)
    if (!s.chunks_readable(static_cast<hsize_t>(f), 1)) return false;
  return true;
}

// Rule 2 for contact frame f: its two offsets and its contact rows are found and readable (rows
// beyond a row dataset's extent are not). A frame without rows is checked by the last row before
// it: a 2.x writer indexes many frames in one flush, so an empty frame among them proves nothing
// by its own rows.
bool TrajectoryReader::rows_readable(std::int64_t f) const {
  const auto uf = static_cast<hsize_t>(f);
  if (!s_->offset.chunks_readable(uf, 2)) return false;
  std::int64_t o[2];
  try {
    s_->offset.read(uf, 2, 1, o);
  } catch (const InputError&) {
    return false;
  }
  if (o[0] < 0 || o[1] < o[0]) return false;
  const std::int64_t first = o[1] == o[0] && o[0] > 0 ? o[0] - 1 : o[0], count = std::max<std::int64_t>(o[1] - first, 0);
  for (const auto& s : s_->rows)
    if (!s.chunks_readable(static_cast<hsize_t>(first), static_cast<hsize_t>(count))) return false;
  return true;
}

// 1.x: F = min(per-frame extents, offset extent - 1), then rule 2 on everything a frame holds.
std::int64_t TrajectoryReader::joint_frames() const {
  hsize_t n = s_->offset.size() > 0 ? s_->offset.size() - 1 : 0;
  for (const auto& s : s_->per_frame) n = std::min(n, s.size());
  return count_readable(n, [&](std::int64_t f) { return per_frame_readable(s_->per_frame, f) && rows_readable(f); });
}

// 2.x particle stream: F_p = min(its per-frame extents), then rule 2.
std::int64_t TrajectoryReader::particle_frames() const {
  hsize_t n = s_->per_frame[0].size();
  for (const auto& s : s_->per_frame) n = std::min(n, s.size());
  return count_readable(n, [&](std::int64_t f) { return per_frame_readable(s_->per_frame, f); });
}

// 2.x contact stream: F_c = min(step, time extents, offset extent - 1), then rule 2, whose row
// check (rows_readable) also holds rule 1's offset[f + 1] <= the extent of every row dataset.
std::int64_t TrajectoryReader::contact_frames() const {
  hsize_t n = s_->offset.size() > 0 ? s_->offset.size() - 1 : 0;
  for (const auto& s : s_->contact) n = std::min(n, s.size());
  return count_readable(n, [&](std::int64_t f) { return per_frame_readable(s_->contact, f) && rows_readable(f); });
}

// The span of a stream's complete frames; its interval from `group`@interval (2.x), else from
// /tumbler@output_interval (the particle stream's) or, for contacts, the frames' mean spacing.
StreamSpan TrajectoryReader::span_of(std::int64_t frames, const h5io::Reader::Series& time,
                                     const std::string& group) const {
  StreamSpan s;
  s.frames = frames;
  if (frames > 0) {
    time.read(0, 1, 1, &s.t_first);
    time.read(static_cast<hsize_t>(frames - 1), 1, 1, &s.t_last);
  }
  s.interval = meta_.output_interval;
  if (!group.empty() && file_->has_attr(group, "interval")) {
    const auto x = file_->attr_f64(group, "interval");
    if (x.size() != 1 || !(x[0] > 0))
      throw InputError("trajectory '" + meta_.path + "': " + group + "@interval must be one number > 0");
    s.interval = x[0];
  } else if (group == "/contacts") {
    s.interval = frames > 1 ? (s.t_last - s.t_first) / static_cast<double>(frames - 1) : 0.0;
  }
  return s;
}

void TrajectoryReader::select_frames(bool contacts) {
  meta_.with_contacts = contacts;
  pframe_.clear();
  cframe_.clear();
  time_.clear();
  const StreamSpan& p = meta_.particles;
  if (meta_.version_major == 1 || !contacts) {
    pframe_.resize(static_cast<std::size_t>(p.frames));
    std::iota(pframe_.begin(), pframe_.end(), std::int64_t{0});
    if (contacts) cframe_ = pframe_;  // 1.x: contacts by frame index
    time_.resize(pframe_.size());
    s_->time().read(0, time_.size(), 1, time_.data());
    meta_.frame_interval = p.interval;
    meta_.cover_first = p.t_first;
    meta_.cover_last = p.t_last;
  } else {
    pair_by_step();
  }
  meta_.frames = static_cast<std::int64_t>(pframe_.size());
}

// 2.x with contacts: the particle frames whose step has a contact frame (both step series
// increase, so one merge pass).
void TrajectoryReader::pair_by_step() {
  const std::string& path = meta_.path;
  if (!meta_.contacts_written)
    throw InputError("trajectory '" + path + "' has /contacts@written = 0: no contact frame to pair");
  open_contact_series();
  meta_.contacts = span_of(contact_frames(), s_->contact[1], "/contacts");
  const StreamSpan &p = meta_.particles, &c = meta_.contacts;
  if (c.frames == 0)
    throw InputError("trajectory '" + path +
                     "' has no complete contact frame (empty or truncated contact stream): the contact-stress "
                     "fields need one; fields without them (e.g. fields=density,velocity,kinetic_stress) use the "
                     "particle frames alone");
  std::vector<std::int64_t> ps(static_cast<std::size_t>(p.frames)), cs(static_cast<std::size_t>(c.frames));
  std::vector<double> pt(ps.size());
  s_->step().read(0, ps.size(), 1, ps.data());
  s_->contact[0].read(0, cs.size(), 1, cs.data());
  s_->time().read(0, pt.size(), 1, pt.data());
  check_increasing(ps, path, "/particles/bulk/position/step");
  check_increasing(cs, path, "/contacts/step");
  for (std::size_t i = 0, j = 0; i < ps.size() && j < cs.size();) {
    if (ps[i] < cs[j]) {
      ++i;
    } else if (cs[j] < ps[i]) {
      ++j;
    } else {
      pframe_.push_back(static_cast<std::int64_t>(i));
      cframe_.push_back(static_cast<std::int64_t>(j));
      time_.push_back(pt[i]);
      ++i;
      ++j;
    }
  }
  meta_.cover_first = std::max(p.t_first, c.t_first);
  meta_.cover_last = std::min(p.t_last, c.t_last);
  if (pframe_.empty())
    throw InputError("trajectory '" + path + "': no contact frame has a particle frame of the same step (" +
                     streams_text(meta_) + ")");
  // The spacing of the paired frames: k particle intervals when they are every k-th particle
  // frame, else their mean spacing.
  const std::size_t K = pframe_.size();
  const std::int64_t d = K > 1 ? pframe_[1] - pframe_[0] : 0;
  bool even = K > 1;
  for (std::size_t k = 2; even && k < K; ++k) even = pframe_[k] - pframe_[k - 1] == d;
  if (even)
    meta_.frame_interval = static_cast<double>(d) * p.interval;
  else if (K > 1)
    meta_.frame_interval = (time_[K - 1] - time_[0]) / static_cast<double>(K - 1);
  else
    meta_.frame_interval = std::max(p.interval, c.interval);
}

std::int64_t TrajectoryReader::first_frame_at_or_after(double t) const {
  return std::lower_bound(time_.begin(), time_.end(), t) - time_.begin();
}

void TrajectoryReader::read(std::int64_t first, std::int64_t count, std::int64_t stride, bool contacts,
                            FrameBatch& b) const {
  if (first < 0 || count < 0 || stride < 1 || (count > 0 && first + (count - 1) * stride >= meta_.frames))
    throw InputError("trajectory '" + meta_.path + "': frames beyond the " + std::to_string(meta_.frames) +
                     " complete ones requested");
  if (contacts && count > 0 && cframe_.empty())
    throw std::logic_error("TrajectoryReader::read: contacts asked of frames selected without them");
  b.first = first;
  b.count = count;
  b.stride = stride;
  read_values(first, count, stride, b);
  b.row0.assign(count + 1, 0);
  if (!contacts || count == 0) {
    b.ci.clear();
    b.cj.clear();
    b.point.clear();
    b.force.clear();
    return;
  }
  read_contacts(first, count, stride, b);
}

// Times, positions and velocities: one strided read per dataset when the particle frames are
// evenly spaced, else one read per frame.
void TrajectoryReader::read_values(std::int64_t first, std::int64_t count, std::int64_t stride,
                                   FrameBatch& b) const {
  const std::size_t nb = static_cast<std::size_t>(meta_.n_bulk);
  b.time.resize(count);
  b.position.resize(count * nb * 3);
  b.velocity.resize(count * nb * 3);
  if (count == 0) return;
  auto pf = [&](std::int64_t k) { return pframe_[static_cast<std::size_t>(first + k * stride)]; };
  for (std::int64_t k = 0; k < count; ++k) b.time[k] = time_[static_cast<std::size_t>(first + k * stride)];
  const std::int64_t p0 = pf(0), dp = count > 1 ? pf(1) - p0 : 1;
  bool even = dp >= 1;
  for (std::int64_t k = 2; even && k < count; ++k) even = pf(k) == p0 + k * dp;
  if (even) {
    const auto u0 = static_cast<hsize_t>(p0), uc = static_cast<hsize_t>(count), ud = static_cast<hsize_t>(dp);
    s_->position().read(u0, uc, ud, b.position.data());
    s_->velocity().read(u0, uc, ud, b.velocity.data());
    return;
  }
  for (std::int64_t k = 0; k < count; ++k) {
    const auto u = static_cast<hsize_t>(pf(k));
    s_->position().read(u, 1, 1, b.position.data() + 3 * nb * k);
    s_->velocity().read(u, 1, 1, b.velocity.data() + 3 * nb * k);
  }
}

// Contact rows: one read for consecutive contact frames, one per frame otherwise.
void TrajectoryReader::read_contacts(std::int64_t first, std::int64_t count, std::int64_t stride,
                                     FrameBatch& b) const {
  auto cf = [&](std::int64_t k) { return cframe_[static_cast<std::size_t>(first + k * stride)]; };
  const std::int64_t c0 = cf(0);
  bool consecutive = true;
  for (std::int64_t k = 1; consecutive && k < count; ++k) consecutive = cf(k) == c0 + k;
  auto check = [&](std::int64_t a, std::int64_t c) {
    if (a < 0 || c < a || static_cast<hsize_t>(c) > s_->rows[0].size())
      throw InputError("trajectory '" + meta_.path + "': /contacts/offset is inconsistent near contact frame " +
                       std::to_string(c0));
  };
  auto read_rows = [&](std::int64_t r0, std::size_t have, std::size_t n) {
    const auto ur = static_cast<hsize_t>(r0);
    s_->rows[0].read(ur, n, 1, b.ci.data() + have);
    s_->rows[1].read(ur, n, 1, b.cj.data() + have);
    s_->rows[2].read(ur, n, 1, b.point.data() + 3 * have);
    s_->rows[3].read(ur, n, 1, b.force.data() + 3 * have);
  };
  auto size_rows = [&](std::size_t rows) {
    b.ci.resize(rows);
    b.cj.resize(rows);
    b.point.resize(3 * rows);
    b.force.resize(3 * rows);
  };
  if (consecutive) {
    std::vector<std::int64_t> off(count + 1);
    s_->offset.read(static_cast<hsize_t>(c0), static_cast<hsize_t>(count + 1), 1, off.data());
    check(off[0], off[count]);
    for (std::int64_t k = 0; k <= count; ++k) b.row0[k] = off[k] - off[0];
    // Sized once (no clear-and-grow, which would zero-fill ~14 MB per batch of the drum).
    size_rows(static_cast<std::size_t>(off[count] - off[0]));
    read_rows(off[0], 0, b.ci.size());
    return;
  }
  b.ci.clear();
  b.cj.clear();
  b.point.clear();
  b.force.clear();
  for (std::int64_t k = 0; k < count; ++k) {
    std::int64_t off[2];
    s_->offset.read(static_cast<hsize_t>(cf(k)), 2, 1, off);
    check(off[0], off[1]);
    const std::size_t have = b.ci.size(), n = static_cast<std::size_t>(off[1] - off[0]);
    size_rows(have + n);
    read_rows(off[0], have, n);
    b.row0[k + 1] = static_cast<std::int64_t>(b.ci.size());
  }
}

}  // namespace tumbler::cg
