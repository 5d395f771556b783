// The pair-kernel table: one pure function per pair of shape types (Box2D's and MuJoCo's
// collision tables), all with the same definition of overlap, normal and contact point
// (docs/contact-geometry.md):
//
//   sphere   - sphere     closed form (contact.hpp)
//   sphere   - spheroid   exact closest point on the spheroid (kernel_sphere_ellipsoid.hpp)
//   spheroid - sphere     the same, bodies swapped (the normal flips, overlap and point do not)
//   spheroid - spheroid   midway-point Newton, warm-started, with a bracketed fallback
//                         (kernel_ellipsoid_ellipsoid.hpp)
//
// Every kernel takes the two species and poses (centre, orientation body -> world; B's centre is
// the periodic image nearest A) and a PairCall that carries the warm start in and the solver's
// report (iterations, fallback, failure) out. Broad phase per type: pair_gap_bound() is a lower bound
// on the distance between the bodies (bounding spheres, then the oriented boxes).
#pragma once

#include "contact.hpp"
#include "model.hpp"
#include "shape.hpp"

#include <array>
#include <cstdint>
#include <limits>

namespace tumbler {

// The pair types, for counters and timers: which kernel a species pair takes.
enum class PairType : std::uint8_t { SphereSphere = 0, SphereSpheroid = 1, SpheroidSpheroid = 2 };
inline constexpr int kPairTypeCount = 3;
inline constexpr std::array<const char*, kPairTypeCount> kPairTypeNames = {
    "sphere-sphere", "sphere-spheroid", "spheroid-spheroid"};
inline PairType pair_type(Shape a, Shape b) {
  return static_cast<PairType>(static_cast<int>(a == Shape::Spheroid) + static_cast<int>(b == Shape::Spheroid));
}

inline ShapeDesc shape_desc(const Species& s) {
  const Vec3 ax = s.axes();
  return ShapeDesc{ax.x(), ax.y(), ax.z(), 2.0, 2.0};
}

// In: an optional warm start (spheroid pairs: the previous midway point, world frame;
// sphere-spheroid pairs: the previous closest point's multiplier, NaN for none) and the solver
// settings.
// Out: the midway point or the multiplier found, the iterations taken, whether the fallback ran
// and whether the solve converged (false: the geometry is the best estimate, and the caller counts
// a failure).
struct PairCall {
  const Vec3* warm = nullptr;
  double multiplier = std::numeric_limits<double>::quiet_NaN();  // sphere-spheroid: in and out
  SolverSettings solver;  // spheroid pairs: Newton's tolerance and cap
  Vec3 midway = Vec3::Zero();
  int iterations = 0;
  bool fallback = false;
  bool ok = true;
};

using PairKernel = ContactGeometry (*)(const Species&, const Pose&, const Species&, const Pose&, PairCall&);

ContactGeometry kernel_sphere_sphere(const Species& a, const Pose& pa, const Species& b, const Pose& pb,
                                     PairCall& call);
ContactGeometry kernel_sphere_spheroid(const Species& a, const Pose& pa, const Species& b,
                                       const Pose& pb, PairCall& call);
ContactGeometry kernel_spheroid_sphere(const Species& a, const Pose& pa, const Species& b,
                                       const Pose& pb, PairCall& call);
ContactGeometry kernel_spheroid_spheroid(const Species& a, const Pose& pa, const Species& b,
                                         const Pose& pb, PairCall& call);

inline constexpr PairKernel kPairKernels[kShapeCount][kShapeCount] = {
    {&kernel_sphere_sphere, &kernel_sphere_spheroid},
    {&kernel_spheroid_sphere, &kernel_spheroid_spheroid}};
inline PairKernel pair_kernel(Shape a, Shape b) {
  return kPairKernels[static_cast<int>(a)][static_cast<int>(b)];
}

// Broad phase: a lower bound on the distance between the two bodies (bounding spheres, then the
// oriented boxes); 0 or less: they may touch.
double pair_gap_bound(const Species& a, const Pose& pa, const Species& b, const Pose& pb);

// The geometry of a pair, cold (no warm start, no report): for set-up checks (explicit particles,
// insertion) and tests.
inline ContactGeometry pair_geometry(const Species& a, const Pose& pa, const Species& b, const Pose& pb) {
  PairCall call;
  return pair_kernel(a.shape, b.shape)(a, pa, b, pb, call);
}

// Counters of the iterative kernels, per pair type, summed over calls (summary.json).
struct KernelCounters {
  static constexpr int kBins = 33;  // iterations 0 .. 31, and 32 or more in the last bin
  std::uint64_t calls = 0, iterations = 0, fallbacks = 0, failures = 0;
  int max_iterations = 0;
  std::array<std::uint64_t, kBins> histogram{};
  void add(const PairCall& c) {
    ++calls;
    iterations += static_cast<std::uint64_t>(c.iterations);
    fallbacks += c.fallback ? 1u : 0u;
    failures += c.ok ? 0u : 1u;
    if (c.iterations > max_iterations) max_iterations = c.iterations;
    ++histogram[c.iterations < kBins - 1 ? c.iterations : kBins - 1];
  }
  void merge(const KernelCounters& o) {
    calls += o.calls;
    iterations += o.iterations;
    fallbacks += o.fallbacks;
    failures += o.failures;
    if (o.max_iterations > max_iterations) max_iterations = o.max_iterations;
    for (int k = 0; k < kBins; ++k) histogram[k] += o.histogram[k];
  }
};

}  // namespace tumbler
