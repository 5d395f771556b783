// Options of a coarse-graining run: from a TOML file (-c cg.toml) and `--set key=value`, every
// key checked against its allowed range (errors name the key, the source and the range), then
// resolved against the trajectory (window, grid) and recorded in the output as TOML.
//
// Keys (docs/fields-format.md has the table): window.t_start, window.t_end, stride, grid.nx,
// grid.ny, grid.nz, grid.x_min, grid.x_max, grid.y_min, grid.y_max, grid.z_min, grid.z_max,
// kernel.type, kernel.width, coordinates, fields, blocks.
#pragma once

#include "kernel.hpp"

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace tumbler::cg {

struct TrajectoryMeta;

// Every field tumbler-cg can write (docs/fields-format.md), in output order.
const std::vector<std::string>& all_field_names();
// Fields needing the contact rows.
bool needs_contacts(const std::string& field);

struct Options {
  std::optional<double> t_start, t_end;  // unset: the stored window
  int stride = 1;
  int nx = 60, nz = 60;
  std::optional<int> ny;  // xyz only; default: the depth over the x spacing, rounded
  std::optional<double> x_min, x_max, y_min, y_max, z_min, z_max;
  KernelType kernel = KernelType::Lucy;
  double width = 1.0;
  bool xyz = false;                 // coordinates "xyz" (else "xz")
  std::vector<std::string> fields;  // empty: all (that the file supports)
  bool fields_given = false;
  int blocks = 0;
};

// Parses `toml_path` (may be empty) and then the `--set` items ("key=value", value as TOML value
// text; a bare word is taken as a string, `fields=a,b` as a list). Throws InputError.
Options parse_options(const std::string& toml_path, const std::vector<std::string>& sets);

// Which accumulated sums a set of fields needs, after adding their dependencies.
struct Needs {
  std::set<std::string> fields;  // requested plus dependencies
  bool momentum = false, kinetic = false, contact = false;
};
Needs resolve_fields(const std::vector<std::string>& requested);

// The options after defaults from the trajectory, as TOML text (recorded in fields.h5 and JSON).
// The default window is [first_time, last_time]: the times every stream the run reads covers.
struct Resolved {
  double t_start = 0, t_end = 0;
  int nx = 0, ny = 1, nz = 0;
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0, z_min = 0, z_max = 0;
  double depth = 0;  // divided out in the x–z average (box edge along y)
  std::vector<std::string> fields;  // requested (not the dependencies)
};
Resolved resolve(const Options& o, const TrajectoryMeta& m, double first_time, double last_time);
std::string options_toml(const Options& o, const Resolved& r);

}  // namespace tumbler::cg
