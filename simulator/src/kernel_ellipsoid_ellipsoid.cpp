// Ellipsoid-ellipsoid kernel: midway point (Podlozhnyuk, Pirker & Kloss 2017) by damped Newton,
// with the bounded one-dimensional form as the fallback.
//
// Everything is computed relative to c_A (so large coordinates lose nothing), with
// F_K(x) = (x - c_K)^T M_K (x - c_K) - 1 and g_K = 2 M_K (x - c_K). Unknowns (x, lambda), residual
//   r = (g_A + lambda g_B, F_A - F_B),  J = [[2 M_A + 2 lambda M_B, g_B], [(g_A - g_B)^T, 0]],
// merit phi = L^2 |r_1|^2 + r_2^2 (L: the larger bounding radius, so both parts are dimensionless).
// A Newton step is halved until phi decreases and lambda stays > 0 (at most 30 halvings: else a
// stall). Converged when the full step is below a tolerance (default 1e-8) of L (and of lambda):
// with quadratic convergence the error left after taking it is ~ its square, so the step is taken
// without another evaluation. Cap: 40 iterations by default (SolverSettings, model.hpp).
//
// Fallback: x(t) = ((1 - t) M_A + t M_B)^-1 t M_B (c_B - c_A) minimises (1 - t) F_A + t F_B; along
// it F_A rises and F_B falls (standard for such a parametric minimum), so G(t) = F_A - F_B is
// monotone with G(0) = -1 - F_B(c_A) < 0 and G(1) > 0 for distinct centres: bisection with a
// false-position step (Illinois) on [0, 1] cannot fail. Then lambda = t / (1 - t) and one polishing
// pass of Newton (undamped steps accepted only while phi decreases).
#include "kernel_ellipsoid_ellipsoid.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <limits>

