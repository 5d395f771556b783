// Synthetic trajectory writer for the cgtool tests (synthetic.hpp).
#include "synthetic.hpp"

#include "h5io.hpp"

#include <hdf5.h>

#include <filesystem>

namespace cgtest {

using tumbler::cg::h5io::Writer;

void write_trajectory(const std::string& path, const Scene& s, const std::vector<Frame>& frames) {
  Writer w(path);
  const std::size_t F = frames.size(), nb = s.bulk_species.size();
  w.group("/h5md");
  w.attr("/h5md", "version", std::vector<std::int32_t>{1, 1});
  w.attr("/tumbler", "format_version", std::vector<std::int32_t>{s.version[0], s.version[1]});
  w.attr("/tumbler", "scene_kind", s.kind);
  w.attr("/tumbler", "dt", 1e-3);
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
  std::vector<std::int32_t> ws(s.n_fixed, static_cast<std::int32_t>(s.species.size() - 1));
  w.write("/particles/wall/species", ws.data(), {static_cast<hsize_t>(s.n_fixed)});
  std::vector<double> time(F), xs, vs, zeros(F, 0.0);
  std::vector<std::int64_t> step(F), offset(F + 1, 0);
  std::vector<std::int32_t> ci, cj;
  std::vector<double> cp, cf;
  for (std::size_t f = 0; f < F; ++f) {
    time[f] = frames[f].time;
    step[f] = static_cast<std::int64_t>(f);
    for (std::size_t p = 0; p < nb; ++p)
      for (int a = 0; a < 3; ++a) {
        xs.push_back(frames[f].x[p][a]);
        vs.push_back(frames[f].v[p][a]);
      }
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
  const std::vector<double> zero3(F * nb * 3, 0.0);
  for (const char* e : {"position", "velocity", "angular_velocity"}) {
    const std::string g = std::string("/particles/bulk/") + e;
    const std::vector<double>& val = std::string(e) == "position" ? xs : std::string(e) == "velocity" ? vs : zero3;
    w.write(g + "/value", val.data(), {F, nb, 3});
    w.write(g + "/time", time.data(), {F});
    std::vector<std::int32_t> st(step.begin(), step.end());
    w.write(g + "/step", st.data(), {F});
  }
  for (const char* e : {"wall_angle", "wall_omega"}) {
    const std::string g = std::string("/observables/") + e;
    std::vector<double> val(F);
    for (std::size_t f = 0; f < F; ++f) val[f] = std::string(e) == "wall_angle" ? s.omega * time[f] : s.omega;
    w.write(g + "/value", val.data(), {F});
    w.write(g + "/time", time.data(), {F});
    std::vector<std::int32_t> st(step.begin(), step.end());
    w.write(g + "/step", st.data(), {F});
  }
  w.attr("/contacts", "written", std::int32_t{s.contacts_written ? 1 : 0});
  std::vector<std::int32_t> st(step.begin(), step.end());
  const std::size_t Fc = F - static_cast<std::size_t>(s.short_contact_time);
  w.write("/contacts/step", st.data(), {Fc});
  w.write("/contacts/time", time.data(), {Fc});
  std::vector<std::int32_t> off32;  // i32 in the file; the reader converts to i64
  for (auto o : offset) off32.push_back(static_cast<std::int32_t>(o));
  w.write("/contacts/offset", off32.data(), {F + 1});
  w.write("/contacts/i", ci.data(), {ci.size()});
  w.write("/contacts/j", cj.data(), {cj.size()});
  w.write("/contacts/point", cp.data(), {cp.size() / 3, 3});
  w.write("/contacts/force", cf.data(), {cf.size() / 3, 3});
  std::vector<std::string> boundary;
  for (int a = 0; a < 3; ++a) boundary.push_back(s.periodic[a] ? "periodic" : "none");
  w.attr("/particles/bulk/box", "boundary", boundary);
  w.close();
  if (s.unindexed_last_frame) {
    // Replace the positions by a dataset chunked one frame per chunk whose last chunk was never
    // written: its extent counts the frame, a read would give zeros, no chunk is indexed.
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
}

std::string temp_dir(const std::string& name) {
  const std::string d = std::string(TUMBLER_BINARY_DIR) + "/tests/cgtool/tmp/" + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace cgtest
