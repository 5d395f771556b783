// The drum scene (design.md §2): the [drum] and [fill] sections, the species, the domain, the
// rotation, the wall of fixed spheres, and the built-in default text.
//
// Choices:
// - Species order is fixed: [0] "spheres", [1] "spheroids", [2] "wall". The bulk sphere diameter
//   is the unit of length (radius 0.5); the spheroids have the same volume, semi-axes
//   a = AR^(2/3)/2 along their symmetry axis and b = c = AR^(-1/3)/2 (shape.hpp). At
//   aspect_ratio = 1 "spheroids" is a sphere species of its own (the sphere path throughout,
//   design.md §8), so trajectories still tell the two constituents apart.
// - The wall is a grid of fixed spheres with centres on the cylinder of radius R about the y axis:
//   round(L/w) rows in y at y = (k + 1/2) L/rows (spacing w when L/w is an integer, as in the
//   paper; otherwise stretched so the grid closes across the periodic boundary) by round(2 pi R/w)
//   columns at angle 2 pi c/cols. Particle index n_bulk + k*cols + c.
// - The wall turns at omega = sqrt(F |g| / R), F the Froude number. The run stage lasts
//   rotations + output_rotations turns, and frames are written during the last output_rotations.
// - The domain is periodic only in y, [0, L); in x and z it spans the wall spheres.
#include "scene_detail.hpp"
#include "shape.hpp"

#include <climits>
#include <cmath>

