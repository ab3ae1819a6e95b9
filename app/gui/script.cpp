#include "gui/script.h"

#include "render/camera.h"
#include "render/snapshot.h"

#include "hopper/params.h"
#include "hopper/scene.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace hopperapp {

namespace {

bool number(const std::string& s, double& v) {
    try {
        std::size_t p = 0;
        v = std::stod(s, &p);
        return p == s.size() && std::isfinite(v) && v >= 0;
    } catch (...) {
        return false;
    }
}

// The checks of each action's arguments, before the window opens ("" when good, else what is
// wrong and the fix). A set's value is checked against the scene by check_script_values.
using Args = std::vector<std::string>;
std::string no_check(const Args&) { return ""; }
std::string check_set(const Args& a) {
    if (hopper::find_param(a[0])) return "";
    return "set " + a[0] + ": unknown key; did you mean " + hopper::nearest_key(a[0]) + "? (hopperdem keys lists them)";
}
std::string check_step(const Args& a) {
    if (a.empty()) return "";
    std::size_t p = 0;
    long long n = 0;
    try { n = std::stoll(a[0], &p); } catch (...) { p = 0; }
    return p == a[0].size() && n >= 1 ? "" : "step " + a[0] + ": N must be a whole number of steps >= 1, e.g. step 100";
}
std::string check_speed(const Args& a) {
    double v = 0;
    return a[0] == "max" || number(a[0], v) ? "" : "speed " + a[0] + ": expected a real-time factor >= 0 or max, e.g. speed 0.5";
}
std::string check_colour(const Args& a) {
    return parse_field(a[0]) ? "" : "colour " + a[0] + ": unknown field; allowed: " + field_names();
}
std::string check_view(const Args& a) { return parse_view(a[0]) ? "" : "view " + a[0] + ": allowed: " + view_names(); }
std::string check_on_off(const Args& a) { return a[0] == "on" || a[0] == "off" ? "" : "auto-open " + a[0] + ": allowed: on, off"; }
std::string check_png(const Args& a) {
    const std::string& f = a[0];
    return f.size() > 4 && f.compare(f.size() - 4, 4, ".png") == 0 ? "" : "screenshot " + f + ": the file must end in .png";
}

std::string check_scene_file(const Args& a) {
    const std::string& f = a[0];
    if (f.size() <= 5 || f.compare(f.size() - 5, 5, ".toml") != 0) return "scene " + f + ": expected a scene file ending in .toml";
    std::ifstream in(f);
    return in ? "" : "scene " + f + ": cannot open the file (a path from the directory the GUI runs in)";
}

/// One action word: its arguments and their check, and what it does to the host (the reason
/// when it fails).
struct Word {
    const char* name;
    int min_args, max_args;
    const char* usage;
    bool ends_turn;  ///< it posts to the engine: the next action waits until the engine applied it
    std::string (*check)(const Args& a);
    std::string (*act)(ScriptHost& h, const Args& a);
};
const Word kWords[] = {
    {"set", 2, 2, "set KEY VALUE", false, check_set, [](ScriptHost& h, const Args& a) { return h.set(a[0], a[1]); }},
    {"refill", 0, 0, "refill", true, no_check, [](ScriptHost& h, const Args&) { h.refill(); return std::string(); }},
    {"open", 0, 0, "open", true, no_check, [](ScriptHost& h, const Args&) { h.open_outlet(); return std::string(); }},
    {"close", 0, 0, "close", true, no_check, [](ScriptHost& h, const Args&) { h.close_outlet(); return std::string(); }},
    {"pause", 0, 0, "pause", true, no_check, [](ScriptHost& h, const Args&) { h.pause(); return std::string(); }},
    {"resume", 0, 0, "resume", true, no_check, [](ScriptHost& h, const Args&) { h.resume(); return std::string(); }},
    {"step", 0, 1, "step [N]", true, check_step,
     [](ScriptHost& h, const Args& a) {
         h.step(a.empty() ? 1 : std::max(1LL, std::atoll(a[0].c_str())));
         return std::string();
     }},
    {"speed", 1, 1, "speed X (real-time factor) or speed max", true, check_speed,
     [](ScriptHost& h, const Args& a) {
         h.speed(a[0] == "max" ? 0.0 : std::max(0.0, std::atof(a[0].c_str())));
         return std::string();
     }},
    {"colour", 1, 1, "colour FIELD", true, check_colour,
     [](ScriptHost& h, const Args& a) {
         const std::string e = h.colour(a[0]);
         return e.empty() ? e : "colour " + a[0] + ": " + e;
     }},
    {"view", 1, 1, "view side|top|iso", false, check_view,
     [](ScriptHost& h, const Args& a) {
         const std::string e = h.view(a[0]);
         return e.empty() ? e : "view " + a[0] + ": " + e;
     }},
    {"auto-open", 1, 1, "auto-open on|off", true, check_on_off,
     [](ScriptHost& h, const Args& a) { h.auto_open(a[0] == "on"); return std::string(); }},
    {"screenshot", 1, 1, "screenshot FILE.png", false, check_png,
     [](ScriptHost& h, const Args& a) { h.screenshot(a[0]); return std::string(); }},
    {"record", 1, 1, "record FILE.mp4", false, no_check, [](ScriptHost& h, const Args& a) { h.record(a[0]); return std::string(); }},
    {"stop-record", 0, 0, "stop-record", false, no_check, [](ScriptHost& h, const Args&) { h.stop_record(); return std::string(); }},
    {"scene", 1, 1, "scene FILE.toml", true, check_scene_file, [](ScriptHost& h, const Args& a) { return h.scene(a[0]); }},
    {"quit", 0, 0, "quit", true, no_check, [](ScriptHost& h, const Args&) { h.quit(); return std::string(); }},
};

const Word* find_word(const std::string& name) {
    for (const auto& k : kWords)
        if (name == k.name) return &k;
    return nullptr;
}

}  // namespace

