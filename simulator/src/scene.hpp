// Scene files (TOML) -> Model + initial State. Every key, unit, default and allowed range is listed
// in docs/scene.md. Bad input throws SceneError whose message names the file, the key and what is
// allowed; tumbler-sim prints it and exits with status 2.
#pragma once

#include "model.hpp"
#include "state.hpp"

#include <map>
#include <stdexcept>
#include <string>

namespace tumbler {

class SceneError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct Scene {
  Model model;
  State initial;  // explicit particles (bulk first, then fixed) and the drum wall; bulk of a drum
                  // is inserted later by the Insert stage
};

// Overrides from the command line, "section.key" -> TOML value text, applied on top of the file
// (e.g. {"drum.aspect_ratio", "2.5"}, {"drum.rotations", "1"}). Unknown keys are errors as in a file.
using Overrides = std::map<std::string, std::string>;

// Parse scene text; `origin` names the file in messages.
Scene parse_scene(const std::string& toml_text, const std::string& origin, const Overrides& ov = {});
// Read and parse a file; a missing or unreadable file is a SceneError naming it.
Scene load_scene(const std::string& path, const Overrides& ov = {});
// The paper's drum (design.md §2) as TOML text: the built-in default scene.
std::string builtin_drum_toml();

}  // namespace tumbler