namespace tumbler::scene_detail {

namespace {

constexpr double kBulkRadius = 0.5;  // sphere diameter d = 1 is the unit of length

int wall_rows(const DrumParams& p) { return static_cast<int>(std::lround(p.depth / p.wall_diameter)); }
int wall_cols(const DrumParams& p) {
  return static_cast<int>(std::lround(2.0 * kPi * p.radius / p.wall_diameter));
}

void check_drum_geometry(const Reader& drum, const DrumParams& p) {
  if (wall_rows(p) < 1)
    drum.out_of_range("depth", fmt(p.depth),
                      "depth >= wall_diameter/2 = " + fmt(p.wall_diameter / 2) +
                          " (at least one row of wall spheres)");
  if (wall_cols(p) < 3)
    drum.out_of_range("wall_diameter", fmt(p.wall_diameter),
                      "wall_diameter <= 2 pi radius / 2.5 = " + fmt(2 * kPi * p.radius / 2.5) +
                          " (at least 3 wall spheres around the drum)");
  if (!(p.radius > p.wall_diameter / 2 + kBulkRadius))
    drum.out_of_range("radius", fmt(p.radius),
                      "radius > wall_diameter/2 + 0.5 = " + fmt(p.wall_diameter / 2 + kBulkRadius) +
                          " (room for a particle of diameter 1 inside the wall)");
}

}  // namespace

Species make_spheroid(const std::string& name, double radius, double aspect_ratio, double density,
                      bool fixed) {
  Species s;
  s.name = name;
  s.shape = Shape::Spheroid;
  const ShapeDesc e = spheroid_from_aspect_ratio(aspect_ratio);  // volume of a d = 1 sphere
  s.semi_axes = 2.0 * radius * Vec3(e.a, e.b, e.c);
  s.radius = s.semi_axes.maxCoeff();
  s.density = density;
  const Vec3& ax = s.semi_axes;
  s.mass = density * kPi * (4.0 / 3.0) * (ax.x() * ax.y() * ax.z());
  s.inertia_body = 0.2 * s.mass * Vec3(ax.y() * ax.y() + ax.z() * ax.z(), ax.x() * ax.x() + ax.z() * ax.z(),
                                       ax.x() * ax.x() + ax.y() * ax.y());
  s.inertia = 0.0;
  s.fixed = fixed;
  return s;
}

Species make_sphere(const std::string& name, double radius, double density, bool fixed) {
  Species s;
  s.name = name;
  s.shape = Shape::Sphere;
  s.radius = radius;
  s.density = density;
  // density * pi first: with the default density 6/pi a d = 1 sphere gets mass exactly 1.
  s.mass = density * kPi * (4.0 / 3.0) * (radius * radius * radius);
  s.inertia = 0.4 * s.mass * radius * radius;
  s.fixed = fixed;
  return s;
}

DrumParams read_drum(const Reader& drum, const Reader& fill) {
  DrumParams p;
  constexpr std::int64_t kMaxCount = INT_MAX;
  p.radius = drum.real("radius", 15.0, positive());
  p.depth = drum.real("depth", 6.0, positive());
  p.wall_diameter = drum.real("wall_diameter", 0.5, positive());
  p.froude = drum.real("froude", 0.01, Range{0.0, 1.0, true, true, {}, {}});
  p.aspect_ratio = drum.real("aspect_ratio", 1.0, closed(0.1, 4.0));
  p.n_spheres = drum.integer("n_spheres", 1000, 0, kMaxCount);
  p.n_spheroids = drum.integer("n_spheroids", 1000, 0, kMaxCount);
  p.rotations = drum.real("rotations", 10.0, non_negative());
  p.output_rotations = drum.real("output_rotations", 1.5, positive());
  p.contacts_rotations = drum.real("contacts_rotations", p.output_rotations,
                                   Range{0.0, p.output_rotations, true, false, {},
                                         "output_rotations = " + fmt(p.output_rotations)});
  p.tracks_rotations = drum.real("tracks_rotations", 5.0, positive());
  p.particle_density = drum.real("particle_density", kDefaultDensity, positive());
  check_drum_geometry(drum, p);

  p.settle_min_time = fill.real("settle_min_time", 10.0, non_negative());
  Range max_range{p.settle_min_time, kInf, p.settle_min_time == 0.0, false,
                  p.settle_min_time > 0.0 ? "settle_min_time = " + fmt(p.settle_min_time) : "", {}};
  p.settle_max_time = fill.real("settle_max_time", 300.0, max_range);
  p.settle_ke = fill.real("settle_ke", 1e-4, positive());
  return p;
}

void build_drum(const DrumParams& p, Model& m, State& initial) {
  const double w = p.wall_diameter;
  m.species = {make_sphere("spheres", kBulkRadius, p.particle_density, false),
               p.aspect_ratio == 1.0
                   ? make_sphere("spheroids", kBulkRadius, p.particle_density, false)
                   : make_spheroid("spheroids", kBulkRadius, p.aspect_ratio, p.particle_density, false),
               make_sphere("wall", w / 2, p.particle_density, true)};

  m.domain.lo = Vec3(-p.radius - w, 0.0, -p.radius - w);
  m.domain.hi = Vec3(p.radius + w, p.depth, p.radius + w);
  m.domain.periodic = {false, true, false};
  m.drum_radius = p.radius;

  m.wall.centre = Vec3::Zero();
  m.wall.omega = std::sqrt(p.froude * m.gravity.norm() / p.radius);
  const double turn = 2.0 * kPi / m.wall.omega;

  Schedule& s = m.schedule;
  s.insert_count = {static_cast<int>(p.n_spheres), static_cast<int>(p.n_spheroids), 0};
  s.insert_speed = 0.0;
  s.settle_min_time = p.settle_min_time;
  s.settle_max_time = p.settle_max_time;
  s.settle_ke = p.settle_ke;
  s.run_time = (p.rotations + p.output_rotations) * turn;
  // Every stream's window is the last turns of the run.
  m.output.start = p.rotations * turn;
  m.output.contacts_start = (p.rotations + p.output_rotations - p.contacts_rotations) * turn;
  // (tracks over the whole run stage when tracks_rotations is longer)
  m.output.tracks_start = std::max(0.0, p.rotations + p.output_rotations - p.tracks_rotations) * turn;
  m.output.end = s.run_time;

  const int rows = wall_rows(p), cols = wall_cols(p);
  const double dy = p.depth / rows;
  initial.resize(rows * cols);
  initial.n_bulk = 0;
  for (int k = 0; k < rows; ++k) {
    for (int c = 0; c < cols; ++c) {
      const int i = k * cols + c;
      const double theta = 2.0 * kPi * c / cols;
      initial.species[i] = 2;
      initial.x[i] = Vec3(p.radius * std::cos(theta), (k + 0.5) * dy, p.radius * std::sin(theta));
      initial.x_ref[i] = initial.x[i];
    }
  }
}

void write_drum(const DrumParams& p, Writer& w) {
  w.section("drum");
  w.key("radius", p.radius);
  w.key("depth", p.depth);
  w.key("wall_diameter", p.wall_diameter);
  w.key("froude", p.froude);
  w.key("aspect_ratio", p.aspect_ratio);
  w.key("n_spheres", p.n_spheres);
  w.key("n_spheroids", p.n_spheroids);
  w.key("rotations", p.rotations);
  w.key("output_rotations", p.output_rotations);
  w.key("contacts_rotations", p.contacts_rotations);
  w.key("tracks_rotations", p.tracks_rotations);
  w.key("particle_density", p.particle_density);
  w.section("fill");
  w.key("settle_min_time", p.settle_min_time);
  w.key("settle_max_time", p.settle_max_time);
  w.key("settle_ke", p.settle_ke);
}

}  // namespace tumbler::scene_detail

