// Coarse-grained fields of synthetic trajectories with known answers: integrals of density,
// momentum and contact stress (mass, total momentum, virial), partial fields summing to the
// bulk fields of the same particles taken as one constituent, kinetic stress of uniform motion
// and of a prescribed velocity distribution, frictionless (central) contacts.
#include "coarse_grain.hpp"
#include "synthetic.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace {

using namespace tumbler::cg;
using cgtest::Contact;
using cgtest::Frame;
using cgtest::Scene;
using cgtest::V3;

long double grid_sum(const std::vector<double>& f, std::size_t comps, std::size_t c) {
  long double s = 0;
  for (std::size_t k = c; k < f.size(); k += comps) s += f[k];
  return s;
}

// Six particles (two species) within 0.2 of the origin in x–z, their kernels (c = 1) inside
// the grid [-1.25, 1.25]²; one more far away (x = 4) whose kernel lies outside the grid.
struct Cloud {
  Scene scene;
  std::vector<Frame> frames;
};

Cloud cloud(int nframes, bool contacts) {
  Cloud c;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-0.2, 0.2), y(1.2, 1.8), vel(-1.0, 1.0);
  const int n = 7;
  for (int p = 0; p < n; ++p) {
    c.scene.bulk_species.push_back(p % 2);
    c.scene.bulk_mass.push_back(0.5 + 0.25 * p);
  }
  for (int f = 0; f < nframes; ++f) {
    Frame fr;
    fr.time = 0.01 * f;
    for (int p = 0; p < n; ++p) {
      fr.x.push_back(p == n - 1 ? V3{4.0, y(rng), 0.3} : V3{u(rng), y(rng), u(rng)});
      fr.v.push_back(V3{vel(rng), vel(rng), vel(rng)});
    }
    if (contacts) {
      // Pairs (0,1) different species, (0,2) same species, (3, wall) with a non-central force.
      for (auto [i, j] : {std::pair{0, 1}, std::pair{0, 2}, std::pair{1, 3}}) {
        Contact ct;
        ct.i = i;
        ct.j = j;
        for (int a = 0; a < 3; ++a) ct.point[a] = 0.5 * (fr.x[i][a] + fr.x[j][a]);
        ct.force = V3{vel(rng), vel(rng), vel(rng)};
        fr.contacts.push_back(ct);
      }
      Contact w;
      w.i = 3;
      w.j = n;  // a wall particle id
      w.point = V3{fr.x[3][0] + 0.03, fr.x[3][1], fr.x[3][2] - 0.04};
      w.force = V3{0.3, -0.2, 0.9};
      fr.contacts.push_back(w);
    }
    c.frames.push_back(fr);
  }
  c.scene.n_fixed = 1;
  return c;
}

Options fine_grid(std::vector<std::string> fields) {
  Options o;
  o.nx = o.nz = 1000;  // spacing c/400: the grid sum of the Lucy kernel is exact to ~3e-13
  o.x_min = o.z_min = -1.25;
  o.x_max = o.z_max = 1.25;
  o.fields = std::move(fields);
  o.fields_given = true;
  return o;
}

TEST(Fields, DensityAndMomentumIntegralsAreMassAndMomentum) {
  const std::string dir = cgtest::temp_dir("integrals");
  Cloud c = cloud(3, false);
  cgtest::write_trajectory(dir + "/t.h5", c.scene, c.frames);
  RunResult r = coarse_grain(dir + "/t.h5", fine_grid({"density", "momentum"}), 1, false);
  ASSERT_EQ(r.frames, 3);
  const double area = r.grid.dx * r.grid.dz, L = c.scene.edges[1];
  for (int species = -1; species < 2; ++species) {
    long double mass = 0, mom[3] = {0, 0, 0};
    for (const Frame& f : c.frames)
      for (std::size_t p = 0; p + 1 < f.x.size(); ++p)  // the last particle's kernel is outside
        if (species < 0 || c.scene.bulk_species[p] == species) {
          mass += c.scene.bulk_mass[p] / 3.0L;
          for (int a = 0; a < 3; ++a) mom[a] += c.scene.bulk_mass[p] * f.v[p][a] / 3.0L;
        }
    const std::string g = species < 0 ? "bulk" : c.scene.species[species];
    const auto& F = r.total.data.at(g);
    EXPECT_NEAR(static_cast<double>(grid_sum(F.at("density"), 1, 0) * area * L / mass), 1.0, 1e-12) << g;
    for (int a = 0; a < 3; ++a)
      EXPECT_NEAR(static_cast<double>(grid_sum(F.at("momentum"), 3, a) * area * L), static_cast<double>(mom[a]),
                  1e-12 * std::abs(static_cast<double>(mass)))
          << g << " component " << a;
  }
}

