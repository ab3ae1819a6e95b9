#include "gui/engine_thread.h"

#include "hopper/params.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace hopperapp {

namespace {

double now_s() {
    using namespace std::chrono;
    return duration<double>(steady_clock::now().time_since_epoch()).count();
}

bool starts_with(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }
bool ends_with(const std::string& s, const std::string& e) {
    return s.size() >= e.size() && s.compare(s.size() - e.size(), e.size(), e) == 0;
}

}  // namespace

const char* command_name(Command::Kind k) {
    switch (k) {
        case Command::Kind::pause: return "pause";
        case Command::Kind::resume: return "resume";
        case Command::Kind::step: return "step";
        case Command::Kind::refill: return "refill";
        case Command::Kind::open_outlet: return "open";
        case Command::Kind::close_outlet: return "close";
        case Command::Kind::set_param: return "set";
        case Command::Kind::set_speed: return "speed";
        case Command::Kind::set_colour: return "colour";
        case Command::Kind::set_auto_open: return "auto-open";
        case Command::Kind::load_scene: return "scene";
    }
    return "?";
}

std::uint64_t CommandQueue::push(Command c) {
    std::lock_guard lk(m_);
    const std::uint64_t seq = next_++;
    q_.emplace_back(seq, std::move(c));
    return seq;
}

void CommandQueue::drain(std::vector<std::pair<std::uint64_t, Command>>& out) {
    out.clear();
    std::lock_guard lk(m_);
    while (!q_.empty()) {
        out.push_back(std::move(q_.front()));
        q_.pop_front();
    }
}

bool is_live_key(const std::string& key) {
    if (starts_with(key, "contact.")) return true;  // restitution, friction, rolling friction
    if (key == "simulation.gravity" || key == "simulation.dt") return true;
    if (starts_with(key, "materials.") && (ends_with(key, ".youngs_modulus") || ends_with(key, ".poisson_ratio"))) return true;
    if (starts_with(key, "wall_material.")) return true;
    return false;
}

std::variant<std::unique_ptr<EngineThread>, std::string> EngineThread::create(const EngineOptions& opt) {
    std::unique_ptr<EngineThread> e(new EngineThread());
    e->opt_ = opt;
    e->sets_ = opt.sets;
    auto loaded = hopper::load_scene(opt.scene, e->sets_);
    if (auto* err = std::get_if<hopper::SceneError>(&loaded)) return err->message;
    e->initial_ = std::get<hopper::Scene>(loaded);
    e->scene_ = e->initial_;
    e->speed_ = opt.speed;
    e->auto_open_ = opt.auto_open;
    e->field_ = opt.field;
    e->running_ = !opt.start_paused;
    if (!e->refill()) return e->message_;
    e->publish(true);
    return e;
}

EngineThread::~EngineThread() { stop(); }

void EngineThread::start() {
    if (thread_.joinable()) return;
    quit_ = false;
    thread_ = std::thread([this] { loop(); });
}

void EngineThread::stop() {
    quit_ = true;
    if (thread_.joinable()) thread_.join();
}

std::vector<RunRecord> EngineThread::finished() const {
    std::lock_guard lk(log_m_);
    return finished_;
}

std::vector<AppliedCommand> EngineThread::applied() const {
    std::lock_guard lk(log_m_);
    return applied_;
}

void EngineThread::note(const std::string& msg, bool error) {
    message_ = msg;
    message_error_ = error;
    ++message_seq_;
}

void EngineThread::reset_pacing() {
    pace_wall0_ = now_s();
    pace_sim0_ = setup_ ? setup_->sim().time() : 0.0;
}

std::string EngineThread::fill_label() const {
    char b[192];
    // The scene's name leads once the scene menu has changed the scene (the plots then hold
    // discharges of more than one hopper).
    const std::string lead = scene_switched_ ? scene_.name + ": " : std::string();
    if (scene_.has_hopper) std::snprintf(b, sizeof b, "%ssigma/mu = %.2f", lead.c_str(), scene_.psd.sigma_over_mu);
    else std::snprintf(b, sizeof b, "%s", scene_.name.c_str());
    return b;
}

