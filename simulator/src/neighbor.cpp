#include "neighbor.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>

namespace tumbler {

bool list_needs_rebuild(const Model& model, const State& state) {
  if (!state.list_valid) return true;
  const double lim2 = 0.25 * model.skin * model.skin;
  const int n = state.n();
  int moved = 0;
#pragma omp parallel for reduction(| : moved) schedule(static) if (n >= kParallelMin)
  for (int p = 0; p < n; ++p) {
    if (min_image(model.domain, state.x_at_build[p], state.x[p]).squaredNorm() > lim2) moved = 1;
  }
  return moved != 0;
}

namespace {

// Uniform grid over the domain; along open axes, particles beyond the domain fall in the edge
// cells (so nothing is ever lost, only checked against more candidates).
struct Grid {
  Vec3 lo;
  Eigen::Vector3i dims;
  Vec3 inv_cell;
  std::array<bool, 3> periodic;

  int coord(const Vec3& x, int k) const {
    int c = static_cast<int>(std::floor((x[k] - lo[k]) * inv_cell[k]));
    if (periodic[k]) {
      c %= dims[k];
      if (c < 0) c += dims[k];
    } else {
      c = std::clamp(c, 0, dims[k] - 1);
    }
    return c;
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

void carry_history(const std::vector<Pair>& old_pairs, std::vector<Pair>& pairs) {
  std::size_t o = 0;
  for (Pair& p : pairs) {
    while (o < old_pairs.size() &&
           (old_pairs[o].i < p.i || (old_pairs[o].i == p.i && old_pairs[o].j < p.j)))
      ++o;
    if (o < old_pairs.size() && old_pairs[o].i == p.i && old_pairs[o].j == p.j) {
      p.xi = old_pairs[o].xi;
      p.f_prev = old_pairs[o].f_prev;
      p.in_contact = old_pairs[o].in_contact;
    }
  }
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

  // Candidates per bulk particle i (all j > i), in parallel; each thread's output is per-i so the
  // concatenation is ordered by (i, j) whatever the thread count.
  std::vector<std::vector<int>> partners(nb);
  const double skin = model.skin;
#pragma omp parallel for schedule(dynamic, 64) if (nb >= kParallelMin)
  for (int i = 0; i < nb; ++i) {
    std::vector<int>& out = partners[i];
    const Vec3& xi = state.x[i];
    const double ri = model.species[state.species[i]].radius;
    int c[3];
    for (int k = 0; k < 3; ++k) c[k] = grid.coord(xi, k);
    int range[3][2];
    for (int k = 0; k < 3; ++k) {
      range[k][0] = c[k] - 1;
      range[k][1] = c[k] + 1;
      if (!grid.periodic[k]) {
        range[k][0] = std::max(range[k][0], 0);
        range[k][1] = std::min(range[k][1], grid.dims[k] - 1);
      } else if (grid.dims[k] < 3) {
        range[k][0] = 0;
        range[k][1] = grid.dims[k] - 1;
      }
    }
    for (int cz = range[2][0]; cz <= range[2][1]; ++cz)
      for (int cy = range[1][0]; cy <= range[1][1]; ++cy)
        for (int cx = range[0][0]; cx <= range[0][1]; ++cx) {
          const int wx = (cx + grid.dims[0]) % grid.dims[0];
          const int wy = (cy + grid.dims[1]) % grid.dims[1];
          const int wz = (cz + grid.dims[2]) % grid.dims[2];
          const int cell_id = grid.index(wx, wy, wz);
          for (int m = start[cell_id]; m < start[cell_id + 1]; ++m) {
            const int j = members[m];
            if (j <= i) continue;
            const double cut = ri + model.species[state.species[j]].radius + skin;
            if (min_image(model.domain, xi, state.x[j]).squaredNorm() < cut * cut) out.push_back(j);
          }
        }
    for (int j : oversize) {
      const double cut = ri + model.species[state.species[j]].radius + skin;
      if (min_image(model.domain, xi, state.x[j]).squaredNorm() < cut * cut) out.push_back(j);
    }
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
  }

  std::vector<Pair> pairs;
  std::size_t total = 0;
  for (const auto& v : partners) total += v.size();
  pairs.reserve(total);
  for (int i = 0; i < nb; ++i)
    for (int j : partners[i]) {
      Pair p;
      p.i = i;
      p.j = j;
      pairs.push_back(p);
    }
  carry_history(state.pairs, pairs);
  state.pairs = std::move(pairs);
  state.x_at_build = state.x;
  state.list_valid = true;
}

}  // namespace tumbler
