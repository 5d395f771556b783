#include "simulation.hpp"

#include "insertion.hpp"
#include "integrator.hpp"
#include "neighbor.hpp"
#include "reorder.hpp"

#include <malloc.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <mutex>
#include <stdexcept>

namespace tumbler {

double StageTimes::total() const {
  double t = 0.0;
  for (double s : seconds) t += s;
  return t;
}

namespace {

// The list build's vectors (the pairs, several hundred KB for the paper drum) are allocated and
// freed about every 30 steps. glibc's malloc hands such blocks back to the system on free, by its
// own adaptive thresholds, and then every page is faulted in again on the next build: when it did
// (a change of heap layout was enough), 6000 more page faults in 3000 steps cost the neighbour
// search 0.02 ms/step on 2 threads (0.033 -> 0.055). Fixed thresholds keep the memory in the
// process: blocks up to 32 MiB (the most glibc allows) come from the heap, and freed memory is
// returned only beyond 1 GiB.
void keep_freed_memory() {
  static std::once_flag once;
  std::call_once(once, [] {
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
  });
}

}  // namespace

Simulation::Simulation(Model model, State state) : model_(std::move(model)), state_(std::move(state)) {
  keep_freed_memory();
  // The spheroid passes and the integrator take every spheroid as symmetric about its x axis (b = c,
  // and so I_y = I_z), as model.hpp defines it.
  for (const Species& s : model_.species)
    if (!s.is_sphere() && (s.semi_axes.y() != s.semi_axes.z() || s.inertia_body.y() != s.inertia_body.z()))
      throw std::invalid_argument("species '" + s.name + "': a spheroid must be symmetric about its x axis (b = c)");
  const int ns = model_.n_species();
  for (int a = 0; a < ns; ++a)
    for (int b = 0; b < ns; ++b) {
      double w = 0.0;
      for (int s : {a, b})
        if (!model_.species[s].fixed) w += 1.0 / model_.species[s].mass;
      model_.laws[a * ns + b].inv_mass_sum = w;
    }
}

void Simulation::evaluate_forces(const Displacements* moved, const std::function<void(int, int)>& then) {
  if (farthest_fixed_ == -2) farthest_fixed_ = farthest_fixed(model_, state_);
  const Displacements bulk = moved ? *moved : bulk_displacements(model_, state_);
  if (list_needs_rebuild(model_, state_, farthest_fixed_, bulk)) {
    ScopedTimer t(times_, Timer::Neighbor);
    build_list(model_, state_);
    ++counters_.list_builds;
  }
  ForceCounters fc;
  if (model_.all_spheres()) {  // AR = 1: one pass of the closed form over every pair
    ScopedTimer t(times_, Timer::ContactsSphereSphere);
    fc = compute_pair_forces(model_, state_, pred_, PairType::SphereSphere, nullptr, pair_forces_);
  } else {
    if (classes_.list_build != counters_.list_builds || classes_.pairs != state_.pairs.size()) {
      ScopedTimer t(times_, Timer::Neighbor);
      classes_.build(model_, state_);
      classes_.list_build = counters_.list_builds;
    }
    if (!moved) {  // (after a drift, which filled it)
      ScopedTimer t(times_, contact_timer(PairType::SphereSpheroid));
      bound_motion(model_, state_, pair_forces_);
    }
    for (int k = 0; k < kPairTypeCount; ++k) {
      const PairType type = static_cast<PairType>(k);
      ScopedTimer t(times_, contact_timer(type));
      const ForceCounters c = compute_pair_forces(model_, state_, pred_, type, &classes_.of[k], pair_forces_);
      fc.contacts += c.contacts;
      fc.elastic_energy += c.elastic_energy;
      fc.wall_power += c.wall_power;
      if (c.max_overlap > fc.max_overlap) fc.max_overlap = c.max_overlap, fc.max_overlap_pair = c.max_overlap_pair;
      counters_.kernel[k].merge(c.kernel);
      if (c.kernel.failures > 0 && counters_.kernel_failure_first_step < 0) {
        counters_.kernel_failure_first_step = state_.step;
        std::fprintf(stderr,
                     "tumbler-sim: warning: %llu %s contact solve(s) did not converge at step %lld; the "
                     "best estimate was used (failures are counted in summary.json)\n",
                     static_cast<unsigned long long>(c.kernel.failures), kPairTypeNames[k],
                     static_cast<long long>(state_.step));
      }
    }
  }
  {
    ScopedTimer t(times_, Timer::Forces);
    if (incidence_.list_build != counters_.list_builds || incidence_.pairs != state_.pairs.size()) {
      incidence_.build(state_);
      incidence_.list_build = counters_.list_builds;
    }
    accumulate(model_, state_, pred_, incidence_, pair_forces_, particle_forces_, then);
  }
  counters_.contacts_last = fc.contacts;
  elastic_energy_ = fc.elastic_energy;
  wall_power_ = fc.wall_power;
  counters_.max_overlap = std::max(counters_.max_overlap, fc.max_overlap);
  // While the drum fills, grains falling from the top overlap more (about v_fall sqrt(m/k_n)); only
  // passing through each other (overlap = the radius) counts as a failure then.
  const double bound = state_.stage == Stage::Run ? model_.max_overlap : std::max(model_.max_overlap, 1.0);
  if (fc.max_overlap > bound && failure_.empty()) {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "an overlap of %.3g of the smallest semi-axis, beyond %s = %.3g: the contacts are too soft "
                  "for the impact speeds, or dt too large",
                  fc.max_overlap, state_.stage == Stage::Run ? "time.max_overlap" : "1 while filling", bound);
    failure_ = buf;
    if (fc.max_overlap_pair >= 0) {  // which pair, for a reproduction
      const Pair& p = state_.pairs[static_cast<std::size_t>(fc.max_overlap_pair)];
      auto body = [&](int slot) {
        const Vec3& x = state_.x[slot];
        const Eigen::Quaterniond& q = state_.q[slot];
        char b[200];
        std::snprintf(b, sizeof b, "%d (%s) at [%.6g, %.6g, %.6g] q [%.6g, %.6g, %.6g, %.6g]",
                      particle_id(state_, slot),
                      model_.species[state_.species[slot]].name.c_str(), x.x(), x.y(), x.z(), q.w(), q.x(), q.y(),
                      q.z());
        return std::string(b);
      };
      failure_ += "; between particles " + body(p.i) + " and " + body(p.j);
    }
  }
}