bool EngineThread::load_scene_file(const std::string& path) {
    // Another scene (the GUI's scene menu): its own values with none of the changes made to the
    // last one, and a fill (or its settled bed from the cache). The finished discharges stay,
    // labelled with their scene. Refused (the scene kept) when it does not load or build.
    auto loaded = hopper::load_scene(path, {});
    if (auto* err = std::get_if<hopper::SceneError>(&loaded)) {
        note("scene " + path + " refused: " + err->message, true);
        return false;
    }
    const std::string old_path = opt_.scene;
    std::vector<std::string> old_sets = std::move(sets_);
    hopper::Scene old_scene = std::move(scene_);
    opt_.scene = path;
    sets_.clear();
    scene_ = std::get<hopper::Scene>(loaded);
    scene_switched_ = true;
    if (refill()) return true;
    opt_.scene = old_path;  // the refusal is in the message; the run in progress goes on
    sets_ = std::move(old_sets);
    scene_ = std::move(old_scene);
    return false;
}

bool EngineThread::refill() {
    hopper::Scene sc = scene_;
    sc.discharge.auto_open = false;  // the engine thread opens it (command, or auto_open_)
    auto made = hopper::make_run(sc, opt_.threads);
    if (auto* e = std::get_if<hopper::SceneError>(&made)) {
        note("refill refused: " + e->message, true);
        return false;
    }
    setup_ = std::make_unique<hopper::RunSetup>(std::move(std::get<hopper::RunSetup>(made)));
    // A bed of this scene and these overrides settled before: load it (the fill is skipped).
    bool from_cache = false;
    bed_stored_ = !opt_.store_bed || !setup_->hopper();
    live_changed_ = false;
    if (opt_.find_bed && setup_->hopper()) {
        hopper::Archive bed;
        if (opt_.find_bed(opt_.scene, sets_, setup_->sim().threads(), bed)) {
            const std::string err = setup_->hopper()->load_bed(bed);
            if (err.empty()) {
                from_cache = bed_stored_ = true;
            } else {
                note("the cached bed cannot be used (" + err + "): filling anew", true);
                auto again = hopper::make_run(sc, opt_.threads);
                setup_ = std::make_unique<hopper::RunSetup>(std::move(std::get<hopper::RunSetup>(again)));
            }
        }
    }
    set_end_condition();
    if (field_ == ColourField::force) {
        setup_->sim().set_force_recording(true);
        setup_->sim().refresh_forces();
    }
    ++run_id_;
    from_cache_ = from_cache;
    recorded_done_ = false;
    failed_.clear();
    pending_.clear();
    {
        std::ostringstream o;
        if (from_cache)
            o << "refilled from the bed cache: " << fill_label() << ", " << setup_->sim().particles().size()
              << " particles, settled before (hopperdem cache clear empties the cache), dt " << setup_->dt.dt << " s";
        else
            o << "refilled: " << fill_label() << ", " << setup_->sim().particles().size() << " particles placed, dt " << setup_->dt.dt << " s";
        note(o.str());
    }
    if (!setup_->dt.note.empty()) note(setup_->dt.note);
    reset_pacing();
    rate_wall0_ = now_s();
    rate_sim0_ = 0;
    rate_step_time_ = rate_particle_steps_ = rate_steps_ = 0;
    rate_progress0_ = 0;
    eta_s_ = -1;
    return true;
}

