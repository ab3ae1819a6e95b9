#include "gui/script.h"

#include <cmath>
#include <fstream>
#include <sstream>

namespace hopperapp {

namespace {

struct Word {
    const char* name;
    int min_args, max_args;
    const char* usage;
};
const Word kWords[] = {
    {"set", 2, 2, "set KEY VALUE"},           {"refill", 0, 0, "refill"},
    {"open", 0, 0, "open"},                   {"close", 0, 0, "close"},
    {"pause", 0, 0, "pause"},                 {"resume", 0, 0, "resume"},
    {"step", 0, 1, "step [N]"},               {"speed", 1, 1, "speed X (real-time factor) or speed max"},
    {"colour", 1, 1, "colour FIELD"},         {"view", 1, 1, "view side|top|iso"},
    {"auto-open", 1, 1, "auto-open on|off"},  {"screenshot", 1, 1, "screenshot FILE.png"},
    {"record", 1, 1, "record FILE.mp4"},      {"stop-record", 0, 0, "stop-record"},
    {"quit", 0, 0, "quit"},
};

bool number(const std::string& s, double& v) {
    try {
        std::size_t p = 0;
        v = std::stod(s, &p);
        return p == s.size() && std::isfinite(v) && v >= 0;
    } catch (...) {
        return false;
    }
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
        const Word* known = nullptr;
        for (const auto& k : kWords)
            if (a.action == k.name) known = &k;
        if (!known) {
            std::string all;
            for (const auto& k : kWords) all += std::string(all.empty() ? "" : ", ") + k.name;
            return fail("unknown action '" + a.action + "'; allowed: " + all);
        }
        if (int(a.args.size()) < known->min_args || int(a.args.size()) > known->max_args)
            return fail("'" + a.action + "' takes: " + known->usage);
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

}  // namespace hopperapp
