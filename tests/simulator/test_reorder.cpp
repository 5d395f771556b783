// Renumbering the bulk along a space-filling curve (reorder.hpp): the dynamics and every file see
// the same particles, only the storage order changes.
#include "checkpoint.hpp"
#include "reorder.hpp"
#include "sim_fixtures.hpp"
#include "scene.hpp"
#include "h5.hpp"
#include "simulation.hpp"
#include "temp_dir.hpp"
#include "trajectory.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <set>
#include <tuple>

using namespace tumbler;
using tumbler::testing::TempDir;

namespace {

// A small mixed drum (R = 6, 80 spheres and 80 spheroids of AR 2.5) filled and rotating, with
// contacts between every pair type and their tangential springs loaded.
const Scene& drum() {
  static const Scene sc = parse_scene(builtin_drum_toml(), "<builtin:drum>",
                                      {{"drum.radius", "6"}, {"drum.n_spheres", "80"}, {"drum.n_spheroids", "80"},
                                       {"drum.aspect_ratio", "2.5"}, {"seed", "3"}});
  return sc;
}
const State& rotating_drum() {
  static const State s = [] {
    Simulation sim(drum().model, drum().initial);
    sim.advance_stage();
    while (sim.state().stage != Stage::Run) {
      sim.step();
      sim.advance_stage();
    }
    for (int k = 0; k < 500; ++k) sim.step();  // a flowing layer, sliding contacts
    return sim.state();
  }();
  return s;
}

// The largest |a - b| over the bulk, b's particles taken by id.
double largest_difference(const std::vector<Vec3>& a, const State& sb, const std::vector<Vec3>& b) {
  double worst = 0.0;
  for (int p = 0; p < sb.n_bulk; ++p) worst = std::max(worst, (a[particle_id(sb, p)] - b[p]).norm());
  return worst;
}

}  // namespace

TEST(Reorder, RenumbersSpatiallyAndKeepsEveryParticle) {
  State s = rotating_drum();
  const std::size_t pairs = s.pairs.size();
  ASSERT_TRUE(reorder_bulk(drum().model, s));
  ASSERT_EQ(static_cast<int>(s.id.size()), s.n_bulk);
  std::vector<int> ids = s.id;
  std::sort(ids.begin(), ids.end());
  for (int k = 0; k < s.n_bulk; ++k) ASSERT_EQ(ids[k], k);  // a permutation
  const State& o = rotating_drum();
  for (int p = 0; p < s.n_bulk; ++p) {
    const int q = s.id[p];
    EXPECT_EQ(s.x[p], o.x[q]);
    EXPECT_EQ(s.v[p], o.v[q]);
    EXPECT_EQ(s.species[p], o.species[q]);
    EXPECT_EQ(s.q[p].coeffs(), o.q[q].coeffs());
  }
  EXPECT_EQ(s.pairs.size(), pairs);
  for (std::size_t k = 0; k < s.pairs.size(); ++k) {
    EXPECT_LT(s.pairs[k].i, s.pairs[k].j);
    if (k > 0) {
      EXPECT_TRUE(std::tie(s.pairs[k - 1].i, s.pairs[k - 1].j) < std::tie(s.pairs[k].i, s.pairs[k].j));
    }
  }
  // Spatial order: bulk contacts between the two halves of the slots (the two threads' shares)
  // are about half of them before, and only those across the plane between the halves after.
  auto across = [](const State& st) {
    long n = 0, all = 0;
    for (const Pair& pr : st.pairs)
      if (pr.j < st.n_bulk && pr.in_contact) ++all, n += (pr.i < st.n_bulk / 2) != (pr.j < st.n_bulk / 2);
    return static_cast<double>(n) / static_cast<double>(all);
  };
  std::printf("bulk contacts across the halves: %.3f before, %.3f after\n", across(o), across(s));
  EXPECT_GT(across(o), 0.4);
  EXPECT_LT(across(s), 0.5 * across(o));
  // The halves lie on the two sides of a plane (normal along an axis or a diagonal of the grid).
  bool separated = false;
  for (int a = -1; a <= 1; ++a)
    for (int b = -1; b <= 1; ++b)
      for (int c = -1; c <= 1; ++c) {
        if (a == 0 && b == 0 && c == 0) continue;
        const Vec3 u(a, b, c);
        double first_max = -1e300, second_min = 1e300;
        for (int p = 0; p < s.n_bulk; ++p) {
          const double h = u.dot(s.x[p]);
          if (p < s.n_bulk / 2) first_max = std::max(first_max, h);
          else second_min = std::min(second_min, h);
        }
        separated = separated || first_max <= second_min;
      }
  EXPECT_TRUE(separated);
  EXPECT_FALSE(reorder_bulk(drum().model, s));  // sorted already: nothing moves
}

TEST(Reorder, TheDynamicsDoNotSeeTheOrder) {
  // The same drum stepped as it is and renumbered: the same motion, particle by particle, to
  // round-off (sums over a particle's contacts run in another order, swapped pairs' spheroid
  // solves start cold). The contact history must come along: a spring dropped or of the wrong
  // sign changes the velocities at once by ~mu g dt.
  State renumbered = rotating_drum();
  ASSERT_TRUE(reorder_bulk(drum().model, renumbered));
  Simulation a(drum().model, rotating_drum()), b(drum().model, renumbered);
  a.step(), b.step();
  const double dv1 = largest_difference(a.state().v, b.state(), b.state().v);
  const double dx1 = largest_difference(a.state().x, b.state(), b.state().x);
  for (int k = 0; k < 99; ++k) a.step(), b.step();
  const double dv100 = largest_difference(a.state().v, b.state(), b.state().v);
  std::printf("largest difference: after 1 step |dv| %.2e |dx| %.2e, after 100 |dv| %.2e\n", dv1, dx1, dv100);
  EXPECT_LT(dv1, 1e-12);
  EXPECT_LT(dx1, 1e-14);
  EXPECT_LT(dv100, 1e-9);
  EXPECT_EQ(a.counters().contacts_last, b.counters().contacts_last);
}

