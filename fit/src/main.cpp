// tumbler-fit: fit the drag coefficient c of the percolation model to a fields file written by
// tumbler-cg, and write OUTDIR/fit.json and OUTDIR/residuals.h5 (docs/fit.md).
// Exit codes: 0 done, 2 bad input (the message names the file and the dataset), 1 other failure.
#include "drag_fit.hpp"
#include "fields.hpp"
#include "output.hpp"

#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>

using namespace tumbler::fit;

namespace {

constexpr int kExitOk = 0, kExitFailure = 1, kExitBadInput = 2;

int run(const std::string& fields_path, const std::string& out_dir, const FitOptions& opt, int replicates,
        std::uint64_t seed, bool quiet) {
  const FieldsData d = load_fields(fields_path);
  FitRun r;
  r.fields = &d;
  r.options = opt;
  for (int v : d.flowing) r.layer_points += static_cast<std::size_t>(v);
  const std::vector<Sample> samples = make_samples(d.window, d.flowing);
  r.skipped_absent = r.layer_points * d.window.constituents.size() - samples.size();
  r.fit = fit_drag(samples, static_cast<int>(d.window.constituents.size()), opt);
  r.bootstrap = bootstrap_blocks(d, replicates, seed, opt, !quiet);
  r.momentum = momentum_check(d);

  std::filesystem::create_directories(out_dir);
  write_residuals((std::filesystem::path(out_dir) / "residuals.h5").string(), r);
  write_fit_json((std::filesystem::path(out_dir) / "fit.json").string(), r);  // last: its presence means done
  for (const std::string& w : r.fit.warnings) std::fprintf(stderr, "tumbler-fit: warning: %s\n", w.c_str());
  if (r.momentum.max_relative > kMomentumTolerance)
    std::fprintf(stderr, "tumbler-fit: warning: momentum check %.3g > %.0e at %s: the constituent and bulk fields are inconsistent\n",
                 r.momentum.max_relative, kMomentumTolerance, point_label(d, r.momentum.at_point).c_str());
  if (!r.bootstrap.done) std::fprintf(stderr, "tumbler-fit: no bootstrap: %s\n", r.bootstrap.note.c_str());
  if (!quiet) {
    if (r.fit.at_bound) {
      std::printf("c = 0: at its lower bound, not determined (unconstrained least-squares slope %.3g; no "
                  "covariance error at the bound)", r.fit.c_ols);
      if (r.bootstrap.done)
        std::printf("; bootstrap over %d blocks: %d of %d replicates at 0, σ %.3g", r.bootstrap.blocks,
                    r.bootstrap.at_zero, r.bootstrap.replicates, r.bootstrap.sigma_c);
    } else {
      std::printf("c = %.6g ± %.3g (covariance)", r.fit.c, r.fit.sigma_c_covariance);
      if (r.bootstrap.done) std::printf(" ± %.3g (bootstrap, %d blocks)", r.bootstrap.sigma_c, r.bootstrap.blocks);
    }
    std::printf(", R² = %.4f, %zu residuals, loss %s(%.3g s), s = %.3g, momentum check %.2g\n", r.fit.r2,
                r.fit.n_samples, loss_name(opt.loss).c_str(), opt.loss_scale, r.fit.residual_scale,
                r.momentum.max_relative);
    std::printf("wrote %s/fit.json, %s/residuals.h5\n", out_dir.c_str(), out_dir.c_str());
  }
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tumbler-fit: the drag coefficient c of c φ^ν (u_n^ν − u_n) = Φ_k^ν + Φ_g^ν from a fields file"};
  app.set_version_flag("--version", std::string("tumbler-fit ") + TUMBLER_VERSION);
  std::string fields_path, out_dir, loss = "huber";
  FitOptions opt;
  int replicates = 200;
  std::uint64_t seed = 1;
  bool quiet = false;
  app.add_option("fields", fields_path, "fields file written by tumbler-cg (docs/fields-format.md)")->required();
  app.add_option("-o,--out", out_dir, "output folder (fit.json, residuals.h5)")->required();
  app.add_option("--loss", loss, "robust loss: huber, cauchy, soft_l1 or none")->capture_default_str();
  app.add_option("--loss-scale", opt.loss_scale, "loss scale in units of the robust residual scale (> 0)")
      ->capture_default_str();
  app.add_option("--bootstrap", replicates, "bootstrap replicates over the time blocks (0: none)")->capture_default_str();
  // (A negative seed would wrap around to a huge unsigned one: refused, as every out-of-range value.)
  app.add_option("--seed", seed, "seed of the bootstrap's random draws, >= 0")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& v) { return v.rfind('-', 0) == 0 ? "a seed is a whole number >= 0, not " + v : std::string(); },
          "SEED >= 0"));
  app.add_flag("-q,--quiet", quiet, "no progress or summary lines");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitBadInput;
  }
  try {
    opt.loss = parse_loss(loss);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "tumbler-fit: --loss: %s\n", e.what());
    return kExitBadInput;
  }
  if (!(opt.loss_scale > 0) || !std::isfinite(opt.loss_scale)) {
    std::fprintf(stderr, "tumbler-fit: --loss-scale must be a finite number > 0, got %g\n", opt.loss_scale);
    return kExitBadInput;
  }
  if (replicates < 0) {
    std::fprintf(stderr, "tumbler-fit: --bootstrap must be >= 0, got %d\n", replicates);
    return kExitBadInput;
  }
  try {
    return run(fields_path, out_dir, opt, replicates, seed, quiet);
  } catch (const FieldsError& e) {
    std::fprintf(stderr, "tumbler-fit: %s\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tumbler-fit: error: %s\n", e.what());
    return kExitFailure;
  }
}
