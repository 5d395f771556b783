// The pair pass (compute_pair_forces, forces.hpp): every listed pair of one type, in parallel,
// its geometry, its contact law and the corrections for contacts that close or open within the
// step. Included only by pair_pass_spheres.cpp and pair_pass_spheroids.cpp, hence the unnamed
// namespace: each pass is compiled in a unit of its own (pair_pass.hpp says why).
#pragma once

#include "chunk_queue.hpp"
#include "forces.hpp"
#include "kernel_ellipsoid_ellipsoid.hpp"
#include "kernel_sphere_ellipsoid.hpp"
#include "neighbor.hpp"
#include "rigid_body.hpp"

#include <immintrin.h>
#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <type_traits>
#include <vector>

namespace tumbler {
namespace {

// Chunks of the work-sharing queues (chunk_queue.hpp): a few microseconds of work each, so that
// taking one costs little and the last ones even out the threads.
constexpr std::size_t kPairChunk = 128;

// A pair with a spheroid whose gap bound is used up (stage_and_solve): whether its kernel must run
// this step; false if it was apart at the previous step and the broad phase finds it apart still
// (its gap bound renewed). Sets d = x_j - x_i (nearest image).
inline bool needs_kernel(const Model& model, const State& state, Pair& pr, const Species& si, const Species& sj,
                         Vec3& d) {
  const int i = pr.i, j = pr.j;
  d = min_image(model.domain, state.x[i], state.x[j]);
  if (pr.in_contact) return true;
  // The broad phase's bound (the bounding spheres' gap, else the boxes'), kept like the kernel's
  // (keep_gap): a pair found apart is tested again only once the bodies may have closed the gap.
  const double bound = pair_gap_bound(si, Pose{state.x[i], state.q[i]}, sj, Pose{state.x[i] + d, state.q[j]});
  if (bound > 0.0) {
    pr.gap = bound;
    return false;
  }
  return true;
}

// After a spheroid pair's kernel: -delta is the gap between the projections of the bodies on n, a
// lower bound on their distance; keep it, less a relative 1e-9 for round-off, until the bodies
// may have closed it.
inline void keep_gap(Pair& pr, const ContactGeometry& g) { pr.gap = g.delta < 0.0 ? -g.delta * (1.0 - 1e-9) : 0.0; }

// The geometry of a sphere pair, or false if its bounding spheres are apart (only asked for pairs
// not in contact at the previous step). `d` is x_j - x_i (nearest image), d2 = |d|^2, dist = |d|.
inline bool sphere_pair_geometry(const State& state, Pair& pr, const Species& si, const Species& sj, const Vec3& d,
                                 double d2, double dist, ContactGeometry& g) {
  const double reach = si.radius + sj.radius;
  if (!pr.in_contact && d2 >= reach * reach) return false;
  g = sphere_sphere(state.x[pr.i], si.radius, sj.radius, d, dist);
  return true;
}

// Pairs with a spheroid: the pairs of a chunk whose kernel must run are staged in a batch
// (SpheroidPoints, SpheroidPairs) and solved at once, vectorised; slot[m] is pair m's place
// there, or kNoKernel (apart), or kGeneral (spheroid pairs: the kernel itself, for a pair without
// a warm start or one the batch left to it). Every spheroid is symmetric about its x axis
// (Simulation checks it).
constexpr int kNoKernel = -1, kGeneral = -2;

// Spheroid-spheroid pairs. The warm start is the last midway point in i's body frame, so it
// follows i as it moves and turns.
inline int stage_spheroid_pair(const Model& model, const State& state, Pair& pr, const Species& si,
                               const Species& sj, Vec3& d, SpheroidPairs& pairs) {
  if (!needs_kernel(model, state, pr, si, sj, d)) return kNoKernel;
  if (!pr.has_warm) return kGeneral;
  const Eigen::Quaterniond& qi = state.q[pr.i];
  return pairs.add(d, qi * pr.warm, spheroid_axis(qi), si.semi_axes.x(), si.semi_axes.y(), spheroid_axis(state.q[pr.j]),
                   sj.semi_axes.x(), sj.semi_axes.y());
}
inline ContactGeometry spheroid_pair_general(const State& state, const SolverSettings& solver, Pair& pr,
                                             const Species& si, const Species& sj, const Vec3& d, KernelCounters& kc) {
  const Pose a{state.x[pr.i], state.q[pr.i]}, b{state.x[pr.i] + d, state.q[pr.j]};
  PairCall call;
  call.solver = solver;
  const Vec3 warm = a.x + a.q * pr.warm;
  if (pr.has_warm) call.warm = &warm;
  const ContactGeometry g = kernel_spheroid_spheroid(si, a, sj, b, call);
  pr.warm = a.q.conjugate() * (call.midway - a.x);
  pr.has_warm = true;
  kc.add(call);
  keep_gap(pr, g);
  return g;
}
inline ContactGeometry spheroid_pair_geometry(const State& state, Pair& pr, const SpheroidPairs& pairs, int l,
                                              KernelCounters& kc) {
  const Vec3& xi = state.x[pr.i];
  ContactGeometry g;
  g.delta = pairs.delta[l];
  g.n = Vec3(pairs.normal[0][l], pairs.normal[1][l], pairs.normal[2][l]);
  g.point = xi + Vec3(pairs.point[0][l], pairs.point[1][l], pairs.point[2][l]);
  pr.warm = state.q[pr.i].conjugate() * Vec3(pairs.x[0][l], pairs.x[1][l], pairs.x[2][l]);
  PairCall call;
  call.iterations = static_cast<int>(pairs.iterations[l]);
  kc.add(call);
  keep_gap(pr, g);
  return g;
}

// Sphere-spheroid pairs. The warm start is the closest point's multiplier t (pose-independent),
// kept in Pair::warm.x().
inline int stage_sphere_spheroid(const Model& model, const State& state, Pair& pr, const Species& si,
                                 const Species& sj, Vec3& d, SpheroidPoints& points) {
  if (!needs_kernel(model, state, pr, si, sj, d)) return kNoKernel;
  const bool sphere_i = si.is_sphere();
  const Species& e = sphere_i ? sj : si;
  const Vec3 y = sphere_i ? Vec3(-d) : d;  // the sphere's centre from the spheroid's
  return points.add(y, spheroid_axis(state.q[sphere_i ? pr.j : pr.i]), e.semi_axes.x(), e.semi_axes.y(),
                    pr.has_warm ? pr.warm.x() : std::numeric_limits<double>::quiet_NaN());
}
// The contact of staged point l (as kernel_sphere_spheroid / kernel_spheroid_sphere).
inline ContactGeometry sphere_spheroid_geometry(const State& state, Pair& pr, const Species& si, const Species& sj,
                                                const Vec3& d, const SpheroidPoints& points, int l,
                                                KernelCounters& kc) {
  const bool sphere_i = si.is_sphere();
  const double r = sphere_i ? si.radius : sj.radius;
  const Vec3& xi = state.x[pr.i];
  const Vec3 sphere = sphere_i ? xi : Vec3(xi + d), centre = sphere_i ? Vec3(xi + d) : xi;
  const Vec3 q(points.q[0][l], points.q[1][l], points.q[2][l]);
  const Vec3 n_out(points.n_out[0][l], points.n_out[1][l], points.n_out[2][l]);
  ContactGeometry g;
  g.delta = r - points.d[l];
  g.n = sphere_i ? Vec3(-n_out) : n_out;
  g.point = 0.5 * (centre + q + sphere - r * n_out);
  PairCall call;
  call.iterations = static_cast<int>(points.iterations[l]);
  call.fallback = points.safeguard_steps[l] > 0;
  call.ok = points.capped[l] == 0;
  kc.add(call);
  pr.warm.x() = points.t[l];
  pr.has_warm = std::isfinite(points.t[l]);
  keep_gap(pr, g);
  return g;
}

// The batch of a pass (none for sphere pairs).
template <PairType T>
using Batch = std::conditional_t<T == PairType::SphereSpheroid, SpheroidPoints,
                                 std::conditional_t<T == PairType::SpheroidSpheroid, SpheroidPairs, char>>;

// Stages the pairs [m0, m1) of a chunk whose kernel must run (slot[m - m0]: where; sep[m - m0]:
// their separations x_j - x_i) and solves them; returns how many there are, their m - m0 in
// live[], ascending. Out of line: inlined, it made the pass too large for g++ to inline the
// contact law into it (--param large-function-growth).
template <class B>
[[gnu::noinline]] std::size_t stage_and_solve(const Model& model, State& state, const double* motion,
                                              const std::vector<int>* indices, std::size_t m0, std::size_t m1,
                                              Vec3* sep, B& batch, int* slot, int* live) {
  batch.clear();
  if constexpr (std::is_same_v<B, SpheroidPairs>) batch.solver = model.solver;
  // The gap bounds first: they need no separation and no species, and most apart pairs stop here.
  // Which do is as good as random, so the pairs left are compacted without a branch per pair.
  std::size_t n_left = 0;
  for (std::size_t m = m0; m < m1; ++m) {
    Pair& pr = state.pairs[indices ? static_cast<std::size_t>((*indices)[m]) : m];
    const bool bounded = !pr.in_contact && pr.gap > 0.0;
    const double gap = pr.gap - (motion[pr.i] + motion[pr.j]);  // conservative advancement (bound_motion)
    pr.gap = bounded ? gap : pr.gap;
    live[n_left] = static_cast<int>(m - m0);
    n_left += !(bounded && gap > 0.0);
  }
  std::size_t n_live = 0;
  for (std::size_t c = 0; c < n_left; ++c) {
    const std::size_t l = static_cast<std::size_t>(live[c]);
    Pair& pr = state.pairs[indices ? static_cast<std::size_t>((*indices)[m0 + l]) : m0 + l];
    const Species& si = model.species[state.species[pr.i]];
    const Species& sj = model.species[state.species[pr.j]];
    if constexpr (std::is_same_v<B, SpheroidPoints>)
      slot[l] = stage_sphere_spheroid(model, state, pr, si, sj, sep[l], batch);
    else
      slot[l] = stage_spheroid_pair(model, state, pr, si, sj, sep[l], batch);
    live[n_live] = static_cast<int>(l);  // (c >= n_live: not yet read)
    n_live += slot[l] != kNoKernel;
  }
  batch.solve();
  return n_live;
}

// The pair's relative normal motion at t_n along n: the approach acceleration of its contact
// points (> 0 closing; all forces at t_n, the pair's own included, as state.a and state.alpha hold
// them) and w, its inverse effective mass along n: the approach acceleration per unit normal force
// on i, from the translation and rotation of both bodies (fixed bodies: 0; a sphere's normal
// passes through its centre, so it adds only 1/m).
struct NormalMotion {
  double alpha, w;
};
template <PairType T>
NormalMotion normal_motion(const Model& model, const State& state, const Pair& pr, const ContactLaw& law,
                           const Vec3& n, const Vec3& bi, const Vec3& bj) {
  const int i = pr.i, j = pr.j;
  const bool j_free = j < state.n_bulk;
  const Vec3 a_j = j_free ? state.a[j] : Vec3::Zero();
  NormalMotion m{0.0, law.inv_mass_sum};
  if constexpr (T == PairType::SphereSphere) {  // no rotation along n
    m.alpha = (state.a[i] - a_j).dot(n);
  } else {
    const Vec3 alpha_j = j_free ? state.alpha[j] : Vec3::Zero();
    m.alpha = relative_velocity(n, state.a[i], state.alpha[i], bi, a_j, alpha_j, bj).vn;
    auto rotation = [&](int p, const Vec3& b) {
      const Species& s = model.species[state.species[p]];
      if (s.is_sphere()) return 0.0;
      const Vec3 c = b.cross(n);
      return c.dot(inverse_inertia_times(state.q[p], s.inertia_body, c));
    };
    m.w += rotation(i, bi) + (j_free ? rotation(j, bj) : 0.0);
  }
  return m;
}

// The first tau in [0, dt] where delta0 + u0 tau + c2 tau^2 crosses 0 (delta0 and the value at
// dt of opposite signs); the straight line through the two ends if the parabola has no root there,
// clamped to [0, dt]; 0 if the two ends are equal (a pair found overlapping at both: from the
// start).
inline double crossing_time(double delta0, double u0, double c2, double dt) {
  const double slope = u0 + c2 * dt;
  if (!(slope != 0.0)) return 0.0;
  const double linear = std::clamp(-delta0 / slope, 0.0, dt);
  const double disc = u0 * u0 - 4.0 * c2 * delta0;
  if (c2 == 0.0 || disc < 0.0) return linear;
  const double q = -0.5 * (u0 + std::copysign(std::sqrt(disc), u0));
  double best = dt + 1.0;
  for (const double r : {q / c2, q != 0.0 ? delta0 / q : dt + 1.0})
    if (r >= 0.0 && r <= dt) best = std::min(best, r);
  return best <= dt ? best : linear;
}

// y = sqrt(x) for n values, in packed square roots where the target has them: the same correctly
// rounded roots as std::sqrt. A loop of std::sqrt stays scalar, each root behind a branch to the
// library call that sets errno (which keeps g++ from vectorising it, even under omp simd), and
// perf put 9 % of the sphere pass on it. (-fno-math-errno vectorises it too, but then g++ stopped
// inlining contact_force: the pass got 9 % slower.)
inline void sqrt_all(const double* x, double* y, std::size_t n) {
  std::size_t l = 0;
#if defined(__AVX512F__)
  // (maskz: the plain form trips g++ 12's -Wmaybe-uninitialized inside its own header)
  for (; l + 8 <= n; l += 8) _mm512_storeu_pd(y + l, _mm512_maskz_sqrt_pd(0xff, _mm512_loadu_pd(x + l)));
#elif defined(__AVX__)
  for (; l + 4 <= n; l += 4) _mm256_storeu_pd(y + l, _mm256_sqrt_pd(_mm256_loadu_pd(x + l)));
#elif defined(__SSE2__)
  for (; l + 2 <= n; l += 2) _mm_storeu_pd(y + l, _mm_sqrt_pd(_mm_loadu_pd(x + l)));
#endif
  for (; l < n; ++l) y[l] = std::sqrt(x[l]);
}

// Where each thread's pairs start (ChunkQueue): at the chunk of the first pair whose i is among
// the particles the thread drifted and will sum (the drift's and the sums' even split of the bulk
// in kParticleChunk chunks; the pairs are in ascending i), so that it reads mostly what its own
// core wrote. Split evenly by count instead, the pairs of one type could start far from there
// (in a segregated bed the spheres' pairs crowd in part of the bulk), and between two cores far
// apart in the host's caches each read of what the other core wrote waits for it.
inline std::vector<std::size_t> pair_fronts(const State& state, const std::vector<int>* indices, std::size_t np,
                                            int nt) {
  std::vector<std::size_t> fronts(static_cast<std::size_t>(nt), 0);
  for (int t = 1; t < nt; ++t) {
    const auto first = static_cast<int>(
        ChunkQueue::even_front(static_cast<std::size_t>(state.n_bulk), kParticleChunk, nt, t) * kParticleChunk);
    std::size_t lo = 0, hi = np;  // the first m whose pair has i >= first
    while (lo < hi) {
      const std::size_t mid = (lo + hi) / 2;
      if (state.pairs[indices ? static_cast<std::size_t>((*indices)[mid]) : mid].i < first) lo = mid + 1;
      else hi = mid;
    }
    fronts[static_cast<std::size_t>(t)] = lo / kPairChunk;
  }
  return fronts;
}

template <PairType T>
ForceCounters pair_pass(const Model& model, State& state, const Predicted& pred,
                        const std::vector<int>* indices, PairForces& out) {
  const std::size_t np = indices ? indices->size() : state.pairs.size();
  const double dt = model.dt;
  const bool parallel = np >= static_cast<std::size_t>(kParallelMin);
  const int nt = parallel ? omp_get_max_threads() : 1;
  ChunkQueue queue(np, kPairChunk, pair_fronts(state, indices, np, nt));
  if (T != PairType::SphereSphere && out.motion.size() != static_cast<std::size_t>(state.n()))
    throw std::logic_error(
        "compute_pair_forces: spheroid pairs need this state's motion bounds first (drift_and_predict or bound_motion)");
  const double* motion = out.motion.data();
  // Per thread: the counts and the largest overlap, which do not depend on the order; per chunk:
  // the energy sums, added in chunk order below.
  struct Sums {
    long contacts = 0;
    double max_overlap = 0.0;
    long worst_pair = -1;  // the pair of the largest overlap (the lowest index among equals)
    KernelCounters kernel;
  };
  std::vector<Sums> sums(static_cast<std::size_t>(nt));
  std::vector<std::array<double, 2>> chunk_energy(queue.chunks());  // elastic energy, wall power
#pragma omp parallel num_threads(nt) if (parallel)
  {
    const int t = omp_get_thread_num();
    long contacts = 0;
    double max_overlap = 0.0;
    long my_pair = -1;
    KernelCounters kc;
    std::size_t chunk = 0;
    std::array<Vec3, kPairChunk> sep;  // the chunk's separations x_j - x_i
    std::array<double, kPairChunk> sep2, dist{};  // sphere pairs: their squares and lengths
    // pairs with a spheroid: the chunk's kernels, solved together
    std::unique_ptr<Batch<T>> batch;
    if constexpr (T != PairType::SphereSphere) batch.reset(new Batch<T>);  // (not make_unique: nothing to zero)
    std::array<int, kPairChunk> slot, live;  // live: the chunk's pairs with a spheroid not apart
    while (queue.next(t, chunk)) {
      double elastic_energy = 0.0, wall_power = 0.0;
      const std::size_t m0 = queue.begin(chunk), m1 = queue.end(chunk);
      if constexpr (T == PairType::SphereSphere) {
        // The separations first, in a loop of their own whose iterations overlap (the positions'
        // loads, the square roots): in the pair loop each pair's geometry waited on them in turn.
        for (std::size_t m = m0; m < m1; ++m) {
          const Pair& pr = state.pairs[indices ? static_cast<std::size_t>((*indices)[m]) : m];
          sep[m - m0] = min_image(model.domain, state.x[pr.i], state.x[pr.j]);
        }
        for (std::size_t l = 0; l < m1 - m0; ++l) sep2[l] = sep[l].squaredNorm();
        sqrt_all(sep2.data(), dist.data(), m1 - m0);
      }
      std::size_t count = m1 - m0;  // the pairs to evaluate: sphere pairs all, m = m0 + c
      if constexpr (T != PairType::SphereSphere) {  // those not apart, m = m0 + live[c]
        count = stage_and_solve(model, state, motion, indices, m0, m1, sep.data(), *batch, slot.data(), live.data());
        for (std::size_t m = m0; m < m1; ++m) out.state[indices ? static_cast<std::size_t>((*indices)[m]) : m] = kApart;
      }
      for (std::size_t c = 0; c < count; ++c) {
        const std::size_t m = T == PairType::SphereSphere ? m0 + c : m0 + static_cast<std::size_t>(live[c]);
        const std::size_t k = indices ? static_cast<std::size_t>((*indices)[m]) : m;
        Pair& pr = state.pairs[k];
        const int i = pr.i, j = pr.j;
        const Species& si = model.species[state.species[i]];
        const Species& sj = model.species[state.species[j]];
        const Vec3& d = sep[m - m0];
        out.state[k] = kApart;
        ContactGeometry g;
        if constexpr (T == PairType::SphereSpheroid) {
          g = sphere_spheroid_geometry(state, pr, si, sj, d, *batch, slot[m - m0], kc);
        } else if constexpr (T == PairType::SpheroidSpheroid) {
          const int l = slot[m - m0];
          g = l == kGeneral || batch->scalar[l] ? spheroid_pair_general(state, model.solver, pr, si, sj, d, kc)
                                                : spheroid_pair_geometry(state, pr, *batch, l, kc);
        } else if (!sphere_pair_geometry(state, pr, si, sj, d, sep2[m - m0], dist[m - m0], g)) {
          continue;  // neither now nor before
        }

        const Vec3 bi = g.point - state.x[i], bj = g.point - (state.x[i] + d);  // branches from the centres
        const ContactLaw& law = model.law(state.species[i], state.species[j]);
        // Change of overlap over the step, from the drift velocities (state.v holds v_{n+1/2}).
        const RelativeVelocity drift =
            relative_velocity(g.n, state.v[i], state.w[i], bi, state.v[j], state.w[j], bj);
        const double ddelta = drift.vn * dt;

        // The dashpots see the particles' guesses of v_{n+1} (predict()); accumulate() makes them
        // implicit in v_{n+1} from there, with each particle's damping matrix, for which a touching
        // pair gives its gammas, doubled between two free bodies (a majorant of the bed's).
        auto dashpot_velocity = [&] {
          const bool j_free = j < state.n_bulk;  // fixed: as moved
          return relative_velocity(g.n, pred.v[i], pred.w[i], bi, j_free ? pred.v[j] : state.v[j],
                                   j_free ? pred.w[j] : state.w[j], bj);
        };
        auto set_damping = [&] {
          out.result[k].dashpots =
              PairForces::dashpot_slot(model.n_species(), state.species[i], state.species[j], j >= state.n_bulk);
        };
        // The contact points' relative velocity at t_n + s dt, where the contact begins or ends
        // within the step: the drift velocity (the step's mean) moved by the accelerations at t_n.
        auto velocity_at = [&](double s) {
          const bool j_free = j < state.n_bulk;
          const RelativeVelocity acc =
              relative_velocity(g.n, state.a[i], state.alpha[i], bi, j_free ? state.a[j] : Vec3::Zero(),
                                j_free ? state.alpha[j] : Vec3::Zero(), bj);
          RelativeVelocity rv = drift;
          rv.vn += (s - 0.5) * dt * acc.vn;
          rv.vt += (s - 0.5) * dt * acc.vt;
          return rv;
        };

        if (g.delta > 0.0 && pr.in_contact) {
          // Advance the tangential spring with the half-step slip (midpoint rule), then project.
          // The slip is tangent to the new normal already, so one projection (of the old spring)
          // suffices.
          project_spring(pr.xi, g.n);
          pr.xi += drift.vt * dt;
          const ContactForce f = contact_force(law, g.delta, g.n, dashpot_velocity(), pr.xi);
          out.result[k].f_open = f.total();
          out.state[k] = kTouching;
          set_damping();
          pr.f_prev = f.total();
        } else if (g.delta > 0.0) {
          // Just closed, at t_n + tau: the relative normal motion before the touch is free flight
          // under the accelerations at t_n (the pair's own force is 0 then), as in the drift.
          const NormalMotion nm = normal_motion<T>(model, state, pr, law, g.n, bi, bj);
          const double u_n = drift.vn - 0.5 * dt * nm.alpha;
          const double tau = crossing_time(g.delta - ddelta, u_n, 0.5 * nm.alpha, dt);
          const double inside = 1.0 - tau / dt;
          pr.xi = drift.vt * (dt * inside);  // the slip after the touch
          // The force at the touch: springs 0, the dashpots at the velocity of that instant. Over
          // the rest of the step the pair's force runs from it to its value f at t_{n+1}, whose
          // normal dashpot sees the approach speed u_{n+1} that this gives (implicitly):
          //   u_{n+1} = u_touch + dt_in alpha_n + dt_in / 2 w (F_touch + F_el - gamma_n u_{n+1}),
          // dt_in = inside dt, the other forces on the two bodies held at t_n. F_el is taken at
          // the overlap corrected by the drift this force causes within the step (below), which
          // Verlet's drift missed. The dashpot is then held fixed in the kick (no damping matrix);
          // being implicit in u_{n+1} it is stable for any stiffness and lever arm (an explicit
          // predictor is not: for thin discs, whose rim contacts act through lever arms of the disc
          // radius, the Adams-Bashforth predictor went unstable at t_c/50). With the drift added,
          // taking this speed from the whole half kick instead (as before the drift was) leaves an
          // error in e linear in the phase of the touch (-5e-3 to +1.4e-3 at e = 0.1, t_c/50;
          // docs/contact-model.md).
          Vec3 xi_touch = Vec3::Zero();
          const RelativeVelocity v_touch = velocity_at(tau / dt);
          const Vec3 f_touch = contact_force(law, 0.0, g.n, v_touch, xi_touch).rest;
          const double touch_n = f_touch.dot(g.n), dt_in = inside * dt;
          auto force_at = [&](double delta) {
            RelativeVelocity rv = dashpot_velocity();
            rv.vn = (v_touch.vn + dt_in * nm.alpha + 0.5 * dt_in * nm.w * (touch_n - law.kn * delta)) /
                    (1.0 + 0.5 * dt_in * nm.w * law.gamma_n);
            return contact_force(law, delta, g.n, rv, pr.xi);
          };
          ContactForce f = force_at(g.delta);
          // The drift the contact's force causes by t_{n+1}: its moment about t_{n+1},
          // dt_in^2 (2 F_touch + F) / 6, over the masses.
          const double moment = dt_in * dt_in / 6.0;
          const double delta = g.delta + nm.w * moment * (2.0 * touch_n + f.total().dot(g.n));
          if (delta > 0.0) f = force_at(delta);
          out.result[k].f_open = f.total();
          out.f_close[k] = inside * (f.total() + f_touch);  // the trapezoid over dt_in, per dt/2
          out.f_drift[k] = moment * (2.0 * f_touch + f.total()) / (0.5 * dt * dt);
          out.state[k] = kClosed;
          pr.f_prev = f.total();
        } else if (pr.in_contact) {
          // Just opened, at t_n + tau: over [t_n, t_n + tau] the pair's force ran from f_prev to its
          // value at delta = 0 (the dashpots alone, at the velocity of the separation), and the
          // relative normal motion with it:
          //   delta(t) = delta_n + u_n t + alpha_n t^2 / 2 + w (F_sep - F_n) t^3 / (6 tau),
          // whose root and end speed are found by fixed-point iteration from constant force (three
          // passes; F_sep is a small fraction of F_n). Close the step with the trapezoid over that
          // part, open the next with 0.
          const NormalMotion nm = normal_motion<T>(model, state, pr, law, g.n, bi, bj);
          const double u_n = drift.vn - 0.5 * dt * nm.alpha, own_n = pr.f_prev.dot(g.n);
          double tau = 0.0, u_sep = u_n, sep_n = own_n;
          for (int it = 0; it < 3; ++it) {
            const double jerk = nm.w * (sep_n - own_n);  // times tau: the change of acceleration
            tau = crossing_time(g.delta - ddelta, u_n, 0.5 * nm.alpha + jerk / 6.0, dt);
            u_sep = u_n + tau * (nm.alpha + 0.5 * jerk);
            sep_n = -law.gamma_n * u_sep;
          }
          const double frac = tau / dt;
          Vec3 xi = pr.xi;
          project_spring(xi, g.n);
          RelativeVelocity v_sep = velocity_at(frac);
          v_sep.vn = u_sep;
          const Vec3 f_end = contact_force(law, 0.0, g.n, v_sep, xi).rest;
          const Vec3& f0 = pr.f_prev;
          out.state[k] = kOpened;
          out.f_close[k] = frac * (f0 + f_end) - f0;
          // Moment about t_{n+1} of that force, per dt^2/2, less Verlet's F_n: with a = frac,
          //   2 [F_n (a - a^2/2) + (F_sep - F_n)(a/2 - a^2/3)] - F_n.
          out.f_drift[k] =
              2.0 * (f0 * (frac - 0.5 * frac * frac) + (f_end - f0) * (0.5 * frac - frac * frac / 3.0)) - f0;
          pr.xi.setZero();
          pr.f_prev.setZero();
          pr.in_contact = false;
        }
        if (out.state[k] == kApart) continue;
        out.result[k].normal = g.n;
        out.result[k].delta = g.delta;
        if constexpr (T != PairType::SphereSphere) out.branches[k] = {bi, bj};
        if (out.state[k] == kOpened) continue;
        pr.in_contact = true;
        ++contacts;
        elastic_energy += 0.5 * (law.kn * g.delta * g.delta + law.kt * pr.xi.squaredNorm());
        if (j >= state.n_bulk) wall_power += pr.f_prev.dot(state.v[j] + state.w[j].cross(bj));
        const double rel = g.delta / std::min(si.min_semi_axis(), sj.min_semi_axis());
        if (rel > max_overlap || (rel == max_overlap && rel > 0.0 && static_cast<long>(k) < my_pair))
          max_overlap = rel, my_pair = static_cast<long>(k);
      }
      chunk_energy[chunk] = {elastic_energy, wall_power};
    }
    Sums& my = sums[static_cast<std::size_t>(t)];
    my.contacts = contacts;
    my.max_overlap = max_overlap;
    my.worst_pair = my_pair;
    my.kernel = kc;
  }
  ForceCounters c;
  for (const Sums& t : sums) {  // the largest overlap; on a tie the lower pair index
    c.contacts += t.contacts;
    c.kernel.merge(t.kernel);
    if (t.worst_pair >= 0 && (t.max_overlap > c.max_overlap ||
                              (t.max_overlap == c.max_overlap && t.worst_pair < c.max_overlap_pair)))
      c.max_overlap = t.max_overlap, c.max_overlap_pair = t.worst_pair;
  }
  for (const auto& e : chunk_energy) c.elastic_energy += e[0], c.wall_power += e[1];
  return c;
}

}  // namespace

}  // namespace tumbler
