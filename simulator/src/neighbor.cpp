#include "neighbor.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>

namespace tumbler {

int farthest_fixed(const Model& model, const State& state) {
  int best = -1;
  double r2 = -1.0;
  for (int p = state.n_bulk; p < state.n(); ++p) {
    const Vec3 r = state.x_ref[p] - model.wall.centre;
    const double d2 = r.x() * r.x() + r.z() * r.z();
    if (d2 > r2) r2 = d2, best = p;
  }
  return best;
}

Displacements bulk_displacements(const Model& model, const State& state) {
  const int nb = state.n_bulk;
  Displacements all;
#pragma omp parallel if (nb >= kParallelMin)
  {
    Displacements mine;
#pragma omp for schedule(static) nowait
    for (int p = 0; p < nb; ++p) mine.add(displacement2(model.domain, state, p));
#pragma omp critical(tumbler_displacements)
    all.merge(mine);
  }
  return all;
}

bool list_needs_rebuild(const Model& model, const State& state, int farthest, const Displacements& bulk) {
  if (!state.list_valid) return true;
  // Fixed particles turn rigidly about the y axis: the one farthest from it moved the most.
  const double wall2 =
      farthest >= 0 ? min_image(model.domain, state.x_at_build[farthest], state.x[farthest]).squaredNorm() : 0.0;
  if (model.rebuild == Model::Rebuild::HalfSkin) {
    const double lim2 = 0.25 * model.skin * model.skin;
    return wall2 > lim2 || bulk.first > lim2;
  }
  // TwoLargest: a bulk-bulk pair closed by at most d1 + d2, a bulk-fixed one by at most d1 + d_wall.
  return std::sqrt(bulk.first) + std::sqrt(std::max(bulk.second, wall2)) > model.skin;
}

namespace {

struct IdPair {
  std::int32_t i, j;
};

// Uniform grid over the domain; along open axes, particles beyond the domain fall in the edge
// cells (so nothing is ever lost, only checked against more candidates).
struct Grid {
  Vec3 lo;
  Eigen::Vector3i dims;
  Vec3 inv_cell;
  std::array<bool, 3> periodic;

