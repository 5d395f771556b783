// Stress tests (slow label): drums of the most extreme spheroids, AR = 0.1 (discs) and AR = 4
// (needles), for 10^6 steps each through filling, settling and rotation. Asserted: no NaN, no
// failed contact solve, the largest overlap of the run stage below 2 % of the smallest semi-axis,
// and an iteration histogram that accounts for every kernel call.
//
// The drum is smaller than the paper's (R = 8, 300 + 300 particles, the same wall, Froude number
// and depth) so that 10^6 steps fit a test. The contacts are stiffer (t_c = 0.004, dt = 8e-5):
// at the paper's t_c = 0.05 the overlap of an avalanching grain is a few percent of the radius,
// which is ~50 % of a disc's half-thickness at AR = 0.1 (docs/performance.md has the figures); 2 %
// of the smallest semi-axis needs contacts over 100 times stiffer. (At t_c = 0.005 the AR 0.1
// drum reached 2.16 %: a disc driven into a wall sphere at an approach speed of about 1.3.)
#include "pair_kernels.hpp"
#include "scene.hpp"
#include "simulation.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numeric>
#include <string>

using namespace tumbler;

namespace {

void stress_drum(double ar) {
  char ar_text[32];
  std::snprintf(ar_text, sizeof ar_text, "%g", ar);
  const Scene scene = parse_scene(builtin_drum_toml(), "<builtin:drum>",
                                  {{"drum.aspect_ratio", ar_text},
                                   {"drum.radius", "8"},
                                   {"drum.n_spheres", "300"},
                                   {"drum.n_spheroids", "300"},
                                   {"contact.collision_time", "0.004"},
                                   {"fill.settle_min_time", "5"}});
  const Model& m = scene.model;
  const Species& sp = m.species[1];
  ASSERT_EQ(sp.shape, Shape::Spheroid);
  Simulation sim(m, scene.initial);
  sim.advance_stage();
  const std::int64_t steps = 1000000;
  for (std::int64_t k = 0; k < steps && sim.state().stage != Stage::Done; ++k) {
    sim.step();
    sim.advance_stage();
    ASSERT_TRUE(sim.failure().empty()) << "AR " << ar << " step " << k << ": " << sim.failure();
  }
  const RunCounters& c = sim.counters();
  EXPECT_EQ(c.steps, steps) << "the run ended early";
  EXPECT_EQ(sim.state().stage, Stage::Run) << "10^6 steps should end while the drum turns";
  EXPECT_TRUE(std::isfinite(sim.ke_per_particle_mgd()));
  std::printf("AR %g: %lld steps, t = %.1f, run-stage max overlap %.4f of the smallest semi-axis "
              "(%.4f while filling), %ld contacts\n",
              ar, static_cast<long long>(c.steps), sim.state().time, c.max_overlap, c.max_overlap_settle,
              c.contacts_last);
  for (int t = 1; t < kPairTypeCount; ++t) {
    const KernelCounters& kc = c.kernel[t];
    std::printf("  %-18s calls %llu, mean iterations %.2f, max %d, fallbacks %llu, failures %llu; histogram:",
                kPairTypeNames[t], static_cast<unsigned long long>(kc.calls),
                kc.calls ? static_cast<double>(kc.iterations) / static_cast<double>(kc.calls) : 0.0,
                kc.max_iterations, static_cast<unsigned long long>(kc.fallbacks),
                static_cast<unsigned long long>(kc.failures));
    for (int b = 0; b <= kc.max_iterations && b < KernelCounters::kBins; ++b)
      std::printf(" %llu", static_cast<unsigned long long>(kc.histogram[b]));
    std::printf("\n");
    EXPECT_GT(kc.calls, 0u) << kPairTypeNames[t];
    EXPECT_EQ(kc.failures, 0u) << kPairTypeNames[t];
    EXPECT_EQ(std::accumulate(kc.histogram.begin(), kc.histogram.end(), std::uint64_t{0}), kc.calls);
  }
  EXPECT_GT(c.max_overlap, 0.0);
  EXPECT_LT(c.max_overlap, 0.02) << "relative to the smallest semi-axis " << sp.min_semi_axis();
}

}  // namespace

TEST(StressDrum, DiscsAR01For1e6Steps) { stress_drum(0.1); }
TEST(StressDrum, NeedlesAR4For1e6Steps) { stress_drum(4.0); }
