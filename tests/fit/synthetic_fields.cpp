// Writer of synthetic fields files (synthetic_fields.hpp).
#include "synthetic_fields.hpp"

#include "h5file.hpp"

#include <cmath>
#include <random>

namespace tumbler::fit::testing {

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Block {  // the measured side of one block (or of the window)
  std::vector<double> y_s, y_e;
};

// The bed: a half-filled disc under a surface tilted by 25°, the flowing layer the top 4 d of it.
struct Bed {
  std::vector<double> x, z, phi_s, w_s, w_e, dens, u;
  SyntheticTruth t;
};

Bed make_bed(const SyntheticSpec& sp) {
  const std::size_t n = static_cast<std::size_t>(sp.nx) * sp.nz;
  Bed bed;
  auto& [x, z, phi_s, w_s, w_e, dens, u, t] = bed;
  x.resize(sp.nx);
  z.resize(sp.nz);
  for (int i = 0; i < sp.nx; ++i) x[i] = -sp.half_width + (i + 0.5) * 2 * sp.half_width / sp.nx;
  for (int k = 0; k < sp.nz; ++k) z[k] = -sp.half_width + (k + 0.5) * 2 * sp.half_width / sp.nz;
  const double R = sp.half_width, tilt = 25.0 * kPi / 180.0, layer = 4.0, rho = 0.6;
  const double tx = std::cos(tilt), tz = -std::sin(tilt);  // downslope tangent

  t.flowing.assign(n, 0);
  t.x_s.assign(n, 0.0);
  t.phi_s.assign(n, NAN);
  t.speed.assign(n, NAN);
  phi_s.assign(n, NAN), w_s.assign(n, NAN), w_e.assign(n, NAN), dens.assign(n, 0.0), u.assign(3 * n, NAN);
  for (int k = 0; k < sp.nz; ++k)
    for (int i = 0; i < sp.nx; ++i) {
      const std::size_t p = static_cast<std::size_t>(k) * sp.nx + i;
      const double depth = -(x[i] * std::sin(tilt) + z[k] * std::cos(tilt));  // below the surface line
      if (std::hypot(x[i], z[k]) > R || depth < 0) continue;                 // outside the bed
      dens[p] = rho;
      phi_s[p] = 0.5 + 0.3 * std::sin(0.37 * x[i] + 0.21 * z[k]);
      w_s[p] = 0.05 * std::cos(0.29 * x[i] - 0.43 * z[k]) + 0.01;
      w_e[p] = -phi_s[p] * w_s[p] / (1.0 - phi_s[p]);
      const bool flowing = depth < layer && std::hypot(x[i], z[k]) < 0.9 * R;
      const double speed = flowing ? 0.5 * (1.0 - depth / layer) + 0.05 : 0.1 * std::hypot(x[i], z[k]) / R + 0.01;
      u[3 * p] = speed * tx, u[3 * p + 1] = 0.0, u[3 * p + 2] = speed * tz;
      t.phi_s[p] = phi_s[p];
      t.speed[p] = speed;
      if (flowing) {
        if (t.layer_points == 0) t.first_layer_point = p;
        t.flowing[p] = 1;
        t.x_s[p] = phi_s[p] * w_s[p];
        t.sum_x2 += t.x_s[p] * t.x_s[p];
        ++t.layer_points;
      }
    }
  return bed;
}

// Measured side per block: y^s = c x^s + ε, y^e = −y^s (or c x^e + independent ε).
std::vector<Block> make_blocks(const SyntheticSpec& sp, const Bed& bed) {
  const std::size_t n = bed.dens.size();
  std::mt19937_64 rng(sp.seed);
  std::normal_distribution<double> gauss(0.0, sp.noise);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const int nb = std::max(sp.blocks, 1);
  std::vector<Block> blocks(nb);
  for (Block& b : blocks) {
    b.y_s.assign(n, NAN);
    b.y_e.assign(n, NAN);
    for (std::size_t p = 0; p < n; ++p) {
      if (bed.dens[p] == 0.0) continue;
      const double xs = bed.phi_s[p] * bed.w_s[p];
      double e = gauss(rng);
      if (sp.outlier_fraction > 0 && unit(rng) < sp.outlier_fraction) e += xs >= 0 ? sp.outlier_size : -sp.outlier_size;
      b.y_s[p] = sp.c * xs + e;
      b.y_e[p] = sp.independent_noise ? -sp.c * xs + gauss(rng) : -b.y_s[p];
    }
  }
  return blocks;
}

}  // namespace

