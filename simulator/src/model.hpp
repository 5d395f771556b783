// The immutable description of a simulation: species, contact laws, domain, schedule, output.
//
// Stage functions take `const Model&` and a mutable `State&` (as MuJoCo's mjModel / mjData).
// A Model is built once from a scene (scene.hpp) and never changes during a run; everything that
// evolves in time, including the drum wall's angle, lives in State (state.hpp).
//
// Units are those of the scene; the paper's drum uses sphere diameter d = 1, sphere mass m = 1,
// gravity g = 1 (design.md §2).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace tumbler {

using Vec3 = Eigen::Vector3d;

// Shape types index the pair-kernel table (pair_kernels.hpp). A spheroid is a superquadric with
// n1 = n2 = 2 and its symmetry axis along body x (shape.hpp); its semi-axes are in Species.
enum class Shape : std::uint8_t { Sphere = 0, Spheroid = 1 };
inline constexpr int kShapeCount = 2;

struct Species {
  std::string name;
  Shape shape = Shape::Sphere;
  double radius = 0.5;    // bounding radius (largest semi-axis); for spheres the radius
  Vec3 semi_axes = Vec3::Constant(0.5);  // spheroids: along body x, y, z (spheres: unused, = radius)
  double density = 0.0;   // material density (mass per volume)
  double mass = 0.0;      // of one particle
  double inertia = 0.0;   // spheres: moment of inertia about any axis (2/5 m r^2); spheroids: unused
  Vec3 inertia_body = Vec3::Zero();  // spheroids: principal moments about body x, y, z
  bool fixed = false;     // fixed (wall) particles are moved kinematically, never integrated

  bool is_sphere() const { return shape == Shape::Sphere; }
  double min_semi_axis() const { return is_sphere() ? radius : semi_axes.minCoeff(); }
  Vec3 axes() const { return is_sphere() ? Vec3::Constant(radius) : semi_axes; }
  Vec3 principal_inertia() const { return is_sphere() ? Vec3::Constant(inertia) : inertia_body; }
};

// Linear spring-dashpot normal force, linear tangential spring with Coulomb limit, tangential
// dashpot. Force on the first particle of a pair with overlap delta > 0, unit normal n from the
// first to the second, relative velocity of the first w.r.t. the second at the contact point
// v_rel = v_n n + v_t:
//   F_n = -(kn * delta + gamma_n * v_n) n
//   F_t = -kt * xi - gamma_t * v_t, limited to mu |F_n| (xi: tangential spring, per-contact history)
// See docs/contact-model.md for the derivation of kn, gamma_n from e and t_c.
struct ContactLaw {
  double kn = 0.0;
  double gamma_n = 0.0;
  double kt = 0.0;
  double gamma_t = 0.0;
  double mu = 0.0;
  // Derived, set by Simulation from the two species: 1/m_a + 1/m_b, a fixed species counting 0
  // (the translational part of a pair's inverse effective mass, used by the normal dashpot).
  double inv_mass_sum = 0.0;
};

// Axis-aligned domain. Periodic axes wrap positions into [lo, hi); non-periodic axes are open
// (particles may leave them; the drum keeps them in).
struct Domain {
  Vec3 lo = Vec3::Zero();
  Vec3 hi = Vec3::Ones();
  std::array<bool, 3> periodic{false, false, false};
  Vec3 length() const { return hi - lo; }
};

// Kinematic motion of all fixed particles: a rigid rotation about the y axis through `centre`,
// angle theta(t), angular velocity omega once rotation has started (0 before).
struct WallMotion {
  Vec3 centre = Vec3::Zero();
  double omega = 0.0;  // rad per time unit during the rotating stage
};

// What happens when, in simulated time. Stages run in this order; any may be skipped.
//   insert: `insert_count[s]` particles of species s are placed at random without overlap
//           inside the drum (only for drum scenes);
//   settle: gravity on, wall still, until the kinetic energy per bulk particle falls below
//           `settle_ke` (in m g d) or `settle_max_time` passes, at least `settle_min_time`;
//   run:    the wall turns at `wall.omega` for `run_time` (drum: rotations * 2 pi / omega).
struct Schedule {
  std::vector<int> insert_count;  // [n_species]; empty: no insertion
  double insert_speed = 0.0;      // inserted particles get this speed in a random direction
  double settle_min_time = 0.0;
  double settle_max_time = 0.0;   // 0: no settle stage
  double settle_ke = 0.0;
  double run_time = 0.0;          // length of the run stage
};

