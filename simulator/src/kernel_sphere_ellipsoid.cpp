// Sphere-ellipsoid kernel: closest point on an ellipsoid (Eberly 2013) and the contact built on it.
//
// Closest point. In the body frame, with the point y reflected into the first octant and the axes
// sorted so that e0 >= e1 >= e2, the closest surface point is x_i = e_i^2 y_i / (t + e_i^2) for the
// Lagrange multiplier t, the root of F(t) = sum_i (e_i y_i / (t + e_i^2))^2 - 1 (Eberly). If the
// smallest axis' coordinate y_m is > 0 the root lies in t > -e_m^2, where F falls monotonically
// from +inf to -1; t > 0 outside, t < 0 inside. If y_m = 0 the closest point may leave the plane
// y_m = 0 (t = -e_m^2, closed form), else the problem drops to the remaining axes (Eberly's case
// analysis, applied recursively down to one axis).
//
// Root finding. With the smallest active axis e_m as the unit we solve in u = (t + e_m^2)/e_m^2 > 0:
//   Q(u) = sum_i (c_i / (u + d_i))^2 = 1,  c_i = e_i y_i / e_m^2,  d_i = (e_i^2 - e_m^2) / e_m^2,
// (d_i computed as (e_i - e_m)(e_i + e_m)/e_m^2 so near-degenerate axes lose nothing). Working in u
// rather than t keeps full relative precision when the root nears the pole u = 0 (deep points near
// the flat faces of oblate spheroids). Instead of Newton on Q - 1 (convex: from the left it creeps
// when a pole term dominates) we apply Newton to h(u) = Q(u)^(-1/2) - 1. Q^(-1/2) is the weighted
// power mean of exponent -2 of the u + d_i, hence concave in u, and exactly linear when there is a
// single term or all d_i are equal (a sphere: one step). For concave increasing h, Newton from
// the left of the root rises monotonically to it, never overshooting; from the right it lands on
// the left in one step. So: start at a lower bound, keep a bracket [lo, hi] updated from the sign
// of Q - 1, and bisect whenever a step would leave it (only rounding could cause that; no case
// in the tests does); stop when the step is below 4e-9 u (then taking it leaves an error under an
// ulp, see below) or the bracket collapses. Bounds:
//   lo = max_i (c_i - d_i)  (term i alone reaches 1 there),  hi = |c|  (every u + d_i >= u),
// and u = 1 (t = 0) bounds the root from the side given by whether y is inside.
//
// Outputs: w_i = x_i / e_i = c_i / (u + d_i), x_i = e_i w_i; the outward normal is the gradient
// direction (x_i / e_i^2), which, unlike (y - x)/|y - x|, is well defined on the surface; the
// signed distance is d = (y - x) . n_out (y - x = t grad, so the sign comes out by itself).
#include "kernel_sphere_ellipsoid.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace tumbler {
namespace {

constexpr int kMaxIterations = 100;
constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kStepTol = 4e-9;  // ~ sqrt(eps) / 4

struct Root {
  double u = 1.0;
  int iterations = 0;
  int safeguard_steps = 0;
  bool capped = false;
};

// Root u > 0 of sum_{i<k} (c_i / (u + d_i))^2 = 1, where d_i >= 0, c_i >= 0 and some c_i > 0 with
// d_i = 0. `g` = Q(1) - 1 says which side of the root u = 1 is (g < 0: y inside). `guess`: where
// to start if it lies inside the bracket (from either side Newton on the concave h converges).
Root solve_multiplier(const double* c, const double* d, int k, double g, double guess) {
  Root r;
  if (g == 0.0) return r;  // on the surface: t = 0
  double lo = 0.0, cmax = 0.0, sum = 0.0;
  for (int i = 0; i < k; ++i) {
    lo = std::max(lo, c[i] - d[i]);  // > 0: the smallest axis has d = 0, c > 0
    cmax = std::max(cmax, c[i]);
  }
  for (int i = 0; i < k; ++i) sum += (c[i] / cmax) * (c[i] / cmax);
  double hi = cmax * std::sqrt(sum);  // |c|, scaled so that tiny c do not underflow
  if (g < 0.0) hi = std::min(hi, 1.0);
  else lo = std::max(lo, 1.0);
  if (lo > hi) hi = lo;  // only through rounding: the bounds then agree to an ulp or so
  // Widen by a few ulps: a bound may be the exact root (for a sphere hi is), and the bracket test
  // below is strict, so that a step landing on an already evaluated end counts as a failure.
  lo *= 1.0 - 8.0 * kEps;
  hi *= 1.0 + 8.0 * kEps;
  double u = guess > lo && guess < hi ? guess : lo;
  while (true) {
    if (r.iterations == kMaxIterations) {
      r.capped = true;
      break;
    }
    ++r.iterations;
    double q = 0.0, s3 = 0.0;
    for (int i = 0; i < k; ++i) {
      const double inv = 1.0 / (u + d[i]);
      const double w2 = (c[i] * inv) * (c[i] * inv);
      q += w2;
      s3 += w2 * inv;
    }
    if (q > 1.0) lo = u;
    else if (q < 1.0) hi = u;
    else break;
    const double step = q * (std::sqrt(q) - 1.0) / s3;  // Newton on Q^(-1/2) - 1
    // Converged: quadratic convergence leaves an error of about |h''/h'| step^2 <~ 3 step^2 / u
    // after this step (h is a power mean of the u + d_i >= u), below an ulp once
    // |step| <= 4e-9 u, so the step is taken without another evaluation. (Checked before the
    // bracket test: a last step of an ulp may sit on the bracket's end.)
    if (std::abs(step) <= kStepTol * u) {
      u += step;
      break;
    }
    double next = u + step;
    if (!(next > lo && next < hi)) {
      next = 0.5 * (lo + hi);
      ++r.safeguard_steps;
    }
    const bool done = hi - lo <= 4.0 * kEps * u;
    u = next;
    if (done) break;
  }
  r.u = u;
  return r;
}

// First-octant problem with sorted axes E[0] >= E[1] >= E[2] > 0 and Y[i] >= 0: fills W[i] =
// x_i / E[i] of the closest point (sum W^2 = 1) and the iteration counts.
void closest_sorted(const double* E, const double* Y, double* W, double warm_t, EllipsoidPoint& out) {
  W[0] = W[1] = W[2] = 0.0;
  int k = 3;  // axes still in play; the dropped ones (index >= k) have Y = 0 and x = 0
  while (k > 1) {
    const int m = k - 1;  // smallest axis in play
    if (Y[m] > 0.0) {
      // Regular case: root find over the axes in play with Y > 0 (x_i = 0 where Y_i = 0).
      double c[3], d[3];
      int idx[3], na = 0;
      double g = -1.0;
      const double inv_em2 = 1.0 / (E[m] * E[m]);
      for (int i = 0; i < k; ++i) {
        if (!(Y[i] > 0.0)) continue;
        c[na] = E[i] * Y[i] * inv_em2;
        d[na] = (E[i] - E[m]) * (E[i] + E[m]) * inv_em2;
        idx[na++] = i;
        g += (Y[i] / E[i]) * (Y[i] / E[i]);
      }
      const double em2 = E[m] * E[m];
      const Root r = solve_multiplier(c, d, na, g, warm_t / em2 + 1.0);  // u = (t + e_m^2) / e_m^2
      out.t = (r.u - 1.0) * em2;
      out.iterations = r.iterations;
      out.safeguard_steps = r.safeguard_steps;
      out.capped = r.capped;
      for (int j = 0; j < na; ++j) W[idx[j]] = c[j] / (r.u + d[j]);
      return;
    }
    // Y[m] = 0: try the off-plane solution t = -E[m]^2 (Eberly), valid if every axis in play with
    // Y > 0 is strictly longer than E[m] and the resulting point lies within the ellipse.
    double wt[3] = {0.0, 0.0, 0.0};
    double sum = 0.0;
    bool ok = true;
    for (int i = 0; i < m; ++i) {
      if (!(Y[i] > 0.0)) continue;
      if (!(E[i] > E[m])) {
        ok = false;
        break;
      }
      wt[i] = E[i] * Y[i] / ((E[i] - E[m]) * (E[i] + E[m]));
      sum += wt[i] * wt[i];
    }
    if (ok && sum < 1.0) {
      for (int i = 0; i < m; ++i) W[i] = wt[i];
      W[m] = std::sqrt(1.0 - sum);
      return;
    }
    k = m;  // the closest point lies in the plane x_m = 0
  }
  W[0] = 1.0;  // one axis left, Y[0] >= 0: the end of the segment
}

}  // namespace

