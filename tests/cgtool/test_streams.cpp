// Format 2.x: particle and contact streams with frames of their own, paired by step
// (cgtool/README.md). Each expectation is a 1.x file holding the frames that should be used,
// or the times and counts those frames have: paired frames give the fields of a 1.x file of
// just those frames (evenly spaced or not, with stride), the window's span is the paired
// frames' spacing, the default window is what every needed stream covers, a kinetic-only run
// uses every particle frame, contacts off leave the particle frames, complete frames are counted
// per stream, and a window the streams cannot serve is refused naming what they hold.
#include "coarse_grain.hpp"
#include "errors.hpp"
#include "synthetic.hpp"

#include <gtest/gtest.h>

#include <random>

namespace {

using namespace tumbler::cg;
using cgtest::Contact;
using cgtest::Frame;
using cgtest::Scene;
using cgtest::V3;

// Seven particles of two species near the origin (one far out), n frames `spacing` apart
// from t0, each with three particle contacts and one wall contact.
Scene cloud_scene() {
  Scene s;
  for (int p = 0; p < 7; ++p) {
    s.bulk_species.push_back(p % 2);
    s.bulk_mass.push_back(0.5 + 0.25 * p);
  }
  s.n_fixed = 1;
  return s;
}

std::vector<Frame> cloud_frames(int n, double spacing, double t0 = 0.0) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-0.4, 0.4), y(1.2, 1.8), vel(-1.0, 1.0);
  std::vector<Frame> frames;
  for (int f = 0; f < n; ++f) {
    Frame fr;
    fr.time = t0 + spacing * f;
    for (int p = 0; p < 7; ++p) {
      fr.x.push_back(p == 6 ? V3{4.0, y(rng), 0.3} : V3{u(rng), y(rng), u(rng)});
      fr.v.push_back(V3{vel(rng), vel(rng), vel(rng)});
    }
    for (auto [i, j] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{1, 3}, std::pair{3, 7}}) {
      Contact ct;
      ct.i = i;
      ct.j = j;
      for (int a = 0; a < 3; ++a) ct.point[a] = j < 7 ? 0.5 * (fr.x[i][a] + fr.x[j][a]) : fr.x[i][a] + 0.05;
      ct.force = V3{vel(rng), vel(rng), vel(rng)};
      fr.contacts.push_back(ct);
    }
    frames.push_back(fr);
  }
  return frames;
}

std::vector<Frame> pick(const std::vector<Frame>& all, const std::vector<int>& which) {
  std::vector<Frame> out;
  for (int k : which) out.push_back(all[k]);
  return out;
}

Scene v2(Scene s, double particle_interval, double contact_interval) {
  s.version = {2, 0};
  s.output_interval = particle_interval;
  s.contact_interval = contact_interval;
  return s;
}

Scene v1(Scene s, double interval) {
  s.version = {1, 1};
  s.output_interval = interval;
  return s;
}

Options grid(std::vector<std::string> fields) {
  Options o;
  o.nx = o.nz = 24;
  o.x_min = o.z_min = -1.5;
  o.x_max = o.z_max = 1.5;
  o.fields = std::move(fields);
  o.fields_given = true;
  return o;
}

void expect_same(const RunResult& a, const RunResult& b, const std::vector<std::string>& names) {
  ASSERT_EQ(a.frames, b.frames);
  EXPECT_EQ(a.total.t_first, b.total.t_first);
  EXPECT_EQ(a.total.t_last, b.total.t_last);
  for (const char* g : {"bulk", "spheres", "spheroids"})
    for (const auto& name : names) {
      const auto& x = a.total.data.at(g).at(name);
      const auto& y = b.total.data.at(g).at(name);
      ASSERT_EQ(x.size(), y.size());
      for (std::size_t k = 0; k < x.size(); ++k) ASSERT_EQ(x[k], y[k]) << g << " " << name << " " << k;
    }
}

