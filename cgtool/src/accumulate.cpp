// Raw coarse-grained sums (accumulate.hpp): particles and contact branches scattered onto the
// grid points within the kernel's cut-off.
#include "accumulate.hpp"

#include "lucy_simd.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace tumbler::cg {

void Sums::allocate(int n_constituents, std::size_t points, bool m, bool k, bool c) {
  nc = n_constituents;
  G = points;
  momentum = m || k;
  kinetic = k;
  contact = c;
  const std::size_t n = static_cast<std::size_t>(nc) * G;
  rho.assign(n, 0.0);
  mom.assign(momentum ? 3 * n : 0, 0.0);
  vv.assign(kinetic ? 6 * n : 0, 0.0);
  cs.assign(contact ? 9 * n : 0, 0.0);
  frames = 0;
}

void Sums::zero() {
  std::fill(rho.begin(), rho.end(), 0.0);
  std::fill(mom.begin(), mom.end(), 0.0);
  std::fill(vv.begin(), vv.end(), 0.0);
  std::fill(cs.begin(), cs.end(), 0.0);
  frames = 0;
}

void Sums::add(const Sums& o) {
  auto acc = [](std::vector<double>& a, const std::vector<double>& b) {
    for (std::size_t k = 0; k < a.size(); ++k) a[k] += b[k];
  };
  acc(rho, o.rho);
  acc(mom, o.mom);
  acc(vv, o.vv);
  acc(cs, o.cs);
  if (o.frames > 0) {
    t_first = frames > 0 ? std::min(t_first, o.t_first) : o.t_first;
    t_last = frames > 0 ? std::max(t_last, o.t_last) : o.t_last;
  }
  frames += o.frames;
}

void Sums::add_density_momentum(const Sums& o) {
  for (std::size_t k = 0; k < rho.size(); ++k) rho[k] += o.rho[k];
  for (std::size_t k = 0; k < mom.size() && k < o.mom.size(); ++k) mom[k] += o.mom[k];
  if (o.frames > 0) {
    t_first = frames > 0 ? std::min(t_first, o.t_first) : o.t_first;
    t_last = frames > 0 ? std::max(t_last, o.t_last) : o.t_last;
  }
  frames += o.frames;
}

Depositor::Depositor(const Grid& grid, const Kernel& kernel, const TrajectoryMeta& meta,
                     std::vector<int> constituent_of_species)
    : g_(grid), k_(kernel), m_(meta) {
  nc_ = 0;
  for (int c : constituent_of_species) nc_ = std::max(nc_, c + 1);
  scale_ = grid.xyz ? 1.0 : 1.0 / meta.box_edges[1];
  con_.resize(meta.n_bulk);
  mass_.resize(meta.n_bulk);
  for (int i = 0; i < meta.n_bulk; ++i) {
    con_[i] = constituent_of_species[meta.bulk_species[i]];
    mass_[i] = meta.bulk_mass[i] * scale_;
  }
}

void Depositor::min_image(double* d) const {
  for (int a = 0; a < 3; ++a)
    if (m_.periodic[a]) {
      const double L = m_.box_edges[a];
      d[a] -= L * std::floor(d[a] / L + 0.5);
    }
}

// Shifts (periodic images, resolved axes only) for which [lo, hi] (the support's bounding box)
// meets the grid's box.
void Depositor::images(const double* lo, const double* hi, double (*shifts)[3], int& n) const {
  const double glo[3] = {g_.x0 - 0.5 * g_.dx, g_.y0 - 0.5 * g_.dy, g_.z0 - 0.5 * g_.dz};
  const double ghi[3] = {glo[0] + g_.nx * g_.dx, glo[1] + g_.ny * g_.dy, glo[2] + g_.nz * g_.dz};
  double opts[3][3];
  int nopt[3];
  for (int a = 0; a < 3; ++a) {
    nopt[a] = 0;
    const bool resolved = a != 1 || g_.xyz;
    if (!resolved) {
      opts[a][nopt[a]++] = 0.0;
      continue;
    }
    const double L = m_.box_edges[a];
    for (int s = -1; s <= 1; ++s) {
      if (s != 0 && !m_.periodic[a]) continue;
      const double sh = s * L;
      if (hi[a] + sh >= glo[a] && lo[a] + sh <= ghi[a]) opts[a][nopt[a]++] = sh;
    }
  }
  n = 0;
  for (int i = 0; i < nopt[0]; ++i)
    for (int j = 0; j < nopt[1]; ++j)
      for (int k = 0; k < nopt[2]; ++k) {
        shifts[n][0] = opts[0][i];
        shifts[n][1] = opts[1][j];
        shifts[n][2] = opts[2][k];
        ++n;
      }
}

