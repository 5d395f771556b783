// tumbler-cg as a program: a good run writes fields.h5 (with time blocks), cg-summary.json and
// .vti files; a stored 1.1 trajectory of tumbler-sim gives the fields stored with it; every bad
// input (other schema major version, truncated file, contact fields without contacts, a window
// the file's streams do not cover, unknown option, out-of-range values, missing files) exits
// with code 2 and a message naming the file or the key and the allowed range.
#include "h5io.hpp"
#include "synthetic.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <sys/wait.h>

namespace {

using cgtest::Frame;
using cgtest::Scene;
using cgtest::V3;

struct Result {
  int code;
  std::string err;
};

Result run(const std::string& args, const std::string& dir) {
  const std::string cmd = std::string(TUMBLER_BINARY_DIR) + "/cgtool/tumbler-cg " + args + " 2> " + dir + "/err.txt";
  const int st = std::system(cmd.c_str());
  std::ifstream in(dir + "/err.txt");
  std::stringstream ss;
  ss << in.rdbuf();
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, ss.str()};
}

// Eight particles in a box, four frames, one contact per frame (adds the particles to s).
std::vector<Frame> small_frames(Scene& s) {
  std::vector<Frame> frames;
  for (int p = 0; p < 8; ++p) {
    s.bulk_species.push_back(p % 2);
    s.bulk_mass.push_back(1.0);
  }
  for (int f = 0; f < 4; ++f) {
    Frame fr;
    fr.time = 1.0 + 0.01 * f;
    for (int p = 0; p < 8; ++p) {
      fr.x.push_back(V3{-2.0 + 0.6 * p, 1.5, -1.0 + 0.1 * f});
      fr.v.push_back(V3{0.1 * p, 0.0, 0.2});
    }
    cgtest::Contact c;
    c.i = 0;
    c.j = 1;
    c.point = V3{-1.7, 1.5, fr.x[0][2]};
    c.force = V3{-1.0, 0.0, 0.0};
    fr.contacts.push_back(c);
    frames.push_back(fr);
  }
  return frames;
}

void write_small(const std::string& path, Scene s) { cgtest::write_trajectory(path, s, small_frames(s)); }

