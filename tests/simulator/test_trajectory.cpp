// Tests of the trajectory file (trajectory.hpp, docs/trajectory-format.md).
//
// Every expectation is computed independently of the writer: frames are built from a
// deterministic function of (quantity, frame, particle, component), contact counts per frame are
// listed by hand and the offsets and the frames in the file after each chunk expected from them
// are written out literally; structure is checked by reading the HDF5 objects directly through
// h5.hpp. The SIGKILL test forks a child that writes frames forever, kills it at a random moment
// and checks that the file opens and that every complete frame holds exactly what the child wrote
// (and that no frame the child had in the file is lost).
#include "h5.hpp"
#include "scale_offset.hpp"
#include "trajectory.hpp"

#include "temp_dir.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <thread>
#include <tuple>
#include <vector>

// ---- Write recorder ------------------------------------------------------------------------------
// HDF5's default file driver (sec2) changes a file only through pwrite and ftruncate. This test
// binary defines both, so the library's calls land here (an executable's symbols come first in
// the dynamic lookup): they make the system call themselves and, while the recorder is armed, keep
// a copy of each change. The kill-point test checks that its record is complete.
namespace {
struct FileOp {
  bool truncate = false;
  off_t offset = 0;  // the write's offset, or the truncated length
  std::vector<char> bytes;
};
struct Recorder {
  bool armed = false;
  std::vector<FileOp> ops;
};
Recorder& recorder() {
  static Recorder r;
  return r;
}
}  // namespace

extern "C" ssize_t pwrite(int fd, const void* buf, size_t n, off_t offset) {
  Recorder& r = recorder();
  if (r.armed) r.ops.push_back({false, offset, std::vector<char>(static_cast<const char*>(buf), static_cast<const char*>(buf) + n)});
  return syscall(SYS_pwrite64, fd, buf, n, offset);
}
extern "C" ssize_t pwrite64(int fd, const void* buf, size_t n, off_t offset) { return pwrite(fd, buf, n, offset); }
extern "C" int ftruncate(int fd, off_t length) {
  Recorder& r = recorder();
  if (r.armed) r.ops.push_back({true, length, {}});
  return static_cast<int>(syscall(SYS_ftruncate, fd, length));
}
extern "C" int ftruncate64(int fd, off_t length) { return ftruncate(fd, length); }

