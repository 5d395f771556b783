// The Verlet list (neighbor.hpp) against a brute-force search over every pair: the same pairs,
// sorted by (i, j), for a mixture of radii, fixed particles of all sizes, periodic axes of many
// cells and of too few for a stencil, and positions outside the domain.
#include "neighbor.hpp"
#include "sim_fixtures.hpp"

#include <gtest/gtest.h>
#include <omp.h>

#include <random>
#include <utility>
#include <vector>

using namespace tumbler;
using namespace tumbler::testing;

namespace {

// Bulk particles of radius 0.5 and 0.92 (a sphere and an AR 2.5 spheroid's bounding sphere),
// fixed ones of 0.5 and 0.25, and one fixed sphere of radius 30 (kept out of the grid), at random
// in the box [0, Lx] x [0, Ly] x [0, Lz] spread by `spill` beyond it on every axis.
State random_particles(const Model& m, int n_bulk, int n_fixed, Vec3 size, double spill, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<P> ps;
  auto at = [&] {
    Vec3 x;
    for (int k = 0; k < 3; ++k) x[k] = -spill + (size[k] + 2.0 * spill) * u(rng);
    return x;
  };
  for (int p = 0; p < n_bulk; ++p) ps.push_back({p % 2, at()});
  for (int p = 0; p < n_fixed; ++p) ps.push_back({2 + p % 2, at()});
  ps.push_back({4, Vec3(0.5 * size.x(), 0.5 * size.y(), -30.0)});  // a floor of one huge sphere
  return make_state(m, ps);
}

Model mixture(Vec3 size, std::array<bool, 3> periodic, double skin) {
  Model m = box_model({sphere("small", 0.5, 1.0), spheroid("long", 2.5, 0.5, 1.0), sphere("wall", 0.5, 1.0, true),
                       sphere("bead", 0.25, 1.0, true), sphere("floor", 30.0, 1.0, true)},
                      law_from(0.5, 0.05, 0.5, 0.5), 1e-3, Vec3::Zero(), size, periodic, Vec3::Zero(), 1.0);
  m.skin = skin;
  return m;
}

std::vector<std::pair<int, int>> brute_force(const Model& m, const State& s) {
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < s.n_bulk; ++i)
    for (int j = i + 1; j < s.n(); ++j) {
      const double cut = m.species[s.species[i]].radius + m.species[s.species[j]].radius + m.skin;
      if (min_image(m.domain, s.x[i], s.x[j]).squaredNorm() < cut * cut) pairs.emplace_back(i, j);
    }
  return pairs;
}

void expect_list_matches(const Model& m, State s, int threads) {
  omp_set_num_threads(threads);
  build_list(m, s);
  omp_set_num_threads(1);
  std::vector<std::pair<int, int>> listed;
  for (const Pair& p : s.pairs) listed.emplace_back(p.i, p.j);
  const std::vector<std::pair<int, int>> expect = brute_force(m, s);
  EXPECT_EQ(listed.size(), expect.size());
  EXPECT_TRUE(listed == expect) << "the list differs from the brute-force search";
}

}  // namespace

TEST(NeighborList, MatchesBruteForceWithAPeriodicAxis) {
  // y periodic over 7 cells; x and z open, with particles up to 1.5 outside the box (they fall in
  // the edge cells); periodic coordinates outside [0, Ly) too.
  const Vec3 size(14.0, 14.0, 14.0);
  const Model m = mixture(size, {false, true, false}, 0.1);
  for (unsigned seed : {1u, 2u, 3u}) expect_list_matches(m, random_particles(m, 1500, 300, size, 1.5, seed), 2);
}

TEST(NeighborList, MatchesBruteForceOnAShortPeriodicAxis) {
  // Every axis periodic; z only 2 (2 r_max + skin) long, which gives fewer than 3 cells: every
  // image of a cell is searched.
  const double r_max = 0.5 * std::cbrt(2.5 * 2.5), skin = 0.2;
  const Vec3 size(9.0, 8.0, 2.0 * (2.0 * r_max + skin));
  const Model m = mixture(size, {true, true, true}, skin);
  expect_list_matches(m, random_particles(m, 300, 40, size, 0.0, 4), 1);
}
