// The hopper scenario of the seed: a conical hopper below a cylinder, filled with a PSD by
// random sequential placement in batches, settled, then discharged through its outlet, with
// the discharge rate fitted and compared with Beverloo's correlation.
#pragma once

#include "hopper/correlations.h"
#include "hopper/psd.h"
#include "hopper/run.h"
#include "hopper/simulation.h"

#include <limits>
#include <memory>
#include <random>
#include <string>
#include <vector>

namespace hopper {

/// Geometry: the outlet plane is z = 0, the axis is z.
struct HopperSpec {
    double cylinder_diameter = 0.24;  ///< (unit: m)
    double outlet_diameter = 0.06;    ///< D0 (unit: m)
    double cone_angle_deg = 60;       ///< half angle of the cone, from the vertical axis (unit: deg)
    double cylinder_top = 0;          ///< height of the cylinder's top (unit: m); 0: room for the fill
    double cone_height() const;       ///< (R - r0) / tan(angle) (unit: m)
    /// Volume of the cone, outlet to cylinder (unit: m^3).
    double cone_volume() const;
    /// Volume inside the hopper between the heights z0 < z1 (unit: m^3).
    double volume_between(double z0, double z1) const;
    /// The fill's estimate of the volume of a bed with a flat top at h, the cone part taken as a
    /// cone scaled by (h / cone height)^3 (unit: m^3); fill_height() is its inverse (unit: m).
    double fill_volume(double h) const;
    double fill_height(double v) const;
};

struct FillSpec {
    double bed_height = 0.474;     ///< target bed height above the outlet plane (unit: m); 0: use count
    long long count = 0;           ///< target particle count (used when bed_height = 0)
    double ke_threshold = 1e-8;    ///< settled when the mean kinetic energy per particle is below (unit: J)
    double max_time = 10;          ///< give up settling after this much simulated time (unit: s)
    double packing_guess = 0.6;    ///< packing fraction assumed to size the first batch (unit: -)
    double placement_packing = 0.3;///< packing of the random placement region (unit: -)
    /// Batched fill: 0 places the whole first batch at once in one loose column from the
    /// outlet up (the original fill); > 0 places successive batches, each in a loose region at
    /// most this tall just above the bed, the next one released once the previous one has
    /// landed (docs/hopper.md) (unit: m).
    double batch_height = 0;
};

struct DischargeSpec {
    double open_delay = 0;       ///< time between the settled bed and opening the gate (unit: s)
    double remove_below = 0.05;  ///< particles this far below the outlet plane are counted and removed (unit: m)
    double fit_from = 0.2;       ///< fit window start, fraction of the mass that leaves (unit: -)
    double fit_to = 0.8;         ///< fit window end (unit: -)
    double stall_time = 1.0;     ///< the discharge ends when nothing leaves for this long (unit: s)
    double max_time = 60;        ///< longest discharge (unit: s)
    /// The discharge ends once this fraction of the settled bed's mass has left (1: until the
    /// hopper is empty, stalls or max_time; the seed's analysis window is the first half) (unit: -)
    double stop_fraction = 1.0;
    CorrelationSpec correlations;  ///< Beverloo's C and k and the modified forms' constants
    double sample_every = 0.01;  ///< interval of the discharge time series (unit: s)
    bool auto_open = true;       ///< open the outlet by itself once the bed has settled (the GUI waits for a command)
};

struct DischargeSample {
    double t = 0;          ///< time since the outlet opened (unit: s)
    double mass = 0;       ///< discharged mass (unit: kg)
    std::size_t count = 0; ///< discharged particles
    std::size_t remaining = 0;
    double kinetic = 0;    ///< kinetic energy of the particles in the hopper (unit: J)
};

using BeverlooPrediction = CorrelationPrediction;

struct HopperResults {
    double discharge_rate = 0;       ///< least-squares slope (unit: kg/s)
    double r2 = 0;
    double fit_t0 = 0, fit_t1 = 0;   ///< fit window in time since opening (unit: s)
    double mass_discharged = 0;      ///< (unit: kg)
    std::size_t count_discharged = 0;
    std::size_t particles_remaining = 0;
    std::size_t particles_lost = 0;  ///< left the domain other than through the outlet
    double discharge_time = 0;       ///< time from opening to the end of flow (unit: s)
    double bulk_density = 0;         ///< of the settled bed (unit: kg/m^3)
    double packing_fraction = 0;
    double bed_height = 0;           ///< settled bed, equivalent flat surface (unit: m)
    std::size_t particles_filled = 0;
    double fill_time = 0;            ///< simulated time of filling and settling (unit: s)
    std::vector<CorrelationPrediction> correlations;   ///< every correlation (Beverloo's three first)
    /// Beverloo's with the number mean, mass median and Sauter mean (the first three).
    std::vector<BeverlooPrediction> beverloo() const {
        std::vector<BeverlooPrediction> b;
        for (const auto& c : correlations)
            if (c.name == "beverloo") b.push_back(c);
        return b;
    }
    /// Why the discharge ended: "" (not ended), "empty", "stop_fraction" (discharge.stop_fraction
    /// reached), "max_time", "stalled" (nothing left for discharge.stall_time with at most a tenth
    /// of the bed left: the heap the cone keeps), "jammed" (the same with more left: an arch
    /// over the outlet; a jam is never a rate to compare).
    std::string end_reason;
};

/// Walls of the hopper: cone (z from 0 to the cone height), cylinder above, gate at z = 0.
std::vector<Wall> hopper_walls(const HopperSpec& spec, double top);

/// Least-squares line through (t, m); returns slope, and r2.
void fit_line(const std::vector<double>& t, const std::vector<double>& m, double& slope, double& intercept,
              double& r2);

/// The discharge rate as HopperRun::results() fits it: the line through the samples (t, m) whose
/// mass lies between `from` and `to` of `total` (the mass out so far). Also the fit window's
/// first and last time (0 without samples).
struct RateFit {
    double rate = 0, r2 = 0, t0 = 0, t1 = 0;
};
RateFit fit_rate(const std::vector<double>& t, const std::vector<double>& m, double total, double from, double to);


class HopperRun final : public Run {
public:
    /// filling (the fill and its settling), discharging, done.
    using Phase = RunPhase;