namespace tumbler {
namespace {

namespace fs = std::filesystem;

struct TempDir : testing::TempDir {
  TempDir() : testing::TempDir("tumbler_traj") {}
};

Model make_model(Precision precision = Precision::Double, bool contacts = true) {
  Model m;
  Species glass;
  glass.name = "glass";
  glass.radius = 0.5;
  glass.density = 1.9098593171027443;
  glass.mass = 1.0;
  glass.inertia = 0.1;
  Species wall;
  wall.name = "wall";
  wall.radius = 0.25;
  wall.mass = 0.3;
  wall.inertia = 0.0075;
  wall.fixed = true;
  m.species = {glass, wall};
  m.laws.resize(4);
  m.domain.lo = Vec3(-5.0, -1.0, -5.5);
  m.domain.hi = Vec3(5.0, 1.0, 5.5);
  m.domain.periodic = {false, true, false};
  m.gravity = Vec3(0.0, 0.0, -1.0);
  m.dt = 1e-4;
  m.wall.centre = Vec3(0.0, 0.0, 0.25);
  m.wall.omega = 0.2;
  m.drum_radius = 4.5;
  m.seed = 12345;
  m.scene_text = "kind = \"drum\"\n[drum]\nradius = 4.5\n";
  m.scene_path = "scenes/test.toml";
  m.scene_kind = "drum";
  m.resolved_toml = "kind = \"drum\"\ndt = 1e-4\n";
  m.output.interval = 0.5;
  m.output.end = 1e6;
  m.output.contacts = contacts;
  m.output.precision = precision;
  m.output.decimals = 3;
  return m;
}

// Component k of quantity q (0 x, 1 v, 2 w, 3 x_ref, 4 contact point, 5 contact force, 6 wall
// angle, 7 time) of item p in frame f; `tag` tells runs apart. An exact integer divided once by 7:
// non-trivial mantissas (float32 rounding is visible) from a single correctly rounded operation,
// so the value is the same wherever the compiler inlines it (GCC contracts a * b + c into FMA in
// C++ by default, which can round differently at different call sites).
double value(int q, int f, int p, int k, int tag = 0) {
  const std::int64_t n = (q + 1) * 1000003LL * (f + 1) - 7919LL * p + 13LL * k + 100000007LL * tag;
  return static_cast<double>(n) / 7.0;
}
Vec3 vec(int q, int f, int p, int tag = 0) {
  return Vec3(value(q, f, p, 0, tag), value(q, f, p, 1, tag), value(q, f, p, 2, tag));
}

void fill_state(State& s, int f, int tag = 0) {
  for (int p = 0; p < s.n(); ++p) {
    s.x[p] = vec(0, f, p, tag);
    s.v[p] = vec(1, f, p, tag);
    s.w[p] = vec(2, f, p, tag);
    s.q[p] = Eigen::Quaterniond(value(3, f, p, 0, tag), value(3, f, p, 1, tag), value(3, f, p, 2, tag),
                                value(3, f, p, 3, tag));  // any four numbers: written as they are
  }
  s.step = 1000 + 10 * f;
  s.time = value(7, f, 0, 0, tag);
  s.wall_angle = value(6, f, 0, 0, tag);
  s.wall_omega = 0.2 + 0.125 * tag;
}

State make_state(int n_bulk, int n_fixed, int f = 0, int tag = 0) {
  State s;
  s.resize(n_bulk + n_fixed);
  s.n_bulk = n_bulk;
  for (int p = 0; p < s.n(); ++p) {
    s.species[p] = p < n_bulk ? 0 : 1;
    s.x_ref[p] = vec(3, 0, p);
  }
  fill_state(s, f, tag);
  return s;
}

std::vector<ContactRecord> make_contacts(int f, int count, int n_bulk, int n, int tag = 0) {
  std::vector<ContactRecord> c(count);
  for (int k = 0; k < count; ++k) {
    c[k].i = (f * 7 + k) % n_bulk;
    c[k].j = (c[k].i + 1 + k) % n;
    c[k].point = vec(4, f, k, tag);
    c[k].force = vec(5, f, k, tag);
  }
  return c;
}

void expect_same(const Vec3& a, const Vec3& b) {
  for (int k = 0; k < 3; ++k) EXPECT_EQ(a[k], b[k]) << "component " << k << ": " << std::hexfloat << a[k] << " vs " << b[k];
}
// double -> float -> double. Through a volatile: GCC 12.2's SLP vectorizer (-O2 and up) drops the
// rounding when the three conversions of Vec3(static_cast<float>(a[0]), ...) are combined.
double to_float(double x) {
  volatile float f = static_cast<float>(x);
  return f;
}
Vec3 as_float(const Vec3& a) { return Vec3(to_float(a[0]), to_float(a[1]), to_float(a[2])); }

std::vector<Vec3> read_rows3(const h5::Group& root, const std::string& path, hsize_t first, hsize_t count) {
  std::vector<Vec3> out(count * (root.dataset(path).dims().size() == 3 ? root.dataset(path).dims()[1] : 1));
  if (!out.empty()) root.dataset(path).read_rows(first, count, out[0].data());
  return out;
}

// Records per chunk of a dataset of a closed file.
int chunk_records(const std::string& path, const std::string& dataset) {
  h5::File file = h5::File::open(path, h5::Access::Read);
  return static_cast<int>(file.root().series(dataset).chunk_records());
}

constexpr int kBulk = 5, kFixed = 3;
// Small chunks, so that a few frames cross chunk boundaries: 4 frames of per-particle values, 4
// contact rows.
const TrajectoryChunks kSmall{64, 4};

// One slot of the writer: a particle frame and (if the model writes contacts) a contact frame.
void write_slot(TrajectoryWriter& w, const Model& m, const State& s, const std::vector<ContactRecord>& contacts) {
  w.write_frame(Stream::Particles, s);
  if (m.output.contacts) w.write_frame(Stream::Contacts, s, contacts);
}

// Writes frames 0..counts.size()-1 (values tagged `tag`) to a new file, to the end of the run.
void write_frames(const std::string& path, const Model& m, const std::vector<int>& counts, int tag = 0,
                  const TrajectoryChunks& chunks = {}) {
  State s = make_state(kBulk, kFixed);
  auto w = TrajectoryWriter::create(path, m, s, chunks);
  for (int f = 0; f < static_cast<int>(counts.size()); ++f) {
    fill_state(s, f, tag);
    write_slot(*w, m, s, make_contacts(f, counts[f], kBulk, kBulk + kFixed, tag));
    EXPECT_EQ(w->frames(Stream::Particles), f + 1);
  }
  w->finish();
  EXPECT_EQ(w->frames_on_disk(Stream::Particles), static_cast<std::int64_t>(counts.size()));
}

// Expects frame f of the file to hold the values tagged `tag`, with `count` contacts.
void expect_frame(const std::string& path, const h5::Group& root, int f, int count, int tag, int n_bulk = kBulk) {
  SCOPED_TRACE("frame " + std::to_string(f) + ", tag " + std::to_string(tag));
  std::vector<Vec3> x = read_frame_positions(path, f);
  ASSERT_EQ(x.size(), static_cast<std::size_t>(n_bulk));
  std::vector<Vec3> v = read_rows3(root, "particles/bulk/velocity/value", f, 1);
  std::vector<Vec3> w = read_rows3(root, "particles/bulk/angular_velocity/value", f, 1);
  std::vector<double> q(4 * static_cast<std::size_t>(n_bulk));
  root.dataset("particles/bulk/orientation/value").read_rows(f, 1, q.data());
  for (int p = 0; p < n_bulk; ++p) {
    expect_same(x[p], vec(0, f, p, tag));
    expect_same(v[p], vec(1, f, p, tag));
    expect_same(w[p], vec(2, f, p, tag));
    for (int c = 0; c < 4; ++c)  // [w, x, y, z]
      EXPECT_EQ(q[static_cast<std::size_t>(p) * 4 + c], value(3, f, p, c, tag)) << "orientation";
  }
  for (const char* e : {"particles/bulk/position", "particles/bulk/velocity", "particles/bulk/angular_velocity",
                        "particles/bulk/orientation", "observables/wall_angle", "observables/wall_omega", "contacts"}) {
    EXPECT_EQ(root.group(e).read<std::int64_t>("step").at(f), 1000 + 10 * f) << e;
    EXPECT_EQ(root.group(e).read<double>("time").at(f), value(7, f, 0, 0, tag)) << e;
  }
  EXPECT_EQ(read_frame_step(path, Stream::Contacts, f), 1000 + 10 * f);
  EXPECT_EQ(root.read<double>("observables/wall_angle/value").at(f), value(6, f, 0, 0, tag));
  EXPECT_EQ(root.read<double>("observables/wall_omega/value").at(f), 0.2 + 0.125 * tag);
  std::vector<ContactRecord> c = read_frame_contacts(path, f);
  std::vector<ContactRecord> want = make_contacts(f, count, n_bulk, n_bulk + kFixed, tag);
  ASSERT_EQ(c.size(), want.size());
  for (std::size_t k = 0; k < c.size(); ++k) {
    EXPECT_EQ(c[k].i, want[k].i);
    EXPECT_EQ(c[k].j, want[k].j);
    expect_same(c[k].point, want[k].point);
    expect_same(c[k].force, want[k].force);
  }
}

TEST(Trajectory, WritesAndReadsBackEveryValueExactly) {
  for (const TrajectoryChunks& chunks : {TrajectoryChunks{}, kSmall}) {
    SCOPED_TRACE("rows per chunk " + std::to_string(chunks.rows));
    TempDir dir;
    const std::string path = dir / "t.h5";
    const Model m = make_model();
    const std::vector<int> counts{3, 0, 5, 1, 0, 0, 7, 2, 4};
    write_frames(path, m, counts, 0, chunks);

    TrajectoryInfo info = read_trajectory_info(path);
    EXPECT_EQ(info.version_major, 2);
    EXPECT_EQ(info.version_minor, 0);
    EXPECT_EQ(info.frames, 9);
    EXPECT_EQ(info.contact_frames, 9);
    EXPECT_EQ(info.track_frames, 0);
    EXPECT_EQ(info.n_bulk, kBulk);
    EXPECT_EQ(info.n_fixed, kFixed);
    EXPECT_EQ(info.scene_text, m.scene_text);

    h5::File file = h5::File::open(path, h5::Access::Read);
    h5::Group root = file.root();
    for (int f = 0; f < 9; ++f) expect_frame(path, root, f, counts[f], 0);
    EXPECT_EQ(root.read<std::int64_t>("contacts/offset"),
              (std::vector<std::int64_t>{0, 3, 3, 8, 9, 9, 9, 16, 18, 22}));
    EXPECT_EQ(root.dataset("contacts/i").dims(), (std::vector<hsize_t>{22}));
    EXPECT_EQ(root.dataset("contacts/point").dims(), (std::vector<hsize_t>{22, 3}));
    EXPECT_EQ(root.dataset("particles/bulk/position/value").dims(), (std::vector<hsize_t>{9, kBulk, 3}));
    EXPECT_EQ(root.dataset("particles/bulk/position/value").element_size(), 8u);
    EXPECT_EQ(root.group("contacts").attr<std::int32_t>("written"), 1);
    EXPECT_FALSE(root.exists("particles/tracks"));
  }
}

// Frames reach the file a chunk at a time: after frames 0..k the file holds the whole chunks of
// them, and each stream counts its own.
TEST(Trajectory, FramesReachTheFileInWholeChunks) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  State s = make_state(kBulk, kFixed);
  auto w = TrajectoryWriter::create(path, m, s, kSmall);
  const std::vector<int> counts{3, 0, 2, 0, 0, 1, 6};
  // Contact rows end at 3, 3, 5, 5, 5, 6, 12: the first chunk of 4 rows fills at frame 2, the next
  // two at frame 6; a frame counts when all its rows are in: frames 0 and 1, then all 7. The
  // particle values fill their 4-frame chunk at frame 3.
  const std::vector<std::int64_t> particles_on_disk{0, 0, 0, 4, 4, 4, 4}, contacts_on_disk{0, 0, 2, 2, 2, 2, 7};
  for (int f = 0; f < 7; ++f) {
    fill_state(s, f);
    write_slot(*w, m, s, make_contacts(f, counts[f], kBulk, kBulk + kFixed));
    EXPECT_EQ(w->frames_on_disk(Stream::Particles), particles_on_disk[f]) << f;
    EXPECT_EQ(w->frames_on_disk(Stream::Contacts), contacts_on_disk[f]) << f;
    // What a reader of the file on disk sees (a copy: HDF5 opens a file only once per process).
    fs::copy_file(path, dir / "copy.h5", fs::copy_options::overwrite_existing);
    const TrajectoryInfo info = read_trajectory_info(dir / "copy.h5");
    EXPECT_EQ(info.frames, particles_on_disk[f]) << f;
    EXPECT_EQ(info.contact_frames, contacts_on_disk[f]) << f;
  }
  const PendingFrames p = w->pending();
  EXPECT_EQ(p.streams[0].held, 3);
  EXPECT_EQ(p.streams[0].data_on_disk, 4);
  EXPECT_EQ(p.streams[1].held, 0);
  EXPECT_EQ(p.streams[1].data_on_disk, 12);
  w->finish();
  EXPECT_THROW(w->write_frame(Stream::Particles, s), std::logic_error);
  w.reset();
  EXPECT_EQ(read_trajectory_info(path).frames, 7);
  EXPECT_EQ(read_trajectory_info(path).contact_frames, 7);
}

TEST(Trajectory, HasH5mdStructureAndRunMetadata) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  Model m = make_model(Precision::Fixed);
  m.output.tracks_every = 3;
  m.output.contacts_every = 2;
  m.output.start = 10.0;
  m.output.contacts_start = 20.0;
  m.output.tracks_start = 5.0;
  m.output.end = 100.0;
  State s = make_state(kBulk, kFixed);
  s.stage_start_time = 1.5;
  TrajectoryWriter::create(path, m, s)->finish();
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();

