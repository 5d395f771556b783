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

// Pouring in rounds. One call is one round: it places the particles still pending
// (State::pending_insert, initialised from the schedule on the first call) one at a time, each
// at random positions until one fits, and ends the round when all are placed or
// kRoundFailures trials in a row have failed (the free space is used up: random sequential
// addition of flat or long spheroids jams at lower packing than the drum's fill). The caller
// lets the placed particles fall for kRoundInterval and calls again. A round that places
// nothing throws InsertionError (nothing will make room: the domain is too full). Returns the
// number of particles still pending. Existing particles keep their ids and contact history;
// fixed particles' ids move up by the number placed.
inline constexpr long kRoundFailures = 20000;
inline constexpr double kRoundInterval = 2.0;  // time units between rounds (a grain falls 2 d)
int insert_particles(const Model& model, State& state);

}  // namespace tumbler
