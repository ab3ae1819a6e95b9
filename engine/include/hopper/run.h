// The run object: what `hopperdem run`, `render`, `bench` and the GUI's engine thread drive,
// whatever the scene. A plain scene (PlainRun: the explicit particles of the file, up to its
// end_time) and the hopper scenario (HopperRun, hopper/hopper.h) both implement Run, so a
// command steps, checkpoints and reports a run without asking which kind it is; what only a
// hopper has (its results, the discharge series, the outlet) is reached through hopper().
#pragma once

#include "hopper/archive.h"
#include "hopper/simulation.h"

#include <cstdint>
#include <limits>
#include <memory>
#include <string>

namespace hopper {

class HopperRun;

/// Where a run is: a hopper fills (and settles), discharges, is done; a plain scene runs, is done.
enum class RunPhase { filling, discharging, done, running };
/// "filling", "discharging", "done", "running".
const char* phase_name(RunPhase p);

/// What stopped a run, in one line: "step N (t = T s), particle P: CAUSE. What to do: REMEDY"
/// (no particle for a failed step, StepStatus::failed).
std::string describe_stop(const StepReport& r);

class Run {
public:
    virtual ~Run() = default;

    /// One step and the scenario's logic around it. Never throws: an exception thrown below it
    /// (a neighbour-list build that cannot go on, memory) stops the run as a guard does, with
    /// StepStatus::failed and the step, the cause and a remedy in report(); every later call
    /// returns failed without stepping.
    StepStatus advance();
    virtual RunPhase phase() const = 0;
    const char* phase_name() const { return hopper::phase_name(phase()); }
    virtual Simulation& sim() = 0;
    virtual const Simulation& sim() const = 0;
    /// What stopped the run (the simulation's report, the scenario's own guard, or the failure
    /// advance() caught).
    const StepReport& report() const { return failure_.status != StepStatus::ok ? failure_ : guard_report(); }
    /// Checkpoint: the simulation ("sim/") and the scenario's own state, entries by name.
    virtual void save(Archive& ar) const = 0;
    /// Restores what save() wrote into a run built from the same scene. Returns "" or what did
    /// not match (a missing entry is named).
    virtual std::string load(const Archive& ar) = 0;
    /// The scenario's log so far (fill batches, settling, lost particles); plain scenes: empty.
    virtual const std::string& log() const;
    /// How far the run is, 0 to 1, for progress lines (a hopper: the share of the bed that has left).
    virtual double progress() const = 0;
    /// The hopper scenario's extras (results, series, outlet); nullptr for a plain scene.
    virtual HopperRun* hopper() { return nullptr; }
    virtual const HopperRun* hopper() const { return nullptr; }

    /// The end condition: the run is finished when its phase is done, or at end_time, or at
    /// end_step: the step count when it is set plus the steps left to end_time at the dt in use
    /// (round(end_time / dt) for a run that has not started). Infinity: no end time (a hopper
    /// then runs until its discharge is done).
    void set_end_time(double t);
    double end_time() const { return end_time_; }
    std::uint64_t end_step() const { return end_step_; }
    bool has_end_time() const { return end_step_ != std::numeric_limits<std::uint64_t>::max(); }
    bool finished() const;

protected:
    /// The step and the scenario's logic (advance() calls it and catches what it throws).
    virtual StepStatus step_once() = 0;
    /// What a guard reported (the simulation's or the scenario's own).
    virtual const StepReport& guard_report() const = 0;

private:
    StepReport failure_;
    /// Fault injection for the tests of advance()'s catch (docs/reliability.md): with
    /// HOPPER_FAULT_STEP=N in the environment when the run is built, the step throws once the
    /// simulation has made N steps. -1: none.
    long long fault_step_ = fault_step_from_env();
    static long long fault_step_from_env();
    double end_time_ = std::numeric_limits<double>::infinity();
    std::uint64_t end_step_ = std::numeric_limits<std::uint64_t>::max();
};

/// A scene without a scenario: the simulation of its explicit particles up to its end time.
class PlainRun final : public Run {
public:
    explicit PlainRun(std::unique_ptr<Simulation> sim) : sim_(std::move(sim)) {}

    /// running, and done once the end time is reached.
    RunPhase phase() const override;
    Simulation& sim() override { return *sim_; }
    const Simulation& sim() const override { return *sim_; }
    void save(Archive& ar) const override;
    std::string load(const Archive& ar) override;
    /// The share of the steps to end_time done (0 without an end time).
    double progress() const override;

private:
    StepStatus step_once() override { return sim_->step(); }
    const StepReport& guard_report() const override { return sim_->report(); }
    std::unique_ptr<Simulation> sim_;
};

}  // namespace hopper