const std::vector<std::string> kAll = {"density", "kinetic_stress", "contact_stress"};

TEST(Streams, ContactsEverySecondParticleFrameGiveTheFieldsOfThosePairedFrames) {
  const std::string dir = cgtest::temp_dir("streams_even");
  const std::vector<Frame> all = cloud_frames(9, 0.01);
  cgtest::write_trajectory(dir + "/v2.h5", v2(cloud_scene(), 0.01, 0.02), all, pick(all, {0, 2, 4, 6, 8}));
  cgtest::write_trajectory(dir + "/even.h5", v1(cloud_scene(), 0.02), pick(all, {0, 2, 4, 6, 8}));
  cgtest::write_trajectory(dir + "/fourth.h5", v1(cloud_scene(), 0.04), pick(all, {0, 4, 8}));
  for (int threads : {1, 2}) {
    RunResult a = coarse_grain(dir + "/v2.h5", grid(kAll), threads, false);
    EXPECT_EQ(a.frames, 5);
    expect_same(a, coarse_grain(dir + "/even.h5", grid(kAll), threads, false), kAll);
    // stride counts paired frames: every 2nd of them is every 4th particle frame.
    Options strided = grid(kAll);
    strided.stride = 2;
    expect_same(coarse_grain(dir + "/v2.h5", strided, threads, false),
                coarse_grain(dir + "/fourth.h5", grid(kAll), threads, false), kAll);
  }
}

TEST(Streams, UnevenlyPairedFramesAreReadOneByOne) {
  // Contact frames at particle frames 0, 1, 3, 6, 7 and one at a step with no particle frame
  // (t = 0.035, step 35), which no CG frame uses.
  const std::string dir = cgtest::temp_dir("streams_uneven");
  const std::vector<Frame> all = cloud_frames(9, 0.01);
  std::vector<Frame> contacts = pick(all, {0, 1, 3});
  contacts.push_back(cloud_frames(1, 0.0, 0.035)[0]);
  for (int k : {6, 7}) contacts.push_back(all[k]);
  cgtest::write_trajectory(dir + "/v2.h5", v2(cloud_scene(), 0.01, 0.01), all, contacts);
  cgtest::write_trajectory(dir + "/ref.h5", v1(cloud_scene(), 0.01), pick(all, {0, 1, 3, 6, 7}));
  expect_same(coarse_grain(dir + "/v2.h5", grid(kAll), 2, false), coarse_grain(dir + "/ref.h5", grid(kAll), 2, false),
              kAll);
  Options strided = grid(kAll);
  strided.stride = 2;  // paired frames 0, 3, 7
  cgtest::write_trajectory(dir + "/ref2.h5", v1(cloud_scene(), 0.01), pick(all, {0, 3, 7}));
  expect_same(coarse_grain(dir + "/v2.h5", strided, 1, false), coarse_grain(dir + "/ref2.h5", grid(kAll), 1, false),
              kAll);
}

TEST(Streams, WindowSpanIsTheSpacingOfThePairedFrames) {
  // Half a rotation every 0.5; paired frames 0, 0.2, .., 0.8 stand for 5 × 0.2 = 1.0: two halves
  // (with the particle interval 0.1 the span would be 0.9: one).
  const std::string dir = cgtest::temp_dir("streams_span");
  Scene s = cloud_scene();
  s.omega = 2 * 3.141592653589793;
  const std::vector<Frame> all = cloud_frames(9, 0.1);
  cgtest::write_trajectory(dir + "/v2.h5", v2(s, 0.1, 0.2), all, pick(all, {0, 2, 4, 6, 8}));
  cgtest::write_trajectory(dir + "/ref.h5", v1(s, 0.2), pick(all, {0, 2, 4, 6, 8}));
  const Options o = grid({"density", "contact_stress", "segregation"});
  RunResult a = coarse_grain(dir + "/v2.h5", o, 1, false), b = coarse_grain(dir + "/ref.h5", o, 1, false);
  ASSERT_EQ(a.halves.size(), 2u);
  ASSERT_EQ(b.halves.size(), 2u);
  for (std::size_t h = 0; h < 2; ++h) {
    EXPECT_EQ(a.halves[h].frames, b.halves[h].frames);
    EXPECT_EQ(a.halves[h].S, b.halves[h].S);
  }
}

