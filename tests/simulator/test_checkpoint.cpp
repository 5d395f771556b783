// Tests of checkpoints (checkpoint.hpp): every State field comes back bit for bit (memcmp on the
// doubles; special values such as -0.0, NaN payloads, denormals and infinities included), the
// write is atomic (no .tmp left, a stale .tmp from a killed write is harmless), and reading a
// missing file, a file of another format version or a non-checkpoint fails naming the file.
#include "checkpoint.hpp"
#include "h5.hpp"

#include "temp_dir.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>

namespace tumbler {
namespace {

namespace fs = std::filesystem;

struct TempDir : testing::TempDir {
  TempDir() : testing::TempDir("tumbler_ckpt") {}
};

// Doubles with arbitrary bit patterns, including the ones a text or float round trip would lose.
double special(int k) {
  switch (k % 8) {
    case 0: return -0.0;
    case 1: return std::numeric_limits<double>::denorm_min() * 3;
    case 2: return std::numeric_limits<double>::infinity();
    case 3: {
      std::uint64_t bits = 0x7ff8dead0000beefULL;  // a NaN with a payload
      double d;
      std::memcpy(&d, &bits, sizeof d);
      return d;
    }
    default: return 0.1 * k + 1.0 / 3.0;
  }
}

State make_state(int n_bulk, int n_fixed, int n_pairs, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  auto random_double = [&] {
    std::uint64_t bits = rng();
    bits &= ~(0x7ffULL << 52);
    bits |= (0x3ffULL + rng() % 16) << 52;  // finite, varied exponents
    double d;
    std::memcpy(&d, &bits, sizeof d);
    return d;
  };
  auto random_vec = [&] { return Vec3(random_double(), random_double(), random_double()); };
  State s;
  s.resize(n_bulk + n_fixed);
  s.n_bulk = n_bulk;
  for (int p = n_bulk - 1; p >= 0; --p) s.id.push_back(p);  // a renumbered bulk (reorder.hpp)
  for (int p = 0; p < s.n(); ++p) {
    s.species[p] = p < n_bulk ? static_cast<int>(rng() % 3) : 3;
    for (auto* arr : {&s.x, &s.v, &s.w, &s.a, &s.alpha, &s.shift, &s.turn, &s.x_ref,
                      &s.x_at_build})
      (*arr)[p] = random_vec();
    s.q[p] = Eigen::Quaterniond(random_double(), random_double(), random_double(), random_double());
  }
  s.v[0] = Vec3(special(0), special(1), special(2));
  s.w[1] = Vec3(special(3), -special(2), special(5));
  for (int k = 0; k < n_pairs; ++k) {
    Pair p;
    p.i = k % n_bulk;
    p.j = (k * 3 + 1) % s.n();
    p.xi = random_vec();
    p.f_prev = k == 0 ? Vec3(special(3), special(0), special(1)) : random_vec();
    p.in_contact = k % 3 != 0;
    p.warm = random_vec();
    p.has_warm = k % 2 == 0;
    p.gap = random_double();
    s.pairs.push_back(p);
  }
  s.list_valid = n_pairs > 0;
  s.pending_insert = {static_cast<int>(rng() % 100), 0, static_cast<int>(rng() % 7)};
  s.insert_rounds = static_cast<int>(rng() % 5);
  s.wall_work = random_double();
  s.energy_floor = special(3);  // a NaN (not measured yet) must survive too
  s.energy_bound = random_double();
  s.step = 123456789012LL;
  s.time = random_double();
  s.stage = Stage::Run;
  s.stage_start_time = random_double();
  s.wall_angle = -random_double();
  s.wall_omega = special(1);
  s.output_slot = 4242;
  s.frames_written = {77, 15, 7};
  std::mt19937_64 gen(seed + 1);
  gen.discard(1000);
  std::ostringstream os;
  os << gen;
  s.rng_state = os.str();
  return s;
}

Model make_model() {
  Model m;
  m.resolved_toml = "kind = \"drum\"\n[output]\ninterval = 0.5\n";
  m.scene_text = "# the scene\nkind = \"drum\"\n\xc3\xa9t\xc3\xa9 = 1\n";  // UTF-8 survives
  m.scene_path = "scenes/drum.toml";
  return m;
}

template <class T>
void expect_bits(const std::vector<T>& a, const std::vector<T>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  if (!a.empty()) {
    EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(T)), 0) << what;
  }
}
void expect_bits(double a, double b, const char* what) { EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0) << what; }

