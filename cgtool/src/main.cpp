// tumbler-cg: coarse-grain a trajectory into partial fields, segregation terms and S.
//   tumbler-cg TRAJECTORY.h5 -o OUTDIR [-c cg.toml] [--set key=value]... [-j THREADS] [-q]
// Exit codes: 0 done, 2 bad input (file, option), 1 anything else (e.g. cannot write output).
#include "coarse_grain.hpp"
#include "errors.hpp"
#include "output.hpp"

#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <iostream>

int main(int argc, char** argv) {
  CLI::App app{"tumbler-cg: coarse-grained partial fields, segregation terms and index from a trajectory"};
  app.set_version_flag("--version", std::string("tumbler-cg ") + TUMBLER_VERSION);
  std::string input, outdir, config;
  std::vector<std::string> sets;
  int threads = 1;
  bool quiet = false;
  app.add_option("trajectory", input, "trajectory file (docs/trajectory-format.md)")->required();
  app.add_option("-o,--output", outdir, "output directory (fields.h5, cg-summary.json, vti/)")->required();
  app.add_option("-c,--config", config, "options file (TOML)");
  app.add_option("--set", sets, "override an option, key=value (e.g. kernel.width=0.5)");
  app.add_option("-j,--threads", threads, "threads")->capture_default_str()->check(CLI::Range(1, 1024));
  app.add_flag("-q,--quiet", quiet, "no progress line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    tumbler::cg::Options o = tumbler::cg::parse_options(config, sets);
    tumbler::cg::RunResult r = tumbler::cg::coarse_grain(input, o, threads, !quiet);
    for (const auto& n : r.notes) std::fprintf(stderr, "tumbler-cg: note: %s\n", n.c_str());
    tumbler::cg::write_outputs(r, outdir);
    if (!quiet) {
      // One half rotation has no standard error: say so rather than print "± nan".
      char s_text[96];
      if (std::isfinite(r.S_sem)) std::snprintf(s_text, sizeof s_text, "%g ± %g", r.S_mean, r.S_sem);
      else std::snprintf(s_text, sizeof s_text, "%g (one half rotation: no standard error)", r.S_mean);
      std::fprintf(stderr, "tumbler-cg: %lld frames in %.2f s; S = %s; wrote %s/fields.h5\n",
                   static_cast<long long>(r.frames), r.seconds, s_text, outdir.c_str());
    }
    return 0;
  } catch (const tumbler::cg::InputError& e) {
    std::fprintf(stderr, "tumbler-cg: error: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tumbler-cg: error: %s\n", e.what());
    return 1;
  }
}
