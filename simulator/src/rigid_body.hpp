// Rotation of a rigid body with a body-frame principal inertia (spheroids, issue 3).
//
// State: orientation q (body -> world) and the world-frame angular momentum L. One step of length
// dt under a torque T that is held fixed over the step (it comes from the contact forces, as the
// forces do for the velocity Verlet of the centres):
//   L += dt/2 T;  free rotation for dt;  L += dt/2 T
// The free rotation is exact for a symmetric top (two equal principal moments, as every spheroid
// has): the body turns about the fixed L at |L| / I_perp and about its symmetry axis e at
// (L.e) (1/I_sym - 1/I_perp), the two rotations applied on either side of q (e.g. Landau &
// Lifshitz, Mechanics §33). Other bodies use the symplectic splitting of Dullweber, Leimkuhler &
// McLachlan (J. Chem. Phys. 107, 5840, 1997): exact rotations about the body axes, R1(dt/2)
// R2(dt/2) R3(dt) R2(dt/2) R1(dt/2). Each sub-rotation keeps |L| exactly and is itself an exact
// solution of a piece of the Hamiltonian, so the whole is time reversible and symplectic: no
// energy drift, only a bounded O(dt^2) error. Both keep |L| and the energy; Euler's equations
// with their gyroscopic term are what they integrate, nothing of them is dropped.
#pragma once

#include "model.hpp"
#include "shape.hpp"

#include <Eigen/Geometry>

#include <cmath>

