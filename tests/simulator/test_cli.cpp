// tumbler-sim as a user runs it: determinism, kill-and-resume, SIGKILL, bad input.
#include "checkpoint.hpp"
#include "sim_process.hpp"
#include "trajectory.hpp"

#include <gtest/gtest.h>

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

using namespace tumbler;
using namespace tumbler::testing;
namespace fs = std::filesystem;

namespace {

// A small dissipative gas in a periodic box with a floor of fixed spheres, under gravity:
// contacts, friction and wall contacts all happen within a second of run time.
std::string gas_scene(double end_time = 6.0) {
  std::ostringstream s;
  s << "kind = \"box\"\nseed = 11\n"
       "[contact]\nrestitution = 0.5\ncollision_time = 0.05\nfriction = 0.5\n"
       "[output]\ninterval = 0.05\ncheckpoint_interval = 0.3\nprogress_interval = 1000\n"
       "[box]\nlo = [0.0, 0.0, 0.0]\nhi = [6.0, 6.0, 8.0]\nperiodic = [true, true, false]\n"
       "end_time = " << end_time << "\n"
       "[[species]]\nname = \"grain\"\nradius = 0.5\n"
       "[[species]]\nname = \"floor\"\nradius = 0.5\nfixed = true\n"
       "[[insert]]\nspecies = \"grain\"\ncount = 60\nspeed = 1.0\n";
  for (int ix = 0; ix < 6; ++ix)
    for (int iy = 0; iy < 6; ++iy)
      s << "[[particles]]\nspecies = \"floor\"\nposition = [" << ix + 0.5 << ", " << iy + 0.5
        << ", 0.0]\n";
  return s.str();
}

fs::path temp_dir(const std::string& name) {
  fs::path d = fs::path(::testing::TempDir()) / ("tumbler_cli_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

fs::path write_scene(const fs::path& dir, const std::string& text) {
  const fs::path p = dir / "scene.toml";
  std::ofstream(p) << text;
  return p;
}

// Bit-level equality of two final states (positions, velocities, spins, histories).
void expect_same_state(const State& a, const State& b) {
  ASSERT_EQ(a.n(), b.n());
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(std::memcmp(a.x.data(), b.x.data(), sizeof(Vec3) * a.n()), 0);
  EXPECT_EQ(std::memcmp(a.v.data(), b.v.data(), sizeof(Vec3) * a.n()), 0);
  EXPECT_EQ(std::memcmp(a.w.data(), b.w.data(), sizeof(Vec3) * a.n()), 0);
  ASSERT_EQ(a.pairs.size(), b.pairs.size());
  for (std::size_t k = 0; k < a.pairs.size(); ++k) {
    EXPECT_EQ(a.pairs[k].i, b.pairs[k].i);
    EXPECT_EQ(a.pairs[k].j, b.pairs[k].j);
    EXPECT_EQ(std::memcmp(a.pairs[k].xi.data(), b.pairs[k].xi.data(), sizeof(Vec3)), 0);
  }
}

// The first `frames` particle frames and `contact_frames` contact frames (default: as many).
void expect_same_frames(const fs::path& a, const fs::path& b, std::int64_t frames, std::int64_t contact_frames = -1) {
  for (std::int64_t f = 0; f < frames; ++f) {
    const auto pa = read_frame_positions(a.string(), f), pb = read_frame_positions(b.string(), f);
    ASSERT_EQ(pa.size(), pb.size());
    EXPECT_EQ(std::memcmp(pa.data(), pb.data(), sizeof(Vec3) * pa.size()), 0) << "frame " << f;
  }
  for (std::int64_t f = 0; f < (contact_frames < 0 ? frames : contact_frames); ++f) {
    const auto ca = read_frame_contacts(a.string(), f), cb = read_frame_contacts(b.string(), f);
    ASSERT_EQ(ca.size(), cb.size()) << "frame " << f;
    for (std::size_t k = 0; k < ca.size(); ++k) {
      EXPECT_EQ(ca[k].i, cb[k].i);
      EXPECT_EQ(std::memcmp(ca[k].force.data(), cb[k].force.data(), sizeof(Vec3)), 0);
    }
  }
}

// Uninterrupted reference runs, shared by the tests below: 6 and 40 time units.
fs::path make_reference(const std::string& name, double end_time) {
  const fs::path d = temp_dir(name);
  const fs::path scene = write_scene(d, gas_scene(end_time));
  EXPECT_EQ(run_sim({"-s", scene.string(), "-o", (d / "out").string(), "-j", "2", "-q"}, d / "log"), 0)
      << slurp(d / "log");
  return d / "out";
}
const fs::path& reference_run() {
  static const fs::path dir = make_reference("reference", 6.0);
  return dir;
}
const fs::path& long_reference_run() {
  static const fs::path dir = make_reference("long_reference", 40.0);
  return dir;
}

// Start a long run and wait until its trajectory holds at least `frames` frames (and, if asked,
// a periodic checkpoint exists).
pid_t start_and_wait(const fs::path& scene, const std::string& out, const fs::path& log, std::int64_t frames,
                     bool want_checkpoint = false) {
  const pid_t pid = spawn({"-s", scene.string(), "-o", out, "-j", "2", "-q"}, log);
  for (int k = 0; k < 3000; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    try {
      if (read_trajectory_info(out + "/trajectory.h5").frames >= frames &&
          (!want_checkpoint || fs::exists(out + "/checkpoint.h5")))
        break;
    } catch (const std::exception&) {  // not created yet
    }
  }
  return pid;
}

}  // namespace

TEST(Cli, SameSeedAndThreadsGiveTheSameTrajectory) {
  const fs::path ref = reference_run();
  const fs::path d = temp_dir("again");
  const fs::path scene = write_scene(d, gas_scene());
  ASSERT_EQ(run_sim({"-s", scene.string(), "-o", (d / "out").string(), "-j", "2", "-q"}, d / "log"), 0);
  const TrajectoryInfo ia = read_trajectory_info((ref / "trajectory.h5").string());
  const TrajectoryInfo ib = read_trajectory_info((d / "out" / "trajectory.h5").string());
  EXPECT_EQ(ia.frames, 121);  // 0, 0.05, ..., 6.0
  ASSERT_EQ(ia.frames, ib.frames);
  expect_same_frames(ref / "trajectory.h5", d / "out" / "trajectory.h5", ia.frames);
  expect_same_state(read_checkpoint((ref / "checkpoint.h5").string()).state,
                    read_checkpoint((d / "out" / "checkpoint.h5").string()).state);
  // a different seed gives a different trajectory
  const fs::path d2 = temp_dir("seed");
  const fs::path scene2 = write_scene(d2, gas_scene());
  ASSERT_EQ(run_sim({"-s", scene2.string(), "-o", (d2 / "out").string(), "-j", "2", "-q", "--set", "seed=12"},
                    d2 / "log"), 0);
  const auto p1 = read_frame_positions((ref / "trajectory.h5").string(), 10);
  const auto p2 = read_frame_positions((d2 / "out" / "trajectory.h5").string(), 10);
  EXPECT_NE(std::memcmp(p1.data(), p2.data(), sizeof(Vec3) * p1.size()), 0);
}

TEST(Cli, StopAndResumeIsBitIdentical) {
  const fs::path ref = reference_run();
  const fs::path d = temp_dir("resume");
  const fs::path scene = write_scene(d, gas_scene());
  const std::string out = (d / "out").string();
  // stop after 2345 steps (checkpoint, exit code 3), then resume to the end
  ASSERT_EQ(run_sim({"-s", scene.string(), "-o", out, "-j", "2", "-q", "--max-steps", "2345"}, d / "log1"), 3);
  ASSERT_EQ(run_sim({"-o", out, "-j", "2", "-q", "--resume"}, d / "log2"), 0) << slurp(d / "log2");
  const TrajectoryInfo info = read_trajectory_info(out + "/trajectory.h5");
  EXPECT_EQ(info.frames, 121);
  expect_same_frames(ref / "trajectory.h5", fs::path(out) / "trajectory.h5", info.frames);
  expect_same_state(read_checkpoint((ref / "checkpoint.h5").string()).state,
                    read_checkpoint(out + "/checkpoint.h5").state);
}

// A fresh run into a folder holding an interrupted run would overwrite its checkpoint and
// trajectory: refused (exit 2, naming the folder, --resume and --force), nothing touched.
TEST(Cli, FreshRunIntoAnInterruptedRunIsRefused) {
  const fs::path d = temp_dir("fresh");
  const fs::path scene = write_scene(d, gas_scene());
  const std::string out = (d / "out").string();
  ASSERT_EQ(run_sim({"-s", scene.string(), "-o", out, "-j", "1", "-q", "--max-steps", "1500"}, d / "log1"), 3);
  const auto ckpt_time = fs::last_write_time(out + "/checkpoint.h5");
  const auto traj_size = fs::file_size(out + "/trajectory.h5");
  EXPECT_EQ(run_sim({"-s", scene.string(), "-o", out, "-j", "1", "-q"}, d / "log2"), 2);
  const std::string log = slurp(d / "log2");
  for (const char* needle : {"interrupted run", "--resume", "--force", "step 1500"})
    EXPECT_NE(log.find(needle), std::string::npos) << needle << ": " << log;
  EXPECT_NE(log.find(out), std::string::npos) << log;
  EXPECT_EQ(fs::last_write_time(out + "/checkpoint.h5"), ckpt_time);
  EXPECT_EQ(fs::file_size(out + "/trajectory.h5"), traj_size);
  EXPECT_EQ(run_sim({"-s", scene.string(), "-o", out, "-j", "1", "-q", "--force"}, d / "log3"), 0) << slurp(d / "log3");
  EXPECT_EQ(run_sim({"-s", scene.string(), "-o", out, "-j", "1", "-q"}, d / "log4"), 0)  // a complete run: no refusal
      << slurp(d / "log4");
}

TEST(Cli, SigtermCheckpointsAndResumesBitIdentical) {
  const fs::path ref = long_reference_run();
  const fs::path d = temp_dir("sigterm");
  const fs::path scene = write_scene(d, gas_scene(40.0));
  const std::string out = (d / "out").string();
  const pid_t pid = start_and_wait(scene, out, d / "log1", 100);
  kill(pid, SIGTERM);
  ASSERT_EQ(wait_code(pid), 3) << slurp(d / "log1");
  EXPECT_NE(slurp(d / "log1").find("--resume"), std::string::npos);
  ASSERT_EQ(run_sim({"-o", out, "-j", "2", "-q", "--resume"}, d / "log2"), 0) << slurp(d / "log2");
  expect_same_state(read_checkpoint((ref / "checkpoint.h5").string()).state,
                    read_checkpoint(out + "/checkpoint.h5").state);
  expect_same_frames(ref / "trajectory.h5", fs::path(out) / "trajectory.h5", 801);
}

TEST(Cli, SigkillLeavesReadableTrajectoryAndResumable) {
  const fs::path ref = long_reference_run();
  const fs::path d = temp_dir("sigkill");
  const fs::path scene = write_scene(d, gas_scene(40.0));
  const std::string out = (d / "out").string();
  const pid_t pid = start_and_wait(scene, out, d / "log1", 150, true);
  kill(pid, SIGKILL);
  ASSERT_EQ(wait_code(pid), 128 + SIGKILL);
  const TrajectoryInfo info = read_trajectory_info(out + "/trajectory.h5");
  EXPECT_GE(info.frames, 150);
  EXPECT_LT(info.frames, 801);
  expect_same_frames(ref / "trajectory.h5", fs::path(out) / "trajectory.h5", info.frames, info.contact_frames);
  // the periodic checkpoint (every 0.3 s of wall time) lets the run go on to the same end
  ASSERT_TRUE(fs::exists(out + "/checkpoint.h5"));
  ASSERT_EQ(run_sim({"-o", out, "-j", "2", "-q", "--resume"}, d / "log2"), 0) << slurp(d / "log2");
  expect_same_state(read_checkpoint((ref / "checkpoint.h5").string()).state,
                    read_checkpoint(out + "/checkpoint.h5").state);
  expect_same_frames(ref / "trajectory.h5", fs::path(out) / "trajectory.h5", 801);
}

// Each stream on its own schedule, all on the particle stream's slots (run-stage times k * 0.05,
// steps 50 k): particles on every slot to t = 2 (41 frames), contacts on every 2nd (21), tracks
// on every 3rd from t = 1 (slots 21, 24, ..., 39: 7).
TEST(Cli, StreamsWriteOnTheirOwnSlots) {
  const fs::path d = temp_dir("streams");
  std::string text = gas_scene(2.0);
  const auto at = text.find("interval = 0.05\n");
  ASSERT_NE(at, std::string::npos);
  text.insert(at + 16, "contacts_interval = 0.1\ntracks_interval = 0.15\n");
  text.insert(text.find("end_time = 2\n") + 13, "tracks_start = 1.0\n");
  const fs::path scene = write_scene(d, text);
  const std::string out = (d / "out").string();
  ASSERT_EQ(run_sim({"-s", scene.string(), "-o", out, "-j", "1", "-q"}, d / "log"), 0) << slurp(d / "log");
  const std::string traj = out + "/trajectory.h5";
  const TrajectoryInfo info = read_trajectory_info(traj);
  EXPECT_EQ(info.frames, 41);
  EXPECT_EQ(info.contact_frames, 21);
  EXPECT_EQ(info.track_frames, 7);
  for (std::int64_t f = 0; f < info.frames; ++f) EXPECT_EQ(read_frame_step(traj, Stream::Particles, f), 50 * f);
  for (std::int64_t f = 0; f < info.contact_frames; ++f) EXPECT_EQ(read_frame_step(traj, Stream::Contacts, f), 100 * f);
  for (std::int64_t f = 0; f < info.track_frames; ++f) {
    EXPECT_EQ(read_frame_step(traj, Stream::Tracks, f), 50 * (21 + 3 * f));
    // The same positions, each its nearest multiple of 10^-decimals in both streams (so equal up to
    // the decoder's float64 rounding, though the chunks differ).
    const auto a = read_frame_positions(traj, f, true), b = read_frame_positions(traj, 21 + 3 * f);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t p = 0; p < a.size(); ++p) EXPECT_LT((a[p] - b[p]).norm(), 1e-12) << "track frame " << f << ", particle " << p;
  }
  EXPECT_NE(slurp(out + "/summary.json").find("\"tracks\": 7"), std::string::npos) << slurp(out + "/summary.json");
}

TEST(Cli, SummaryHasTheDocumentedKeys) {
  const std::string s = slurp(reference_run() / "summary.json");
  for (const char* key : {"\"steps\"", "\"wall_seconds\"", "\"ms_per_step\"", "\"threads\"", "\"stage_seconds\"",
                          "\"neighbour search\"", "\"contacts sphere-sphere\"", "\"contacts sphere-spheroid\"",
                          "\"contacts spheroid-spheroid\"", "\"pair_kernels\"", "\"iteration_histogram\"", "\"forces\"", "\"integration\"", "\"output\""})
    EXPECT_NE(s.find(key), std::string::npos) << key;
  EXPECT_NE(s.find("\"steps\": 6000"), std::string::npos) << s;  // 6.0 / (0.05 / 50)
}

TEST(Cli, BadInputExitsWithClearMessage) {
  const fs::path d = temp_dir("bad");
  EXPECT_EQ(run_sim({"-s", (d / "nope.toml").string(), "-o", (d / "out").string()}, d / "log1"), 2);
  EXPECT_NE(slurp(d / "log1").find("nope.toml"), std::string::npos) << slurp(d / "log1");
  const fs::path scene = write_scene(d, gas_scene() + "[bogus]\nfrobnicate = 1\n");
  EXPECT_EQ(run_sim({"-s", scene.string(), "-o", (d / "out").string()}, d / "log2"), 2);
  EXPECT_NE(slurp(d / "log2").find("scene.toml"), std::string::npos) << slurp(d / "log2");
  EXPECT_EQ(run_sim({"--set", "contact.restitution=1.5", "-o", (d / "out").string()}, d / "log3"), 2);
  EXPECT_NE(slurp(d / "log3").find("contact.restitution"), std::string::npos) << slurp(d / "log3");
  EXPECT_NE(slurp(d / "log3").find("allowed"), std::string::npos) << slurp(d / "log3");
  // --ar is read as typed, like any override: a negative value is out of range, not "not given"
  for (const char* ar : {"-1", "0", "4.5", "abc"}) {
    EXPECT_EQ(run_sim({"--ar", ar, "-o", (d / "out").string(), "-q"}, d / "log4"), 2) << ar;
    EXPECT_NE(slurp(d / "log4").find("drum.aspect_ratio"), std::string::npos) << ar << ": " << slurp(d / "log4");
  }
  EXPECT_EQ(run_sim({"--version"}, d / "log7"), 0);
  EXPECT_EQ(slurp(d / "log7").rfind("tumbler-sim ", 0), 0u) << slurp(d / "log7");
  EXPECT_EQ(run_sim({"--ar", "2.5000001", "--print-scene"}, d / "log5"), 0);
  EXPECT_NE(slurp(d / "log5").find("aspect_ratio = 2.5000001"), std::string::npos) << "the typed value, not 6 decimals";
  for (const std::vector<std::string>& bad : {std::vector<std::string>{"-j", "-3"}, {"-j", "0"}, {"--max-steps", "-5"}})
    EXPECT_EQ(run_sim({bad[0], bad[1], "-s", scene.string(), "-o", (d / "out").string(), "-q"}, d / "log6"), 2)
        << bad[0] << " " << bad[1];
}

TEST(Cli, UnstableRunStopsWithMessageAndKeepsFailedState) {
  const fs::path d = temp_dir("unstable");
  const fs::path scene = write_scene(d,
      "kind = \"box\"\n[gravity]\ng = [0.0, 0.0, 0.0]\n"
      "[box]\nlo = [-5.0, -5.0, -5.0]\nhi = [5.0, 5.0, 5.0]\nend_time = 1.0\n"
      "[[species]]\nname = \"s\"\nradius = 0.5\n"
      "[[particles]]\nspecies = \"s\"\nposition = [-0.6, 0.0, 0.0]\nvelocity = [30.0, 0.0, 0.0]\n"
      "[[particles]]\nspecies = \"s\"\nposition = [0.6, 0.0, 0.0]\nvelocity = [-30.0, 0.0, 0.0]\n");
  EXPECT_EQ(run_sim({"-s", scene.string(), "-o", (d / "out").string(), "-q"}, d / "log"), 4);
  const std::string log = slurp(d / "log");
  EXPECT_NE(log.find("time.max_overlap"), std::string::npos) << log;
  EXPECT_TRUE(fs::exists(d / "out" / "failed.h5"));
  EXPECT_NE(slurp(d / "out" / "summary.json").find("\"failure\""), std::string::npos);
  // with the guard widened the same scene runs to the end
  EXPECT_EQ(run_sim({"-s", scene.string(), "-o", (d / "out2").string(), "-q", "--set", "time.max_overlap=1"},
                    d / "log2"), 0) << slurp(d / "log2");
}
