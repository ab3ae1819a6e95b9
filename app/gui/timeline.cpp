#include "gui/timeline.h"

#include <cstdio>

namespace hopperapp {

void SessionTimeline::observe(const EngineFrame& fr, double wall, bool drew) {
    const EngineInfo& in = fr.info;
    if (!in.hopper) return;
    if (fills_.empty() || fills_.back().run_id != in.run_id) {
        Fill f;
        f.run_id = in.run_id;
        f.label = in.label;
        f.start = wall;
        fills_.push_back(f);
    }
    Fill& f = fills_.back();
    if (f.settled < 0 && in.settled) {
        f.settled = wall;
        f.particles = in.particles;
        f.from_cache = in.from_cache;
    }
    if (f.opened < 0 && in.outlet_open) {
        f.opened = wall;
        f.step_s_open = in.total_step_seconds;
        f.particle_steps_open = in.total_particle_steps;
        f.sim_open = fr.snap.time;
    }
    if (f.opened >= 0 && f.done < 0) {
        if (drew) ++f.frames_discharge;
        if (in.state == "done") {
            f.done = wall;
            f.step_s_done = in.total_step_seconds;
            f.particle_steps_done = in.total_particle_steps;
            f.sim_discharge = fr.snap.time - f.sim_open;
        }
    }
}

std::vector<std::string> SessionTimeline::report() const {
    std::vector<std::string> out;
    for (std::size_t k = 0; k < fills_.size(); ++k) {
        const Fill& f = fills_[k];
        char line[512];
        int n = std::snprintf(line, sizeof line, "hopperdem gui: fill %zu (%s): ", k + 1, f.label.c_str());
        if (f.settled < 0) {
            std::snprintf(line + n, sizeof line - std::size_t(n), "not settled");
        } else {
            n += std::snprintf(line + n, sizeof line - std::size_t(n), "settled %.1f s after its start (%s), %zu particles",
                               f.settled - f.start, f.from_cache ? "from the bed cache" : "filled", f.particles);
            if (f.done >= 0) {
                const double wall = f.done - f.opened;
                const double dps = f.particle_steps_done - f.particle_steps_open;
                std::snprintf(line + n, sizeof line - std::size_t(n),
                              "; discharge %.1f s wall for %.3f s simulated at %.1f fps, engine %.1f ns per particle-step", wall,
                              f.sim_discharge, wall > 0 ? double(f.frames_discharge) / wall : 0.0,
                              dps > 0 ? 1e9 * (f.step_s_done - f.step_s_open) / dps : 0.0);
            } else if (f.opened >= 0) {
                std::snprintf(line + n, sizeof line - std::size_t(n), "; discharging when the session ended");
            }
        }
        out.push_back(line);
    }
    return out;
}

}  // namespace hopperapp
