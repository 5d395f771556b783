// Contact forces for every listed pair, then their sums per particle.
//
// Time integration is velocity Verlet (integrator.hpp). Two refinements keep collisions accurate
// at the paper's strong damping (e = 0.1, where the dashpot force jumps by gamma_n |v_n| when a
// contact opens or closes):
//  * dashpots act at the end-of-step velocity v_{n+1}, not the half-step velocity (first order: a
//    4 % error in e at dt = t_c/50), and implicitly: the pairs are evaluated at the particles'
//    guesses v* = v_n + dt a_n (compute_pair_forces), then accumulate() takes one Newton step per
//    particle with its damping matrix (its own contacts' dashpots, doubled between two free
//    bodies: a majorant of the bed's), which is stable for any damping and any number of
//    contacts on a particle (docs/contact-model.md). On the step a contact closes or opens, its
//    normal dashpot sees the pair's own implicit prediction instead (pair_pass_impl.hpp) and stays
//    out of the damping matrix;
//  * on the step where a contact closes or opens, its force is integrated only over the part of
//    the step the contact existed (trapezoid over that fraction: the elastic part runs linearly
//    from 0, the dashpot jumps; the instant from the relative normal motion within the step). The
//    force used to close the step then differs from the one that opens the next, so each pair
//    yields two forces, `close` and `open`; they are equal except on those steps. Verlet's drift
//    x_{n+1} = x_n + dt v_n + dt^2/2 a_n misses what that force does to the positions within the
//    step; `f_drift` holds it, and the next drift adds it (State::shift, State::turn).
#pragma once

#include "contact.hpp"
#include "model.hpp"
#include "pair_kernels.hpp"
#include "state.hpp"

#include <array>
#include <functional>
#include <vector>