std::optional<ScriptError> parse_script(const std::string& text, const std::string& name, std::vector<ScriptAction>& out) {
    out.clear();
    std::istringstream in(text);
    std::string line;
    int ln = 0;
    auto fail = [&](const std::string& what) { return ScriptError{name + ":" + std::to_string(ln) + ": " + what}; };
    while (std::getline(in, line)) {
        ++ln;
        if (const auto h = line.find('#'); h != std::string::npos) line.erase(h);
        std::istringstream ls(line);
        std::vector<std::string> tok;
        for (std::string t; ls >> t;) tok.push_back(t);
        if (tok.empty()) continue;
        ScriptAction a;
        a.line = ln;
        const std::string& w = tok[0];
        if (w == "now") a.when = ScriptAction::When::now;
        else if (w == "settled") a.when = ScriptAction::When::settled;
        else if (w == "done") a.when = ScriptAction::When::done;
        else if (w[0] == '+') {
            a.when = ScriptAction::When::wall_after;
            if (!number(w.substr(1), a.seconds)) return fail("'" + w + "': expected +SECONDS (wall seconds after the previous action), e.g. +2");
        } else if (w.rfind("t=", 0) == 0) {
            a.when = ScriptAction::When::sim_time;
            if (!number(w.substr(2), a.seconds)) return fail("'" + w + "': expected t=SECONDS (simulated time), e.g. t=0.5");
        } else if (w.rfind("opened+", 0) == 0) {
            a.when = ScriptAction::When::opened_after;
            if (!number(w.substr(7), a.seconds))
                return fail("'" + w + "': expected opened+SECONDS (simulated seconds after the outlet opened), e.g. opened+0.2");
        } else {
            return fail("'" + w + "': the line must start with when it runs: now, +SECONDS, t=SECONDS, opened+SECONDS, settled or done");
        }
        if (tok.size() < 2) return fail("no action after '" + w + "'");
        a.action = tok[1];
        a.args.assign(tok.begin() + 2, tok.end());
        const Word* known = find_word(a.action);
        if (!known) {
            std::string all;
            for (const auto& k : kWords) all += std::string(all.empty() ? "" : ", ") + k.name;
            return fail("unknown action '" + a.action + "'; allowed: " + all);
        }
        if (int(a.args.size()) < known->min_args || int(a.args.size()) > known->max_args)
            return fail("'" + a.action + "' takes: " + known->usage);
        if (const std::string e = known->check(a.args); !e.empty()) return fail(e);
        out.push_back(std::move(a));
    }
    return std::nullopt;
}

std::optional<ScriptError> load_script(const std::string& path, std::vector<ScriptAction>& out) {
    std::ifstream f(path);
    if (!f) return ScriptError{"--script " + path + ": cannot open the file"};
    std::ostringstream ss;
    ss << f.rdbuf();
    return parse_script(ss.str(), path, out);
}

std::optional<ScriptError> check_script_values(const std::vector<ScriptAction>& actions, const std::string& name,
                                               std::string scene_path, std::vector<std::string> sets) {
    // In order, as the GUI applies them: each set on top of the --set list and the sets before it;
    // a scene action starts a new scene with no overrides.
    for (const auto& a : actions) {
        if (a.action == "scene") {
            scene_path = a.args[0];
            sets.clear();
            auto loaded = hopper::load_scene(scene_path, sets);
            if (auto* e = std::get_if<hopper::SceneError>(&loaded))
                return ScriptError{name + ":" + std::to_string(a.line) + ": scene " + scene_path + ": " + e->message};
            continue;
        }
        if (a.action != "set") continue;
        sets.push_back(a.args[0] + "=" + a.args[1]);
        auto loaded = hopper::load_scene(scene_path, sets);
        if (auto* e = std::get_if<hopper::SceneError>(&loaded))
            return ScriptError{name + ":" + std::to_string(a.line) + ": set " + a.args[0] + " " + a.args[1] + ": " + e->message};
    }
    return std::nullopt;
}

bool script_due(const ScriptAction& a, const ScriptClock& c) {
    switch (a.when) {
        case ScriptAction::When::now: return true;
        case ScriptAction::When::wall_after: return c.wall_since_previous >= a.seconds;
        case ScriptAction::When::sim_time: return c.sim_time >= a.seconds;
        case ScriptAction::When::opened_after: return c.since_open >= 0 && c.since_open >= a.seconds;
        case ScriptAction::When::settled: return c.settled;
        case ScriptAction::When::done: return c.done;
    }
    return false;
}

void ScriptRunner::run_due(double wall_now, ScriptClock clock, ScriptHost& host) {
    while (pos_ < actions_.size()) {
        // The engine must have applied every command posted so far: its state is then current.
        if (!host.engine_caught_up()) return;
        const ScriptAction& a = actions_[pos_];
        clock.wall_since_previous = wall_now - prev_wall_;
        if (!script_due(a, clock)) return;
        const Word* w = find_word(a.action);  // parse_script admitted only known words
        if (const std::string e = w->act(host, a.args); !e.empty())
            host.error(name_ + ":" + std::to_string(a.line) + ": " + e);
        ++pos_;
        prev_wall_ = wall_now;
        if (w->ends_turn) return;
    }
}

}  // namespace hopperapp