// Forces at the initial state, so the first half-kick has accelerations to use.
void Simulation::prime_forces() {
  move_wall(model_, state_);
  pred_.v.resize(state_.n_bulk);
  pred_.w.resize(state_.n_bulk);
  predict(model_, state_, pred_);
  evaluate_forces(nullptr);
  set_accelerations(model_, state_, particle_forces_);
  check_energy();  // the energy guard's starting point
}

void Simulation::step() {
  if (state_.stage != Stage::Insert && state_.n_bulk >= kParallelMin && state_.step % kReorderInterval == 0) {
    ScopedTimer t(times_, Timer::Neighbor);  // the list is rebuilt in evaluate_forces below
    reorder_bulk(model_, state_);
  }
  Displacements moved;
  {
    ScopedTimer t(times_, Timer::Integration);
    const double t_next = static_cast<double>(state_.step + 1) * model_.dt;
    const double angle =
        state_.stage == Stage::Run ? state_.wall_omega * (t_next - state_.stage_start_time) : state_.wall_angle;
    // (the motion bounds of the spheroid passes too, in the same loops: bound_motion())
    moved = drift_and_predict(model_, state_, angle, pred_, model_.all_spheres() ? nullptr : &pair_forces_.motion);
  }
  // The closing half kick runs inside the sums, on each chunk of particles as soon as it is
  // summed (its time counts in the forces stage).
  const KickFactors factors(model_);
  evaluate_forces(&moved, [&](int p0, int p1) { kick(model_, factors, state_, particle_forces_, p0, p1); });
  ++state_.step;
  state_.time = static_cast<double>(state_.step) * model_.dt;
  state_.wall_work += model_.dt * wall_power_;
  // NaN or inf anywhere in the bulk shows in its kinetic energy, a blow-up in the energy balance;
  // checking every 100 steps costs little and catches either within 100 steps (the runner also
  // checks before each frame it writes: check_now).
  if (state_.step % 100 == 0 && failure_.empty()) check_energy();
  ++counters_.steps;
  counters_.contacts_sum += static_cast<double>(counters_.contacts_last);
}