namespace tumbler {

// The bulk's velocities the dashpots see (v*, w*), [n_bulk]; fixed particles' are their v and w.
struct Predicted {
  std::vector<Vec3> v, w;
};

// Per-pair results of one force evaluation, [n_pairs]. Only `state` is written for every pair;
// the other slots hold values only where state says so (no per-step clearing of the arrays).
enum PairState : unsigned char {
  kApart = 0,     // no force
  kTouching = 1,  // in contact before and now: f_close = f_open (f_close slot not written)
  kClosed = 2,    // contact began during this step: f_open and f_close differ
  kOpened = 3,    // contact ended during this step: only f_close (f_open = 0)
};
// What the sums read of a pair in contact, in one record of one cache line: the sums reach a pair
// through either body, at random. A sphere's branch vector (centre -> contact point) lies along
// the normal, so it follows from the overlap and the sphere's radius (sphere_branch); the
// branches of a spheroid are kept apart (PairForces::branches). With all of it in the record (two
// lines), the sphere pass wrote and the sums read a second line per pair.
struct alignas(64) PairResult {
  Vec3 f_open;             // force on i
  Vec3 normal;             // contact normal (i -> j)
  double delta;            // overlap
  // Touching pairs: the pair's dashpots as accumulate() takes them into the damping matrices,
  // PairForces::dashpots[dashpots].
  std::int32_t dashpots;
};
// A sphere's branch vector in a pair (not apart): from the centre of i, (r - delta/2) n; of j,
// -(r - delta/2) n (docs/contact-model.md: the contact point lies delta/2 inside each surface).
inline Vec3 sphere_branch(const PairResult& r, bool is_j, double radius) {
  const double s = radius - 0.5 * r.delta;
  return (is_j ? -s : s) * r.normal;
}
struct PairBranches {
  Vec3 b_i, b_j;           // centre -> contact point
};
struct PairForces {
  std::vector<PairResult> result;
  // Pairs with a spheroid, not apart: the branch vectors (a spheroid's is not along the normal).
  std::vector<PairBranches> branches;
  // Per law and kind of partner, [dashpot_slot]: gamma_n and gamma_t, times 2 between two free
  // bodies, 1 against a fixed one.
  std::vector<std::array<double, 2>> dashpots;
  static int dashpot_slot(int n_species, int species_i, int species_j, bool j_fixed) {
    return 2 * (species_i * n_species + species_j) + (j_fixed ? 1 : 0);
  }
  std::vector<Vec3> f_close;               // force on i
  // On the steps a contact closes or opens: the drift Verlet missed, as the force on i that gives
  // it over dt^2/2: (the moment of the step's force about t_{n+1}, less Verlet's dt^2/2 F_n) /
  // (dt^2/2).
  std::vector<Vec3> f_drift;
  std::vector<unsigned char> state;        // PairState
  // Per particle, [n] (bound_motion): how far any point of its surface can move in the coming
  // step, dt (|v| + 1.01 |w| r) plus the missed drift of the last one (State::shift, turn), with
  // r the bounding radius; a sphere's rotation does not move its surface. Spheroid pairs keep a
  // lower bound on the distance between their surfaces (Pair::gap) and are evaluated again only
  // once the two bodies' motions may have used it up (conservative advancement, as in continuous
  // collision detection). 1.01: the change of w within a free rotation, which keeps |L| and the
  // energy.
  std::vector<double> motion;
  void resize(std::size_t n);
  // The branch vector of body i (is_j false) or j of pair k (not apart); `body` its species.
  Vec3 branch(std::size_t k, bool is_j, const Species& body) const {
    if (body.is_sphere()) return sphere_branch(result[k], is_j, body.radius);
    return is_j ? branches[k].b_j : branches[k].b_i;
  }
};

// Per-bulk-particle sums, [n_bulk]: force and torque to close this step and to open the next one,
// with the dashpots of touching pairs at v_{n+1} (accumulate()). (Forces on fixed particles are
// never needed.)
struct ParticleForces {
  std::vector<Vec3> f_open, f_close, t_open, t_close;
  // PairForces::f_drift summed, and its torque: the drift Verlet missed on the steps a contact
  // closes or opens (0 on the others), applied in kick().
  std::vector<Vec3> f_drift, t_drift;
};

// Which pairs touch each bulk particle, in pair order (CSR): entries of particle p are
// entry[start[p]] .. entry[start[p+1]-1], each 2 k for "p is i of pair k" or 2 k + 1 for "p is j".
// Rebuilt with the Verlet list; gathering through it sums each particle's forces in pair order,
// in parallel, with the same result for any thread count.
struct PairIncidence {
  std::vector<int> start, entry;
  std::size_t pairs = 0;        // size of the list it was built for
  std::int64_t list_build = -1; // which build of the list
  void build(const State& state);
};

// The listed pairs split by pair type (indices into State::pairs, ascending), so each type runs
// as its own pass with its own timer and no per-pair dispatch. Rebuilt with the Verlet list;
// unused when every species is a sphere (one pass over all pairs).
struct PairClasses {
  std::array<std::vector<int>, kPairTypeCount> of;
  std::size_t pairs = 0;
  std::int64_t list_build = -1;
  void build(const Model& model, const State& state);
};

struct ForceCounters {
  long contacts = 0;          // pairs in contact after this evaluation
  double max_overlap = 0.0;   // largest overlap / (smallest semi-axis of the two bodies)
  long max_overlap_pair = -1; // index into State::pairs of that overlap (-1: no contact)
  KernelCounters kernel;      // iterative kernels: calls, iterations, fallbacks, failures
  double elastic_energy = 0.0;  // sum over contacts of kn delta^2 / 2 + kt |xi|^2 / 2
  double wall_power = 0.0;      // sum over contacts with fixed bodies of F_i . (wall velocity at the point)
};

// Particle p's entry of PairForces::motion, from its drift velocities (state.v, w: v_{n+1/2}) and
// the drift missed at the last step (shift, turn).
inline double surface_motion(const Model& model, const State& state, int p) {
  const Species& s = model.species[state.species[p]];
  double m = model.dt * state.v[p].norm() + state.shift[p].norm();
  if (!s.is_sphere()) m += s.radius * (1.01 * model.dt * state.w[p].norm() + state.turn[p].norm());
  return m;
}
// Fills out.motion for the coming step; pairs with a spheroid need it (compute_pair_forces). A
// step's drift fills it as it goes (drift_and_predict); this is for a state not reached by one.
void bound_motion(const Model& model, const State& state, PairForces& out);
// Evaluate the pairs of one type (in parallel), or every pair when `indices` is null (all of
// them of that type); updates each pair's history (xi, f_prev, in_contact, warm start, gap).
ForceCounters compute_pair_forces(const Model& model, State& state, const Predicted& pred, PairType type,
                                  const std::vector<int>* indices, PairForces& out);
// Sum pair results per bulk particle (deterministic order, independent of thread count), and make
// the dashpots of touching pairs implicit in v_{n+1}: the forces were evaluated with the guesses
// `pred`; each particle's sums are corrected by one Newton step with its damping matrix.
// `then(p0, p1)`, if given, runs on each range of particles whose sums are done, on the thread that
// summed them, while they are in its cache (the kick: integrator.hpp). A particle's sums read
// only its own entries of `state`, so `then` may change those.
void accumulate(const Model& model, const State& state, const Predicted& pred, const PairIncidence& inc,
                const PairForces& pf, ParticleForces& out, const std::function<void(int, int)>& then = {});

}  // namespace tumbler
