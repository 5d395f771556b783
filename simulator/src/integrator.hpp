// Velocity Verlet for the bulk and the kinematic motion of the wall.
//
//   drift:      v_{n+1/2} = v_n + dt/2 a_n;  x_{n+1} = x_n + dt v_{n+1/2}   (bulk; w likewise)
//   move_wall:  fixed particles at the wall angle of t_{n+1}, with their rigid-body v and w
//   predict:    the guess of v_{n+1} the dashpots are evaluated at, v* = v_n + dt a_n (forces.hpp)
//   kick:       v_{n+1} = v_{n+1/2} + dt/2 a_close;  then a_n <- a_open (the
//               forces hold the dashpots implicit in v_{n+1}: accumulate() in forces.hpp)
// Spheroids: the kicks act on the world angular momentum L = I_world w (alpha = I_world^-1 T), and
// the drift includes the exact free rotation of q and L (rigid_body.hpp). Spheres carry no
// orientation (identity). Fixed particles are never integrated.
#pragma once

#include "forces.hpp"
#include "model.hpp"
#include "neighbor.hpp"
#include "rigid_body.hpp"
#include "state.hpp"

#include <vector>

namespace tumbler {

// move_wall and predict are worksharing loops: inside a parallel region the team shares each (no
// barrier after move_wall), outside one they run serially. predict writes the bulk's guesses
// only, into pred sized [n_bulk] (fixed particles' are their state.v and w).
void move_wall(const Model& model, State& state);
void predict(const Model& model, const State& state, Predicted& pred);
// The drift, move_wall and predict in one parallel region, the wall at `wall_angle` (the angle
// of t_{n+1}), the bulk in chunks with stealing (chunk_queue.hpp); returns the bulk's
// displacements since the list was built (list_needs_rebuild; the two largest are exact values,
// so the threads' merge order does not matter). If `motion` is given, it is sized [n] and filled
// with every particle's motion bound for the step (PairForces::motion), as bound_motion() would.
Displacements drift_and_predict(const Model& model, State& state, double wall_angle, Predicted& pred,
                                std::vector<double>* motion = nullptr);
// The kick of bulk particles [p0, p1) from their sums (serial; accumulate() runs it on each chunk
// of particles it has summed). KickFactors: per species 1/m, (spheres) 1/I and (spheroids) the
// TopInertia, dt/2, dt^2/2.
struct KickFactors {
  explicit KickFactors(const Model& model);
  std::vector<double> inv_mass, inv_inertia;
  std::vector<TopInertia> top;
  double h, c;
};
void kick(const Model& model, const KickFactors& k, State& state, const ParticleForces& pf, int p0, int p1);
// Set a and alpha from a force evaluation at the current state;
// used once before the first step.
void set_accelerations(const Model& model, State& state, const ParticleForces& pf);

// Wall position of a fixed particle for a given rotation angle about the y axis through `centre`
// (right-handed about +y: x' = c + R_y(theta) (x_ref - c)).
inline Vec3 rotate_about_y(const Vec3& centre, const Vec3& x_ref, double cos_t, double sin_t) {
  const Vec3 r = x_ref - centre;
  return centre + Vec3(cos_t * r.x() + sin_t * r.z(), r.y(), -sin_t * r.x() + cos_t * r.z());
}

// Kinetic energy (translational + rotational) of the bulk.
double kinetic_energy(const Model& model, const State& state);

}  // namespace tumbler
