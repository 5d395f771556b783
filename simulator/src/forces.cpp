#include "forces.hpp"

#include "chunk_queue.hpp"
#include "pair_pass.hpp"
#include "rigid_body.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <type_traits>

namespace tumbler {

void PairForces::resize(std::size_t n) {
  result.resize(n);
  branches.resize(n);
  f_close.resize(n);
  f_drift.resize(n);
  state.resize(n);
}

void PairClasses::build(const Model& model, const State& state) {
  for (auto& v : of) v.clear();
  for (std::size_t k = 0; k < state.pairs.size(); ++k) {
    const Pair& p = state.pairs[k];
    const PairType t =
        pair_type(model.species[state.species[p.i]].shape, model.species[state.species[p.j]].shape);
    of[static_cast<int>(t)].push_back(static_cast<int>(k));
  }
  pairs = state.pairs.size();
}


void bound_motion(const Model& model, const State& state, PairForces& out) {
  const int n = state.n();
  out.motion.resize(static_cast<std::size_t>(n));
  for (int p = 0; p < n; ++p) out.motion[static_cast<std::size_t>(p)] = surface_motion(model, state, p);
}

ForceCounters compute_pair_forces(const Model& model, State& state, const Predicted& pred, PairType type,
                                  const std::vector<int>* indices, PairForces& out) {
  out.resize(state.pairs.size());
  const int ns = model.n_species();
  out.dashpots.resize(static_cast<std::size_t>(2 * ns * ns));
  for (int a = 0; a < ns; ++a)
    for (int b = 0; b < ns; ++b) {
      const ContactLaw& law = model.law(a, b);
      for (const bool fixed : {false, true}) {
        const double kappa = fixed ? 1.0 : 2.0;
        out.dashpots[static_cast<std::size_t>(PairForces::dashpot_slot(ns, a, b, fixed))] = {kappa * law.gamma_n,
                                                                                             kappa * law.gamma_t};
      }
    }
  switch (type) {
    case PairType::SphereSphere: return detail::sphere_sphere_pass(model, state, pred, indices, out);
    case PairType::SphereSpheroid: return detail::sphere_spheroid_pass(model, state, pred, indices, out);
    case PairType::SpheroidSpheroid: return detail::spheroid_spheroid_pass(model, state, pred, indices, out);
  }
  return {};
}

void PairIncidence::build(const State& state) {
  const int nb = state.n_bulk;
  start.assign(nb + 1, 0);
  for (const Pair& p : state.pairs) {
    ++start[p.i + 1];
    if (p.j < nb) ++start[p.j + 1];
  }
  for (int q = 0; q < nb; ++q) start[q + 1] += start[q];
  entry.resize(start[nb]);
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (std::size_t k = 0; k < state.pairs.size(); ++k) {  // ascending k: each row in pair order
    const Pair& p = state.pairs[k];
    entry[fill[p.i]++] = static_cast<int>(2 * k);
    if (p.j < nb) entry[fill[p.j]++] = static_cast<int>(2 * k + 1);
  }
  pairs = state.pairs.size();
}

namespace {

// A sphere's damping matrix (SpheroidBatch::sum_staged has the general one), whose normals pass
// through its centre (b parallel to n, c = n x b = 0): A = (sum gt) 1 + sum dg n n^T,
// B = [sum gt b]x, C = (sum gt |b|^2) 1 - sum gt b b^T.
struct SphereDamping {
  double gt = 0.0, gbb = 0.0;
  double nn[6] = {}, bb[6] = {};  // sum dg n n^T, sum gt b b^T (xx, yx, yy, zx, zy, zz)
  Vec3 s = Vec3::Zero();          // sum gt b
  void add(double gamma_n, double gamma_t, const Vec3& n, const Vec3& b) {
    const double dg = gamma_n - gamma_t;
    gt += gamma_t;
    gbb += gamma_t * b.squaredNorm();
    s += gamma_t * b;
    const Vec3 dn = dg * n, tb = gamma_t * b;
    nn[0] += dn[0] * n[0], nn[1] += dn[1] * n[0], nn[2] += dn[1] * n[1];
    nn[3] += dn[2] * n[0], nn[4] += dn[2] * n[1], nn[5] += dn[2] * n[2];
    bb[0] += tb[0] * b[0], bb[1] += tb[1] * b[0], bb[2] += tb[1] * b[1];
    bb[3] += tb[2] * b[0], bb[4] += tb[2] * b[1], bb[5] += tb[2] * b[2];
  }
};

// The implicit correction of up to kLanes spheres at once (gather<true>, then accumulate() solves
// and applies it): every lane runs the same arithmetic, vectorised, so a particle's result does
// not depend on its lane or on which others share its batch (unused lanes are padded). One by one
// the solve was a chain of dependent products and two divisions per particle: batched, the forces
// stage at AR 1 on one thread went from 0.186 to 0.140 ms/step.
struct SphereBatch {
  static constexpr int kLanes = 8;
  int n = 0;
  int particle[kLanes];
  alignas(64) double gt[kLanes], gbb[kLanes], nn[6][kLanes], bb[6][kLanes], s[3][kLanes];
  alignas(64) double mass[kLanes], inertia[kLanes], rv[3][kLanes], rw[3][kLanes];
  alignas(64) double f_d[3][kLanes], t_d[3][kLanes];  // out: D dx, force and torque

