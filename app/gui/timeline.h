// The GUI session's timeline (issue 20's targets, docs/gui.md): for each fill, from the
// published engine frames, the wall time to a settled bed (and whether it came from the bed
// cache), the discharge from the opening to its end, the frame rate and the engine's speed
// while it ran. Printed at exit; no GL, tested without a display.
#pragma once

#include "gui/engine_thread.h"

#include <string>
#include <vector>

namespace hopperapp {

class SessionTimeline {
public:
    struct Fill {
        int run_id = 0;
        std::string label;
        double start = -1, settled = -1, opened = -1, done = -1;  ///< wall times (unit: s); -1: not reached
        bool from_cache = false;        ///< settled from the bed cache (a load, not a fill)
        std::size_t particles = 0;      ///< at the settle
        std::size_t frames_discharge = 0;  ///< frames drawn from the opening to the end
        double step_s_open = 0, particle_steps_open = 0;  ///< the engine's totals at the opening
        double step_s_done = 0, particle_steps_done = 0;  ///< and at the end
        double sim_discharge = 0;       ///< simulated time from the opening to the end (unit: s)
        double sim_open = 0;
    };

    /// One loop turn: the newest frame, the wall time, whether a frame was drawn.
    void observe(const EngineFrame& fr, double wall, bool drew);
    const std::vector<Fill>& fills() const { return fills_; }
    /// One line a fill: "fill 1 (sigma/mu 0.3): settled 12.3 s after its start (filled), 9,812
    /// particles; discharge 71.2 s wall for 1.62 s simulated at 18.3 fps, engine 52.1 ns per
    /// particle-step".
    std::vector<std::string> report() const;

private:
    std::vector<Fill> fills_;
};

}  // namespace hopperapp
