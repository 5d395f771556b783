// Derived fields (derive.hpp).
#include "derive.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tumbler::cg {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double nn(const double* n, const double* T) {  // n·T·n, T row-major 3×3
  double s = 0;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) s += n[a] * T[3 * a + b] * n[b];
  return s;
}

double ratio(double a, double b) { return b != 0.0 && std::isfinite(a) && std::isfinite(b) ? a / b : kNaN; }

double mean_over(const std::vector<double>& f, const std::vector<std::int32_t>& mask) {
  double s = 0;
  std::size_t n = 0;
  if (mask.size() != f.size()) return kNaN;
  for (std::size_t k = 0; k < f.size(); ++k)
    if (mask[k] && std::isfinite(f[k])) {
      s += f[k];
      ++n;
    }
  return n > 0 ? s / static_cast<double>(n) : kNaN;
}
}  // namespace

int field_components(const std::string& name) {
  if (name == "momentum" || name == "velocity" || name == "normal") return 3;
  if (name == "kinetic_stress" || name == "contact_stress") return 9;
  return 1;
}

std::vector<double> gradient(const Grid& g, const std::vector<double>& f, int axis) {
  std::vector<double> out(f.size(), kNaN);
  const int n[3] = {g.nx, g.ny, g.nz};
  const double h = axis == 0 ? g.dx : axis == 1 ? g.dy : g.dz;
  for (int k = 0; k < g.nz; ++k)
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        int idx[3] = {i, j, k};
        auto at = [&](int off) {
          int p[3] = {idx[0], idx[1], idx[2]};
          p[axis] += off;
          if (p[axis] < 0 || p[axis] >= n[axis]) return kNaN;
          return f[g.index(p[0], p[1], p[2])];
        };
        const double f0 = at(0), fm = at(-1), fp = at(1);
        double d = kNaN;
        if (!std::isfinite(f0)) {
        } else if (std::isfinite(fm) && std::isfinite(fp)) {
          d = (fp - fm) / (2 * h);
        } else if (std::isfinite(fp)) {
          const double fpp = at(2);
          d = std::isfinite(fpp) ? (-3 * f0 + 4 * fp - fpp) / (2 * h) : (fp - f0) / h;
        } else if (std::isfinite(fm)) {
          const double fmm = at(-2);
          d = std::isfinite(fmm) ? (3 * f0 - 4 * fm + fmm) / (2 * h) : (f0 - fm) / h;
        }
        out[g.index(i, j, k)] = d;
      }
  return out;
}