namespace tumbler {
namespace {

using Mat3 = Eigen::Matrix3d;

constexpr int kMaxHalvings = 30;
constexpr int kMaxRoot = 200;  // never approached: the bracket halves at least every 4th step
constexpr double kEps = std::numeric_limits<double>::epsilon();

struct Pair {
  Mat3 ma, mb;  // M_A, M_B (world frame)
  Vec3 cb;      // c_B - c_A
  double len;   // length scale L
};

struct Eval {
  Vec3 ga, gb, r1;
  double fa, fb, phi;
};

Eval evaluate(const Pair& P, const Vec3& x, double lam) {
  Eval e;
  const Vec3 db = x - P.cb;
  const Vec3 ma_x = P.ma * x, mb_d = P.mb * db;
  e.fa = x.dot(ma_x) - 1.0;
  e.fb = db.dot(mb_d) - 1.0;
  e.ga = 2.0 * ma_x;
  e.gb = 2.0 * mb_d;
  e.r1 = e.ga + lam * e.gb;
  const double r2 = e.fa - e.fb;
  e.phi = P.len * P.len * e.r1.squaredNorm() + r2 * r2;
  return e;
}

// Newton step (dx, dlam) at (x, lam) with evaluation e; false if the Jacobian is singular. With
// J = [[H, g_B], [a^T, 0]], H = 2 (M_A + lam M_B) (symmetric positive definite for lam > 0) and
// a = g_A - g_B, by the Schur complement s = a^T H^-1 g_B of H (a closed-form 3 x 3 inverse where
// a pivoted 4 x 4 LU took about as long as the rest of the step):
//   dlam = (r_2 - a^T H^-1 r_1) / s,  dx = -H^-1 (r_1 + dlam g_B).
bool newton_step(const Pair& P, const Eval& e, double lam, Vec3& dx, double& dlam) {
  const Mat3 h_inv = (2.0 * (P.ma + lam * P.mb)).inverse();
  const Vec3 a = e.ga - e.gb, hr = h_inv * e.r1, hg = h_inv * e.gb;
  dlam = ((e.fa - e.fb) - a.dot(hr)) / a.dot(hg);
  dx = -(hr + dlam * hg);
  return std::isfinite(dlam) && dx.allFinite();
}

// Least-squares multiplier for a point: lambda minimising |g_A + lambda g_B|; `fallback` if <= 0.
double multiplier_at(const Pair& P, const Vec3& x, double fallback) {
  const Eval e = evaluate(P, x, 0.0);
  const double gb2 = e.gb.squaredNorm();
  const double lam = gb2 > 0.0 ? -e.ga.dot(e.gb) / gb2 : 0.0;
  return (std::isfinite(lam) && lam > 0.0) ? lam : fallback;
}

enum class NewtonResult { Converged, Stalled };

// Damped Newton from (x, lam); `iters` counts iterations; `polish`: undamped, few iterations.
NewtonResult newton(const Pair& P, const SolverSettings& s, Vec3& x, double& lam, int& iters, bool polish) {
  Eval e = evaluate(P, x, lam);
  const int cap = polish ? 4 : s.max_iterations;
  for (int it = 0; it < cap; ++it) {
    ++iters;
    Vec3 dx;
    double dlam;
    if (!newton_step(P, e, lam, dx, dlam)) return NewtonResult::Stalled;
    if (dx.norm() <= s.tolerance * P.len && std::abs(dlam) <= s.tolerance * lam) {
      x += dx;
      lam += dlam;
      return lam > 0.0 ? NewtonResult::Converged : NewtonResult::Stalled;
    }
    double alpha = 1.0;
    bool accepted = false;
    for (int h = 0; h <= (polish ? 0 : kMaxHalvings); ++h, alpha *= 0.5) {
      const double lt = lam + alpha * dlam;
      if (!(lt > 0.0)) continue;
      const Vec3 xt = x + alpha * dx;
      const Eval et = evaluate(P, xt, lt);
      if (et.phi < e.phi) {
        x = xt, lam = lt, e = et;
        accepted = true;
        break;
      }
    }
    if (!accepted) return NewtonResult::Stalled;
  }
  return NewtonResult::Stalled;
}

// Point on the curve x(t) and G(t) = F_A - F_B there.
double curve(const Pair& P, double t, Vec3& x) {
  const Mat3 m = (1.0 - t) * P.ma + t * P.mb;
  x = m.inverse() * (t * (P.mb * P.cb));
  const Vec3 db = x - P.cb;
  return x.dot(P.ma * x) - db.dot(P.mb * db);
}

// Bracketed root of the monotone G on [0, 1] (Illinois false position, bisection as guard).
double fallback_root(const Pair& P, Vec3& x, int& iters) {
  double lo = 0.0, hi = 1.0;
  double glo = curve(P, lo, x), ghi = curve(P, hi, x);
  int side = 0;
  double t = 0.5;
  // Stops when the bracket is a few ulps wide (or stops shrinking): the polish does the rest.
  for (int it = 0; it < kMaxRoot && hi - lo > 4.0 * kEps * hi; ++it) {
    ++iters;
    t = (glo < 0.0 && ghi > 0.0) ? (lo * ghi - hi * glo) / (ghi - glo) : 0.5 * (lo + hi);
    if (!(t > lo && t < hi) || it % 4 == 3) t = 0.5 * (lo + hi);  // guarantees the bracket shrinks
    const double g = curve(P, t, x);
    if (g == 0.0) break;
    if (g < 0.0) {
      lo = t, glo = g;
      if (side == -1) ghi *= 0.5;
      side = -1;
    } else {
      hi = t, ghi = g;
      if (side == 1) glo *= 0.5;
      side = 1;
    }
  }
  curve(P, t, x);
  return t;
}

// M = R diag(1/a^2, 1/b^2, 1/c^2) R^T and M^-1 = R diag(a^2, b^2, c^2) R^T for a body of pose p.
// A spheroid (b = c, symmetric about body x) needs only its axis u = R e_x:
// M = b^-2 1 + (a^-2 - b^-2) u u^T, M^-1 = b^2 1 + (a^2 - b^2) u u^T (no rotation matrix).
struct ShapeMatrices {
  Mat3 m, inv;
};
ShapeMatrices shape_matrices(const ShapeDesc& s, const Eigen::Quaterniond& q) {
  ShapeMatrices out;
  if (s.b == s.c) {
    const Vec3 u = spheroid_axis(q);
    const Mat3 uu = u * u.transpose();
    const double a2 = s.a * s.a, b2 = s.b * s.b;
    out.m = (1.0 / a2 - 1.0 / b2) * uu;
    out.m.diagonal().array() += 1.0 / b2;
    out.inv = (a2 - b2) * uu;
    out.inv.diagonal().array() += b2;
    return out;
  }
  const Mat3 rot = q.toRotationMatrix();
  const Vec3 d(s.a * s.a, s.b * s.b, s.c * s.c);
  out.m = rot * d.cwiseInverse().asDiagonal() * rot.transpose();
  out.inv = rot * d.asDiagonal() * rot.transpose();
  return out;
}

// delta, n, p from the midway point x (relative to c_A).
ContactGeometry geometry_at(const Pair& P, const Vec3& x, const Vec3& ca, const Mat3& inv_a,
                            const Mat3& inv_b) {
  ContactGeometry g;
  const Vec3 ga = P.ma * x;
  const double gn = ga.norm();
  g.n = gn > 0.0 ? Vec3(ga / gn) : Vec3::UnitZ();
  const Vec3 ua = inv_a * g.n, ub = inv_b * g.n;  // M^-1 n
  const double ha = std::sqrt(g.n.dot(ua)), hb = std::sqrt(g.n.dot(ub));
  g.delta = ha + hb - P.cb.dot(g.n);
  const Vec3 sa = ua / ha, sb = P.cb - ub / hb;
  g.point = ca + 0.5 * (sa + sb);
  return g;
}

}  // namespace

EllipsoidPairContact ellipsoid_ellipsoid(const ShapeDesc& ea, const Pose& pa, const ShapeDesc& eb,
                                         const Pose& pb, const Vec3* warm_start_point,
                                         EllipsoidPairStats* stats, const SolverSettings& solver) {
  require_ellipsoid(ea);
  require_ellipsoid(eb);
  const ShapeMatrices sa = shape_matrices(ea, pa.q), sb = shape_matrices(eb, pb.q);
  Pair P{sa.m, sb.m, pb.x - pa.x, std::max(ea.bounding_radius(), eb.bounding_radius())};
  const Mat3& inv_a = sa.inv;
  const Mat3& inv_b = sb.inv;
  EllipsoidPairContact out;
  if (P.cb.squaredNorm() == 0.0) {  // coincident centres: every direction is as good
    out.midway = pa.x;
    out.f = -1.0;
    out.g = geometry_at(P, Vec3::Zero(), pa.x, inv_a, inv_b);
    if (stats) stats->add(out);
    return out;
  }
  // The volume-equivalent radii r_A, r_B: cube roots, taken only where a cold start needs them.
  auto radius = [](const ShapeDesc& e) { return std::cbrt(e.a * e.b * e.c); };
  Vec3 x;
  if (warm_start_point) {
    x = *warm_start_point - pa.x;
  } else {
    const double rva = radius(ea);
    x = P.cb * (rva / (rva + radius(eb)));
  }
  double lam = multiplier_at(P, x, 0.0);
  if (!(lam > 0.0)) lam = radius(eb) / radius(ea);
  NewtonResult res = NewtonResult::Stalled;
  if (x.allFinite()) res = newton(P, solver, x, lam, out.iterations, false);
  if (res != NewtonResult::Converged || !x.allFinite()) {
    out.used_fallback = true;
    const double t = fallback_root(P, x, out.iterations);
    lam = t < 1.0 ? t / (1.0 - t) : 1e300;
    Vec3 xp = x;
    double lp = lam;
    if (newton(P, solver, xp, lp, out.iterations, true) == NewtonResult::Converged && xp.allFinite()) {
      x = xp, lam = lp;
    }
    const double g = curve(P, t, xp);  // residual of the root find, as a sanity check
    out.ok = std::isfinite(g) && x.allFinite();
  }
  const Eval e = evaluate(P, x, lam);
  out.midway = pa.x + x;
  out.lambda = lam;
  out.f = 0.5 * (e.fa + e.fb);
  out.g = geometry_at(P, x, pa.x, inv_a, inv_b);
  if (!(std::isfinite(out.g.delta) && out.g.n.allFinite() && out.g.point.allFinite())) {
    out.ok = false;
    out.g = ContactGeometry{};
    out.g.point = 0.5 * (pa.x + pb.x);
  }
  if (stats) stats->add(out);
  return out;
}

namespace {

// Lane helpers for SpheroidPairs: a symmetric 3 x 3 matrix by its six entries (named, not an
// array: g++ vectorises the lane loops only without arrays in them).
struct Sym {
  double xx, yx, yy, zx, zy, zz;
};
inline void times(const Sym& m, double v0, double v1, double v2, double& o0, double& o1, double& o2) {
  o0 = m.xx * v0 + m.yx * v1 + m.zx * v2;
  o1 = m.yx * v0 + m.yy * v1 + m.zy * v2;
  o2 = m.zx * v0 + m.zy * v1 + m.zz * v2;
}
inline Sym axis_matrix(double s, double c, double u0, double u1, double u2) {  // s 1 + c u u^T
  return Sym{s + c * u0 * u0, c * u1 * u0, s + c * u1 * u1, c * u2 * u0, c * u2 * u1, s + c * u2 * u2};
}
inline Sym load(const double (&m)[6][SpheroidPairs::kCapacity], int l) {
  return Sym{m[0][l], m[1][l], m[2][l], m[3][l], m[4][l], m[5][l]};
}
inline void store(const Sym& s, double (&m)[6][SpheroidPairs::kCapacity], int l) {
  m[0][l] = s.xx, m[1][l] = s.yx, m[2][l] = s.yy, m[3][l] = s.zx, m[4][l] = s.zy, m[5][l] = s.zz;
}

}  // namespace

void SpheroidPairs::solve() {
  const int m = n;
  const double tol = solver.tolerance;
  // Shape matrices, the least-squares multiplier at the warm start (multiplier_at) and the first
  // evaluation (newton()'s).
#pragma omp simd
  for (int l = 0; l < m; ++l) {
    const double aa2 = a_a[l] * a_a[l], ba2 = b_a[l] * b_a[l], ab2 = a_b[l] * a_b[l], bb2 = b_b[l] * b_b[l];
    const Sym MA = axis_matrix(1.0 / ba2, 1.0 / aa2 - 1.0 / ba2, ua[0][l], ua[1][l], ua[2][l]);
    const Sym MB = axis_matrix(1.0 / bb2, 1.0 / ab2 - 1.0 / bb2, ub[0][l], ub[1][l], ub[2][l]);
    store(MA, ma_, l);
    store(MB, mb_, l);
    store(axis_matrix(ba2, aa2 - ba2, ua[0][l], ua[1][l], ua[2][l]), ia_, l);
    store(axis_matrix(bb2, ab2 - bb2, ub[0][l], ub[1][l], ub[2][l]), ib_, l);
    const double aa = a_a[l], ba = b_a[l], ab = a_b[l], bb = b_b[l];
    const double len_a = aa > ba ? aa : ba, len_b = ab > bb ? ab : bb;  // (not std::max of references)
    len_[l] = len_a > len_b ? len_a : len_b;
    const double x0 = x[0][l], x1 = x[1][l], x2 = x[2][l];
    const double d0 = x0 - cb[0][l], d1 = x1 - cb[1][l], d2 = x2 - cb[2][l];
    double mx0, mx1, mx2, md0, md1, md2;
    times(MA, x0, x1, x2, mx0, mx1, mx2);
    times(MB, d0, d1, d2, md0, md1, md2);
    const double fa = x0 * mx0 + x1 * mx1 + x2 * mx2 - 1.0, fb = d0 * md0 + d1 * md1 + d2 * md2 - 1.0;
    const double ga0 = 2.0 * mx0, ga1 = 2.0 * mx1, ga2 = 2.0 * mx2, gb0 = 2.0 * md0, gb1 = 2.0 * md1, gb2 = 2.0 * md2;
    const double gb_sq = gb0 * gb0 + gb1 * gb1 + gb2 * gb2;
    const double lam = -(ga0 * gb0 + ga1 * gb1 + ga2 * gb2) / gb_sq;
    const double r0 = ga0 + lam * gb0, r1 = ga1 + lam * gb1, r2 = ga2 + lam * gb2, rr = fa - fb;
    lam_[l] = lam;
    ga_[0][l] = ga0, ga_[1][l] = ga1, ga_[2][l] = ga2, gb_[0][l] = gb0, gb_[1][l] = gb1, gb_[2][l] = gb2;
    fa_[l] = fa, fb_[l] = fb;
    phi_[l] = len_[l] * len_[l] * (r0 * r0 + r1 * r1 + r2 * r2) + rr * rr;
    const double cb2 = cb[0][l] * cb[0][l] + cb[1][l] * cb[1][l] + cb[2][l] * cb[2][l];
    // (lambda <= 0 or not finite, coincident centres: ellipsoid_ellipsoid's own ways out)
    const bool fine = (gb_sq > 0.0) & (lam > 0.0) & (lam < std::numeric_limits<double>::infinity()) & (cb2 > 0.0);
    scalar[l] = fine ? 0 : 1;
    active_[l] = fine ? 1 : 0;
    iterations[l] = 0;
  }
  // newton()'s iterations while full steps are taken.
  for (int it = 0; it < solver.max_iterations; ++it) {
    std::int64_t any = 0;
#pragma omp simd reduction(| : any)
    for (int l = 0; l < m; ++l) {
      const double lam = lam_[l];
      const Sym MA = load(ma_, l), MB = load(mb_, l);
      // newton_step(): H = 2 (M_A + lambda M_B), inverted by its adjugate
      const Sym H{2.0 * (MA.xx + lam * MB.xx), 2.0 * (MA.yx + lam * MB.yx), 2.0 * (MA.yy + lam * MB.yy),
                  2.0 * (MA.zx + lam * MB.zx), 2.0 * (MA.zy + lam * MB.zy), 2.0 * (MA.zz + lam * MB.zz)};
      const double c00 = H.yy * H.zz - H.zy * H.zy, c10 = H.zy * H.zx - H.yx * H.zz, c20 = H.yx * H.zy - H.yy * H.zx;
      const double c11 = H.xx * H.zz - H.zx * H.zx, c21 = H.yx * H.zx - H.xx * H.zy, c22 = H.xx * H.yy - H.yx * H.yx;
      const double inv_det = 1.0 / (H.xx * c00 + H.yx * c10 + H.zx * c20);
      const Sym K{c00 * inv_det, c10 * inv_det, c11 * inv_det, c20 * inv_det, c21 * inv_det, c22 * inv_det};
      const double ga0 = ga_[0][l], ga1 = ga_[1][l], ga2 = ga_[2][l], gb0 = gb_[0][l], gb1 = gb_[1][l], gb2 = gb_[2][l];
      const double r0 = ga0 + lam * gb0, r1 = ga1 + lam * gb1, r2 = ga2 + lam * gb2;
      double hr0, hr1, hr2, hg0, hg1, hg2;
      times(K, r0, r1, r2, hr0, hr1, hr2);
      times(K, gb0, gb1, gb2, hg0, hg1, hg2);
      const double a0 = ga0 - gb0, a1 = ga1 - gb1, a2 = ga2 - gb2;
      const double dlam = ((fa_[l] - fb_[l]) - (a0 * hr0 + a1 * hr1 + a2 * hr2)) / (a0 * hg0 + a1 * hg1 + a2 * hg2);
      const double dx0 = -(hr0 + dlam * hg0), dx1 = -(hr1 + dlam * hg1), dx2 = -(hr2 + dlam * hg2);
      const double big = std::numeric_limits<double>::infinity();
      const bool finite =
          (std::abs(dlam) < big) & (std::abs(dx0) < big) & (std::abs(dx1) < big) & (std::abs(dx2) < big);
      const double dx_norm = std::sqrt(dx0 * dx0 + dx1 * dx1 + dx2 * dx2);
      const bool converged = (dx_norm <= tol * len_[l]) & (std::abs(dlam) <= tol * lam);
      // the full step's point and its evaluation (the line search's first trial)
      const double lt = lam + dlam;
      const double xt0 = x[0][l] + dx0, xt1 = x[1][l] + dx1, xt2 = x[2][l] + dx2;
      const double d0 = xt0 - cb[0][l], d1 = xt1 - cb[1][l], d2 = xt2 - cb[2][l];
      double mx0, mx1, mx2, md0, md1, md2;
      times(MA, xt0, xt1, xt2, mx0, mx1, mx2);
      times(MB, d0, d1, d2, md0, md1, md2);
      const double fa = xt0 * mx0 + xt1 * mx1 + xt2 * mx2 - 1.0, fb = d0 * md0 + d1 * md1 + d2 * md2 - 1.0;
      const double s0 = 2.0 * mx0 + lt * (2.0 * md0), s1 = 2.0 * mx1 + lt * (2.0 * md1),
                   s2 = 2.0 * mx2 + lt * (2.0 * md2);
      const double rr = fa - fb;
      const double phi = len_[l] * len_[l] * (s0 * s0 + s1 * s1 + s2 * s2) + rr * rr;
      const bool accepted = (lt > 0.0) & (phi < phi_[l]);
      const bool act = active_[l] != 0;
      const bool moves = act & finite & (converged | accepted);  // x += dx, lambda += dlambda
      const bool take_eval = moves & !converged;
      x[0][l] = moves ? xt0 : x[0][l];
      x[1][l] = moves ? xt1 : x[1][l];
      x[2][l] = moves ? xt2 : x[2][l];
      lam_[l] = moves ? lt : lam;
      ga_[0][l] = take_eval ? 2.0 * mx0 : ga0, ga_[1][l] = take_eval ? 2.0 * mx1 : ga1;
      ga_[2][l] = take_eval ? 2.0 * mx2 : ga2;
      gb_[0][l] = take_eval ? 2.0 * md0 : gb0, gb_[1][l] = take_eval ? 2.0 * md1 : gb1;
      gb_[2][l] = take_eval ? 2.0 * md2 : gb2;
      fa_[l] = take_eval ? fa : fa_[l];
      fb_[l] = take_eval ? fb : fb_[l];
      phi_[l] = take_eval ? phi : phi_[l];
      iterations[l] += act ? 1 : 0;
      // Done: converged with lambda > 0. Stalled (to the scalar kernel): a step not finite, a
      // full step not accepted, or lambda <= 0 at convergence.
      const bool stalled = act & ((!finite) | ((!converged) & (!accepted)) | (converged & (!(lt > 0.0))));
      scalar[l] = stalled ? 1 : scalar[l];
      const bool still = act & !stalled & !converged;
      active_[l] = still ? 1 : 0;
      any |= still ? 1 : 0;
    }
    if (!any) break;
  }
  // geometry_at(): n from grad F_A, the support points along n.
#pragma omp simd
  for (int l = 0; l < m; ++l) {
    scalar[l] = active_[l] != 0 ? 1 : scalar[l];  // the cap: ellipsoid_ellipsoid's fallback
    const Sym MA = load(ma_, l), IA = load(ia_, l), IB = load(ib_, l);
    double g0, g1, g2;
    times(MA, x[0][l], x[1][l], x[2][l], g0, g1, g2);
    const double inv_gn = 1.0 / std::sqrt(g0 * g0 + g1 * g1 + g2 * g2);
    const double n0 = g0 * inv_gn, n1 = g1 * inv_gn, n2 = g2 * inv_gn;
    double va0, va1, va2, vb0, vb1, vb2;
    times(IA, n0, n1, n2, va0, va1, va2);
    times(IB, n0, n1, n2, vb0, vb1, vb2);
    const double ha = std::sqrt(n0 * va0 + n1 * va1 + n2 * va2), hb = std::sqrt(n0 * vb0 + n1 * vb1 + n2 * vb2);
    const double dl = ha + hb - (cb[0][l] * n0 + cb[1][l] * n1 + cb[2][l] * n2);
    const double p0 = 0.5 * (va0 / ha + cb[0][l] - vb0 / hb), p1 = 0.5 * (va1 / ha + cb[1][l] - vb1 / hb),
                 p2 = 0.5 * (va2 / ha + cb[2][l] - vb2 / hb);
    delta[l] = dl;
    normal[0][l] = n0, normal[1][l] = n1, normal[2][l] = n2;
    point[0][l] = p0, point[1][l] = p1, point[2][l] = p2;
    const double big = std::numeric_limits<double>::infinity();
    const bool finite = (std::abs(dl) < big) & (std::abs(p0) < big) & (std::abs(p1) < big) & (std::abs(p2) < big) &
                        (inv_gn < big);
    scalar[l] = finite ? scalar[l] : 1;
  }
}

double ellipsoids_gap_bound(const ShapeDesc& ea, const Pose& pa, const ShapeDesc& eb, const Pose& pb) {
  const Vec3 d = pb.x - pa.x;
  const double dist = d.norm();
  const double slack = 1e-12 * (ea.bounding_radius() + eb.bounding_radius() + dist);
  const double spheres = dist - (ea.bounding_radius() + eb.bounding_radius());
  if (spheres > 0.0) return spheres - slack;
  // Oriented boxes (Gottschalk et al. 1996): R = R_A^T R_B, t = R_A^T d, in A's frame (from the
  // quaternions: one rotation matrix, not two and their product).
  const Eigen::Quaterniond qa_inv = pa.q.conjugate();
  const Mat3 R = (qa_inv * pb.q).toRotationMatrix();
  const Mat3 A = R.cwiseAbs().array() + 1e-12;  // guards near-parallel edges
  const Vec3 t = qa_inv * d;
  const Vec3 ha(ea.a, ea.b, ea.c), hb(eb.a, eb.b, eb.c);
  double gap = spheres;
  for (int i = 0; i < 3; ++i) {
    gap = std::max(gap, std::abs(t[i]) - (ha[i] + A.row(i).dot(hb)));          // A's face i
    gap = std::max(gap, std::abs(t.dot(R.col(i))) - (A.col(i).dot(ha) + hb[i]));  // B's face i
  }
  for (int i = 0; i < 3; ++i) {
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    for (int j = 0; j < 3; ++j) {
      const int j1 = (j + 1) % 3, j2 = (j + 2) % 3;
      const double ra_ = ha[i1] * A(i2, j) + ha[i2] * A(i1, j);
      const double rb_ = hb[j1] * A(i, j2) + hb[j2] * A(i, j1);
      const double proj = std::abs(t[i2] * R(i1, j) - t[i1] * R(i2, j));
      gap = std::max(gap, proj - (ra_ + rb_));  // axis u_i x v_j, |axis| <= 1
    }
  }
  return gap - slack;
}

}  // namespace tumbler
