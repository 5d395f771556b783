// Accumulation of the raw coarse-grained sums of frames (design.md §5, docs/theory.md §1–3).
//
// For each constituent ν (each bulk species) and grid point g, summed over frames:
//   rho  = Σ_i m_i ψ(g − x_i)                       (density)
//   mom  = Σ_i m_i v_i ψ(g − x_i)                   (momentum, 3)
//   vv   = Σ_i m_i v_i ⊗ v_i ψ(g − x_i)             (6: xx xy xz yy yz zz)
//   cs   = −Σ_contacts Σ_sides f_side ⊗ b_side ψ_line (contact stress, 9, row-major, f index first)
// where each contact contributes its side i (branch b = point − x_i, force +force) to i's
// constituent and, for a bulk j, side j (branch point − x_j with x_j the image nearest x_i,
// force −force) to j's. The minus sign makes compression positive. For spheres the contact point
// lies on the line of centres, and when i and j belong to the same constituent the two sides
// are one segment x_i → x_j with tensor −force ⊗ (x_j − x_i) (the same integral, one evaluation);
// between constituents, the two sides are the two parts of that segment, evaluated together.
// Wall contacts (j >= n_bulk) contribute side i only: the wall's half of the branch belongs to
// no bulk constituent (docs/theory.md §3).
// The bulk fields are the sums over constituents (exact: every sum is linear in the particles).
// Depth average (x–z): the 2D kernel of the x–z distance, and every sum divided by the depth L.
// Periodic axes: every periodic image whose kernel support meets the grid contributes.
#pragma once

#include "grid.hpp"
#include "kernel.hpp"
#include "trajectory.hpp"

#include <cstdint>
#include <vector>

namespace tumbler::cg {

struct Sums {
  int nc = 0;          // constituents
  std::size_t G = 0;   // grid points
  bool momentum = false, kinetic = false, contact = false;
  std::vector<double> rho, mom, vv, cs;  // [nc][G], [nc][G][3], [nc][G][6], [nc][G][9]
  std::int64_t frames = 0;
  double t_first = 0, t_last = 0;

  void allocate(int n_constituents, std::size_t points, bool m, bool k, bool c);
  void zero();
  void add(const Sums& o);  // also merges frames and time range
  // Adds only o's density and momentum (this one carries only those), frames and time range.
  void add_density_momentum(const Sums& o);
};

class Depositor {
 public:
  Depositor(const Grid& grid, const Kernel& kernel, const TrajectoryMeta& meta, std::vector<int> constituent_of_species);
  // Adds frame k of batch b to s (rho always; mom/vv/cs as s asks).
  void add_frame(const FrameBatch& b, std::int64_t k, Sums& s) const;
  // Particles and contact sides, for tests and the benchmark's per-field timing.
  void add_particles(const double* x, const double* v, Sums& s) const;
  void add_contacts(const double* x, const std::int32_t* ci, const std::int32_t* cj, const double* point,
                    const double* force, std::size_t rows, Sums& s) const;
  int constituents() const { return nc_; }
  const std::vector<int>& constituent_of_bulk() const { return con_; }

 private:
  void add_segment(const double* a, const double* w, const double* T, int c, Sums& s) const;
  // Segment a → a + w split at a + alpha w: T1 ψ(first part) to constituent c1, T2 ψ(second) to c2.
  void add_split(const double* a, const double* w, double alpha, const double* T1, int c1, const double* T2, int c2,
                 Sums& s) const;
  void images(const double* lo, const double* hi, double (*shifts)[3], int& n) const;
  // Calls f(n, idx, vx, vy, vz) for chunks of the grid points in the box [lo, hi] (shifted by
  // `sh`), with v = g − a − sh (vy = 0 in x–z).
  template <class F>
  void chunks(const double* lo, const double* hi, const double* sh, const double* a, F&& f) const;
  void min_image(double* d) const;
  Grid g_;
  Kernel k_;
  const TrajectoryMeta& m_;
  std::vector<int> con_;      // constituent of each bulk particle
  std::vector<double> mass_;  // per bulk particle, divided by the depth in x–z
  int nc_ = 0;
  double scale_ = 1.0;        // 1/L in x–z, 1 in xyz
};

}  // namespace tumbler::cg