constexpr int kChunk = 64;

// out[0..9) += psi * T[0..9): the nine components of a contact-stress point as one 8-wide vector
// operation and one scalar (GCC vector extension: AVX-512 where the machine has it, else two
// AVX2 halves); the scalar loop it replaces was a third of the contact stress's time.
inline void add9(double* out, double psi, const double* T) {
  using v8 = double __attribute__((vector_size(64)));
  v8 o, t;
  std::memcpy(&o, out, sizeof o);  // unaligned: a point's 9 components start anywhere
  std::memcpy(&t, T, sizeof t);
  o += psi * t;
  std::memcpy(out, &o, sizeof o);
  out[8] += psi * T[8];
}

template <class F>
void Depositor::chunks(const double* lo, const double* hi, const double* sh, const double* a, F&& f) const {
  int i0, i1, j0 = 0, j1 = 0, k0, k1;
  Grid::range(lo[0] + sh[0], hi[0] + sh[0], g_.x0, g_.dx, g_.nx, i0, i1);
  Grid::range(lo[2] + sh[2], hi[2] + sh[2], g_.z0, g_.dz, g_.nz, k0, k1);
  if (g_.xyz) Grid::range(lo[1] + sh[1], hi[1] + sh[1], g_.y0, g_.dy, g_.ny, j0, j1);
  alignas(64) double vx[kChunk], vy[kChunk], vz[kChunk];
  std::size_t idx[kChunk];
  int n = 0;
  const double ax = a[0] + sh[0], ay = a[1] + sh[1], az = a[2] + sh[2];
  for (int k = k0; k <= k1; ++k)
    for (int j = j0; j <= j1; ++j) {
      const double dz = g_.z(k) - az, dy = g_.xyz ? g_.y(j) - ay : 0.0;
      const std::size_t row = g_.index(0, j, k);
      for (int i = i0; i <= i1; ++i) {
        vx[n] = g_.x(i) - ax;
        vy[n] = dy;
        vz[n] = dz;
        idx[n] = row + i;
        if (++n == kChunk) {
          f(n, idx, vx, vy, vz);
          n = 0;
        }
      }
    }
  if (n > 0) f(n, idx, vx, vy, vz);
}

void Depositor::add_particles(const double* x, const double* v, Sums& s) const {
  const double c = k_.cutoff(), c2 = k_.cutoff2();
  const std::size_t G = s.G;
  for (int p = 0; p < m_.n_bulk; ++p) {
    const double* xp = x + 3 * p;
    const double* vp = v + 3 * p;
    const double lo[3] = {xp[0] - c, xp[1] - c, xp[2] - c}, hi[3] = {xp[0] + c, xp[1] + c, xp[2] + c};
    double sh[27][3];
    int ns = 0;
    images(lo, hi, sh, ns);
    const int cc = con_[p];
    const double m = mass_[p];
    double* rho = s.rho.data() + cc * G;
    double* mom = s.momentum ? s.mom.data() + 3 * cc * G : nullptr;
    double* vv = s.kinetic ? s.vv.data() + 6 * cc * G : nullptr;
    const double w6[6] = {vp[0] * vp[0], vp[0] * vp[1], vp[0] * vp[2], vp[1] * vp[1], vp[1] * vp[2], vp[2] * vp[2]};
    for (int q = 0; q < ns; ++q) {
      const double px = xp[0] + sh[q][0], py = xp[1] + sh[q][1], pz = xp[2] + sh[q][2];
      int i0, i1, j0 = 0, j1 = 0, k0, k1;
      Grid::range(px - c, px + c, g_.x0, g_.dx, g_.nx, i0, i1);
      Grid::range(pz - c, pz + c, g_.z0, g_.dz, g_.nz, k0, k1);
      if (g_.xyz) Grid::range(py - c, py + c, g_.y0, g_.dy, g_.ny, j0, j1);
      for (int k = k0; k <= k1; ++k) {
        const double dz = g_.z(k) - pz;
        for (int j = j0; j <= j1; ++j) {
          const double dy = g_.xyz ? g_.y(j) - py : 0.0;
          const double dyz = dz * dz + dy * dy;
          if (dyz >= c2) continue;
          const std::size_t row = g_.index(0, j, k);
          for (int i = i0; i <= i1; ++i) {
            const double dx = g_.x(i) - px;
            const double r2 = dx * dx + dyz;
            if (r2 >= c2) continue;
            const double w = m * k_.value_r2(r2);
            const std::size_t idx = row + i;
            rho[idx] += w;
            if (mom) {
              mom[3 * idx] += w * vp[0];
              mom[3 * idx + 1] += w * vp[1];
              mom[3 * idx + 2] += w * vp[2];
            }
            if (vv)
              for (int a = 0; a < 6; ++a) vv[6 * idx + a] += w * w6[a];
          }
        }
      }
    }
  }
}