  void add(int p, const SphereDamping& d, double m, double i, const Vec3& r_v, const Vec3& r_w) {
    const int l = n++;
    particle[l] = p;
    gt[l] = d.gt, gbb[l] = d.gbb, mass[l] = m, inertia[l] = i;
    for (int k = 0; k < 6; ++k) nn[k][l] = d.nn[k], bb[k][l] = d.bb[k];
    for (int k = 0; k < 3; ++k) s[k][l] = d.s[k], rv[k][l] = r_v[k], rw[k][l] = r_w[k];
  }
  // Solves (M + h D) x = r per lane, M = diag(m 1, inertia 1), r = (r_v, r_w): with S_vv = m + h A,
  // S_ww = inertia + h C and the coupling h [s]x, x_w from the Schur complement
  // S_ww + h^2 [s]x S_vv^-1 [s]x, then x_v = S_vv^-1 (r_v + h s x x_w); D dx = (r - M x) / h.
  void solve(double h) {
    for (int l = n; l < kLanes; ++l) {  // padding: no damping, unit mass
      gt[l] = gbb[l] = 0.0, mass[l] = inertia[l] = 1.0;
      for (int k = 0; k < 6; ++k) nn[k][l] = bb[k][l] = 0.0;
      for (int k = 0; k < 3; ++k) s[k][l] = rv[k][l] = rw[k][l] = 0.0;
    }
#pragma omp simd
    for (int l = 0; l < kLanes; ++l) {
      const double dv = mass[l] + h * gt[l], dw = inertia[l] + h * gbb[l];
      // X = S_vv^-1 (symmetric: xx, yx, yy, zx, zy, zz), by the adjugate
      const double a = dv + h * nn[0][l], b = h * nn[1][l], d = dv + h * nn[2][l], c = h * nn[3][l],
                   e = h * nn[4][l], f = dv + h * nn[5][l];
      const double ca = d * f - e * e, cb = c * e - b * f, cc = b * e - c * d;
      const double ra = 1.0 / (a * ca + b * cb + c * cc);
      const double x0 = ca * ra, x1 = cb * ra, x2 = (a * f - c * c) * ra, x3 = cc * ra, x4 = (b * c - a * e) * ra,
                   x5 = (a * d - b * b) * ra;
      const double u0 = h * s[0][l], u1 = h * s[1][l], u2 = h * s[2][l];
      // K = [u]x X [u]x, column j = u x (X (u x e_j)); only its lower triangle is needed
      auto xmul = [&](double v0, double v1, double v2, double& o0, double& o1, double& o2) {
        o0 = x0 * v0 + x1 * v1 + x3 * v2;
        o1 = x1 * v0 + x2 * v1 + x4 * v2;
        o2 = x3 * v0 + x4 * v1 + x5 * v2;
      };
      double t0, t1, t2;
      xmul(0.0, u2, -u1, t0, t1, t2);
      const double k00 = u1 * t2 - u2 * t1, k10 = u2 * t0 - u0 * t2, k20 = u0 * t1 - u1 * t0;
      xmul(-u2, 0.0, u0, t0, t1, t2);
      const double k11 = u2 * t0 - u0 * t2, k21 = u0 * t1 - u1 * t0;
      xmul(u1, -u0, 0.0, t0, t1, t2);
      const double k22 = u0 * t1 - u1 * t0;
      // S^-1 of the Schur complement, likewise (written out twice: through a helper writing to an
      // array the loop was no longer vectorised, and the forces stage took 0.19 ms/step, not 0.14)
      const double sa = dw - h * bb[0][l] + k00, sb = -h * bb[1][l] + k10, sd = dw - h * bb[2][l] + k11,
                   sc = -h * bb[3][l] + k20, se = -h * bb[4][l] + k21, sf = dw - h * bb[5][l] + k22;
      const double qa = sd * sf - se * se, qb = sc * se - sb * sf, qc = sb * se - sc * sd;
      const double rs = 1.0 / (sa * qa + sb * qb + sc * qc);
      const double y0 = qa * rs, y1 = qb * rs, y2 = (sa * sf - sc * sc) * rs, y3 = qc * rs,
                   y4 = (sb * sc - sa * se) * rs, y5 = (sa * sd - sb * sb) * rs;
      // x_w = S^-1 (r_w - u x (X r_v))
      xmul(rv[0][l], rv[1][l], rv[2][l], t0, t1, t2);
      const double w0 = rw[0][l] - (u1 * t2 - u2 * t1), w1 = rw[1][l] - (u2 * t0 - u0 * t2),
                   w2 = rw[2][l] - (u0 * t1 - u1 * t0);
      const double xw0 = y0 * w0 + y1 * w1 + y3 * w2, xw1 = y1 * w0 + y2 * w1 + y4 * w2,
                   xw2 = y3 * w0 + y4 * w1 + y5 * w2;
      // x_v = X (r_v + u x x_w)
      double xv0, xv1, xv2;
      xmul(rv[0][l] + (u1 * xw2 - u2 * xw1), rv[1][l] + (u2 * xw0 - u0 * xw2), rv[2][l] + (u0 * xw1 - u1 * xw0), xv0,
           xv1, xv2);
      f_d[0][l] = (rv[0][l] - mass[l] * xv0) / h;
      f_d[1][l] = (rv[1][l] - mass[l] * xv1) / h;
      f_d[2][l] = (rv[2][l] - mass[l] * xv2) / h;
      t_d[0][l] = (rw[0][l] - inertia[l] * xw0) / h;
      t_d[1][l] = (rw[1][l] - inertia[l] * xw1) / h;
      t_d[2][l] = (rw[2][l] - inertia[l] * xw2) / h;
    }
  }
};

// The implicit correction of up to kLanes spheroids at once, like SphereBatch: every lane runs the
// same arithmetic, vectorised, so a particle's result does not depend on its lane or partners.
// (M + h D) x = r in (v, w), M = diag(m 1, I), I = I_b 1 + (I_a - I_b) u u^T the world-frame
// inertia of a spheroid with axis u (moments I_a about it, I_b across), D = [[A, B^T], [B, C]]
// its damping matrix: by the Schur complement of the translational block, with closed-form
// 3 x 3 inverses (the matrix is symmetric positive definite). One by one, with Eigen's inverses,
// the solve took about 100 ns per spheroid.
//
// The damping matrix D of each lane (its particle's own part of the Jacobian -d(F, T)/d(v, w) of
// its contacts' dashpots; the lower triangle of the symmetric 6 x 6 in (v, w), row by row: entry
// (i, j), j <= i, at i (i + 1) / 2 + j) is summed in the lanes too: gather() stages the dashpots
// of each touching contact in the lane its particle will take (begin(), stage()), and
// sum_staged() adds them up, kStaged at a time. Summed one particle at a time, its 21
// read-modify-writes per contact took a quarter of the AR 2.5 sums' samples.
struct SpheroidBatch {
  static constexpr int kLanes = 8, kStaged = 8;
  int n = 0;
  int particle[kLanes];
  alignas(64) double d[21][kLanes], mass[kLanes], ia[kLanes], ib[kLanes], u[3][kLanes], rv[3][kLanes], rw[3][kLanes];
  alignas(64) double f_d[3][kLanes], t_d[3][kLanes];  // out: D dx, force and torque
  // contacts staged per lane: gamma_t, gamma_n - gamma_t, the normal n and the branch b
  int staged[kLanes] = {};
  alignas(64) double s_gt[kStaged][kLanes], s_dg[kStaged][kLanes], s_n[3][kStaged][kLanes], s_b[3][kStaged][kLanes];