  EXPECT_EQ(root.group("h5md").attr_vector<std::int32_t>("version"), (std::vector<std::int32_t>{1, 1}));
  EXPECT_EQ(root.group("h5md/author").attr_string("name"), "tumbler");
  EXPECT_EQ(root.group("h5md/creator").attr_string("name"), "tumbler-sim");
  EXPECT_FALSE(root.group("h5md/creator").attr_string("version").empty());
  for (const char* g : {"particles/bulk/box", "particles/wall/box", "particles/tracks/box"}) {
    h5::Group box = root.group(g);
    EXPECT_EQ(box.attr<std::int32_t>("dimension"), 3);
    EXPECT_EQ(box.attr_strings("boundary"), (std::vector<std::string>{"none", "periodic", "none"}));
    EXPECT_EQ(box.read<double>("edges"), (std::vector<double>{10.0, 2.0, 11.0}));
    EXPECT_EQ(box.read<double>("lo"), (std::vector<double>{-5.0, -1.0, -5.5}));
  }

  h5::Group t = root.group("tumbler");
  EXPECT_EQ(t.attr_vector<std::int32_t>("format_version"), (std::vector<std::int32_t>{2, 0}));
  EXPECT_EQ(t.attr<std::uint64_t>("seed"), 12345u);
  EXPECT_EQ(t.attr_string("scene_path"), "scenes/test.toml");
  EXPECT_EQ(t.attr_string("scene_kind"), "drum");
  EXPECT_EQ(t.read_string("scene_text"), m.scene_text);
  EXPECT_EQ(t.read_string("resolved_scene"), m.resolved_toml);
  EXPECT_EQ(t.attr<double>("dt"), 1e-4);
  EXPECT_EQ(t.attr_vector<double>("gravity"), (std::vector<double>{0.0, 0.0, -1.0}));
  EXPECT_EQ(t.attr_vector<double>("wall_centre"), (std::vector<double>{0.0, 0.0, 0.25}));
  EXPECT_EQ(t.attr<double>("wall_omega"), 0.2);
  EXPECT_EQ(t.attr<double>("drum_radius"), 4.5);
  EXPECT_EQ(t.attr<double>("output_interval"), 0.5);
  EXPECT_EQ(t.attr_string("precision"), "fixed");
  EXPECT_EQ(t.attr<std::int32_t>("decimals"), 3);
  // The streams' schedules in absolute times (run stage from t = 1.5).
  for (auto [g, interval, start] : {std::tuple{"particles/bulk", 0.5, 11.5}, std::tuple{"contacts", 1.0, 21.5},
                                    std::tuple{"particles/tracks", 1.5, 6.5}}) {
    EXPECT_EQ(root.group(g).attr<double>("interval"), interval) << g;
    EXPECT_EQ(root.group(g).attr<double>("start"), start) << g;
    EXPECT_EQ(root.group(g).attr<double>("end"), 101.5) << g;
  }

  h5::Group sp = root.group("tumbler/species");
  EXPECT_EQ(sp.read_strings("name"), (std::vector<std::string>{"glass", "wall"}));
  EXPECT_EQ(sp.read<std::int32_t>("shape"), (std::vector<std::int32_t>{0, 0}));
  EXPECT_EQ(sp.read<std::int32_t>("fixed"), (std::vector<std::int32_t>{0, 1}));
  EXPECT_EQ(sp.read<double>("radius"), (std::vector<double>{0.5, 0.25}));
  EXPECT_EQ(sp.read<double>("mass"), (std::vector<double>{1.0, 0.3}));
  EXPECT_EQ(sp.read<double>("inertia"), (std::vector<double>{0.1, 0.0075}));
  EXPECT_EQ(sp.read<double>("density"), (std::vector<double>{1.9098593171027443, 0.0}));
  std::vector<hsize_t> d;
  EXPECT_EQ(sp.read<double>("semi_axes", &d), (std::vector<double>{0.5, 0.5, 0.5, 0.25, 0.25, 0.25}));
  EXPECT_EQ(d, (std::vector<hsize_t>{2, 3}));
  EXPECT_EQ(sp.read<double>("inertia_principal", &d), (std::vector<double>{0.1, 0.1, 0.1, 0.0075, 0.0075, 0.0075}));
  EXPECT_EQ(sp.read<double>("exponents", &d), (std::vector<double>{2, 2, 2, 2}));

  EXPECT_EQ(root.read<std::int32_t>("particles/bulk/species"), (std::vector<std::int32_t>(kBulk, 0)));
  EXPECT_EQ(root.read<std::int32_t>("particles/tracks/species"), (std::vector<std::int32_t>(kBulk, 0)));
  EXPECT_EQ(root.read<double>("particles/bulk/mass"), (std::vector<double>(kBulk, 1.0)));
  EXPECT_EQ(root.read<double>("particles/bulk/radius"), (std::vector<double>(kBulk, 0.5)));
  EXPECT_EQ(root.read<std::int32_t>("particles/wall/species"), (std::vector<std::int32_t>(kFixed, 1)));
  EXPECT_EQ(root.read<double>("particles/wall/mass"), (std::vector<double>(kFixed, 0.3)));
  std::vector<Vec3> ref = read_rows3(root, "particles/wall/reference_position", 0, kFixed);
  for (int k = 0; k < kFixed; ++k) expect_same(ref[k], vec(3, 0, kBulk + k));
  EXPECT_FALSE(root.group("contacts").attr_string("description").empty());
}