SyntheticTruth write_synthetic_fields(const std::string& path, const SyntheticSpec& sp) {
  const Bed bed = make_bed(sp);
  const auto& [x, z, phi_s, w_s, w_e, dens, u, t] = bed;
  const std::size_t n = dens.size();
  const double rho = 0.6;
  const std::vector<Block> blocks = make_blocks(sp, bed);
  const double nb = static_cast<double>(blocks.size());
  Block win{std::vector<double>(n, 0.0), std::vector<double>(n, 0.0)};
  for (const Block& b : blocks)
    for (std::size_t p = 0; p < n; ++p) win.y_s[p] += b.y_s[p] / nb, win.y_e[p] += b.y_e[p] / nb;

  h5file::File f = h5file::File::create(path);
  f.set_attr("/", "format_version",
             std::vector<std::int32_t>{sp.defect == Defect::FormatMajor2 ? 2 : 1, sp.format_minor});
  f.set_attr("/", "creator", std::string("synthetic (tests/fit)"));
  f.write("/grid/x", x, {x.size()});
  f.write("/grid/z", z, {z.size()});
  f.set_attr("/grid", "coordinates", std::string("xz"));
  const std::vector<hsize_t> S{static_cast<hsize_t>(sp.nz), static_cast<hsize_t>(sp.nx)}, V{S[0], S[1], 3};
  std::vector<std::int32_t> flowing(t.flowing.begin(), t.flowing.end());
  if (sp.defect == Defect::NoFlowingLayer) flowing.assign(n, 0);
  f.write("/fields/bulk/flowing", flowing, S);
  f.write("/fields/bulk/density", dens, S);
  f.write("/fields/bulk/velocity", u, V);

  // block: −1 for the window's fields.
  auto write_constituent = [&](const std::string& g, bool spheres, const Block& b, int block) {
    const bool full = block < 0;
    std::vector<double> phi(n, NAN), w(n, NAN), pk(n, NAN), pg(n, NAN), rv(n, 0.0), vel(3 * n, NAN);
    for (std::size_t p = 0; p < n; ++p) {
      if (dens[p] == 0.0) continue;
      phi[p] = spheres ? phi_s[p] : 1.0 - phi_s[p];
      w[p] = spheres ? w_s[p] : w_e[p];
      const double y = spheres ? b.y_s[p] : b.y_e[p];
      pk[p] = 0.3 * y, pg[p] = 0.7 * y;
      rv[p] = rho * phi[p];
      const double speed = std::hypot(u[3 * p], u[3 * p + 2]);
      const double nx = u[3 * p + 2] / speed, nz = -u[3 * p] / speed;  // n = ŷ × u/|u|
      vel[3 * p] = u[3 * p] + w[p] * nx, vel[3 * p + 1] = 0.0, vel[3 * p + 2] = u[3 * p + 2] + w[p] * nz;
    }
    if (spheres && sp.defect == Defect::NaNInLayer) pg[t.first_layer_point] = NAN;
    if (spheres && sp.defect == Defect::BrokenMomentum) vel[3 * sp.broken_point] += sp.momentum_delta;
    if (block == 0 && sp.defect == Defect::EmptyInBlock0)
      phi[t.first_layer_point] = w[t.first_layer_point] = pk[t.first_layer_point] = pg[t.first_layer_point] = NAN;
    if (block == 0 && spheres && sp.defect == Defect::NaNInBlock0) pg[t.first_layer_point] = NAN;
    f.write(g + "/volume_fraction", phi, S);
    f.write(g + "/percolation_velocity", w, S);
    if (spheres || sp.defect != Defect::MissingDataset) f.write(g + "/Phi_k", pk, S);
    f.write(g + "/Phi_g", pg, S);
    if (full) {
      f.write(g + "/density", rv, S);
      f.write(g + "/velocity", vel, V);
    }
  };
  write_constituent("/fields/spheres", true, win, -1);
  write_constituent("/fields/spheroids", false, win, -1);
  f.ensure_group("/blocks");
  f.set_attr("/blocks", "count", std::vector<std::int32_t>{sp.blocks});
  for (int b = 0; b < sp.blocks; ++b) {
    const std::string g = "/blocks/" + std::to_string(b) + "/fields";
    write_constituent(g + "/spheres", true, blocks[b], b);
    write_constituent(g + "/spheroids", false, blocks[b], b);
  }
  f.close();
  return t;
}

}  // namespace tumbler::fit::testing