// Adds T ψ_line(g; a → a + w) to constituent c's contact sums; T is 3×3 (already scaled).
void Depositor::add_segment(const double* a, const double* w, const double* T, int c, Sums& s) const {
  const double cut = k_.cutoff(), c2 = k_.cutoff2();
  double lo[3], hi[3];
  for (int d = 0; d < 3; ++d) {
    lo[d] = std::min(a[d], a[d] + w[d]) - cut;
    hi[d] = std::max(a[d], a[d] + w[d]) + cut;
  }
  double sh[27][3];
  int ns = 0;
  images(lo, hi, sh, ns);
  double* cs = s.cs.data() + 9 * static_cast<std::size_t>(c) * s.G;
  // Resolved components: x, z (and y in 3D), as (x, y, z) with y = 0 in 2D.
  const double wr[3] = {w[0], g_.xyz ? w[1] : 0.0, w[2]};
  const double len = std::sqrt(wr[0] * wr[0] + wr[1] * wr[1] + wr[2] * wr[2]);
  const bool tiny = len < 1e-3 * cut;
  const double inv_len = tiny ? 0.0 : 1.0 / len;
  const double e[3] = {tiny ? 0 : wr[0] / len, tiny ? 0 : wr[1] / len, tiny ? 0 : wr[2] / len};
  if (!tiny && k_.type() == KernelType::Lucy) {
    const double ic2 = 1.0 / c2, ic3 = ic2 / cut, ic4 = ic2 * ic2, norm = k_.norm() * inv_len;
    for (int q = 0; q < ns; ++q)
      chunks(lo, hi, sh[q], a, [&](int n, const std::size_t* idx, const double* vx, const double* vy, const double* vz) {
        alignas(64) double psi[kChunk];
        // Loop invariants as locals (no loads through the closure inside the simd loop).
        const double e0 = e[0], e1 = e[1], e2 = e[2], L = len, nm = norm, cc = cut, cc2 = c2, i2 = ic2, i3 = ic3,
                     i4 = ic4;
#pragma omp simd
        for (int p = 0; p < n; ++p) {
          const double u0 = vx[p] * e0 + vy[p] * e1 + vz[p] * e2;
          const double vv = vx[p] * vx[p] + vy[p] * vy[p] + vz[p] * vz[p];
          const double t2 = vv - u0 * u0 > 0.0 ? vv - u0 * u0 : 0.0;
          psi[p] = nm * simd::lucy_interval(t2, -u0, L - u0, vv, vv - 2.0 * u0 * L + L * L, cc, cc2, i2, i3, i4);
        }
        for (int p = 0; p < n; ++p)
          if (psi[p] != 0.0) add9(cs + 9 * idx[p], psi[p], T);
      });
    return;
  }
  for (int q = 0; q < ns; ++q) {
    const double ax = a[0] + sh[q][0], ay = a[1] + sh[q][1], az = a[2] + sh[q][2];
    int i0, i1, j0 = 0, j1 = 0, k0, k1;
    Grid::range(lo[0] + sh[q][0], hi[0] + sh[q][0], g_.x0, g_.dx, g_.nx, i0, i1);
    Grid::range(lo[2] + sh[q][2], hi[2] + sh[q][2], g_.z0, g_.dz, g_.nz, k0, k1);
    if (g_.xyz) Grid::range(lo[1] + sh[q][1], hi[1] + sh[q][1], g_.y0, g_.dy, g_.ny, j0, j1);
    for (int k = k0; k <= k1; ++k) {
      const double vz = g_.z(k) - az;
      for (int j = j0; j <= j1; ++j) {
        const double vy = g_.xyz ? g_.y(j) - ay : 0.0;
        const std::size_t row = g_.index(0, j, k);
        for (int i = i0; i <= i1; ++i) {
          const double vx = g_.x(i) - ax;
          double psi;
          if (tiny) {
            const double v[3] = {vx, vy, vz};
            const double v2[2] = {vx, vz}, w2[2] = {wr[0], wr[2]};
            psi = g_.xyz ? k_.line(v, wr) : k_.line(v2, w2);
          } else {
            const double u0 = vx * e[0] + vy * e[1] + vz * e[2];
            const double vv = vx * vx + vy * vy + vz * vz;
            const double t2 = std::max(0.0, vv - u0 * u0);
            if (t2 >= c2) continue;
            psi = k_.segment(t2, -u0, len - u0, vv, vv - 2.0 * u0 * len + len * len) * inv_len;
          }
          if (psi == 0.0) continue;
          double* out = cs + 9 * (row + i);
          for (int m = 0; m < 9; ++m) out[m] += psi * T[m];
        }
      }
    }
  }
}