EllipsoidPoint closest_point_on_ellipsoid(const Vec3& semi_axes, const Vec3& y, double warm_t) noexcept {
  EllipsoidPoint out;
  // Sort the axes in decreasing length (o[k]: original index of sorted axis k).
  int o[3] = {0, 1, 2};
  const auto swap_if = [&](int i, int j) {
    if (semi_axes[o[i]] < semi_axes[o[j]]) std::swap(o[i], o[j]);
  };
  swap_if(0, 1);
  swap_if(1, 2);
  swap_if(0, 1);
  double E[3], Y[3], W[3];
  for (int k = 0; k < 3; ++k) {
    E[k] = semi_axes[o[k]];
    Y[k] = std::abs(y[o[k]]);
  }
  // Coordinates below 1e-100 of the body size are set to 0: the result is continuous as they go
  // to 0 from above (the first-octant closest point), it changes by at most that much, and the
  // root finder is spared subnormal numbers (u ~ y_m / e_m near the pole).
  const double tiny = 1e-100 * E[0];
  for (double& v : Y) v = v < tiny ? 0.0 : v;
  closest_sorted(E, Y, W, warm_t, out);
  double gnorm2 = 0.0, g[3];
  for (int k = 0; k < 3; ++k) {
    g[k] = W[k] / E[k];
    gnorm2 += g[k] * g[k];
  }
  const double inv_g = 1.0 / std::sqrt(gnorm2);  // sum W^2 = 1, so |g| >= 1 / (sqrt(3) E[0])
  double dist = 0.0;
  for (int k = 0; k < 3; ++k) {
    const double sign = y[o[k]] < 0.0 ? -1.0 : 1.0;
    const double x = E[k] * W[k];
    const double n = g[k] * inv_g;
    out.q[o[k]] = sign * x;
    out.n_out[o[k]] = sign * n;
    dist += (Y[k] - x) * n;
  }
  out.d = dist;
  return out;
}

