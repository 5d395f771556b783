// Scene files (TOML) -> Model + initial State. The keys, units, defaults and ranges are listed in
// docs/scene.md; the drum lives in scene_drum.cpp, value reading in scene_read.cpp.
//
// Order of work, so that each error is the first thing the user needs to fix:
//   1. TOML syntax (toml++ reports line and column);
//   2. command-line overrides are merged into the parsed table (unknown override keys fail here);
//   3. every key is checked against the schema below before any value is read, so a typo is
//      reported as a typo (with the closest known key), and sections of the other scene kind are
//      refused;
//   4. values are read with their types and ranges, then the checks that involve several keys
//      (dt against collision_time, particles against the box and against each other);
//   5. the Model is derived, and the resolved document is written from the values read.
//
// The resolved document (Model::resolved_toml) lists every key after defaults and overrides, with
// doubles in their shortest exact form, so parsing it again gives the same Model bit for bit. It
// keeps the explicit [[particles]] too, so it is a complete, reproducible scene on its own.
//
// Contact law: the same linear spring-dashpot for every species pair, derived from the nominal
// restitution e and collision time t_c of two particles of reference_mass (reduced mass
// reference_mass/2): k_n = m_eff (pi^2 + ln^2 e)/t_c^2, gamma_n = -2 m_eff ln(e)/t_c. Pairs with a
// fixed particle differ only in their friction coefficient (wall_friction).
#include "scene_detail.hpp"

#include "pair_kernels.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <unordered_map>

namespace tumbler {

using namespace scene_detail;

namespace {

// ---------------------------------------------------------------------------------------------
// Schema: which keys exist, in which section, for which kind of scene.

enum class Scope { Both, Drum, Box };
enum class Form { Table, Array };

struct SectionSchema {
  std::string_view name;
  Form form;
  Scope scope;
  std::vector<std::string_view> keys;
};

const std::vector<SectionSchema>& schema() {
  static const std::vector<SectionSchema> s = {
      {"contact", Form::Table, Scope::Both,
       {"restitution", "collision_time", "friction", "wall_friction", "tangential_stiffness",
        "tangential_damping", "reference_mass", "solver_tolerance", "solver_max_iterations"}},
      {"time", Form::Table, Scope::Both, {"dt", "skin", "rebuild", "max_overlap"}},
      {"gravity", Form::Table, Scope::Both, {"g"}},
      {"output", Form::Table, Scope::Both,
       {"interval", "contacts", "contacts_interval", "tracks_interval", "precision", "decimals",
        "checkpoint_interval", "progress_interval"}},
      {"drum", Form::Table, Scope::Drum,
       {"radius", "depth", "wall_diameter", "froude", "aspect_ratio", "n_spheres", "n_spheroids",
        "rotations", "output_rotations", "contacts_rotations", "tracks_rotations", "particle_density"}},
      {"fill", Form::Table, Scope::Drum, {"settle_min_time", "settle_max_time", "settle_ke"}},
      {"box", Form::Table, Scope::Box, {"lo", "hi", "periodic", "end_time", "output_start", "contacts_start", "tracks_start"}},
      {"species", Form::Array, Scope::Box, {"name", "shape", "radius", "aspect_ratio", "density", "fixed"}},
      {"particles", Form::Array, Scope::Box,
       {"species", "position", "velocity", "angular_velocity", "orientation"}},
      {"insert", Form::Array, Scope::Box, {"species", "count", "speed"}},
  };
  return s;
}
const std::vector<std::string_view> kTopKeys = {"kind", "seed"};

const SectionSchema* find_section(std::string_view name) {
  for (const auto& s : schema())
    if (s.name == name) return &s;
  return nullptr;
}

bool in_scope(const SectionSchema& s, std::string_view kind) {
  return s.scope == Scope::Both || kind.empty() || (s.scope == Scope::Drum) == (kind == "drum");
}

std::string bracket(const SectionSchema& s) {
  return s.form == Form::Table ? "[" + std::string(s.name) + "]" : "[[" + std::string(s.name) + "]]";
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] != b[j - 1] ? 1u : 0u)});
      diag = up;
    }
  }
  return row[b.size()];
}

// The closest known key to `leaf` in section `sec` (null: the top level), as the user would write
// it with `prefix`; else the same name in another section; else "". kind "" means either kind.
std::string suggest(const SectionSchema* sec, std::string_view leaf, std::string_view prefix,
                    std::string_view kind) {
  std::vector<std::string_view> names;
  if (sec) {
    names = sec->keys;
  } else {
    names = kTopKeys;
    for (const auto& s : schema())
      if (in_scope(s, kind)) names.push_back(s.name);
  }
  std::string best;
  std::size_t best_d = 3;
  for (auto n : names) {
    const std::size_t d = edit_distance(leaf, n);
    if (d < best_d && d < n.size()) best = std::string(n), best_d = d;
  }
  if (!best.empty()) return prefix.empty() ? best : std::string(prefix) + "." + best;
  for (const auto& s : schema()) {
    if (&s == sec || !in_scope(s, kind) || s.form != Form::Table) continue;
    if (std::find(s.keys.begin(), s.keys.end(), leaf) != s.keys.end())
      return std::string(s.name) + "." + std::string(leaf);
  }
  return "";
}

