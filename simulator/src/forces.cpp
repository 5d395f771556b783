#include "forces.hpp"

#include "neighbor.hpp"

#include <algorithm>
#include <cmath>

namespace tumbler {

void PairForces::resize(std::size_t n) {
  for (auto* a : {&f_open, &f_close, &b_i, &b_j}) a->resize(n);
  state.resize(n);
}

namespace {

// Fraction of the step [t_n, t_n+1] during which the pair overlapped, from the overlap now and
// its change over the step (straight-line drift with the half-step velocities).
double inside_fraction(double delta_now, double ddelta) {
  if (ddelta == 0.0) return 1.0;
  const double f = delta_now > 0.0 ? delta_now / ddelta : 1.0 - delta_now / ddelta;
  return std::clamp(f, 0.0, 1.0);
}

}  // namespace

ForceCounters compute_pair_forces(const Model& model, State& state, const Predicted& pred,
                                  PairForces& out) {
  const std::size_t np = state.pairs.size();
  out.resize(np);
  const double dt = model.dt;
  long contacts = 0;
  double max_overlap = 0.0;
#pragma omp parallel for schedule(static) reduction(+ : contacts) reduction(max : max_overlap) \
    if (np >= static_cast<std::size_t>(kParallelMin))
  for (std::size_t k = 0; k < np; ++k) {
    Pair& pr = state.pairs[k];
    const int i = pr.i, j = pr.j;
    const Species& si = model.species[state.species[i]];
    const Species& sj = model.species[state.species[j]];
    const Vec3 d = min_image(model.domain, state.x[i], state.x[j]);
    const double reach = si.radius + sj.radius;
    out.state[k] = kApart;
    if (!pr.in_contact && d.squaredNorm() >= reach * reach) continue;  // neither now nor before

    const Body a{state.x[i], si.radius};
    const Body b{state.x[i] + d, sj.radius};
    // Sphere pairs (every pair at AR = 1, and all wall pairs) take the inlined closed form.
    const ContactGeometry g = si.shape == Shape::Sphere && sj.shape == Shape::Sphere
                                  ? sphere_sphere(a, b)
                                  : pair_kernel(si.shape, sj.shape)(a, b);
    const Vec3 bi = g.point - a.x, bj = g.point - b.x;
    const ContactLaw& law = model.law(state.species[i], state.species[j]);
    // Change of overlap over the step, from the drift velocities (state.v holds v_{n+1/2}).
    const RelativeVelocity drift =
        relative_velocity(g.n, state.v[i], state.w[i], bi, state.v[j], state.w[j], bj);
    const double ddelta = drift.vn * dt;

    if (g.delta > 0.0) {
      // Advance the tangential spring with the half-step slip (midpoint rule), then project.
      // On the step a contact closes, only the slip after closing counts. The slip is tangent to
      // the new normal already, so one projection (of the old spring) suffices.
      project_spring(pr.xi, g.n);
      pr.xi += drift.vt * (pr.in_contact ? dt : dt * inside_fraction(g.delta, ddelta));
      const RelativeVelocity rv =
          relative_velocity(g.n, pred.v[i], pred.w[i], bi, pred.v[j], pred.w[j], bj);
      const ContactForce f = contact_force(law, g.delta, g.n, rv, pr.xi);
      Vec3 rest_close = f.rest;
      if (!pr.in_contact) rest_close *= 2.0 * inside_fraction(g.delta, ddelta);  // just closed
      out.f_open[k] = f.total();
      out.b_i[k] = bi;
      out.b_j[k] = bj;
      if (pr.in_contact) {
        out.state[k] = kTouching;
      } else {
        out.f_close[k] = f.elastic + rest_close;
        out.state[k] = kClosed;
      }
      pr.f_prev = f.rest;
      pr.in_contact = true;
      ++contacts;
      max_overlap = std::max(max_overlap, g.delta / std::min(si.radius, sj.radius));
    } else if (pr.in_contact) {
      // Just opened: the non-elastic force ran from f_prev to its value at delta = 0 over the
      // first part of the step; close the step with the matching impulse, open the next with 0.
      const RelativeVelocity rv =
          relative_velocity(g.n, pred.v[i], pred.w[i], bi, pred.v[j], pred.w[j], bj);
      Vec3 xi = pr.xi;
      project_spring(xi, g.n);
      const ContactForce f_end = contact_force(law, 0.0, g.n, rv, xi);
      const double frac = inside_fraction(g.delta, ddelta);
      const Vec3 fc = frac * (pr.f_prev + f_end.rest) - pr.f_prev;
      out.state[k] = kOpened;
      out.f_close[k] = fc;
      out.b_i[k] = bi;
      out.b_j[k] = bj;
      pr.xi.setZero();
      pr.f_prev.setZero();
      pr.in_contact = false;
    }
  }
  ForceCounters c;
  c.contacts = contacts;
  c.max_overlap = max_overlap;
  return c;
}

void PairIncidence::build(const State& state) {
  const int nb = state.n_bulk;
  start.assign(nb + 1, 0);
  for (const Pair& p : state.pairs) {
    ++start[p.i + 1];
    if (p.j < nb) ++start[p.j + 1];
  }
  for (int q = 0; q < nb; ++q) start[q + 1] += start[q];
  entry.resize(start[nb]);
  std::vector<int> fill(start.begin(), start.end() - 1);
  for (std::size_t k = 0; k < state.pairs.size(); ++k) {  // ascending k: each row in pair order
    const Pair& p = state.pairs[k];
    entry[fill[p.i]++] = static_cast<int>(2 * k);
    if (p.j < nb) entry[fill[p.j]++] = static_cast<int>(2 * k + 1);
  }
  pairs = state.pairs.size();
}

void accumulate(const State& state, const PairIncidence& inc, const PairForces& pf, ParticleForces& out) {
  const int nb = state.n_bulk;
  out.f_open.resize(nb);
  out.f_close.resize(nb);
  out.t_open.resize(nb);
  out.t_close.resize(nb);
#pragma omp parallel for schedule(static) if (nb >= kParallelMin)
  for (int p = 0; p < nb; ++p) {
    Vec3 fo = Vec3::Zero(), fc = Vec3::Zero(), to = Vec3::Zero(), tc = Vec3::Zero();
    for (int e = inc.start[p]; e < inc.start[p + 1]; ++e) {
      const int k = inc.entry[e] >> 1;
      const unsigned char s = pf.state[k];
      if (s == kApart) continue;
      const bool is_j = inc.entry[e] & 1;
      const Vec3& b = is_j ? pf.b_j[k] : pf.b_i[k];
      const double sign = is_j ? -1.0 : 1.0;  // the force on j is the reaction
      const Vec3 f_close = sign * (s == kTouching ? pf.f_open[k] : pf.f_close[k]);
      fc += f_close;
      tc += b.cross(f_close);
      if (s == kOpened) continue;
      const Vec3 f_open = sign * pf.f_open[k];
      fo += f_open;
      to += b.cross(f_open);
    }
    out.f_open[p] = fo;
    out.f_close[p] = fc;
    out.t_open[p] = to;
    out.t_close[p] = tc;
  }
}

}  // namespace tumbler
