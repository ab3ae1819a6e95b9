// GUI scripts (`hopperdem gui --script FILE`): timed actions for demos and tests. One action
// per line, `WHEN ACTION [ARGUMENTS]`, '#' starts a comment:
//
//   WHEN     now          at once (after the previous action)
//            +S           S wall seconds after the previous action
//            t=S          when the simulated time of the current fill reaches S seconds
//            opened+S     S simulated seconds after the outlet opened
//            settled      when the fill has settled
//            done         when the discharge has ended
//   ACTION   set KEY VALUE | refill | open | close | pause | resume | step [N] | speed X|max
//            colour FIELD | view side|top|iso | auto-open on|off
//            screenshot FILE.png | record FILE.mp4 | stop-record | quit
//
// Actions run in order; each waits for its own WHEN, counted from when the one before ran.
// No GL here: parsing and the conditions are tested without a display.
#pragma once

#include <optional>
#include <string>
#include <vector>

namespace hopperapp {

struct ScriptAction {
    enum class When { now, wall_after, sim_time, opened_after, settled, done };
    When when = When::now;
    double seconds = 0;           ///< wall_after, sim_time, opened_after
    std::string action;           ///< the action word
    std::vector<std::string> args;
    int line = 0;
};

struct ScriptError {
    std::string message;  ///< "FILE:LINE: what is wrong; the fix"
};

/// Parses a script; every action word and argument count is checked (parameter keys and
/// values are checked when they run, by the scene's parameter records).
std::optional<ScriptError> parse_script(const std::string& text, const std::string& name, std::vector<ScriptAction>& out);
std::optional<ScriptError> load_script(const std::string& path, std::vector<ScriptAction>& out);

/// What the conditions look at.
struct ScriptClock {
    double wall_since_previous = 0;  ///< wall seconds since the previous action ran
    double sim_time = 0;             ///< simulated time of the current fill (unit: s)
    double since_open = -1;          ///< simulated seconds since the outlet opened; < 0: not open
    bool settled = false;
    bool done = false;
};
bool script_due(const ScriptAction& a, const ScriptClock& c);

}  // namespace hopperapp