TEST(Trajectory, SinglePrecisionValuesAreFloat32Rounded) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const std::vector<int> counts{2, 4};
  write_frames(path, make_model(Precision::Single), counts);
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  for (const char* d : {"particles/bulk/position/value", "particles/bulk/velocity/value",
                        "particles/bulk/angular_velocity/value", "particles/bulk/orientation/value",
                        "contacts/point", "contacts/force"})
    EXPECT_EQ(root.dataset(d).element_size(), 4u) << d;
  EXPECT_EQ(root.dataset("observables/wall_angle/value").element_size(), 8u);
  for (int f = 0; f < 2; ++f) {
    std::vector<Vec3> x = read_frame_positions(path, f);
    std::vector<Vec3> v = read_rows3(root, "particles/bulk/velocity/value", f, 1);
    int rounded = 0;
    for (int p = 0; p < kBulk; ++p) {
      expect_same(x[p], as_float(vec(0, f, p)));
      expect_same(v[p], as_float(vec(1, f, p)));
      rounded += x[p] != vec(0, f, p);
    }
    EXPECT_GT(rounded, 0);  // the rounding is real
    std::vector<ContactRecord> c = read_frame_contacts(path, f);
    ASSERT_EQ(c.size(), static_cast<std::size_t>(counts[f]));
    for (int k = 0; k < counts[f]; ++k) {
      expect_same(c[k].point, as_float(vec(4, f, k)));
      expect_same(c[k].force, as_float(vec(5, f, k)));
    }
    EXPECT_EQ(root.read<double>("observables/wall_angle/value").at(f), value(6, f, 0, 0));
  }
}

// Precision::Fixed keeps `decimals` decimal places: every value within 10^-decimals of the one
// given (HDF5's scale-offset rounds value and chunk minimum separately: docs/trajectory-format.md),
// the ids, steps and times exact; and the file is smaller than at full precision.
TEST(Trajectory, FixedPrecisionKeepsItsDecimals) {
  TempDir dir;
  const std::string full = dir / "full.h5", fixed = dir / "fixed.h5";
  std::vector<int> counts(40, 30);
  // Values of a drum's size (|x| < 20) with random mantissas, as DEM data have.
  auto drum_like = [](double v) { return std::fmod(v * 0.618033988749895, 20.0); };
  for (const auto& [path, precision] : {std::pair{full, Precision::Double}, std::pair{fixed, Precision::Fixed}}) {
    const Model m = make_model(precision);
    State s = make_state(200, kFixed);
    auto w = TrajectoryWriter::create(path, m, s);
    for (int f = 0; f < 40; ++f) {
      fill_state(s, f);
      for (auto* a : {&s.x, &s.v, &s.w})
        for (Vec3& x : *a) x = x.unaryExpr(drum_like);
      std::vector<ContactRecord> c = make_contacts(f, counts[f], 200, 200 + kFixed);
      for (ContactRecord& r : c) r.point = r.point.unaryExpr(drum_like), r.force = r.force.unaryExpr(drum_like);
      write_slot(*w, m, s, c);
    }
    w->finish();
  }
  h5::File a = h5::File::open(full, h5::Access::Read), b = h5::File::open(fixed, h5::Access::Read);
  for (const char* d : {"particles/bulk/position/value", "particles/bulk/velocity/value", "contacts/point", "contacts/force"}) {
    const std::vector<double> x = a.root().read<double>(d), y = b.root().read<double>(d);
    ASSERT_EQ(x.size(), y.size());
    double worst = 0;
    int changed = 0;
    for (std::size_t k = 0; k < x.size(); ++k) {
      worst = std::max(worst, std::abs(x[k] - y[k]));
      changed += x[k] != y[k];
    }
    EXPECT_LE(worst, 0.5e-3 * (1 + 1e-9)) << d;  // rounded to nearest (the chunks are encoded by scale_offset.hpp)
    EXPECT_GT(changed, static_cast<int>(x.size() / 2)) << d << ": the rounding is real";
  }
  for (const char* d : {"contacts/i", "contacts/j"})
    EXPECT_EQ(a.root().read<std::int32_t>(d), b.root().read<std::int32_t>(d)) << d;
  for (const char* d : {"contacts/offset", "contacts/step", "particles/bulk/position/step"})
    EXPECT_EQ(a.root().read<std::int64_t>(d), b.root().read<std::int64_t>(d)) << d;
  EXPECT_EQ(a.root().read<double>("particles/bulk/position/time"), b.root().read<double>("particles/bulk/position/time"));
  EXPECT_LT(fs::file_size(fixed), fs::file_size(full) / 2);
}

// The writer encodes the chunks of a fixed-precision dataset itself (scale_offset.hpp); HDF5's own
// decoder must read them back as the values rounded to the decimals: random values, a constant
// chunk, ranges whose count of steps is just below and at a power of two (the bit width's edge,
// and the all-ones code the decoder reserves for the fill value), and chunks stored whole (a NaN,
// an infinity, a range too wide for 53 bits).
TEST(Trajectory, ScaleOffsetChunksDecodeThroughHdf5) {
  TempDir dir;
  const std::string path = dir / "so.h5";
  constexpr hsize_t kChunk = 1000;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> uniform(-15.0, 15.0);
  std::vector<std::vector<double>> cases;
  cases.emplace_back(kChunk);
  for (double& x : cases.back()) x = uniform(rng);
  cases.emplace_back(kChunk, -3.25);
  for (const double top : {0.006, 0.007, 0.0074, 0.015}) {  // 6, 7 (q_max + 1 = 8), 7, 15 steps
    cases.emplace_back(kChunk);
    for (hsize_t k = 0; k < kChunk; ++k) cases.back()[k] = 2.5 + top * static_cast<double>(k % 2);
  }
  cases.emplace_back(cases[0]), cases.back()[17] = std::numeric_limits<double>::quiet_NaN();
  cases.emplace_back(cases[0]), cases.back()[3] = -std::numeric_limits<double>::infinity();
  cases.emplace_back(cases[0]), cases.back()[999] = 1e30;
  {
    h5::File f = h5::File::create(path);
    h5::Group root = f.root();
    h5::Series s = root.create_series("x", {h5::TypeOf<double>::file(), {}, kChunk, h5::SeriesSpec::Filter::FixedDecimals, 3});
    std::vector<unsigned char> encoded;
    for (const auto& c : cases) {
      h5::encode_scale_offset(c.data(), kChunk, 3, encoded);
      s.append_encoded_chunk(encoded, kChunk);
    }
  }
  h5::File f = h5::File::open(path, h5::Access::Read);
  const std::vector<double> back = f.root().read<double>("x");
  ASSERT_EQ(back.size(), cases.size() * kChunk);
  for (std::size_t c = 0; c < cases.size(); ++c) {
    SCOPED_TRACE("case " + std::to_string(c));
    const bool whole = c >= 6;
    for (hsize_t k = 0; k < kChunk; ++k) {
      const double want = cases[c][k], got = back[c * kChunk + k];
      if (whole) {
        EXPECT_TRUE(std::memcmp(&want, &got, sizeof want) == 0) << k << ": " << want << " stored whole, read " << got;
      } else {
        EXPECT_LE(std::abs(got - want), 0.5e-3 * (1 + 1e-9)) << k;
        EXPECT_NEAR(got * 1e3, std::round(got * 1e3), 1e-9) << k << ": not the nearest multiple of 10^-3";
      }
    }
  }
}

