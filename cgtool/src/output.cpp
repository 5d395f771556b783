// fields.h5, .vti and cg-summary.json (output.hpp).
#include "output.hpp"

#include "h5io.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace tumbler::cg {

namespace {

#ifdef TUMBLER_VERSION
constexpr const char* kVersion = TUMBLER_VERSION;
#else
constexpr const char* kVersion = "0.1.0";
#endif

std::vector<hsize_t> shape(const Grid& g, int comps) {
  std::vector<hsize_t> d = {static_cast<hsize_t>(g.nz)};
  if (g.xyz) d.push_back(static_cast<hsize_t>(g.ny));
  d.push_back(static_cast<hsize_t>(g.nx));
  if (comps == 3) d.push_back(3);
  if (comps == 9) {
    d.push_back(3);
    d.push_back(3);
  }
  return d;
}

void write_fields(h5io::Writer& w, const std::string& root, const Fields& f, const Grid& g) {
  for (const auto& [group, fields] : f.data)
    for (const auto& [name, v] : fields) w.write(root + "/" + group + "/" + name, v.data(), shape(g, field_components(name)));
  if (!f.flowing.empty()) w.write(root + "/bulk/flowing", f.flowing.data(), shape(g, 1));
}

nlohmann::json num(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

std::string base64(const unsigned char* p, std::size_t n) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  for (std::size_t i = 0; i < n; i += 3) {
    const unsigned v = (p[i] << 16) | (i + 1 < n ? p[i + 1] << 8 : 0) | (i + 2 < n ? p[i + 2] : 0);
    out += t[(v >> 18) & 63];
    out += t[(v >> 12) & 63];
    out += i + 1 < n ? t[(v >> 6) & 63] : '=';
    out += i + 2 < n ? t[v & 63] : '=';
  }
  return out;
}

// One inline binary DataArray: base64 of (UInt32 byte count, data).
template <class T>
std::string data_array(const std::string& name, const char* type, int comps, const std::vector<T>& v) {
  std::vector<unsigned char> buf(4 + v.size() * sizeof(T));
  const auto bytes = static_cast<std::uint32_t>(v.size() * sizeof(T));
  std::memcpy(buf.data(), &bytes, 4);
  if (!v.empty()) std::memcpy(buf.data() + 4, v.data(), v.size() * sizeof(T));
  std::ostringstream s;
  s << "        <DataArray type=\"" << type << "\" Name=\"" << name << "\" NumberOfComponents=\"" << comps
    << "\" format=\"binary\">" << base64(buf.data(), buf.size()) << "</DataArray>\n";
  return s.str();
}

}  // namespace

void write_fields_h5(const RunResult& r, const std::string& path) {
  h5io::Writer w(path);
  const Grid& g = r.grid;
  w.attr("/", "format_version", std::vector<std::int32_t>{1, 0});
  w.attr("/", "creator", std::string("tumbler-cg ") + kVersion);
  w.write("/cg/options", r.options_toml);
  w.write("/cg/input", r.input);
  w.attr("/cg", "frames", static_cast<std::int32_t>(r.frames));
  w.attr("/cg", "t_start", r.total.t_first);
  w.attr("/cg", "t_end", r.total.t_last);
  std::vector<double> x(g.nx), y(g.ny), z(g.nz);
  for (int i = 0; i < g.nx; ++i) x[i] = g.x(i);
  for (int j = 0; j < g.ny; ++j) y[j] = g.y(j);
  for (int k = 0; k < g.nz; ++k) z[k] = g.z(k);
  w.write("/grid/x", x.data(), {x.size()});
  w.write("/grid/z", z.data(), {z.size()});
  if (g.xyz) w.write("/grid/y", y.data(), {y.size()});
  w.attr("/grid", "coordinates", std::string(g.xyz ? "xyz" : "xz"));
  w.attr("/grid", "depth", g.xyz ? 1.0 : r.resolved.depth);
  w.attr("/grid", "gravity", std::vector<double>{r.gravity[0], r.gravity[1], r.gravity[2]});
  w.attr("/grid", "kernel", std::string(Kernel::type_name(r.options.kernel)));
  w.attr("/grid", "kernel_width", r.options.width);
  write_fields(w, "/fields", r.total, g);
  if (!r.halves.empty()) {
    std::vector<double> S, ts, te;
    for (const auto& h : r.halves) {
      S.push_back(h.S);
      ts.push_back(h.t_start);
      te.push_back(h.t_end);
    }
    w.write("/segregation/S", S.data(), {S.size()});
    w.write("/segregation/t_start", ts.data(), {ts.size()});
    w.write("/segregation/t_end", te.data(), {te.size()});
    w.attr("/segregation", "mean", r.S_mean);
    w.attr("/segregation", "sem", r.S_sem);
  }
  w.attr("/blocks", "count", static_cast<std::int32_t>(r.blocks.size()));
  for (std::size_t b = 0; b < r.blocks.size(); ++b) {
    const std::string root = "/blocks/" + std::to_string(b);
    write_fields(w, root + "/fields", r.blocks[b], g);
    w.attr(root, "t_start", r.blocks[b].t_first);
    w.attr(root, "t_end", r.blocks[b].t_last);
    w.attr(root, "frames", static_cast<std::int32_t>(r.blocks[b].frames));
  }
  w.close();
}

