#include "pair_kernels.hpp"

#include "kernel_ellipsoid_ellipsoid.hpp"
#include "kernel_sphere_ellipsoid.hpp"

namespace tumbler {

ContactGeometry kernel_sphere_sphere(const Species& a, const Pose& pa, const Species& b, const Pose& pb,
                                     PairCall&) {
  return sphere_sphere(Body{pa.x, a.radius}, Body{pb.x, b.radius});
}

namespace {
void report(const KernelStats& s, PairCall& call) {
  call.iterations = static_cast<int>(s.iterations);
  call.fallback = s.safeguard_steps > 0;
  call.ok = s.capped == 0;
}
}  // namespace

ContactGeometry kernel_sphere_spheroid(const Species& a, const Pose& pa, const Species& b,
                                       const Pose& pb, PairCall& call) {
  KernelStats s;
  const ContactGeometry g = sphere_ellipsoid(pa.x, a.radius, shape_desc(b), pb, &s, &call.multiplier);
  report(s, call);
  return g;
}

ContactGeometry kernel_spheroid_sphere(const Species& a, const Pose& pa, const Species& b,
                                       const Pose& pb, PairCall& call) {
  KernelStats s;
  const ContactGeometry g = ellipsoid_sphere(shape_desc(a), pa, pb.x, b.radius, &s, &call.multiplier);
  report(s, call);
  return g;
}

ContactGeometry kernel_spheroid_spheroid(const Species& a, const Pose& pa, const Species& b,
                                         const Pose& pb, PairCall& call) {
  const EllipsoidPairContact c = ellipsoid_ellipsoid(shape_desc(a), pa, shape_desc(b), pb, call.warm, nullptr, call.solver);
  call.midway = c.midway;
  call.iterations = c.iterations;
  call.fallback = c.used_fallback;
  call.ok = c.ok;
  return c.g;
}

double pair_gap_bound(const Species& a, const Pose& pa, const Species& b, const Pose& pb) {
  switch (pair_type(a.shape, b.shape)) {
    case PairType::SphereSphere: return (pb.x - pa.x).norm() - (a.radius + b.radius);
    case PairType::SphereSpheroid:
      return a.is_sphere() ? sphere_ellipsoid_gap_bound(pa.x, a.radius, shape_desc(b), pb)
                           : sphere_ellipsoid_gap_bound(pb.x, b.radius, shape_desc(a), pa);
    case PairType::SpheroidSpheroid: return ellipsoids_gap_bound(shape_desc(a), pa, shape_desc(b), pb);
  }
  return 0.0;
}

}  // namespace tumbler