TEST(Trajectory, ContactsOffLeaveTheContactStreamEmpty) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  write_frames(path, make_model(Precision::Double, /*contacts=*/false), {3, 1, 2});
  EXPECT_EQ(read_trajectory_info(path).frames, 3);
  EXPECT_EQ(read_trajectory_info(path).contact_frames, 0);
  EXPECT_THROW(read_frame_contacts(path, 0), std::out_of_range);
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group c = file.root().group("contacts");
  EXPECT_EQ(c.attr<std::int32_t>("written"), 0);
  EXPECT_EQ(c.read<std::int64_t>("offset"), (std::vector<std::int64_t>{0}));
  EXPECT_EQ(c.dataset("i").dims(), (std::vector<hsize_t>{0}));
  EXPECT_EQ(c.dataset("force").dims(), (std::vector<hsize_t>{0, 3}));
}

TEST(Trajectory, TrackStreamHoldsPositionsOnItsOwnFrames) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  Model m = make_model();
  m.output.tracks_every = 2;
  State s = make_state(kBulk, kFixed);
  auto w = TrajectoryWriter::create(path, m, s, kSmall);
  for (int f = 0; f < 11; ++f) {
    fill_state(s, f);
    w->write_frame(Stream::Particles, s);
    if (f % 2 == 0) w->write_frame(Stream::Tracks, s);
  }
  w->finish();
  w.reset();
  const TrajectoryInfo info = read_trajectory_info(path);
  EXPECT_EQ(info.frames, 11);
  EXPECT_EQ(info.track_frames, 6);
  EXPECT_EQ(info.contact_frames, 0);
  for (int t = 0; t < 6; ++t) {
    EXPECT_EQ(read_frame_step(path, Stream::Tracks, t), 1000 + 20 * t);
    const std::vector<Vec3> x = read_frame_positions(path, t, /*tracks=*/true);
    ASSERT_EQ(x.size(), static_cast<std::size_t>(kBulk));
    for (int p = 0; p < kBulk; ++p) expect_same(x[p], vec(0, 2 * t, p));
  }
}

// The per-frame datasets of each stream of schema 2.0, as the format document lists them.
const std::vector<std::string> kParticleFrame = {
    "particles/bulk/position/step",          "particles/bulk/position/time",
    "particles/bulk/position/value",         "particles/bulk/velocity/step",
    "particles/bulk/velocity/time",          "particles/bulk/velocity/value",
    "particles/bulk/angular_velocity/step",  "particles/bulk/angular_velocity/time",
    "particles/bulk/angular_velocity/value", "particles/bulk/orientation/step",
    "particles/bulk/orientation/time",       "particles/bulk/orientation/value",
    "observables/wall_angle/step",           "observables/wall_angle/time",
    "observables/wall_angle/value",          "observables/wall_omega/step",
    "observables/wall_omega/time",           "observables/wall_omega/value"};
const std::vector<std::string> kContactFrame = {"contacts/step", "contacts/time", "contacts/offset"};
const std::vector<std::string> kContactRows = {"contacts/i", "contacts/j", "contacts/point", "contacts/force"};

// Appends one record to a dataset by hand (offset: two more rows).
void append_record(const h5::Group& root, const std::string& name) {
  h5::Series s = root.series(name, h5::ChunkCache::WriteThrough);
  std::vector<hsize_t> d = s.dims();
  hsize_t n = 1;
  for (std::size_t k = 1; k < d.size(); ++k) n *= d[k];
  if (name == "contacts/offset") {
    s.append(s.read_all<std::int64_t>().back() + 2);
  } else {
    std::vector<double> rec(n, 42.0);
    s.append(rec.data(), 1);
  }
}

TEST(Trajectory, CompleteFramesAreTheMinimumOverEachStreamsDatasets) {
  TempDir dir;
  const std::string base = dir / "base.h5";
  write_frames(base, make_model(), {2, 3, 1});
  ASSERT_EQ(read_trajectory_info(base).frames, 3);
  std::vector<std::string> all = kParticleFrame;
  all.insert(all.end(), kContactFrame.begin(), kContactFrame.end());
  for (const std::string& missing : all) {
    SCOPED_TRACE("not extended: " + missing);
    const std::string path = dir / "partial.h5";
    fs::copy_file(base, path, fs::copy_options::overwrite_existing);
    {
      h5::File f = h5::File::open(path, h5::Access::ReadWrite);
      h5::Group root = f.root();
      for (const std::string& name : all)
        if (name != missing) append_record(root, name);
      for (const std::string& name : kContactRows)
        for (int r = 0; r < 2; ++r) append_record(root, name);
    }
    const TrajectoryInfo info = read_trajectory_info(path);
    const bool particle = std::find(kParticleFrame.begin(), kParticleFrame.end(), missing) != kParticleFrame.end();
    EXPECT_EQ(info.frames, particle ? 3 : 4);
    EXPECT_EQ(info.contact_frames, particle ? 4 : 3);
  }
  // A contact frame whose rows are not all there does not count (the rows run ahead of the index
  // in a file being written, never behind it).
  {
    h5::File f = h5::File::open(base, h5::Access::ReadWrite);
    h5::Group root = f.root();
    for (const std::string& name : all) append_record(root, name);
    for (const std::string& name : kContactRows) append_record(root, name);  // one row of two
  }
  EXPECT_EQ(read_trajectory_info(base).frames, 4);
  EXPECT_EQ(read_trajectory_info(base).contact_frames, 3);
}

// What a kill during the metadata part of H5Fflush can leave: every extent grown, but the newest
// frame's chunks not in the chunk index (it reads as the fill value, silently). Such a frame must
// not count. (A frame inside chunks already indexed is safe: its values were written before the
// flush began.)
TEST(Trajectory, FrameWhoseChunksAreNotIndexedIsIncomplete) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  // n frames fill the first chunk of the particle values: frame n needs a new one.
  write_frames(path, m, std::vector<int>(4, 1), 0, kSmall);
  ASSERT_EQ(chunk_records(path, "particles/bulk/position/value"), 4);
  {
    h5::File f = h5::File::open(path, h5::Access::ReadWrite);
    h5::Group root = f.root();
    for (const std::string& name : kParticleFrame) {
      h5::Series s = root.series(name);
      s.resize(s.size() + 1);  // extent only: no data, so the new chunks stay unallocated
    }
  }
  EXPECT_EQ(read_trajectory_info(path).frames, 4);
  h5::File f = h5::File::open(path, h5::Access::Read);
  EXPECT_EQ(f.root().dataset("particles/bulk/position/value").dims().at(0), 5u);
}