void Depositor::add_split(const double* a, const double* w, double alpha, const double* T1, int c1, const double* T2,
                          int c2, Sums& s) const {
  const double cut = k_.cutoff(), c2sq = k_.cutoff2();
  double lo[3], hi[3];
  for (int d = 0; d < 3; ++d) {
    lo[d] = std::min(a[d], a[d] + w[d]) - cut;
    hi[d] = std::max(a[d], a[d] + w[d]) + cut;
  }
  double sh[27][3];
  int ns = 0;
  images(lo, hi, sh, ns);
  double* cs1 = s.cs.data() + 9 * static_cast<std::size_t>(c1) * s.G;
  double* cs2 = s.cs.data() + 9 * static_cast<std::size_t>(c2) * s.G;
  const double wr[3] = {w[0], g_.xyz ? w[1] : 0.0, w[2]};
  const double len = std::sqrt(wr[0] * wr[0] + wr[1] * wr[1] + wr[2] * wr[2]);
  const double e[3] = {wr[0] / len, wr[1] / len, wr[2] / len};
  const double lm = alpha * len, inv1 = 1.0 / lm, inv2 = 1.0 / (len - lm);
  if (k_.type() == KernelType::Lucy) {
    const double ic2 = 1.0 / c2sq, ic3 = ic2 / cut, ic4 = ic2 * ic2, n1 = k_.norm() * inv1, n2 = k_.norm() * inv2;
    for (int q = 0; q < ns; ++q)
      chunks(lo, hi, sh[q], a, [&](int n, const std::size_t* idx, const double* vx, const double* vy, const double* vz) {
        alignas(64) double p1[kChunk], p2[kChunk];
        const double e0 = e[0], e1 = e[1], e2 = e[2], L = len, M = lm, m1 = n1, m2 = n2, cc = cut, cc2 = c2sq,
                     i2 = ic2, i3 = ic3, i4 = ic4;
#pragma omp simd
        for (int p = 0; p < n; ++p) {
          const double u0 = vx[p] * e0 + vy[p] * e1 + vz[p] * e2;
          const double vv = vx[p] * vx[p] + vy[p] * vy[p] + vz[p] * vz[p];
          const double t2 = vv - u0 * u0 > 0.0 ? vv - u0 * u0 : 0.0;
          const double rm2 = vv - 2.0 * u0 * M + M * M;
          p1[p] = m1 * simd::lucy_interval(t2, -u0, M - u0, vv, rm2, cc, cc2, i2, i3, i4);
          p2[p] = m2 * simd::lucy_interval(t2, M - u0, L - u0, rm2, vv - 2.0 * u0 * L + L * L, cc, cc2, i2, i3, i4);
        }
        for (int p = 0; p < n; ++p) {
          if (p1[p] != 0.0) add9(cs1 + 9 * idx[p], p1[p], T1);
          if (p2[p] != 0.0) add9(cs2 + 9 * idx[p], p2[p], T2);
        }
      });
    return;
  }
  for (int q = 0; q < ns; ++q) {
    const double ax = a[0] + sh[q][0], ay = a[1] + sh[q][1], az = a[2] + sh[q][2];
    int i0, i1, j0 = 0, j1 = 0, k0, k1;
    Grid::range(lo[0] + sh[q][0], hi[0] + sh[q][0], g_.x0, g_.dx, g_.nx, i0, i1);
    Grid::range(lo[2] + sh[q][2], hi[2] + sh[q][2], g_.z0, g_.dz, g_.nz, k0, k1);
    if (g_.xyz) Grid::range(lo[1] + sh[q][1], hi[1] + sh[q][1], g_.y0, g_.dy, g_.ny, j0, j1);
    for (int k = k0; k <= k1; ++k) {
      const double vz = g_.z(k) - az;
      for (int j = j0; j <= j1; ++j) {
        const double vy = g_.xyz ? g_.y(j) - ay : 0.0;
        const std::size_t row = g_.index(0, j, k);
        for (int i = i0; i <= i1; ++i) {
          const double vx = g_.x(i) - ax;
          const double u0 = vx * e[0] + vy * e[1] + vz * e[2];
          const double vv = vx * vx + vy * vy + vz * vz;
          const double t2 = std::max(0.0, vv - u0 * u0);
          if (t2 >= c2sq) continue;
          double p1, p2;
          k_.split(t2, -u0, lm - u0, len - u0, vv, vv - 2.0 * u0 * lm + lm * lm, vv - 2.0 * u0 * len + len * len, p1, p2);
          p1 *= inv1;
          p2 *= inv2;
          double* o1 = cs1 + 9 * (row + i);
          double* o2 = cs2 + 9 * (row + i);
          for (int m = 0; m < 9; ++m) o1[m] += p1 * T1[m];
          for (int m = 0; m < 9; ++m) o2[m] += p2 * T2[m];
        }
      }
    }
  }
}

