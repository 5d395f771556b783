// Principal moments of inertia of a solid spheroid of mass m, semi-axis a on the symmetry axis
// (body x) and b on the others: I_sym = (2/5) m b^2, I_perp = (1/5) m (a^2 + b^2) (design.md §3).
#pragma once

#include "model.hpp"

namespace tumbler::testing {

inline Vec3 spheroid_inertia(double m, double a, double b) {
  return {0.4 * m * b * b, 0.2 * m * (a * a + b * b), 0.2 * m * (a * a + b * b)};
}

}  // namespace tumbler::testing
