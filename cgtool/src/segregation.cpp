// Segregation index (segregation.hpp).
#include "segregation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tumbler::cg {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

SegregationResult segregation_index(const Grid& g, const std::vector<std::vector<double>>& rho,
                                    const std::vector<double>& u, int reference, bool rotating) {
  SegregationResult r;
  const std::size_t G = g.size(), nc = rho.size();
  std::vector<double> rb(G, 0.0);
  for (const auto& rq : rho)
    for (std::size_t k = 0; k < G; ++k) rb[k] += rq[k];
  double total = 0, mx = 0;
  std::vector<double> mass(nc, 0.0);
  for (std::size_t k = 0; k < G; ++k) {
    total += rb[k];
    mx = std::max(mx, rb[k]);
    for (std::size_t q = 0; q < nc; ++q) mass[q] += rho[q][k];
  }
  if (!(total > 0) || nc < 2) {
    r.S = r.M = kNaN;
    return r;
  }
  // Mixing entropy and its mixed value (the cell volume cancels).
  double Mt = 0, Mmix = 0;
  for (std::size_t q = 0; q < nc; ++q) {
    const double fbar = mass[q] / total;
    if (fbar > 0) Mmix += fbar * std::log(fbar) * total;
  }
  for (std::size_t k = 0; k < G; ++k)
    for (std::size_t q = 0; q < nc; ++q)
      if (rho[q][k] > 0 && rb[k] > 0) {
        const double phi = rho[q][k] / rb[k];
        Mt += rb[k] * phi * std::log(phi);
      }
  r.M = Mmix < 0 ? Mt / Mmix : kNaN;
  // Centre of circulation.
  auto point = [&](std::size_t k, double* p) {
    const int i = static_cast<int>(k % g.nx), j = static_cast<int>((k / g.nx) % g.ny), kk = static_cast<int>(k / (g.nx * static_cast<std::size_t>(g.ny)));
    p[0] = g.x(i);
    p[1] = g.xyz ? g.y(j) : 0.0;
    p[2] = g.z(kk);
  };
  bool found = false;
  if (rotating && u.size() == 3 * G) {
    // Bed: ρ at least half the median of the values above half the maximum.
    std::vector<double> vals;
    for (double x : rb)
      if (x >= 0.5 * mx) vals.push_back(x);
    std::nth_element(vals.begin(), vals.begin() + vals.size() / 2, vals.end());
    const double half = 0.5 * vals[vals.size() / 2];
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < G; ++k) {
      if (rb[k] < half || !std::isfinite(u[3 * k])) continue;
      const double sp = std::hypot(u[3 * k], u[3 * k + 1], u[3 * k + 2]);
      if (sp < best) {
        best = sp;
        point(k, r.centre);
        found = true;
      }
    }
  }
  if (!found) {
    double c[3] = {0, 0, 0}, p[3];
    for (std::size_t k = 0; k < G; ++k) {
      point(k, p);
      for (int a = 0; a < 3; ++a) c[a] += rb[k] * p[a];
    }
    for (int a = 0; a < 3; ++a) r.centre[a] = c[a] / total;
  }
  double ds = 0, db = 0, p[3];
  for (std::size_t k = 0; k < G; ++k) {
    point(k, p);
    const double d = std::hypot(p[0] - r.centre[0], p[1] - r.centre[1], p[2] - r.centre[2]);
    ds += rho[reference][k] * d;
    db += rb[k] * d;
  }
  r.d_ref = mass[reference] > 0 ? ds / mass[reference] : kNaN;
  r.d_bulk = db / total;
  r.S = r.d_ref < r.d_bulk ? r.M - 1.0 : 1.0 - r.M;
  return r;
}

void mean_sem(const std::vector<double>& v, double& mean, double& sem) {
  std::vector<double> f;
  for (double x : v)
    if (std::isfinite(x)) f.push_back(x);
  mean = sem = kNaN;
  if (f.empty()) return;
  double s = 0;
  for (double x : f) s += x;
  mean = s / static_cast<double>(f.size());
  if (f.size() < 2) return;
  double ss = 0;
  for (double x : f) ss += (x - mean) * (x - mean);
  sem = std::sqrt(ss / static_cast<double>(f.size() - 1) / static_cast<double>(f.size()));
}

}  // namespace tumbler::cg
