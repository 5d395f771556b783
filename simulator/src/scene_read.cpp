// Typed, range-checked reading of TOML values (Reader) and the writer of the resolved document
// (Writer), shared by the scene parser (scene.cpp, scene_drum.cpp).
//
// Every message has one shape, so users (and tests) can rely on it:
//   <file>: <key> = <value> <problem>; allowed: <what is allowed> (line N)
// with "(set by an override)" in place of the line when the value came from the command line.
// Numbers are printed as the shortest text that reads back as the same double (std::to_chars),
// which is also what makes the resolved document round-trip exactly.
#include "scene_detail.hpp"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cmath>
#include <sstream>

namespace tumbler::scene_detail {

std::string fmt(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  std::string s(buf, res.ptr);
  if (s.find_first_of(".en") == std::string::npos) s += ".0";  // "100" -> "100.0"; inf, nan keep
  return s;
}

std::string fmt(const Vec3& v) {
  // Appended piece by piece: the chained operator+ trips GCC 12's false -Wrestrict warning.
  std::string s = "[";
  s.append(fmt(v.x())).append(", ").append(fmt(v.y())).append(", ").append(fmt(v.z())).append("]");
  return s;
}

std::string toml_quote(std::string_view s) {
  std::string out = "\"";
  for (const char ch : s) {
    const auto c = static_cast<unsigned char>(ch);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\b': out += "\\b"; break;
      case '\t': out += "\\t"; break;
      case '\n': out += "\\n"; break;
      case '\f': out += "\\f"; break;
      case '\r': out += "\\r"; break;
      default:
        if (c < 0x20 || c == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += ch;
        }
    }
  }
  return out + "\"";
}

void fail(const std::string& msg) { throw SceneError(msg); }

// ---- Range ----

bool Range::contains(double v) const {
  if (lo_open ? !(v > lo) : !(v >= lo)) return false;
  if (hi_open ? !(v < hi) : !(v <= hi)) return false;
  return true;
}

namespace {
// A bound as a reader would write it: "0", "1", "0.1" (no ".0" suffix).
std::string bound(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}
}  // namespace

std::string Range::text(std::string_view key) const {
  const std::string lo_s = lo_name.empty() ? bound(lo) : lo_name;
  const std::string hi_s = hi_name.empty() ? bound(hi) : hi_name;
  const bool has_lo = lo > -kInf, has_hi = hi < kInf;
  const std::string k(key);
  if (has_lo && has_hi)
    return lo_s + (lo_open ? " < " : " <= ") + k + (hi_open ? " < " : " <= ") + hi_s;
  if (has_lo) return k + (lo_open ? " > " : " >= ") + lo_s;
  if (has_hi) return k + (hi_open ? " < " : " <= ") + hi_s;
  return k + " any finite number";
}

Range positive() { return Range{0.0, kInf, true, false, {}, {}}; }
Range non_negative() { return Range{0.0, kInf, false, false, {}, {}}; }
Range closed(double lo, double hi) { return Range{lo, hi, false, false, {}, {}}; }

// ---- Reader ----

namespace {

// A node as the user would recognise it in the file.
std::string show(const toml::node& n) {
  if (auto i = n.as_integer()) return std::to_string(i->get());
  if (auto f = n.as_floating_point()) return fmt(f->get());
  if (auto s = n.as_string()) return toml_quote(s->get());
  if (auto b = n.as_boolean()) return b->get() ? "true" : "false";
  if (auto a = n.as_array()) {
    std::string out = "[";
    for (std::size_t i = 0; i < a->size(); ++i) out += (i ? ", " : "") + show(*a->get(i));
    return out + "]";
  }
  std::ostringstream os;
  os << toml::node_view<const toml::node>(&n);
  return os.str();
}

std::string type_name(const toml::node& n) {
  std::ostringstream os;
  os << n.type();
  return os.str();
}

}  // namespace

