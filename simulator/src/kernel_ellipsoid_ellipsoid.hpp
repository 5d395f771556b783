// Ellipsoid-ellipsoid pair kernel (design.md §3, docs/contact-geometry.md).
//
// Midway point (Podlozhnyuk, Pirker & Kloss, Comput. Part. Mech. 4, 2017, 101-118): with the shape
// functions F_K(x) = (x - c_K)^T M_K (x - c_K) - 1, M_K = R_K D_K^-2 R_K^T, the midway point x and
// the multiplier lambda = mu^2 > 0 solve
//   grad F_A(x) + lambda grad F_B(x) = 0,   F_A(x) = F_B(x).
// There the level sets of F_A and F_B through x touch with opposite normals; F_A(x) = F_B(x) < 0
// exactly when the bodies overlap. From x we take
//   n = grad F_A(x) / |grad F_A(x)|                      (out of A, towards B),
//   delta = h_A(n) + h_B(-n) - (c_B - c_A) . n           (h_K: support function of body K about c_K),
//   p = (s_A(n) + s_B(-n)) / 2                            (s_K: support point of K in that direction),
// i.e. delta is the overlap of the two bodies' projections on n (the distance between their
// tangent planes with normal n, > 0 in contact: the plane through x with normal n separates the
// level sets, so delta < 0 when F(x) > 0 and delta > 0 when F(x) < 0) and p is midway between the
// two deepest points along n. For two spheres this is exactly sphere_sphere's delta, n and p.
//
// Solver: damped Newton on the 4x4 system in (x, lambda) (solved by the Schur complement of its
// symmetric positive definite 3x3 block) with a backtracking line search on the squared
// residual, from the warm-start point if given, else from the midway point of the
// volume-equivalent spheres. If Newton stalls, leaves lambda > 0 or hits its cap, the fallback is
// the bounded one-dimensional form: on the curve x(t) = argmin (1 - t) F_A + t F_B, t in [0, 1]
// (a 3x3 linear solve), G(t) = F_A - F_B rises monotonically from G(0) < 0 to G(1) > 0, so a
// bracketed root find cannot fail; a final Newton step polishes the result.
#pragma once

#include "contact.hpp"
#include "model.hpp"
#include "shape.hpp"

#include <cstdint>

namespace tumbler {

struct EllipsoidPairContact {
  ContactGeometry g;            // delta, n (A -> B), p
  Vec3 midway = Vec3::Zero();   // the midway point x (pass back as the next warm start)
  double lambda = 1.0;          // the multiplier mu^2
  double f = 0.0;               // F_A(x) = F_B(x) (< 0: overlap)
  int iterations = 0;           // Newton iterations (+ fallback root-finder iterations)
  bool used_fallback = false;
  bool ok = true;               // false: not converged (g is then the best available estimate)
};

// Running totals over many calls (optional).
struct EllipsoidPairStats {
  std::uint64_t calls = 0;
  std::uint64_t iterations = 0;
  std::uint64_t fallbacks = 0;
  std::uint64_t failures = 0;
  int max_iterations = 0;
  void add(const EllipsoidPairContact& c) {
    ++calls;
    iterations += static_cast<std::uint64_t>(c.iterations);
    fallbacks += c.used_fallback ? 1u : 0u;
    failures += c.ok ? 0u : 1u;
    if (c.iterations > max_iterations) max_iterations = c.iterations;
  }
  double mean_iterations() const {
    return calls ? static_cast<double>(iterations) / static_cast<double>(calls) : 0.0;
  }
};

// Throws std::invalid_argument only for a shape that is not an ellipsoid. Finite output for all
// finite poses with unit quaternions. `solver`: Newton's tolerance and iteration cap (model.hpp).
EllipsoidPairContact ellipsoid_ellipsoid(const ShapeDesc& ea, const Pose& pa, const ShapeDesc& eb,
                                         const Pose& pb, const Vec3* warm_start_point = nullptr,
                                         EllipsoidPairStats* stats = nullptr,
                                         const SolverSettings& solver = SolverSettings{});

// The midway points of many pairs of spheroids (b = c, symmetric about body x), found together:
// the drum's spheroid-spheroid pass stages its warm-started pairs here. Each lane runs
// ellipsoid_ellipsoid's Newton iteration from its warm start, with the shape matrices from the
// axes (b^-2 1 + (a^-2 - b^-2) u u^T), vectorised over the batch, as long as every full step is
// accepted (the merit decreases, lambda stays > 0); a lane that would need a shorter step, a
// least-squares multiplier <= 0 or the cap is marked `scalar`, and its caller runs
// ellipsoid_ellipsoid itself (from the same warm start: the same result as if it had never been
// staged). Converged lanes agree with ellipsoid_ellipsoid to rounding.
struct SpheroidPairs {
  static constexpr int kCapacity = 128;
  int n = 0;
  SolverSettings solver;
  // In (add()): c_B - c_A, the warm start (the previous midway point) relative to c_A, both axes
  // (world frame) and the semi-axes along and across them.
  alignas(64) double cb[3][kCapacity], x[3][kCapacity], ua[3][kCapacity], ub[3][kCapacity];
  alignas(64) double a_a[kCapacity], b_a[kCapacity], a_b[kCapacity], b_b[kCapacity];
  // Out (solve()), where scalar[l] == 0: overlap, normal (A -> B), contact point relative to c_A;
  // the midway point relative to c_A is x; Newton's iterations.
  alignas(64) double delta[kCapacity], normal[3][kCapacity], point[3][kCapacity];
  alignas(64) std::int64_t iterations[kCapacity], scalar[kCapacity];