  // A particle's sums begin: it will take lane n.
  void begin() {
    for (int k = 0; k < 21; ++k) d[k][n] = 0.0;
    staged[n] = 0;
  }
  // One of its touching contacts, with dashpots gamma_n, gamma_t, normal n and branch b.
  void stage(double gamma_n, double gamma_t, const Vec3& normal, const Vec3& b) {
    if (staged[n] == kStaged) sum_staged();
    const int c = staged[n]++;
    s_gt[c][n] = gamma_t, s_dg[c][n] = gamma_n - gamma_t;
    for (int k = 0; k < 3; ++k) s_n[k][c][n] = normal[k], s_b[k][c][n] = b[k];
  }
  // Adds the staged contacts to their lanes' D, each lane's in the order staged (so a lane's sum
  // does not depend on when this runs, nor on the other lanes), and empties the stage. A contact's
  // dashpots give its body -G (v + w x b) as force, G = gt 1 + dg n n^T, and b x that as torque, so
  // D = J^T G J with J = [1, -[b]x]:
  //   D = [[G, -G [b]x], [[b]x G, -[b]x G [b]x]]
  //     = [[gt 1 + dg n n^T, .], [gt [b]x - dg c n^T, gt (|b|^2 1 - b b^T) + dg c c^T]],
  // c = n x b.
  void sum_staged() {
    int most = 0;
    for (int l = 0; l < kLanes; ++l) most = std::max(most, staged[l]);
    for (int c = 0; c < most; ++c) {
#pragma omp simd
      for (int l = 0; l < kLanes; ++l) {
        const bool on = c < staged[l];  // (selected, not multiplied: the unused slots hold anything)
        const double gt = on ? s_gt[c][l] : 0.0, dg = on ? s_dg[c][l] : 0.0;
        const double n0 = on ? s_n[0][c][l] : 0.0, n1 = on ? s_n[1][c][l] : 0.0, n2 = on ? s_n[2][c][l] : 0.0;
        const double b0 = on ? s_b[0][c][l] : 0.0, b1 = on ? s_b[1][c][l] : 0.0, b2 = on ? s_b[2][c][l] : 0.0;
        const double c0 = n1 * b2 - n2 * b1, c1 = n2 * b0 - n0 * b2, c2 = n0 * b1 - n1 * b0;
        const double bb = b0 * b0 + b1 * b1 + b2 * b2;
        d[0][l] += gt + dg * n0 * n0;
        d[1][l] += dg * n1 * n0;
        d[2][l] += gt + dg * n1 * n1;
        d[3][l] += dg * n2 * n0;
        d[4][l] += dg * n2 * n1;
        d[5][l] += gt + dg * n2 * n2;
        // rows of [b]x: (0, -b2, b1), (b2, 0, -b0), (-b1, b0, 0)
        d[6][l] += -(dg * c0 * n0);
        d[7][l] += -gt * b2 - dg * c0 * n1;
        d[8][l] += gt * b1 - dg * c0 * n2;
        d[9][l] += gt * (bb - b0 * b0) + dg * c0 * c0;
        d[10][l] += gt * b2 - dg * c1 * n0;
        d[11][l] += -(dg * c1 * n1);
        d[12][l] += -gt * b0 - dg * c1 * n2;
        d[13][l] += gt * -(b1 * b0) + dg * c1 * c0;
        d[14][l] += gt * (bb - b1 * b1) + dg * c1 * c1;
        d[15][l] += -gt * b1 - dg * c2 * n0;
        d[16][l] += gt * b0 - dg * c2 * n1;
        d[17][l] += -(dg * c2 * n2);
        d[18][l] += gt * -(b2 * b0) + dg * c2 * c0;
        d[19][l] += gt * -(b2 * b1) + dg * c2 * c1;
        d[20][l] += gt * (bb - b2 * b2) + dg * c2 * c2;
      }
    }
    for (int l = 0; l < kLanes; ++l) staged[l] = 0;
  }
  // The particle whose sums began (begin()) takes lane n, with its D as staged.
  void add(int p, double mass_p, const Vec3& inertia_body, const Vec3& axis, const Vec3& r_v, const Vec3& r_w) {
    const int l = n++;
    particle[l] = p;
    mass[l] = mass_p, ia[l] = inertia_body.x(), ib[l] = inertia_body.y();
    for (int k = 0; k < 3; ++k) u[k][l] = axis[k], rv[k][l] = r_v[k], rw[k][l] = r_w[k];
  }
  void solve(double h) {
    sum_staged();
    for (int l = n; l < kLanes; ++l) {  // padding: no damping, unit mass and inertia
      for (int k = 0; k < 21; ++k) d[k][l] = 0.0;
      mass[l] = ia[l] = ib[l] = 1.0;
      for (int k = 0; k < 3; ++k) u[k][l] = k == 0 ? 1.0 : 0.0, rv[k][l] = rw[k][l] = 0.0;
    }
#pragma omp simd
    for (int l = 0; l < kLanes; ++l) {
      // S_vv = m 1 + h A (xx, yx, yy, zx, zy, zz), S_wv = h B (row-major), S_ww = I + h C
      const double m = mass[l];
      const double a0 = m + h * d[0][l], a1 = h * d[1][l], a2 = m + h * d[2][l], a3 = h * d[3][l], a4 = h * d[4][l],
                   a5 = m + h * d[5][l];
      const double b00 = h * d[6][l], b01 = h * d[7][l], b02 = h * d[8][l], b10 = h * d[10][l], b11 = h * d[11][l],
                   b12 = h * d[12][l], b20 = h * d[15][l], b21 = h * d[16][l], b22 = h * d[17][l];
      const double u0 = u[0][l], u1 = u[1][l], u2 = u[2][l], di = ia[l] - ib[l];
      const double c0 = ib[l] + di * u0 * u0 + h * d[9][l], c1 = di * u1 * u0 + h * d[13][l],
                   c2 = ib[l] + di * u1 * u1 + h * d[14][l], c3 = di * u2 * u0 + h * d[18][l],
                   c4 = di * u2 * u1 + h * d[19][l], c5 = ib[l] + di * u2 * u2 + h * d[20][l];
      // X = S_vv^-1 by the adjugate
      const double xa = a2 * a5 - a4 * a4, xb = a4 * a3 - a1 * a5, xc = a1 * a4 - a2 * a3;
      const double rx = 1.0 / (a0 * xa + a1 * xb + a3 * xc);
      const double x0 = xa * rx, x1 = xb * rx, x2 = (a0 * a5 - a3 * a3) * rx, x3 = xc * rx, x4 = (a1 * a3 - a0 * a4) * rx,
                   x5 = (a0 * a2 - a1 * a1) * rx;
      // Y = S_wv X (row-major), Schur = S_ww - Y S_wv^T (symmetric)
      const double y00 = b00 * x0 + b01 * x1 + b02 * x3, y01 = b00 * x1 + b01 * x2 + b02 * x4,
                   y02 = b00 * x3 + b01 * x4 + b02 * x5;
      const double y10 = b10 * x0 + b11 * x1 + b12 * x3, y11 = b10 * x1 + b11 * x2 + b12 * x4,
                   y12 = b10 * x3 + b11 * x4 + b12 * x5;
      const double y20 = b20 * x0 + b21 * x1 + b22 * x3, y21 = b20 * x1 + b21 * x2 + b22 * x4,
                   y22 = b20 * x3 + b21 * x4 + b22 * x5;
      const double s0 = c0 - (y00 * b00 + y01 * b01 + y02 * b02), s1 = c1 - (y10 * b00 + y11 * b01 + y12 * b02),
                   s2 = c2 - (y10 * b10 + y11 * b11 + y12 * b12), s3 = c3 - (y20 * b00 + y21 * b01 + y22 * b02),
                   s4 = c4 - (y20 * b10 + y21 * b11 + y22 * b12), s5 = c5 - (y20 * b20 + y21 * b21 + y22 * b22);
      const double qa = s2 * s5 - s4 * s4, qb = s4 * s3 - s1 * s5, qc = s1 * s4 - s2 * s3;
      const double rs = 1.0 / (s0 * qa + s1 * qb + s3 * qc);
      const double z0 = qa * rs, z1 = qb * rs, z2 = (s0 * s5 - s3 * s3) * rs, z3 = qc * rs, z4 = (s1 * s3 - s0 * s4) * rs,
                   z5 = (s0 * s2 - s1 * s1) * rs;
      // x_w = Schur^-1 (r_w - Y r_v), x_v = X (r_v - S_wv^T x_w)
      const double v0 = rv[0][l], v1 = rv[1][l], v2 = rv[2][l];
      const double w0 = rw[0][l] - (y00 * v0 + y01 * v1 + y02 * v2), w1 = rw[1][l] - (y10 * v0 + y11 * v1 + y12 * v2),
                   w2 = rw[2][l] - (y20 * v0 + y21 * v1 + y22 * v2);
      const double xw0 = z0 * w0 + z1 * w1 + z3 * w2, xw1 = z1 * w0 + z2 * w1 + z4 * w2,
                   xw2 = z3 * w0 + z4 * w1 + z5 * w2;
      const double e0 = v0 - (b00 * xw0 + b10 * xw1 + b20 * xw2), e1 = v1 - (b01 * xw0 + b11 * xw1 + b21 * xw2),
                   e2 = v2 - (b02 * xw0 + b12 * xw1 + b22 * xw2);
      const double xv0 = x0 * e0 + x1 * e1 + x3 * e2, xv1 = x1 * e0 + x2 * e1 + x4 * e2,
                   xv2 = x3 * e0 + x4 * e1 + x5 * e2;
      // D dx = (r - M x) / h
      f_d[0][l] = (v0 - m * xv0) / h;
      f_d[1][l] = (v1 - m * xv1) / h;
      f_d[2][l] = (v2 - m * xv2) / h;
      const double iu = di * (u0 * xw0 + u1 * xw1 + u2 * xw2);  // I x_w = I_b x_w + (I_a - I_b) (u . x_w) u
      t_d[0][l] = (rw[0][l] - (ib[l] * xw0 + iu * u0)) / h;
      t_d[1][l] = (rw[1][l] - (ib[l] * xw1 + iu * u1)) / h;
      t_d[2][l] = (rw[2][l] - (ib[l] * xw2 + iu * u2)) / h;
    }
  }
};

// Solves a batch (SphereBatch, SpheroidBatch) and takes D dx off each of its particles' closing
// and opening sums; empties it.
template <class Batch>
[[gnu::always_inline]] inline void apply(Batch& b, double h, ParticleForces& out) {
  if (b.n == 0) return;
  b.solve(h);
  for (int l = 0; l < b.n; ++l) {
    const int p = b.particle[l];
    const Vec3 fd(b.f_d[0][l], b.f_d[1][l], b.f_d[2][l]), td(b.t_d[0][l], b.t_d[1][l], b.t_d[2][l]);
    out.f_close[p] -= fd;
    out.f_open[p] -= fd;
    out.t_close[p] -= td;
    out.t_open[p] -= td;
  }
  b.n = 0;
}

// t += b x f, component by component. With Eigen's cross product g++ 12 stored the result to the
// stack as scalars and reloaded it as a pair (a store-forwarding stall, to which perf attributed
// 40 % of the sphere gather's samples); written out, the forces stage is about 5 % faster.
inline void add_cross(Vec3& t, const Vec3& b, const Vec3& f) {
  t.x() += b.y() * f.z() - b.z() * f.y();
  t.y() += b.z() * f.x() - b.x() * f.z();
  t.z() += b.x() * f.y() - b.y() * f.x();
}

// One bulk particle's sums and its implicit dashpots (accumulate()); Sphere: the particle is a
// sphere (its contact normals pass through its centre, and its inertia is a scalar).
// (Inlined into the particle loop: called from two instantiations of it, g++ kept it out of
// line, and the AR 1 sums took 13 % longer.)
template <bool Sphere>
[[gnu::always_inline]] inline void gather(const Model& model, const State& state, const Predicted& pred, const PairIncidence& inc,
            const PairForces& pf, int p, ParticleForces& out,
            std::conditional_t<Sphere, SphereBatch, SpheroidBatch>& batch) {
  Vec3 fo = Vec3::Zero(), fc = Vec3::Zero(), to = Vec3::Zero(), tc = Vec3::Zero();
  Vec3 fd = Vec3::Zero(), td = Vec3::Zero(), ft = Vec3::Zero(), tt = Vec3::Zero();  // ft, tt: touching pairs
  std::conditional_t<Sphere, SphereDamping, char> damping;  // (a spheroid's is summed in its batch)
  if constexpr (!Sphere) batch.begin();
  bool damped = false;
  const Species& sp = model.species[state.species[p]];
  const double radius = sp.radius;  // (spheres)
  auto visit = [&](int entry) {  // a pair not apart
    const int k = entry >> 1;
    const bool is_j = entry & 1;
    const unsigned char s = pf.state[k];
    const PairResult& r = pf.result[k];
    Vec3 b;
    if constexpr (Sphere) b = sphere_branch(r, is_j, radius);
    else b = is_j ? pf.branches[k].b_j : pf.branches[k].b_i;
    const double sign = is_j ? -1.0 : 1.0;  // the force on j is the reaction
    if (s == kTouching) {  // one force closes this step and opens the next
      const Vec3 f = sign * r.f_open;
      ft += f;
      add_cross(tt, b, f);
      const auto& [damp_n, damp_t] = pf.dashpots[static_cast<std::size_t>(r.dashpots)];
      if (damp_n != 0.0 || damp_t != 0.0) {
        if constexpr (Sphere) damping.add(damp_n, damp_t, r.normal, b);
        else batch.stage(damp_n, damp_t, r.normal, b);
        damped = true;
      }
      return;
    }
    const Vec3 f_close = sign * pf.f_close[k], f_drift = sign * pf.f_drift[k];
    fc += f_close;
    add_cross(tc, b, f_close);
    fd += f_drift;
    add_cross(td, b, f_drift);
    if (s == kClosed) {
      const Vec3 f_open = sign * pf.result[k].f_open;
      fo += f_open;
      add_cross(to, b, f_open);
    }
  };
  // The entries of pairs not apart, a block at a time: compacted without a branch (which listed
  // pairs touch is as good as random, and a test per entry was often mispredicted), then their
  // records prefetched, so that their loads overlap (the records of the pairs of a particle lie
  // anywhere in the list). AR 2.5, one thread: the sums 0.297 -> 0.263 ms/step compacted, -> 0.234
  // prefetched; at AR 1, where half of the pairs touch, compacting alone was slower (0.126 ->
  // 0.140), with the prefetches faster (0.128 -> 0.122).
  constexpr int kBlock = 32;
  int live[kBlock];
  for (int e0 = inc.start[p], end = inc.start[p + 1]; e0 < end; e0 += kBlock) {
    int n_live = 0;
    for (int e = e0; e < std::min(e0 + kBlock, end); ++e) {
      live[n_live] = inc.entry[e];
      n_live += pf.state[inc.entry[e] >> 1] != kApart;
    }
    for (int c = 0; c < n_live; ++c) {
      const int k = live[c] >> 1;
      __builtin_prefetch(&pf.result[k]);
      if constexpr (!Sphere) {  // (48 bytes: on one line or two)
        __builtin_prefetch(&pf.branches[k]);
        __builtin_prefetch(reinterpret_cast<const char*>(&pf.branches[k]) + sizeof(PairBranches) - 1);
      }
    }
    for (int c = 0; c < n_live; ++c) visit(live[c]);
  }
  fc += ft, fo += ft, tc += tt, to += tt;
  if (damped) {
    // The dashpots implicit in v_{n+1}: the closing kick is M v_{n+1} = M v_{n+1/2} + dt/2 F,
    // F the forces at v_{n+1}; they were evaluated at the guess g (predict()). One step of
    // Newton's method with the particle's damping matrix D for the Jacobian, the neighbours held
    // at their guesses:
    //   (M + dt/2 D) dx = M (u - g),  u = v_{n+1/2} + dt/2 M^-1 F(g),
    // and F(g) - D dx is the force at g + dx, in (v, w). D doubles contacts between two free
    // bodies, so that summed over the bed it majorizes the dashpots' Jacobian: the step then
    // contracts the guess's error for any damping and any number of contacts
    // (docs/contact-model.md). Only touching pairs are in D, whose closing and opening forces are
    // one, so the same D dx comes off both.
    const double h = 0.5 * model.dt;
    // M (u - g), with M u = M v_{n+1/2} + dt/2 (F_close + m gravity)
    const Vec3 rv = sp.mass * (state.v[p] - pred.v[p] + h * model.gravity) + h * fc;
    if constexpr (Sphere) {  // solved with other spheres' (SphereBatch), then taken off the sums
      batch.add(p, damping, sp.mass, sp.inertia, rv, sp.inertia * (state.w[p] - pred.w[p]) + h * tc);
    } else {  // likewise (SpheroidBatch); a spheroid's inertia is symmetric about its axis
      const Vec3 axis = spheroid_axis(state.q[p]);
      const Vec3 rw =
          TopInertia::times(sp.inertia_body.x(), sp.inertia_body.y(), axis, state.w[p] - pred.w[p]) + h * tc;
      batch.add(p, sp.mass, sp.inertia_body, axis, rv, rw);
    }
  }
  out.f_open[p] = fo;
  out.f_close[p] = fc;
  out.t_open[p] = to;
  out.t_close[p] = tc;
  out.f_drift[p] = fd;
  out.t_drift[p] = td;
}

}  // namespace

namespace {

// accumulate() for a bulk of spheres only (Spheroids false: no spheroid batch in the loop, which
// made the AR 1 sums 7 % slower) or of both shapes.
template <bool Spheroids>
void accumulate_bulk(const Model& model, const State& state, const Predicted& pred, const PairIncidence& inc,
                     const PairForces& pf, ParticleForces& out, const std::function<void(int, int)>& then) {
  const int nb = state.n_bulk;
  const int nt = nb >= kParallelMin ? omp_get_max_threads() : 1;
  ChunkQueue queue(static_cast<std::size_t>(nb), kParticleChunk, nt);
  const double h = 0.5 * model.dt;
#pragma omp parallel num_threads(nt) if (nt > 1)
  {
    const int t = omp_get_thread_num();
    SphereBatch spheres;
    std::conditional_t<Spheroids, SpheroidBatch, char> spheroids;
    std::size_t chunk = 0;
    while (queue.next(t, chunk)) {
      const auto p0 = static_cast<int>(queue.begin(chunk)), p1 = static_cast<int>(queue.end(chunk));
      for (int p = p0; p < p1; ++p) {
        if (!Spheroids || model.species[state.species[p]].is_sphere()) {
          gather<true>(model, state, pred, inc, pf, p, out, spheres);
          if (spheres.n == SphereBatch::kLanes) apply(spheres, h, out);
        } else if constexpr (Spheroids) {
          gather<false>(model, state, pred, inc, pf, p, out, spheroids);
          if (spheroids.n == SpheroidBatch::kLanes) apply(spheroids, h, out);
        }
      }
      apply(spheres, h, out);
      if constexpr (Spheroids) apply(spheroids, h, out);
      if (then) then(p0, p1);
    }
  }
}

}  // namespace

void accumulate(const Model& model, const State& state, const Predicted& pred, const PairIncidence& inc,
                const PairForces& pf, ParticleForces& out, const std::function<void(int, int)>& then) {
  const int nb = state.n_bulk;
  out.f_open.resize(nb);
  out.f_close.resize(nb);
  out.t_open.resize(nb);
  out.t_close.resize(nb);
  out.f_drift.resize(nb);
  out.t_drift.resize(nb);
  if (model.all_spheres()) accumulate_bulk<false>(model, state, pred, inc, pf, out, then);
  else accumulate_bulk<true>(model, state, pred, inc, pf, out, then);
}

}  // namespace tumbler
