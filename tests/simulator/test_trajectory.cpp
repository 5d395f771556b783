// Tests of the trajectory file (trajectory.hpp, docs/trajectory-format.md).
//
// Every expectation is computed independently of the writer: frames are built from a
// deterministic function of (quantity, frame, particle, component), contact counts per frame are
// listed by hand and the offsets expected from them are written out literally; structure is
// checked by reading the HDF5 objects directly through h5.hpp. The SIGKILL test forks a child that
// writes frames forever, kills it at a random moment and checks that the file opens and that
// every complete frame holds exactly what the child wrote (and that no frame the child finished
// is lost).
#include "h5.hpp"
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
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstring>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <thread>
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

Model make_model(bool single = false, bool contacts = true) {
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
  m.output.contacts = contacts;
  m.output.single_precision = single;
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

// Writes frames 0..counts.size()-1 (values tagged `tag`) to a new file.
void write_frames(const std::string& path, const Model& m, const std::vector<int>& counts, int tag = 0) {
  State s = make_state(kBulk, kFixed);
  auto w = TrajectoryWriter::create(path, m, s);
  for (int f = 0; f < static_cast<int>(counts.size()); ++f) {
    fill_state(s, f, tag);
    w->write_frame(m, s, make_contacts(f, counts[f], kBulk, kBulk + kFixed, tag));
    EXPECT_EQ(w->frames(), f + 1);
  }
}

TEST(Trajectory, WritesAndReadsBackEveryValueExactly) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  const std::vector<int> counts{3, 0, 5, 1};
  write_frames(path, m, counts);

  TrajectoryInfo info = read_trajectory_info(path);
  EXPECT_EQ(info.version_major, 1);
  EXPECT_EQ(info.version_minor, 1);
  EXPECT_EQ(info.frames, 4);
  EXPECT_EQ(info.n_bulk, kBulk);
  EXPECT_EQ(info.n_fixed, kFixed);
  EXPECT_EQ(info.scene_text, m.scene_text);

  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  for (int f = 0; f < 4; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    std::vector<Vec3> x = read_frame_positions(path, f);
    ASSERT_EQ(x.size(), static_cast<std::size_t>(kBulk));
    std::vector<Vec3> v = read_rows3(root, "particles/bulk/velocity/value", f, 1);
    std::vector<Vec3> w = read_rows3(root, "particles/bulk/angular_velocity/value", f, 1);
    std::vector<hsize_t> qd;
    const std::vector<double> q = root.read<double>("particles/bulk/orientation/value", &qd);
    ASSERT_EQ(qd, (std::vector<hsize_t>{4, static_cast<hsize_t>(kBulk), 4}));
    for (int p = 0; p < kBulk; ++p) {
      expect_same(x[p], vec(0, f, p));
      expect_same(v[p], vec(1, f, p));
      expect_same(w[p], vec(2, f, p));
      for (int c = 0; c < 4; ++c)  // [w, x, y, z]
        EXPECT_EQ(q[(static_cast<std::size_t>(f) * kBulk + p) * 4 + c], value(3, f, p, c)) << "orientation";
    }
    for (const char* e : {"particles/bulk/position", "particles/bulk/velocity", "particles/bulk/angular_velocity",
                          "particles/bulk/orientation",
                          "observables/wall_angle", "observables/wall_omega", "contacts"}) {
      EXPECT_EQ(root.group(e).read<std::int64_t>("step").at(f), 1000 + 10 * f) << e;
      EXPECT_EQ(root.group(e).read<double>("time").at(f), value(7, f, 0, 0)) << e;
    }
    EXPECT_EQ(root.read<double>("observables/wall_angle/value").at(f), value(6, f, 0, 0));
    EXPECT_EQ(root.read<double>("observables/wall_omega/value").at(f), 0.2);
    std::vector<ContactRecord> c = read_frame_contacts(path, f);
    std::vector<ContactRecord> want = make_contacts(f, counts[f], kBulk, kBulk + kFixed);
    ASSERT_EQ(c.size(), want.size());
    for (std::size_t k = 0; k < c.size(); ++k) {
      EXPECT_EQ(c[k].i, want[k].i);
      EXPECT_EQ(c[k].j, want[k].j);
      expect_same(c[k].point, want[k].point);
      expect_same(c[k].force, want[k].force);
    }
  }
  EXPECT_EQ(root.read<std::int64_t>("contacts/offset"), (std::vector<std::int64_t>{0, 3, 3, 8, 9}));
  EXPECT_EQ(root.dataset("contacts/i").dims(), (std::vector<hsize_t>{9}));
  EXPECT_EQ(root.dataset("contacts/point").dims(), (std::vector<hsize_t>{9, 3}));
  EXPECT_EQ(root.dataset("particles/bulk/position/value").dims(), (std::vector<hsize_t>{4, kBulk, 3}));
  EXPECT_EQ(root.dataset("particles/bulk/position/value").element_size(), 8u);
  EXPECT_EQ(root.group("contacts").attr<std::int32_t>("written"), 1);
}