namespace tumbler {

using Quat = Eigen::Quaterniond;

// Angular velocity (world frame) from L: w = R I^-1 R^T L.
inline Vec3 angular_velocity(const Quat& q, const Vec3& inertia_body, const Vec3& L) {
  const Vec3 pi = q.conjugate() * L;  // body-frame angular momentum
  return q * Vec3(pi.x() / inertia_body.x(), pi.y() / inertia_body.y(), pi.z() / inertia_body.z());
}

// World-frame angular momentum from w: L = R I R^T w.
inline Vec3 angular_momentum(const Quat& q, const Vec3& inertia_body, const Vec3& w) {
  return q * inertia_body.cwiseProduct(q.conjugate() * w);
}

// Angular acceleration (world frame) that a torque gives at this orientation: R I^-1 R^T T.
inline Vec3 inverse_inertia_times(const Quat& q, const Vec3& inertia_body, const Vec3& torque) {
  return q * (q.conjugate() * torque).cwiseQuotient(inertia_body);
}

// Rotational kinetic energy, (1/2) sum_k pi_k^2 / I_k.
inline double rotational_energy(const Quat& q, const Vec3& inertia_body, const Vec3& L) {
  const Vec3 pi = q.conjugate() * L;
  return 0.5 * (pi.x() * pi.x() / inertia_body.x() + pi.y() * pi.y() / inertia_body.y() +
                pi.z() * pi.z() / inertia_body.z());
}

namespace detail {
// Exact free rotation about body axis k for time h: the body turns by theta = pi_k h / I_k about
// its axis k, so in the body frame the angular momentum turns by -theta about that axis. One sine
// and cosine, of theta/2, give both the quaternion and the plane rotation of pi (cos theta =
// (c - s)(c + s), sin theta = 2 s c); through Eigen's AngleAxis the two took two of each.
inline void rotate_about_body_axis(int k, double h, const Vec3& inertia_body, Quat& q, Vec3& pi) {
  const double half = 0.5 * pi[k] * h / inertia_body[k];
  const double s = std::sin(half), c = std::cos(half);
  Quat turn(c, 0.0, 0.0, 0.0);
  turn.vec()[k] = s;
  q = q * turn;
  const double cos_t = (c - s) * (c + s), sin_t = 2.0 * s * c;
  const int a = (k + 1) % 3, b = (k + 2) % 3;  // the plane of the turn, in the right-handed order
  const double pa = pi[a], pb = pi[b];
  pi[a] = cos_t * pa + sin_t * pb;
  pi[b] = cos_t * pb - sin_t * pa;
}
}  // namespace detail

// Free rotation for dt by the splitting (any inertia; L is constant in the world frame, q and the
// body-frame L change).
inline void free_rotation_splitting(Quat& q, const Vec3& inertia_body, const Vec3& L, double dt) {
  Vec3 pi = q.conjugate() * L;
  detail::rotate_about_body_axis(0, 0.5 * dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(1, 0.5 * dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(2, dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(1, 0.5 * dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(0, 0.5 * dt, inertia_body, q, pi);
  q.normalize();  // round-off only: every factor is a unit quaternion
}

// The body axis k of a symmetric top (the two other principal moments equal), or -1.
inline int symmetry_axis(const Vec3& inertia_body) {
  if (inertia_body.y() == inertia_body.z()) return 0;
  if (inertia_body.x() == inertia_body.z()) return 1;
  if (inertia_body.x() == inertia_body.y()) return 2;
  return -1;
}

// Below this |x|, sin x and cos x by their Taylor series to x^9 and x^10, whose next terms are
// below 1e-20 relative, so within an ulp or so of the libm values, without its call (a step's
// turn: |w| dt ~ 1e-4). In terms of x^2: sin x / x and cos x (the reciprocals are constants: no
// division).
inline constexpr double kSeriesMax = 0.03125;
inline double sinc_series(double x2) {
  return 1.0 - x2 * (1.0 / 6.0) * (1.0 - x2 * (1.0 / 20.0) * (1.0 - x2 * (1.0 / 42.0) * (1.0 - x2 * (1.0 / 72.0))));
}
inline double cos_series(double x2) {
  return 1.0 - x2 * 0.5 *
                   (1.0 - x2 * (1.0 / 12.0) *
                              (1.0 - x2 * (1.0 / 30.0) * (1.0 - x2 * (1.0 / 56.0) * (1.0 - x2 * (1.0 / 90.0)))));
}

// sin x and cos x: the series for |x| < kSeriesMax, libm beyond.
inline void sin_cos(double x, double& s, double& c) {
  if (!(std::abs(x) < kSeriesMax)) {
    s = std::sin(x), c = std::cos(x);
    return;
  }
  const double x2 = x * x;
  s = x * sinc_series(x2);
  c = cos_series(x2);
}

// Exact free rotation for dt of a symmetric top with symmetry axis k: with e = q e_k (world) and
// I_perp the other moment, w = L / I_perp + (L.e) (1/I_k - 1/I_perp) e, and L.e stays constant,
// so q(dt) = turn(L, |L| dt / I_perp) q turn(e_k, (L.e) (1/I_k - 1/I_perp) dt).
inline void free_rotation_symmetric(int k, Quat& q, const Vec3& inertia_body, const Vec3& L, double dt) {
  const double i_perp = inertia_body[(k + 1) % 3];
  const double l = L.norm();
  const double spin = (q * Vec3::Unit(k)).dot(L) * (1.0 / inertia_body[k] - 1.0 / i_perp);
  double sb, cb;
  sin_cos(0.5 * spin * dt, sb, cb);
  Quat body(cb, 0.0, 0.0, 0.0);
  body.vec()[k] = sb;
  q = q * body;
  if (l > 0.0) {
    double sa, ca;
    sin_cos(0.5 * l * dt / i_perp, sa, ca);
    const Vec3 axis = sa / l * L;
    q = Quat(ca, axis.x(), axis.y(), axis.z()) * q;
  }
  q.normalize();  // round-off only
}

// Free rotation for dt: exact for a symmetric top, the splitting otherwise.
inline void free_rotation(Quat& q, const Vec3& inertia_body, const Vec3& L, double dt) {
  const int k = symmetry_axis(inertia_body);
  if (k >= 0) free_rotation_symmetric(k, q, inertia_body, L, dt);
  else free_rotation_splitting(q, inertia_body, L, dt);
}

// A spheroid's inertia (a symmetric top about body x: I_a about its axis u = q e_x, I_b across)
// in the world frame, I_b 1 + (I_a - I_b) u u^T: products with it and its inverse need u alone,
// not two rotations each. The reciprocals are taken once per species, and the drift's rotation
// below is written out in scalars: through free_rotation, Eigen's quaternion products and a
// division per use, the drift of a spheroid took about 66 ns (AR 2.5, perf): eight divisions,
// three square roots, and g++ storing the products' halves to the stack and reloading them whole
// (store-forwarding stalls). Integration stage at AR 2.5 on 1 thread: 0.120 -> 0.078 ms/step.
struct TopInertia {
  double i_a = 1.0, i_b = 1.0, inv_a = 1.0, inv_b = 1.0;
  TopInertia() = default;
  explicit TopInertia(const Vec3& inertia_body)
      : i_a(inertia_body.x()), i_b(inertia_body.y()), inv_a(1.0 / inertia_body.x()), inv_b(1.0 / inertia_body.y()) {}
  // I v and I^-1 v, for the axis u (the product also from the moments alone, for a loop that has
  // the species at hand)
  static Vec3 times(double i_a, double i_b, const Vec3& u, const Vec3& v) {
    return i_b * v + ((i_a - i_b) * u.dot(v)) * u;
  }
  Vec3 times(const Vec3& u, const Vec3& v) const { return times(i_a, i_b, u, v); }
  Vec3 inverse_times(const Vec3& u, const Vec3& v) const { return inv_b * v + ((inv_a - inv_b) * u.dot(v)) * u; }
};

namespace detail {
// a b, written out (Eigen's product left the halves in memory: above)
inline void quat_mul(double aw, double ax, double ay, double az, double bw, double bx, double by, double bz, double& w,
                     double& x, double& y, double& z) {
  w = aw * bw - ax * bx - ay * by - az * bz;
  x = aw * bx + ax * bw + ay * bz - az * by;
  y = aw * by - ax * bz + ay * bw + az * bx;
  z = aw * bz + ax * by - ay * bx + az * bw;
}
// The turn by the rotation vector r: cos(|r|/2) and sin(|r|/2) / |r|, the factor of r in the
// quaternion's vector part; by the series from |r|^2 alone for small turns (no root, no division,
// and no special case at r = 0).
inline void turn_factors(double r2, double& c, double& k) {
  const double x2 = 0.25 * r2;  // (|r|/2)^2
  if (x2 < kSeriesMax * kSeriesMax) {
    c = cos_series(x2);
    k = 0.5 * sinc_series(x2);
    return;
  }
  const double x = std::sqrt(x2);
  c = std::cos(x);
  k = std::sin(x) / (2.0 * x);
}
}  // namespace detail

// q turned by the rotation vector r (world frame), q <- turn(r) q, left unnormalised (for
// free_rotation_top after it, which normalises).
inline void turn_by(Quat& q, const Vec3& r) {
  double c, k;
  detail::turn_factors(r.squaredNorm(), c, k);
  double w, x, y, z;
  detail::quat_mul(c, k * r.x(), k * r.y(), k * r.z(), q.w(), q.x(), q.y(), q.z(), w, x, y, z);
  q = Quat(w, x, y, z);
}

// free_rotation_symmetric for a spheroid (k = 0) from its TopInertia: q <- turn(L dt / I_b) q
// turn(e_x, (L.u) (1/I_a - 1/I_b) dt), normalised. Equal to it to round-off
// (RigidBody.TopDriftMatchesTheGeneralForms).
inline void free_rotation_top(Quat& q, const TopInertia& top, const Vec3& L, double dt) {
  const double qw = q.w(), qx = q.x(), qy = q.y(), qz = q.z();
  const Vec3 u = spheroid_axis(q);
  double sb, cb;  // about the body axis
  sin_cos(0.5 * u.dot(L) * (top.inv_a - top.inv_b) * dt, sb, cb);
  const double bw = qw * cb - qx * sb, bx = qw * sb + qx * cb, by = qy * cb + qz * sb, bz = qz * cb - qy * sb;
  double ca, k;  // about L
  const double s = dt * top.inv_b;
  detail::turn_factors(s * s * L.squaredNorm(), ca, k);
  k *= s;
  double w, x, y, z;
  detail::quat_mul(ca, k * L.x(), k * L.y(), k * L.z(), bw, bx, by, bz, w, x, y, z);
  const double r = 1.0 / std::sqrt(w * w + x * x + y * y + z * z);  // round-off only
  q = Quat(w * r, x * r, y * r, z * r);
}

// One full step under a constant torque.
inline void rotation_step(Quat& q, Vec3& L, const Vec3& inertia_body, const Vec3& torque, double dt) {
  L += 0.5 * dt * torque;
  free_rotation(q, inertia_body, L, dt);
  L += 0.5 * dt * torque;
}

}  // namespace tumbler