Reader::Reader(const Ctx& ctx, const toml::table* table, std::string prefix)
    : ctx_(&ctx), table_(table), prefix_(std::move(prefix)) {}

const toml::node* Reader::node(std::string_view key) const {
  return table_ ? table_->get(key) : nullptr;
}

bool Reader::has(std::string_view key) const { return node(key) != nullptr; }

std::string Reader::path(std::string_view key) const {
  return prefix_.empty() ? std::string(key) : prefix_ + "." + std::string(key);
}

std::string Reader::where(std::string_view key) const {
  if (ctx_->overridden.count(path(key))) return " (set by an override)";
  const toml::node* n = node(key);
  if (n && n->source().begin.line > 0) return " (line " + std::to_string(n->source().begin.line) + ")";
  return "";
}

void Reader::out_of_range(std::string_view key, const std::string& value,
                          const std::string& allowed) const {
  fail(ctx_->origin + ": " + path(key) + " = " + value + " is out of range; allowed: " + allowed +
       where(key));
}

void Reader::invalid(std::string_view key, const std::string& value, const std::string& problem,
                     const std::string& allowed) const {
  fail(ctx_->origin + ": " + path(key) + " = " + value + " " + problem + "; allowed: " + allowed +
       where(key));
}

void Reader::wrong_type(std::string_view key, const toml::node& n, const std::string& allowed) const {
  fail(ctx_->origin + ": " + path(key) + " = " + show(n) + " has the wrong type (" + type_name(n) +
       "); allowed: " + allowed + where(key));
}

void Reader::missing(std::string_view key, const std::string& allowed) const {
  fail(ctx_->origin + ": " + path(key) + " is required but missing; allowed: " + allowed);
}

double Reader::real(std::string_view key, std::optional<double> def, const Range& r) const {
  const toml::node* n = node(key);
  const std::string allowed = r.text(key);
  if (!n) {
    if (!def) missing(key, allowed);
    return *def;
  }
  double v = 0.0;
  if (auto i = n->as_integer()) {
    v = static_cast<double>(i->get());
  } else if (auto f = n->as_floating_point()) {
    v = f->get();
  } else {
    wrong_type(key, *n, "a number with " + allowed);
  }
  if (!std::isfinite(v) || !r.contains(v)) out_of_range(key, show(*n), allowed);
  return v;
}

std::int64_t Reader::integer(std::string_view key, std::optional<std::int64_t> def, std::int64_t lo,
                             std::int64_t hi) const {
  const std::string k(key);
  const std::string allowed = hi == std::numeric_limits<std::int64_t>::max()
                                  ? "an integer " + k + " >= " + std::to_string(lo)
                                  : "an integer " + std::to_string(lo) + " <= " + k +
                                        " <= " + std::to_string(hi);
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, allowed);
    return *def;
  }
  auto i = n->as_integer();
  if (!i) wrong_type(key, *n, allowed);
  if (i->get() < lo || i->get() > hi) out_of_range(key, show(*n), allowed);
  return i->get();
}

bool Reader::boolean(std::string_view key, std::optional<bool> def) const {
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, "true or false");
    return *def;
  }
  auto b = n->as_boolean();
  if (!b) wrong_type(key, *n, "true or false");
  return b->get();
}

std::string Reader::text(std::string_view key, std::optional<std::string> def,
                         const std::vector<std::string>& allowed) const {
  std::string allowed_text;
  for (std::size_t i = 0; i < allowed.size(); ++i)
    allowed_text += (i ? (i + 1 == allowed.size() ? " or " : ", ") : "") + toml_quote(allowed[i]);
  if (allowed.empty()) allowed_text = "a non-empty string";
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, allowed_text);
    return *def;
  }
  auto s = n->as_string();
  if (!s) wrong_type(key, *n, allowed_text);
  const std::string& v = s->get();
  const bool ok = allowed.empty() ? !v.empty()
                                  : std::find(allowed.begin(), allowed.end(), v) != allowed.end();
  if (!ok) invalid(key, toml_quote(v), "is not allowed", allowed_text);
  return v;
}

