// Random numbers with results fixed bit for bit by the seed: built on std::mt19937_64, whose
// output sequence the standard specifies, and not on std::uniform_real_distribution, whose
// algorithm each standard library chooses.
#pragma once

#include "model.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <random>

namespace tumbler {

// Uniform in [0, 1), from the top 53 bits.
inline double uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Uniform on the unit sphere.
inline Vec3 random_direction(std::mt19937_64& rng) {
  const double z = 2.0 * uniform01(rng) - 1.0, phi = 2.0 * std::numbers::pi * uniform01(rng);
  const double s = std::sqrt(std::max(0.0, 1.0 - z * z));
  return {s * std::cos(phi), s * std::sin(phi), z};
}

// Uniform over rotations (Shoemake, "Uniform random rotations", Graphics Gems III, 1992).
inline Eigen::Quaterniond random_rotation(std::mt19937_64& rng) {
  const double u1 = uniform01(rng), u2 = 2 * std::numbers::pi * uniform01(rng),
               u3 = 2 * std::numbers::pi * uniform01(rng);
  return Eigen::Quaterniond(std::sqrt(u1) * std::cos(u3), std::sqrt(1 - u1) * std::sin(u2),
                            std::sqrt(1 - u1) * std::cos(u2), std::sqrt(u1) * std::sin(u3));
}

}  // namespace tumbler