void Simulation::check_now() {
  if (failure_.empty()) check_energy();
}

// The energy guard. Mechanical energy E = kinetic + gravitational + elastic (the contact springs);
// without numerical trouble E changes only by the work W the moving wall does on the bulk, less
// what the contacts dissipate, so E - W never rises. It is tracked from its lowest value since
// the last particles were added; a rise of more than 5 % of the scene's energy scale (N m |g| d,
// plus the kinetic energy at that reset for scenes without gravity) is an instability: it stops
// the run. Not applied when gravity has a component along a periodic axis (E is then unbounded).
void Simulation::check_energy() {
  const double ke = kinetic_energy(model_, state_);
  if (!std::isfinite(ke)) {
    failure_ = "the kinetic energy is not finite (NaN or inf in velocities): numerically unstable";
    return;
  }
  for (int a = 0; a < 3; ++a)
    if (model_.domain.periodic[a] && model_.gravity[a] != 0.0) return;
  const int nb = state_.n_bulk;
  if (nb == 0) return;
  double potential = 0.0, mass = 0.0, diameter = 0.0;
  for (int p = 0; p < nb; ++p) {
    const Species& s = model_.species[state_.species[p]];
    potential -= s.mass * model_.gravity.dot(state_.x[p]);
    mass += s.mass;
    diameter += 2.0 * s.radius;
  }
  const double balance = ke + potential + elastic_energy_ - state_.wall_work;
  if (std::isnan(state_.energy_floor)) {  // the first check, or particles were just added
    state_.energy_floor = balance;
    state_.energy_bound = 0.05 * (mass * model_.gravity.norm() * diameter / nb + ke + elastic_energy_) +
                          1e-9 * (std::abs(potential) + ke + elastic_energy_);  // (round-off)
  }
  state_.energy_floor = std::min(state_.energy_floor, balance);
  const double rise = balance - state_.energy_floor;
  if (rise > state_.energy_bound) {
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "the mechanical energy rose by %.3g (%.3g per particle, %.2g times the guard's bound) more "
                  "than the wall's work put in: numerically unstable (time.dt too large for the stiffest "
                  "contact: lower it, or raise contact.collision_time)",
                  rise, rise / nb, rise / state_.energy_bound);
    failure_ = buf;
  }
}

double Simulation::ke_per_particle_mgd() const {
  const int nb = state_.n_bulk;
  if (nb == 0) return 0.0;
  double m = 0.0, d = 0.0;
  for (int p = 0; p < nb; ++p) {
    m += model_.species[state_.species[p]].mass;
    d += 2.0 * model_.species[state_.species[p]].radius;
  }
  m /= nb;
  d /= nb;
  const double g = model_.gravity.norm();
  const double ke = kinetic_energy(model_, state_) / nb;
  return g > 0.0 ? ke / (m * g * d) : ke / (m * d);
}

Stage Simulation::advance_stage() {
  const Schedule& s = model_.schedule;
  for (;;) {
    const double t_stage = state_.time - state_.stage_start_time;
    switch (state_.stage) {
      case Stage::Insert: {
        // Rounds of pouring (insertion.hpp): the first now, the next every kRoundInterval while
        // the particles placed so far fall, until none is pending.
        const bool first = state_.insert_rounds == 0;
        if (!first && t_stage < kRoundInterval * state_.insert_rounds) return state_.stage;
        const int left = insert_particles(model_, state_);
        farthest_fixed_ = -2;  // ids of fixed particles moved
        state_.energy_floor = std::numeric_limits<double>::quiet_NaN();  // the new particles' energy
        if (left == 0) {
          state_.stage = s.settle_max_time > 0.0 ? Stage::Settle : Stage::Run;
          state_.stage_start_time = state_.time;
          state_.wall_omega = state_.stage == Stage::Run ? model_.wall.omega : 0.0;
          state_.wall_angle = 0.0;
        }
        if (first) prime_forces();  // later rounds add free particles only (insertion.cpp)
        if (left > 0) return state_.stage;
        continue;
      }
      case Stage::Settle: {
        // Check every 100 steps (the kinetic energy is a sum over the bulk).
        if (state_.step % 100 != 0) return state_.stage;
        const bool long_enough = t_stage >= s.settle_min_time;
        const double ke = ke_per_particle_mgd();
        const bool calm = ke < s.settle_ke;
        const bool too_long = t_stage >= s.settle_max_time;
        if (!(long_enough && calm) && !too_long) return state_.stage;
        counters_.settle_end_time = t_stage;
        counters_.settle_end_ke = ke;
        counters_.settle_hit_max = !calm;
        counters_.max_overlap_settle = counters_.max_overlap;  // falling grains overlap more
        counters_.max_overlap = 0.0;
        state_.stage = Stage::Run;
        state_.stage_start_time = state_.time;
        state_.wall_omega = model_.wall.omega;
        state_.wall_angle = 0.0;
        continue;
      }
      case Stage::Run:
        if (steps_left_in_run() <= 0) state_.stage = Stage::Done;  // stage_start_time stays the run's
        return state_.stage;
      case Stage::Done:
        return state_.stage;
    }
  }
}