TEST(Streams, DefaultWindowIsWhatEveryNeededStreamCovers) {
  // Particles 0 .. 0.19 every 0.01, contacts 0.10 .. 0.18 every 0.02.
  const std::string dir = cgtest::temp_dir("streams_window");
  const std::vector<Frame> all = cloud_frames(20, 0.01);
  const std::vector<int> paired = {10, 12, 14, 16, 18};
  cgtest::write_trajectory(dir + "/v2.h5", v2(cloud_scene(), 0.01, 0.02), all, pick(all, paired));
  RunResult c = coarse_grain(dir + "/v2.h5", grid(kAll), 1, false);
  EXPECT_EQ(c.resolved.t_start, all[10].time);
  EXPECT_EQ(c.resolved.t_end, all[18].time);
  cgtest::write_trajectory(dir + "/paired.h5", v1(cloud_scene(), 0.02), pick(all, paired));
  expect_same(c, coarse_grain(dir + "/paired.h5", grid(kAll), 1, false), kAll);
  // Without contact fields: every particle frame, over the particles' whole range.
  const std::vector<std::string> kinetic = {"density", "momentum", "kinetic_stress"};
  RunResult k = coarse_grain(dir + "/v2.h5", grid(kinetic), 1, false);
  EXPECT_EQ(k.resolved.t_start, all[0].time);
  EXPECT_EQ(k.resolved.t_end, all[19].time);
  Scene no_contacts = v1(cloud_scene(), 0.01);
  no_contacts.contacts_written = false;
  std::vector<Frame> bare = all;
  for (Frame& f : bare) f.contacts.clear();
  cgtest::write_trajectory(dir + "/all.h5", no_contacts, bare);
  expect_same(k, coarse_grain(dir + "/all.h5", grid(kinetic), 1, false), kinetic);
  EXPECT_EQ(k.frames, 20);
  // An explicit window inside the contacts' range, with stride: paired frames 0.12 and 0.16.
  Options w = grid(kAll);
  w.t_start = 0.115;
  w.t_end = 0.17;
  w.stride = 2;
  cgtest::write_trajectory(dir + "/two.h5", v1(cloud_scene(), 0.04), pick(all, {12, 16}));
  expect_same(coarse_grain(dir + "/v2.h5", w, 1, false), coarse_grain(dir + "/two.h5", grid(kAll), 1, false), kAll);
}

TEST(Streams, ContactsOffGiveEveryParticleFrame) {
  // /contacts@written = 0: the contact stream has no frames; the default fields skip the
  // contact ones and use every particle frame.
  const std::string dir = cgtest::temp_dir("streams_off");
  Scene s = v2(cloud_scene(), 0.01, 0.01);
  s.contacts_written = false;
  const std::vector<Frame> all = cloud_frames(6, 0.01);
  cgtest::write_trajectory(dir + "/v2.h5", s, all);
  Options o;
  o.nx = o.nz = 12;
  RunResult r = coarse_grain(dir + "/v2.h5", o, 1, false);
  EXPECT_EQ(r.frames, 6);
  EXPECT_EQ(r.needs.contact, false);
  ASSERT_EQ(r.notes.size(), 1u);
  EXPECT_NE(r.notes[0].find("/contacts@written = 0"), std::string::npos) << r.notes[0];
}