void SpheroidPoints::solve() {
  const int m = n;
  // The axial and radial coordinates, and the two-term problem of closest_sorted(): the larger
  // semi-axis `big` with its coordinate Y0, the smaller `small` (e_m) with Y1; in the units of
  // solve_multiplier, c0, c1, d0 (d1 = 0) and the bracket.
#pragma omp simd
  for (int l = 0; l < m; ++l) {
    const double z = y[0][l] * u[0][l] + y[1][l] * u[1][l] + y[2][l] * u[2][l];
    double px = y[0][l] - z * u[0][l], py = y[1][l] - z * u[1][l], pz = y[2][l] - z * u[2][l];
    // Once more (Gram-Schmidt twice): where P is near the rounding of y, p is not yet across u.
    const double pu = px * u[0][l] + py * u[1][l] + pz * u[2][l];
    px -= pu * u[0][l], py -= pu * u[1][l], pz -= pu * u[2][l];
    const double P = std::sqrt(px * px + py * py + pz * pz), Z = std::abs(z);
    const bool prolate = a[l] >= b[l];
    const double big = prolate ? a[l] : b[l], small = prolate ? b[l] : a[l];
    const double Y0 = prolate ? Z : P, Y1 = prolate ? P : Z;
    const double inv_em2 = 1.0 / (small * small);
    const double c0 = big * Y0 * inv_em2, c1 = Y1 / small;
    const double d0 = (big - small) * (big + small) * inv_em2;
    const double g = (Y0 / big) * (Y0 / big) + c1 * c1 - 1.0;
    double lo = std::max(std::max(c0 - d0, c1), 0.0);
    double hi = std::sqrt(c0 * c0 + c1 * c1);
    hi = g < 0.0 ? std::min(hi, 1.0) : hi;
    lo = g < 0.0 ? lo : std::max(lo, 1.0);
    hi = lo > hi ? lo : hi;
    lo *= 1.0 - 8.0 * kEps;
    hi *= 1.0 + 8.0 * kEps;
    const double guess = warm_t[l] / (small * small) + 1.0;
    z_[l] = z, p_[0][l] = px, p_[1][l] = py, p_[2][l] = pz, y0_[l] = Y0, y1_[l] = Y1;
    big_[l] = big, small_[l] = small, prolate_[l] = prolate;
    c0_[l] = c0, c1_[l] = c1, d0_[l] = d0, lo_[l] = lo, hi_[l] = hi, em2_[l] = small * small;
    u_[l] = (guess > lo) & (guess < hi) ? guess : lo;
    // The smallest axis' coordinate > 0 (and finite): the regular case of closest_sorted().
    const bool regular = (Y1 > 1e-100 * big) & (Y1 < std::numeric_limits<double>::infinity()) & (P < 1e300);
    regular_[l] = regular;
    active_[l] = regular & (g != 0.0);  // g = 0: on the surface, t = 0 (u = 1)
    u_[l] = g == 0.0 ? 1.0 : u_[l];
    iterations[l] = 0, safeguard_steps[l] = 0;
  }
  // solve_multiplier()'s iteration, one step for every lane still going per sweep.
  for (int it = 0; it < kMaxIterations; ++it) {
    std::int64_t any = 0;
#pragma omp simd reduction(| : any)
    for (int l = 0; l < m; ++l) {
      const double uu = u_[l];
      const double inv0 = 1.0 / (uu + d0_[l]), inv1 = 1.0 / uu;
      const double w0 = c0_[l] * inv0, w1 = c1_[l] * inv1;
      const double q2 = w0 * w0 + w1 * w1, s3 = w0 * w0 * inv0 + w1 * w1 * inv1;
      const double lo = q2 > 1.0 ? uu : lo_[l], hi = q2 < 1.0 ? uu : hi_[l];
      const bool exact = q2 == 1.0;
      const double step = q2 * (std::sqrt(q2) - 1.0) / s3;
      const bool converged = std::abs(step) <= kStepTol * uu;
      double next = uu + step;
      const bool outside = !((next > lo) & (next < hi));
      next = outside ? 0.5 * (lo + hi) : next;
      const bool collapsed = hi - lo <= 4.0 * kEps * uu;
      const double new_u = exact ? uu : (converged ? uu + step : next);
      const bool act = active_[l] != 0;
      u_[l] = act ? new_u : uu;
      lo_[l] = act ? lo : lo_[l];
      hi_[l] = act ? hi : hi_[l];
      iterations[l] += act ? 1 : 0;
      safeguard_steps[l] += act & !exact & !converged & outside ? 1 : 0;
      const bool still = act & !exact & !converged & !collapsed;
      active_[l] = still;
      any |= still;
    }
    if (!any) break;
  }
  // The point, the normal and the distance (closest_point_on_ellipsoid's last lines), back in
  // the world frame: q = sign(z) x_z u + x_P p / P.
#pragma omp simd
  for (int l = 0; l < m; ++l) {
    capped[l] = active_[l];
    const double uu = u_[l], big = big_[l], small = small_[l];
    const double w0 = c0_[l] / (uu + d0_[l]), w1 = c1_[l] / uu;
    const double g0 = w0 / big, g1 = w1 / small;
    const double inv_g = 1.0 / std::sqrt(g0 * g0 + g1 * g1);
    const double n0 = g0 * inv_g, n1 = g1 * inv_g, x0 = big * w0, x1 = small * w1;
    const double Y0 = y0_[l], Y1 = y1_[l];
    d[l] = (Y0 - x0) * n0 + (Y1 - x1) * n1;
    t[l] = (uu - 1.0) * em2_[l];
    const bool prolate = prolate_[l] != 0;
    const double sz = z_[l] < 0.0 ? -1.0 : 1.0;
    const double xz = sz * (prolate ? x0 : x1), xp = prolate ? x1 : x0;
    const double nz = sz * (prolate ? n0 : n1), np = prolate ? n1 : n0;
    const double P = prolate ? Y1 : Y0;
    const double inv_p = P > 0.0 ? 1.0 / P : 0.0;  // P = 0 only where x_P = n_P = 0
    for (int k = 0; k < 3; ++k) {
      q[k][l] = xz * u[k][l] + xp * inv_p * p_[k][l];
      n_out[k][l] = nz * u[k][l] + np * inv_p * p_[k][l];
    }
  }
  // The rest, one by one, in the frame (u, e1, e2), e1 along the radial direction (any unit vector
  // across u where P = 0).
  for (int l = 0; l < m; ++l) {
    if (regular_[l]) continue;
    const Vec3 axis(u[0][l], u[1][l], u[2][l]), p(p_[0][l], p_[1][l], p_[2][l]);
    const double P = p.norm();
    Vec3 e1 = P > 0.0 ? Vec3(p / P) : axis.unitOrthogonal();
    const Vec3 e2 = axis.cross(e1);
    const EllipsoidPoint cp = closest_point_on_ellipsoid(Vec3(a[l], b[l], b[l]), Vec3(z_[l], P > 0.0 ? P : 0.0, 0.0),
                                                         warm_t[l]);
    const Vec3 qw = cp.q[0] * axis + cp.q[1] * e1 + cp.q[2] * e2;
    const Vec3 nw = cp.n_out[0] * axis + cp.n_out[1] * e1 + cp.n_out[2] * e2;
    for (int k = 0; k < 3; ++k) q[k][l] = qw[k], n_out[k][l] = nw[k];
    d[l] = cp.d, t[l] = cp.t;
    iterations[l] = cp.iterations, safeguard_steps[l] = cp.safeguard_steps, capped[l] = cp.capped ? 1 : 0;
  }
}

