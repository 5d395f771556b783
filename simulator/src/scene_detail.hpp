// Internals shared by scene.cpp (TOML reading, common sections, box scenes, resolved output) and
// scene_drum.cpp (the drum: its section, wall grid and built-in text). Not part of the public API;
// include scene.hpp instead.
//
// Reading a value goes through Reader, which knows the key's full name ("contact.restitution",
// "particles[3].position") and the file, so every error can say where it is and what is allowed.
// Unknown keys are found before any value is read (check_keys in scene.cpp), so a typo is reported
// as a typo, not as a consequence of the default that replaced it.
#pragma once

#include "scene.hpp"

#include <toml++/toml.h>

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace tumbler::scene_detail {

inline constexpr double kInf = std::numeric_limits<double>::infinity();
inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDefaultDensity = 6.0 / kPi;  // a d = 1 sphere has mass 1
// Output defaults (docs/benchmarks.md, "storage", measures them).
inline constexpr double kDefaultInterval = 0.03;
inline constexpr const char* kDefaultPrecision = "fixed";
inline constexpr std::int64_t kDefaultDecimals = 2;

// Shortest text that reads back as the same double, always with a '.' or an exponent so TOML
// keeps it a float ("1.0", "0.1", "1e-05").
std::string fmt(double v);
std::string fmt(const Vec3& v);

// An interval for a real value, with its text for messages: "0 < restitution <= 1". A bound may
// carry a name when it derives from another key ("dt <= collision_time/5 = 0.01").
struct Range {
  double lo = -kInf, hi = kInf;
  bool lo_open = false, hi_open = false;
  std::string lo_name, hi_name;
  bool contains(double v) const;
  std::string text(std::string_view key) const;
};
Range positive();                   // 0 < v
Range non_negative();               // 0 <= v
Range closed(double lo, double hi);  // lo <= v <= hi

// Where the scene text came from, and which keys the command line set (for messages).
struct Ctx {
  std::string origin;
  std::set<std::string> overridden;
};

[[noreturn]] void fail(const std::string& msg);

// Typed, range-checked access to one table: the top level (prefix ""), a section ("contact") or an
// entry of an array of tables ("species[2]"). A missing key takes `def`; no `def` means required.
class Reader {
 public:
  Reader(const Ctx& ctx, const toml::table* table, std::string prefix);

  double real(std::string_view key, std::optional<double> def, const Range& r) const;
  std::int64_t integer(std::string_view key, std::optional<std::int64_t> def, std::int64_t lo,
                       std::int64_t hi) const;
  bool boolean(std::string_view key, std::optional<bool> def) const;
  std::string text(std::string_view key, std::optional<std::string> def,
                   const std::vector<std::string>& allowed) const;  // allowed empty: any non-empty
  Vec3 vec3(std::string_view key, std::optional<Vec3> def) const;
  std::array<bool, 3> bool3(std::string_view key, std::optional<std::array<bool, 3>> def) const;
  std::array<double, 4> quat(std::string_view key) const;  // unit quaternion [w, x, y, z]
  bool has(std::string_view key) const;

  std::string path(std::string_view key) const;  // "contact.restitution"
  // "<origin>: <key> = <value> is out of range; allowed: <allowed> (line N)"
  [[noreturn]] void out_of_range(std::string_view key, const std::string& value,
                                 const std::string& allowed) const;
  // "<origin>: <key> = <value> <problem>; allowed: <allowed> (line N)"
  [[noreturn]] void invalid(std::string_view key, const std::string& value,
                            const std::string& problem, const std::string& allowed) const;
  const Ctx& ctx() const { return *ctx_; }

 private:
  const toml::node* node(std::string_view key) const;
  [[noreturn]] void wrong_type(std::string_view key, const toml::node& n,
                               const std::string& allowed) const;
  [[noreturn]] void missing(std::string_view key, const std::string& allowed) const;
  std::string where(std::string_view key) const;  // " (line N)" or " (set by an override)"
  std::vector<double> numbers(std::string_view key, std::size_t count,
                              const std::string& allowed) const;

  const Ctx* ctx_;
  const toml::table* table_;  // may be null: an absent section, every key takes its default
  std::string prefix_;
};

// Minimal TOML writer for the resolved document: sections and keys in schema order.
class Writer {
 public:
  void comment(std::string_view text);
  void section(std::string_view name);        // [name]
  void array_entry(std::string_view name);    // [[name]]
  void key(std::string_view k, double v);
  void key(std::string_view k, std::int64_t v);
  void key(std::string_view k, bool v);
  void key(std::string_view k, const std::string& v);
  void key(std::string_view k, const char* v) { key(k, std::string(v)); }
  void key(std::string_view k, const Vec3& v);
  void key(std::string_view k, const std::array<bool, 3>& v);
  void key(std::string_view k, const std::array<double, 4>& v);
  const std::string& str() const { return out_; }

 private:
  std::string out_;
};
std::string toml_quote(std::string_view s);  // a TOML basic string with escapes

// ---- the drum (scene_drum.cpp) ----

struct DrumParams {
  double radius = 15.0, depth = 6.0, wall_diameter = 0.5, froude = 0.01, aspect_ratio = 1.0;
  std::int64_t n_spheres = 1000, n_spheroids = 1000;
  double rotations = 10.0, output_rotations = 1.5, contacts_rotations = 1.5, tracks_rotations = 5.0;
  double particle_density = kDefaultDensity;
  double settle_min_time = 10.0, settle_max_time = 300.0, settle_ke = 1e-4;
};

// Reads [drum] and [fill].
DrumParams read_drum(const Reader& drum, const Reader& fill);
// Species, domain, wall motion, schedule and output window of a drum; the wall spheres in
// `initial`. Needs model.gravity (omega = sqrt(froude |g| / radius)).
void build_drum(const DrumParams& p, Model& model, State& initial);
void write_drum(const DrumParams& p, Writer& w);

// A sphere species: mass = density (4/3) pi r^3, inertia = (2/5) m r^2.
Species make_sphere(const std::string& name, double radius, double density, bool fixed);
// A spheroid species of the volume of a sphere of `radius` (symmetry axis along body x):
// mass = density (4/3) pi a b c, principal moments m (b^2 + c^2)/5, m (a^2 + c^2)/5, m (a^2 + b^2)/5.
Species make_spheroid(const std::string& name, double radius, double aspect_ratio, double density,
                      bool fixed);

}  // namespace tumbler::scene_detail