TEST(Streams, CompleteFramesAreCountedPerStream) {
  // A contact stream one frame short (its time series, or its last rows) loses that paired
  // frame only; a particle frame that fails rule 2 loses its pairing too.
  const std::vector<Frame> all = cloud_frames(5, 0.01);
  for (int cut : {0, 1, 2}) {
    const std::string dir = cgtest::temp_dir("streams_complete" + std::to_string(cut));
    Scene s = v2(cloud_scene(), 0.01, 0.01);
    if (cut == 0) s.short_contact_time = 1;
    if (cut == 1) s.short_contact_rows = 1;
    if (cut == 2) s.unindexed_last_frame = true;
    cgtest::write_trajectory(dir + "/v2.h5", s, all, all);
    RunResult c = coarse_grain(dir + "/v2.h5", grid(kAll), 1, false);
    EXPECT_EQ(c.frames, 4) << "cut " << cut;
    EXPECT_EQ(c.total.t_last, all[3].time) << "cut " << cut;
    RunResult k = coarse_grain(dir + "/v2.h5", grid({"density"}), 1, false);
    EXPECT_EQ(k.frames, cut == 2 ? 4 : 5) << "cut " << cut;
  }
  // Contacts written but not one contact frame complete: contact fields are refused, the
  // particle frames still serve the others.
  const std::string dir = cgtest::temp_dir("streams_complete_none");
  cgtest::write_trajectory(dir + "/v2.h5", v2(cloud_scene(), 0.01, 0.01), all, {});
  try {
    coarse_grain(dir + "/v2.h5", grid(kAll), 1, false);
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("has no complete contact frame"), std::string::npos) << e.what();
  }
  EXPECT_EQ(coarse_grain(dir + "/v2.h5", grid({"density"}), 1, false).frames, 5);
}

TEST(Streams, WindowTheStreamsCannotServeIsRefused) {
  const std::string dir = cgtest::temp_dir("streams_refused");
  const std::vector<Frame> all = cloud_frames(20, 0.01);
  cgtest::write_trajectory(dir + "/v2.h5", v2(cloud_scene(), 0.01, 0.02), all, pick(all, {10, 12, 14, 16, 18}));
  auto message = [&](const std::vector<std::string>& fields, double t0, double t1) -> std::string {
    Options o = grid(fields);
    o.t_start = t0;
    o.t_end = t1;
    try {
      coarse_grain(dir + "/v2.h5", o, 1, false);
    } catch (const InputError& e) {
      return e.what();
    }
    return "accepted";
  };
  const std::string path = "trajectory '" + dir + "/v2.h5': ";
  EXPECT_EQ(message(kAll, 0.0, 0.19), path +
                                          "window [0, 0.19] is not covered: particle frames 0 .. 0.19 every 0.01, "
                                          "contact frames 0.1 .. 0.18 every 0.02; choose window.t_start/t_end "
                                          "within 0.1 .. 0.18");
  EXPECT_EQ(message(kAll, 0.105, 0.115), path +
                                             "window [0.105, 0.115] holds no particle frame with a contact frame of "
                                             "the same step: particle frames 0 .. 0.19 every 0.01, contact frames "
                                             "0.1 .. 0.18 every 0.02; choose window.t_start/t_end within 0.1 .. 0.18");
  EXPECT_EQ(message({"density"}, 0.05, 0.5), path +
                                                 "window [0.05, 0.5] is not covered: particle frames 0 .. 0.19 every "
                                                 "0.01; choose window.t_start/t_end within 0 .. 0.19");
  EXPECT_NE(message(kAll, 0.3, 0.4).find("window [0.3, 0.4] is not covered"), std::string::npos);  // wholly after
  EXPECT_EQ(message({"density"}, 0.0, 0.19), "accepted");
  // No contact frame on a particle frame's step at all.
  std::vector<Frame> off = cloud_frames(3, 0.01, 0.005);
  cgtest::write_trajectory(dir + "/apart.h5", v2(cloud_scene(), 0.01, 0.01), all, off);
  try {
    coarse_grain(dir + "/apart.h5", grid(kAll), 1, false);
    ADD_FAILURE() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no contact frame has a particle frame of the same step"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
