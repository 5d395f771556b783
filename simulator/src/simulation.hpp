// The orchestrator: one time step as a short sequence of stages, each timed
// (as Box2D's b2World_Step: broad phase -> narrow phase -> solve).
//
//   step():  integrate (kick + drift, wall)  ->  neighbour list (rebuild if needed)
//            -> contacts (pair kernels + contact law)  ->  forces (sums per particle)
//            -> integrate (closing kick)
//   advance_stage(): insert -> settle -> run -> done, by the schedule in the Model.
#pragma once

#include "forces.hpp"
#include "model.hpp"
#include "neighbor.hpp"
#include "state.hpp"
#include "trajectory.hpp"

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace tumbler {

// The contact stage is timed per pair type (PairType order), as each type runs as its own pass.
// Forces: the per-particle sums with the closing half kick run inside them (accumulate());
// integration: the drift, the predictor and the wall's motion.
enum class Timer : int {
  Neighbor = 0,
  ContactsSphereSphere,
  ContactsSphereSpheroid,
  ContactsSpheroidSpheroid,
  Forces,
  Integration,
  Output,
  Count
};
inline constexpr std::array<const char*, static_cast<int>(Timer::Count)> kTimerNames = {
    "neighbour search",          "contacts sphere-sphere", "contacts sphere-spheroid",
    "contacts spheroid-spheroid", "forces",                 "integration",
    "output"};
inline Timer contact_timer(PairType t) {
  return static_cast<Timer>(static_cast<int>(Timer::ContactsSphereSphere) + static_cast<int>(t));
}

struct StageTimes {
  std::array<double, static_cast<int>(Timer::Count)> seconds{};
  double total() const;
};

class ScopedTimer {
 public:
  ScopedTimer(StageTimes& t, Timer which) : t_(t), which_(which), start_(clock::now()) {}
  ~ScopedTimer() {
    t_.seconds[static_cast<int>(which_)] +=
        std::chrono::duration<double>(clock::now() - start_).count();
  }
  ScopedTimer(const ScopedTimer&) = delete;
  ScopedTimer& operator=(const ScopedTimer&) = delete;

 private:
  using clock = std::chrono::steady_clock;
  StageTimes& t_;
  Timer which_;
  clock::time_point start_;
};

struct RunCounters {
  std::int64_t steps = 0;          // steps taken by this process
  std::int64_t list_builds = 0;
  double contacts_sum = 0.0;       // sum over steps of the contact count (for the mean)
  long contacts_last = 0;
  double max_overlap = 0.0;        // largest overlap / smallest semi-axis seen in the current stage
  double max_overlap_settle = -1.0;  // ... during insertion and settling (once they ended here)
  double settle_end_time = -1.0;   // when settling ended (if in this process)
  double settle_end_ke = 0.0;      // mean kinetic energy per bulk particle then, in m g d
  bool settle_hit_max = false;
  // Iterative pair kernels (sphere-spheroid, spheroid-spheroid) over this process's steps.
  std::array<KernelCounters, kPairTypeCount> kernel{};
  std::int64_t kernel_failure_first_step = -1;  // step of the first unconverged solve (-1: none)
};

class Simulation {
 public:
  Simulation(Model model, State state);

  const Model& model() const { return model_; }
  const State& state() const { return state_; }
  State& state() { return state_; }
  const StageTimes& times() const { return times_; }
  StageTimes& times() { return times_; }
  const RunCounters& counters() const { return counters_; }

  // Run the Insert stage if due and move on through the schedule's stages as their end
  // conditions are met. Returns the stage now current.
  Stage advance_stage();
  void step();

  // Mean kinetic energy per bulk particle in units of m g d (m, d: mean bulk mass, diameter).
  double ke_per_particle_mgd() const;
  // Steps until the run stage ends (from now; during settle, the run stage's whole length).
  std::int64_t steps_left_in_run() const;
  // Run-stage time (0 before the run stage).
  double run_time() const;
  // Whether the step just taken is an output slot (OutputSpec), and which streams write a frame
  // on it; the contacts of the current state.
  bool frame_due() const;
  std::array<bool, kStreamCount> streams_due() const;
  // Empty while the run is sound; otherwise what went wrong (an overlap beyond
  // model.max_overlap in the run stage, 1 while filling, a non-finite kinetic energy, or the
  // mechanical energy rising beyond the wall's work: check_energy), found
  // after the step that caused it.
  const std::string& failure() const { return failure_; }
  // Runs the NaN and energy guards now (they run every 100 steps by themselves): before a frame
  // is written, so that no frame comes from a broken state.
  void check_now();
  std::vector<ContactRecord> contacts() const;
  // The due slot is done: its frames were handed to the writer (frames_written counts them).
  void mark_frame_written();

 private:
  void prime_forces();
  // `moved`: the bulk's displacements since the list was built, as the drift measured them, which
  // also filled the motion bounds (nullptr: both here). `then`: as in accumulate() (the kick).
  void evaluate_forces(const Displacements* moved, const std::function<void(int, int)>& then = {});
  void check_energy();  // NaN and energy guards (every 100 steps)

  Model model_;
  State state_;
  StageTimes times_;
  RunCounters counters_;
  Predicted pred_;
  PairForces pair_forces_;
  PairIncidence incidence_;
  PairClasses classes_;
  int farthest_fixed_ = -2;  // -2: not known yet (fixed particles exist only after insertion)
  std::string failure_;
  ParticleForces particle_forces_;
  double elastic_energy_ = 0.0, wall_power_ = 0.0;  // of the last force evaluation
};

}  // namespace tumbler