  // Appends a pair; returns its slot. At most kCapacity before clear().
  int add(const Vec3& centre_b, const Vec3& warm, const Vec3& axis_a, double semi_a_a, double semi_b_a,
          const Vec3& axis_b, double semi_a_b, double semi_b_b) {
    const int l = n++;
    for (int k = 0; k < 3; ++k) cb[k][l] = centre_b[k], x[k][l] = warm[k], ua[k][l] = axis_a[k], ub[k][l] = axis_b[k];
    a_a[l] = semi_a_a, b_a[l] = semi_b_a, a_b[l] = semi_a_b, b_b[l] = semi_b_b;
    return l;
  }
  void solve();  // fills the outputs of slots [0, n)
  void clear() { n = 0; }

 private:
  // Working values: the shape matrices (symmetric: xx, yx, yy, zx, zy, zz) and their inverses,
  // the length scale, lambda and the evaluation at (x, lambda) (ellipsoid_ellipsoid's Eval).
  alignas(64) double ma_[6][kCapacity], mb_[6][kCapacity], ia_[6][kCapacity], ib_[6][kCapacity], len_[kCapacity],
      lam_[kCapacity], ga_[3][kCapacity], gb_[3][kCapacity], fa_[kCapacity], fb_[kCapacity], phi_[kCapacity];
  alignas(64) std::int64_t active_[kCapacity];
};

// Broad phase: a lower bound on the distance between the two bodies, from the bounding spheres
// and the separating-axis test of the oriented bounding boxes (15 axes): the largest gap between
// the two boxes' projections on any of the axes (each axis a unit vector, or, for the nine
// edge-edge axes, shorter: the gap along it then understates the one along its direction). 0 or
// less: the boxes overlap, the bodies may touch. Less a relative 1e-12 for round-off, so that
// it is never positive for a pair whose overlap is positive only through rounding.
double ellipsoids_gap_bound(const ShapeDesc& ea, const Pose& pa, const ShapeDesc& eb, const Pose& pb);

// False only if the two bodies are certainly more than `margin` apart (the bound above);
// in particular never false for a pair in contact (delta >= 0).
inline bool ellipsoids_may_touch(const ShapeDesc& ea, const Pose& pa, const ShapeDesc& eb,
                                 const Pose& pb, double margin = 0.0) {
  return ellipsoids_gap_bound(ea, pa, eb, pb) <= margin;
}

}  // namespace tumbler
