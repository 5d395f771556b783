// Synthetic trajectory writer for the cgtool tests (synthetic.hpp).
#include "synthetic.hpp"

#include "h5io.hpp"

#include <hdf5.h>

#include <cmath>
#include <filesystem>

namespace cgtest {

namespace {

using tumbler::cg::h5io::Writer;

// Everything constant in a file.
void write_constant(Writer& w, const Scene& s) {
  const std::size_t nb = s.bulk_species.size();
  w.group("/h5md");
  w.attr("/h5md", "version", std::vector<std::int32_t>{1, 1});
  w.attr("/tumbler", "format_version", std::vector<std::int32_t>{s.version[0], s.version[1]});
  w.attr("/tumbler", "scene_kind", s.kind);
  w.attr("/tumbler", "dt", s.dt);
  w.attr("/tumbler", "gravity", std::vector<double>{s.gravity[0], s.gravity[1], s.gravity[2]});
  w.attr("/tumbler", "wall_omega", s.omega);
  w.attr("/tumbler", "wall_centre", std::vector<double>{0, 0, 0});
  w.attr("/tumbler", "drum_radius", s.drum_radius);
  w.attr("/tumbler", "output_interval", s.output_interval);
  w.write("/tumbler/species/name", s.species);
  w.write("/tumbler/species/density", s.species_density.data(), {s.species_density.size()});
  w.write("/tumbler/species/mass", s.species_mass.data(), {s.species_mass.size()});
  std::vector<std::int32_t> fixed(s.species_fixed.begin(), s.species_fixed.end());
  w.write("/tumbler/species/fixed", fixed.data(), {fixed.size()});
  std::vector<std::int32_t> bs(s.bulk_species.begin(), s.bulk_species.end());
  w.write("/particles/bulk/species", bs.data(), {nb});
  w.write("/particles/bulk/mass", s.bulk_mass.data(), {nb});
  w.write("/particles/bulk/box/edges", s.edges.data(), {3});
  w.write("/particles/bulk/box/lo", s.lo.data(), {3});
  std::vector<std::string> boundary;
  for (int a = 0; a < 3; ++a) boundary.push_back(s.periodic[a] ? "periodic" : "none");
  w.attr("/particles/bulk/box", "boundary", boundary);
  std::vector<std::int32_t> ws(s.n_fixed, static_cast<std::int32_t>(s.species.size() - 1));
  w.write("/particles/wall/species", ws.data(), {static_cast<hsize_t>(s.n_fixed)});
  w.attr("/contacts", "written", std::int32_t{s.contacts_written ? 1 : 0});
}

// step and time of a per-frame element: i32 steps in 1.x (the reader converts), i64 in 2.x.
void write_step_time(Writer& w, const std::string& g, const std::vector<std::int64_t>& step,
                     const std::vector<double>& time, std::size_t n, bool v1) {
  if (v1) {
    std::vector<std::int32_t> st(step.begin(), step.begin() + n);
    w.write(g + "/step", st.data(), {n});
  } else {
    w.write(g + "/step", step.data(), {n});
  }
  w.write(g + "/time", time.data(), {n});
}

// The particle stream (returns the positions, record-major).
std::vector<double> write_particles(Writer& w, const Scene& s, const std::vector<Frame>& frames,
                                    const std::vector<std::int64_t>& step) {
  const std::size_t F = frames.size(), nb = s.bulk_species.size();
  const bool v1 = s.version[0] == 1;
  std::vector<double> time(F), xs, vs;
  for (std::size_t f = 0; f < F; ++f) {
    time[f] = frames[f].time;
    for (std::size_t p = 0; p < nb; ++p)
      for (int a = 0; a < 3; ++a) {
        xs.push_back(frames[f].x[p][a]);
        vs.push_back(frames[f].v[p][a]);
      }
  }
  const std::vector<double> zero3(F * nb * 3, 0.0);
  for (const char* e : {"position", "velocity", "angular_velocity"}) {
    const std::string g = std::string("/particles/bulk/") + e;
    const std::vector<double>& val = std::string(e) == "position" ? xs : std::string(e) == "velocity" ? vs : zero3;
    w.write(g + "/value", val.data(), {F, nb, 3});
    write_step_time(w, g, step, time, F, v1);
  }
  if (!v1) {
    std::vector<double> q(F * nb * 4, 0.0);
    for (std::size_t k = 0; k < F * nb; ++k) q[4 * k] = 1.0;
    w.write("/particles/bulk/orientation/value", q.data(), {F, nb, 4});
    write_step_time(w, "/particles/bulk/orientation", step, time, F, v1);
  }
  for (const char* e : {"wall_angle", "wall_omega"}) {
    const std::string g = std::string("/observables/") + e;
    std::vector<double> val(F);
    for (std::size_t f = 0; f < F; ++f) val[f] = std::string(e) == "wall_angle" ? s.omega * time[f] : s.omega;
    w.write(g + "/value", val.data(), {F});
    write_step_time(w, g, step, time, F, v1);
  }
  return xs;
}

// The contact stream (1.x: framing every frame, rows only when written).
void write_contacts(Writer& w, const Scene& s, const std::vector<Frame>& frames, const std::vector<std::int64_t>& step) {
  const std::size_t F = frames.size();
  std::vector<double> time(F);
  std::vector<std::int64_t> offset(F + 1, 0);
  std::vector<std::int32_t> ci, cj;
  std::vector<double> cp, cf;
  for (std::size_t f = 0; f < F; ++f) {
    time[f] = frames[f].time;
    for (const Contact& c : frames[f].contacts) {
      ci.push_back(c.i);
      cj.push_back(c.j);
      for (int a = 0; a < 3; ++a) {
        cp.push_back(c.point[a]);
        cf.push_back(c.force[a]);
      }
    }
    offset[f + 1] = static_cast<std::int64_t>(ci.size());
  }
  write_step_time(w, "/contacts", step, time, F - static_cast<std::size_t>(s.short_contact_time), s.version[0] == 1);
  std::vector<std::int32_t> off32;  // i32 in the file; the reader converts to i64
  for (auto o : offset) off32.push_back(static_cast<std::int32_t>(o));
  w.write("/contacts/offset", off32.data(), {F + 1});
  const std::size_t R = ci.size() - static_cast<std::size_t>(s.short_contact_rows);
  w.write("/contacts/i", ci.data(), {R});
  w.write("/contacts/j", cj.data(), {R});
  w.write("/contacts/point", cp.data(), {R, 3});
  w.write("/contacts/force", cf.data(), {R, 3});
}

// Replaces the positions by a dataset chunked one frame per chunk whose last chunk was never
// written: its extent counts the frame, a read would give zeros, no chunk is indexed.
void unindex_last_position(const std::string& path, const std::vector<double>& xs, std::size_t F, std::size_t nb) {
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  H5Ldelete(f, "/particles/bulk/position/value", H5P_DEFAULT);
  hsize_t dims[3] = {F, nb, 3}, chunk[3] = {1, nb, 3};
  hid_t space = H5Screate_simple(3, dims, nullptr), dcpl = H5Pcreate(H5P_DATASET_CREATE);
  H5Pset_chunk(dcpl, 3, chunk);
  hid_t d = H5Dcreate2(f, "/particles/bulk/position/value", H5T_IEEE_F64LE, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  hsize_t start[3] = {0, 0, 0}, count[3] = {F - 1, nb, 3};
  H5Sselect_hyperslab(space, H5S_SELECT_SET, start, nullptr, count, nullptr);
  hid_t mem = H5Screate_simple(3, count, nullptr);
  H5Dwrite(d, H5T_NATIVE_DOUBLE, mem, space, H5P_DEFAULT, xs.data());
  H5Sclose(mem);
  H5Dclose(d);
  H5Pclose(dcpl);
  H5Sclose(space);
  H5Fclose(f);
}

std::vector<std::int64_t> steps_of(const Scene& s, const std::vector<Frame>& frames) {
  std::vector<std::int64_t> step;
  for (const Frame& f : frames) step.push_back(std::llround(f.time / s.dt));
  return step;
}

// A stream's schedule attributes (2.x): its interval and the window of its frames.
void schedule(Writer& w, const std::string& group, double interval, const std::vector<Frame>& frames) {
  w.attr(group, "interval", interval);
  w.attr(group, "start", frames.empty() ? 0.0 : frames.front().time);
  w.attr(group, "end", frames.empty() ? 0.0 : frames.back().time);
}

}  // namespace

void write_trajectory(const std::string& path, const Scene& s, const std::vector<Frame>& frames) {
  if (s.version[0] >= 2) {
    write_trajectory(path, s, frames, s.contacts_written ? frames : std::vector<Frame>{});
    return;
  }
  Writer w(path);
  write_constant(w, s);
  std::vector<std::int64_t> step(frames.size());
  for (std::size_t f = 0; f < frames.size(); ++f) step[f] = static_cast<std::int64_t>(f);
  const std::vector<double> xs = write_particles(w, s, frames, step);
  write_contacts(w, s, frames, step);
  w.close();
  if (s.unindexed_last_frame) unindex_last_position(path, xs, frames.size(), s.bulk_species.size());
}

void write_trajectory(const std::string& path, const Scene& s, const std::vector<Frame>& particle_frames,
                      const std::vector<Frame>& contact_frames) {
  Writer w(path);
  write_constant(w, s);
  w.attr("/tumbler", "precision", std::string("double"));
  w.attr("/tumbler", "decimals", std::int32_t{-1});
  schedule(w, "/particles/bulk", s.output_interval, particle_frames);
  schedule(w, "/contacts", s.contact_interval, contact_frames);
  const std::vector<double> xs = write_particles(w, s, particle_frames, steps_of(s, particle_frames));
  write_contacts(w, s, contact_frames, steps_of(s, contact_frames));
  w.close();
  if (s.unindexed_last_frame) unindex_last_position(path, xs, particle_frames.size(), s.bulk_species.size());
}

std::string temp_dir(const std::string& name) {
  const std::string d = std::string(TUMBLER_BINARY_DIR) + "/tests/cgtool/tmp/" + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace cgtest