    /// base: the materials, interactions, dt and threads of the scene (its walls are kept too).
    HopperRun(const Model& base, const HopperSpec& hopper, const PsdSpec& psd, const FillSpec& fill,
              const DischargeSpec& discharge, std::uint64_t seed);

    Phase phase() const override { return phase_; }
    Simulation& sim() override { return *sim_; }
    const Simulation& sim() const override { return *sim_; }
    HopperRun* hopper() override { return this; }
    const HopperRun* hopper() const override { return this; }
    /// The share of the filled bed that has left (0 while filling).
    double progress() const override;
    const std::vector<DischargeSample>& series() const { return series_; }
    const PsdStats& psd_stats_filled() const { return psd_filled_; }
    /// Results so far (fit over what has left).
    HopperResults results() const;
    double time_since_open() const { return opened_ ? sim_->time() - open_time_ : 0.0; }
    /// Opens the outlet now (the GUI's command); normally it opens after settling.
    void open_outlet();
    /// Closes the outlet again (the GUI's command). Particles straddling the outlet plane inside
    /// the outlet, or below it, were passing through: they are counted as discharged and
    /// removed, so the gate never closes onto a particle. The discharge resumes on open_outlet().
    void close_outlet();
    bool outlet_open() const { return opened_ && !closed_; }
    /// The fill has settled (the outlet may open).
    bool bed_settled() const { return settled_time_ >= 0; }
    const std::string& log() const override { return log_; }
    /// Batches placed so far (the first one, the batched fill's and the top-ups).
    int batches() const { return batches_; }
    /// Largest overlap ratio seen during the fill (filling phase), over all steps (unit: -).
    double fill_peak_overlap() const { return fill_peak_overlap_; }

