// Renumbering the bulk particles in two halves cut by a plane, each along a space-filling curve,
// so that particles near each other in space are near each other in memory.
//
// Every loop over particles or pairs splits its range between the OpenMP threads in index order.
// In insertion order, neighbours in space belong to either thread at random: each thread then
// reads, for about half of its pairs, particle data the other thread wrote in the same step, and
// such cross-core reads made two threads no faster than one on the 2-core machines of
// docs/performance.md (a line the other core wrote takes about 65 ns to arrive). Renumbered, the
// threads work on two regions of the drum on either side of a plane: the halves of the numbering
// are cut where the fewest listed pairs cross (a plane through the median, its normal one of 13
// directions), and each half is in Morton order. (LAMMPS sorts its atoms for locality, `atom_modify
// sort`; the cut is the first level of a recursive bisection.)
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

// Renumbers the bulk, the two halves on either side of the plane above and each in Morton order of
// cells one largest bulk diameter wide (ties in the old order), permuting every per-particle array
// of State and composing State::id. The pairs keep their history: both ends renumbered, ordered
// i < j again (a swapped pair's spring and force change sign and its warm start, kept in i's body
// frame, is dropped), sorted; the list is marked invalid so the next force evaluation rebuilds it
// from there. Returns whether the order changed.
bool reorder_bulk(const Model& model, State& state);

// The id (trajectory file, messages) of the particle stored in slot p.
inline int particle_id(const State& state, int p) {
  return p < state.n_bulk && !state.id.empty() ? state.id[p] : p;
}

}  // namespace tumbler