bool EngineThread::apply_param(const std::string& key, const std::string& value) {
    // Checked exactly as a --set: the whole scene is read again with the change.
    std::vector<std::string> sets = sets_;
    sets.push_back(key + "=" + value);
    auto loaded = hopper::load_scene(opt_.scene, sets);
    if (auto* err = std::get_if<hopper::SceneError>(&loaded)) {
        note(err->message, true);
        return false;
    }
    hopper::Scene next = std::get<hopper::Scene>(loaded);
    hopper::Simulation* s = sim();
    if (is_live_key(key) && s) {
        // Materials in the scene's material order (the model's index order).
        std::vector<hopper::Material> mats;
        for (const auto& name : next.material_order) mats.push_back(next.materials.at(name));
        if (key == "simulation.dt" || starts_with(key, "materials.") || starts_with(key, "wall_material.")) {
            hopper::TimeStepInfo info;
            if (auto err = hopper::check_time_step(next, mats, s->particles(), info)) {
                note(err->message, true);
                return false;
            }
            s->set_materials(mats, next.model.wall_material);
            s->set_dt(info.dt);
            setup_->dt = info;
            if (!info.note.empty()) note(info.note);
        }
        s->set_interactions(next.model.particle_particle, next.model.particle_wall);
        s->set_gravity(next.model.gravity);
        reset_pacing();
        live_changed_ = true;
    } else if (std::find(pending_.begin(), pending_.end(), key) == pending_.end()) {
        pending_.push_back(key);
        note(key + " = " + value + " takes effect at the next refill (R)");
    }
    sets_ = std::move(sets);
    scene_ = std::move(next);
    set_end_condition();  // a plain scene's end_time holds from now on (and its steps follow a new dt)
    return true;
}

void EngineThread::apply(std::uint64_t seq, const Command& c) {
    // What a command throws (between steps, outside Run::advance's guard: closing the outlet
    // removes particles, a refill builds a run) stops the run as a guard would, with the cause
    // in the status line; the window stays, and a refill starts anew (docs/reliability.md).
    try {
        apply_unguarded(seq, c);
    } catch (const std::exception& e) {
        failed_ = std::string("a command (") + command_name(c.kind) + ") failed: " + e.what();
        note("the run stopped: " + failed_ + "; refill (R) to start anew", true);
    } catch (...) {
        failed_ = std::string("a command (") + command_name(c.kind) + ") failed";
        note("the run stopped: " + failed_ + "; refill (R) to start anew", true);
    }
}

void EngineThread::apply_unguarded(std::uint64_t seq, const Command& c) {
    AppliedCommand rec;
    rec.seq = seq;
    rec.kind = c.kind;
    rec.step = setup_ ? setup_->sim().steps() : 0;
    rec.between_steps = !in_step_;
    hopper::HopperRun* hop = setup_ ? setup_->hopper() : nullptr;
    switch (c.kind) {
        case Command::Kind::pause: running_ = false; steps_left_ = -1; break;
        case Command::Kind::resume: running_ = true; steps_left_ = -1; reset_pacing(); break;
        case Command::Kind::step: running_ = true; steps_left_ = std::max<long long>(1, c.count); break;
        case Command::Kind::refill: rec.accepted = refill(); break;
        case Command::Kind::open_outlet:
            if (hop && hop->bed_settled() && hop->phase() != hopper::RunPhase::done) {
                hop->open_outlet();
                reset_pacing();
            } else {
                rec.accepted = false;
                note(hop ? "the outlet opens once the bed has settled (it opens then if auto-open is on)"
                         : "this scene has no hopper outlet");
            }
            break;
        case Command::Kind::close_outlet:
            if (hop && hop->outlet_open()) hop->close_outlet();
            else rec.accepted = false;
            break;
        case Command::Kind::set_param:
            rec.accepted = apply_param(c.key, c.value);
            if (!rec.accepted) {
                // Give the GUI the value that holds, so its widget shows it again.
                std::string slot;
                const hopper::ParamSpec* spec = hopper::find_param(c.key, &slot);
                if (spec && spec->read)
                    if (auto v = spec->read(scene_, slot)) reverted_.push_back(c.key + "=" + hopper::format_value(*v));
                ++reverted_seq_;
            }
            break;
        case Command::Kind::set_speed: speed_ = std::max(0.0, c.number); reset_pacing(); break;
        case Command::Kind::set_colour:
            field_ = c.field;
            if (hopper::Simulation* s = sim()) {
                const bool want = field_ == ColourField::force;
                if (want != s->particles().force_recording()) {
                    s->set_force_recording(want);  // off again when nothing shows the force
                    if (want) s->refresh_forces();
                }
            }
            break;
        case Command::Kind::set_auto_open: auto_open_ = c.number != 0; break;
        case Command::Kind::load_scene: rec.accepted = load_scene_file(c.value); break;
    }
    applied_seq_ = seq;
    std::lock_guard lk(log_m_);
    applied_.push_back(rec);
}

