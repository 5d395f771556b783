// recode-trajectory: writes the frames of a full-precision trajectory again, with another storage
// (docs/benchmarks.md, "storage"): every N-th frame as a particle frame, every M-th as a contact
// frame, every K-th as a track frame, in double, single or fixed precision. The frames go through
// tumbler-sim's own writer (TrajectoryWriter), so the file is the one a run with those output keys
// writes, and the time spent in the writer is the writing cost per frame.
//
// The input is a double-precision file with particles and contacts on every frame: format 1.x (as
// tumbler-sim wrote before format 2), or 2.x written with contacts_interval = interval (the same
// dataset paths, a contact frame on every particle frame); its resolved scene gives the Model.
// The last stdout line is JSON: the output's size, the frames per stream and the writer's time.
#include "h5.hpp"
#include "scene.hpp"
#include "trajectory.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

using namespace tumbler;
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// The per-frame datasets of a 1.x file that the writer needs.
struct Input {
  h5::File file;
  h5::Series x, v, w, q, angle, omega, step, time, offset, ci, cj, point, force;
  std::int64_t frames = 0;
};

Input open_input(const std::string& path) {
  h5::File f = h5::File::open(path, h5::Access::Read);
  h5::Group r = f.root();
  const std::vector<std::int32_t> v = r.group("tumbler").attr_vector<std::int32_t>("format_version");
  if (v.size() != 2 || (v[0] != 1 && v[0] != 2))
    throw std::runtime_error("'" + path + "': recode-trajectory reads formats 1.x and 2.x");
  Input in{std::move(f),
           r.series("particles/bulk/position/value"), r.series("particles/bulk/velocity/value"),
           r.series("particles/bulk/angular_velocity/value"), r.series("particles/bulk/orientation/value"),
           r.series("observables/wall_angle/value"), r.series("observables/wall_omega/value"),
           r.series("particles/bulk/position/step"), r.series("particles/bulk/position/time"),
           r.series("contacts/offset"), r.series("contacts/i"), r.series("contacts/j"),
           r.series("contacts/point"), r.series("contacts/force"), 0};
  in.frames = static_cast<std::int64_t>(std::min({in.x.size(), in.v.size(), in.w.size(), in.q.size(), in.angle.size(),
                                                  in.step.size(), in.time.size(), in.offset.size() - 1}));
  if (v[0] == 2) {  // contact frame k must be particle frame k
    h5::Series cstep = r.series("contacts/step");
    in.frames = std::min<std::int64_t>(in.frames, static_cast<std::int64_t>(cstep.size()));
    for (const std::int64_t k : {std::int64_t{0}, in.frames - 1}) {
      std::int64_t a = 0, b = 0;
      if (k < 0) continue;
      in.step.read_rows(static_cast<hsize_t>(k), 1, &a);
      cstep.read_rows(static_cast<hsize_t>(k), 1, &b);
      if (a != b)
        throw std::runtime_error("'" + path + "': contact frame " + std::to_string(k) + " is not particle frame " +
                                 std::to_string(k) + " (write the input with contacts_interval = interval)");
    }
  }
  if (r.group("tumbler").has_attr("precision") && r.group("tumbler").attr_string("precision") != "double")
    throw std::runtime_error("'" + path + "' is not stored in double precision");
  return in;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"recode-trajectory: a full-precision trajectory (format 1.x) written again with other output keys"};
  std::string input, output, precision = "fixed";
  std::int64_t every = 1, contacts_every = 1, tracks_every = 0, max_frames = -1;
  int decimals = 3;
  app.add_option("input", input, "trajectory of format 1.x, double precision")->required();
  app.add_option("output", output, "trajectory to write (format 2)")->required();
  app.add_option("--every", every, "a particle frame every N input frames")->check(CLI::PositiveNumber);
  app.add_option("--contacts-every", contacts_every, "a contact frame every M input frames (a multiple of --every; 0: none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--tracks-every", tracks_every, "a track frame every K input frames (a multiple of --every; 0: none)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--precision", precision, "double, single or fixed")->check(CLI::IsMember({"double", "single", "fixed"}));
  app.add_option("--decimals", decimals, "decimal places kept with --precision fixed")->check(CLI::Range(0, 9));
  app.add_option("--frames", max_frames, "read only this many input frames (default: all)");
  CLI11_PARSE(app, argc, argv);
  if ((contacts_every > 0 && contacts_every % every != 0) || (tracks_every > 0 && tracks_every % every != 0)) {
    std::fprintf(stderr, "recode-trajectory: --contacts-every and --tracks-every must be multiples of --every\n");
    return 2;
  }
  try {
    h5::silence_errors();
    Input in = open_input(input);
    const std::int64_t frames = max_frames >= 0 ? std::min(max_frames, in.frames) : in.frames;
    h5::Group root = in.file.root();
    Scene scene = parse_scene(root.group("tumbler").read_string("resolved_scene"), input + " (resolved scene)");
    Model m = scene.model;
    m.scene_text = root.group("tumbler").read_string("scene_text");
    m.scene_path = root.group("tumbler").attr_string("scene_path");
    const double dt_in = root.group("tumbler").attr<double>("output_interval");
    double t0 = 0;
    in.time.read_rows(0, 1, &t0);
    const double run_start = t0 - m.output.start;  // the input's first frame is at its output start
    m.output.interval = dt_in * static_cast<double>(every);
    m.output.contacts = contacts_every > 0;
    m.output.contacts_every = contacts_every > 0 ? contacts_every / every : 1;
    m.output.contacts_start = m.output.start;
    m.output.tracks_every = tracks_every / every;
    m.output.tracks_start = m.output.start;
    m.output.precision = precision == "single" ? Precision::Single : precision == "fixed" ? Precision::Fixed : Precision::Double;
    m.output.decimals = decimals;

    const int n_bulk = static_cast<int>(root.dataset("particles/bulk/species").dims().at(0));
    const std::vector<std::int32_t> bulk_species = root.read<std::int32_t>("particles/bulk/species");
    const std::vector<std::int32_t> wall_species = root.read<std::int32_t>("particles/wall/species");
    const int n_fixed = static_cast<int>(wall_species.size());
    State s;
    s.resize(n_bulk + n_fixed);
    s.n_bulk = n_bulk;
    s.stage = Stage::Run;
    s.stage_start_time = run_start;
    for (int p = 0; p < n_bulk; ++p) s.species[p] = bulk_species[static_cast<std::size_t>(p)];
    std::vector<Vec3> ref(static_cast<std::size_t>(n_fixed));
    if (n_fixed > 0) root.dataset("particles/wall/reference_position").read_rows(0, static_cast<hsize_t>(n_fixed), ref[0].data());
    for (int k = 0; k < n_fixed; ++k) s.species[n_bulk + k] = wall_species[static_cast<std::size_t>(k)], s.x_ref[n_bulk + k] = ref[static_cast<std::size_t>(k)];

    double write_seconds = 0;
    const auto timed = [&](auto&& f) {
      const auto t = Clock::now();
      f();
      write_seconds += std::chrono::duration<double>(Clock::now() - t).count();
    };
    std::unique_ptr<TrajectoryWriter> w;
    timed([&] { w = TrajectoryWriter::create(output, m, s); });
    std::vector<double> quat(4 * static_cast<std::size_t>(n_bulk));
    std::vector<std::int32_t> ci, cj;
    std::vector<Vec3> point, force;
    std::vector<ContactRecord> contacts;
    for (std::int64_t f = 0; f < frames; f += every) {
      const auto uf = static_cast<hsize_t>(f);
      if (n_bulk > 0) {
        in.x.read_rows(uf, 1, s.x[0].data());
        in.v.read_rows(uf, 1, s.v[0].data());
        in.w.read_rows(uf, 1, s.w[0].data());
        in.q.read_rows(uf, 1, quat.data());
      }
      for (int p = 0; p < n_bulk; ++p) {
        const double* a = quat.data() + 4 * static_cast<std::size_t>(p);
        s.q[p] = Eigen::Quaterniond(a[0], a[1], a[2], a[3]);
      }
      in.angle.read_rows(uf, 1, &s.wall_angle);
      in.omega.read_rows(uf, 1, &s.wall_omega);
      in.step.read_rows(uf, 1, &s.step);
      in.time.read_rows(uf, 1, &s.time);
      timed([&] { w->write_frame(Stream::Particles, s); });
      if (tracks_every > 0 && f % tracks_every == 0) timed([&] { w->write_frame(Stream::Tracks, s); });
      if (contacts_every == 0 || f % contacts_every != 0) continue;
      std::int64_t o[2];
      in.offset.read_rows(uf, 2, o);
      const auto first = static_cast<hsize_t>(o[0]), rows = static_cast<hsize_t>(o[1] - o[0]);
      ci.resize(rows), cj.resize(rows), point.resize(rows), force.resize(rows), contacts.resize(rows);
      if (rows > 0) {
        in.ci.read_rows(first, rows, ci.data());
        in.cj.read_rows(first, rows, cj.data());
        in.point.read_rows(first, rows, point[0].data());
        in.force.read_rows(first, rows, force[0].data());
      }
      for (hsize_t r = 0; r < rows; ++r) contacts[r] = ContactRecord{ci[r], cj[r], point[r], force[r]};
      timed([&] { w->write_frame(Stream::Contacts, s, contacts); });
    }
    timed([&] { w->finish(); });
    const std::int64_t particle_frames = w->frames(Stream::Particles);
    nlohmann::json j;
    j["output"] = output;
    j["bytes"] = fs::file_size(output);
    j["frames"] = {{"particles", particle_frames}, {"contacts", w->frames(Stream::Contacts)}, {"tracks", w->frames(Stream::Tracks)}};
    j["write_seconds"] = write_seconds;
    j["write_ms_per_particle_frame"] = particle_frames > 0 ? 1e3 * write_seconds / static_cast<double>(particle_frames) : 0.0;
    w.reset();
    std::cout << j.dump() << "\n";
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "recode-trajectory: %s\n", e.what());
    return 1;
  }
}
