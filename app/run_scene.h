// The scene a run file was run with: its /scene/text read back with its /scene/overrides (one
// assignment a line), as `hopperdem analyze` and `render --replay` need it.
#pragma once

#include "hopper/io/h5.h"
#include "hopper/scene.h"

#include <sstream>
#include <string>
#include <variant>
#include <vector>

namespace hopperapp {

/// The scene of the run file `rd` was opened on; a SceneError (with the file's name) if its
/// text is missing or no longer loads.
inline std::variant<hopper::Scene, hopper::SceneError> load_run_scene(const hopper::io::RunReader& rd, const std::string& file) {
    std::string text, set_text, err;
    if (!rd.read_text("/scene/text", text, err)) return hopper::SceneError{file + ": " + err};
    rd.read_text("/scene/overrides", set_text, err);
    std::vector<std::string> sets;
    std::stringstream ss(set_text);
    for (std::string line; std::getline(ss, line);)
        if (!line.empty()) sets.push_back(line);
    return hopper::load_scene_text(text, file + ":/scene/text", sets);
}

}  // namespace hopperapp
