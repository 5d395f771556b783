// Option parsing, checking and resolution (options.hpp).
#include "options.hpp"

#include "errors.hpp"
#include "trajectory.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <sstream>

namespace tumbler::cg {

const std::vector<std::string>& all_field_names() {
  static const std::vector<std::string> names = {
      "density", "volume_fraction", "solid_fraction", "momentum", "velocity", "kinetic_stress",
      "contact_stress", "normal", "sigma_n_kinetic", "sigma_n_contact", "stress_fraction_kinetic",
      "stress_fraction_contact", "grad_n_sigma_n_kinetic", "g_n", "percolation_velocity", "flowing",
      "Phi_k", "Phi_g", "segregation"};
  return names;
}

namespace {

const std::map<std::string, std::vector<std::string>>& dependencies() {
  static const std::map<std::string, std::vector<std::string>> d = {
      {"density", {}},
      {"volume_fraction", {"density"}},
      {"solid_fraction", {"density"}},
      {"momentum", {"density"}},
      {"velocity", {"momentum"}},
      {"kinetic_stress", {"velocity"}},
      {"contact_stress", {"density"}},
      {"normal", {"velocity"}},
      {"sigma_n_kinetic", {"kinetic_stress", "normal"}},
      {"sigma_n_contact", {"contact_stress", "normal"}},
      {"stress_fraction_kinetic", {"sigma_n_kinetic"}},
      {"stress_fraction_contact", {"sigma_n_contact"}},
      {"grad_n_sigma_n_kinetic", {"sigma_n_kinetic"}},
      {"g_n", {"normal"}},
      {"percolation_velocity", {"velocity", "normal"}},
      {"flowing", {"velocity"}},
      {"Phi_k", {"stress_fraction_kinetic", "stress_fraction_contact", "grad_n_sigma_n_kinetic", "flowing"}},
      {"Phi_g", {"volume_fraction", "stress_fraction_contact", "g_n", "flowing"}},
      {"segregation", {"volume_fraction", "velocity"}}};
  return d;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// Flattens a TOML table into "a.b" -> node.
void flatten(const toml::table& t, const std::string& prefix, std::map<std::string, toml::node_view<const toml::node>>& out) {
  for (const auto& [k, v] : t) {
    const std::string key = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
    if (const toml::table* sub = v.as_table())
      flatten(*sub, key, out);
    else
      out.emplace(key, toml::node_view<const toml::node>(v));
  }
}

struct Setter {
  Options& o;
  const std::string& where;  // "cg.toml" or "--set"

  [[noreturn]] void bad(const std::string& key, const std::string& allowed) const {
    throw InputError(where + ": option '" + key + "': allowed " + allowed);
  }
  double number(const std::string& key, const toml::node& n) const {
    if (auto x = n.value<double>()) {
      if (!std::isfinite(*x)) bad(key, "a finite number");
      return *x;
    }
    bad(key, "a number");
  }
  int integer(const std::string& key, const toml::node& n, int lo, int hi) const {
    auto x = n.value<std::int64_t>();
    if (!x || !n.is_integer() || *x < lo || *x > hi) bad(key, "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    return static_cast<int>(*x);
  }
  std::string string(const std::string& key, const toml::node& n) const {
    if (auto x = n.value<std::string>()) return *x;
    bad(key, "a string");
  }

  void set(const std::string& key, const toml::node& n) {
    const std::map<std::string, std::function<void()>> table = {
        {"window.t_start", [&] { o.t_start = number(key, n); }},
        {"window.t_end", [&] { o.t_end = number(key, n); }},
        {"stride", [&] { o.stride = integer(key, n, 1, 1000000000); }},
        {"grid.nx", [&] { o.nx = integer(key, n, 2, 100000); }},
        {"grid.ny", [&] { o.ny = integer(key, n, 1, 100000); }},
        {"grid.nz", [&] { o.nz = integer(key, n, 2, 100000); }},
        {"grid.x_min", [&] { o.x_min = number(key, n); }},
        {"grid.x_max", [&] { o.x_max = number(key, n); }},
        {"grid.y_min", [&] { o.y_min = number(key, n); }},
        {"grid.y_max", [&] { o.y_max = number(key, n); }},
        {"grid.z_min", [&] { o.z_min = number(key, n); }},
        {"grid.z_max", [&] { o.z_max = number(key, n); }},
        {"kernel.type",
         [&] {
           const std::string s = string(key, n);
           if (s != "lucy" && s != "gaussian") bad(key, "\"lucy\" or \"gaussian\" (got \"" + s + "\")");
           o.kernel = Kernel::parse_type(s);
         }},
        {"kernel.width",
         [&] {
           o.width = number(key, n);
           if (!(o.width > 0)) bad(key, "a number > 0 (the kernel cut-off c)");
         }},
        {"coordinates",
         [&] {
           const std::string s = string(key, n);
           if (s != "xz" && s != "xyz") bad(key, "\"xz\" or \"xyz\" (got \"" + s + "\")");
           o.xyz = s == "xyz";
         }},
        {"fields",
         [&] {
           const toml::array* a = n.as_array();
           if (!a) bad(key, "a list of field names: " + join(all_field_names()));
           o.fields.clear();
           for (const auto& e : *a) {
             auto s = e.value<std::string>();
             const auto& all = all_field_names();
             if (!s || std::find(all.begin(), all.end(), *s) == all.end())
               bad(key, "names from: " + join(all_field_names()) + (s ? " (got \"" + *s + "\")" : ""));
             o.fields.push_back(*s);
           }
           o.fields_given = true;
         }},
        {"blocks", [&] { o.blocks = integer(key, n, 0, 100000); }}};
    auto it = table.find(key);
    if (it == table.end())
      throw InputError(where + ": unknown option '" + key +
                       "'; known: window.t_start, window.t_end, stride, grid.nx, grid.ny, grid.nz, "
                       "grid.{x,y,z}_{min,max}, kernel.type, kernel.width, coordinates, fields, blocks");
    it->second();
  }
};

void apply(const toml::table& t, Options& o, const std::string& where) {
  std::map<std::string, toml::node_view<const toml::node>> flat;
  flatten(t, "", flat);
  Setter s{o, where};
  for (const auto& [k, v] : flat) s.set(k, *v.node());
}

// "key=value": value as TOML text; else a bare string; `fields` also as a comma list.
toml::table parse_set(const std::string& item) {
  const std::size_t eq = item.find('=');
  if (eq == std::string::npos || eq == 0) throw InputError("--set '" + item + "': expected key=value");
  const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
  for (char ch : key)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '.'))
      throw InputError("--set '" + item + "': bad key '" + key + "'");
  try {
    return toml::parse(key + " = " + value);
  } catch (const toml::parse_error&) {
  }
  std::string text;
  if (key == "fields") {
    std::stringstream ss(value);
    std::string part;
    text = key + " = [";
    bool first = true;
    while (std::getline(ss, part, ',')) {
      text += (first ? "\"" : ", \"") + part + "\"";
      first = false;
    }
    text += "]";
  } else {
    text = key + " = \"" + value + "\"";
  }
  try {
    return toml::parse(text);
  } catch (const toml::parse_error& e) {
    throw InputError("--set '" + item + "': cannot read the value: " + std::string(e.description()));
  }
}

}  // namespace

bool needs_contacts(const std::string& field) {
  Needs n = resolve_fields({field});
  return n.contact;
}

Needs resolve_fields(const std::vector<std::string>& requested) {
  Needs n;
  std::vector<std::string> todo = requested;
  while (!todo.empty()) {
    std::string f = todo.back();
    todo.pop_back();
    if (!n.fields.insert(f).second) continue;
    auto it = dependencies().find(f);
    if (it == dependencies().end()) throw InputError("unknown field '" + f + "'");
    for (const auto& d : it->second) todo.push_back(d);
  }
  n.momentum = n.fields.count("momentum") > 0;
  n.kinetic = n.fields.count("kinetic_stress") > 0;
  n.contact = n.fields.count("contact_stress") > 0;
  return n;
}

Options parse_options(const std::string& toml_path, const std::vector<std::string>& sets) {
  Options o;
  if (!toml_path.empty()) {
    toml::table t;
    try {
      t = toml::parse_file(toml_path);
    } catch (const toml::parse_error& e) {
      throw InputError("options file '" + toml_path + "': " + std::string(e.description()) + " (line " +
                       std::to_string(e.source().begin.line) + ")");
    }
    apply(t, o, "options file '" + toml_path + "'");
  }
  for (const auto& s : sets) apply(parse_set(s), o, "--set " + s);
  if (o.blocks < 0) throw InputError("blocks: allowed an integer >= 0");
  return o;
}

Resolved resolve(const Options& o, const TrajectoryMeta& m, double first_time, double last_time) {
  Resolved r;
  r.t_start = o.t_start.value_or(first_time);
  r.t_end = o.t_end.value_or(last_time);
  std::string stored = "[";  // appended piece by piece (GCC 12's false -Wrestrict on chained +)
  stored += std::to_string(first_time);
  stored += ", ";
  stored += std::to_string(last_time);
  stored += "]";
  // 2.x: every stream the run reads must cover the whole window (cgtool/README.md). 1.x keeps its
  // rule: a window overlapping the frames, which then averages over the overlap.
  const double eps = window_tolerance(r.t_start, r.t_end);
  auto covered = [&](double t) { return t >= first_time - eps && t <= last_time + eps; };
  if (m.version_major >= 2 && !(covered(r.t_start) && covered(r.t_end)))
    throw InputError(window_refused(m, r.t_start, r.t_end, "is not covered"));
  if (!(r.t_end >= r.t_start))
    throw InputError("window.t_start = " + std::to_string(r.t_start) + ", window.t_end = " + std::to_string(r.t_end) +
                     ": allowed t_start <= t_end, within the stored window " + stored + " of '" + m.path + "'");
  if (r.t_end < first_time || r.t_start > last_time)
    throw InputError("window [" + std::to_string(r.t_start) + ", " + std::to_string(r.t_end) +
                     "] holds no frame of '" + m.path + "': allowed a window overlapping the stored " + stored);
  // Grid domain: the drum's [-R, R]² in x–z, else the box.
  const bool drum = m.scene_kind == "drum" && m.drum_radius > 0;
  const double R = m.drum_radius;
  r.x_min = o.x_min.value_or(drum ? m.wall_centre[0] - R : m.box_lo[0]);
  r.x_max = o.x_max.value_or(drum ? m.wall_centre[0] + R : m.box_lo[0] + m.box_edges[0]);
  r.z_min = o.z_min.value_or(drum ? m.wall_centre[2] - R : m.box_lo[2]);
  r.z_max = o.z_max.value_or(drum ? m.wall_centre[2] + R : m.box_lo[2] + m.box_edges[2]);
  r.y_min = o.y_min.value_or(m.box_lo[1]);
  r.y_max = o.y_max.value_or(m.box_lo[1] + m.box_edges[1]);
  for (auto [lo, hi, name] : {std::tuple{r.x_min, r.x_max, "x"}, std::tuple{r.y_min, r.y_max, "y"},
                              std::tuple{r.z_min, r.z_max, "z"}})
    if (!(hi > lo))
      throw InputError(std::string("grid.") + name + "_min = " + std::to_string(lo) + ", grid." + name +
                       "_max = " + std::to_string(hi) + ": allowed min < max");
  r.nx = o.nx;
  r.nz = o.nz;
  r.depth = m.box_edges[1];
  if (!(r.depth > 0)) throw InputError("trajectory '" + m.path + "': box edge along y must be > 0 for the depth average");
  if (o.xyz) {
    const double dx = (r.x_max - r.x_min) / r.nx;
    r.ny = o.ny.value_or(std::max(1, static_cast<int>(std::lround((r.y_max - r.y_min) / dx))));
  } else {
    if (o.ny) throw InputError("grid.ny: only with coordinates = \"xyz\"");
    r.ny = 1;
  }
  r.fields = o.fields;
  return r;
}

std::string options_toml(const Options& o, const Resolved& r) {
  toml::table t;
  t.insert("stride", o.stride);
  t.insert("coordinates", o.xyz ? "xyz" : "xz");
  t.insert("blocks", o.blocks);
  toml::array f;
  for (const auto& x : r.fields) f.push_back(x);
  t.insert("fields", f);
  t.insert("window", toml::table{{"t_start", r.t_start}, {"t_end", r.t_end}});
  toml::table g{{"nx", r.nx}, {"nz", r.nz}, {"x_min", r.x_min}, {"x_max", r.x_max}, {"z_min", r.z_min}, {"z_max", r.z_max}};
  if (o.xyz) {
    g.insert("ny", r.ny);
    g.insert("y_min", r.y_min);
    g.insert("y_max", r.y_max);
  }
  t.insert("grid", g);
  t.insert("kernel", toml::table{{"type", Kernel::type_name(o.kernel)}, {"width", o.width}});
  std::ostringstream ss;
  ss << t;
  return ss.str();
}

}  // namespace tumbler::cg