namespace {

// Time averages per group (constituents 0..nc-1, bulk nc = their sum).
struct Averages {
  int nc = 0;
  std::size_t G = 0;
  std::vector<std::vector<double>> rho, mom, vv, cs;  // [nc+1][G × 1, 3, 6, 9]
  std::vector<double> u, n;                           // barycentric velocity and n, [G × 3]
};

Averages time_averages(const Sums& s) {
  Averages A;
  A.nc = s.nc;
  A.G = s.G;
  const int nc = s.nc;
  const std::size_t G = s.G;
  const double inv = s.frames > 0 ? 1.0 / static_cast<double>(s.frames) : 0.0;
  A.rho.assign(nc + 1, std::vector<double>(G, 0.0));
  A.mom.assign(nc + 1, std::vector<double>(s.momentum ? 3 * G : 0, 0.0));
  A.vv.assign(nc + 1, std::vector<double>(s.kinetic ? 6 * G : 0, 0.0));
  A.cs.assign(nc + 1, std::vector<double>(s.contact ? 9 * G : 0, 0.0));
  auto average = [&](const std::vector<double>& src, int width, std::vector<std::vector<double>>& dst) {
    for (int q = 0; q < nc; ++q)
      for (std::size_t k = 0; k < dst[q].size(); ++k) {
        dst[q][k] = src[width * q * G + k] * inv;
        dst[nc][k] += dst[q][k];
      }
  };
  average(s.rho, 1, A.rho);
  average(s.mom, 3, A.mom);
  average(s.vv, 6, A.vv);
  average(s.cs, 9, A.cs);
  // u = Σ p^ν / ρ;  n = ŷ × u / |ŷ × u| = (u_z, 0, −u_x)/sqrt(u_x² + u_z²).
  A.u.assign(3 * G, kNaN);
  A.n.assign(3 * G, kNaN);
  if (!s.momentum) return A;
  for (std::size_t k = 0; k < G; ++k) {
    if (!(A.rho[nc][k] > 0)) continue;
    for (int a = 0; a < 3; ++a) A.u[3 * k + a] = A.mom[nc][3 * k + a] / A.rho[nc][k];
    const double ux = A.u[3 * k], uz = A.u[3 * k + 2], h = std::hypot(ux, uz);
    if (h > 0 && std::isfinite(h)) {
      A.n[3 * k] = uz / h;
      A.n[3 * k + 1] = 0.0;
      A.n[3 * k + 2] = -ux / h;
    }
  }
  return A;
}

// σ^{k,ν} = <Σ m v v ψ> − u ⊗ p^ν − p^ν ⊗ u + ρ^ν u ⊗ u (u: barycentric, time-averaged); 0 where ρ = 0.
std::vector<double> kinetic_stress(const Averages& A, int q) {
  static constexpr int sym[9] = {0, 1, 2, 1, 3, 4, 2, 4, 5};
  std::vector<double> T(9 * A.G, 0.0);
  const auto &u = A.u, &p = A.mom[q], &vv = A.vv[q];
  for (std::size_t k = 0; k < A.G; ++k) {
    if (!(A.rho[A.nc][k] > 0)) continue;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        T[9 * k + 3 * a + b] = vv[6 * k + sym[3 * a + b]] - u[3 * k + a] * p[3 * k + b] - p[3 * k + a] * u[3 * k + b] +
                               A.rho[q][k] * u[3 * k + a] * u[3 * k + b];
  }
  return T;
}

// The per-group fields: density, fractions, momentum, velocity, stresses and their n-n parts.
void group_fields(const Averages& A, int q, const Constituents& c, const Needs& needs,
                  std::map<std::string, std::vector<double>>& F, std::vector<double>& snk, std::vector<double>& snc) {
  const std::size_t G = A.G;
  const int nc = A.nc;
  const auto has = [&](const char* f) { return needs.fields.count(f) > 0; };
  const std::vector<double>& rb = A.rho[nc];
  if (has("density")) F["density"] = A.rho[q];
  if (has("volume_fraction")) {
    std::vector<double> phi(G, kNaN);
    for (std::size_t k = 0; k < G; ++k) phi[k] = q == nc ? (rb[k] > 0 ? 1.0 : kNaN) : ratio(A.rho[q][k], rb[k]);
    F["volume_fraction"] = phi;
  }
  if (has("solid_fraction")) {
    std::vector<double> sf(G, 0.0);
    for (int p = 0; p < nc; ++p)
      if (p == q || q == nc)
        for (std::size_t k = 0; k < G; ++k) sf[k] += A.rho[p][k] / c.material_density[p];
    F["solid_fraction"] = sf;
  }
  if (has("momentum")) F["momentum"] = A.mom[q];
  if (has("velocity")) {
    std::vector<double> uq(3 * G, kNaN);
    for (std::size_t k = 0; k < G; ++k)
      if (A.rho[q][k] > 0)
        for (int a = 0; a < 3; ++a) uq[3 * k + a] = A.mom[q][3 * k + a] / A.rho[q][k];
    F["velocity"] = uq;
  }
  std::vector<double> sk;
  if (needs.kinetic) {
    sk = kinetic_stress(A, q);
    if (has("kinetic_stress")) F["kinetic_stress"] = sk;
  }
  if (needs.contact && has("contact_stress")) F["contact_stress"] = A.cs[q];
  snk.assign(G, kNaN);
  snc.assign(G, kNaN);
  for (std::size_t k = 0; k < G; ++k) {
    if (!std::isfinite(A.n[3 * k])) continue;
    if (needs.kinetic) snk[k] = nn(&A.n[3 * k], &sk[9 * k]);
    if (needs.contact) snc[k] = nn(&A.n[3 * k], &A.cs[q][9 * k]);
  }
}

}  // namespace