TEST(Trajectory, HasH5mdStructureAndRunMetadata) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  write_frames(path, m, {2});
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();

  EXPECT_EQ(root.group("h5md").attr_vector<std::int32_t>("version"), (std::vector<std::int32_t>{1, 1}));
  EXPECT_EQ(root.group("h5md/author").attr_string("name"), "tumbler");
  EXPECT_EQ(root.group("h5md/creator").attr_string("name"), "tumbler-sim");
  EXPECT_FALSE(root.group("h5md/creator").attr_string("version").empty());
  for (const char* g : {"particles/bulk/box", "particles/wall/box"}) {
    h5::Group box = root.group(g);
    EXPECT_EQ(box.attr<std::int32_t>("dimension"), 3);
    EXPECT_EQ(box.attr_strings("boundary"), (std::vector<std::string>{"none", "periodic", "none"}));
    EXPECT_EQ(box.read<double>("edges"), (std::vector<double>{10.0, 2.0, 11.0}));
    EXPECT_EQ(box.read<double>("lo"), (std::vector<double>{-5.0, -1.0, -5.5}));
  }

  h5::Group t = root.group("tumbler");
  EXPECT_EQ(t.attr_vector<std::int32_t>("format_version"), (std::vector<std::int32_t>{1, 1}));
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
  write_frames(path, make_model(/*single=*/true), counts);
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

TEST(Trajectory, ContactsOffStillFramesTheContactGroup) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  write_frames(path, make_model(false, /*contacts=*/false), {3, 1, 2});
  EXPECT_EQ(read_trajectory_info(path).frames, 3);
  EXPECT_TRUE(read_frame_contacts(path, 1).empty());
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group c = file.root().group("contacts");
  EXPECT_EQ(c.attr<std::int32_t>("written"), 0);
  EXPECT_EQ(c.read<std::int64_t>("offset"), (std::vector<std::int64_t>{0, 0, 0, 0}));
  EXPECT_EQ(c.dataset("i").dims(), (std::vector<hsize_t>{0}));
  EXPECT_EQ(c.dataset("force").dims(), (std::vector<hsize_t>{0, 3}));
}

// The per-frame datasets of schema 1.1, as the format document lists them.
const std::vector<std::string> kPerFrame = {
    "particles/bulk/position/step",         "particles/bulk/position/time",
    "particles/bulk/position/value",        "particles/bulk/velocity/step",
    "particles/bulk/velocity/time",         "particles/bulk/velocity/value",
    "particles/bulk/angular_velocity/step", "particles/bulk/angular_velocity/time",
    "particles/bulk/angular_velocity/value", "particles/bulk/orientation/step",
    "particles/bulk/orientation/time",      "particles/bulk/orientation/value",
    "observables/wall_angle/step",
    "observables/wall_angle/time",          "observables/wall_angle/value",
    "observables/wall_omega/step",          "observables/wall_omega/time",
    "observables/wall_omega/value",         "contacts/step",
    "contacts/time",                        "contacts/offset"};

// Appends one record to a per-frame dataset by hand (offset: "no new rows").
void append_record(const h5::Group& root, const std::string& name) {
  h5::Series s = root.series(name);
  std::vector<hsize_t> d = s.dims();
  hsize_t n = 1;
  for (std::size_t k = 1; k < d.size(); ++k) n *= d[k];
  if (name == "contacts/offset") {
    s.append(s.read_all<std::int64_t>().back());
  } else {
    std::vector<double> rec(n, 42.0);
    s.append(rec.data(), 1);
  }
}

