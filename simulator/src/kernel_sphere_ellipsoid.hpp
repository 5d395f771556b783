// Sphere-ellipsoid pair kernel (design.md §3, docs/contact-geometry.md).
//
// Definition (the same as sphere-sphere's, to which it reduces exactly when a = b = c): let q be
// the point of the ellipsoid's surface closest to the sphere centre s, d the signed distance from
// the surface to s (> 0 outside, < 0 inside) and n_out the ellipsoid's outward unit normal at q.
// Then delta = r - d, and the contact point is the midpoint of q and the sphere's deepest point,
// p = (q + s - r n_out) / 2. The normal points from A to B: n = -n_out for A = sphere,
// n = +n_out for A = ellipsoid.
//
// The closest point is Eberly's ("Distance from a point to an ellipse, an ellipsoid, or a
// hyperellipsoid", Geometric Tools, 2013): reflect the body-frame point into the first octant, sort
// the axes, and find the Lagrange multiplier as the root of a monotone function of one variable,
// with Eberly's case analysis for points on the coordinate planes (where the closest point may leave
// the plane). The root is found by a safeguarded Newton iteration that cannot fail; see the .cpp.
//
// The kernels are pure functions; they throw only for a shape that is not an ellipsoid (a
// programming error). For every ellipsoid with finite positive semi-axes, every finite pose with a
// unit quaternion and every finite sphere they return finite values.
#pragma once

#include "contact.hpp"
#include "model.hpp"
#include "shape.hpp"

#include <cstdint>
#include <limits>

namespace tumbler {

// Closest surface point of the ellipsoid x^2/e0^2 + y^2/e1^2 + z^2/e2^2 = 1 to a point y, all in
// the ellipsoid's body frame.
struct EllipsoidPoint {
  Vec3 q = Vec3::Zero();      // closest surface point
  Vec3 n_out = Vec3::UnitX(); // outward unit normal at q
  double d = 0.0;             // signed distance of y from the surface (> 0 outside)
  int iterations = 0;         // root-finder iterations (0: a closed-form case)
  int safeguard_steps = 0;    // of which bisection steps (the Newton step left the bracket)
  bool capped = false;        // stopped at the iteration cap (never seen; see the tests)
  // The Lagrange multiplier t of the root find (x_i = e_i^2 y_i / (t + e_i^2)); NaN where a
  // closed form gave the point.
  double t = std::numeric_limits<double>::quiet_NaN();
};
// `warm_t`: a guess of t (a previous solve's, for a point that has moved little; NaN: none). The
// root find starts there instead of at its lower bound if the guess lies within its bracket; the
// result is the same to the root find's tolerance.
EllipsoidPoint closest_point_on_ellipsoid(const Vec3& semi_axes, const Vec3& y,
                                          double warm_t = std::numeric_limits<double>::quiet_NaN()) noexcept;

// Running totals over many calls, for reporting (pass to the kernels; optional).
struct KernelStats {
  std::uint64_t calls = 0;
  std::uint64_t iterations = 0;
  std::uint64_t safeguard_steps = 0;
  std::uint64_t capped = 0;
  int max_iterations = 0;
  void add(const EllipsoidPoint& p) {
    ++calls;
    iterations += static_cast<std::uint64_t>(p.iterations);
    safeguard_steps += static_cast<std::uint64_t>(p.safeguard_steps);
    capped += p.capped ? 1u : 0u;
    if (p.iterations > max_iterations) max_iterations = p.iterations;
  }
  double mean_iterations() const {
    return calls ? static_cast<double>(iterations) / static_cast<double>(calls) : 0.0;
  }
};

// The closest points of many points on spheroids (b = c, symmetric about body x), found
// together: the drum's sphere-spheroid pass stages its pairs here and solves them at once. A
// spheroid's closest point lies in the plane of its axis u and the point, so with the axial and
// radial coordinates z = u . y and P = |y - z u| it is the closest point on the ellipse of
// semi-axes a (along u) and b to (|z|, P): closest_point_on_ellipsoid's root find with two terms,
// run in SIMD lanes over the batch with the same variables, bracket and stopping rule. A point
// in a plane of symmetry (the smallest axis' coordinate 0: where the closest point may leave the
// plane, Eberly's case analysis) goes to closest_point_on_ellipsoid itself. Results agree with
// closest_point_on_ellipsoid to rounding (the two equal axes make one term, not two).
struct SpheroidPoints {
  static constexpr int kCapacity = 128;
  int n = 0;
  // In, per point (add()): y, the point relative to the spheroid's centre, and the axis u, both
  // in the world frame; the semi-axes along and across u; a guess of the multiplier t (NaN: none).
  alignas(64) double y[3][kCapacity], u[3][kCapacity], a[kCapacity], b[kCapacity], warm_t[kCapacity];
  // Out (solve()): the closest surface point (relative to the centre) and the outward unit normal
  // there, world frame; the signed distance (> 0 outside); the multiplier; the root finder's
  // iterations, bisection steps and whether it stopped at its cap (EllipsoidPoint).
  alignas(64) double q[3][kCapacity], n_out[3][kCapacity], d[kCapacity], t[kCapacity];
  // (8-byte counts and flags, like the doubles: g++ vectorises the lanes only then)
  alignas(64) std::int64_t iterations[kCapacity], safeguard_steps[kCapacity], capped[kCapacity];