Fields derive(const Sums& s, const Grid& g, const Constituents& c, const Vec3& gravity, const Needs& needs) {
  Fields out;
  out.groups = c.names;
  out.groups.push_back("bulk");
  out.frames = s.frames;
  out.t_first = s.t_first;
  out.t_last = s.t_last;
  const auto has = [&](const char* f) { return needs.fields.count(f) > 0; };
  const Averages A = time_averages(s);
  const int nc = A.nc;
  const std::size_t G = A.G;
  std::vector<std::vector<double>> snk(nc + 1), snc(nc + 1);
  for (int q = 0; q <= nc; ++q) group_fields(A, q, c, needs, out.data[out.groups[q]], snk[q], snc[q]);

  // Bulk: n, σ_n, g_n = g·n, ∇_n σ_n^k = n·∇(σ_n^k), the flowing layer.
  auto& bulk = out.data["bulk"];
  const std::vector<double>& n = A.n;
  if (has("normal")) bulk["normal"] = n;
  if (has("sigma_n_kinetic")) bulk["sigma_n_kinetic"] = snk[nc];
  if (has("sigma_n_contact")) bulk["sigma_n_contact"] = snc[nc];
  std::vector<double> gn(G, kNaN), grad(G, kNaN);
  for (std::size_t k = 0; k < G; ++k)
    if (std::isfinite(n[3 * k])) gn[k] = gravity[0] * n[3 * k] + gravity[1] * n[3 * k + 1] + gravity[2] * n[3 * k + 2];
  if (has("g_n")) bulk["g_n"] = gn;
  if (has("grad_n_sigma_n_kinetic")) {
    const std::vector<double> gx = gradient(g, snk[nc], 0), gz = gradient(g, snk[nc], 2);
    const std::vector<double> gy = g.xyz ? gradient(g, snk[nc], 1) : std::vector<double>(G, 0.0);
    for (std::size_t k = 0; k < G; ++k) grad[k] = n[3 * k] * gx[k] + n[3 * k + 1] * gy[k] + n[3 * k + 2] * gz[k];
    bulk["grad_n_sigma_n_kinetic"] = grad;
  }
  if (has("flowing")) out.flowing = flowing_layer(g, A.rho[nc], A.u, gravity);

  // Constituents: stress fractions, percolation velocity, Φ_k and Φ_g (docs/theory.md §4).
  const std::vector<double>& rb = A.rho[nc];
  for (int q = 0; q < nc; ++q) {
    auto& F = out.data[out.groups[q]];
    std::vector<double> fk(G, kNaN), fc(G, kNaN), du(G, kNaN), pk(G, kNaN), pg(G, kNaN);
    for (std::size_t k = 0; k < G; ++k) {
      fk[k] = ratio(snk[q][k], snk[nc][k]);
      fc[k] = ratio(snc[q][k], snc[nc][k]);
      if (s.momentum && A.rho[q][k] > 0 && std::isfinite(n[3 * k])) {
        double d = 0;
        for (int a = 0; a < 3; ++a) d += n[3 * k + a] * (A.mom[q][3 * k + a] / A.rho[q][k] - A.u[3 * k + a]);
        du[k] = d;
      }
      // Φ_k = (f^c − f^k) ∇_n σ_n^k / ρ;  Φ_g = (φ − f^c) g_n.
      pk[k] = (fc[k] - fk[k]) * ratio(grad[k], rb[k]);
      pg[k] = (ratio(A.rho[q][k], rb[k]) - fc[k]) * gn[k];
    }
    if (has("stress_fraction_kinetic")) F["stress_fraction_kinetic"] = fk;
    if (has("stress_fraction_contact")) F["stress_fraction_contact"] = fc;
    if (has("percolation_velocity")) F["percolation_velocity"] = du;
    if (has("Phi_k")) {
      out.phi_k_mean[out.groups[q]] = mean_over(pk, out.flowing);
      F["Phi_k"] = pk;
    }
    if (has("Phi_g")) {
      out.phi_g_mean[out.groups[q]] = mean_over(pg, out.flowing);
      F["Phi_g"] = pg;
    }
  }
  if (has("stress_fraction_kinetic")) bulk["stress_fraction_kinetic"] = std::vector<double>(G, 1.0);
  if (has("stress_fraction_contact")) bulk["stress_fraction_contact"] = std::vector<double>(G, 1.0);
  return out;
}

