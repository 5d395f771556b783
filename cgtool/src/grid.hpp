// The evaluation grid: nx × ny × nz cell centres of a box [x_min, x_max] × [y_min, y_max] ×
// [z_min, z_max] (ny = 1 and no y in the x–z depth average). Point (i, j, k) is
// x = x_min + (i + ½) dx, ...; its flat index is (k ny + j) nx + i, so arrays are [nz, (ny,) nx]
// with x fastest, as in docs/fields-format.md and VTK ImageData.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace tumbler::cg {

struct Grid {
  int nx = 1, ny = 1, nz = 1;
  double x0 = 0, y0 = 0, z0 = 0;  // first point (a cell centre)
  double dx = 1, dy = 1, dz = 1;
  bool xyz = false;

  static Grid make(int nx, int ny, int nz, double xmin, double xmax, double ymin, double ymax, double zmin,
                   double zmax, bool xyz) {
    Grid g;
    g.nx = nx;
    g.ny = xyz ? ny : 1;
    g.nz = nz;
    g.dx = (xmax - xmin) / nx;
    g.dy = (ymax - ymin) / g.ny;
    g.dz = (zmax - zmin) / nz;
    g.x0 = xmin + 0.5 * g.dx;
    g.y0 = ymin + 0.5 * g.dy;
    g.z0 = zmin + 0.5 * g.dz;
    g.xyz = xyz;
    return g;
  }
  std::size_t size() const { return static_cast<std::size_t>(nx) * ny * nz; }
  std::size_t index(int i, int j, int k) const { return (static_cast<std::size_t>(k) * ny + j) * nx + i; }
  double x(int i) const { return x0 + i * dx; }
  double y(int j) const { return y0 + j * dy; }
  double z(int k) const { return z0 + k * dz; }
  // Volume (xyz) or area (xz) of one cell.
  double cell() const { return xyz ? dx * dy * dz : dx * dz; }

  // Indices of the points with coordinate in [lo, hi] along an axis of n points from p0 by d.
  static void range(double lo, double hi, double p0, double d, int n, int& first, int& last) {
    first = std::max(0, static_cast<int>(std::ceil((lo - p0) / d)));
    last = std::min(n - 1, static_cast<int>(std::floor((hi - p0) / d)));
  }
};

}  // namespace tumbler::cg
