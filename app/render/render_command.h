// `hopperdem render`: runs a scene and writes frames (PNG), a movie (MP4 through ffmpeg) or a
// still, rendered off-screen with OSMesa.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace CLI {
class App;
}

#include "render/camera.h"

#include "hopper/scene.h"

namespace hopperapp {

struct LoadedScene {
    hopper::Scene scene;
    View view = View::side;
};

struct RenderOptions {
    std::string scene;               ///< empty with --replay (the run file holds its scene)
    std::string replay;              ///< draw the snapshots of this run file (run.h5, or its directory) instead of running
    double start = -1;               ///< --replay: the first snapshot at or after this simulated time (< 0: the first)
    std::string out;                 ///< frame directory; with --at, the still's file name
    std::string colour = "velocity";
    std::string view;  ///< empty: the scene's render.view (default side)
    std::string size = "1280x720";
    double every = 0;                ///< simulated seconds between frames; 0: 1/fps
    double fps = 25;
    std::string movie;               ///< MP4 file; empty: none
    std::vector<std::string> sets;
    int threads = -1;                ///< -1: the scene's
    std::string range;               ///< "lo,hi"; empty: automatic
    double at = -1;                  ///< a still at this simulated time; < 0: frames
    std::string from;                ///< start from this checkpoint (a run's checkpoint.h5, a settled bed)
    double duration = 0;             ///< frames for this many simulated seconds (0: to the scene's end)
    std::string cut = "auto";        ///< auto, on, off
    int samples = 4;                 ///< multisampling (1: off)
    bool no_overlay = false;
    bool quiet = false;
};

/// Loads the scene with its overrides and resolves the view word (empty: the scene's
/// render.view). Returns the error message (key, value, allowed words) or "".
std::string load_scene_and_view(const std::string& path, const std::vector<std::string>& sets, const std::string& view_word,
                                LoadedScene& out);

/// Runs `hopperdem render`; returns the exit code (0 ok, 1 failure, 2 bad input).
int render_scene(const RenderOptions& opt);

/// `hopperdem render --replay RUN.h5`: draws the snapshots a run recorded (output.snapshots)
/// with the run's own scene (its walls, the gate open once the phase is the discharge) and the
/// discharge series up to each snapshot, without simulating: a movie of any stretch of a long
/// run from its run file. Same exit codes.
int render_replay(const RenderOptions& opt);

/// Adds the `render` subcommand to `app`. The returned function, called after parsing,
/// runs it and returns its exit code if `render` was chosen, or -1 if not.
std::function<int()> add_render_commands(CLI::App& app);

}  // namespace hopperapp
