#include "reorder.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace tumbler {

namespace {

// The low 21 bits of v, spread to every third bit.
std::uint64_t spread3(std::uint64_t v) {
  v &= 0x1fffff;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

template <class T>
void permute(std::vector<T>& a, const std::vector<int>& order) {
  if (a.size() < order.size()) return;  // not per particle (or not yet sized)
  std::vector<T> old(a.begin(), a.begin() + static_cast<std::ptrdiff_t>(order.size()));
  for (std::size_t q = 0; q < order.size(); ++q) a[q] = old[static_cast<std::size_t>(order[q])];
}

// The side of a plane through the bulk's median along direction u on which each particle lies,
// for the u of 13 (the axes, the face and the body diagonals) that the fewest listed bulk pairs
// cross: the cut between the halves of the numbering, which is where two threads meet.
std::vector<bool> halves(const State& s) {
  const int nb = s.n_bulk;
  std::vector<bool> best(static_cast<std::size_t>(nb), false), side(static_cast<std::size_t>(nb));
  long fewest = -1;
  std::vector<double> proj(static_cast<std::size_t>(nb)), sorted;
  for (int a = -1; a <= 1; ++a)
    for (int b = -1; b <= 1; ++b)
      for (int c = 0; c <= 1; ++c) {
        // one of each pair of opposite directions: the last non-zero component positive
        if (c == 0 && (b < 0 || (b == 0 && a <= 0))) continue;
        const Vec3 u = Vec3(a, b, c).normalized();
        for (int p = 0; p < nb; ++p) proj[p] = u.dot(s.x[p]);
        sorted = proj;
        std::nth_element(sorted.begin(), sorted.begin() + nb / 2, sorted.end());
        const double median = sorted[static_cast<std::size_t>(nb / 2)];
        for (int p = 0; p < nb; ++p) side[p] = proj[p] >= median;
        long cross = 0;
        for (const Pair& pr : s.pairs)
          if (pr.j < nb) cross += side[pr.i] != side[pr.j];
        if (fewest < 0 || cross < fewest) fewest = cross, best = side;
      }
  return best;
}

}  // namespace

bool reorder_bulk(const Model& model, State& s) {
  const int nb = s.n_bulk;
  if (nb < 2) return false;
  double cell = 0.0;
  Vec3 lo = s.x[0];
  for (int p = 0; p < nb; ++p) {
    cell = std::max(cell, 2.0 * model.species[s.species[p]].radius);
    lo = lo.cwiseMin(s.x[p]);
  }
  // The two halves of the numbering on either side of the best plane (bit 63), each in Morton
  // order (bits 0-62).
  const std::vector<bool> upper = halves(s);
  std::vector<std::uint64_t> key(nb);
  for (int p = 0; p < nb; ++p) {
    const Vec3 c = (s.x[p] - lo) / cell;
    auto bits = [&](int k) { return spread3(static_cast<std::uint64_t>(std::max(0.0, c[k]))); };
    key[p] = bits(0) | bits(1) << 1 | bits(2) << 2 | static_cast<std::uint64_t>(upper[p]) << 63;
  }
  std::vector<int> order(nb);  // order[new slot] = old slot
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return key[a] < key[b]; });
  bool moved = false;
  for (int q = 0; q < nb && !moved; ++q) moved = order[q] != q;
  if (!moved) return false;

  if (s.id.empty()) {
    s.id.resize(nb);
    std::iota(s.id.begin(), s.id.end(), 0);
  }
  for (auto* a : {&s.x, &s.v, &s.w, &s.a, &s.alpha, &s.shift, &s.turn, &s.x_ref,
                  &s.x_at_build})
    permute(*a, order);
  permute(s.species, order);
  permute(s.q, order);
  permute(s.id, order);

  std::vector<int> slot(nb);  // slot[old] = new
  for (int q = 0; q < nb; ++q) slot[order[q]] = q;
  for (Pair& pr : s.pairs) {
    pr.i = slot[pr.i];
    if (pr.j < nb) pr.j = slot[pr.j];
    if (pr.i > pr.j) {  // the same pair seen from the other body
      std::swap(pr.i, pr.j);
      pr.xi = -pr.xi;
      pr.f_prev = -pr.f_prev;
      pr.has_warm = false;
    }
  }
  std::sort(s.pairs.begin(), s.pairs.end(),
            [](const Pair& a, const Pair& b) { return a.i < b.i || (a.i == b.i && a.j < b.j); });
  s.list_valid = false;
  return true;
}

}  // namespace tumbler
