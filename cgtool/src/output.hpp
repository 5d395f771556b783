// Output of a run (docs/fields-format.md): OUTDIR/fields.h5, OUTDIR/vti/<group>.vti (VTK XML
// ImageData, base64 binary point data, for ParaView) and OUTDIR/cg-summary.json.
#pragma once

#include "coarse_grain.hpp"

#include <nlohmann/json.hpp>

#include <string>

namespace tumbler::cg {

void write_fields_h5(const RunResult& r, const std::string& path);
// One file per group (constituents and bulk) of the whole-window fields; returns the paths.
std::vector<std::string> write_vti(const RunResult& r, const std::string& dir);
nlohmann::json summary_json(const RunResult& r);
void write_outputs(const RunResult& r, const std::string& outdir);

}  // namespace tumbler::cg