TEST(Fields, ThreeDimensionalPeriodicBoxConservesMassMomentumAndVirial) {
  // Full 3D on a fully periodic box 2.5³ (c = 1 > half the box: every particle meets several of
  // its images): the grid sums over the box are the total mass, momentum and contact virial.
  // Grid spacing c/32: the lattice-sum error of the Lucy kernel is ~3e-8 there.
  const std::string dir = cgtest::temp_dir("periodic3d");
  Scene sc;
  sc.lo = V3{0, 0, 0};
  sc.edges = V3{2.5, 2.5, 2.5};
  sc.periodic = {true, true, true};
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> pos(0.0, 2.5), vel(-1.0, 1.0);
  std::vector<Frame> frames(2);
  for (int p = 0; p < 6; ++p) {
    sc.bulk_species.push_back(p % 2);
    sc.bulk_mass.push_back(1.0 + 0.1 * p);
  }
  for (Frame& f : frames)
    for (int p = 0; p < 6; ++p) {
      f.x.push_back(V3{pos(rng), pos(rng), pos(rng)});
      f.v.push_back(V3{vel(rng), vel(rng), vel(rng)});
    }
  // A contact across the periodic boundary: i near x = 0, j's nearest image beyond x = 0.
  for (Frame& f : frames) {
    f.x[0] = V3{0.2, 1.0, 1.2};
    f.x[1] = V3{2.4, 1.1, 1.3};  // image at x = −0.1
    Contact ct;
    ct.i = 0;
    ct.j = 1;
    ct.point = V3{0.05, 1.05, 1.25};
    ct.force = V3{0.7, -0.1, 0.2};
    f.contacts.push_back(ct);
  }
  sc.n_fixed = 0;
  cgtest::write_trajectory(dir + "/t.h5", sc, frames);
  Options o;
  o.xyz = true;
  o.nx = o.nz = 80;
  o.ny = 80;
  o.fields = {"density", "momentum", "contact_stress"};
  o.fields_given = true;
  RunResult r = coarse_grain(dir + "/t.h5", o, 2, false);
  const double cell = r.grid.dx * r.grid.dy * r.grid.dz;
  long double mass = 0, mom[3] = {0, 0, 0};
  for (const Frame& f : frames)
    for (int p = 0; p < 6; ++p) {
      mass += sc.bulk_mass[p] / 2.0L;
      for (int a = 0; a < 3; ++a) mom[a] += sc.bulk_mass[p] * f.v[p][a] / 2.0L;
    }
  const auto& F = r.total.data.at("bulk");
  EXPECT_NEAR(static_cast<double>(grid_sum(F.at("density"), 1, 0) * cell / mass), 1.0, 1e-7);
  for (int a = 0; a < 3; ++a)
    EXPECT_NEAR(static_cast<double>(grid_sum(F.at("momentum"), 3, a) * cell), static_cast<double>(mom[a]), 1e-7);
  // Virial of the contact: F ⊗ (x_i − x_j) with x_j the image nearest x_i (x_j − x_i = (−0.3, 0.1, 0.1)).
  const double d[3] = {-0.3, 0.1, 0.1}, f[3] = {0.7, -0.1, 0.2};
  const auto& cs = F.at("contact_stress");
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      EXPECT_NEAR(static_cast<double>(grid_sum(cs, 9, 3 * a + b) * cell), -f[a] * d[b], 1e-7) << a << b;
}

TEST(Fields, ContactStressIntegralIsTheVirial) {
  // ∫σ^c dA · L = −Σ f ⊗ b over the branches (each line integral of the kernel integrates to 1).
  const std::string dir = cgtest::temp_dir("virial");
  Cloud c = cloud(2, true);
  cgtest::write_trajectory(dir + "/t.h5", c.scene, c.frames);
  RunResult r = coarse_grain(dir + "/t.h5", fine_grid({"contact_stress"}), 1, false);
  const double area = r.grid.dx * r.grid.dz, L = c.scene.edges[1];
  long double virial[9] = {};
  for (const Frame& f : c.frames)
    for (const Contact& ct : f.contacts) {
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
          virial[3 * a + b] -= ct.force[a] * (ct.point[b] - f.x[ct.i][b]) / 2.0L;
          if (ct.j < 7) virial[3 * a + b] += ct.force[a] * (ct.point[b] - f.x[ct.j][b]) / 2.0L;
        }
    }
  const auto& cs = r.total.data.at("bulk").at("contact_stress");
  for (int m = 0; m < 9; ++m)
    EXPECT_NEAR(static_cast<double>(grid_sum(cs, 9, m) * area * L), static_cast<double>(virial[m]), 1e-12) << m;
}