// A resumed run cuts the file to what its checkpoint recorded and writes the frames the
// checkpoint held: the file is then the one an uninterrupted run writes.
TEST(Trajectory, ReopenTruncatesAndAppends) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  const std::vector<int> counts{4, 2, 0, 3, 2, 6, 1, 0, 5, 3};
  State s = make_state(kBulk, kFixed);
  PendingFrames at5;
  {
    auto w = TrajectoryWriter::create(path, m, s, kSmall);
    for (int f = 0; f < 10; ++f) {
      if (f == 5) at5 = w->pending();  // a checkpoint before frame 5
      fill_state(s, f, f < 5 ? 0 : 2);  // after it, frames the resumed run must replace
      write_slot(*w, m, s, make_contacts(f, f < 5 ? counts[f] : 1, kBulk, kBulk + kFixed, f < 5 ? 0 : 2));
    }
    w->finish();
  }
  ASSERT_EQ(at5.streams[0].frames_on_disk, 4);
  ASSERT_EQ(at5.streams[0].held, 1);
  {
    auto w = TrajectoryWriter::reopen(path, m, at5, kSmall);
    EXPECT_EQ(w->frames(Stream::Particles), 5);
    EXPECT_EQ(w->frames(Stream::Contacts), 5);
    for (int f = 5; f < 10; ++f) {
      fill_state(s, f, 1);
      write_slot(*w, m, s, make_contacts(f, counts[f], kBulk, kBulk + kFixed, 1));
    }
    w->finish();
  }
  EXPECT_EQ(read_trajectory_info(path).frames, 10);
  EXPECT_EQ(read_trajectory_info(path).contact_frames, 10);
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  EXPECT_EQ(root.read<std::int64_t>("contacts/offset"),
            (std::vector<std::int64_t>{0, 4, 6, 6, 9, 11, 17, 18, 18, 23, 26}));
  for (const std::string& rows : kContactRows) EXPECT_EQ(root.dataset(rows).dims().at(0), 26u) << rows;
  for (const std::string& name : kParticleFrame) EXPECT_EQ(root.dataset(name).dims().at(0), 10u) << name;
  for (int f = 0; f < 10; ++f) expect_frame(path, root, f, counts[f], f < 5 ? 0 : 1);
}

// The end-of-allocation address in the superblock (version 0 or 1, 8-byte addresses): the last
// thing a flush writes.
std::size_t end_field(const std::vector<char>& superblock) { return superblock.at(8) == 0 ? 40 : 44; }
std::uint64_t recorded_end(const std::vector<char>& superblock) {
  std::uint64_t v = 0;
  std::memcpy(&v, superblock.data() + end_field(superblock), sizeof v);
  return v;
}
void set_recorded_end(std::vector<char>& superblock, std::uint64_t v) {
  std::memcpy(superblock.data() + end_field(superblock), &v, sizeof v);
}
std::vector<char> read_superblock(const std::string& path) {
  std::vector<char> sb(64);
  std::ifstream(path, std::ios::binary).read(sb.data(), static_cast<std::streamsize>(sb.size()));
  return sb;
}

// A kill inside the metadata part of a flush, after everything but the superblock was written:
// the file then records an end that the newest chunks lie beyond. Readers must stop before those
// frames; resuming must still work (the file is rebuilt, since pruning chunks beyond the recorded
// end would corrupt HDF5's free-space bookkeeping).
TEST(Trajectory, ReadsAndResumesAFileKilledInsideAFlush) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  const int nb = 300;
  State s = make_state(nb, kFixed);
  std::uint64_t end_at_4 = 0;
  PendingFrames at4;
  {
    auto w = TrajectoryWriter::create(path, m, s, kSmall);
    for (int f = 0; f < 8; ++f) {
      if (f == 4) {  // the first chunk of 4 frames is in the file, and nothing after it
        at4 = w->pending();
        end_at_4 = recorded_end(read_superblock(path));
        ASSERT_EQ(end_at_4, fs::file_size(path));  // sanity: the field is the end
      }
      fill_state(s, f);
      write_slot(*w, m, s, make_contacts(f, 1, nb, nb + kFixed));
    }
  }  // not finished: frames 4-7 are the second chunk, flushed at frame 7
  ASSERT_EQ(at4.streams[0].frames_on_disk, 4);
  ASSERT_EQ(at4.streams[1].frames_on_disk, 4);
  std::vector<char> sb = read_superblock(path);
  ASSERT_GT(recorded_end(sb), end_at_4);
  set_recorded_end(sb, end_at_4);
  std::fstream(path, std::ios::binary | std::ios::in | std::ios::out).write(sb.data(), 64);

  EXPECT_EQ(read_trajectory_info(path).frames, 4);
  EXPECT_EQ(read_trajectory_info(path).contact_frames, 4);
  for (int f = 0; f < 4; ++f) expect_same(read_frame_positions(path, f).at(nb - 1), vec(0, f, nb - 1));

  {
    auto w = TrajectoryWriter::reopen(path, m, at4, kSmall);
    EXPECT_EQ(w->frames(Stream::Particles), 4);
    for (int f = 4; f < 6; ++f) {
      fill_state(s, f, /*tag=*/1);
      write_slot(*w, m, s, make_contacts(f, 2, nb, nb + kFixed, 1));
    }
    w->finish();
  }
  EXPECT_FALSE(fs::exists(path + ".rebuild"));
  EXPECT_EQ(read_trajectory_info(path).frames, 6);
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  EXPECT_EQ(root.read<std::int64_t>("contacts/offset"), (std::vector<std::int64_t>{0, 1, 2, 3, 4, 6, 8}));
  for (int f = 0; f < 6; ++f) expect_frame(path, root, f, f < 4 ? 1 : 2, f < 4 ? 0 : 1, nb);
  EXPECT_EQ(root.read_string("tumbler/scene_text"), m.scene_text);  // copied by the rebuild
  std::vector<Vec3> ref = read_rows3(root, "particles/wall/reference_position", 0, kFixed);
  expect_same(ref.back(), vec(3, 0, nb + kFixed - 1));
}

TEST(Trajectory, ReopenRefusesFramesItDoesNotHave) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  write_frames(path, m, {1, 1, 1, 1, 1}, 0, kSmall);
  PendingFrames at4;
  {  // what a checkpoint after the first chunk records (before the final partial chunk)
    State s = make_state(kBulk, kFixed);
    auto w = TrajectoryWriter::create(dir / "other.h5", m, s, kSmall);
    for (int f = 0; f < 4; ++f) fill_state(s, f), write_slot(*w, m, s, make_contacts(f, 1, kBulk, kBulk + kFixed));
    at4 = w->pending();
  }
  PendingFrames beyond = at4;
  beyond.streams[0].frames_on_disk = 8;
  EXPECT_THROW(TrajectoryWriter::reopen(path, m, beyond, kSmall), std::runtime_error);
  PendingFrames unaligned = at4;
  unaligned.streams[0].frames_on_disk = unaligned.streams[0].data_on_disk = 3;  // inside a chunk
  EXPECT_THROW(TrajectoryWriter::reopen(path, m, unaligned, kSmall), std::runtime_error);
  EXPECT_THROW(TrajectoryWriter::reopen(path, make_model(Precision::Double, false), at4, kSmall), std::runtime_error);
  EXPECT_THROW(TrajectoryWriter::reopen(path, make_model(Precision::Single), at4, kSmall), std::runtime_error);
  Model with_tracks = m;
  with_tracks.output.tracks_every = 1;
  EXPECT_THROW(TrajectoryWriter::reopen(path, with_tracks, at4, kSmall), std::runtime_error);
  EXPECT_EQ(read_trajectory_info(path).frames, 5);  // refused reopens change nothing
  auto w = TrajectoryWriter::reopen(path, m, at4, kSmall);
  EXPECT_EQ(w->frames(Stream::Particles), 4);
}