TEST(Cli, GoodRunWritesFieldsBlocksSummaryAndVti) {
  const std::string dir = cgtest::temp_dir("cli_good");
  write_small(dir + "/t.h5", Scene{});
  Result r = run(dir + "/t.h5 -o " + dir + "/out -q -j 2 --set blocks=2 --set grid.nx=20 --set grid.nz=20", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream js(dir + "/out/cg-summary.json");
  nlohmann::json j = nlohmann::json::parse(js);
  EXPECT_EQ(j["frames"], 4);
  EXPECT_EQ(j["input"], dir + "/t.h5");
  EXPECT_EQ(j["options"]["blocks"], 2);
  EXPECT_EQ(j["options"]["grid"]["nx"], 20);
  EXPECT_EQ(j["options"]["kernel"]["type"], "lucy");
  EXPECT_TRUE(j["S"]["per_half_rotation"].is_array());
  EXPECT_TRUE(j["Phi_k_mean"].contains("spheres"));
  EXPECT_TRUE(j["Phi_g_mean"].contains("spheroids"));
  EXPECT_TRUE(j["seconds"].is_number());
  tumbler::cg::h5io::Reader f(dir + "/out/fields.h5");
  for (const char* p : {"/fields/spheres/density", "/fields/bulk/contact_stress", "/fields/spheroids/Phi_k",
                        "/fields/bulk/flowing", "/blocks/0/fields/bulk/density", "/blocks/1/fields/spheres/velocity",
                        "/grid/x", "/grid/z", "/cg/options", "/cg/input", "/segregation/S"})
    EXPECT_TRUE(f.exists(p)) << p;
  EXPECT_EQ(f.dims("/fields/bulk/contact_stress"), (std::vector<hsize_t>{20, 20, 3, 3}));
  EXPECT_EQ(f.attr_i64("/blocks", "count").at(0), 2);
  EXPECT_EQ(f.attr_i64("/", "format_version"), (std::vector<std::int64_t>{1, 0}));
  std::ifstream vti(dir + "/out/vti/bulk.vti");
  std::string head;
  std::getline(vti, head);
  EXPECT_EQ(head, "<?xml version=\"1.0\"?>");
}

TEST(Cli, OtherMajorVersionIsRefused) {
  const std::string dir = cgtest::temp_dir("cli_version");
  Scene s;
  s.version = {3, 0};
  write_small(dir + "/t.h5", s);
  Result r = run(dir + "/t.h5 -o " + dir + "/out -q", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("format version 3.0"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("reads 1.x and 2.x"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(dir + "/t.h5"), std::string::npos) << r.err;
  // Newer minor versions of both majors are read.
  for (auto v : {std::array<int, 2>{1, 7}, std::array<int, 2>{2, 0}, std::array<int, 2>{2, 3}}) {
    s.version = v;
    const std::string name = "/t" + std::to_string(v[0]) + std::to_string(v[1]);
    write_small(dir + name + ".h5", s);
    Result ok = run(dir + name + ".h5 -o " + dir + name + " -q", dir);
    EXPECT_EQ(ok.code, 0) << name << ": " << ok.err;
  }
}

TEST(Cli, TruncatedFileIsRefused) {
  const std::string dir = cgtest::temp_dir("cli_truncated");
  write_small(dir + "/t.h5", Scene{});
  std::filesystem::resize_file(dir + "/t.h5", std::filesystem::file_size(dir + "/t.h5") / 2);
  Result r = run(dir + "/t.h5 -o " + dir + "/out -q", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(dir + "/t.h5"), std::string::npos) << r.err;
  Result missing = run(dir + "/none.h5 -o " + dir + "/out -q", dir);
  EXPECT_EQ(missing.code, 2);
  EXPECT_NE(missing.err.find("does not exist"), std::string::npos) << missing.err;
}

// Contact fields of a file without contacts are refused; other fields are fine.
void contact_fields_without_contacts(int major) {
  const std::string dir = cgtest::temp_dir("cli_contacts" + std::to_string(major));
  Scene s;
  s.version = {major, 0};
  s.contacts_written = false;
  write_small(dir + "/t.h5", s);
  Result r = run(dir + "/t.h5 -o " + dir + "/out -q --set fields=density,contact_stress", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("/contacts@written = 0"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("contact_stress"), std::string::npos) << r.err;
  Result phi = run(dir + "/t.h5 -o " + dir + "/out -q --set fields=[\"Phi_k\"]", dir);
  EXPECT_EQ(phi.code, 2) << phi.err;
  // Fields without contacts are fine; the default skips the contact fields with a note.
  EXPECT_EQ(run(dir + "/t.h5 -o " + dir + "/out -q --set fields=density,kinetic_stress", dir).code, 0);
  Result def = run(dir + "/t.h5 -o " + dir + "/out2 -q", dir);
  EXPECT_EQ(def.code, 0) << def.err;
  EXPECT_NE(def.err.find("contact-stress fields"), std::string::npos) << def.err;
}

TEST(Cli, ContactFieldsWithoutContactsAreRefused) {
  for (int major : {1, 2}) {
    SCOPED_TRACE("format " + std::to_string(major) + ".0");
    contact_fields_without_contacts(major);
  }
}

TEST(Cli, WindowTheStreamsCannotServeIsRefusedNamingTheirTimes) {
  // 2.0: particle frames 1.00 .. 1.03 every 0.01, contact frames 1.02 .. 1.03.
  const std::string dir = cgtest::temp_dir("cli_window");
  Scene s;
  s.version = {2, 0};
  std::vector<Frame> frames = small_frames(s);
  cgtest::write_trajectory(dir + "/t.h5", s, frames, {frames[2], frames[3]});
  const std::string base = dir + "/t.h5 -o " + dir + "/out -q --set fields=density,contact_stress ";
  Result r = run(base + "--set window.t_start=1 --set window.t_end=1.03", dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("trajectory '" + dir + "/t.h5': window [1, 1.03] is not covered: particle frames 1 .. 1.03 "
                       "every 0.01, contact frames 1.02 .. 1.03 every 0.01; choose window.t_start/t_end within "
                       "1.02 .. 1.03"),
            std::string::npos)
      << r.err;
  // The default window is the contacts' range; kinetic fields alone take every particle frame.
  Result ok = run(base, dir);
  ASSERT_EQ(ok.code, 0) << ok.err;
  std::ifstream js(dir + "/out/cg-summary.json");
  EXPECT_EQ(nlohmann::json::parse(js)["frames"], 2);
  Result kin = run(dir + "/t.h5 -o " + dir + "/kin -q --set fields=density,kinetic_stress", dir);
  ASSERT_EQ(kin.code, 0) << kin.err;
  std::ifstream kjs(dir + "/kin/cg-summary.json");
  EXPECT_EQ(nlohmann::json::parse(kjs)["frames"], 4);
}

TEST(Cli, StoredFormat11TrajectoryGivesItsStoredFields) {
  // tests/data/README.md: a file of tumbler-sim's 1.1 writer and the fields the tool made of it
  // before it read 2.x.
  const std::string dir = cgtest::temp_dir("cli_stored11");
  const std::string data = TUMBLER_TEST_DATA_DIR;
  Result r = run(data + "/trajectory-1.1.h5 -o " + dir + "/out -q --set grid.nx=16 --set grid.nz=16 --set blocks=2",
                 dir);
  ASSERT_EQ(r.code, 0) << r.err;
  tumbler::cg::h5io::Reader got(dir + "/out/fields.h5"), want(data + "/trajectory-1.1-fields.h5");
  EXPECT_EQ(got.attr_i64("/cg", "frames").at(0), 26);
  for (const char* g : {"bulk", "spheres", "spheroids"})
    for (const char* name : {"density", "momentum", "kinetic_stress", "contact_stress"}) {
      const std::string ref = std::string("/") + g + "/" + name;
      const std::vector<double> a = got.read_f64("/fields" + ref), b = want.read_f64(ref);
      ASSERT_EQ(a.size(), b.size()) << ref;
      double scale = 0;
      for (double x : b) scale = std::max(scale, std::abs(x));
      ASSERT_GT(scale, 0.0) << ref;
      for (std::size_t k = 0; k < a.size(); ++k) ASSERT_NEAR(a[k], b[k], 1e-12 * scale) << ref << " at " << k;
    }
  const double S = want.attr_f64("/", "S").at(0);
  EXPECT_NEAR(got.attr_f64("/segregation", "mean").at(0), S, 1e-12 * std::abs(S));
}

TEST(Cli, BadOptionsNameTheKeyAndTheRange) {
  const std::string dir = cgtest::temp_dir("cli_options");
  write_small(dir + "/t.h5", Scene{});
  const std::string base = dir + "/t.h5 -o " + dir + "/out -q ";
  struct Bad {
    std::string args, expect;
  };
  const std::vector<Bad> bad = {
      {"--set foo.bar=1", "unknown option 'foo.bar'"},
      {"--set grid.nx=1", "grid.nx': allowed an integer in [2, 100000]"},
      {"--set grid.nz=2.5", "grid.nz': allowed an integer"},
      {"--set kernel.width=-1", "kernel.width': allowed a number > 0"},
      {"--set kernel.type=box", "kernel.type': allowed \"lucy\" or \"gaussian\""},
      {"--set coordinates=xy", "coordinates': allowed \"xz\" or \"xyz\""},
      {"--set stride=0", "stride': allowed an integer in [1,"},
      {"--set blocks=-1", "blocks': allowed an integer in [0,"},
      {"--set blocks=9", "blocks = 9: allowed 0 .. 4"},
      {"--set fields=density,vorticity", "fields': allowed names from"},
      {"--set window.t_start=50", "within the stored window [1.000000, 1.030000]"},
      {"--set window.t_start=50 --set window.t_end=60", "holds no frame"},
      {"--set window.t_start=1.02 --set window.t_end=1.01", "allowed t_start <= t_end"},
      {"--set grid.x_min=3 --set grid.x_max=2", "allowed min < max"},
      {"-c " + dir + "/missing.toml", "missing.toml"},
  };
  for (const Bad& b : bad) {
    Result r = run(base + b.args, dir);
    EXPECT_EQ(r.code, 2) << b.args << ": " << r.err;
    EXPECT_NE(r.err.find(b.expect), std::string::npos) << b.args << ": " << r.err;
  }
  std::ofstream(dir + "/cg.toml") << "[kernel]\nwidth = 0.5\n[grid]\nnx = 10\nspacing = 3\n";
  Result r = run(base + "-c " + dir + "/cg.toml", dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("cg.toml"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("unknown option 'grid.spacing'"), std::string::npos) << r.err;
}

}  // namespace