TEST(Trajectory, CompleteFramesAreTheMinimumOverPerFrameDatasets) {
  TempDir dir;
  const std::string base = dir / "base.h5";
  write_frames(base, make_model(), {2, 3, 1});
  ASSERT_EQ(read_trajectory_info(base).frames, 3);
  for (const std::string& missing : kPerFrame) {
    SCOPED_TRACE("not extended: " + missing);
    const std::string path = dir / "partial.h5";
    fs::copy_file(base, path, fs::copy_options::overwrite_existing);
    {
      h5::File f = h5::File::open(path, h5::Access::ReadWrite);
      h5::Group root = f.root();
      for (const std::string& name : kPerFrame)
        if (name != missing) append_record(root, name);
    }
    EXPECT_EQ(read_trajectory_info(path).frames, 3);
  }
  {
    h5::File f = h5::File::open(base, h5::Access::ReadWrite);
    h5::Group root = f.root();
    for (const std::string& name : kPerFrame) append_record(root, name);
  }
  EXPECT_EQ(read_trajectory_info(base).frames, 4);
  EXPECT_TRUE(read_frame_contacts(base, 3).empty());
}

// What a kill during the metadata part of H5Fflush can leave: every extent grown, but the newest
// frame's chunks not in the chunk index (it reads as the fill value, silently). Such a frame must
// not count. (A frame inside chunks already indexed is safe: its values were written before the
// flush began.)
TEST(Trajectory, FrameWhoseChunksAreNotIndexedIsIncomplete) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  TrajectoryWriter::create(path, m, make_state(kBulk, kFixed));  // closed at once, to read its chunking
  // n frames fill the first chunk of the particle values: frame n needs a new one.
  const int n = chunk_records(path, "particles/bulk/position/value");
  write_frames(path, m, std::vector<int>(static_cast<std::size_t>(n), 1));
  {
    h5::File f = h5::File::open(path, h5::Access::ReadWrite);
    h5::Group root = f.root();
    for (const std::string& name : kPerFrame) {
      h5::Series s = root.series(name);
      if (name == "contacts/offset") s.append(s.read_all<std::int64_t>().back());
      else s.resize(s.size() + 1);  // extent only: no data, so per-frame chunks stay unallocated
    }
  }
  EXPECT_EQ(read_trajectory_info(path).frames, n);
  h5::File f = h5::File::open(path, h5::Access::Read);
  EXPECT_EQ(f.root().dataset("particles/bulk/position/value").dims().at(0), static_cast<hsize_t>(n + 1));
}