namespace tumbler {

// Keys left out here take their defaults, which are derived from other keys (see docs/scene.md);
// writing them as literals would differ from the derived values in the last bits.
std::string builtin_drum_toml() {
  return R"toml(# The paper's drum ("Shape matters", design.md §2): the built-in default scene.
# Units: sphere diameter d = 1, sphere mass m = 1, gravity g = 1. Every key is listed in
# docs/scene.md; the commented-out keys show the defaults derived from other keys.
kind = "drum"
seed = 1

[contact]
restitution = 0.1            # e of a collision between two bulk particles
collision_time = 0.05        # t_c of a collision between two bulk particles
friction = 0.5               # Coulomb coefficient, bulk-bulk
# wall_friction = 0.5        # bulk-wall; default: = friction
tangential_stiffness = 0.2857142857142857   # k_t / k_n = 2/7
tangential_damping = 0.2857142857142857     # gamma_t / gamma_n = 2/7
# reference_mass = 1.0       # default: mass of the first bulk species (the spheres)
solver_tolerance = 1e-8      # spheroid-spheroid Newton: step / bounding radius at convergence
solver_max_iterations = 40   # Newton iterations before the bracketed fallback

[time]
# dt = 0.001                 # default: collision_time / 50
skin = 0.1                   # Verlet-list skin
rebuild = "half_skin"        # list rebuilt when a particle moved skin/2 ("two_largest": two moves add to skin)

[gravity]
g = [0.0, 0.0, -1.0]

[output]
interval = 0.03              # time between particle frames
contacts = true
# contacts_interval = 0.03   # time between contact frames (a multiple of interval); default: = interval
# tracks_interval = 0.06     # time between track frames (positions only; 0: none); default: 2 * interval
precision = "fixed"          # "double", "single" or "fixed" (values rounded to `decimals` places)
decimals = 2
checkpoint_interval = 600.0  # wall-clock seconds
progress_interval = 5.0      # wall-clock seconds

[drum]
radius = 15.0
depth = 6.0                  # along the axis y, periodic
wall_diameter = 0.5
froude = 0.01                # omega^2 R / g
aspect_ratio = 1.0           # spheroid a/b (symmetry axis / cross axis), 0.1 to 4; 1 = spheres
n_spheres = 1000
n_spheroids = 1000
rotations = 10.0             # turns before particle output starts
output_rotations = 1.5       # turns with particle frames (the last ones)
# contacts_rotations = 1.5   # turns with contact frames; default: = output_rotations
tracks_rotations = 5.0       # turns with track frames (at most the whole run stage)
particle_density = 1.909859317102744   # 6/pi: a sphere of diameter 1 has mass 1

[fill]
settle_min_time = 10.0
settle_max_time = 300.0
settle_ke = 1e-4             # kinetic energy per bulk particle (m g d) that ends settling
)toml";
}

}  // namespace tumbler
