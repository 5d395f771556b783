// Random non-overlapping insertion (the Insert stage). Particles of species s, count
// model.schedule.insert_count[s], are placed uniformly at random, each trial rejected if it
// overlaps anything already present (bulk or fixed, nearest periodic image). In a drum they go
// inside the cylinder, clear of the wall; in a box, inside the box (clear of open faces).
// Spheroids get a uniformly random orientation (Shoemake) and are tested with the exact pair
// kernels once their bounding spheres meet.
// Inserted particles follow the explicit bulk ones and come before the fixed ones. The random
// generator is std::mt19937_64 seeded from the scene seed; its state is kept in State::rng_state.
#pragma once

#include "model.hpp"
#include "state.hpp"

#include <stdexcept>

namespace tumbler {

class InsertionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

void insert_particles(const Model& model, State& state);

}  // namespace tumbler