TEST(Trajectory, ReopenTruncatesAndAppends) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  write_frames(path, m, {4, 2, 0, 3, 5, 1}, /*tag=*/0);
  const std::vector<int> counts{4, 2, 0, 3, 2, 6};  // frames 4 and 5 rewritten with new counts
  {
    auto w = TrajectoryWriter::reopen(path, m, 4);
    EXPECT_EQ(w->frames(), 4);
    State s = make_state(kBulk, kFixed);
    for (int f = 4; f < 6; ++f) {
      fill_state(s, f, /*tag=*/1);
      w->write_frame(m, s, make_contacts(f, counts[f], kBulk, kBulk + kFixed, 1));
    }
    EXPECT_EQ(w->frames(), 6);
  }
  EXPECT_EQ(read_trajectory_info(path).frames, 6);
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  EXPECT_EQ(root.read<std::int64_t>("contacts/offset"), (std::vector<std::int64_t>{0, 4, 6, 6, 9, 11, 17}));
  for (const char* rows : {"contacts/i", "contacts/j", "contacts/point", "contacts/force"})
    EXPECT_EQ(root.dataset(rows).dims().at(0), 17u) << rows;
  for (const std::string& name : kPerFrame)
    EXPECT_EQ(root.dataset(name).dims().at(0), name == "contacts/offset" ? 7u : 6u) << name;
  for (int f = 0; f < 6; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    const int tag = f < 4 ? 0 : 1;
    std::vector<Vec3> x = read_frame_positions(path, f);
    std::vector<Vec3> w = read_rows3(root, "particles/bulk/angular_velocity/value", f, 1);
    for (int p = 0; p < kBulk; ++p) {
      expect_same(x[p], vec(0, f, p, tag));
      expect_same(w[p], vec(2, f, p, tag));
    }
    EXPECT_EQ(root.read<double>("observables/wall_angle/value").at(f), value(6, f, 0, 0, tag));
    EXPECT_EQ(root.read<double>("contacts/time").at(f), value(7, f, 0, 0, tag));
    std::vector<ContactRecord> c = read_frame_contacts(path, f);
    std::vector<ContactRecord> want = make_contacts(f, counts[f], kBulk, kBulk + kFixed, tag);
    ASSERT_EQ(c.size(), want.size());
    for (std::size_t k = 0; k < c.size(); ++k) {
      EXPECT_EQ(c[k].i, want[k].i);
      EXPECT_EQ(c[k].j, want[k].j);
      expect_same(c[k].point, want[k].point);
      expect_same(c[k].force, want[k].force);
    }
  }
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
// the file then records an end that the newest frame's chunks lie beyond. Readers must stop before
// that frame; resuming must still work (the file is rebuilt, since pruning chunks beyond the
// recorded end would corrupt HDF5's free-space bookkeeping).
TEST(Trajectory, ReadsAndResumesAFileKilledInsideAFlush) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  const int nb = 300;
  State s = make_state(nb, kFixed);
  TrajectoryWriter::create(path, m, s);  // closed at once, to read its chunking
  // Frame n is the first of the orientations' second chunk, which is placed at the end.
  const int n = chunk_records(path, "particles/bulk/orientation/value");
  ASSERT_GT(n, 1);
  std::uint64_t end_before_n = 0;
  {
    auto w = TrajectoryWriter::reopen(path, m, 0);
    for (int f = 0; f < n + 2; ++f) {
      if (f == n) {
        std::vector<char> sb = read_superblock(path);
        end_before_n = recorded_end(sb);
        ASSERT_EQ(end_before_n, fs::file_size(path));  // sanity: the field is the end
      }
      fill_state(s, f);
      w->write_frame(m, s, make_contacts(f, 3, nb, nb + kFixed));
    }
  }
  std::vector<char> sb = read_superblock(path);
  ASSERT_GT(recorded_end(sb), end_before_n);
  set_recorded_end(sb, end_before_n);
  std::fstream(path, std::ios::binary | std::ios::in | std::ios::out).write(sb.data(), 64);

  EXPECT_EQ(read_trajectory_info(path).frames, n);
  for (int f = 0; f < n; ++f) expect_same(read_frame_positions(path, f).at(nb - 1), vec(0, f, nb - 1));

  {
    auto w = TrajectoryWriter::reopen(path, m, n - 1);
    EXPECT_EQ(w->frames(), n - 1);
    for (int f = n - 1; f < n + 1; ++f) {
      fill_state(s, f, /*tag=*/1);
      w->write_frame(m, s, make_contacts(f, 2, nb, nb + kFixed, 1));
    }
  }
  EXPECT_FALSE(fs::exists(path + ".rebuild"));
  EXPECT_EQ(read_trajectory_info(path).frames, n + 1);
  std::vector<std::int64_t> offsets{0};
  for (int f = 0; f < n + 1; ++f) {
    SCOPED_TRACE("frame " + std::to_string(f));
    const int tag = f < n - 1 ? 0 : 1, count = f < n - 1 ? 3 : 2;
    offsets.push_back(offsets.back() + count);
    expect_same(read_frame_positions(path, f).at(nb - 1), vec(0, f, nb - 1, tag));
    std::vector<ContactRecord> c = read_frame_contacts(path, f);
    ASSERT_EQ(c.size(), static_cast<std::size_t>(count));
    expect_same(c.back().force, make_contacts(f, count, nb, nb + kFixed, tag).back().force);
  }
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  EXPECT_EQ(root.read<std::int64_t>("contacts/offset"), offsets);
  EXPECT_EQ(root.read_string("tumbler/scene_text"), m.scene_text);  // copied by the rebuild
  std::vector<Vec3> ref = read_rows3(root, "particles/wall/reference_position", 0, kFixed);
  expect_same(ref.back(), vec(3, 0, nb + kFixed - 1));
}

