// Rotation of a rigid body with a body-frame principal inertia (spheroids, issue 3).
//
// State: orientation q (body -> world) and the world-frame angular momentum L. One step of length
// dt under a torque T that is held fixed over the step (it comes from the contact forces, as the
// forces do for the velocity Verlet of the centres):
//   L += dt/2 T;  free rotation for dt;  L += dt/2 T
// The free rotation is the symplectic splitting of Dullweber, Leimkuhler & McLachlan (J. Chem.
// Phys. 107, 5840, 1997): exact rotations about the body axes, R1(dt/2) R2(dt/2) R3(dt) R2(dt/2)
// R1(dt/2). Each sub-rotation keeps |L| exactly and is itself an exact solution of a piece of the
// Hamiltonian, so the whole is time reversible and symplectic: no energy drift, only a bounded
// O(dt^2) error, and the torque-free precession of a symmetric top is reproduced with an
// O(dt^2) phase error. Euler's equations with their gyroscopic term are what the splitting
// integrates; nothing of them is dropped.
#pragma once

#include "model.hpp"

#include <Eigen/Geometry>

namespace tumbler {

using Quat = Eigen::Quaterniond;

// Angular velocity (world frame) from L: w = R I^-1 R^T L.
inline Vec3 angular_velocity(const Quat& q, const Vec3& inertia_body, const Vec3& L) {
  const Vec3 pi = q.conjugate() * L;  // body-frame angular momentum
  return q * Vec3(pi.x() / inertia_body.x(), pi.y() / inertia_body.y(), pi.z() / inertia_body.z());
}

// World-frame angular momentum from w: L = R I R^T w.
inline Vec3 angular_momentum(const Quat& q, const Vec3& inertia_body, const Vec3& w) {
  return q * inertia_body.cwiseProduct(q.conjugate() * w);
}

// Angular acceleration (world frame) that a torque gives at this orientation: R I^-1 R^T T.
inline Vec3 inverse_inertia_times(const Quat& q, const Vec3& inertia_body, const Vec3& torque) {
  return q * (q.conjugate() * torque).cwiseQuotient(inertia_body);
}

// Rotational kinetic energy, (1/2) sum_k pi_k^2 / I_k.
inline double rotational_energy(const Quat& q, const Vec3& inertia_body, const Vec3& L) {
  const Vec3 pi = q.conjugate() * L;
  return 0.5 * (pi.x() * pi.x() / inertia_body.x() + pi.y() * pi.y() / inertia_body.y() +
                pi.z() * pi.z() / inertia_body.z());
}

namespace detail {
// Exact free rotation about body axis k for time h: the body turns by theta = pi_k h / I_k about
// its axis k, so in the body frame the angular momentum turns by -theta about that axis.
inline void rotate_about_body_axis(int k, double h, const Vec3& inertia_body, Quat& q, Vec3& pi) {
  const double theta = pi[k] * h / inertia_body[k];
  const Eigen::AngleAxisd turn(theta, Vec3::Unit(k));
  q = q * Quat(turn);
  pi = turn.inverse() * pi;
}
}  // namespace detail

// Free rotation for dt (L is constant in the world frame; q and the body-frame L change).
inline void free_rotation(Quat& q, const Vec3& inertia_body, const Vec3& L, double dt) {
  Vec3 pi = q.conjugate() * L;
  detail::rotate_about_body_axis(0, 0.5 * dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(1, 0.5 * dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(2, dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(1, 0.5 * dt, inertia_body, q, pi);
  detail::rotate_about_body_axis(0, 0.5 * dt, inertia_body, q, pi);
  q.normalize();  // round-off only: every factor is a unit quaternion
}

// One full step under a constant torque.
inline void rotation_step(Quat& q, Vec3& L, const Vec3& inertia_body, const Vec3& torque, double dt) {
  L += 0.5 * dt * torque;
  free_rotation(q, inertia_body, L, dt);
  L += 0.5 * dt * torque;
}

}  // namespace tumbler