TEST(Fields, PartialFieldsSumToTheBulkOfOneConstituent) {
  // The same particles as one species: its fields must equal the sum of the two partial ones
  // (the contact of two species is split at the contact point, that of one species is not).
  const std::string dir = cgtest::temp_dir("partial");
  Cloud c = cloud(4, true);
  cgtest::write_trajectory(dir + "/two.h5", c.scene, c.frames);
  Scene one = c.scene;
  for (int& s : one.bulk_species) s = 0;
  cgtest::write_trajectory(dir + "/one.h5", one, c.frames);
  Options o;
  o.nx = o.nz = 40;
  o.x_min = o.z_min = -1.5;
  o.x_max = o.z_max = 1.5;
  o.fields = {"density", "momentum", "kinetic_stress", "contact_stress"};
  o.fields_given = true;
  RunResult two = coarse_grain(dir + "/two.h5", o, 2, false), ref = coarse_grain(dir + "/one.h5", o, 1, false);
  for (const char* name : {"density", "momentum", "kinetic_stress", "contact_stress"}) {
    const auto& a = two.total.data.at("spheres").at(name);
    const auto& b = two.total.data.at("spheroids").at(name);
    const auto& bulk = two.total.data.at("bulk").at(name);
    const auto& single = ref.total.data.at("spheres").at(name);
    double scale = 0;
    for (double x : single) scale = std::max(scale, std::abs(x));
    ASSERT_GT(scale, 0.0) << name;
    for (std::size_t k = 0; k < a.size(); ++k) {
      ASSERT_NEAR(a[k] + b[k], single[k], 1e-12 * scale) << name << " at " << k;
      ASSERT_NEAR(bulk[k], single[k], 1e-12 * scale) << name << " at " << k;
    }
  }
}

// Particles on a lattice in x–z that keep their positions; velocities per frame.
Cloud lattice(int nframes, const std::function<V3(int, int)>& velocity) {
  Cloud c;
  for (int i = 0; i < 5; ++i)
    for (int k = 0; k < 5; ++k) {
      c.scene.bulk_species.push_back((i + k) % 2);
      c.scene.bulk_mass.push_back(1.0);
    }
  for (int f = 0; f < nframes; ++f) {
    Frame fr;
    fr.time = 0.1 * f;
    for (int p = 0; p < 25; ++p) {
      fr.x.push_back(V3{-1.0 + 0.5 * (p / 5), 1.5, -1.0 + 0.5 * (p % 5)});
      fr.v.push_back(velocity(f, p));
    }
    c.frames.push_back(fr);
  }
  return c;
}

Options small_grid() {
  Options o;
  o.nx = o.nz = 30;
  o.x_min = o.z_min = -3;
  o.x_max = o.z_max = 3;
  o.fields = {"density", "velocity", "kinetic_stress"};
  o.fields_given = true;
  return o;
}

TEST(Fields, UniformMotionHasNoKineticStress) {
  const std::string dir = cgtest::temp_dir("uniform");
  Cloud c = lattice(3, [](int, int) { return V3{0.7, -0.2, 1.3}; });
  cgtest::write_trajectory(dir + "/t.h5", c.scene, c.frames);
  RunResult r = coarse_grain(dir + "/t.h5", small_grid(), 1, false);
  const auto& rho = r.total.data.at("bulk").at("density");
  const auto& u = r.total.data.at("bulk").at("velocity");
  const auto& sk = r.total.data.at("bulk").at("kinetic_stress");
  std::size_t inside = 0;
  for (std::size_t k = 0; k < rho.size(); ++k) {
    if (!(rho[k] > 0)) continue;
    ++inside;
    EXPECT_NEAR(u[3 * k], 0.7, 1e-12);
    EXPECT_NEAR(u[3 * k + 2], 1.3, 1e-12);
    for (int m = 0; m < 9; ++m) ASSERT_NEAR(sk[9 * k + m], 0.0, 1e-12 * rho[k] * 4.0) << k;
  }
  EXPECT_GT(inside, 100u);
}

