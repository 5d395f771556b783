// The mutable state of a simulation. Arrays are indexed by storage slot; bulk (integrated)
// particles come first, [0, n_bulk), fixed (wall) particles after them, [n_bulk, n). A slot is the
// particle's id until the bulk is first renumbered in space (reorder.hpp); from then on `id` maps
// bulk slots to ids.
#pragma once

#include "model.hpp"

#include <Eigen/Geometry>

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace tumbler {

// Loops over fewer items than this run serially: a parallel region costs a few microseconds, and
// far more when the machine is oversubscribed (tests running side by side).
inline constexpr int kParallelMin = 1024;

enum class Stage : std::uint8_t { Insert = 0, Settle = 1, Run = 2, Done = 3 };
const char* stage_name(Stage s);

// A candidate pair of the Verlet list with its contact history. i < j; i is always a bulk
// particle (fixed-fixed pairs are never listed).
struct Pair {
  std::int32_t i = 0, j = 0;
  Vec3 xi = Vec3::Zero();          // tangential spring (history), in the current tangent plane
  Vec3 f_prev = Vec3::Zero();      // previous step's force on i (for the entry/exit correction)
  Vec3 warm = Vec3::Zero();        // spheroid pairs: the last midway point, in i's body frame;
                                   // sphere-spheroid pairs: x, the closest point's multiplier
  double gap = 0.0;                // spheroid pairs: a lower bound on the distance between the
                                   // surfaces (0: unknown, evaluate); pair_pass_impl.hpp
  bool has_warm = false;           // (the kernel's warm start; false: start cold)
  bool in_contact = false;         // overlapping at the previous step
};

struct State {
  // per particle, [n]
  std::vector<int> species;        // species index
  std::vector<Vec3> x;             // position (periodic axes wrapped into the domain)
  std::vector<Vec3> v;             // velocity
  std::vector<Vec3> w;             // angular velocity
  std::vector<Vec3> a;             // acceleration of the last force evaluation (opening half-kick)
  std::vector<Vec3> alpha;         // angular acceleration, likewise
  // The drift Verlet missed on the last step, where contacts closed or opened within it
  // (forces.hpp, PairForces::f_drift): kick() sets it, the next drift adds it, and the next force
  // pass counts it in its gap bounds. Bulk only (0 for fixed particles).
  std::vector<Vec3> shift;         // translation
  std::vector<Vec3> turn;          // rotation vector (spheroids; 0 for spheres)
  std::vector<Vec3> x_ref;         // fixed particles: position at wall angle 0; bulk: unused
  std::vector<Eigen::Quaterniond> q;  // orientation, body -> world; integrated for spheroids only
                                   // (spheres and wall particles keep the identity)

  int n_bulk = 0;
  std::vector<int> id;             // [n_bulk] the id of the bulk particle in each slot (empty:
                                   // slot = id; reorder.hpp)

  // Verlet list
  std::vector<Pair> pairs;         // sorted by (i, j)
  std::vector<Vec3> x_at_build;    // [n] positions when the list was built (unwrapped displacement)
  bool list_valid = false;

  // clocks
  std::int64_t step = 0;           // steps since t = 0
  double time = 0.0;
  Stage stage = Stage::Insert;
  double stage_start_time = 0.0;   // time when the current stage began
  double wall_angle = 0.0;         // rotation of the wall about y (rad)
  double wall_omega = 0.0;         // current angular velocity of the wall

  // output bookkeeping: the next output slot to consider (OutputSpec) and the frames handed to
  // the trajectory writer per stream ([kStreamCount], Stream order)
  std::int64_t output_slot = 0;
  std::vector<std::int64_t> frames_written = std::vector<std::int64_t>(kStreamCount, 0);

  // random generator state (std::mt19937_64 serialised), used by insertion
  std::string rng_state;
  // insertion in rounds (insertion.hpp): particles still to place per species ([n_species]; empty
  // before the first round) and the rounds done
  std::vector<int> pending_insert;
  int insert_rounds = 0;

  // energy guard (Simulation::check_energy): work done on the bulk by the moving wall since t = 0;
  // the lowest value of (mechanical energy - wall work) since the last particles were added (NaN:
  // not measured since) and the rise above it that stops the run
  double wall_work = 0.0;
  double energy_floor = std::numeric_limits<double>::quiet_NaN();
  double energy_bound = 0.0;

  int n() const { return static_cast<int>(x.size()); }
  void resize(int n);
};

}  // namespace tumbler