// Expects `f` to throw a std::exception whose message contains `needle`.
template <class F>
void expect_error_naming(F f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one naming " << needle;
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Trajectory, ErrorsNameTheFile) {
  TempDir dir;
  const std::string missing = dir / "missing.h5";
  expect_error_naming([&] { read_trajectory_info(missing); }, missing);
  expect_error_naming([&] { TrajectoryWriter::reopen(missing, make_model(), PendingFrames{}); }, missing);
  const std::string text = dir / "not-hdf5.h5";
  std::ofstream(text) << "this is not an HDF5 file\n";
  expect_error_naming([&] { read_trajectory_info(text); }, text);
  const std::string path = dir / "t.h5";
  write_frames(path, make_model(), {1, 2});
  expect_error_naming([&] { read_frame_positions(path, 2); }, path);
  expect_error_naming([&] { read_frame_contacts(path, -1); }, path);
  expect_error_naming([&] { TrajectoryWriter::create(dir / "no/such/dir/t.h5", make_model(), make_state(2, 1)); },
                      "no/such/dir/t.h5");
  h5::File f = h5::File::open(path, h5::Access::Read);
  expect_error_naming([&] { f.root().dataset("particles/bulk/nothing"); }, "/particles/bulk/nothing");
}

// ---- SIGKILL ---------------------------------------------------------------------------------

constexpr int kKillBulk = 2000, kKillFixed = 100;
int kill_contacts(int f) { return f % 5 == 3 ? 0 : 3500 + (f * 377) % 1000; }
std::vector<ContactRecord> kill_frame_contacts(int f) {
  return make_contacts(f, kill_contacts(f), kKillBulk, kKillBulk + kKillFixed);
}

// What the kill writers below write: frame-major positions and all frames' contacts in order,
// built once and extended as needed.
struct KillFrames {
  std::vector<Vec3> x;
  std::vector<ContactRecord> contacts;
  std::vector<std::int64_t> offset{0};
  int frames = 0;
};
const KillFrames& kill_frames(int frames) {
  static KillFrames k;
  for (; k.frames < frames; ++k.frames) {
    for (int p = 0; p < kKillBulk; ++p) k.x.push_back(vec(0, k.frames, p));
    const std::vector<ContactRecord> c = kill_frame_contacts(k.frames);
    k.contacts.insert(k.contacts.end(), c.begin(), c.end());
    k.offset.push_back(static_cast<std::int64_t>(k.contacts.size()));
  }
  return k;
}
bool same(const ContactRecord& a, const ContactRecord& b) {
  return a.i == b.i && a.j == b.j && a.point == b.point && a.force == b.force;
}

// Bounds on the complete frames of the particle and contact streams.
struct Bounds {
  std::int64_t lo[2], hi[2];
};

// Checks a file written by the kill writers below: complete frames of each stream within the
// bounds, each holding exactly what was written (all of them read at once, a sample through the
// public readers). Returns the complete particle and contact frames.
std::array<std::int64_t, 2> check_killed_file(const std::string& path, const Bounds& b) {
  const TrajectoryInfo info = read_trajectory_info(path);
  const std::array<std::int64_t, 2> n{info.frames, info.contact_frames};
  for (int k = 0; k < 2; ++k) {
    EXPECT_GE(n[k], b.lo[k]) << kStreamNames[k] << " frames the writer had finished are lost";
    EXPECT_LE(n[k], b.hi[k]) << kStreamNames[k];
  }
  EXPECT_EQ(info.n_bulk, kKillBulk);
  const auto fp = static_cast<std::size_t>(n[0]), fc = static_cast<std::size_t>(n[1]);
  const KillFrames& want = kill_frames(static_cast<int>(std::max(fp, fc)));
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  // Only the complete frames' records: a later one may lie beyond the end the file records.
  std::vector<std::int64_t> step(fp);
  if (fp > 0) root.dataset("particles/bulk/position/step").read_rows(0, fp, step.data());
  for (std::size_t f = 0; f < fp; ++f) EXPECT_EQ(step[f], 1000 + 10 * static_cast<std::int64_t>(f));
  const std::vector<Vec3> x = read_rows3(root, "particles/bulk/position/value", 0, fp);
  auto bad_x = std::mismatch(x.begin(), x.end(), want.x.begin());
  if (bad_x.first != x.end()) {
    const auto at = bad_x.first - x.begin();
    ADD_FAILURE() << "frame " << at / kKillBulk << " particle " << at % kKillBulk;
    return n;
  }
  std::vector<std::int64_t> offset(fc + 1);
  root.dataset("contacts/offset").read_rows(0, fc + 1, offset.data());
  if (!std::equal(offset.begin(), offset.end(), want.offset.begin())) {
    ADD_FAILURE() << "contact offsets differ";
    return n;
  }
  const auto rows = static_cast<std::size_t>(offset[fc]);
  std::vector<std::int32_t> i(rows), j(rows);
  if (rows > 0) {
    root.dataset("contacts/i").read_rows(0, rows, i.data());
    root.dataset("contacts/j").read_rows(0, rows, j.data());
  }
  const std::vector<Vec3> point = read_rows3(root, "contacts/point", 0, rows);
  const std::vector<Vec3> force = read_rows3(root, "contacts/force", 0, rows);
  for (std::size_t r = 0; r < rows; ++r)
    if (!same(ContactRecord{i[r], j[r], point[r], force[r]}, want.contacts[r])) {
      const auto f = std::upper_bound(offset.begin(), offset.end(), static_cast<std::int64_t>(r)) - offset.begin() - 1;
      ADD_FAILURE() << "frame " << f << " contact " << static_cast<std::int64_t>(r) - offset[f];
      return n;
    }
  for (std::size_t f : {std::size_t{0}, fp / 2, fp - 1}) {  // the public readers agree
    if (f >= fp) continue;
    const std::vector<Vec3> xp = read_frame_positions(path, static_cast<std::int64_t>(f));
    EXPECT_TRUE(std::equal(xp.begin(), xp.end(), want.x.begin() + static_cast<std::ptrdiff_t>(f * kKillBulk)))
        << "frame " << f;
  }
  for (std::size_t f : {std::size_t{0}, fc / 2, fc - 1}) {
    if (f >= fc) continue;
    const std::vector<ContactRecord> c = read_frame_contacts(path, static_cast<std::int64_t>(f));
    EXPECT_TRUE(std::equal(c.begin(), c.end(), want.contacts.begin() + offset[f], want.contacts.begin() + offset[f + 1], same))
        << "frame " << f;
  }
  return n;
}

// What the kill writer has done, in memory shared with the test: per stream the frames in the
// file after its last completed flush and before it, and the slots handed over.
struct KillProgress {
  std::atomic<std::int64_t> last[2], before[2], handed;
};

[[noreturn]] void write_until_killed(const std::string& path, int ready_fd, KillProgress* progress) {
  try {
    const Model m = make_model();
    State s = make_state(kKillBulk, kKillFixed);
    auto w = TrajectoryWriter::create(path, m, s);
    for (int f = 0;; ++f) {
      fill_state(s, f);
      progress->handed.store(f + 1);
      write_slot(*w, m, s, kill_frame_contacts(f));
      bool first = false;
      for (int k = 0; k < 2; ++k) {
        const std::int64_t now = w->frames_on_disk(static_cast<Stream>(k));
        if (now == progress->last[k].load()) continue;
        first = first || progress->last[k].load() == 0;
        progress->before[k].store(progress->last[k].load());
        progress->last[k].store(now);
      }
      if (first && progress->last[0].load() > 0 && progress->last[1].load() > 0)
        if (write(ready_fd, "r", 1) != 1) _exit(4);
    }
  } catch (...) {
    _exit(3);
  }
}