std::vector<std::string> write_vti(const RunResult& r, const std::string& dir) {
  std::filesystem::create_directories(dir);
  const Grid& g = r.grid;
  std::vector<std::string> paths;
  for (const auto& [group, fields] : r.total.data) {
    const std::string path = dir + "/" + group + ".vti";
    std::ofstream out(path);
    const double oy = g.xyz ? g.y0 : 0.0, sy = g.xyz ? g.dy : 1.0;
    out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" "
           "header_type=\"UInt32\">\n";
    out << "  <ImageData WholeExtent=\"0 " << g.nx - 1 << " 0 " << g.ny - 1 << " 0 " << g.nz - 1 << "\" Origin=\""
        << g.x0 << " " << oy << " " << g.z0 << "\" Spacing=\"" << g.dx << " " << sy << " " << g.dz << "\">\n";
    out << "    <Piece Extent=\"0 " << g.nx - 1 << " 0 " << g.ny - 1 << " 0 " << g.nz - 1 << "\">\n      <PointData>\n";
    for (const auto& [name, v] : fields) out << data_array(name, "Float64", field_components(name), v);
    if (group == "bulk" && !r.total.flowing.empty()) out << data_array("flowing", "Int32", 1, r.total.flowing);
    out << "      </PointData>\n    </Piece>\n  </ImageData>\n</VTKFile>\n";
    if (!out) throw h5io::Error("cannot write '" + path + "'");
    paths.push_back(path);
  }
  return paths;
}

nlohmann::json summary_json(const RunResult& r) {
  nlohmann::json j;
  nlohmann::json per = nlohmann::json::array();
  for (const auto& h : r.halves) per.push_back(num(h.S));
  j["S"] = {{"per_half_rotation", per}, {"mean", num(r.S_mean)}, {"sem", num(r.S_sem)}};
  nlohmann::json pk = nlohmann::json::object(), pg = nlohmann::json::object();
  for (const auto& name : r.constituents.names) {
    auto a = r.total.phi_k_mean.find(name);
    pk[name] = a == r.total.phi_k_mean.end() ? nlohmann::json(nullptr) : num(a->second);
    auto b = r.total.phi_g_mean.find(name);
    pg[name] = b == r.total.phi_g_mean.end() ? nlohmann::json(nullptr) : num(b->second);
  }
  j["Phi_k_mean"] = pk;
  j["Phi_g_mean"] = pg;
  j["frames"] = r.frames;
  j["seconds"] = r.seconds;
  j["threads"] = r.threads;
  std::ostringstream js;
  js << toml::json_formatter{toml::parse(r.options_toml)};
  j["options"] = nlohmann::json::parse(js.str());
  j["input"] = r.input;
  nlohmann::json st = nlohmann::json::object();
  for (const auto& [k, v] : r.stage_seconds) st[k] = v;
  j["stage_seconds"] = st;
  return j;
}

void write_outputs(const RunResult& r, const std::string& outdir) {
  std::filesystem::create_directories(outdir);
  write_fields_h5(r, outdir + "/fields.h5");
  write_vti(r, outdir + "/vti");
  std::ofstream js(outdir + "/cg-summary.json");
  js << summary_json(r).dump(2) << "\n";
  if (!js) throw h5io::Error("cannot write '" + outdir + "/cg-summary.json'");
}

}  // namespace tumbler::cg
