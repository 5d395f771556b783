// Integration tests of the tumbler-fit executable and the report script: exit codes and messages
// on bad input, the contents of fit.json and residuals.h5 against the synthetic truth, and the
// report's figures on a synthetic fields file written by pipeline/synthetic_fields.py.
#include "h5file.hpp"
#include "synthetic_fields.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

using namespace tumbler::fit;
using namespace tumbler::fit::testing;
namespace fs = std::filesystem;

namespace {

struct TempDir {
  fs::path path;
  TempDir() {
    std::string t = (fs::path(::testing::TempDir()) / "tumbler_fitcli_XXXXXX").string();
    path = mkdtemp(t.data()) ? fs::path(t) : fs::path();
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string operator/(const std::string& n) const { return (path / n).string(); }
};

const std::string kFit = std::string(TUMBLER_BINARY_DIR) + "/fit/tumbler-fit";

// Runs a shell command; returns its exit status, stderr in *err.
int run(const std::string& cmd, const std::string& err_file, std::string* err = nullptr) {
  const int st = std::system((cmd + " >/dev/null 2>" + err_file).c_str());
  if (err) {
    std::ifstream in(err_file);
    std::stringstream ss;
    ss << in.rdbuf();
    *err = ss.str();
  }
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

}  // namespace

TEST(FitCli, WritesFitJsonAndResidualMap) {
  TempDir dir;
  SyntheticSpec sp;
  sp.c = 1.7;
  sp.blocks = 10;
  sp.noise = 3e-3;
  sp.nx = sp.nz = 60;
  const SyntheticTruth t = write_synthetic_fields(dir / "fields.h5", sp);
  std::string err;
  ASSERT_EQ(run(kFit + " " + (dir / "fields.h5") + " -o " + (dir / "out") + " --loss cauchy --loss-scale 2.5", dir / "err", &err), 0) << err;
  const nlohmann::json j = read_json(dir / "out/fit.json");
  const double c = j["c"], s_cov = j["sigma_c_covariance"], s_boot = j["sigma_c_bootstrap"];
  EXPECT_LT(std::fabs(c - sp.c), 2 * s_cov);
  EXPECT_NEAR(s_cov / (sp.noise / std::sqrt(10.0 * t.sum_x2)), 1.0, 0.25);
  EXPECT_GT(s_boot, 0.0);
  EXPECT_EQ(j["n_points"], 2 * t.layer_points);
  EXPECT_EQ(j["loss"], "cauchy");
  EXPECT_EQ(j["loss_scale"], 2.5);
  EXPECT_EQ(j["bootstrap"]["blocks"], 10);
  EXPECT_LT(j["momentum_check"].get<double>(), 1e-12);
  EXPECT_TRUE(j["momentum_check_ok"].get<bool>());
  EXPECT_GT(j["R2"].get<double>(), 0.9);

  // residual = c φ w − (Φ_k + Φ_g) in the layer, NaN outside; spheroids' = −spheres'.
  h5file::File r = h5file::File::open_read(dir / "out/residuals.h5");
  const auto rs = r.read_f64("/residuals/spheres/residual").values;
  const auto re = r.read_f64("/residuals/spheroids/residual").values;
  h5file::File f = h5file::File::open_read(dir / "fields.h5");
  const auto pk = f.read_f64("/fields/spheres/Phi_k").values, pg = f.read_f64("/fields/spheres/Phi_g").values;
  std::size_t checked = 0;
  for (std::size_t p = 0; p < t.flowing.size(); ++p) {
    if (!t.flowing[p]) {
      EXPECT_TRUE(std::isnan(rs[p]));
      continue;
    }
    EXPECT_NEAR(rs[p], c * t.x_s[p] - (pk[p] + pg[p]), 1e-12);
    EXPECT_NEAR(re[p], -rs[p], 1e-12);
    ++checked;
  }
  EXPECT_EQ(checked, t.layer_points);
}

TEST(FitCli, OneBlockGivesNoBootstrapNumber) {
  TempDir dir;
  SyntheticSpec sp;
  sp.blocks = 1;
  write_synthetic_fields(dir / "fields.h5", sp);
  std::string err;
  ASSERT_EQ(run(kFit + " " + (dir / "fields.h5") + " -o " + (dir / "out"), dir / "err", &err), 0) << err;
  const nlohmann::json j = read_json(dir / "out/fit.json");
  EXPECT_TRUE(j["sigma_c_bootstrap"].is_null());
  EXPECT_NE(j["bootstrap"]["note"].get<std::string>().find("blocks@count' is 1"), std::string::npos);
  EXPECT_NE(err.find("no bootstrap"), std::string::npos);
}

// Bad files and bad options: exit 2, the message names the file and the dataset; no fit.json.
TEST(FitCli, BadInputExitsTwoWithAClearMessage) {
  TempDir dir;
  const std::vector<std::pair<Defect, std::string>> cases = {
      {Defect::NoFlowingLayer, "/fields/bulk/flowing"},
      {Defect::NaNInLayer, "/fields/spheres/Phi_g"},
      {Defect::FormatMajor2, "/@format_version"},
      {Defect::MissingDataset, "/fields/spheroids/Phi_k"},
  };
  for (const auto& [defect, dataset] : cases) {
    SyntheticSpec sp;
    sp.defect = defect;
    const std::string path = dir / "bad.h5";
    write_synthetic_fields(path, sp);
    std::string err;
    EXPECT_EQ(run(kFit + " " + path + " -o " + (dir / "out"), dir / "err", &err), 2) << err;
    EXPECT_NE(err.find(path), std::string::npos) << err;
    EXPECT_NE(err.find(dataset), std::string::npos) << err;
    EXPECT_FALSE(fs::exists(dir / "out/fit.json"));
  }
  SyntheticSpec ok;
  write_synthetic_fields(dir / "ok.h5", ok);
  std::string err;
  EXPECT_EQ(run(kFit + " " + (dir / "ok.h5") + " -o " + (dir / "o") + " --loss l2", dir / "err", &err), 2);
  EXPECT_NE(err.find("huber, cauchy, soft_l1, none"), std::string::npos) << err;
  EXPECT_EQ(run(kFit + " " + (dir / "ok.h5") + " -o " + (dir / "o") + " --loss-scale -1", dir / "err", &err), 2);
  EXPECT_NE(err.find("--loss-scale"), std::string::npos) << err;
  EXPECT_EQ(run(kFit + " " + (dir / "missing.h5") + " -o " + (dir / "o"), dir / "err", &err), 2);
  EXPECT_NE(err.find("missing.h5"), std::string::npos) << err;
  EXPECT_EQ(std::system((kFit + " --version | grep -q '^tumbler-fit '").c_str()), 0);
  EXPECT_EQ(run(kFit + " " + (dir / "ok.h5") + " -o " + (dir / "o") + " --seed -1", dir / "err", &err), 2);
  EXPECT_NE(err.find("--seed"), std::string::npos) << err;
  EXPECT_NE(err.find(">= 0"), std::string::npos) << err;
}

// The report on a fields file from pipeline/synthetic_fields.py (c = 2): every figure it can draw
// without a trajectory, and report.md with the fitted c.
TEST(Report, DrawsEveryFigureOnSyntheticFields) {
  const std::string py = "/usr/bin/python3";
  if (std::system((py + " -c 'import numpy, h5py, matplotlib' 2>/dev/null").c_str()) != 0)
    GTEST_SKIP() << "Debian's python3-numpy/h5py/matplotlib missing (scripts/deps.sh installs them)";
  TempDir dir;
  const std::string src = TUMBLER_SOURCE_DIR;
  std::string err;
  ASSERT_EQ(run(py + " " + src + "/pipeline/synthetic_fields.py " + (dir / "cg") + " --c 2.0 --blocks 8", dir / "err", &err), 0) << err;
  ASSERT_EQ(run(kFit + " " + (dir / "cg/fields.h5") + " -o " + (dir / "fit"), dir / "err", &err), 0) << err;
  const nlohmann::json j = read_json(dir / "fit/fit.json");
  EXPECT_LT(std::fabs(j["c"].get<double>() - 2.0), 3 * j["sigma_c_covariance"].get<double>());
  ASSERT_EQ(run(py + " " + src + "/pipeline/report.py --fields " + (dir / "cg/fields.h5") + " --cg-summary " +
                    (dir / "cg/cg-summary.json") + " --fit " + (dir / "fit") + " -o " + (dir / "report"),
                dir / "err", &err),
            0)
      << err;
  for (const char* png : {"phi_s.png", "stress_fractions.png", "percolation.png", "residuals.png"})
    EXPECT_GT(fs::exists(dir / ("report/" + std::string(png))) ? fs::file_size(dir / ("report/" + std::string(png))) : 0u,
              10000u)
        << png;
  std::ifstream md(dir / "report/report.md");
  std::stringstream ss;
  ss << md.rdbuf();
  char c_text[32];
  std::snprintf(c_text, sizeof c_text, "%.4g", j["c"].get<double>());
  EXPECT_NE(ss.str().find(std::string("| c (drag coefficient) | ") + c_text), std::string::npos) << ss.str();
  EXPECT_NE(ss.str().find("bed.png: no trajectory given"), std::string::npos);
}
