// Non-spherical particle shapes and poses (design.md §3).
//
// A shape is a superquadric (|y/b|^n2 + |z/c|^n2)^(n1/n2) + |x/a|^n1 = 1 with semi-axes a (body x),
// b (body y), c (body z) and exponents n1, n2 (the form of Podlozhnyuk, Pirker & Kloss 2017, with
// body x as the distinguished axis so that spheroids are symmetric about it). Only n1 = n2 = 2,
// ellipsoids, is implemented; the exponents are kept in the struct so that other superquadrics
// can be added later without changing its layout, and every kernel that needs an ellipsoid calls
// require_ellipsoid(), which throws for anything else rather than computing a wrong contact.
//
// Spheroids have the symmetry axis along body x: a along it, b = c across it. For aspect ratio
// AR = a / b and the volume of a d = 1 sphere (a b^2 = 1/8): a = AR^(2/3)/2, b = AR^(-1/3)/2.
//
// A pose is a centre x and a unit quaternion q that rotates body-frame vectors into the world
// frame: v_world = q * v_body, v_body = q^-1 * (p_world - x).
#pragma once

#include "model.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace tumbler {

struct ShapeDesc {
  double a = 0.5, b = 0.5, c = 0.5;  // semi-axes along body x, y, z
  double n1 = 2.0, n2 = 2.0;         // superquadric exponents (2, 2: ellipsoid)

  bool is_ellipsoid() const { return n1 == 2.0 && n2 == 2.0; }

  // Radius of a sphere about the centre that contains the shape: the largest semi-axis for an
  // ellipsoid; for other exponents the half-diagonal of the bounding box (every superquadric lies
  // inside its box [-a, a] x [-b, b] x [-c, c]).
  double bounding_radius() const {
    if (is_ellipsoid()) return std::max({a, b, c});
    return std::sqrt(a * a + b * b + c * c);
  }
};

// Throws std::invalid_argument unless `s` is an ellipsoid with finite positive semi-axes.
inline void require_ellipsoid(const ShapeDesc& s) {
  if (!s.is_ellipsoid()) {
    throw std::invalid_argument("superquadric exponents n1 = " + std::to_string(s.n1) +
                                ", n2 = " + std::to_string(s.n2) +
                                " are not implemented (only ellipsoids, n1 = n2 = 2)");
  }
  const auto ok = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!ok(s.a) || !ok(s.b) || !ok(s.c)) {
    throw std::invalid_argument("ellipsoid semi-axes must be finite and positive");
  }
}

// Spheroid of the volume of a unit-diameter sphere, symmetry axis along body x.
inline ShapeDesc spheroid_from_aspect_ratio(double ar) {
  if (!std::isfinite(ar) || ar <= 0.0) {
    throw std::invalid_argument("spheroid aspect ratio must be finite and positive");
  }
  const double a = 0.5 * std::cbrt(ar * ar);
  const double b = 0.5 / std::cbrt(ar);
  return ShapeDesc{a, b, b, 2.0, 2.0};
}

struct Pose {
  Vec3 x = Vec3::Zero();                                  // centre, world frame
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();  // body -> world, unit
};

// A spheroid's symmetry axis in the world frame, q * (1, 0, 0).
inline Vec3 spheroid_axis(const Eigen::Quaterniond& q) {
  const double w = q.w(), x = q.x(), y = q.y(), z = q.z();
  return Vec3(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y));
}

}  // namespace tumbler
