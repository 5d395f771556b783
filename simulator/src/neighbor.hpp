// Verlet list of candidate pairs, built with a cell grid and kept while no particle has moved
// more than half the skin since the build.
//
// Fits the shapes present: the cell size is set by the largest "ordinary" particle (bulk and
// small fixed ones); fixed particles much larger than that (a plane made of one huge sphere) are
// kept out of the grid and tested against every bulk particle directly. Only pairs with at least
// one bulk particle are listed: fixed particles are never searched against each other. Each bulk
// particle searches the 27 cells around its own, less those whose box lies beyond its reach (its
// radius + the largest + skin: a sphere among spheroids skips many), reading the cell members'
// positions and radii from one array in cell order.
// Contact history (the tangential spring) is carried over from the old list to the new one.
#pragma once

#include "model.hpp"
#include "state.hpp"

namespace tumbler {

// Minimum-image separation b - a on the periodic axes of the domain.
// In scalars, the vector formed once at the end: correcting one component of an Eigen vector in
// place made g++ 12 store it to the stack over the vector's earlier store and reload the pair
// (a store-forwarding stall, about 10 % of the sphere pass's samples in perf); this way the
// sphere contact pass is 27 % faster and the drift, which measures displacements with it, 20 %.
inline Vec3 min_image(const Domain& d, const Vec3& a, const Vec3& b) {
  double r[3] = {b.x() - a.x(), b.y() - a.y(), b.z() - a.z()};
  for (int k = 0; k < 3; ++k) {
    if (!d.periodic[k]) continue;
    const double L = d.hi[k] - d.lo[k];
    r[k] -= L * std::floor(r[k] / L + 0.5);  // floor inlines; std::round is a libm call
  }
  return Vec3(r[0], r[1], r[2]);
}

// The two largest squared displacements of bulk particles since the list was built (periodic
// axes: nearest image), which list_needs_rebuild weighs against the skin. The drift measures them
// as it moves the particles (drift_and_predict).
struct Displacements {
  double first = 0.0, second = 0.0;
  void add(double m) {
    if (m > first) second = first, first = m;
    else if (m > second) second = m;
  }
  void merge(const Displacements& o) { add(o.first), add(o.second); }
};

// Squared displacement of bulk particle p since the build.
[[gnu::always_inline]] inline double displacement2(const Domain& d, const State& state, int p) {
  return min_image(d, state.x_at_build[p], state.x[p]).squaredNorm();
}

// The bulk's Displacements, measured now (in parallel).
Displacements bulk_displacements(const Model& model, const State& state);

struct NeighborStats {
  long builds = 0;
  long pairs = 0;  // in the current list
};

// The fixed particle farthest from the wall's rotation axis (-1 if none): when the wall turns,
// it moves the most, so it alone stands for all fixed particles in list_needs_rebuild.
int farthest_fixed(const Model& model, const State& state);
// True when the list may miss a pair (or no list exists): under Model::Rebuild::HalfSkin when some
// particle moved more than skin/2 since the last build, under TwoLargest when the two largest
// displacements (the fixed particles counted once, as they never pair with each other) add up to
// more than the skin. `bulk`: the bulk's displacements at the current positions.
bool list_needs_rebuild(const Model& model, const State& state, int farthest_fixed, const Displacements& bulk);
// Rebuild state.pairs (sorted by (i, j)), carrying history over; records x_at_build.
void build_list(const Model& model, State& state);

}  // namespace tumbler