TEST(Fields, PrescribedVelocityDistributionGivesItsKineticStress) {
  // v = U + a (cos θ_f, 0, sin θ_f), θ_f = 2π f/4, at fixed positions: the time-averaged mean is
  // U everywhere and σ^k = ρ a²/2 (xx and zz), 0 elsewhere; each constituent likewise.
  const double a = 0.4;
  const V3 U{0.3, 0.0, -0.1};
  const std::string dir = cgtest::temp_dir("distribution");
  Cloud c = lattice(4, [&](int f, int) {
    const double th = 2 * 3.141592653589793 * f / 4;
    return V3{U[0] + a * std::cos(th), 0.0, U[2] + a * std::sin(th)};
  });
  cgtest::write_trajectory(dir + "/t.h5", c.scene, c.frames);
  RunResult r = coarse_grain(dir + "/t.h5", small_grid(), 1, false);
  for (const char* g : {"bulk", "spheres", "spheroids"}) {
    const auto& rho = r.total.data.at(g).at("density");
    const auto& sk = r.total.data.at(g).at("kinetic_stress");
    for (std::size_t k = 0; k < rho.size(); ++k) {
      const double e = rho[k] * a * a / 2;
      const double want[9] = {e, 0, 0, 0, 0, 0, 0, 0, e};
      for (int m = 0; m < 9; ++m) ASSERT_NEAR(sk[9 * k + m], want[m], 1e-12 * (1 + rho[k])) << g << " " << k << " " << m;
    }
  }
}

TEST(Fields, CentralContactsGiveASymmetricContactStress) {
  // Frictionless spheres: force along the line of centres, contact point on it.
  const std::string dir = cgtest::temp_dir("central");
  Cloud c = cloud(2, true);
  for (Frame& f : c.frames)
    for (Contact& ct : f.contacts) {
      if (ct.j >= 7) continue;
      V3 d;
      for (int a = 0; a < 3; ++a) d[a] = f.x[ct.j][a] - f.x[ct.i][a];
      for (int a = 0; a < 3; ++a) ct.force[a] = -0.8 * d[a];
      for (int a = 0; a < 3; ++a) ct.point[a] = f.x[ct.i][a] + 0.4 * d[a];
    }
  for (Frame& f : c.frames) f.contacts.pop_back();  // no wall contact
  cgtest::write_trajectory(dir + "/t.h5", c.scene, c.frames);
  Options o = small_grid();
  o.fields = {"contact_stress"};
  RunResult r = coarse_grain(dir + "/t.h5", o, 1, false);
  double mx = 0;
  for (const char* g : {"bulk", "spheres", "spheroids"}) {
    const auto& cs = r.total.data.at(g).at("contact_stress");
    for (std::size_t k = 0; k < cs.size(); k += 9) {
      mx = std::max(mx, std::abs(cs[k]));
      for (auto [p, q] : {std::pair{1, 3}, std::pair{2, 6}, std::pair{5, 7}})
        ASSERT_NEAR(cs[k + p], cs[k + q], 1e-13) << g << " " << k;
    }
  }
  EXPECT_GT(mx, 0.01);
}

TEST(Fields, OnlyCompleteFramesAreRead) {
  // Rule 1: a per-frame dataset one entry short limits the frames; rule 2: a last frame whose
  // chunk is not indexed (it would read as zeros) is not counted. docs/trajectory-format.md.
  for (int rule : {1, 2}) {
    const std::string dir = cgtest::temp_dir("complete" + std::to_string(rule));
    Cloud c = cloud(5, false);
    if (rule == 1) c.scene.short_contact_time = 1;
    if (rule == 2) c.scene.unindexed_last_frame = true;
    cgtest::write_trajectory(dir + "/t.h5", c.scene, c.frames);
    Options o = small_grid();
    o.fields = {"density"};
    RunResult r = coarse_grain(dir + "/t.h5", o, 1, false);
    EXPECT_EQ(r.frames, 4) << "rule " << rule;
    EXPECT_NEAR(r.total.t_last, c.frames[3].time, 1e-15) << "rule " << rule;
  }
}

TEST(Fields, StrideReadsEveryNthFrame) {
  // stride = 2 over five frames (with contacts) equals the file of frames 0, 2, 4 alone.
  const std::string dir = cgtest::temp_dir("stride");
  Cloud c = cloud(5, true);
  cgtest::write_trajectory(dir + "/all.h5", c.scene, c.frames);
  cgtest::write_trajectory(dir + "/even.h5", c.scene, {c.frames[0], c.frames[2], c.frames[4]});
  Options o = small_grid();
  o.fields = {"density", "kinetic_stress", "contact_stress"};
  Options strided = o;
  strided.stride = 2;
  RunResult a = coarse_grain(dir + "/all.h5", strided, 2, false), b = coarse_grain(dir + "/even.h5", o, 2, false);
  ASSERT_EQ(a.frames, 3);
  for (const char* name : {"density", "kinetic_stress", "contact_stress"}) {
    const auto& x = a.total.data.at("bulk").at(name);
    const auto& y = b.total.data.at("bulk").at(name);
    ASSERT_EQ(x.size(), y.size());
    for (std::size_t k = 0; k < x.size(); ++k) ASSERT_EQ(x[k], y[k]) << name << " " << k;
  }
}

}  // namespace
