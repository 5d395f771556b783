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
  std::vector<std::uint64_t> key(nb);
  for (int p = 0; p < nb; ++p) {
    const Vec3 c = (s.x[p] - lo) / cell;
    auto bits = [&](int k) { return spread3(static_cast<std::uint64_t>(std::max(0.0, c[k]))); };
    key[p] = bits(0) | bits(1) << 1 | bits(2) << 2;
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
