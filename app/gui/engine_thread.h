// The GUI's engine thread: it owns the simulation (a scene made runnable exactly as
// `hopperdem run` makes it), advances it as fast as it can or paced to a real-time factor,
// applies the GUI's commands between steps, and publishes snapshots through a triple buffer
// that the render thread reads without ever blocking either side. No GL here: the engine
// thread, its commands and its snapshots are tested without a display (and under TSan).
#pragma once

#include "gui/triple_buffer.h"
#include "render/snapshot.h"

#include "hopper/archive.h"
#include "hopper/hopper.h"
#include "hopper/scene.h"

#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <variant>
#include <vector>

namespace hopperapp {

/// One action of the GUI (or its script), applied by the engine thread between two steps.
struct Command {
    enum class Kind {
        pause,         ///< stop stepping
        resume,        ///< step again
        step,          ///< `count` steps, then pause
        refill,        ///< a new fill from the scene with every change so far
        open_outlet,
        close_outlet,
        set_param,     ///< key = value, checked by the scene's parameter records
        set_speed,     ///< real-time factor `number`; 0: as fast as possible
        set_colour,    ///< the colour field of the snapshots
        set_auto_open, ///< `number` != 0: open the outlet by itself once settled
        load_scene,    ///< another scene file (`value`): its own values, no overrides, and a fill
    };
    Command() = default;
    Command(Kind k) : kind(k) {}  // NOLINT: implicit, post(Command::Kind::refill) reads well
    static Command set(std::string key, std::string value) {
        Command c(Kind::set_param);
        c.key = std::move(key);
        c.value = std::move(value);
        return c;
    }
    static Command steps(long long n) {
        Command c(Kind::step);
        c.count = n;
        return c;
    }
    static Command speed(double factor) {
        Command c(Kind::set_speed);
        c.number = factor;
        return c;
    }
    static Command colour(ColourField f) {
        Command c(Kind::set_colour);
        c.field = f;
        return c;
    }
    static Command scene(std::string path) {
        Command c(Kind::load_scene);
        c.value = std::move(path);
        return c;
    }
    static Command auto_open(bool on) {
        Command c(Kind::set_auto_open);
        c.number = on ? 1 : 0;
        return c;
    }