bool EngineThread::waiting_for_outlet() const {
    const hopper::HopperRun* hop = setup_ ? setup_->run->hopper() : nullptr;
    return hop && hop->bed_settled() && !hop->outlet_open() && hop->phase() != hopper::RunPhase::done;
}

void EngineThread::set_end_condition() {
    // The GUI runs a hopper until its discharge is done, and a plain scene until the end_time
    // its file (or a change) sets, if any.
    if (!setup_) return;
    const bool plain_end = !setup_->run->hopper() && scene_.end_time_set;
    setup_->run->set_end_time(plain_end ? scene_.end_time : std::numeric_limits<double>::infinity());
}

bool EngineThread::run_done() const { return setup_ && setup_->run->finished(); }

void EngineThread::publish(bool force) {
    const double t = now_s();
    if (!force && t - last_publish_ < opt_.publish_interval) return;
    last_publish_ = t;
    EngineFrame& fr = frames_.back();
    hopper::Simulation* s = sim();
    const hopper::HopperRun* hop = setup_ ? setup_->run->hopper() : nullptr;
    EngineInfo& in = fr.info;
    if (s) {
        take_snapshot(*s, hop, field_, scene_.name, fr.snap);
        fr.snap.remove_below = scene_.has_hopper ? scene_.discharge.remove_below : 0.0;
        in.particles = s->particles().size();
        in.threads = s->threads();
        in.dt = setup_->dt;
    }
    in.hopper = hop != nullptr;
    in.settled = hop && hop->bed_settled();
    in.outlet_open = hop && hop->outlet_open();
    in.auto_open = auto_open_;
    in.speed = speed_;
    in.realtime_factor = realtime_factor_;
    in.ns_per_particle_step = ns_per_ps_;
    in.progress = setup_ ? setup_->run->progress() : 0.0;
    in.eta_s = eta_s_;
    in.steps_per_second = steps_per_s_;
    in.total_step_seconds = total_step_s_;
    in.total_particle_steps = total_ps_;
    in.run_id = run_id_;
    in.label = fill_label();
    in.scene = opt_.scene;
    in.from_cache = from_cache_;
    in.series_ke.clear();
    if (hop) {
        for (const auto& smp : hop->series()) in.series_ke.push_back(float(smp.kinetic));
        in.results = hop->results();
        in.psd = hop->psd_stats_filled();
    }
    in.pending_refill = pending_;
    in.applied_seq = applied_seq_;
    in.message = message_;
    in.message_error = message_error_;
    in.message_seq = message_seq_;
    in.reverted = reverted_;
    in.reverted_seq = reverted_seq_;
    {
        std::lock_guard lk(log_m_);
        in.finished_runs = finished_.size();
    }
    const bool waiting_open = waiting_for_outlet(), done = run_done();
    in.running = running_ && failed_.empty() && !waiting_open && !done;
    if (!failed_.empty()) in.state = "stopped: " + failed_;
    else if (done) in.state = "done";
    else if (!running_) in.state = "paused";
    else if (waiting_open) in.state = "settled: press O to open the outlet";
    else in.state = setup_ ? setup_->run->phase_name() : "running";
    in.seq = frames_.published() + 1;
    frames_.publish();
    if (on_publish_) on_publish_();
}

