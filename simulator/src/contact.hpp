// Contact geometry and the contact law.
//
// Geometry: one definition for every pair type (docs/contact-model.md). For bodies A and B with
// centres x_A, x_B the kernel returns the overlap delta (> 0 in contact, < 0 a gap), the unit
// normal n pointing from A towards B, and the contact point p. For spheres p lies on the line of
// centres, at depth delta/2 inside each surface: p = x_A + (r_A - delta/2) n.
//
// Kernels are pure functions (two shapes and poses in, a geometry out), kept in a table indexed
// by the two shape types (pair_kernels.hpp); tests call them directly.
//
// Law: composed of slots (normal spring, normal dashpot, tangential spring with Coulomb limit,
// tangential dashpot), geometry and relative velocity in, force out; the only history is the
// tangential spring xi, passed by reference. The elastic normal force is returned apart from the
// rest because only the rest jumps when a contact opens or closes (see pair_pass_impl.hpp).
#pragma once

#include "model.hpp"

#include <cmath>

namespace tumbler {

struct ContactGeometry {
  double delta = -1.0;          // overlap (> 0: contact)
  Vec3 n = Vec3::UnitX();       // unit normal, A -> B
  Vec3 point = Vec3::Zero();    // contact point
};

struct Body {
  Vec3 x;          // centre (for B: the periodic image nearest to A)
  double radius;   // bounding radius (the radius, for spheres)
};

// Sphere-sphere: closed form, from the centre of A, the separation d = x_B - x_A and |d|.
inline ContactGeometry sphere_sphere(const Vec3& xa, double ra, double rb, const Vec3& d, double dist) {
  ContactGeometry g;
  g.delta = ra + rb - dist;
  g.n = dist > 0.0 ? Vec3(d / dist) : Vec3::UnitZ();
  g.point = xa + (ra - 0.5 * g.delta) * g.n;
  return g;
}
inline ContactGeometry sphere_sphere(const Body& a, const Body& b) {
  const Vec3 d = b.x - a.x;
  return sphere_sphere(a.x, a.radius, b.radius, d, d.norm());
}

// Relative motion of A with respect to B at the contact point.
struct RelativeVelocity {
  double vn;   // normal component, > 0 when approaching
  Vec3 vt;     // tangential part
};
inline RelativeVelocity relative_velocity(const Vec3& n, const Vec3& va, const Vec3& wa,
                                          const Vec3& ba, const Vec3& vb, const Vec3& wb,
                                          const Vec3& bb) {
  const Vec3 vrel = (va + wa.cross(ba)) - (vb + wb.cross(bb));
  const double vn = vrel.dot(n);
  return {vn, vrel - vn * n};
}

struct ContactForce {
  Vec3 elastic = Vec3::Zero();  // -kn delta n
  Vec3 rest = Vec3::Zero();     // normal dashpot + tangential (spring, dashpot, Coulomb limit)
  Vec3 total() const { return elastic + rest; }
};

// Rotate the tangential spring into the current tangent plane, keeping its length
// (the contact plane turns as the bodies roll or the pair revolves).
inline void project_spring(Vec3& xi, const Vec3& n) {
  const double len2 = xi.squaredNorm();
  if (len2 == 0.0) return;
  xi -= xi.dot(n) * n;
  const double l2 = xi.squaredNorm();
  if (l2 > 0.0) xi *= std::sqrt(len2 / l2);
}

// Force on A. `rv` is the relative velocity used by the dashpots. The spring xi must already be
// advanced and projected; on sliding it is reset to the Coulomb limit (xi = -(F_t + gamma_t v_t)/kt).
inline ContactForce contact_force(const ContactLaw& law, double delta, const Vec3& n,
                                  const RelativeVelocity& rv, Vec3& xi) {
  ContactForce f;
  f.elastic = -law.kn * delta * n;
  const double fn = law.kn * delta + law.gamma_n * rv.vn;  // normal force magnitude (signed)
  Vec3 ft = -law.kt * xi - law.gamma_t * rv.vt;
  const double limit = law.mu * std::abs(fn);
  const double ft2 = ft.squaredNorm();
  if (ft2 > limit * limit) {
    ft *= limit / std::sqrt(ft2);
    if (law.kt > 0.0) xi = -(ft + law.gamma_t * rv.vt) / law.kt;
  }
  f.rest = -law.gamma_n * rv.vn * n + ft;
  return f;
}

}  // namespace tumbler