void expect_identical(const State& a, const State& b) {
  expect_bits(a.species, b.species, "species");
  expect_bits(a.x, b.x, "x");
  expect_bits(a.v, b.v, "v");
  expect_bits(a.w, b.w, "w");
  expect_bits(a.a, b.a, "a");
  expect_bits(a.alpha, b.alpha, "alpha");
  expect_bits(a.shift, b.shift, "shift");
  expect_bits(a.turn, b.turn, "turn");
  expect_bits(a.x_ref, b.x_ref, "x_ref");
  expect_bits(a.x_at_build, b.x_at_build, "x_at_build");
  expect_bits(a.q, b.q, "q");
  EXPECT_EQ(a.n_bulk, b.n_bulk);
  EXPECT_EQ(a.id, b.id);
  ASSERT_EQ(a.pairs.size(), b.pairs.size());
  for (std::size_t k = 0; k < a.pairs.size(); ++k) {
    EXPECT_EQ(a.pairs[k].i, b.pairs[k].i);
    EXPECT_EQ(a.pairs[k].j, b.pairs[k].j);
    EXPECT_EQ(std::memcmp(a.pairs[k].xi.data(), b.pairs[k].xi.data(), sizeof(Vec3)), 0) << "xi " << k;
    EXPECT_EQ(std::memcmp(a.pairs[k].f_prev.data(), b.pairs[k].f_prev.data(), sizeof(Vec3)), 0) << "f_prev " << k;
    EXPECT_EQ(a.pairs[k].in_contact, b.pairs[k].in_contact);
    EXPECT_EQ(std::memcmp(a.pairs[k].warm.data(), b.pairs[k].warm.data(), sizeof(Vec3)), 0) << "warm " << k;
    EXPECT_EQ(a.pairs[k].has_warm, b.pairs[k].has_warm);
    EXPECT_EQ(std::memcmp(&a.pairs[k].gap, &b.pairs[k].gap, sizeof(double)), 0) << "gap " << k;
  }
  EXPECT_EQ(a.list_valid, b.list_valid);
  EXPECT_EQ(a.step, b.step);
  expect_bits(a.time, b.time, "time");
  EXPECT_EQ(a.stage, b.stage);
  expect_bits(a.stage_start_time, b.stage_start_time, "stage_start_time");
  expect_bits(a.wall_angle, b.wall_angle, "wall_angle");
  expect_bits(a.wall_omega, b.wall_omega, "wall_omega");
  EXPECT_EQ(a.output_slot, b.output_slot);
  EXPECT_EQ(a.frames_written, b.frames_written);
  EXPECT_EQ(a.rng_state, b.rng_state);
  EXPECT_EQ(a.pending_insert, b.pending_insert);
  EXPECT_EQ(a.insert_rounds, b.insert_rounds);
  expect_bits(a.wall_work, b.wall_work, "wall_work");
  expect_bits(a.energy_floor, b.energy_floor, "energy_floor");
  expect_bits(a.energy_bound, b.energy_bound, "energy_bound");
}

TEST(Checkpoint, StateFieldsAreKnown) {
  // If this fails, State gained (or lost) a field: add it to kFields in checkpoint.cpp and to
  // expect_identical / make_state here, then update the size below.
  EXPECT_EQ(sizeof(State), 496u);  // x86-64, libstdc++
  EXPECT_EQ(sizeof(Pair), 96u);     // and Pair: add new members to the pair_member lines
}

TEST(Checkpoint, RoundTripsEveryFieldBitForBit) {
  TempDir dir;
  const std::string path = dir / "run.ckpt";
  const Model m = make_model();
  const State s = make_state(5, 3, 6, 42);
  write_checkpoint(path, m, s);
  Checkpoint c = read_checkpoint(path);
  expect_identical(s, c.state);
  EXPECT_EQ(c.resolved_toml, m.resolved_toml);
  EXPECT_EQ(c.scene_text, m.scene_text);
  EXPECT_EQ(c.scene_path, m.scene_path);
  // the serialised generator resumes the same stream
  std::mt19937_64 a, b(43);
  std::istringstream(c.state.rng_state) >> a;
  b.discard(1000);
  EXPECT_EQ(a(), b());
}

TEST(Checkpoint, RoundTripsEmptyPairsAndEmptyStrings) {
  TempDir dir;
  const std::string path = dir / "run.ckpt";
  State s = make_state(4, 0, 0, 7);
  s.stage = Stage::Insert;
  s.rng_state.clear();
  s.x_at_build.clear();  // a list never built
  write_checkpoint(path, Model{}, s);
  Checkpoint c = read_checkpoint(path);
  expect_identical(s, c.state);
  EXPECT_TRUE(c.state.pairs.empty());
  EXPECT_TRUE(c.state.x_at_build.empty());
  EXPECT_EQ(c.resolved_toml, "");
  EXPECT_EQ(c.scene_path, "");
}