  // In double before the cast: a coordinate far outside (or not finite) must not overflow int.
  int coord(const Vec3& x, int k) const {
    double f = std::floor((x[k] - lo[k]) * inv_cell[k]);
    if (periodic[k]) f -= dims[k] * std::floor(f / dims[k]);
    if (!(f >= 0.0)) return 0;  // also NaN (the guards stop such a run after the step)
    return f >= dims[k] - 1 ? dims[k] - 1 : static_cast<int>(f);
  }
  int index(int cx, int cy, int cz) const { return (cz * dims[1] + cy) * dims[0] + cx; }
  int cells() const { return dims[0] * dims[1] * dims[2]; }
};

Grid make_grid(const Domain& d, double cell) {
  Grid g;
  g.lo = d.lo;
  g.periodic = d.periodic;
  for (int k = 0; k < 3; ++k) {
    const double L = d.hi[k] - d.lo[k];
    g.dims[k] = std::max(1, static_cast<int>(std::floor(L / cell)));
    g.dims[k] = std::min(g.dims[k], 512);
    g.inv_cell[k] = g.dims[k] / L;
  }
  return g;
}

// The new list from its (i, j) candidates (sorted), each pair written once: a pair both lists
// hold takes the old one's history (spring, forces, warm start, gap). An old pair still in
// contact that the new list lacks (its bodies separated by more than the skin within the step,
// which a skin below the step's relative displacement allows) is kept, so that its opening step is
// integrated like any other. (Built as Pairs and then merged, the list was copied three times:
// half of the build's time.)
std::vector<Pair> merge_history(const std::vector<Pair>& old_pairs, const std::vector<std::vector<IdPair>>& fresh) {
  std::size_t total = 0;
  for (const auto& v : fresh) total += v.size();
  std::vector<Pair> pairs;
  pairs.reserve(total + 64);  // (and room for a few old contacts the new list lacks)
  auto before = [](const Pair& a, const IdPair& b) { return a.i < b.i || (a.i == b.i && a.j < b.j); };
  std::size_t o = 0;
  for (const auto& v : fresh)
    for (const IdPair& p : v) {
      for (; o < old_pairs.size() && before(old_pairs[o], p); ++o)
        if (old_pairs[o].in_contact) pairs.push_back(old_pairs[o]);
      if (o < old_pairs.size() && old_pairs[o].i == p.i && old_pairs[o].j == p.j) {
        pairs.push_back(old_pairs[o++]);
      } else {
        Pair& q = pairs.emplace_back();
        q.i = p.i;
        q.j = p.j;
      }
    }
  for (; o < old_pairs.size(); ++o)
    if (old_pairs[o].in_contact) pairs.push_back(old_pairs[o]);
  return pairs;
}

}  // namespace

void build_list(const Model& model, State& state) {
  const int n = state.n();
  const int nb = state.n_bulk;
  double r_bulk = 0.0;  // largest bulk radius
  for (int p = 0; p < nb; ++p) r_bulk = std::max(r_bulk, model.species[state.species[p]].radius);
  // Fixed particles up to 2x the largest bulk one share the grid; bigger ones are "oversize".
  const double r_grid_max = std::max(r_bulk, 1e-12) * 2.0;
  std::vector<int> oversize;
  double r_max = r_bulk;
  for (int p = nb; p < n; ++p) {
    const double r = model.species[state.species[p]].radius;
    if (r > r_grid_max) oversize.push_back(p);
    else r_max = std::max(r_max, r);
  }
  const double cell = r_bulk + r_max + model.skin;  // any listed pair is at most one cell apart
  const Grid grid = make_grid(model.domain, cell);

  // Counting sort of grid particles into cells.
  std::vector<int> cell_of(n, -1), start(grid.cells() + 1, 0), members;
  for (int p = 0; p < n; ++p) {
    if (p >= nb && model.species[state.species[p]].radius > r_grid_max) continue;
    const Vec3& x = state.x[p];
    cell_of[p] = grid.index(grid.coord(x, 0), grid.coord(x, 1), grid.coord(x, 2));
    ++start[cell_of[p] + 1];
  }
  for (int c = 0; c < grid.cells(); ++c) start[c + 1] += start[c];
  members.resize(start.back());
  {
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (int p = 0; p < n; ++p)
      if (cell_of[p] >= 0) members[fill[cell_of[p]]++] = p;
  }

  // What the candidate loop reads of each grid particle, in cell order (contiguous per cell):
  // its position, wrapped into the domain on periodic axes as its cell coordinate is, and radius.
  struct Member {
    Vec3 x;
    double r;
  };
  const Domain& dom = model.domain;
  auto wrapped = [&](Vec3 x) {
    for (int k = 0; k < 3; ++k)
      if (dom.periodic[k]) x[k] -= (dom.hi[k] - dom.lo[k]) * std::floor((x[k] - dom.lo[k]) / (dom.hi[k] - dom.lo[k]));
    return x;
  };
  std::vector<Member> packed(members.size());
  for (std::size_t m = 0; m < members.size(); ++m)
    packed[m] = {wrapped(state.x[members[m]]), model.species[state.species[members[m]]].radius};

  // Candidates per bulk particle i (all j > i), in parallel. Each thread takes one contiguous
  // range of i and appends to its own list, so the concatenation in thread order is sorted by
  // (i, j) whatever the thread count.
  const double skin = model.skin;
  auto candidates = [&](int i, std::vector<int>& out) {
    out.clear();
    const Vec3 xi = wrapped(state.x[i]);
    const double ri = model.species[state.species[i]].radius;
    // A partner's centre lies within this of x_i; a cell whose box is farther (by more than a
    // relative 1e-12, for the rounding of the cell faces) is skipped.
    const double reach = ri + r_max + skin, reach2 = reach * reach * (1.0 + 1e-12);
    // Along each axis the neighbouring cells (wrapped once here: integer division in the cell
    // loop below would cost more than the distance checks), the shift that brings their members
    // to the image nearest x_i, and the squared distance from x_i to their slab.
    int cells[3][3], count[3];
    double shift[3][3], gap2[3][3];
    bool repeats = false;  // a periodic axis of fewer than 3 cells: every image, by min_image
    for (int k = 0; k < 3; ++k) {
      const int c = grid.coord(xi, k), dim = grid.dims[k];
      const double width = (dom.hi[k] - dom.lo[k]) / dim, period = dom.hi[k] - dom.lo[k];
      count[k] = 0;
      if (grid.periodic[k] && dim < 3) {
        repeats = true;
        for (int q = 0; q < dim; ++q) cells[k][count[k]] = q, shift[k][count[k]] = 0.0, gap2[k][count[k]++] = 0.0;
        continue;
      }
      for (int q = c - 1; q <= c + 1; ++q) {
        if (!grid.periodic[k] && (q < 0 || q >= dim)) continue;
        double gap = 0.0;
        if (q < c) gap = std::max(0.0, xi[k] - (dom.lo[k] + c * width));
        if (q > c) gap = std::max(0.0, dom.lo[k] + (c + 1) * width - xi[k]);
        cells[k][count[k]] = grid.periodic[k] ? (q + dim) % dim : q;
        shift[k][count[k]] = q < 0 ? -period : (q >= dim ? period : 0.0);
        gap2[k][count[k]++] = gap * gap;
      }
    }
    for (int a = 0; a < count[2]; ++a)
      for (int b = 0; b < count[1]; ++b)
        for (int c = 0; c < count[0]; ++c) {
          if (gap2[2][a] + gap2[1][b] + gap2[0][c] > reach2) continue;
          const int cell_id = grid.index(cells[0][c], cells[1][b], cells[2][a]);
          const int* first = members.data() + start[cell_id];
          const int* last = members.data() + start[cell_id + 1];
          const Vec3 image = xi - Vec3(shift[0][c], shift[1][b], shift[2][a]);  // x_i, seen from the cell
          // The members j > i within reach, appended without a branch (about one in ten is taken,
          // as good as at random): room for all, then cut back. With a branch per member and a
          // binary search for the first j > i, the neighbour stage at AR 2.5 took 0.087 ms/step
          // on 1 thread, 0.073 so.
          const int* m = first;
          const std::size_t base = out.size();
          out.resize(base + static_cast<std::size_t>(last - m));
          int* taken = out.data() + base;
          std::size_t n_taken = 0;
          for (; m < last; ++m) {
            const Member& other = packed[static_cast<std::size_t>(m - members.data())];
            const double cut = ri + other.r + skin;
            const Vec3 d = repeats ? min_image(dom, xi, other.x) : Vec3(other.x - image);
            taken[n_taken] = *m;
            n_taken += (d.squaredNorm() < cut * cut) & (*m > i);
          }
          out.resize(base + n_taken);
        }
    for (int j : oversize) {
      const double cut = ri + model.species[state.species[j]].radius + skin;
      if (min_image(model.domain, xi, state.x[j]).squaredNorm() < cut * cut) out.push_back(j);
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());  // tiny periodic axes: images repeat
  };

  const int n_threads = nb >= kParallelMin ? omp_get_max_threads() : 1;
  std::vector<std::vector<IdPair>> per_thread(n_threads);
#pragma omp parallel num_threads(n_threads)
  {
    const int t = omp_get_thread_num();
    const int i0 = static_cast<int>(static_cast<long>(nb) * t / n_threads);
    const int i1 = static_cast<int>(static_cast<long>(nb) * (t + 1) / n_threads);
    std::vector<IdPair>& mine = per_thread[t];
    mine.reserve(static_cast<std::size_t>(i1 - i0) * 8);
    std::vector<int> js;
    for (int i = i0; i < i1; ++i) {
      candidates(i, js);
      for (int j : js) mine.push_back({i, j});
    }
  }
  state.pairs = merge_history(state.pairs, per_thread);
  state.x_at_build = state.x;
  state.list_valid = true;
}

}  // namespace tumbler
