// `hopperdem gui`: a GLFW window with Dear ImGui controls and live plots over the shared render
// layer; the simulation runs on its own engine thread (gui/engine_thread.h).
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace hopperapp {

struct GuiOptions {
    std::string scene;               ///< empty: assets/scenes/lab.toml
    std::vector<std::string> sets;
    int threads = -1;                ///< engine threads; -1: the scene's (one fewer when llvmpipe draws on few cores)
    std::string script;              ///< timed actions (gui/script.h)
    std::string size = "1600x900";
    double fps_cap = 60;             ///< frames per second at most
    double speed = 1;                ///< real-time factor; 0: as fast as possible
    std::string colour = "velocity";
    std::string view;                ///< empty: the scene's render.view
    int samples = 1;                 ///< multisampling of the scene (1: off; llvmpipe pays for it)
    bool auto_open = false;          ///< open the outlet by itself once settled
    bool paused = false;
    bool exact_depth = false;        ///< exact sphere depth even on llvmpipe
    bool bed_cache = true;           ///< refills load a bed settled before from the bed cache (and store new ones)
    std::string layout_out;          ///< tests: write the panel rectangles (JSON) here at exit
};

int run_gui(const GuiOptions& opt);

/// Adds `gui`; the returned function runs it if chosen (exit code), else returns -1.
std::function<int()> add_gui_command(CLI::App& app);

}  // namespace hopperapp