TEST(Checkpoint, OverwriteIsAtomicAndLeavesNoTemporary) {
  TempDir dir;
  const std::string path = dir / "run.ckpt";
  write_checkpoint(path, make_model(), make_state(5, 3, 6, 1));
  // a stale temporary from a write that was killed must not matter
  std::ofstream(path + ".tmp") << "half a checkpoint";
  const State second = make_state(6, 2, 4, 2);
  write_checkpoint(path, make_model(), second);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  expect_identical(second, read_checkpoint(path).state);
  // a failed write (directory vanished) throws and leaves nothing behind
  EXPECT_THROW(write_checkpoint(dir / "no/such/dir/run.ckpt", make_model(), second), std::exception);
  EXPECT_FALSE(fs::exists(dir / "no"));
}

template <class F>
void expect_error_naming(F f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no exception; expected one naming " << needle;
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST(Checkpoint, RefusesMissingForeignAndOtherVersionFiles) {
  TempDir dir;
  const std::string missing = dir / "missing.ckpt";
  expect_error_naming([&] { read_checkpoint(missing); }, missing);

  const std::string text = dir / "text.ckpt";
  std::ofstream(text) << "not HDF5\n";
  expect_error_naming([&] { read_checkpoint(text); }, text);

  const std::string other = dir / "other.h5";
  {
    h5::File f = h5::File::create(other);
    f.root().set_attr("answer", std::int32_t{42});
  }
  expect_error_naming([&] { read_checkpoint(other); }, other);

  const std::string v2 = dir / "v2.ckpt";
  write_checkpoint(v2, make_model(), make_state(2, 1, 1, 3));
  {
    h5::File f = h5::File::open(v2, h5::Access::ReadWrite);
    f.root().set_attr("format_version", std::vector<std::int32_t>{2, 0});
  }
  expect_error_naming([&] { read_checkpoint(v2); }, v2);
  expect_error_naming([&] { read_checkpoint(v2); }, "format version 2.0");

  const std::string truncated = dir / "truncated.ckpt";
  write_checkpoint(truncated, make_model(), make_state(50, 10, 40, 4));
  fs::resize_file(truncated, fs::file_size(truncated) / 2);
  expect_error_naming([&] { read_checkpoint(truncated); }, truncated);

  // A checkpoint of a format-1 trajectory's run (before 1.7) cannot be continued by this build.
  const std::string v16 = dir / "v16.ckpt";
  write_checkpoint(v16, make_model(), make_state(2, 1, 1, 3));
  {
    h5::File f = h5::File::open(v16, h5::Access::ReadWrite);
    f.root().set_attr("format_version", std::vector<std::int32_t>{1, 6});
  }
  expect_error_naming([&] { read_checkpoint(v16); }, "start the run again");
}

// The trajectory writer's held frames come back exactly: every stream's counts and every column,
// named by its path in the trajectory, real or integer, empty or not.
TEST(Checkpoint, RoundTripsTheTrajectorysHeldFrames) {
  TempDir dir;
  const std::string path = dir / "run.ckpt";
  PendingFrames p;
  p.streams[0] = {128, 128, 3, {{"particles/bulk/position/value", false, {special(0), -0.0, 1.5, special(3)}, {}},
                                {"particles/bulk/position/step", true, {}, {1000, 1010, 1020}},
                                {"observables/wall_angle/value", false, {}, {}}}};
  p.streams[1] = {41, 131072, 2, {{"contacts/i", true, {}, {7, 1999}}, {"contacts/offset", true, {}, {131100, 131250}}}};
  p.streams[2] = {0, 0, 0, {}};
  write_checkpoint(path, make_model(), make_state(5, 3, 6, 1), &p);
  const Checkpoint c = read_checkpoint(path);
  ASSERT_TRUE(c.has_pending);
  for (int k = 0; k < kStreamCount; ++k) {
    const PendingFrames::Part &a = p.streams[static_cast<std::size_t>(k)], &b = c.pending.streams[static_cast<std::size_t>(k)];
    EXPECT_EQ(a.frames_on_disk, b.frames_on_disk) << k;
    EXPECT_EQ(a.data_on_disk, b.data_on_disk) << k;
    EXPECT_EQ(a.held, b.held) << k;
    ASSERT_EQ(a.columns.size(), b.columns.size()) << k;
    for (const PendingFrames::Column& col : a.columns) {
      const auto it = std::find_if(b.columns.begin(), b.columns.end(),
                                   [&](const PendingFrames::Column& x) { return x.name == col.name; });
      ASSERT_NE(it, b.columns.end()) << col.name;
      EXPECT_EQ(it->integer, col.integer) << col.name;
      expect_bits(it->real, col.real, col.name.c_str());
      EXPECT_EQ(it->ints, col.ints) << col.name;
    }
  }
  write_checkpoint(path, make_model(), make_state(5, 3, 6, 1));  // before the trajectory is opened: none
  EXPECT_FALSE(read_checkpoint(path).has_pending);
}

}  // namespace
}  // namespace tumbler
