// Loading and validating the fields file for the fit (fields.hpp).
#include "fields.hpp"

#include "h5file.hpp"

#include <cmath>
#include <cstdio>

namespace tumbler::fit {

namespace {

using h5file::File;

std::string shape_text(const std::vector<unsigned long long>& s) {
  std::string t = "[";
  for (std::size_t i = 0; i < s.size(); ++i) t += (i ? ", " : "") + std::to_string(s[i]);
  return t + "]";
}

// Reads a dataset of the grid's shape (times `extra` trailing components: 1 scalar, 3 vector).
std::vector<double> read_field(const File& f, const std::string& path, const std::vector<unsigned long long>& shape,
                               unsigned extra) {
  if (!f.exists(path)) throw FieldsError(f.name() + ": missing dataset '" + path + "'");
  h5file::Array<double> a = f.read_f64(path);
  std::vector<unsigned long long> want = shape;
  if (extra > 1) want.push_back(extra);
  std::vector<unsigned long long> got(a.dims.begin(), a.dims.end());
  if (got != want)
    throw FieldsError(f.name() + ": dataset '" + path + "' has shape " + shape_text(got) + ", expected " +
                      shape_text(want) + " (the grid's shape" + (extra > 1 ? " × 3)" : ")"));
  return std::move(a.values);
}

// Checks that `values` (`stride` per point) are finite at every flowing point, except where the
// constituent is absent (`absent` non-null and true at the point).
void check_finite(const FieldsData& d, const File& f, const std::string& path, const std::vector<double>& values,
                  unsigned stride, const std::vector<bool>* absent) {
  for (std::size_t p = 0; p < d.n_points; ++p) {
    if (!d.flowing[p] || (absent && (*absent)[p])) continue;
    for (unsigned k = 0; k < stride; ++k) {
      const double v = values[p * stride + k];
      if (!std::isfinite(v))
        throw FieldsError(f.name() + ": dataset '" + path + "' is " + (std::isnan(v) ? "NaN" : "infinite") +
                          " inside the flowing layer (grid point " + std::to_string(p) + ", " +
                          point_label(d, p) + "); the fit needs every field defined there");
    }
  }
}

ConstituentFields read_constituent(const FieldsData& d, const File& f, const std::string& group,
                                   const std::string& name, bool full) {
  ConstituentFields c;
  c.name = name;
  const std::string base = group + "/" + name + "/";
  c.phi = read_field(f, base + "volume_fraction", d.shape, 1);
  c.w = read_field(f, base + "percolation_velocity", d.shape, 1);
  c.Phi_k = read_field(f, base + "Phi_k", d.shape, 1);
  c.Phi_g = read_field(f, base + "Phi_g", d.shape, 1);
  if (full) {
    c.density = read_field(f, base + "density", d.shape, 1);
    c.velocity = read_field(f, base + "velocity", d.shape, 3);
  }
  if (!full) return c;  // block fields: undefined values are allowed (fields.hpp), counted in read_blocks
  // Absent constituent: φ^ν = 0 (its velocity and percolation velocity are then undefined).
  std::vector<bool> absent(d.n_points);
  for (std::size_t p = 0; p < d.n_points; ++p) absent[p] = (c.phi[p] == 0.0);
  check_finite(d, f, base + "volume_fraction", c.phi, 1, nullptr);
  check_finite(d, f, base + "Phi_k", c.Phi_k, 1, nullptr);
  check_finite(d, f, base + "Phi_g", c.Phi_g, 1, nullptr);
  check_finite(d, f, base + "percolation_velocity", c.w, 1, &absent);
  check_finite(d, f, base + "density", c.density, 1, nullptr);
  check_finite(d, f, base + "velocity", c.velocity, 3, &absent);
  return c;
}

// Constituent groups below /fields: every child except `bulk`.
std::vector<std::string> constituent_names(const File& f) {
  if (!f.exists("/fields")) throw FieldsError(f.name() + ": missing group '/fields'");
  std::vector<std::string> names;
  for (const std::string& n : f.children("/fields"))
    if (n != "bulk") names.push_back(n);
  if (names.empty())
    throw FieldsError(f.name() + ": no constituent group under '/fields' (expected e.g. /fields/spheres)");
  return names;
}

void read_version(FieldsData& d, const File& f) {
  if (!f.has_attr("/", "format_version"))
    throw FieldsError(f.name() + ": missing attribute '/@format_version' (not a tumbler fields file?)");
  std::vector<std::int32_t> v = f.attr_i32("/", "format_version");
  if (v.size() != 2)
    throw FieldsError(f.name() + ": attribute '/@format_version' must hold 2 integers [major, minor], has " +
                      std::to_string(v.size()));
  d.version_major = v[0];
  d.version_minor = v[1];
  if (v[0] != kFieldsFormatMajor)
    throw FieldsError(f.name() + ": fields format version " + std::to_string(v[0]) + "." + std::to_string(v[1]) +
                      " ('/@format_version'); this tumbler-fit reads major version " +
                      std::to_string(kFieldsFormatMajor) + " (1.x) only");
}

void read_grid(FieldsData& d, const File& f) {
  d.coordinates = f.has_attr("/grid", "coordinates") ? f.attr_string("/grid", "coordinates") : "xz";
  if (d.coordinates != "xz" && d.coordinates != "xyz")
    throw FieldsError(f.name() + ": attribute '/grid@coordinates' is '" + d.coordinates + "', expected 'xz' or 'xyz'");
  auto axis = [&](const char* name) {
    const std::string path = std::string("/grid/") + name;
    if (!f.exists(path)) throw FieldsError(f.name() + ": missing dataset '" + path + "'");
    h5file::Array<double> a = f.read_f64(path);
    if (a.dims.size() != 1) throw FieldsError(f.name() + ": dataset '" + path + "' must be 1-D");
    return std::move(a.values);
  };
  d.x = axis("x");
  d.z = axis("z");
  if (d.coordinates == "xyz") d.y = axis("y");
  d.shape = {d.z.size()};
  if (d.coordinates == "xyz") d.shape.push_back(d.y.size());
  d.shape.push_back(d.x.size());
  d.n_points = 1;
  for (auto s : d.shape) d.n_points *= s;
}

void read_flowing(FieldsData& d, const File& f) {
  const std::string path = "/fields/bulk/flowing";
  if (!f.exists(path)) throw FieldsError(f.name() + ": missing dataset '" + path + "'");
  h5file::Array<std::int32_t> a = f.read_i32(path);
  std::vector<unsigned long long> got(a.dims.begin(), a.dims.end());
  if (got != d.shape)
    throw FieldsError(f.name() + ": dataset '" + path + "' has shape " + shape_text(got) + ", expected " +
                      shape_text(d.shape) + " (the grid's shape)");
  d.flowing.assign(a.values.begin(), a.values.end());
  std::size_t n = 0;
  for (int& v : d.flowing) {
    if (v != 0 && v != 1)
      throw FieldsError(f.name() + ": dataset '" + path + "' holds " + std::to_string(v) + "; allowed: 0 or 1");
    n += static_cast<std::size_t>(v);
  }
  if (n == 0)
    throw FieldsError(f.name() + ": no flowing-layer points ('" + path + "' is 0 everywhere): nothing to fit");
}

void read_blocks(FieldsData& d, const File& f, const std::vector<std::string>& names) {
  if (!f.has_attr("/blocks", "count")) {
    d.block_count = 0;
    d.blocks_note = "no '/blocks@count' in " + f.name() + ": no time blocks were written";
    return;
  }
  d.block_count = f.attr_i32("/blocks", "count").at(0);
  if (d.block_count < 0)
    throw FieldsError(f.name() + ": attribute '/blocks@count' is " + std::to_string(d.block_count) + ", must be >= 0");
  for (int b = 0; b < d.block_count; ++b) {
    const std::string group = "/blocks/" + std::to_string(b) + "/fields";
    if (!f.exists(group))
      throw FieldsError(f.name() + ": '/blocks@count' is " + std::to_string(d.block_count) + " but group '" + group +
                        "' is missing");
    FieldSet s;
    for (const std::string& n : names) s.constituents.push_back(read_constituent(d, f, group, n, false));
    for (const ConstituentFields& c : s.constituents)
      for (std::size_t p = 0; p < d.n_points; ++p) {
        if (!d.flowing[p]) continue;
        ++d.block_values;
        d.block_undefined += !block_value_defined(c, p);
      }
    d.blocks.push_back(std::move(s));
  }
  if (d.block_count < 2)
    d.blocks_note = "'/blocks@count' is " + std::to_string(d.block_count) + " in " + f.name() +
                    ": a bootstrap over time blocks needs at least 2 (rerun tumbler-cg with --set blocks=10)";
}

}  // namespace

bool block_value_defined(const ConstituentFields& c, std::size_t p) {
  return std::isfinite(c.phi[p]) && std::isfinite(c.Phi_k[p]) && std::isfinite(c.Phi_g[p]) &&
         (c.phi[p] == 0.0 || std::isfinite(c.w[p]));
}

std::string point_label(const FieldsData& f, std::size_t p) {
  const std::size_t nx = f.x.size();
  char buf[96];
  if (f.coordinates == "xyz") {
    const std::size_t ny = f.y.size();
    std::snprintf(buf, sizeof buf, "x = %.4g, y = %.4g, z = %.4g", f.x[p % nx], f.y[(p / nx) % ny], f.z[p / (nx * ny)]);
  } else {
    std::snprintf(buf, sizeof buf, "x = %.4g, z = %.4g", f.x[p % nx], f.z[p / nx]);
  }
  return buf;
}

FieldsData load_fields(const std::string& path) {
  FieldsData d;
  d.path = path;
  try {
    File f = File::open_read(path);
    read_version(d, f);
    read_grid(d, f);
    read_flowing(d, f);
    d.bulk_density = read_field(f, "/fields/bulk/density", d.shape, 1);
    d.bulk_velocity = read_field(f, "/fields/bulk/velocity", d.shape, 3);
    check_finite(d, f, "/fields/bulk/density", d.bulk_density, 1, nullptr);
    check_finite(d, f, "/fields/bulk/velocity", d.bulk_velocity, 3, nullptr);
    const std::vector<std::string> names = constituent_names(f);
    for (const std::string& n : names) d.window.constituents.push_back(read_constituent(d, f, "/fields", n, true));
    read_blocks(d, f, names);
  } catch (const h5file::Error& e) {
    throw FieldsError(e.what());
  }
  return d;
}

}  // namespace tumbler::fit
