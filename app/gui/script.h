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

/// Parses a script; every action word, its argument count and its arguments are checked
/// (colour fields, views, numbers, on/off, .png names, the keys of set), so that a bad line is
/// refused before the window opens. No GL and no scene needed.
std::optional<ScriptError> parse_script(const std::string& text, const std::string& name, std::vector<ScriptAction>& out);
std::optional<ScriptError> load_script(const std::string& path, std::vector<ScriptAction>& out);
/// The values of the script's set lines, against the scene (`--set` list first, then each set
/// in order, as the GUI applies them), by the parameter records: "FILE:LINE: set KEY VALUE: why".
std::optional<ScriptError> check_script_values(const std::vector<ScriptAction>& actions, const std::string& name,
                                               std::string scene_path, std::vector<std::string> sets);

/// What the conditions look at.
struct ScriptClock {
    double wall_since_previous = 0;  ///< wall seconds since the previous action ran
    double sim_time = 0;             ///< simulated time of the current fill (unit: s)
    double since_open = -1;          ///< simulated seconds since the outlet opened; < 0: not open
    bool settled = false;
    bool done = false;
};
bool script_due(const ScriptAction& a, const ScriptClock& c);

/// What the actions act on: the GUI implements it (tests may too). Methods that can fail
/// return the reason ("" when done).
class ScriptHost {
public:
    virtual ~ScriptHost() = default;
    /// True once the engine has applied every command posted so far (its state is current).
    virtual bool engine_caught_up() const = 0;
    virtual std::string set(const std::string& key, const std::string& value) = 0;
    virtual void refill() = 0;
    virtual void open_outlet() = 0;
    virtual void close_outlet() = 0;
    virtual void pause() = 0;
    virtual void resume() = 0;
    virtual void step(long long n) = 0;
    virtual void speed(double factor) = 0;  ///< real-time factor; 0: as fast as possible
    virtual std::string colour(const std::string& field) = 0;
    virtual std::string view(const std::string& name) = 0;
    virtual void auto_open(bool on) = 0;
    virtual void screenshot(const std::string& path) = 0;
    virtual void record(const std::string& path) = 0;
    virtual void stop_record() = 0;
    virtual void quit() = 0;
    /// Another scene file (its own values, a fill); "" when posted, else why not.
    virtual std::string scene(const std::string& path) = 0;
    /// A failed action: "FILE:LINE: what went wrong".
    virtual void error(const std::string& message) = 0;
};

/// Runs a parsed script against a host, each action at its WHEN. Actions that post to the
/// engine end the turn: the next one waits for the engine to have applied them.
class ScriptRunner {
public:
    ScriptRunner(std::vector<ScriptAction> actions, std::string name) : actions_(std::move(actions)), name_(std::move(name)) {}
    void start(double wall_now) { prev_wall_ = wall_now; }
    /// Runs what is due now. `clock`: everything but wall_since_previous, which the runner keeps.
    void run_due(double wall_now, ScriptClock clock, ScriptHost& host);
    bool finished() const { return pos_ >= actions_.size(); }

private:
    std::vector<ScriptAction> actions_;
    std::string name_;
    std::size_t pos_ = 0;
    double prev_wall_ = 0;
};

}  // namespace hopperapp
