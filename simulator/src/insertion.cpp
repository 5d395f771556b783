#include "insertion.hpp"

#include "neighbor.hpp"
#include "pair_kernels.hpp"
#include "random.hpp"

#include <cmath>
#include <numbers>
#include <random>
#include <sstream>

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

void insert_particles(const Model& model, State& state) {
  std::mt19937_64 rng(model.seed);
  if (!state.rng_state.empty()) {
    std::istringstream in(state.rng_state);
    in >> rng;
  }
  const auto& counts = model.schedule.insert_count;
  int total = 0;
  for (int c : counts) total += c;
  if (total == 0) return;

  std::vector<int> species;
  std::vector<Vec3> pos, vel;
  std::vector<Eigen::Quaterniond> rot;
  // Everything already present, for overlap checks: explicit particles, then accepted ones.
  std::vector<Vec3> occ_x(state.x.begin(), state.x.end());
  std::vector<Eigen::Quaterniond> occ_q(state.q.begin(), state.q.end());
  std::vector<int> occ_s(state.species.begin(), state.species.end());

  const long max_trials = 2000L * total + 100000L;
  long trials = 0;
  for (int s = 0; s < static_cast<int>(counts.size()); ++s) {
    const Species& sp = model.species[s];
    const double r = sp.radius;  // bounding radius
    for (int c = 0; c < counts[s]; ++c) {
      for (;;) {
        if (++trials > max_trials) {
          std::ostringstream msg;
          msg << "insertion failed: placed " << pos.size() << " of " << total
              << " particles without overlap in " << max_trials
              << " trials; the domain is too full for random insertion (lower the particle counts "
                 "or enlarge the drum/box)";
          throw InsertionError(msg.str());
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
        break;
      }
    }
  }

  // New order: explicit bulk, inserted bulk, fixed.
  State old = state;
  const int nb_old = old.n_bulk, n_ins = static_cast<int>(pos.size());
  state.resize(old.n() + n_ins);
  auto place = [&](int dst, int src) {
    state.species[dst] = old.species[src];
    state.x[dst] = old.x[src];
    state.v[dst] = old.v[src];
    state.w[dst] = old.w[src];
    state.q[dst] = old.q[src];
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
  state.pairs.clear();
  state.list_valid = false;
  std::ostringstream out;
  out << rng;
  state.rng_state = out.str();
}

}  // namespace tumbler
