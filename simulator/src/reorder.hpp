// Renumbering the bulk particles along a space-filling curve, so that particles near each other
// in space are near each other in memory.
//
// Every loop over particles or pairs splits its range between the OpenMP threads in index order.
// In insertion order, neighbours in space belong to either thread at random: each thread then
// reads, for about half of its pairs, particle data the other thread wrote in the same step, and
// such cross-core reads made two threads no faster than one on the 2-core machines of
// docs/performance.md. Renumbered, the threads work on two regions of the drum that meet along one
// surface. (LAMMPS sorts its atoms for the same reason, `atom_modify sort`.)
//
// The particle ids that files and messages show never change: State::id maps the storage slot to
// the id (the trajectory writer, the contact records and the messages go through particle_id()).
#pragma once

#include "model.hpp"
#include "state.hpp"

namespace tumbler {

// Steps between renumberings (Simulation::step, at the start of a step whose number is a
// multiple); only with at least kParallelMin bulk particles and after the insertion stage.
inline constexpr std::int64_t kReorderInterval = 1000;

// Renumbers the bulk in Morton order of cells one largest bulk diameter wide (ties in the old
// order), permuting every per-particle array of State and composing State::id. The pairs keep
// their history: both ends renumbered, ordered i < j again (a swapped pair's spring and force
// change sign and its warm start, kept in i's body frame, is dropped), sorted; the list is marked
// invalid so the next force evaluation rebuilds it from there. Returns whether the order changed.
bool reorder_bulk(const Model& model, State& state);

// The id (trajectory file, messages) of the particle stored in slot p.
inline int particle_id(const State& state, int p) {
  return p < state.n_bulk && !state.id.empty() ? state.id[p] : p;
}

}  // namespace tumbler