TEST(Reorder, TrajectoryAndContactsAreWrittenById) {
  State renumbered = rotating_drum();
  ASSERT_TRUE(reorder_bulk(drum().model, renumbered));
  Simulation a(drum().model, rotating_drum()), b(drum().model, renumbered);
  a.step(), b.step();
  TempDir dir;
  const std::string pa = dir / "a.h5", pb = dir / "b.h5";
  Model full = drum().model;  // values as computed, so that equal values stay equal
  full.output.precision = Precision::Double;
  for (auto [sim, path] : {std::pair{&a, pa}, std::pair{&b, pb}}) {
    auto w = TrajectoryWriter::create(path, full, sim->state());
    w->write_frame(Stream::Particles, sim->state());
    w->write_frame(Stream::Contacts, sim->state(), sim->contacts());
    w->finish();
  }
  const std::vector<Vec3> xa = read_frame_positions(pa, 0), xb = read_frame_positions(pb, 0);
  ASSERT_EQ(xa.size(), xb.size());
  double worst = 0;
  for (std::size_t p = 0; p < xa.size(); ++p) worst = std::max(worst, (xa[p] - xb[p]).norm());
  EXPECT_LT(worst, 1e-14);  // the same particle at each index of the file
  // The same contacts between the same ids, i < j, with the same force on i.
  auto keyed = [](const std::vector<ContactRecord>& cs) {
    std::vector<std::tuple<int, int, Vec3>> v;
    for (const ContactRecord& c : cs) {
      EXPECT_LT(c.i, c.j);
      v.emplace_back(c.i, c.j, c.force);
    }
    std::sort(v.begin(), v.end(), [](const auto& l, const auto& r) {
      return std::tie(std::get<0>(l), std::get<1>(l)) < std::tie(std::get<0>(r), std::get<1>(r));
    });
    return v;
  };
  const auto ca = keyed(read_frame_contacts(pa, 0)), cb = keyed(read_frame_contacts(pb, 0));
  ASSERT_EQ(ca.size(), cb.size());
  ASSERT_GT(ca.size(), 100u);
  double df = 0, fmax = 0;
  for (std::size_t k = 0; k < ca.size(); ++k) {
    ASSERT_EQ(std::get<0>(ca[k]), std::get<0>(cb[k]));
    ASSERT_EQ(std::get<1>(ca[k]), std::get<1>(cb[k]));
    df = std::max(df, (std::get<2>(ca[k]) - std::get<2>(cb[k])).norm());
    fmax = std::max(fmax, std::get<2>(ca[k]).norm());
  }
  EXPECT_LT(df, 1e-10 * fmax);
  // The per-particle constants by id too: both files list the same species for each index.
  auto species = [](const std::string& path) {
    return h5::File::open(path, h5::Access::Read).root().group("particles").group("bulk").read<std::int32_t>("species");
  };
  EXPECT_EQ(species(pa), species(pb));
}

TEST(Reorder, KilledAndResumedAcrossRenumberingsIsBitIdentical) {
  // A periodic gas of 1100 spheres (enough for the renumbering, kParallelMin = 1024) with friction
  // and damping, run 2500 steps straight and as 1500 + checkpoint + 1000: the renumberings at
  // steps 0, 1000 and 2000 fall on both sides of the checkpoint. One thread: ctest runs tests side
  // by side, and 2-thread processes on busy cores wait at every barrier.
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const ContactLaw law = tumbler::testing::law_from(0.5, 0.05, 0.25, 0.5);
  const Model m = tumbler::testing::box_model({tumbler::testing::sphere("s", 0.5, 0.5)}, law, 1e-3, Vec3(0, 0, 0),
                                              Vec3(13, 13, 13), {true, true, true}, Vec3::Zero(), 10.0);
  std::vector<tumbler::testing::P> ps;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int k = 0; k < 1100; ++k) {  // a jittered lattice of spacing 1.18 > one diameter
    const Vec3 x(1.18 * (k % 11) + 0.6, 1.18 * ((k / 11) % 10) + 0.6, 1.18 * (k / 110) + 0.6);
    ps.push_back({0, x, Vec3(u(rng), u(rng), u(rng))});
  }
  std::shuffle(ps.begin(), ps.end(), rng);  // insertion order: random in space
  State s0 = tumbler::testing::make_state(m, ps);
  s0.stage = Stage::Run;
  Simulation straight(m, s0);
  for (int k = 0; k < 2500; ++k) straight.step();
  ASSERT_FALSE(straight.state().id.empty());  // renumbered
  TempDir dir;
  Simulation first(m, s0);
  for (int k = 0; k < 1500; ++k) first.step();
  write_checkpoint(dir / "c.h5", m, first.state());
  Simulation resumed(m, read_checkpoint(dir / "c.h5").state);
  for (int k = 0; k < 1000; ++k) resumed.step();
  const State &a = straight.state(), &b = resumed.state();
  EXPECT_EQ(a.id, b.id);
  ASSERT_EQ(a.x.size(), b.x.size());
  EXPECT_EQ(std::memcmp(a.x.data(), b.x.data(), a.x.size() * sizeof(Vec3)), 0);
  EXPECT_EQ(std::memcmp(a.v.data(), b.v.data(), a.v.size() * sizeof(Vec3)), 0);
  EXPECT_GT(straight.counters().contacts_last, 0);
  omp_set_num_threads(threads);
}