ContactGeometry sphere_ellipsoid(const Vec3& sphere_centre, double r, const ShapeDesc& e,
                                 const Pose& pe, KernelStats* stats, double* t) {
  require_ellipsoid(e);
  const Eigen::Matrix3d rot = pe.q.toRotationMatrix();
  const Vec3 y = rot.transpose() * (sphere_centre - pe.x);
  const EllipsoidPoint cp =
      closest_point_on_ellipsoid(Vec3(e.a, e.b, e.c), y, t ? *t : std::numeric_limits<double>::quiet_NaN());
  if (stats) stats->add(cp);
  if (t) *t = cp.t;
  const Vec3 n_out = rot * cp.n_out;
  const Vec3 q = pe.x + rot * cp.q;
  ContactGeometry g;
  g.delta = r - cp.d;
  g.n = -n_out;
  g.point = 0.5 * (q + sphere_centre - r * n_out);
  return g;
}

ContactGeometry ellipsoid_sphere(const ShapeDesc& e, const Pose& pe, const Vec3& sphere_centre,
                                 double r, KernelStats* stats, double* t) {
  ContactGeometry g = sphere_ellipsoid(sphere_centre, r, e, pe, stats, t);
  g.n = -g.n;
  return g;
}

double sphere_ellipsoid_gap_bound(const Vec3& sphere_centre, double r, const ShapeDesc& e, const Pose& pe) {
  const Vec3 rel = sphere_centre - pe.x;
  const double rb = e.bounding_radius();
  const double dist = rel.norm();
  const double slack = 1e-12 * (r + rb + dist);
  const double spheres = dist - (rb + r);
  if (spheres > 0.0) return spheres - slack;
  const Vec3 y = pe.q.conjugate() * rel;  // into the body frame
  const double half[3] = {e.a, e.b, e.c};
  double excess2 = 0.0;  // squared distance from the box to the sphere centre
  for (int i = 0; i < 3; ++i) {
    const double over = std::abs(y[i]) - half[i];
    if (over > 0.0) excess2 += over * over;
  }
  return std::max(spheres, std::sqrt(excess2) - r) - slack;
}

}  // namespace tumbler