  // Appends a point; returns its slot. At most kCapacity before clear().
  int add(const Vec3& y_world, const Vec3& axis, double semi_a, double semi_b, double guess_t) {
    const int l = n++;
    for (int k = 0; k < 3; ++k) y[k][l] = y_world[k], u[k][l] = axis[k];
    a[l] = semi_a, b[l] = semi_b, warm_t[l] = guess_t;
    return l;
  }
  void solve();  // fills the outputs of slots [0, n)
  void clear() { n = 0; }

 private:
  // Working values of the lanes (the two-term root find, as in the .cpp).
  alignas(64) double z_[kCapacity], p_[3][kCapacity], big_[kCapacity], small_[kCapacity], c0_[kCapacity],
      c1_[kCapacity], d0_[kCapacity], lo_[kCapacity], hi_[kCapacity], u_[kCapacity], em2_[kCapacity], y0_[kCapacity],
      y1_[kCapacity];
  alignas(64) std::int64_t prolate_[kCapacity], regular_[kCapacity], active_[kCapacity];
};

// A = sphere (centre s, radius r), B = ellipsoid: n points from the sphere to the ellipsoid.
// `t` (optional): in, the warm start of closest_point_on_ellipsoid (NaN: none); out, its t.
ContactGeometry sphere_ellipsoid(const Vec3& sphere_centre, double r, const ShapeDesc& e,
                                 const Pose& pe, KernelStats* stats = nullptr, double* t = nullptr);

// A = ellipsoid, B = sphere: the same contact with n flipped.
ContactGeometry ellipsoid_sphere(const ShapeDesc& e, const Pose& pe, const Vec3& sphere_centre,
                                 double r, KernelStats* stats = nullptr, double* t = nullptr);

// Broad phase: a lower bound on the distance between the sphere and the ellipsoid, the larger of
// the bounding spheres' gap and the sphere's gap to the oriented bounding box; 0 or less: they
// may touch. Less a relative 1e-12 for round-off, so that it is never positive for a pair whose
// overlap is positive only through rounding.
double sphere_ellipsoid_gap_bound(const Vec3& sphere_centre, double r, const ShapeDesc& e, const Pose& pe);

// False only if the sphere, grown by `margin`, certainly misses the ellipsoid (the bound above).
// Never false for a pair with delta > -margin.
inline bool sphere_ellipsoid_may_touch(const Vec3& sphere_centre, double r, const ShapeDesc& e,
                                       const Pose& pe, double margin = 0.0) {
  return sphere_ellipsoid_gap_bound(sphere_centre, r, e, pe) <= margin;
}

}  // namespace tumbler