    Kind kind = Kind::pause;
    std::string key, value;  ///< set_param; value: the scene file of load_scene
    double number = 0;       ///< set_speed, set_auto_open
    long long count = 1;     ///< step
    ColourField field = ColourField::speed;
};
const char* command_name(Command::Kind k);

/// A bounded-time, thread-safe queue of commands: the GUI pushes, the engine drains all of
/// them between two steps, in the order they were pushed.
class CommandQueue {
public:
    /// Returns the command's sequence number (1, 2, ...).
    std::uint64_t push(Command c);
    /// Moves every queued command into `out` (cleared first), oldest first.
    void drain(std::vector<std::pair<std::uint64_t, Command>>& out);

private:
    std::mutex m_;
    std::deque<std::pair<std::uint64_t, Command>> q_;
    std::uint64_t next_ = 1;
};

/// A finished discharge, kept for the comparison plot and table.
struct RunRecord {
    int run_id = 0;
    std::string label;              ///< "sigma/mu = 0.30"
    double sigma_over_mu = 0;
    std::vector<float> t, mass;     ///< discharge series (unit: s, kg)
    hopper::HopperResults results;
    hopper::PsdStats psd;
};

/// What the engine says about itself with each snapshot.
struct EngineInfo {
    std::uint64_t seq = 0;              ///< publication number
    std::uint64_t applied_seq = 0;      ///< the newest command applied before this snapshot
    bool running = false;               ///< stepping (not paused, not waiting)
    std::string state;                  ///< "filling", "settled: press O to open the outlet", "discharging", "done", "paused", "stopped: ..."
    double speed = 1;                   ///< requested real-time factor; 0: as fast as possible
    double realtime_factor = 0;         ///< measured simulated s per wall s (last second)
    double ns_per_particle_step = 0;    ///< measured (last second)
    double progress = 0;                ///< the share of the filled bed that has left (hopper runs)
    double eta_s = -1;                  ///< wall time to the end of the discharge at the last half second's pace; < 0: unknown
    double steps_per_second = 0;
    double total_step_seconds = 0;      ///< wall time inside steps since the start (unit: s)
    double total_particle_steps = 0;    ///< particles x steps since the start
    std::size_t particles = 0;
    int threads = 1;
    hopper::TimeStepInfo dt;            ///< dt in use and the critical time steps of the particles present
    int run_id = 0;                     ///< counts refills
    std::string label;                  ///< of the current fill
    std::string scene;                  ///< the scene file of the current fill (the scene menu changes it)
    bool from_cache = false;            ///< the current fill's bed was loaded from the bed cache
    bool hopper = false;
    bool settled = false, outlet_open = false, auto_open = false;
    std::vector<float> series_ke;       ///< kinetic energy beside Snapshot::series_t (unit: J)
    hopper::HopperResults results;      ///< fit so far (hopper runs)
    hopper::PsdStats psd;               ///< of the particles present at the end of the fill
    std::vector<std::string> pending_refill;  ///< changed keys that take effect at the next refill
    std::string message;                ///< the newest notice or error
    bool message_error = false;         ///< the message is an error (a refused change, a stopped run)
    std::uint64_t message_seq = 0;
    std::vector<std::string> reverted;  ///< "key=value": changes the engine refused, with the value kept
    std::uint64_t reverted_seq = 0;
    std::size_t finished_runs = 0;      ///< RunRecords so far (EngineThread::finished())
};

/// A published frame: the snapshot and the engine's state at the same step.
struct EngineFrame {
    Snapshot snap;
    EngineInfo info;
};

/// A command as applied (tests read this log).
struct AppliedCommand {
    std::uint64_t seq = 0;
    Command::Kind kind = Command::Kind::pause;
    std::uint64_t step = 0;      ///< the simulation's step count when it was applied
    bool between_steps = true;   ///< false would mean it was applied inside a step (never)
    bool accepted = true;
};

struct EngineOptions {
    std::string scene;                    ///< scene file
    std::vector<std::string> sets;        ///< key=value overrides
    int threads = -1;                     ///< -1: the scene's; 0: all hardware threads
    double speed = 1;                     ///< real-time factor; 0: as fast as possible
    bool start_paused = false;
    bool auto_open = false;               ///< the GUI waits for its Open command by default
    double publish_interval = 1.0 / 120;  ///< wall seconds between snapshots, at most
    ColourField field = ColourField::speed;
    /// Scheduling niceness of the engine thread (Linux, per thread): > 0 lets the render
    /// thread have the cores first when the GL renderer itself runs on the CPU (llvmpipe).
    int nice = 0;
    /// Settled beds (the bed cache, docs/output-format.md), given by the app: find_bed fills the
    /// archive with the settled bed of the scene file under these overrides and thread count and
    /// returns true if it has one; store_bed keeps one (with the scene's name, for `hopperdem
    /// cache`). Empty: every refill fills anew.
    std::function<bool(const std::string& scene, const std::vector<std::string>& sets, int threads, hopper::Archive& bed)> find_bed;
    std::function<void(const std::string& scene, const std::string& name, const std::vector<std::string>& sets, int threads,
                       hopper::Archive&& bed)>
        store_bed;
};

class EngineThread {
public:
    /// Loads and builds the scene (no thread yet). Returns the scene's error message.
    static std::variant<std::unique_ptr<EngineThread>, std::string> create(const EngineOptions& opt);
    ~EngineThread();
    EngineThread(const EngineThread&) = delete;
    EngineThread& operator=(const EngineThread&) = delete;

    void start();
    /// Stops and joins the thread (idempotent).
    void stop();