TEST(Trajectory, ReopenRefusesFramesItDoesNotHave) {
  TempDir dir;
  const std::string path = dir / "t.h5";
  const Model m = make_model();
  write_frames(path, m, {1, 1, 1});
  EXPECT_THROW(TrajectoryWriter::reopen(path, m, 4), std::runtime_error);
  EXPECT_THROW(TrajectoryWriter::reopen(path, m, -1), std::runtime_error);
  EXPECT_THROW(TrajectoryWriter::reopen(path, make_model(false, false), 2), std::runtime_error);
  EXPECT_THROW(TrajectoryWriter::reopen(path, make_model(true, true), 2), std::runtime_error);
  EXPECT_EQ(read_trajectory_info(path).frames, 3);  // refused reopens change nothing
  auto w = TrajectoryWriter::reopen(path, m, 0);
  EXPECT_EQ(w->frames(), 0);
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
  expect_error_naming([&] { TrajectoryWriter::reopen(missing, make_model(), 0); }, missing);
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

// Checks a file written by the kill writers below: between `lo` and `hi` complete frames, each
// holding exactly what was written (all of them read at once, a sample through the public
// readers). Returns the number of complete frames.
std::int64_t check_killed_file(const std::string& path, std::int64_t lo, std::int64_t hi) {
  const TrajectoryInfo info = read_trajectory_info(path);
  EXPECT_GE(info.frames, lo) << "frames the writer had finished are lost";
  EXPECT_LE(info.frames, hi);
  EXPECT_EQ(info.n_bulk, kKillBulk);
  const auto frames = static_cast<std::size_t>(info.frames);
  const KillFrames& want = kill_frames(static_cast<int>(frames));
  h5::File file = h5::File::open(path, h5::Access::Read);
  h5::Group root = file.root();
  // Only the complete frames' records: a later one may lie beyond the end the file records.
  std::vector<std::int64_t> offset(frames + 1), step(frames);
  root.dataset("contacts/offset").read_rows(0, frames + 1, offset.data());
  if (frames > 0) root.dataset("contacts/step").read_rows(0, frames, step.data());
  if (!std::equal(offset.begin(), offset.end(), want.offset.begin())) {
    ADD_FAILURE() << "contact offsets differ";
    return info.frames;
  }
  for (std::size_t f = 0; f < frames; ++f) EXPECT_EQ(step[f], 1000 + 10 * static_cast<std::int64_t>(f));
  const std::vector<Vec3> x = read_rows3(root, "particles/bulk/position/value", 0, frames);
  auto bad_x = std::mismatch(x.begin(), x.end(), want.x.begin());
  if (bad_x.first != x.end()) {
    const auto at = bad_x.first - x.begin();
    ADD_FAILURE() << "frame " << at / kKillBulk << " particle " << at % kKillBulk;
    return info.frames;
  }
  const auto rows = static_cast<std::size_t>(offset[frames]);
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
      return info.frames;
    }
  for (std::size_t f : {std::size_t{0}, frames / 2, frames - 1}) {  // the public readers agree
    if (f >= frames) continue;
    const std::vector<Vec3> xp = read_frame_positions(path, static_cast<std::int64_t>(f));
    EXPECT_TRUE(std::equal(xp.begin(), xp.end(), want.x.begin() + static_cast<std::ptrdiff_t>(f * kKillBulk)))
        << "frame " << f;
    const std::vector<ContactRecord> c = read_frame_contacts(path, static_cast<std::int64_t>(f));
    EXPECT_TRUE(std::equal(c.begin(), c.end(), want.contacts.begin() + offset[f], want.contacts.begin() + offset[f + 1], same))
        << "frame " << f;
  }
  return info.frames;
}