std::vector<double> Reader::numbers(std::string_view key, std::size_t count,
                                    const std::string& allowed) const {
  const toml::node* n = node(key);
  auto a = n->as_array();
  if (!a || a->size() != count) wrong_type(key, *n, allowed);
  std::vector<double> out;
  for (const toml::node& e : *a) {
    if (auto i = e.as_integer()) {
      out.push_back(static_cast<double>(i->get()));
    } else if (auto f = e.as_floating_point()) {
      out.push_back(f->get());
    } else {
      wrong_type(key, *n, allowed);
    }
    if (!std::isfinite(out.back())) out_of_range(key, show(*n), allowed);
  }
  return out;
}

Vec3 Reader::vec3(std::string_view key, std::optional<Vec3> def) const {
  const std::string allowed = "an array of 3 finite numbers [x, y, z]";
  if (!node(key)) {
    if (!def) missing(key, allowed);
    return *def;
  }
  const auto v = numbers(key, 3, allowed);
  return Vec3(v[0], v[1], v[2]);
}

std::array<bool, 3> Reader::bool3(std::string_view key,
                                  std::optional<std::array<bool, 3>> def) const {
  const std::string allowed = "an array of 3 booleans [x, y, z]";
  const toml::node* n = node(key);
  if (!n) {
    if (!def) missing(key, allowed);
    return *def;
  }
  auto a = n->as_array();
  if (!a || a->size() != 3) wrong_type(key, *n, allowed);
  std::array<bool, 3> out{};
  for (std::size_t k = 0; k < 3; ++k) {
    auto b = a->get(k)->as_boolean();
    if (!b) wrong_type(key, *n, allowed);
    out[k] = b->get();
  }
  return out;
}

std::array<double, 4> Reader::quat(std::string_view key) const {
  const std::string allowed = "a unit quaternion [w, x, y, z] (|q| = 1 within 1e-9)";
  if (!node(key)) return {1.0, 0.0, 0.0, 0.0};
  const auto v = numbers(key, 4, allowed);
  const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
  if (!(std::abs(norm - 1.0) <= 1e-9))
    invalid(key, show(*node(key)), "is not a unit quaternion (|q| = " + fmt(norm) + ")", allowed);
  return {v[0], v[1], v[2], v[3]};
}

// ---- Writer ----

void Writer::comment(std::string_view text) { out_ += "# " + std::string(text) + "\n"; }
void Writer::section(std::string_view name) { out_ += "\n[" + std::string(name) + "]\n"; }
void Writer::array_entry(std::string_view name) { out_ += "\n[[" + std::string(name) + "]]\n"; }

void Writer::key(std::string_view k, double v) { out_ += std::string(k) + " = " + fmt(v) + "\n"; }
void Writer::key(std::string_view k, std::int64_t v) {
  out_ += std::string(k) + " = " + std::to_string(v) + "\n";
}
void Writer::key(std::string_view k, bool v) {
  out_ += std::string(k) + (v ? " = true\n" : " = false\n");
}
void Writer::key(std::string_view k, const std::string& v) {
  out_ += std::string(k) + " = " + toml_quote(v) + "\n";
}
void Writer::key(std::string_view k, const Vec3& v) { out_ += std::string(k) + " = " + fmt(v) + "\n"; }
void Writer::key(std::string_view k, const std::array<bool, 3>& v) {
  out_ += std::string(k) + " = [" + (v[0] ? "true" : "false") + ", " + (v[1] ? "true" : "false") +
          ", " + (v[2] ? "true" : "false") + "]\n";
}
void Writer::key(std::string_view k, const std::array<double, 4>& v) {
  out_ += std::string(k) + " = [" + fmt(v[0]) + ", " + fmt(v[1]) + ", " + fmt(v[2]) + ", " +
          fmt(v[3]) + "]\n";
}

}  // namespace tumbler::scene_detail