    std::uint64_t post(Command c) { return commands_.push(std::move(c)); }
    /// The reader side of the snapshot exchange (one reader: the render thread).
    TripleBuffer<EngineFrame>& frames() { return frames_; }
    /// Called after each publication from the engine thread (the GUI wakes its event loop).
    void set_on_publish(std::function<void()> f) { on_publish_ = std::move(f); }

    /// Finished discharges (copy; thread-safe).
    std::vector<RunRecord> finished() const;
    /// Every command applied so far (copy; thread-safe).
    std::vector<AppliedCommand> applied() const;
    /// The scene as loaded at start (the GUI's widgets start from it).
    const hopper::Scene& initial_scene() const { return initial_; }
    bool alive() const { return thread_.joinable(); }

private:
    EngineThread() = default;
    void loop();
    void apply(std::uint64_t seq, const Command& c);  ///< apply_unguarded, with what it throws as a stop
    void apply_unguarded(std::uint64_t seq, const Command& c);
    bool apply_param(const std::string& key, const std::string& value);
    bool refill();
    bool load_scene_file(const std::string& path);
    void publish(bool force);
    hopper::Simulation* sim() { return setup_ ? &setup_->sim() : nullptr; }
    std::string fill_label() const;
    void note(const std::string& msg, bool error = false);
    void reset_pacing();
    /// The fill has settled and waits for the Open command (the engine does not step).
    bool waiting_for_outlet() const;
    /// The discharge has ended (hopper) or end_time is reached (plain scenes): the run's end condition.
    bool run_done() const;
    /// Sets the run's end condition from scene_: none for a hopper (it ends when done), the
    /// end_time of a plain scene when one is set.
    void set_end_condition();

    EngineOptions opt_;
    hopper::Scene initial_;
    hopper::Scene scene_;                     ///< with every accepted change
    std::vector<std::string> sets_;           ///< opt_.sets + accepted changes
    std::unique_ptr<hopper::RunSetup> setup_;
    CommandQueue commands_;
    TripleBuffer<EngineFrame> frames_;
    std::function<void()> on_publish_;
    std::thread thread_;
    std::atomic<bool> quit_{false};

    // Engine-thread state.
    bool running_ = true;
    long long steps_left_ = -1;               ///< > 0: single steps pending
    bool in_step_ = false;
    double speed_ = 1;
    bool auto_open_ = false;
    ColourField field_ = ColourField::speed;
    int run_id_ = 0;
    bool from_cache_ = false;  ///< the current fill's bed came from the bed cache
    bool scene_switched_ = false;  ///< the scene menu changed the scene (labels then name it)
    bool recorded_done_ = false;
    bool bed_stored_ = false;    ///< this fill's settled bed is in the cache (or came from it, or is not to be stored)
    bool live_changed_ = false;  ///< a live change during this fill: its bed is not the scene's, so it is not stored
    std::string failed_;
    std::vector<std::string> pending_;
    std::string message_;
    bool message_error_ = false;
    std::uint64_t message_seq_ = 0;
    std::vector<std::string> reverted_;
    std::uint64_t reverted_seq_ = 0;
    std::uint64_t applied_seq_ = 0;
    double pace_wall0_ = 0, pace_sim0_ = 0;   ///< pacing anchor
    double last_publish_ = -1;
    // Rates over a sliding second.
    double rate_wall0_ = 0, rate_sim0_ = 0, rate_step_time_ = 0, rate_particle_steps_ = 0, rate_steps_ = 0;
    double realtime_factor_ = 0, ns_per_ps_ = 0, steps_per_s_ = 0;
    double rate_progress0_ = 0, eta_s_ = -1;  ///< the discharge's ETA from the share that left in the last window
    double total_step_s_ = 0, total_ps_ = 0;

    mutable std::mutex log_m_;
    std::vector<AppliedCommand> applied_;
    std::vector<RunRecord> finished_;
};

/// Keys whose change applies to the running simulation; every other key waits for a refill.
bool is_live_key(const std::string& key);

}  // namespace hopperapp