[[noreturn]] void write_until_killed(const std::string& path, int ready_fd, std::atomic<std::int64_t>* committed) {
  try {
    const Model m = make_model();
    State s = make_state(kKillBulk, kKillFixed);
    auto w = TrajectoryWriter::create(path, m, s);
    for (int f = 0;; ++f) {
      fill_state(s, f);
      w->write_frame(m, s, kill_frame_contacts(f));
      committed->store(f + 1);
      if (f == 0 && write(ready_fd, "r", 1) != 1) _exit(4);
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
  auto* committed = static_cast<std::atomic<std::int64_t>*>(
      mmap(nullptr, sizeof(std::atomic<std::int64_t>), PROT_READ | PROT_WRITE, MAP_SHARED | MAP_ANONYMOUS, -1, 0));
  ASSERT_NE(committed, MAP_FAILED);
  for (int rep = 0; rep < 5; ++rep) {
    const int delay = delay_ms(rng);
    SCOPED_TRACE("repeat " + std::to_string(rep) + ", kill after " + std::to_string(delay) + " ms");
    const std::string path = dir / ("kill" + std::to_string(rep) + ".h5");
    new (committed) std::atomic<std::int64_t>(0);
    int fds[2];
    ASSERT_EQ(pipe(fds), 0);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      close(fds[0]);
      write_until_killed(path, fds[1], committed);
    }
    close(fds[1]);
    pollfd pfd{fds[0], POLLIN, 0};
    char byte = 0;
    const bool ready = poll(&pfd, 1, 20000) == 1 && read(fds[0], &byte, 1) == 1;
    close(fds[0]);
    if (ready) std::this_thread::sleep_for(std::chrono::milliseconds(delay));
    kill(pid, SIGKILL);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(ready) << "the writer did not finish its first frame (exit status " << status << ")";
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "status " << status;
    const std::int64_t done = committed->load();
    // A frame is lost only if the kill hit the flush of a chunk-index node split (rare, see
    // trajectory.cpp); then exactly the last finished frame goes.
    const std::int64_t frames = check_killed_file(path, std::max<std::int64_t>(done - 1, 1), done + 1);
    std::printf("[ kill %d ] after %3d ms: %lld frames finished, %lld complete in the file\n", rep, delay,
                static_cast<long long>(done), static_cast<long long>(frames));
  }
  munmap(committed, sizeof(std::atomic<std::int64_t>));
}

// Each frame below is written with the recorder on; then, on a copy of the file as it was before
// the frame, its writes are replayed one by one. After every write, and inside every write at
// each page boundary (where a kill interrupts a long write: the kernel copies a write page by
// page and checks for a fatal signal before each), the copy must hold every frame finished
// before and no wrong value. The frames probed: the first, one without contacts, the first of a
// new chunk of positions, of orientations and of contact rows (found from the file's own
// chunking), and frame 100.
TEST(Trajectory, NoKillPointInsideAFrameLosesAFinishedFrame) {
  TempDir dir;
  const std::string path = dir / "t.h5", copy = dir / "copy.h5";
  const Model m = make_model();
  State s = make_state(kKillBulk, kKillFixed);
  TrajectoryWriter::create(path, m, s);  // closed at once, to read its chunking
  // The first frame; a frame without contacts; frame 100, after which a chunk index of one frame
  // per chunk and nodes bigger than a page would have its newest entries on another page than
  // its header (the storage of earlier builds, whose torn node writes this test catches).
  std::vector<int> probe{0, 3, 100};
  for (const char* v : {"particles/bulk/position/value", "particles/bulk/orientation/value"})
    probe.push_back(chunk_records(path, v));  // starts its second chunk
  const int rows = chunk_records(path, "contacts/i");
  int row = 0, f_cross = 0;
  for (; (row + kill_contacts(f_cross)) / rows == 0; ++f_cross) row += kill_contacts(f_cross);
  probe.push_back(f_cross);  // its contact rows cross into the second chunk
  std::sort(probe.begin(), probe.end());
  ASSERT_LE(probe.back(), 200);
  auto w = TrajectoryWriter::reopen(path, m, 0);
  Recorder& rec = recorder();
  for (int f = 0; f <= probe.back(); ++f) {
    fill_state(s, f);
    const bool probed = std::find(probe.begin(), probe.end(), f) != probe.end();
    if (!probed) {
      w->write_frame(m, s, kill_frame_contacts(f));
      continue;
    }
    SCOPED_TRACE("frame " + std::to_string(f));
    fs::copy_file(path, copy, fs::copy_options::overwrite_existing);
    rec.ops.clear();
    rec.armed = true;
    w->write_frame(m, s, kill_frame_contacts(f));
    rec.armed = false;
    ASSERT_FALSE(rec.ops.empty()) << "no write recorded: the library no longer writes through pwrite";
    const int fd = open(copy.c_str(), O_RDWR);
    ASSERT_GE(fd, 0);
    auto write_part = [&](const FileOp& op, std::size_t bytes) {
      if (op.truncate) return syscall(SYS_ftruncate, fd, op.offset) == 0;
      return static_cast<std::size_t>(syscall(SYS_pwrite64, fd, op.bytes.data(), bytes, op.offset)) == bytes;
    };
    int kill_points = 0;
    for (const FileOp& op : rec.ops) {
      // f frames were finished; frame f may count already once its last metadata is written.
      const std::int64_t frames = check_killed_file(copy, f, f + 1);
      ++kill_points;
      if (::testing::Test::HasFailure()) {
        ADD_FAILURE() << "killed before a write of " << op.bytes.size() << " bytes at " << op.offset << ": " << frames << " frames";
        break;
      }
      const off_t end = op.offset + static_cast<off_t>(op.bytes.size());
      for (off_t page = (op.offset / 4096 + 1) * 4096; !op.truncate && page < end; page += 4096) {
        ASSERT_TRUE(write_part(op, static_cast<std::size_t>(page - op.offset)));
        check_killed_file(copy, f, f + 1);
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
    EXPECT_EQ(check_killed_file(copy, f + 1, f + 1), f + 1);
    std::printf("[ frame %3d ] %zu writes, %d kill points\n", f, rec.ops.size(), kill_points);
  }
}

}  // namespace
}  // namespace tumbler