double Simulation::run_time() const {
  return state_.stage == Stage::Run || state_.stage == Stage::Done ? state_.time - state_.stage_start_time
                                                                   : 0.0;
}

std::int64_t Simulation::steps_left_in_run() const {
  const std::int64_t total = std::llround(model_.schedule.run_time / model_.dt);
  if (state_.stage != Stage::Run) return state_.stage == Stage::Done ? 0 : total;
  const std::int64_t done = state_.step - std::llround(state_.stage_start_time / model_.dt);
  return total - done;
}

namespace {
// The slot to consider next: the first slot of the earliest stream window, or the one after the
// last slot done.
std::int64_t next_slot(const Model& m, const State& s) {
  const OutputSpec& o = m.output;
  double first = std::numeric_limits<double>::infinity();
  for (int k = 0; k < kStreamCount; ++k) {
    const OutputSpec::Schedule sc = o.schedule(static_cast<Stream>(k));
    if (sc.on) first = std::min(first, sc.start);
  }
  const auto k_min = static_cast<std::int64_t>(std::ceil((first - 0.5 * m.dt) / o.interval));
  return std::max(s.output_slot, k_min);
}
}  // namespace

bool Simulation::frame_due() const {
  if (state_.stage != Stage::Run && state_.stage != Stage::Done) return false;
  const OutputSpec& o = model_.output;
  const std::int64_t run_step = state_.step - std::llround(state_.stage_start_time / model_.dt);
  const double t_slot = static_cast<double>(next_slot(model_, state_)) * o.interval;
  if (t_slot > o.end + 0.5 * model_.dt) return false;
  return run_step >= std::llround(t_slot / model_.dt);
}

std::array<bool, kStreamCount> Simulation::streams_due() const {
  std::array<bool, kStreamCount> due{};
  if (!frame_due()) return due;
  const std::int64_t k = next_slot(model_, state_);
  const double t_slot = static_cast<double>(k) * model_.output.interval;
  for (int s = 0; s < kStreamCount; ++s) {
    const OutputSpec::Schedule sc = model_.output.schedule(static_cast<Stream>(s));
    due[s] = sc.on && k % sc.every == 0 && t_slot >= sc.start - 0.5 * model_.dt;
  }
  return due;
}

void Simulation::mark_frame_written() {
  const std::array<bool, kStreamCount> due = streams_due();
  for (int s = 0; s < kStreamCount; ++s)
    if (due[s]) ++state_.frames_written[static_cast<std::size_t>(s)];
  state_.output_slot = next_slot(model_, state_) + 1;
}

std::vector<ContactRecord> Simulation::contacts() const {
  std::vector<ContactRecord> out;
  if (pair_forces_.state.size() != state_.pairs.size()) return out;  // no evaluation yet
  for (std::size_t k = 0; k < state_.pairs.size(); ++k) {
    const unsigned char st = pair_forces_.state[k];
    if (st != kTouching && st != kClosed) continue;
    const Pair& p = state_.pairs[k];
    ContactRecord c;
    c.i = particle_id(state_, p.i);
    c.j = particle_id(state_, p.j);
    c.point = state_.x[p.i] + pair_forces_.branch(k, false, model_.species[state_.species[p.i]]);
    c.force = pair_forces_.result[k].f_open;
    if (c.i > c.j) std::swap(c.i, c.j), c.force = -c.force;  // ids in file order: i < j
    out.push_back(c);
  }
  return out;
}

}  // namespace tumbler
