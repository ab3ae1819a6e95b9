#include "hopper/run.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <new>
#include <sstream>
#include <stdexcept>
#include <string>

namespace hopper {

const char* phase_name(RunPhase p) {
    switch (p) {
        case RunPhase::filling: return "filling";
        case RunPhase::discharging: return "discharging";
        case RunPhase::done: return "done";
        case RunPhase::running: return "running";
    }
    return "?";
}

const std::string& Run::log() const {
    static const std::string none;
    return none;
}

std::string describe_stop(const StepReport& r) {
    std::ostringstream o;
    o << "step " << r.step << " (t = " << r.time << " s)";
    if (r.status != StepStatus::failed) o << ", particle " << r.particle;
    o << ": " << r.cause << ". What to do: " << r.remedy;
    return o.str();
}

long long Run::fault_step_from_env() {
    const char* s = std::getenv("HOPPER_FAULT_STEP");
    return s && *s ? std::atoll(s) : -1LL;
}

StepStatus Run::advance() {
    if (failure_.status != StepStatus::ok) return failure_.status;
    // The one place where what is thrown below a step becomes an outcome: the run stops as a
    // guard stops it, and every command (run, render, bench, the GUI) reports it that way.
    auto fail = [&](const std::string& cause, const std::string& remedy) {
        failure_ = StepReport{};
        failure_.status = StepStatus::failed;
        failure_.step = sim().steps();
        failure_.time = sim().time();
        failure_.cause = cause;
        failure_.remedy = remedy;
        return failure_.status;
    };
    try {
        if (fault_step_ >= 0 && sim().steps() >= std::uint64_t(fault_step_))
            throw std::runtime_error("a fault injected at step " + std::to_string(sim().steps()) + " (HOPPER_FAULT_STEP)");
        return step_once();
    } catch (const std::bad_alloc&) {
        return fail("out of memory", "run fewer particles, or on a machine with more memory");
    } catch (const std::exception& e) {
        return fail(e.what(), "change what the cause names; the run cannot go on from this state");
    } catch (...) {
        return fail("an unknown exception", "report it with the scene file");
    }
}

void Run::set_end_time(double t) {
    end_time_ = t;
    end_step_ = std::numeric_limits<std::uint64_t>::max();
    if (!std::isfinite(t)) return;
    // The steps left to t at the dt in use (all of them for a run that has not started).
    const long long left = std::llround((t - sim().time()) / sim().model().dt);
    end_step_ = sim().steps() + std::uint64_t(std::max(0LL, left));
}

bool Run::finished() const {
    return phase() == RunPhase::done || sim().time() >= end_time_ || sim().steps() >= end_step_;
}

RunPhase PlainRun::phase() const {
    const bool end = sim_->time() >= end_time() || sim_->steps() >= end_step();
    return end ? RunPhase::done : RunPhase::running;
}

void PlainRun::save(Archive& ar) const { sim_->save(ar, "sim/"); }

std::string PlainRun::load(const Archive& ar) { return sim_->load(ar, "sim/"); }

double PlainRun::progress() const {
    return has_end_time() && end_step() > 0 ? double(sim_->steps()) / double(end_step()) : 0.0;
}

}  // namespace hopper