    /// Checkpoint: the simulation (Simulation::save) and the scenario's own state, each entry
    /// by name ("hopper/<name>", docs/output-format.md): the phase, the generator, the fill
    /// and discharge counters, the discharge series and the log.
    void save(Archive& ar) const override;
    /// Restores what save() wrote into a run built from the same scene. Returns "" or what did
    /// not match (a missing entry is named; the run is left as it was).
    std::string load(const Archive& ar) override;
    /// Starts from a settled bed: a checkpoint written at the moment the bed settled (by
    /// `hopperdem run --save-bed`, the bed cache or `hopperdem bench`), before any of it has left.
    /// The bed's particles, contacts and springs and the fill's results are taken from it; this
    /// run's own live parameters (dt, gravity, the contact coefficients) and materials replace the
    /// bed's, and this scene's discharge settings decide when the outlet opens (at once with
    /// auto_open and no open_delay, which continues the bed's run to the same bits). Returns ""
    /// or why the checkpoint is no settled bed of this hopper (the run is then left unusable:
    /// build it anew).
    std::string load_bed(const Archive& ar);

private:
    /// One step and the phase logic around it (advance_fill, settle, advance_discharge).
    StepStatus step_once() override;
    /// What stopped the run (the simulation's report, or a particle lost from the hopper).
    const StepReport& guard_report() const override { return report_.status != StepStatus::ok ? report_ : sim_->report(); }
    /// The phases of advance(), after the step: the fill (batches, then settle()) and the discharge.
    StepStatus advance_fill();
    /// Batched fill: the next batch once the last one has landed (or the fill's time is up).
    void release_next_batch();
    /// The bed has come to rest (or fill.max_time): trim it, top it up, or mark it settled.
    void settle();
    /// Marks the bed settled: its height h, packing phi and the PSD of what it holds. Returns
    /// the log line.
    std::string mark_settled(double h, double phi);
    StepStatus advance_discharge();
    double fraction_out() const;  ///< the share of the bed's mass that has left (discharged over discharged + left)
    /// Samples the PSD, `chunk` diameters a draw, until their solid volume reaches `volume`
    /// (and at most max_count of them); sorted largest first.
    std::vector<double> sample_volume(double volume, std::size_t chunk,
                                      double max_count = std::numeric_limits<double>::infinity());
    /// Visits every scalar of the scenario's checkpointed state with its entry name.
    template <class Self, class Visit>
    static void visit_scalars(Self& self, Visit&& visit);
    /// Random sequential placement of diameters d (sorted, largest first) in z = [z_lo, z_hi],
    /// growing z_hi up to z_cap when crowded; appends to P. Returns the final z_hi.
    /// avoid_existing: also keep clear of the particles already in P (the batched fill, whose
    /// region may start below a few particles splashing above the bed).
    double place(const std::vector<double>& d, double z_lo, double z_hi, double z_cap, Particles& P,
                 bool avoid_existing = false);
    /// Batched fill: samples the next batch (what fits into a region batch_height tall at
    /// placement_packing, at most what is left) and places it from z_lo up.
    void place_batch(double z_lo, Particles& P);
    /// Batched fill: whether the last batch has landed (so the next one may be released).
    bool batch_landed() const;
    /// Whether the mean kinetic energy (translation and rotation) per particle is below
    /// fill.ke_threshold, over the particles centred at most zmax high (all by default).
    bool settled(double zmax = std::numeric_limits<double>::infinity()) const;
    double measure_bed(double& packing) const;
    void remove_out();
    void sample();

    HopperSpec hopper_;
    PsdSpec psd_;
    FillSpec fill_;
    DischargeSpec dis_;
    std::mt19937_64 rng_;
    std::unique_ptr<Simulation> sim_;
    Phase phase_ = Phase::filling;
    double top_ = 0;
    double density_ = 0;
    std::uint32_t next_id_ = 0;
    bool cut_done_ = false;
    bool opened_ = false;
    bool closed_ = false;         ///< closed again after opening (GUI)
    double closed_for_ = 0;       ///< time spent closed, left out of the stall check (unit: s)
    double closed_at_ = 0;
    double open_time_ = 0;
    double settled_time_ = -1;
    double last_discharge_time_ = 0;
    std::string end_reason_;  ///< HopperResults::end_reason (set once, at the end: not checkpointed)
    double next_sample_ = 0;
    double mass_out_ = 0;
    std::size_t count_out_ = 0, lost_ = 0;
    int batches_ = 0;
    // Batched fill (fill.batch_height > 0); saved as "hopper/fill/*".
    double fill_left_ = 0;          ///< still to place: solid volume (bed height) or count (m^3 or -)
    double batch_time_ = 0;         ///< when the last batch was released (unit: s)
    double batch_fall_ = 0;         ///< its free-fall time from the region's top to the bed top (unit: s)
    double batch_mass_ = 0;         ///< its mass (unit: kg)
    double fill_peak_overlap_ = 0;  ///< largest overlap ratio while filling (unit: -)
    int topups_ = 0;                ///< batched fill: top-up rounds after the bed came out short
    HopperResults settled_;
    PsdStats psd_filled_;
    std::vector<DischargeSample> series_;
    std::string log_;
    StepReport report_;
};

}  // namespace hopper