[[noreturn]] void unknown_key(const std::string& where, const std::string& full,
                              const SectionSchema* sec, std::string_view leaf,
                              std::string_view prefix, std::string_view kind) {
  const std::string hint = suggest(sec, leaf, prefix, kind);
  std::string msg = "unknown key '" + full + "' in " + where;
  if (!hint.empty()) {
    msg += " (did you mean '" + hint + "'?)";
  } else {
    std::string list;
    for (auto k : sec ? sec->keys : kTopKeys) list += (list.empty() ? "" : ", ") + std::string(k);
    if (!sec)
      for (const auto& s : schema())
        if (in_scope(s, kind)) list += ", " + bracket(s);
    msg += "; allowed " + (sec ? "keys in " + bracket(*sec) : std::string("at the top level")) +
           ": " + list;
  }
  fail(msg);
}

void check_table_keys(const Ctx& ctx, const toml::table& t, const SectionSchema& sec,
                      const std::string& prefix, std::string_view kind) {
  for (auto&& [k, node] : t) {
    (void)node;
    const std::string_view leaf = k.str();
    if (std::find(sec.keys.begin(), sec.keys.end(), leaf) == sec.keys.end())
      unknown_key(ctx.origin, prefix + "." + std::string(leaf), &sec, leaf, prefix, kind);
  }
}

[[noreturn]] void wrong_kind(const Ctx& ctx, const SectionSchema& sec, std::string_view kind) {
  std::string list;
  for (const auto& s : schema())
    if (in_scope(s, kind)) list += (list.empty() ? "" : ", ") + bracket(s);
  const std::string other = kind == "drum" ? "box" : "drum";
  fail(ctx.origin + ": section " + bracket(sec) + " belongs to " + other + " scenes, but kind = \"" +
       std::string(kind) + "\"" + (kind == "drum" ? " (the default)" : "") +
       "; allowed in a " + std::string(kind) + " scene: kind, seed, " + list +
       " (set kind = \"" + other + "\" for a " + other + " scene)");
}

