// The work-sharing queue with stealing (chunk_queue.hpp) and what it promises the contact pass:
// every index taken exactly once however unevenly the threads run, and totals that do not depend
// on the thread count; and the motion bounds the drift fills as it goes.
#include "chunk_queue.hpp"
#include "forces.hpp"
#include "integrator.hpp"
#include "neighbor.hpp"
#include "sim_fixtures.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <atomic>
#include <initializer_list>
#include <chrono>
#include <random>
#include <thread>
#include <vector>

using namespace tumbler;
using namespace tumbler::testing;

namespace {

// Runs a queue over n indices with `threads` threads; thread 0 starts only once all but `left`
// chunks are done (or after 20 s). Returns the thread that ran each chunk, and counts per index
// in `hits`.
std::vector<int> run_queue(std::size_t n, std::size_t chunk, int threads, std::size_t left,
                           std::vector<std::atomic<int>>& hits) {
  ChunkQueue q(n, chunk, threads);
  std::vector<int> ran(q.chunks(), -1);
  std::atomic<std::size_t> done{0};
#pragma omp parallel num_threads(threads)
  {
    const int t = omp_get_thread_num();
    if (t == 0) {
      const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
      while (done.load() + left < q.chunks() && std::chrono::steady_clock::now() < give_up)
        std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
    std::size_t c = 0;
    while (q.next(t, c)) {
      ran[c] = t;
      for (std::size_t i = q.begin(c); i < q.end(c); ++i) hits[i].fetch_add(1);
      done.fetch_add(1);
    }
  }
  return ran;
}

// The chunks q hands out to calls of next() by these threads in turn (a failed call: none).
std::vector<std::size_t> taken_in_turn(ChunkQueue& q, std::initializer_list<int> threads) {
  std::vector<std::size_t> got;
  std::size_t c = 0;
  for (int t : threads) got.push_back(q.next(t, c) ? c : static_cast<std::size_t>(-1));
  return got;
}

}  // namespace

TEST(ChunkQueue, EveryIndexOnceAndTheLateThreadsWorkTaken) {
  const std::size_t n = 10007, chunk = 13;  // a last chunk of 10007 - 769 * 13 = 10
  for (int threads : {1, 2, 3, 4}) {
    // Thread 0's own range is chunks [0, 770 / threads); when it starts, at most a quarter of that
    // is left anywhere, so the others have run at least the rest of its range.
    const std::size_t own_end = 770 / static_cast<std::size_t>(threads);
    std::vector<std::atomic<int>> hits(n);
    const std::vector<int> ran = run_queue(n, chunk, threads, threads > 1 ? own_end / 4 : 770, hits);
    for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "index " << i << ", " << threads << " threads";
    ASSERT_EQ(ran.size(), 770u);
    if (threads == 1) continue;
    std::size_t stolen = 0;
    for (std::size_t c = 0; c < own_end; ++c) stolen += ran[c] != 0;
    EXPECT_GE(stolen, own_end - own_end / 4) << threads << " threads";
  }
}

TEST(ChunkQueue, OwnersTakeFromTheFrontThievesFromTheBack) {
  // 10 chunks, thread 0's 0-4 and thread 1's 5-9, taken one call at a time: thread 1 runs its own
  // in order, then the back of thread 0's, while thread 0 takes its own from the front.
  ChunkQueue q(100, 10, 2);
  EXPECT_EQ(taken_in_turn(q, {1, 1, 1, 1, 1, 1, 0, 1, 0, 0}),
            (std::vector<std::size_t>{5, 6, 7, 8, 9, 4, 0, 3, 1, 2}));
  std::size_t c = 0;
  EXPECT_FALSE(q.next(0, c));
  EXPECT_FALSE(q.next(1, c));
  EXPECT_EQ(q.begin(4), 40u);
  EXPECT_EQ(q.end(9), 100u);
}

TEST(ChunkQueue, GivenFrontsSplitTheRanges) {
  // 10 chunks split at given fronts: thread 0 owns 0-2, thread 1 none, thread 2 3-6, thread 3 7-9
  // (a front past the end is clamped: the last thread of a second queue owns nothing). Each
  // thread's first chunk is its own front; thread 1 steals from the back of thread 2's range.
  ChunkQueue q(100, 10, std::vector<std::size_t>{0, 3, 3, 7});
  EXPECT_EQ(taken_in_turn(q, {0, 2, 3, 1, 1, 0, 0, 0, 2, 3}),
            (std::vector<std::size_t>{0, 3, 7, 6, 5, 1, 2, 4, 9, 8}));
  std::size_t c = 0;
  for (int t = 0; t < 4; ++t) EXPECT_FALSE(q.next(t, c));
  ChunkQueue clamped(100, 10, std::vector<std::size_t>{0, 5, 12});
  std::vector<int> hits(10, 0);
  while (clamped.next(2, c)) ++hits[c];  // thread 2 has none of its own: it takes everything
  EXPECT_EQ(hits, std::vector<int>(10, 1));
  // The even split's fronts, as the first constructor places them.
  EXPECT_EQ(ChunkQueue::even_front(100, 10, 2, 1), 5u);
  EXPECT_EQ(ChunkQueue::even_front(95, 10, 3, 2), 6u);
}

TEST(ChunkQueue, EmptyAndSmallerThanOneChunk) {
  ChunkQueue none(0, 64, 2);
  std::size_t c = 99;
  EXPECT_EQ(none.chunks(), 0u);
  EXPECT_FALSE(none.next(0, c));
  EXPECT_FALSE(none.next(1, c));
  ChunkQueue one(5, 64, 2);  // one chunk, in thread 1's range (chunks * 1 / 2 = 0 .. 1)
  ASSERT_EQ(one.chunks(), 1u);
  ASSERT_TRUE(one.next(0, c));  // thread 0 has none of its own: it takes thread 1's
  EXPECT_EQ(c, 0u);
  EXPECT_EQ(one.begin(c), 0u);
  EXPECT_EQ(one.end(c), 5u);
  EXPECT_FALSE(one.next(1, c));
  EXPECT_FALSE(one.next(0, c));
}

TEST(PairPass, TotalsAreTheSameForAnyThreadCount) {
  // 1331 overlapping spheres (spacing 0.98 for diameter 1, jittered, random velocities) over a
  // floor of 400 fixed spheres given velocities (as a moving wall's): over 3000 pairs, so the pass
  // runs in parallel. The elastic energy and the wall's power are sums over pairs; they must be
  // the same bit for bit with 1 to 4 threads, as the energy guard and the wall's work in the
  // checkpoint (kill-and-resume) rest on them.
  const ContactLaw law = law_from(0.5, 0.05, 0.25, 0.5);
  const Model m = box_model({sphere("s", 0.5, 0.5), sphere("wall", 0.5, 0.5, true)}, law, 1e-3, Vec3(0, 0, -2),
                            Vec3(11, 11, 11), {true, true, false}, Vec3(0, 0, -9.81), 1.0);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<P> ps;
  for (int k = 0; k < 1331; ++k) {
    const Vec3 x(0.98 * (k % 11) + 0.5, 0.98 * ((k / 11) % 11) + 0.5, 0.98 * (k / 121) + 0.5);
    ps.push_back({0, x + 0.005 * Vec3(u(rng), u(rng), u(rng)), Vec3(u(rng), u(rng), u(rng)),
                  Vec3(u(rng), u(rng), u(rng))});
  }
  for (int k = 0; k < 400; ++k)
    ps.push_back({1, Vec3(0.55 * (k % 20) + 0.3, 0.55 * (k / 20) + 0.3, -0.48), Vec3(u(rng), u(rng), 0.0)});
  State s0 = make_state(m, ps);
  build_list(m, s0);
  ASSERT_GT(s0.pairs.size(), 3000u);
  Predicted pred;
  pred.v.assign(s0.v.begin(), s0.v.begin() + s0.n_bulk);
  pred.w.assign(s0.w.begin(), s0.w.begin() + s0.n_bulk);
  const int threads = omp_get_max_threads();
  std::vector<ForceCounters> totals;
  for (int nt : {1, 2, 3, 4}) {
    omp_set_num_threads(nt);
    State s = s0;
    PairForces pf;
    totals.push_back(compute_pair_forces(m, s, pred, PairType::SphereSphere, nullptr, pf));
  }
  omp_set_num_threads(threads);
  const ForceCounters& one = totals[0];
  ASSERT_GT(one.contacts, 3000);
  EXPECT_GT(one.elastic_energy, 0.0);
  EXPECT_NE(one.wall_power, 0.0);
  for (std::size_t k = 1; k < totals.size(); ++k) {
    SCOPED_TRACE(::testing::Message() << k + 1 << " threads");
    EXPECT_EQ(totals[k].contacts, one.contacts);
    EXPECT_EQ(totals[k].elastic_energy, one.elastic_energy);
    EXPECT_EQ(totals[k].wall_power, one.wall_power);
    EXPECT_EQ(totals[k].max_overlap, one.max_overlap);
    EXPECT_EQ(totals[k].max_overlap_pair, one.max_overlap_pair);
  }
}

TEST(Drift, MotionBoundsAreBoundMotionsForAnyThreadCount) {
  // The drift fills the spheroid passes' motion bounds as it moves each particle, the wall's in
  // move_wall's split (drift_and_predict). They must be bound_motion()'s of the state it leaves,
  // bit for bit, with 1 to 4 threads: a mixed bulk of 1500 spheres and spheroids with random
  // velocities, spins and missed drifts (shift, turn), and a turning wall of 300 fixed spheres.
  const ContactLaw law = law_from(0.5, 0.05, 0.25, 0.5);
  const Model m = box_model({sphere("s", 0.5, 0.5), spheroid("e", 2.5, 0.5, 0.5), sphere("wall", 0.5, 0.5, true)},
                            law, 1e-3, Vec3(0, 0, -2), Vec3(16, 16, 16), {true, true, false}, Vec3(0, 0, -9.81), 1.0);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<P> ps;
  for (int k = 0; k < 1500; ++k) {
    const Vec3 x(1.1 * (k % 14) + 0.6, 1.1 * ((k / 14) % 14) + 0.6, 1.1 * (k / 196) + 0.6);
    ps.push_back({k % 2, x, Vec3(u(rng), u(rng), u(rng)), 10.0 * Vec3(u(rng), u(rng), u(rng)),
                  Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized()});
  }
  for (int k = 0; k < 300; ++k) ps.push_back({2, Vec3(0.8 * (k % 20), 0.8 * (k / 20), -1.0)});
  State s0 = make_state(m, ps);
  ASSERT_GE(s0.n_bulk, kParallelMin);
  for (int p = 0; p < s0.n_bulk; ++p) {
    s0.a[p] = Vec3(u(rng), u(rng), u(rng));
    s0.alpha[p] = Vec3(u(rng), u(rng), u(rng));
    s0.shift[p] = 1e-6 * Vec3(u(rng), u(rng), u(rng));
    if (p % 2) s0.turn[p] = 1e-5 * Vec3(u(rng), u(rng), u(rng));
  }
  s0.wall_omega = 0.7;
  const int threads = omp_get_max_threads();
  for (int nt : {1, 2, 3, 4}) {
    SCOPED_TRACE(::testing::Message() << nt << " threads");
    omp_set_num_threads(nt);
    State s = s0;
    Predicted pred;
    std::vector<double> motion;
    drift_and_predict(m, s, 0.3, pred, &motion);
    PairForces reference;
    bound_motion(m, s, reference);
    ASSERT_EQ(motion.size(), reference.motion.size());
    for (std::size_t p = 0; p < motion.size(); ++p) ASSERT_EQ(motion[p], reference.motion[p]) << "particle " << p;
    EXPECT_GT(motion[1], motion[0]);  // a spheroid's spin counts, a sphere's does not
    EXPECT_GT(motion.back(), 0.0);    // the wall turns
  }
  omp_set_num_threads(threads);
}