void EngineThread::loop() {
    if (opt_.nice > 0) {
        // This thread only (Linux: a thread is a task with its own nice value); the engine's
        // worker threads, if any, are created by its pool from... the main thread, and keep theirs.
        setpriority(PRIO_PROCESS, id_t(syscall(SYS_gettid)), opt_.nice);
    }
    std::vector<std::pair<std::uint64_t, Command>> cmds;
    reset_pacing();
    rate_wall0_ = now_s();
    rate_sim0_ = sim() ? sim()->time() : 0.0;
    while (!quit_.load(std::memory_order_relaxed)) {
        commands_.drain(cmds);
        for (const auto& [seq, c] : cmds) apply(seq, c);
        const bool changed = !cmds.empty();

        hopper::Simulation* s = sim();
        hopper::HopperRun* hop = setup_ ? setup_->hopper() : nullptr;
        if (auto_open_ && waiting_for_outlet() && hop->time_since_open() == 0) hop->open_outlet();
        const bool waiting_open = waiting_for_outlet(), done = run_done();
        if (hop && done && !recorded_done_) {
            RunRecord r;
            r.run_id = run_id_;
            r.label = fill_label();
            r.sigma_over_mu = scene_.psd.sigma_over_mu;
            for (const auto& smp : hop->series()) {
                r.t.push_back(float(smp.t));
                r.mass.push_back(float(smp.mass));
            }
            r.results = hop->results();
            r.psd = hop->psd_stats_filled();
            {
                std::lock_guard lk(log_m_);
                finished_.push_back(std::move(r));
            }
            recorded_done_ = true;
            publish(true);
        }
        if (!s || !running_ || !failed_.empty() || waiting_open || done) {
            publish(changed);
            if (!changed) publish(false);
            std::this_thread::sleep_for(std::chrono::milliseconds(4));
            continue;
        }
        // Pacing: simulated time should not run ahead of speed x wall time.
        const double t_wall = now_s();
        if (speed_ > 0 && steps_left_ < 0) {
            const double ahead = (s->time() - pace_sim0_) / speed_ - (t_wall - pace_wall0_);
            if (ahead > 0) {
                publish(changed);
                std::this_thread::sleep_for(std::chrono::duration<double>(std::min(ahead, 0.004)));
                continue;
            }
            if (ahead < -0.25) reset_pacing();  // slower than the factor: do not try to catch up
        }
        const std::size_t n = s->particles().size();
        in_step_ = true;
        const double t0 = now_s();
        const hopper::StepStatus st = setup_->run->advance();
        const double t1 = now_s();
        in_step_ = false;
        rate_step_time_ += t1 - t0;
        rate_particle_steps_ += double(n);
        rate_steps_ += 1;
        total_step_s_ += t1 - t0;
        total_ps_ += double(n);
        if (!bed_stored_ && hop && hop->bed_settled()) {
            // The settled bed into the cache, once per fill (not after a live change: that bed
            // is not what the scene and its overrides fill).
            bed_stored_ = true;
            if (!live_changed_) {
                hopper::Archive bed;
                setup_->run->save(bed);
                opt_.store_bed(opt_.scene, scene_.name, sets_, s->threads(), std::move(bed));
            }
        }
        if (st != hopper::StepStatus::ok) {
            failed_ = hopper::describe_stop(setup_->run->report());
            note("the run stopped at " + failed_, true);
        }
        if (steps_left_ > 0 && --steps_left_ == 0) {
            running_ = false;
            steps_left_ = -1;
        }
        if (t1 - rate_wall0_ >= 0.5) {
            const double dw = t1 - rate_wall0_;
            realtime_factor_ = (s->time() - rate_sim0_) / dw;
            // The discharge's ETA: what is left of the bed at the pace of this window.
            const double p = setup_->run->progress();
            eta_s_ = hop && hop->outlet_open() && p > rate_progress0_ ? (1 - p) * dw / (p - rate_progress0_) : -1;
            rate_progress0_ = p;
            ns_per_ps_ = rate_particle_steps_ > 0 ? 1e9 * rate_step_time_ / rate_particle_steps_ : 0.0;
            steps_per_s_ = rate_steps_ / dw;
            rate_wall0_ = t1;
            rate_sim0_ = s->time();
            rate_step_time_ = rate_particle_steps_ = rate_steps_ = 0;
        }
        publish(changed || !running_);
    }
}

}  // namespace hopperapp
