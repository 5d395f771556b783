// Derived fields on synthetic raw sums with known answers: the percolation model (Φ_k, Φ_g on
// fields that satisfy the partial and bulk momentum balances exactly reproduce the percolation
// velocity), the sign convention on a chute, the segregation index on synthetic mixtures, the
// flowing-layer mask, finite differences.
#include "derive.hpp"
#include "segregation.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace {

using namespace tumbler::cg;

// A column along z (5 × 41 points, z in [0, 4]) with bulk velocity U x̂, so n = −sgn(U) ẑ, and
// gravity −ẑ. Profiles (quadratic at most in z, so central and one-sided differences are exact
// for σ_n^k): ρ = ρ0, φ¹ = 0.3 + 0.1 z, f^{k,1} = 0.6 − 0.05 z, f^{c,1} = 0.25 + 0.12 z,
// σ_n^k = K(z) = k0 + k1 z + k2 z², σ_n^c = C(z) from the bulk balance ∇_n σ_n = ρ g_n.
// The percolation velocity comes from the partial balances with the drag law (docs/theory.md
// §4) and analytic derivatives: ρ^ν c Δu_n^ν = ρ^ν g_n − f^{c,ν} ∇_n σ_n^c − f^{k,ν} ∇_n σ_n^k.
struct Column {
  double U, rho0 = 2.0, c = 3.0, k0 = 0.5, k1 = -0.08, k2 = 0.01, C0 = 20.0;
  Grid grid = Grid::make(5, 1, 41, -1, 1, 0, 1, -0.05, 4.05, false);
  double phi(double z) const { return 0.3 + 0.1 * z; }
  double fk(double z) const { return 0.6 - 0.05 * z; }
  double fc(double z) const { return 0.25 + 0.12 * z; }
  double K(double z) const { return k0 + k1 * z + k2 * z * z; }
  double dK(double z) const { return k1 + 2 * k2 * z; }
  double C(double z) const { return C0 - rho0 * z - (K(z) - k0); }
  double dC(double z) const { return -rho0 - dK(z); }
  double nz() const { return U > 0 ? -1.0 : 1.0; }
  // Δu_n for constituent q (0 or 1).
  double du(int q, double z) const {
    const double ph = q == 0 ? phi(z) : 1 - phi(z), fkq = q == 0 ? fk(z) : 1 - fk(z), fcq = q == 0 ? fc(z) : 1 - fc(z);
    const double gn = -nz(), dn_c = nz() * dC(z), dn_k = nz() * dK(z);
    return (ph * rho0 * gn - fcq * dn_c - fkq * dn_k) / (ph * rho0 * c);
  }
  Sums sums() const {
    Sums s;
    s.allocate(2, grid.size(), true, true, true);
    s.frames = 1;
    for (int k = 0; k < grid.nz; ++k)
      for (int i = 0; i < grid.nx; ++i) {
        const std::size_t p = grid.index(i, 0, k);
        const double z = grid.z(k);
        for (int q = 0; q < 2; ++q) {
          const double ph = q == 0 ? phi(z) : 1 - phi(z), rq = ph * rho0;
          const double fkq = q == 0 ? fk(z) : 1 - fk(z), fcq = q == 0 ? fc(z) : 1 - fc(z);
          const double uq[3] = {U, 0.0, nz() * du(q, z)}, ub[3] = {U, 0.0, 0.0};
          const std::size_t at = q * grid.size() + p;
          for (int a = 0; a < 3; ++a) s.mom[3 * at + a] = rq * uq[a];
          s.rho[at] = rq;
          // σ^{k,q} = diag(0.7 K f, 0.2 K f, K f); vv = σ^k + u⊗p + p⊗u − ρ u⊗u.
          const double sk[3] = {0.7 * K(z) * fkq, 0.2 * K(z) * fkq, K(z) * fkq};
          const int pairs[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
          for (int m = 0; m < 6; ++m) {
            const int a = pairs[m][0], b = pairs[m][1];
            const double pa = rq * uq[a], pb = rq * uq[b];
            s.vv[6 * at + m] = (a == b ? sk[a] : 0.0) + ub[a] * pb + pa * ub[b] - rq * ub[a] * ub[b];
          }
          s.cs[9 * at + 0] = 0.5 * C(z) * fcq;
          s.cs[9 * at + 4] = 0.5 * C(z) * fcq;
          s.cs[9 * at + 8] = C(z) * fcq;
        }
      }
    return s;
  }
};

TEST(Derived, PhiReproducesThePercolationVelocityOfExactBalances) {
  for (double U : {1.0, -1.0}) {
    Column col{U};
    Constituents cons{{"spheres", "spheroids"}, {1.9, 1.9}};
    Needs needs = resolve_fields({"Phi_k", "Phi_g", "percolation_velocity"});
    Fields f = derive(col.sums(), col.grid, cons, Vec3{0, 0, -1}, needs);
    const auto& n = f.data.at("bulk").at("normal");
    for (int q = 0; q < 2; ++q) {
      const std::string name = cons.names[q];
      const auto& pk = f.data.at(name).at("Phi_k");
      const auto& pg = f.data.at(name).at("Phi_g");
      const auto& du = f.data.at(name).at("percolation_velocity");
      const auto& phi = f.data.at(name).at("volume_fraction");
      for (int k = 0; k < col.grid.nz; ++k)
        for (int i = 0; i < col.grid.nx; ++i) {
          const std::size_t p = col.grid.index(i, 0, k);
          const double z = col.grid.z(k);
          ASSERT_NEAR(n[3 * p + 2], col.nz(), 1e-15);
          ASSERT_NEAR(du[p], col.du(q, z), 1e-12);
          // The model: c φ Δu_n = Φ_k + Φ_g.
          ASSERT_NEAR(col.c * phi[p] * du[p], pk[p] + pg[p], 1e-11) << "U " << U << " " << name << " z " << z;
          // Each term separately: Φ_k = (f^c − f^k) ∇_n σ_n^k / ρ, Φ_g = (φ − f^c) g_n.
          const double fkq = q == 0 ? col.fk(z) : 1 - col.fk(z), fcq = q == 0 ? col.fc(z) : 1 - col.fc(z);
          ASSERT_NEAR(pk[p], (fcq - fkq) * col.nz() * col.dK(z) / col.rho0, 1e-12);
          ASSERT_NEAR(pg[p], (phi[p] - fcq) * (-col.nz()), 1e-12);
        }
    }
    // Σ_ν ρ^ν (u_n^ν − u_n) = 0.
    const auto& d0 = f.data.at("spheres").at("percolation_velocity");
    const auto& d1 = f.data.at("spheroids").at("percolation_velocity");
    const auto& r0 = f.data.at("spheres").at("density");
    const auto& r1 = f.data.at("spheroids").at("density");
    for (std::size_t p = 0; p < d0.size(); ++p) ASSERT_NEAR(r0[p] * d0[p] + r1[p] * d1[p], 0.0, 1e-12);
  }
}

TEST(Derived, ContactOverstressedConstituentRisesOnAChute) {
  // n up (U < 0), no kinetic-stress gradient: a constituent with f^c > φ must move along +n.
  Column col{-1.0};
  col.k1 = col.k2 = 0.0;
  Constituents cons{{"spheres", "spheroids"}, {1.9, 1.9}};
  Fields f = derive(col.sums(), col.grid, cons, Vec3{0, 0, -1}, resolve_fields({"Phi_g", "percolation_velocity"}));
  const auto& du = f.data.at("spheres").at("percolation_velocity");
  const auto& n = f.data.at("bulk").at("normal");
  int over = 0;
  for (int k = 0; k < col.grid.nz; ++k) {
    const std::size_t p = col.grid.index(2, 0, k);
    const double z = col.grid.z(k);
    ASSERT_GT(n[3 * p + 2], 0.0);
    if (col.fc(z) > col.phi(z) + 1e-9) {
      ++over;
      EXPECT_GT(du[p], 0.0) << z;
      EXPECT_GT(f.data.at("spheres").at("Phi_g")[p], 0.0) << z;
    } else if (col.fc(z) < col.phi(z) - 1e-9) {
      EXPECT_LT(du[p], 0.0) << z;
    }
  }
  EXPECT_GT(over, 5);
}

TEST(Derived, FiniteDifferencesAreExactForQuadratics) {
  Grid g = Grid::make(7, 1, 9, 0, 7, 0, 1, 0, 4.5, false);
  std::vector<double> f(g.size());
  for (int k = 0; k < g.nz; ++k)
    for (int i = 0; i < g.nx; ++i) f[g.index(i, 0, k)] = 1 + 2 * g.x(i) - 0.5 * g.x(i) * g.x(i) + 3 * g.z(k) * g.z(k);
  f[g.index(3, 0, 4)] = std::nan("");  // a hole: its neighbours fall back to one-sided differences
  auto gx = gradient(g, f, 0), gz = gradient(g, f, 2);
  for (int k = 0; k < g.nz; ++k)
    for (int i = 0; i < g.nx; ++i) {
      const std::size_t p = g.index(i, 0, k);
      if (i == 3 && k == 4) {
        EXPECT_TRUE(std::isnan(gx[p]));
        continue;
      }
      EXPECT_NEAR(gx[p], 2 - g.x(i), 1e-12) << i << " " << k;
      EXPECT_NEAR(gz[p], 6 * g.z(k), 1e-12) << i << " " << k;
    }
}

// A half-filled drum of radius 15 on the default 60 × 60 grid; φ^s(r) given, and a solid-body
// rotation about r_c = (0, 0, −5) so that the centre of circulation is known.
struct Drum {
  Grid grid = Grid::make(60, 1, 60, -15, 15, 0, 1, -15, 15, false);
  std::vector<std::vector<double>> rho;
  std::vector<double> u;
  explicit Drum(const std::function<double(double)>& phi_s) {
    rho.assign(2, std::vector<double>(grid.size(), 0.0));
    u.assign(3 * grid.size(), std::nan(""));
    for (int k = 0; k < grid.nz; ++k)
      for (int i = 0; i < grid.nx; ++i) {
        const double x = grid.x(i), z = grid.z(k);
        if (x * x + z * z > 14.5 * 14.5 || z > 0) continue;
        const std::size_t p = grid.index(i, 0, k);
        const double r = std::hypot(x, z + 5.0);
        rho[0][p] = phi_s(r);
        rho[1][p] = 1 - phi_s(r);
        u[3 * p] = 0.1 * (z + 5.0);
        u[3 * p + 1] = 0;
        u[3 * p + 2] = -0.1 * x;
      }
  }
};

TEST(Segregation, MixedIsZeroCoreNegativePeripheryPositive) {
  Drum mixed([](double) { return 0.5; });
  SegregationResult m = segregation_index(mixed.grid, mixed.rho, mixed.u, 0, true);
  EXPECT_NEAR(m.S, 0.0, 1e-12);
  EXPECT_NEAR(m.centre[0], 0.0, 0.26);  // a grid point nearest (0, −5) (spacing 0.5)
  EXPECT_NEAR(m.centre[2], -5.0, 0.26);
  Drum core([](double r) { return r < 5 ? 0.85 : 0.35; });
  SegregationResult c = segregation_index(core.grid, core.rho, core.u, 0, true);
  EXPECT_LT(c.S, -0.05);
  EXPECT_LT(c.d_ref, c.d_bulk);
  Drum outer([](double r) { return r < 5 ? 0.15 : 0.65; });
  SegregationResult o = segregation_index(outer.grid, outer.rho, outer.u, 0, true);
  EXPECT_GT(o.S, 0.05);
  // Fully segregated: M = 0, |S| = 1.
  Drum full([](double r) { return r < 6 ? 1.0 : 0.0; });
  SegregationResult s = segregation_index(full.grid, full.rho, full.u, 0, true);
  EXPECT_NEAR(s.M, 0.0, 1e-12);
  EXPECT_NEAR(s.S, -1.0, 1e-12);
  // The sign follows the reference constituent: the spheroids' view of the core case.
  EXPECT_GT(segregation_index(core.grid, core.rho, core.u, 1, true).S, 0.05);
}

TEST(Segregation, MeanAndStandardError) {
  double mean, sem;
  mean_sem({0.1, 0.2, 0.3}, mean, sem);
  EXPECT_NEAR(mean, 0.2, 1e-15);
  EXPECT_NEAR(sem, 0.1 / std::sqrt(3.0), 1e-15);
  mean_sem({0.4}, mean, sem);
  EXPECT_EQ(mean, 0.4);
  EXPECT_TRUE(std::isnan(sem));
}

TEST(FlowingLayer, IsTheDownslopeLayerBelowTheFreeSurface) {
  // Bed below z = −1 + 0.45 x inside the drum; within depth δ = 3 below the surface the bed
  // moves downslope with speed falling linearly to 0, below it moves upslope slowly.
  Grid g = Grid::make(60, 1, 60, -15, 15, 0, 1, -15, 15, false);
  const double slope = 0.45, delta = 3.0;
  const double t[2] = {-1 / std::hypot(1.0, slope), -slope / std::hypot(1.0, slope)};  // downslope (x, z)
  const double nrm[2] = {-slope / std::hypot(1.0, slope), 1 / std::hypot(1.0, slope)};
  std::vector<double> rho(g.size(), 0.0), u(3 * g.size(), std::nan(""));
  std::vector<double> depth(g.size(), -1.0);
  for (int k = 0; k < g.nz; ++k)
    for (int i = 0; i < g.nx; ++i) {
      const double x = g.x(i), z = g.z(k);
      const double d = -((x - 0.0) * nrm[0] + (z + 1.0) * nrm[1]);  // depth below the surface line
      if (x * x + z * z > 14.5 * 14.5 || d < 0) continue;
      const std::size_t p = g.index(i, 0, k);
      rho[p] = 1.0;
      depth[p] = d;
      const double speed = d < delta ? 1.0 - d / delta : -0.05;
      u[3 * p] = speed * t[0];
      u[3 * p + 1] = 0;
      u[3 * p + 2] = speed * t[1];
    }
  auto mask = flowing_layer(g, rho, u, Vec3{0, 0, -1});
  int in = 0, out = 0;
  for (std::size_t p = 0; p < g.size(); ++p) {
    if (depth[p] < 0) {
      EXPECT_EQ(mask[p], 0);
      continue;
    }
    if (depth[p] < 0.9 * delta) {
      EXPECT_EQ(mask[p], 1) << p;
      ++in;
    }
    if (depth[p] > 1.01 * delta) {
      EXPECT_EQ(mask[p], 0) << p;
      ++out;
    }
  }
  EXPECT_GT(in, 100);
  EXPECT_GT(out, 500);
}

}  // namespace
