#include "integrator.hpp"

#include "chunk_queue.hpp"
#include "rigid_body.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace tumbler {

namespace {
// The dashpots' guess of bulk particle p's v_{n+1}: v_n + dt a_n (state.v holds
// v_{n+1/2} = v_n + dt/2 a_n).
inline void predict_one(const State& state, Predicted& pred, int p, double h) {
  pred.v[p] = state.v[p] + h * state.a[p];
  pred.w[p] = state.w[p] + h * state.alpha[p];
}

// Per species its TopInertia (spheres: unused).
std::vector<TopInertia> top_inertias(const Model& model) {
  std::vector<TopInertia> tops;
  for (const Species& s : model.species) tops.push_back(s.is_sphere() ? TopInertia() : TopInertia(s.inertia_body));
  return tops;
}

// The drift of bulk particles [p0, p1), and their predictions (predict_one) and, if `motion` is
// given, their motion bounds. tops: per species (top_inertias).
void drift(const Model& model, const TopInertia* tops, State& state, Predicted& pred, int p0, int p1,
           Displacements& mine, double* motion) {
  const double dt = model.dt, h = 0.5 * model.dt;
  const Domain& d = model.domain;
  const bool listed = state.list_valid;
  for (int p = p0; p < p1; ++p) {
    state.v[p] += h * state.a[p];
    state.w[p] += h * state.alpha[p];
    const Species& s = model.species[state.species[p]];
    if (!s.is_sphere()) {
      // The half kick above is L += dt/2 T in terms of w (alpha = I_world^-1 T at this q). Then
      // the free rotation for dt (rigid_body.hpp: exact for a spheroid, a symmetric top;
      // gyroscopic term included), and w from the new orientation: the second half kick is in
      // kick().
      // (free_rotation_top: free_rotation for a spheroid, in scalars)
      const TopInertia& top = tops[state.species[p]];
      Quat& q = state.q[p];
      const Vec3 L = top.times(spheroid_axis(q), state.w[p]);
      const Vec3& turn = state.turn[p];  // the last step's missed turn (kick()), L kept
      if (turn.squaredNorm() > 0.0) turn_by(q, turn);
      free_rotation_top(q, top, L, dt);
      state.w[p] = top.inverse_times(spheroid_axis(q), L);
    }
    Vec3& x = state.x[p];
    x += dt * state.v[p] + state.shift[p];
    for (int k = 0; k < 3; ++k) {
      if (!d.periodic[k]) continue;
      const double L = d.hi[k] - d.lo[k];
      if (x[k] < d.lo[k]) x[k] += L;
      else if (x[k] >= d.hi[k]) x[k] -= L;
    }
    if (listed) mine.add(displacement2(d, state, p));
    predict_one(state, pred, p, h);
    if (motion) motion[p] = surface_motion(model, state, p);
  }
}
}  // namespace

void move_wall(const Model& model, State& state) {
  const int n = state.n();
  const double om = state.wall_omega;
  const double cos_t = std::cos(state.wall_angle), sin_t = std::sin(state.wall_angle);
  const Vec3& c = model.wall.centre;
  const Vec3 w(0.0, om, 0.0);
#pragma omp for schedule(static) nowait
  for (int p = state.n_bulk; p < n; ++p) {
    state.x[p] = rotate_about_y(c, state.x_ref[p], cos_t, sin_t);
    const Vec3 r = state.x[p] - c;
    state.v[p] = w.cross(r);
    // Stored only when it changes (not while the wall turns steadily), so that the lines stay
    // clean in the other core's cache.
    if (state.w[p] != w) state.w[p] = w;
  }
}

void predict(const Model& model, const State& state, Predicted& pred) {
  const int nb = state.n_bulk;
  const double h = 0.5 * model.dt;
#pragma omp for schedule(static)
  for (int p = 0; p < nb; ++p) predict_one(state, pred, p, h);
}

