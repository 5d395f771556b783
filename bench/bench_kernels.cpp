// bench-kernels: time per call of the spheroid pair kernels (Google Benchmark), on random poses
// near touching (the centre distance is the bounding-sphere sum times 0.6-1.1).
#include "kernel_ellipsoid_ellipsoid.hpp"
#include "kernel_sphere_ellipsoid.hpp"
#include "random.hpp"

#include <benchmark/benchmark.h>

#include <vector>

using namespace tumbler;

namespace {

struct Poses {
  std::vector<Pose> a, b;
};

Poses near_touching(double reach, int n) {
  std::mt19937_64 rng(5);
  Poses p;
  for (int i = 0; i < n; ++i) {
    const Pose pa{Vec3::Zero(), random_rotation(rng)};
    p.a.push_back(pa);
    p.b.push_back({random_direction(rng) * reach * (0.6 + 0.5 * uniform01(rng)), random_rotation(rng)});
  }
  return p;
}

constexpr int kPoses = 4096;

void SphereEllipsoid(benchmark::State& st) {
  const ShapeDesc e = spheroid_from_aspect_ratio(st.range(0) / 10.0);
  const Poses p = near_touching(e.bounding_radius() + 0.5, kPoses);
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(sphere_ellipsoid(p.b[i].x, 0.5, e, p.a[i]));
    i = (i + 1) % kPoses;
  }
}

void EllipsoidEllipsoid(benchmark::State& st) {
  const ShapeDesc e = spheroid_from_aspect_ratio(st.range(0) / 10.0);
  const bool warm = st.range(1) != 0;  // warm start from the converged midway point
  const Poses p = near_touching(2 * e.bounding_radius(), kPoses);
  std::vector<Vec3> start;
  for (int k = 0; k < kPoses; ++k) start.push_back(ellipsoid_ellipsoid(e, p.a[k], e, p.b[k]).midway);
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(ellipsoid_ellipsoid(e, p.a[i], e, p.b[i], warm ? &start[i] : nullptr));
    i = (i + 1) % kPoses;
  }
}

}  // namespace

// Aspect ratio in tenths: 1 = AR 0.1, 20 = AR 2, 40 = AR 4.
BENCHMARK(SphereEllipsoid)->Arg(1)->Arg(20)->Arg(40);
BENCHMARK(EllipsoidEllipsoid)->Args({1, 0})->Args({1, 1})->Args({20, 0})->Args({20, 1})->Args({40, 0})->Args({40, 1});
BENCHMARK_MAIN();
