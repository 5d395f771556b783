// Fields derived from the time-summed raw sums (design.md §5–6, docs/theory.md §3–6):
// time averages, velocity, kinetic stress about the time-averaged barycentric velocity, volume
// and solid fractions, n = ŷ × u/|ŷ × u|, normal stresses, stress fractions, ∇_n σ_n^k (finite
// differences), g_n, percolation velocity, Φ_k, Φ_g and the flowing-layer mask.
#pragma once

#include "accumulate.hpp"
#include "grid.hpp"
#include "options.hpp"

#include <map>
#include <string>
#include <vector>

namespace tumbler::cg {

struct Constituents {
  std::vector<std::string> names;      // one per constituent (bulk species), then "bulk" is added
  std::vector<double> material_density;
};

// Derived fields of one time window. data[group][field]: group is a constituent name or
// "bulk", values [G × components] (NaN where undefined). `flowing` is [G] (0/1).
struct Fields {
  std::vector<std::string> groups;
  std::map<std::string, std::map<std::string, std::vector<double>>> data;
  std::vector<std::int32_t> flowing;
  std::int64_t frames = 0;
  double t_first = 0, t_last = 0;
  // Means of Φ_k and Φ_g over the flowing layer, per constituent (NaN if unavailable).
  std::map<std::string, double> phi_k_mean, phi_g_mean;
};

int field_components(const std::string& name);  // 1, 3 or 9

Fields derive(const Sums& s, const Grid& g, const Constituents& c, const Vec3& gravity, const Needs& needs);

// The flowing layer (docs/theory.md §5): in each x–z slice, the free surface is the
// half-density contour of the bed, fitted by a line; x′ points along it downslope (t̂·g > 0);
// a bed point (ρ >= ρ_bed/2) flows if u·t̂ > 1 % of the largest bed speed and every bed point
// between it and the surface along the surface normal does too.
std::vector<std::int32_t> flowing_layer(const Grid& g, const std::vector<double>& rho, const std::vector<double>& u,
                                        const Vec3& gravity);

// Central differences (one-sided 3-point at edges or next to NaN, 2-point if only one
// neighbour) of a scalar field along axis 0 (x), 1 (y), 2 (z).
std::vector<double> gradient(const Grid& g, const std::vector<double>& f, int axis);

}  // namespace tumbler::cg
