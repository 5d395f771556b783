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
