#include "insertion.hpp"

#include "neighbor.hpp"
#include "pair_kernels.hpp"
#include "random.hpp"

#include <cmath>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>

namespace tumbler {

namespace {

Vec3 random_position(const Model& m, double r, std::mt19937_64& rng) {
  const Domain& d = m.domain;
  Vec3 x;
  for (int k = 0; k < 3; ++k) {
    const double lo = d.periodic[k] ? d.lo[k] : d.lo[k] + r;
    const double hi = d.periodic[k] ? d.hi[k] : d.hi[k] - r;
    x[k] = lo + (hi - lo) * uniform01(rng);
  }
  if (m.drum_radius > 0.0) {  // uniform over the disc in x-z, clear of the wall spheres
    double wall_r = 0.0;
    for (const Species& s : m.species)
      if (s.fixed) wall_r = std::max(wall_r, s.radius);
    const double rmax = m.drum_radius - wall_r - r - 0.01;
    const double rho = rmax * std::sqrt(uniform01(rng)), phi = 2.0 * std::numbers::pi * uniform01(rng);
    x.x() = m.wall.centre.x() + rho * std::cos(phi);
    x.z() = m.wall.centre.z() + rho * std::sin(phi);
  }
  return x;
}

}  // namespace

int insert_particles(const Model& model, State& state) {
  std::mt19937_64 rng(model.seed);
  if (!state.rng_state.empty()) {
    std::istringstream in(state.rng_state);
    in >> rng;
  }
  if (state.pending_insert.empty()) state.pending_insert = model.schedule.insert_count;
  std::vector<int>& counts = state.pending_insert;
  int total = 0;
  for (int c : counts) total += c;
  if (total == 0) return 0;
  ++state.insert_rounds;

  std::vector<int> species;
  std::vector<Vec3> pos, vel;
  std::vector<Eigen::Quaterniond> rot;
  // Everything already present, for overlap checks: explicit particles, then accepted ones.
  std::vector<Vec3> occ_x(state.x.begin(), state.x.end());
  std::vector<Eigen::Quaterniond> occ_q(state.q.begin(), state.q.end());
  std::vector<int> occ_s(state.species.begin(), state.species.end());

  bool jammed = false;
  std::vector<int> placed(counts.size(), 0);
  for (int remaining = total; remaining > 0 && !jammed;) {
    // The species of the next particle at random, in proportion to what is left of each, so the
    // species arrive mixed (and a round that jams leaves a mix for the next).
    long pick = static_cast<long>(uniform01(rng) * remaining);
    int s = 0;
    while (pick >= counts[s] - placed[s]) pick -= counts[s] - placed[s], ++s;
    const Species& sp = model.species[s];
    const double r = sp.radius;  // bounding radius
    {
      for (long failures = 0;; ++failures) {
        if (failures == kRoundFailures) {
          jammed = true;
          break;
        }
        const Vec3 x = random_position(model, r, rng);
        // Spheroids get a uniformly random orientation (spheres draw nothing, so their sequence
        // does not depend on whether spheroids exist in the scene).
        const Eigen::Quaterniond q = sp.is_sphere() ? Eigen::Quaterniond::Identity() : random_rotation(rng);
        bool free = true;
        for (std::size_t o = 0; o < occ_x.size() && free; ++o) {
          const Species& so = model.species[occ_s[o]];
          const double cut = r + so.radius;
          const Vec3 d = min_image(model.domain, x, occ_x[o]);
          if (d.squaredNorm() >= cut * cut) continue;           // bounding spheres apart
          if (sp.is_sphere() && so.is_sphere()) free = false;   // spheres: that is the contact
          else free = pair_geometry(sp, Pose{x, q}, so, Pose{x + d, occ_q[o]}).delta < 0.0;
        }
        if (!free) continue;
        species.push_back(s);
        pos.push_back(x);
        rot.push_back(q);
        vel.push_back(model.schedule.insert_speed * random_direction(rng));
        occ_x.push_back(x);
        occ_q.push_back(q);
        occ_s.push_back(s);
        ++placed[s];
        --remaining;
        break;
      }
    }
  }
  if (pos.empty()) {
    std::ostringstream msg;
    msg << "insertion failed: round " << state.insert_rounds << " placed none of the " << total
        << " particles still to insert (" << kRoundFailures
        << " random positions in a row overlapped); the domain is too full for random insertion "
           "(lower the particle counts or enlarge the drum/box)";
    throw InsertionError(msg.str());
  }
  for (std::size_t s = 0; s < counts.size(); ++s) counts[s] -= placed[s];

  // New order: explicit bulk, inserted bulk, fixed.
  if (!state.id.empty())  // reorder.hpp renumbers only after the insertion stage
    throw std::logic_error("insertion into a renumbered bulk (State::id set)");
  State old = state;
  const int nb_old = old.n_bulk, n_ins = static_cast<int>(pos.size());
  state.resize(old.n() + n_ins);
  auto place = [&](int dst, int src) {
    state.species[dst] = old.species[src];
    state.x[dst] = old.x[src];
    state.v[dst] = old.v[src];
    state.w[dst] = old.w[src];
    state.q[dst] = old.q[src];
    state.a[dst] = old.a[src];
    state.alpha[dst] = old.alpha[src];
    state.shift[dst] = old.shift[src];
    state.turn[dst] = old.turn[src];
    state.x_ref[dst] = old.x_ref[src];
  };
  for (int p = 0; p < nb_old; ++p) place(p, p);
  for (int q = 0; q < n_ins; ++q) {
    const int p = nb_old + q;
    state.species[p] = species[q];
    state.x[p] = pos[q];
    state.v[p] = vel[q];
    state.w[p].setZero();
    state.q[p] = rot[q];
    state.x_ref[p].setZero();
  }
  for (int p = nb_old; p < old.n(); ++p) place(p + n_ins, p);
  state.n_bulk = nb_old + n_ins;
  // New bulk particles are free: gravity only (the Simulation sets every acceleration after the
  // first round). Fixed ids moved up by n_ins; the list (sorted by (i, j) still) keeps its history
  // and is rebuilt at the next force evaluation.
  for (int q = 0; q < n_ins; ++q) {
    state.a[nb_old + q] = model.gravity;
    state.alpha[nb_old + q] = Vec3::Zero();
  }
  for (Pair& pr : state.pairs)
    if (pr.j >= nb_old) pr.j += n_ins;
  state.list_valid = false;
  std::ostringstream out;
  out << rng;
  state.rng_state = out.str();
  int left = 0;
  for (int c : counts) left += c;
  return left;
}

}  // namespace tumbler
