// A static bed simulated by tumbler-sim: spheres poured onto a floor of fixed spheres in a box
// periodic in x and y, settled, then coarse-grained. Away from the floor and the free surface
// the vertical normal stress must carry the weight above: σ_zz(z) = ∫_z^∞ ρ g dz (within 2 %).
// The same bed without friction must give a symmetric contact stress (central forces).
#include "coarse_grain.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

namespace {

using namespace tumbler::cg;

std::string make_scene(const std::string& dir, double friction) {
  const std::string path = dir + "/bed.toml";
  std::ofstream s(path);
  // Values as computed (precision "double"): the symmetry checked below is exact only for them.
  s << "kind = \"box\"\nseed = 3\n\n[contact]\nfriction = " << friction << "\n\n[output]\ninterval = 0.1\nprecision = \"double\"\n\n"
    << "[box]\nlo = [0.0, 0.0, 0.0]\nhi = [6.0, 6.0, 20.0]\nperiodic = [true, true, false]\n"
    << "end_time = 40.0\noutput_start = 30.0\n\n"
    << "[[species]]\nname = \"spheres\"\nradius = 0.5\n\n"
    << "[[species]]\nname = \"floor\"\nradius = 0.5\nfixed = true\n\n"
    << "[[insert]]\nspecies = \"spheres\"\ncount = 250\n\n";
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 6; ++j)
      s << "[[particles]]\nspecies = \"floor\"\nposition = [" << i + 0.5 << ", " << j + 0.5 << ", 0.0]\n";
  return path;
}

std::string simulate(const std::string& name, double friction) {
  const std::string dir = std::string(TUMBLER_BINARY_DIR) + "/tests/cgtool/tmp/" + name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string scene = make_scene(dir, friction);
  const std::string cmd = std::string(TUMBLER_BINARY_DIR) + "/simulator/tumbler-sim -q -j 1 -s " + scene + " -o " +
                          dir + "/run > " + dir + "/sim.log 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  return dir + "/run/trajectory.h5";
}

Options bed_options() {
  Options o;
  o.nx = 12;
  o.nz = 100;
  o.z_min = 0.0;
  o.z_max = 10.0;
  o.fields = {"density", "kinetic_stress", "contact_stress"};
  o.fields_given = true;
  return o;
}

// x-average of a field component.
std::vector<double> profile(const RunResult& r, const std::string& name, int comps, int comp) {
  const auto& f = r.total.data.at("bulk").at(name);
  std::vector<double> p(r.grid.nz, 0.0);
  for (int k = 0; k < r.grid.nz; ++k)
    for (int i = 0; i < r.grid.nx; ++i) p[k] += f[comps * r.grid.index(i, 0, k) + comp] / r.grid.nx;
  return p;
}

TEST(StaticBed, VerticalStressCarriesTheWeightAbove) {
  RunResult r = coarse_grain(simulate("bed", 0.5), bed_options(), 2, false);
  ASSERT_GE(r.frames, 90);
  const std::vector<double> rho = profile(r, "density", 1, 0);
  const std::vector<double> szz_c = profile(r, "contact_stress", 9, 8), szz_k = profile(r, "kinetic_stress", 9, 8);
  const double g = 1.0, dz = r.grid.dz;
  // Weight per area above z_k: trapezoid rule from the top of the grid (ρ = 0 up there).
  std::vector<double> W(r.grid.nz, 0.0);
  for (int k = r.grid.nz - 2; k >= 0; --k) W[k] = W[k + 1] + 0.5 * (rho[k] + rho[k + 1]) * g * dz;
  // Free surface: the highest z with ρ above half the bed density (ρ at z = 3).
  double bed = rho[30], surface = 0;
  for (int k = 0; k < r.grid.nz; ++k)
    if (rho[k] > 0.5 * bed) surface = r.grid.z(k);
  ASSERT_GT(surface, 5.0);
  int checked = 0;
  double worst = 0;
  for (int k = 0; k < r.grid.nz; ++k) {
    const double z = r.grid.z(k);
    if (z < 2.0 || z > surface - 2.0) continue;
    const double s = szz_c[k] + szz_k[k];
    EXPECT_NEAR(s / W[k], 1.0, 0.02) << "z = " << z << " sigma_zz = " << s << " weight above = " << W[k];
    worst = std::max(worst, std::abs(s / W[k] - 1.0));
    ++checked;
  }
  EXPECT_GE(checked, 10);
  std::printf("static bed: %d levels in [2, %.2f], largest |sigma_zz / weight - 1| = %.4f\n", checked,
              surface - 2.0, worst);
}

TEST(StaticBed, FrictionlessContactStressIsSymmetric) {
  RunResult r = coarse_grain(simulate("bed_frictionless", 0.0), bed_options(), 1, false);
  const auto& cs = r.total.data.at("bulk").at("contact_stress");
  double mx = 0, asym = 0;
  for (std::size_t k = 0; k < cs.size(); k += 9) {
    for (int m = 0; m < 9; ++m) mx = std::max(mx, std::abs(cs[k + m]));
    for (auto [p, q] : {std::pair{1, 3}, std::pair{2, 6}, std::pair{5, 7}}) asym = std::max(asym, std::abs(cs[k + p] - cs[k + q]));
  }
  EXPECT_GT(mx, 1.0);
  EXPECT_LT(asym, 1e-9 * mx);
}

}  // namespace