void Depositor::add_contacts(const double* x, const std::int32_t* ci, const std::int32_t* cj, const double* point,
                             const double* force, std::size_t rows, Sums& s) const {
  for (std::size_t r = 0; r < rows; ++r) {
    const int i = ci[r], j = cj[r];
    if (i < 0 || i >= m_.n_bulk) continue;  // rows always start with a bulk particle (schema)
    const double* xi = x + 3 * i;
    const double* f = force + 3 * r;
    double bi[3] = {point[3 * r] - xi[0], point[3 * r + 1] - xi[1], point[3 * r + 2] - xi[2]};
    min_image(bi);
    double T[9];
    const bool bulk_j = j >= 0 && j < m_.n_bulk;
    if (bulk_j) {
      const double* xj = x + 3 * j;
      double d[3] = {xj[0] - xi[0], xj[1] - xi[1], xj[2] - xi[2]};
      min_image(d);
      const double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
      const double xjs[3] = {xi[0] + d[0], xi[1] + d[1], xi[2] + d[2]};
      const double bj[3] = {bi[0] - d[0], bi[1] - d[1], bi[2] - d[2]};
      if (dd > 0) {
        // Contact point on the line of centres (spheres): one segment x_i → x_j. "On the line"
        // within what the file's storage keeps: the rounding of x_i, x_j and the point moves the
        // point off the line by less than 4 times the stored values' absolute error.
        const double alpha = (bi[0] * d[0] + bi[1] * d[1] + bi[2] * d[2]) / dd;
        double off2 = 0;
        for (int a = 0; a < 3; ++a) off2 += (bi[a] - alpha * d[a]) * (bi[a] - alpha * d[a]);
        const double dr2 = d[0] * d[0] + (g_.xyz ? d[1] * d[1] : 0.0) + d[2] * d[2];
        const double on_line = 4 * m_.stored_abs_error + std::max(1e-9, 64 * m_.stored_rel_error) * std::sqrt(dd);
        if (off2 <= on_line * on_line && con_[i] == con_[j]) {
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) T[3 * a + b] = -f[a] * d[b] * scale_;
          add_segment(xi, d, T, con_[i], s);
          continue;
        }
        const double len_r = std::sqrt(dr2), shortest = 1e-3 * k_.cutoff();
        if (off2 <= on_line * on_line && alpha * len_r > shortest && (1 - alpha) * len_r > shortest) {
          double Tj[9];
          for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) {
              T[3 * a + b] = -f[a] * bi[b] * scale_;
              Tj[3 * a + b] = f[a] * bj[b] * scale_;
            }
          add_split(xi, d, alpha, T, con_[i], Tj, con_[j], s);
          continue;
        }
      }
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) T[3 * a + b] = f[a] * bj[b] * scale_;
      add_segment(xjs, bj, T, con_[j], s);
    }
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) T[3 * a + b] = -f[a] * bi[b] * scale_;
    add_segment(xi, bi, T, con_[i], s);
  }
}

void Depositor::add_frame(const FrameBatch& b, std::int64_t k, Sums& s) const {
  const std::size_t nb = static_cast<std::size_t>(m_.n_bulk);
  const double* x = b.position.data() + 3 * nb * k;
  const double* v = b.velocity.data() + 3 * nb * k;
  add_particles(x, v, s);
  if (s.contact) {
    const std::int64_t r0 = b.row0[k], r1 = b.row0[k + 1];
    add_contacts(x, b.ci.data() + r0, b.cj.data() + r0, b.point.data() + 3 * r0, b.force.data() + 3 * r0,
                 static_cast<std::size_t>(r1 - r0), s);
  }
  const double t = b.time[k];
  s.t_first = s.frames > 0 ? std::min(s.t_first, t) : t;
  s.t_last = s.frames > 0 ? std::max(s.t_last, t) : t;
  ++s.frames;
}

}  // namespace tumbler::cg