std::vector<std::int32_t> flowing_layer(const Grid& g, const std::vector<double>& rho, const std::vector<double>& u,
                                        const Vec3& gravity) {
  std::vector<std::int32_t> mask(g.size(), 0);
  for (int j = 0; j < g.ny; ++j) {
    // Bed density: the median of the values above half the maximum.
    std::vector<double> vals;
    double mx = 0;
    for (int k = 0; k < g.nz; ++k)
      for (int i = 0; i < g.nx; ++i) mx = std::max(mx, rho[g.index(i, j, k)]);
    if (!(mx > 0)) continue;
    for (int k = 0; k < g.nz; ++k)
      for (int i = 0; i < g.nx; ++i)
        if (rho[g.index(i, j, k)] >= 0.5 * mx) vals.push_back(rho[g.index(i, j, k)]);
    std::nth_element(vals.begin(), vals.begin() + vals.size() / 2, vals.end());
    const double half = 0.5 * vals[vals.size() / 2];
    // Free surface: the topmost crossing of ρ = half in each column, linearly interpolated.
    std::vector<double> xs, zs;
    for (int i = 0; i < g.nx; ++i)
      for (int k = g.nz - 2; k >= 0; --k) {
        const double a = rho[g.index(i, j, k)], b = rho[g.index(i, j, k + 1)];
        if (a >= half && b < half) {
          xs.push_back(g.x(i));
          zs.push_back(g.z(k) + g.dz * (a - half) / (a - b));
          break;
        }
      }
    if (xs.size() < 3) continue;
    // Least-squares line z = z0 + slope x over the central 80 % of the surface columns.
    const std::size_t n = xs.size(), cut = n / 10;
    double sx = 0, sz = 0, sxx = 0, sxz = 0, m = 0;
    for (std::size_t q = cut; q < n - cut; ++q) {
      sx += xs[q];
      sz += zs[q];
      sxx += xs[q] * xs[q];
      sxz += xs[q] * zs[q];
      ++m;
    }
    const double den = m * sxx - sx * sx;
    if (!(den > 0)) continue;
    const double slope = (m * sxz - sx * sz) / den, z0 = (sz - slope * sx) / m;
    double t[2] = {1.0 / std::hypot(1.0, slope), slope / std::hypot(1.0, slope)};  // (x, z)
    const double tg = t[0] * gravity[0] + t[1] * gravity[2];
    const double gmag = std::hypot(gravity[0], gravity[2]);
    double sign = tg > 1e-6 * gmag ? 1.0 : tg < -1e-6 * gmag ? -1.0 : 0.0;
    double umax = 0, flux = 0;
    for (int k = 0; k < g.nz; ++k)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t p = g.index(i, j, k);
        if (rho[p] >= half && std::isfinite(u[3 * p])) {
          umax = std::max(umax, std::hypot(u[3 * p], u[3 * p + 2]));
          flux += rho[p] * (u[3 * p] * t[0] + u[3 * p + 2] * t[1]);
        }
      }
    if (sign == 0.0) sign = flux > 0 ? 1.0 : flux < 0 ? -1.0 : 0.0;  // level surface: follow the flow
    if (sign == 0.0 || !(umax > 0)) continue;
    t[0] *= sign;
    t[1] *= sign;
    // Bed points binned by their position s along the surface line, scanned by depth below it.
    const double nrm[2] = {-slope / std::hypot(1.0, slope), 1.0 / std::hypot(1.0, slope)};  // upward normal
    const double bin = std::min(g.dx, g.dz);
    std::map<long, std::vector<std::pair<double, std::size_t>>> bins;
    for (int k = 0; k < g.nz; ++k)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t p = g.index(i, j, k);
        if (!(rho[p] >= half)) continue;
        const double dxs = g.x(i), dzs = g.z(k) - z0;
        const double along = dxs * t[0] + dzs * t[1], depth = -(dxs * nrm[0] + dzs * nrm[1]);
        bins[static_cast<long>(std::floor(along * sign / bin))].push_back({depth, p});
      }
    const double tol = 0.01 * umax;
    for (auto& [key, pts] : bins) {
      std::sort(pts.begin(), pts.end());
      for (const auto& [depth, p] : pts) {
        const double ut = u[3 * p] * t[0] + u[3 * p + 2] * t[1];
        if (!(ut > tol)) break;
        mask[p] = 1;
      }
    }
  }
  return mask;
}

}  // namespace tumbler::cg