// The trajectory's streams (docs/trajectory-format.md "Streams"): each has its own frames.
enum class Stream { Particles, Contacts, Tracks };
inline constexpr int kStreamCount = 3;
inline constexpr const char* kStreamNames[kStreamCount] = {"particles", "contacts", "tracks"};

// How the floating-point values of the trajectory are stored: as computed (float64), rounded to
// float32, or rounded to `OutputSpec::decimals` decimal places by HDF5's scale-offset filter.
enum class Precision { Double, Single, Fixed };

// Output of trajectory frames during the run stage, times relative to the start of the run stage.
// Every stream writes on the slots k * interval (k = 0, 1, ...; a slot falls on the step nearest
// its time): the particle stream on every slot in [start, end], the contact stream on every
// contacts_every-th slot in [contacts_start, end], the track stream on every tracks_every-th slot
// in [tracks_start, end]. So a contact frame always has the particle frame of the same step.
struct OutputSpec {
  double interval = 0.01;           // time between particle frames (the slot spacing)
  double start = 0.0;               // particle frames from run-stage time start ...
  double end = 0.0;                 // ... to end (every stream's window ends here)
  bool contacts = true;             // the contact stream
  std::int64_t contacts_every = 1;
  double contacts_start = 0.0;
  std::int64_t tracks_every = 0;    // 0: no track stream
  double tracks_start = 0.0;
  Precision precision = Precision::Double;
  int decimals = 0;                 // with Precision::Fixed

  struct Schedule {
    bool on = false;
    std::int64_t every = 1;
    double start = 0.0;
  };
  Schedule schedule(Stream s) const {
    switch (s) {
      case Stream::Particles: return {true, 1, start};
      case Stream::Contacts: return {contacts, contacts_every, contacts_start};
      case Stream::Tracks: return {tracks_every > 0, tracks_every > 0 ? tracks_every : 1, tracks_start};
    }
    return {};
  }
  double checkpoint_interval_wall = 600.0;  // seconds of wall time between checkpoints
  double progress_interval_wall = 5.0;      // seconds of wall time between progress lines
};

// The spheroid-spheroid contact solver (kernel_ellipsoid_ellipsoid.hpp): damped Newton on the
// midway point, converged when its step is below `tolerance` times the larger bounding radius (and
// the multiplier's step below `tolerance` of it); after `max_iterations` without convergence (or a
// stall) the bracketed fallback takes over. Scene keys contact.solver_tolerance and
// contact.solver_max_iterations; docs/benchmarks.md measures the trade-off.
struct SolverSettings {
  double tolerance = 1e-8;
  int max_iterations = 40;
};

struct Model {
  std::vector<Species> species;        // [n_species]
  std::vector<ContactLaw> laws;        // [n_species * n_species], laws[a * n_species + b]
  Domain domain;
  Vec3 gravity = Vec3(0.0, 0.0, -1.0);
  double dt = 1e-3;
  double skin = 0.1;                   // Verlet-list skin, length units
  // When the list is rebuilt (time.rebuild): HalfSkin as soon as any particle has moved skin/2
  // since the build; TwoLargest when the two largest displacements add up to more than the skin
  // (no listed pair can have closed more than that: later, equally safe).
  enum class Rebuild { HalfSkin, TwoLargest } rebuild = Rebuild::HalfSkin;
  double max_overlap = 0.3;            // an overlap beyond this fraction of the smallest semi-axis
                                       // of the two bodies stops the run as numerically unstable
  SolverSettings solver;
  WallMotion wall;
  Schedule schedule;
  OutputSpec output;

  // Drum geometry, when the scene is a drum (drum_radius > 0): insertion stays inside it.
  double drum_radius = 0.0;

  std::uint64_t seed = 1;
  std::string scene_text;   // the full TOML text the model was built from
  std::string scene_path;   // where it came from ("<builtin:drum>" for the default)
  std::string scene_kind;   // "drum" or "box"
  std::string resolved_toml;  // every parameter after defaults, as TOML (for the trajectory file)

  int n_species() const { return static_cast<int>(species.size()); }
  bool all_spheres() const {
    for (const Species& s : species)
      if (!s.is_sphere()) return false;
    return true;
  }
  const ContactLaw& law(int a, int b) const { return laws[a * n_species() + b]; }
};

}  // namespace tumbler