TEST(Trajectory, SurvivesSigkillAtRandomMoments) {
  TempDir dir;
  std::random_device rd;
  std::mt19937 rng(rd());
  std::uniform_int_distribution<int> delay_ms(50, 300);
  auto* progress = static_cast<KillProgress*>(
      mmap(nullptr, sizeof(KillProgress), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0));
  ASSERT_NE(progress, MAP_FAILED);
  for (int rep = 0; rep < 5; ++rep) {
    const int delay = delay_ms(rng);
    SCOPED_TRACE("repeat " + std::to_string(rep) + ", kill after " + std::to_string(delay) + " ms");
    const std::string path = dir / ("kill" + std::to_string(rep) + ".h5");
    new (progress) KillProgress{};
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      close(fds[0]);
      write_until_killed(path, fds[1], progress);
    }
    close(fds[1]);
    pollfd pfd{fds[0], POLLIN, 0};
    char byte = 0;
    const bool ready = poll(&pfd, 1, 60000) == 1 && read(fds[0], &byte, 1) == 1;
    close(fds[0]);
    if (ready) std::this_thread::sleep_for(std::chrono::milliseconds(delay));
    kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(ready) << "the writer did not finish its first chunks (exit status " << status << ")";
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "status " << status;
    // Frames are lost only if the kill hit the flush of a chunk-index node split (rare, see
    // trajectory.cpp); then the last flushed chunk goes. The slot being handed over may count.
    const std::int64_t handed = progress->handed.load();
    const Bounds b{{progress->before[0].load(), progress->before[1].load()}, {handed, handed}};
    const std::array<std::int64_t, 2> n = check_killed_file(path, b);
    std::printf("[ kill %d ] after %3d ms: %lld slots handed over, %lld particle and %lld contact frames in the file\n",
                rep, delay, static_cast<long long>(handed), static_cast<long long>(n[0]), static_cast<long long>(n[1]));
  }
  munmap(progress, sizeof(KillProgress));
}

// The slots below are written with the recorder on; then, on a copy of the file as it was before
// the slot, its writes are replayed one by one. After every write, and inside every write at each
// page boundary (where a kill interrupts a long write: the kernel copies a write page by page and
// checks for a fatal signal before each; not inside writes of more than kMaxProbedWrite bytes),
// the copy must hold every frame in the file before and no wrong value. The slots probed: those whose frames complete a chunk of particle values (the
// first and third) or of contact rows (the first two), found from the file's own chunking.
constexpr std::size_t kMaxProbedWrite = 64 * 1024;
TEST(Trajectory, NoKillPointInsideAFrameLosesAFinishedFrame) {
  TempDir dir;
  const std::string path = dir / "t.h5", copy = dir / "copy.h5";
  const Model m = make_model();
  State s = make_state(kKillBulk, kKillFixed);
  TrajectoryWriter::create(path, m, s);  // closed at once, to read its chunking
  const int frames = chunk_records(path, "particles/bulk/position/value");
  ASSERT_EQ(frames, chunk_records(path, "particles/bulk/orientation/value"));
  std::vector<int> probe{frames - 1, 3 * frames - 1};
  const int rows = chunk_records(path, "contacts/i");
  std::int64_t row = 0;
  for (int f = 0, chunk = 1; chunk <= 2; ++f) {
    row += kill_contacts(f);
    if (row >= chunk * rows) probe.push_back(f), ++chunk;
  }
  std::sort(probe.begin(), probe.end());
  ASSERT_LE(probe.back(), 200);
  auto w = TrajectoryWriter::create(path, m, s);
  Recorder& rec = recorder();
  for (int f = 0; f <= probe.back(); ++f) {
    fill_state(s, f);
    const bool probed = std::find(probe.begin(), probe.end(), f) != probe.end();
    if (!probed) {
      write_slot(*w, m, s, kill_frame_contacts(f));
      continue;
    }
    SCOPED_TRACE("slot " + std::to_string(f));
    const Bounds before{{w->frames_on_disk(Stream::Particles), w->frames_on_disk(Stream::Contacts)},
                        {w->frames_on_disk(Stream::Particles), w->frames_on_disk(Stream::Contacts)}};
    fs::copy_file(path, copy, fs::copy_options::overwrite_existing);
    rec.ops.clear();
    rec.armed = true;
    write_slot(*w, m, s, kill_frame_contacts(f));
    rec.armed = false;
    const Bounds after{{w->frames_on_disk(Stream::Particles), w->frames_on_disk(Stream::Contacts)},
                       {w->frames_on_disk(Stream::Particles), w->frames_on_disk(Stream::Contacts)}};
    ASSERT_TRUE(after.lo[0] > before.lo[0] || after.lo[1] > before.lo[1]) << "the slot filled no chunk";
    ASSERT_FALSE(rec.ops.empty()) << "no write recorded: the library no longer writes through pwrite";
    const Bounds during{{before.lo[0], before.lo[1]}, {after.hi[0], after.hi[1]}};
    const int fd = open(copy.c_str(), O_RDWR);
    ASSERT_GE(fd, 0);
    auto write_part = [&](const FileOp& op, std::size_t bytes) {
      if (op.truncate) return syscall(SYS_ftruncate, fd, op.offset) == 0;
      return static_cast<std::size_t>(syscall(SYS_pwrite64, fd, op.bytes.data(), bytes, op.offset)) == bytes;
    };
    int kill_points = 0;
    for (const FileOp& op : rec.ops) {
      const std::array<std::int64_t, 2> n = check_killed_file(copy, during);
      ++kill_points;
      if (::testing::Test::HasFailure()) {
        ADD_FAILURE() << "killed before a write of " << op.bytes.size() << " bytes at " << op.offset << ": " << n[0]
                      << " particle and " << n[1] << " contact frames";
        break;
      }
      // Inside every write but the big ones: those are compressed data chunks, written to space
      // beyond the end the file records (nothing on disk refers to it before the flush), and a
      // check at each of their hundreds of pages would make the test minutes long.
      const off_t end = op.offset + static_cast<off_t>(op.bytes.size());
      const bool inside = !op.truncate && op.bytes.size() <= kMaxProbedWrite;
      for (off_t page = (op.offset / 4096 + 1) * 4096; inside && page < end; page += 4096) {
        ASSERT_TRUE(write_part(op, static_cast<std::size_t>(page - op.offset)));
        check_killed_file(copy, during);
        ++kill_points;
        if (::testing::Test::HasFailure()) {
          ADD_FAILURE() << "killed inside a write of " << op.bytes.size() << " bytes at " << op.offset
                        << ", after its first " << page - op.offset << " bytes";
          break;
        }
      }
      if (::testing::Test::HasFailure()) break;
      ASSERT_TRUE(write_part(op, op.bytes.size()));
    }
    close(fd);
    ASSERT_FALSE(::testing::Test::HasFailure());
    // The record is complete: the replayed copy is the writer's file, byte for byte.
    std::ifstream a(path, std::ios::binary), b(copy, std::ios::binary);
    ASSERT_TRUE(std::equal(std::istreambuf_iterator<char>(a), std::istreambuf_iterator<char>(),
                           std::istreambuf_iterator<char>(b), std::istreambuf_iterator<char>()))
        << "the replayed writes do not give the writer's file";
    check_killed_file(copy, after);
    std::printf("[ slot %3d ] %zu writes, %d kill points\n", f, rec.ops.size(), kill_points);
  }
}

}  // namespace
}  // namespace tumbler