// Step 3: every key in the document must be in the schema, for this kind of scene.
void check_keys(const Ctx& ctx, const toml::table& root, std::string_view kind) {
  for (auto&& [k, node] : root) {
    const std::string name(k.str());
    if (std::find(kTopKeys.begin(), kTopKeys.end(), name) != kTopKeys.end()) continue;
    const SectionSchema* sec = find_section(name);
    if (!sec) unknown_key(ctx.origin, name, nullptr, name, "", kind);
    if (!in_scope(*sec, kind)) wrong_kind(ctx, *sec, kind);
    std::string keys;
    for (auto kk : sec->keys) keys += (keys.empty() ? "" : ", ") + std::string(kk);
    if (sec->form == Form::Table) {
      const toml::table* t = node.as_table();
      if (!t) fail(ctx.origin + ": " + name + " must be a section " + bracket(*sec) +
                   "; allowed: a table with keys " + keys);
      check_table_keys(ctx, *t, *sec, name, kind);
    } else {
      const toml::array* a = node.as_array();
      if (!a || !(a->empty() || a->is_array_of_tables()))
        fail(ctx.origin + ": " + name + " must be an array of tables (" + bracket(*sec) +
             " entries); allowed: entries with keys " + keys);
      for (std::size_t i = 0; i < a->size(); ++i)
        check_table_keys(ctx, *a->get(i)->as_table(), *sec, name + "[" + std::to_string(i) + "]",
                         kind);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Parsing and overrides

toml::table parse_toml(const std::string& text, const std::string& origin) {
  try {
    return toml::parse(std::string_view(text), std::string_view(origin));
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    fail(origin + ": TOML syntax error at line " + std::to_string(b.line) + ", column " +
         std::to_string(b.column) + ": " + std::string(e.description()));
  }
}

bool bare_word(const std::string& s) {
  if (s.empty() || !std::isalpha(static_cast<unsigned char>(s[0]))) return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
}

// The override's value as a one-key table {v = value}. A bare word that is not TOML (single
// instead of "single") is taken as a string, which spares quoting on a command line.
toml::table override_value(const Ctx& ctx, const std::string& key, const std::string& text) {
  try {
    toml::table t = toml::parse(std::string_view("v = " + text), std::string_view("override"));
    if (t.size() == 1 && t.contains("v")) return t;
  } catch (const toml::parse_error&) {
  }
  if (bare_word(text)) {
    toml::table t;
    t.insert("v", text);
    return t;
  }
  fail(ctx.origin + ": override " + key + "=" + text +
       " is not a TOML value; allowed: a number, true or false, a string or an array such as "
       "[0, 0, -1]");
}

void check_override_key(const Ctx& ctx, const std::string& key) {
  const std::string where = "override for " + ctx.origin;
  const auto dot = key.find('.');
  if (dot == std::string::npos) {
    if (std::find(kTopKeys.begin(), kTopKeys.end(), key) == kTopKeys.end())
      unknown_key(where, key, nullptr, key, "", "");
    return;
  }
  const std::string sec_name = key.substr(0, dot), leaf = key.substr(dot + 1);
  const SectionSchema* sec = find_section(sec_name);
  if (!sec) unknown_key(where, key, nullptr, sec_name, "", "");
  if (sec->form == Form::Array)
    fail("override " + key + " for " + ctx.origin + ": entries of " + bracket(*sec) +
         " cannot be overridden; allowed: kind, seed and the keys of the single sections");
  if (std::find(sec->keys.begin(), sec->keys.end(), leaf) == sec->keys.end())
    unknown_key(where, key, sec, leaf, sec_name, "");
}

// Step 2: overrides replace (or add) values in the parsed document.
void apply_overrides(Ctx& ctx, toml::table& root, const Overrides& ov) {
  for (const auto& [key, text] : ov) {
    check_override_key(ctx, key);
    toml::table value = override_value(ctx, key, text);
    const auto dot = key.find('.');
    toml::table* target = &root;
    std::string leaf = key;
    if (dot != std::string::npos) {
      const std::string sec = key.substr(0, dot);
      leaf = key.substr(dot + 1);
      if (!root.contains(sec)) root.insert(sec, toml::table{});
      target = root.get(sec)->as_table();
      if (!target)
        fail(ctx.origin + ": override " + key + ": " + sec + " in the file is not a section; "
             "allowed: a section [" + sec + "]");
    }
    value.get("v")->visit([&](auto&& v) { target->insert_or_assign(leaf, std::move(v)); });
    ctx.overridden.insert(key);
  }
}

const toml::table* table_of(const toml::table& root, std::string_view name) {
  const toml::node* n = root.get(name);
  return n ? n->as_table() : nullptr;
}

// Readers for the entries of an array of tables [[name]].
std::vector<Reader> entries(const Ctx& ctx, const toml::table& root, std::string_view name) {
  std::vector<Reader> out;
  const toml::node* n = root.get(name);
  if (!n) return out;
  const toml::array& a = *n->as_array();
  for (std::size_t i = 0; i < a.size(); ++i)
    out.emplace_back(ctx, a.get(i)->as_table(), std::string(name) + "[" + std::to_string(i) + "]");
  return out;
}

// ---------------------------------------------------------------------------------------------
// Sections common to both kinds

struct Common {
  std::string kind;
  std::int64_t seed = 1;
  double e = 0.1, tc = 0.05, mu = 0.5, mu_w = 0.5, kt_ratio = 2.0 / 7.0, gt_ratio = 2.0 / 7.0;
  double ref_mass = 1.0;
  SolverSettings solver;
  double dt = 1e-3, skin = 0.1, max_overlap = 0.3;
  std::string rebuild = "half_skin";
  Vec3 g = Vec3(0.0, 0.0, -1.0);
  double interval = 0.01, contacts_interval = 0.01, tracks_interval = 0.0;
  bool contacts = true;
  std::string precision = "double";
  std::int64_t decimals = 0;
  double checkpoint = 600.0, progress = 5.0;
};

// [contact]: `ref_default` is the first bulk species' mass (none if every species is fixed).
void read_contact(const Reader& r, std::optional<double> ref_default, Common& c) {
  c.e = r.real("restitution", 0.1, Range{0.0, 1.0, true, false, {}, {}});
  c.tc = r.real("collision_time", 0.05, positive());
  c.mu = r.real("friction", 0.5, non_negative());
  c.mu_w = r.real("wall_friction", c.mu, non_negative());
  c.kt_ratio = r.real("tangential_stiffness", 2.0 / 7.0, closed(0.0, 1.0));
  c.gt_ratio = r.real("tangential_damping", 2.0 / 7.0, closed(0.0, 1.0));
  if (!ref_default && !r.has("reference_mass"))
    fail(r.ctx().origin + ": contact.reference_mass is required because every species is fixed "
         "(its default is the mass of the first non-fixed species); allowed: reference_mass > 0");
  c.ref_mass = r.real("reference_mass", ref_default, positive());
  c.solver.tolerance = r.real("solver_tolerance", 1e-8, closed(1e-15, 1e-2));
  c.solver.max_iterations = static_cast<int>(r.integer("solver_max_iterations", 40, 1, 1000));
}

// Every stream writes on the particle stream's slots (OutputSpec), so its interval must be a whole
// multiple of output.interval.
void check_multiple(const Reader& out, std::string_view key, double v, double interval) {
  const double r = v / interval;
  if (std::abs(r - std::round(r)) > 1e-9 * r)
    out.invalid(key, fmt(v), "is not a whole multiple of output.interval = " + fmt(interval),
                "k * interval for k = 1, 2, 3, ... (a frame of this stream on every k-th particle frame)");
}

std::int64_t multiple(double v, double interval) { return std::llround(v / interval); }

void read_time_output(const Reader& time, const Reader& out, Common& c) {
  const double dt_max = c.tc / 5;
  c.dt = time.real("dt", c.tc / 50,
                   Range{0.0, dt_max, true, false, {}, "collision_time/5 = " + fmt(dt_max)});
  c.skin = time.real("skin", 0.1, positive());
  c.rebuild = time.text("rebuild", "half_skin", {"half_skin", "two_largest"});
  c.max_overlap = time.real("max_overlap", 0.3, Range{0.0, 1.0, true, false, {}, {}});
  c.interval = out.real("interval", kDefaultInterval, Range{c.dt, kInf, false, false, "dt = " + fmt(c.dt), {}});
  c.contacts = out.boolean("contacts", true);
  c.contacts_interval = out.real("contacts_interval", c.interval,
                                 Range{c.interval, kInf, false, false, "interval = " + fmt(c.interval), {}});
  check_multiple(out, "contacts_interval", c.contacts_interval, c.interval);
  // Tracks by default in a drum (positions every other particle frame), none in a box.
  c.tracks_interval = out.real("tracks_interval", c.kind == "drum" ? 2.0 * c.interval : 0.0, non_negative());
  if (c.tracks_interval > 0.0) check_multiple(out, "tracks_interval", c.tracks_interval, c.interval);
  c.precision = out.text("precision", kDefaultPrecision, {"double", "single", "fixed"});
  c.decimals = out.integer("decimals", kDefaultDecimals, 0, 9);
  c.checkpoint = out.real("checkpoint_interval", 600.0, positive());
  c.progress = out.real("progress_interval", 5.0, positive());
}

std::vector<ContactLaw> make_laws(const Common& c, const std::vector<Species>& species) {
  const double m_eff = c.ref_mass / 2;
  const double ln_e = std::log(c.e);
  ContactLaw law;
  law.kn = m_eff * (kPi * kPi + ln_e * ln_e) / (c.tc * c.tc);
  law.gamma_n = -2.0 * m_eff * ln_e / c.tc;
  law.kt = c.kt_ratio * law.kn;
  law.gamma_t = c.gt_ratio * law.gamma_n;
  const std::size_t n = species.size();
  std::vector<ContactLaw> laws(n * n, law);
  for (std::size_t a = 0; a < n; ++a)
    for (std::size_t b = 0; b < n; ++b)
      laws[a * n + b].mu = (species[a].fixed || species[b].fixed) ? c.mu_w : c.mu;
  return laws;
}

void write_common(const Common& c, Writer& w) {
  w.comment("tumbler scene: every parameter after defaults and overrides (docs/scene.md)");
  w.key("kind", c.kind);
  w.key("seed", c.seed);
  w.section("contact");
  w.key("restitution", c.e);
  w.key("collision_time", c.tc);
  w.key("friction", c.mu);
  w.key("wall_friction", c.mu_w);
  w.key("tangential_stiffness", c.kt_ratio);
  w.key("tangential_damping", c.gt_ratio);
  w.key("reference_mass", c.ref_mass);
  w.key("solver_tolerance", c.solver.tolerance);
  w.key("solver_max_iterations", static_cast<std::int64_t>(c.solver.max_iterations));
  w.section("time");
  w.key("dt", c.dt);
  w.key("skin", c.skin);
  w.key("rebuild", c.rebuild);
  w.key("max_overlap", c.max_overlap);
  w.section("gravity");
  w.key("g", c.g);
  w.section("output");
  w.key("interval", c.interval);
  w.key("contacts", c.contacts);
  w.key("contacts_interval", c.contacts_interval);
  w.key("tracks_interval", c.tracks_interval);
  w.key("precision", c.precision);
  w.key("decimals", c.decimals);
  w.key("checkpoint_interval", c.checkpoint);
  w.key("progress_interval", c.progress);
}

// ---------------------------------------------------------------------------------------------
// Box scenes

struct SpeciesIn {
  std::string name;
  std::string shape = "sphere";  // or "spheroid"
  double radius = 0.5, aspect_ratio = 1.0, density = kDefaultDensity;
  bool fixed = false;
};
struct ParticleIn {
  std::string species;
  int s = 0;
  Vec3 x, v, w;
  std::array<double, 4> q{};
};
struct InsertIn {
  std::string species;
  int s = 0;
  std::int64_t count = 0;
  double speed = 0.0;
};
struct BoxParams {
  Vec3 lo, hi;
  std::array<bool, 3> periodic{};
  double end_time = 0.0, output_start = 0.0, contacts_start = 0.0, tracks_start = 0.0;
  std::vector<SpeciesIn> species;
  std::vector<ParticleIn> particles;
  std::vector<InsertIn> inserts;
};

constexpr const char* kAxis[3] = {"x", "y", "z"};

// A derived quantity in a message, to 6 digits ("0.15", not "0.14999999999999997").
std::string approx(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string species_list(const std::vector<SpeciesIn>& sp) {
  std::string s;
  for (const auto& x : sp) s += (s.empty() ? "" : ", ") + toml_quote(x.name);
  return s;
}

int species_index(const Reader& r, const std::string& name, const std::vector<SpeciesIn>& sp) {
  for (std::size_t i = 0; i < sp.size(); ++i)
    if (sp[i].name == name) return static_cast<int>(i);
  r.invalid("species", toml_quote(name), "is not a species of this scene",
            "one of the [[species]] names: " + species_list(sp));
}

void read_box_section(const Reader& r, BoxParams& b) {
  b.lo = r.vec3("lo", std::nullopt);
  b.hi = r.vec3("hi", std::nullopt);
  for (int k = 0; k < 3; ++k)
    if (!(b.hi[k] > b.lo[k]))
      r.invalid("hi", fmt(b.hi), "is not above box.lo = " + fmt(b.lo) + " in " + kAxis[k],
                "hi > lo in x, y and z");
  b.periodic = r.bool3("periodic", std::array<bool, 3>{false, false, false});
  b.end_time = r.real("end_time", std::nullopt, positive());
  b.output_start = r.real("output_start", 0.0,
                          Range{0.0, b.end_time, false, false, {}, "end_time = " + fmt(b.end_time)});
  b.contacts_start = r.real("contacts_start", b.output_start,
                            Range{b.output_start, b.end_time, false, false, "output_start = " + fmt(b.output_start),
                                  "end_time = " + fmt(b.end_time)});
  b.tracks_start = r.real("tracks_start", b.output_start,
                          Range{0.0, b.end_time, false, false, {}, "end_time = " + fmt(b.end_time)});
}

void read_species(const Ctx& ctx, const toml::table& root, BoxParams& b) {
  for (const Reader& r : entries(ctx, root, "species")) {
    SpeciesIn s;
    s.name = r.text("name", std::nullopt, {});
    for (const auto& other : b.species)
      if (other.name == s.name)
        r.invalid("name", toml_quote(s.name), "is used by an earlier species",
                  "a unique name per species");
    s.shape = r.text("shape", "sphere", {"sphere", "spheroid"});
    s.radius = r.real("radius", std::nullopt, positive());
    s.aspect_ratio = r.real("aspect_ratio", 1.0, closed(0.1, 4.0));
    if (s.shape == "sphere" && s.aspect_ratio != 1.0)
      r.invalid("aspect_ratio", fmt(s.aspect_ratio), "is set for a sphere species",
                "1 (the default) for shape = \"sphere\"; shape = \"spheroid\" for other values");
    s.density = r.real("density", kDefaultDensity, positive());
    s.fixed = r.boolean("fixed", false);
    b.species.push_back(s);
  }
  if (b.species.empty())
    fail(ctx.origin + ": species: a box scene needs at least one [[species]]; allowed: one or more "
         "[[species]] entries with name, shape, radius, aspect_ratio, density, fixed");
}

void check_inside(const Reader& r, const ParticleIn& p, const BoxParams& b) {
  for (int k = 0; k < 3; ++k) {
    const double x = p.x[k];
    const bool below = x < b.lo[k];
    const bool above = b.periodic[k] ? x >= b.hi[k] : x > b.hi[k];
    if (!below && !above) continue;
    r.invalid("position", fmt(p.x),
              std::string("is outside the box (") + kAxis[k] + " = " + fmt(x) + ", box spans " +
                  fmt(b.lo[k]) + (b.periodic[k] ? " to below " : " to ") + fmt(b.hi[k]) +
                  (b.periodic[k] ? " on this periodic axis" : "") + ")",
              "box.lo <= position <= box.hi, and position < box.hi on periodic axes "
              "(positions are not wrapped)");
  }
}

void read_particles(const Ctx& ctx, const toml::table& root, BoxParams& b) {
  for (const Reader& r : entries(ctx, root, "particles")) {
    ParticleIn p;
    p.species = r.text("species", std::nullopt, {});
    p.s = species_index(r, p.species, b.species);
    p.x = r.vec3("position", std::nullopt);
    p.v = r.vec3("velocity", Vec3::Zero());
    p.w = r.vec3("angular_velocity", Vec3::Zero());
    p.q = r.quat("orientation");
    if (b.species[p.s].fixed && (p.v != Vec3::Zero() || p.w != Vec3::Zero()))
      r.invalid(p.v != Vec3::Zero() ? "velocity" : "angular_velocity",
                fmt(p.v != Vec3::Zero() ? p.v : p.w),
                "is set for a particle of the fixed species " + toml_quote(p.species),
                "[0, 0, 0] (fixed particles do not move in a box scene)");
    check_inside(r, p, b);
    b.particles.push_back(p);
  }
}

void read_inserts(const Ctx& ctx, const toml::table& root, BoxParams& b) {
  const auto readers = entries(ctx, root, "insert");
  for (std::size_t i = 0; i < readers.size(); ++i) {
    const Reader& r = readers[i];
    InsertIn in;
    in.species = r.text("species", std::nullopt, {});
    in.s = species_index(r, in.species, b.species);
    if (b.species[in.s].fixed)
      r.invalid("species", toml_quote(in.species), "is a fixed species",
                "a non-fixed species (fixed particles are placed with [[particles]])");
    for (const auto& other : b.inserts)
      if (other.species == in.species)
        r.invalid("species", toml_quote(in.species), "is inserted by an earlier [[insert]] too",
                  "one [[insert]] per species");
    in.count = r.integer("count", std::nullopt, 1, INT_MAX);
    in.speed = r.real("speed", 0.0, non_negative());
    if (i > 0 && in.speed != b.inserts[0].speed)
      r.invalid("speed", fmt(in.speed), "differs from insert[0].speed = " + fmt(b.inserts[0].speed),
                "one speed for all [[insert]] entries (" + fmt(b.inserts[0].speed) + ")");
    b.inserts.push_back(in);
  }
}

// The nearest periodic image of b - a.
Vec3 separation(const Domain& d, const Vec3& a, const Vec3& b) {
  Vec3 dx = b - a;
  for (int k = 0; k < 3; ++k)
    if (d.periodic[k]) dx[k] -= d.length()[k] * std::round(dx[k] / d.length()[k]);
  return dx;
}

Eigen::Quaterniond quaternion(const std::array<double, 4>& q) {  // [w, x, y, z], unit (validated)
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
}

// A spheroid of aspect ratio 1 stays a spheroid (the rotational integrator and the spheroid
// kernels run), so tests can compare it with a sphere.
Species make_species(const SpeciesIn& s) {
  return s.shape == "spheroid" ? make_spheroid(s.name, s.radius, s.aspect_ratio, s.density, s.fixed)
                               : make_sphere(s.name, s.radius, s.density, s.fixed);
}

// Explicit particles must not overlap, unless both are fixed. A uniform grid of cells at least
// one contact distance wide (bounding radii); the first overlap in file order (i, then j) is
// reported. Touching bodies (overlap below 1e-9 of the radii sum, i.e. round-off) are accepted.
// Pairs with a spheroid are measured with the exact pair kernel (pair_kernels.hpp).
void check_overlaps(const Ctx& ctx, const BoxParams& b, const std::vector<Species>& species, const Domain& d) {
  const int n = static_cast<int>(b.particles.size());
  if (n < 2) return;
  double r_max = 0.0;
  for (const auto& p : b.particles) r_max = std::max(r_max, species[p.s].radius);
  std::array<int, 3> dims{};
  for (int k = 0; k < 3; ++k)
    dims[k] = std::clamp(static_cast<int>(d.length()[k] / (2 * r_max)), 1, 1024);
  auto cell_of = [&](const Vec3& x, int k) {
    return std::clamp(static_cast<int>((x[k] - d.lo[k]) / d.length()[k] * dims[k]), 0, dims[k] - 1);
  };
  auto key = [&](int cx, int cy, int cz) { return (std::int64_t(cz) * dims[1] + cy) * dims[0] + cx; };
  std::unordered_map<std::int64_t, std::vector<int>> cells;
  for (int i = 0; i < n; ++i) {
    const Vec3& x = b.particles[i].x;
    cells[key(cell_of(x, 0), cell_of(x, 1), cell_of(x, 2))].push_back(i);
  }
  for (int i = 0; i < n; ++i) {
    const ParticleIn& p = b.particles[i];
    std::vector<std::int64_t> near;
    for (int oz = -1; oz <= 1; ++oz)
      for (int oy = -1; oy <= 1; ++oy)
        for (int ox = -1; ox <= 1; ++ox) {
          std::array<int, 3> c{cell_of(p.x, 0) + ox, cell_of(p.x, 1) + oy, cell_of(p.x, 2) + oz};
          bool inside = true;
          for (int k = 0; k < 3; ++k) {
            if (d.periodic[k]) c[k] = (c[k] + dims[k]) % dims[k];
            else if (c[k] < 0 || c[k] >= dims[k]) inside = false;
          }
          if (inside) near.push_back(key(c[0], c[1], c[2]));
        }
    std::sort(near.begin(), near.end());
    near.erase(std::unique(near.begin(), near.end()), near.end());
    int first = n;
    double dist = 0.0, sum = 0.0;
    for (auto c : near) {
      auto it = cells.find(c);
      if (it == cells.end()) continue;
      for (int j : it->second) {
        const ParticleIn& q = b.particles[j];
        if (j <= i || j >= first || (b.species[p.s].fixed && b.species[q.s].fixed)) continue;
        const Species &sp = species[p.s], &sq = species[q.s];
        const double rs = sp.radius + sq.radius;
        const Vec3 sep = separation(d, p.x, q.x);
        const double dd = sep.norm();
        if (sp.is_sphere() && sq.is_sphere()) {
          if (rs - dd > 1e-9 * rs) first = j, dist = dd, sum = rs;
        } else if (dd < rs) {
          const ContactGeometry g = pair_geometry(sp, Pose{p.x, quaternion(p.q)}, sq, Pose{p.x + sep, quaternion(q.q)});
          const double scale = sp.min_semi_axis() + sq.min_semi_axis();
          if (g.delta > 1e-9 * scale) first = j, dist = g.delta, sum = -1.0;
        }
      }
    }
    if (first < n && sum < 0.0)
      fail(ctx.origin + ": particles[" + std::to_string(i) + "] and particles[" + std::to_string(first) +
           "] overlap by " + approx(dist) + " (exact spheroid contact" +
           (d.periodic[0] || d.periodic[1] || d.periodic[2] ? ", nearest periodic image" : "") +
           "); allowed: bodies that do not overlap, unless both particles are fixed");
    if (first < n)
      fail(ctx.origin + ": particles[" + std::to_string(i) + "] and particles[" +
           std::to_string(first) + "] overlap by " + approx(sum - dist) + " (centre distance " +
           approx(dist) + " < sum of radii " + approx(sum) +
           (d.periodic[0] || d.periodic[1] || d.periodic[2] ? ", nearest periodic image" : "") +
           "); allowed: centre distance >= sum of radii, unless both particles are fixed");
  }
}

void build_box(const Ctx& ctx, const BoxParams& b, Model& m, State& initial) {
  for (const auto& s : b.species) m.species.push_back(make_species(s));
  m.domain.lo = b.lo;
  m.domain.hi = b.hi;
  m.domain.periodic = b.periodic;
  m.wall = WallMotion{};
  m.drum_radius = 0.0;
  Schedule& s = m.schedule;
  s.insert_count.assign(b.species.size(), 0);
  for (const auto& in : b.inserts) s.insert_count[in.s] = static_cast<int>(in.count);
  s.insert_speed = b.inserts.empty() ? 0.0 : b.inserts[0].speed;
  s.settle_min_time = s.settle_max_time = s.settle_ke = 0.0;  // no settle stage
  s.run_time = b.end_time;
  m.output.start = b.output_start;
  m.output.contacts_start = b.contacts_start;
  m.output.tracks_start = b.tracks_start;
  m.output.end = b.end_time;
  check_overlaps(ctx, b, m.species, m.domain);

  initial.resize(static_cast<int>(b.particles.size()));
  int i = 0;
  for (const bool fixed : {false, true}) {  // bulk first, then fixed, file order within each
    for (const auto& p : b.particles) {
      if (b.species[p.s].fixed != fixed) continue;
      initial.species[i] = p.s;
      initial.x[i] = p.x;
      initial.v[i] = p.v;
      initial.w[i] = p.w;
      if (!b.species[p.s].fixed && m.species[p.s].shape == Shape::Spheroid) initial.q[i] = quaternion(p.q);
      if (fixed) initial.x_ref[i] = p.x;
      ++i;
    }
    if (!fixed) initial.n_bulk = i;
  }
}

void write_box(const BoxParams& b, Writer& w) {
  w.section("box");
  w.key("lo", b.lo);
  w.key("hi", b.hi);
  w.key("periodic", b.periodic);
  w.key("end_time", b.end_time);
  w.key("output_start", b.output_start);
  w.key("contacts_start", b.contacts_start);
  w.key("tracks_start", b.tracks_start);
  for (const auto& s : b.species) {
    w.array_entry("species");
    w.key("name", s.name);
    w.key("shape", s.shape);
    w.key("radius", s.radius);
    w.key("aspect_ratio", s.aspect_ratio);
    w.key("density", s.density);
    w.key("fixed", s.fixed);
  }
  for (const auto& in : b.inserts) {
    w.array_entry("insert");
    w.key("species", in.species);
    w.key("count", in.count);
    w.key("speed", in.speed);
  }
  for (const auto& p : b.particles) {
    w.array_entry("particles");
    w.key("species", p.species);
    w.key("position", p.x);
    w.key("velocity", p.v);
    w.key("angular_velocity", p.w);
    w.key("orientation", p.q);
  }
}

// On a periodic axis a particle must meet at most one image of another within contact + skin
// range, which a minimum-image neighbour list relies on: length >= 2 (2 r_max + skin).
void check_periodic_lengths(const Ctx& ctx, const Model& m) {
  double r_max = 0.0;
  for (const auto& s : m.species) r_max = std::max(r_max, s.radius);
  const double need = 2 * (2 * r_max + m.skin);
  for (int k = 0; k < 3; ++k) {
    const double len = m.domain.length()[k];
    if (!m.domain.periodic[k] || len >= need) continue;
    const std::string key = m.scene_kind == "drum" ? "drum.depth" : "box.hi";
    fail(ctx.origin + ": " + key + ": the periodic " + kAxis[k] + " axis is " + fmt(len) +
         " long; allowed: a length >= 2 (2 r_max + skin) = " + fmt(need) +
         " (r_max the largest particle radius), so that a particle meets one periodic image only");
  }
}

}  // namespace

Scene parse_scene(const std::string& toml_text, const std::string& origin, const Overrides& ov) {
  Ctx ctx{origin, {}};
  toml::table root = parse_toml(toml_text, origin);
  apply_overrides(ctx, root, ov);

  Common c;
  const Reader top(ctx, &root, "");
  c.kind = top.text("kind", "drum", {"drum", "box"});
  check_keys(ctx, root, c.kind);
  c.seed = top.integer("seed", 1, 0, std::numeric_limits<std::int64_t>::max());
  const Reader gravity(ctx, table_of(root, "gravity"), "gravity");
  c.g = gravity.vec3("g", Vec3(0.0, 0.0, -1.0));
  if (c.kind == "drum" && !(c.g.norm() > 0.0))
    gravity.invalid("g", fmt(c.g), "leaves the drum without a rotation speed",
                    "|g| > 0 in a drum scene (omega = sqrt(froude |g| / radius))");

  Scene scene;
  Model& m = scene.model;
  m.gravity = c.g;
  Writer w;
  DrumParams drum;
  BoxParams box;
  if (c.kind == "drum") {
    drum = read_drum(Reader(ctx, table_of(root, "drum"), "drum"),
                     Reader(ctx, table_of(root, "fill"), "fill"));
    build_drum(drum, m, scene.initial);
  } else {
    read_box_section(Reader(ctx, table_of(root, "box"), "box"), box);
    read_species(ctx, root, box);
    read_particles(ctx, root, box);
    read_inserts(ctx, root, box);
  }

  std::optional<double> ref_default;
  if (c.kind == "drum") ref_default = m.species[0].mass;
  for (const auto& s : box.species)
    if (!s.fixed && !ref_default) ref_default = make_species(s).mass;
  read_contact(Reader(ctx, table_of(root, "contact"), "contact"), ref_default, c);
  read_time_output(Reader(ctx, table_of(root, "time"), "time"),
                   Reader(ctx, table_of(root, "output"), "output"), c);
  if (c.kind == "box") build_box(ctx, box, m, scene.initial);

  m.dt = c.dt;
  m.skin = c.skin;
  m.rebuild = c.rebuild == "two_largest" ? Model::Rebuild::TwoLargest : Model::Rebuild::HalfSkin;
  m.max_overlap = c.max_overlap;
  m.solver = c.solver;
  m.laws = make_laws(c, m.species);
  m.output.interval = c.interval;
  m.output.contacts = c.contacts;
  m.output.contacts_every = multiple(c.contacts_interval, c.interval);
  m.output.tracks_every = c.tracks_interval > 0.0 ? multiple(c.tracks_interval, c.interval) : 0;
  m.output.precision = c.precision == "single" ? Precision::Single
                       : c.precision == "fixed" ? Precision::Fixed
                                                : Precision::Double;
  m.output.decimals = static_cast<int>(c.decimals);
  m.output.checkpoint_interval_wall = c.checkpoint;
  m.output.progress_interval_wall = c.progress;
  m.seed = static_cast<std::uint64_t>(c.seed);
  m.scene_text = toml_text;
  m.scene_path = origin;
  m.scene_kind = c.kind;
  check_periodic_lengths(ctx, m);

  write_common(c, w);
  if (c.kind == "drum") write_drum(drum, w);
  else write_box(box, w);
  m.resolved_toml = w.str();

  scene.initial.stage = Stage::Insert;
  scene.initial.time = 0.0;
  return scene;
}

Scene load_scene(const std::string& path, const Overrides& ov) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    fail("cannot open scene file '" + path + "': " + std::strerror(EISDIR));
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) fail("cannot open scene file '" + path + "': " + std::strerror(errno));
  std::string text;
  char buf[65536];
  std::size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, got);
  const bool bad = std::ferror(f);
  const int err = errno;
  std::fclose(f);
  if (bad) fail("cannot read scene file '" + path + "': " + std::strerror(err));
  return parse_scene(text, path, ov);
}

}  // namespace tumbler