Displacements drift_and_predict(const Model& model, State& state, double wall_angle, Predicted& pred,
                                std::vector<double>* motion) {
  state.wall_angle = wall_angle;
  pred.v.resize(state.n_bulk);
  pred.w.resize(state.n_bulk);
  // One parallel region: each thread moves its share of the wall, then drifts the bulk in chunks,
  // taking others' when its own are done (ChunkQueue: a static split waited at its end for the
  // slower core).
  const int nt = state.n_bulk >= kParallelMin ? omp_get_max_threads() : 1;
  ChunkQueue queue(static_cast<std::size_t>(state.n_bulk), kParticleChunk, nt);
  Displacements moved;
  const int n = state.n();
  if (motion) motion->resize(static_cast<std::size_t>(n));
  double* const bound = motion ? motion->data() : nullptr;
  const std::vector<TopInertia> tops = top_inertias(model);
#pragma omp parallel num_threads(nt) if (nt > 1)
  {
    move_wall(model, state);
    if (bound) {  // the same static split as move_wall's: each thread reads the v and w it wrote
#pragma omp for schedule(static) nowait
      for (int p = state.n_bulk; p < n; ++p) bound[p] = surface_motion(model, state, p);
    }
    Displacements mine;
    std::size_t chunk = 0;
    while (queue.next(omp_get_thread_num(), chunk))
      drift(model, tops.data(), state, pred, static_cast<int>(queue.begin(chunk)), static_cast<int>(queue.end(chunk)),
            mine, bound);
#pragma omp critical(tumbler_displacements)
    moved.merge(mine);
  }
  return moved;
}

namespace {
inline Vec3 accel(const Model& m, const Species& s, const Vec3& f) { return f / s.mass + m.gravity; }
inline Vec3 angular_accel(const Species& s, const Eigen::Quaterniond& q, const Vec3& torque) {
  return s.is_sphere() ? Vec3(torque / s.inertia) : inverse_inertia_times(q, s.inertia_body, torque);
}

}  // namespace

// A sphere's kick multiplies by its species' 1/m and 1/I: divided per particle, its four vector
// quotients and one scalar one took a third of the kick's time (AR 1, one thread: the integration
// stage 0.055 -> 0.046 ms/step).
KickFactors::KickFactors(const Model& model)
    : top(top_inertias(model)), h(0.5 * model.dt), c(0.5 * model.dt * model.dt) {
  for (const Species& s : model.species) {
    inv_mass.push_back(1.0 / s.mass);
    inv_inertia.push_back(s.is_sphere() ? 1.0 / s.inertia : 0.0);
  }
}

void kick(const Model& model, const KickFactors& k, State& state, const ParticleForces& pf, int p0, int p1) {
  const double h = k.h, c = k.c;
  for (int p = p0; p < p1; ++p) {
    const int sp = state.species[p];
    const double im = k.inv_mass[static_cast<std::size_t>(sp)];
    // The drift Verlet's x_{n+1} = x_n + dt v_n + dt^2/2 a_n missed where contacts closed or
    // opened within the step, for the next drift to add (the forces of this step were evaluated
    // without it, as their contacts are written; PairForces::f_drift): shift and turn.
    state.v[p] += h * (im * pf.f_close[p] + model.gravity);
    state.shift[p] = (c * im) * pf.f_drift[p];
    state.a[p] = im * pf.f_open[p] + model.gravity;
    if (model.species[sp].is_sphere()) {
      const double ii = k.inv_inertia[static_cast<std::size_t>(sp)];
      state.turn[p].setZero();
      state.w[p] += (h * ii) * pf.t_close[p];
      state.alpha[p] = ii * pf.t_open[p];
      continue;
    }
    const TopInertia& top = k.top[static_cast<std::size_t>(sp)];  // (a spheroid: symmetric about body x)
    const Vec3 u = spheroid_axis(state.q[p]);
    state.turn[p] = c * top.inverse_times(u, pf.t_drift[p]);
    state.w[p] += h * top.inverse_times(u, pf.t_close[p]);
    state.alpha[p] = top.inverse_times(u, pf.t_open[p]);
  }
}

void set_accelerations(const Model& model, State& state, const ParticleForces& pf) {
  for (int p = 0; p < state.n_bulk; ++p) {
    const Species& s = model.species[state.species[p]];
    state.a[p] = accel(model, s, pf.f_open[p]);
    state.alpha[p] = angular_accel(s, state.q[p], pf.t_open[p]);
  }
}

double kinetic_energy(const Model& model, const State& state) {
  double e = 0.0;
  for (int p = 0; p < state.n_bulk; ++p) {
    const Species& s = model.species[state.species[p]];
    e += 0.5 * s.mass * state.v[p].squaredNorm();
    e += s.is_sphere() ? 0.5 * s.inertia * state.w[p].squaredNorm()
                       : 0.5 * state.w[p].dot(angular_momentum(state.q[p], s.inertia_body, state.w[p]));
  }
  return e;
}

}  // namespace tumbler
