#include "run_command.h"

#include "analyze_command.h"
#include "column_table.h"
#include "output.h"
#include "progress.h"

#include "hopper/hash.h"
#include "hopper/hopper.h"
#include "hopper/io/beds.h"
#include "hopper/io/files.h"
#include "hopper/io/h5.h"
#include "hopper/run.h"
#include "hopper/scene.h"
#include "hopper/simulation.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

namespace hopperapp {

namespace fs = std::filesystem;
using hopper::Vec3;

namespace {

/// The PSD as the scene sets it: mean, width and bounds (numbers only: run.h5 keeps them as
/// attributes; the realised PSD is beside it).
nlohmann::ordered_json psd_set_json(const hopper::PsdSpec& ps) {
    return {{"set_mean_m", ps.mean_diameter}, {"set_sigma_over_mu", ps.sigma_over_mu}, {"d_min_bound_m", ps.lower()},
            {"d_max_bound_m", ps.upper()}};
}

}  // namespace

namespace {

/// Writes a file atomically: a temporary beside it, then rename.
bool write_atomic(const fs::path& path, const std::string& data, std::string& err) {
    return hopper::io::write_text_atomic(path, data, err);
}

/// Set by SIGINT or SIGTERM; the run loop checks it between steps.
volatile std::sig_atomic_t g_signal = 0;
extern "C" void on_signal(int sig) { g_signal = sig; }

/// SIGINT and SIGTERM set g_signal for the duration of a run; the old handlers come back after.
struct SignalScope {
    struct sigaction old_int {}, old_term {};
    SignalScope() {
        g_signal = 0;
        struct sigaction sa {};
        sa.sa_handler = on_signal;
        sigemptyset(&sa.sa_mask);
        sigaction(SIGINT, &sa, &old_int);
        sigaction(SIGTERM, &sa, &old_term);
    }
    ~SignalScope() {
        sigaction(SIGINT, &old_int, nullptr);
        sigaction(SIGTERM, &old_term, nullptr);
    }
};

std::string human_bytes(std::uintmax_t b) {
    char buf[64];
    if (b >= (1u << 20)) std::snprintf(buf, sizeof buf, "%.1f MiB", double(b) / double(1u << 20));
    else std::snprintf(buf, sizeof buf, "%.1f KiB", double(b) / 1024.0);
    return buf;
}

const char* status_text(hopper::StepStatus s) {
    switch (s) {
        case hopper::StepStatus::ok: return "ok";
        case hopper::StepStatus::non_finite: return "non-finite value (NaN or infinity): the time step is too large for the stiffness, or the initial state overlaps badly";
        case hopper::StepStatus::overlap_too_large: return "overlap too large";
        case hopper::StepStatus::escaped: return "a particle escaped";
        case hopper::StepStatus::energy_rising: return "energy rising";
        case hopper::StepStatus::failed: return "the step could not be completed";
    }
    return "?";
}


// ---- the resume policy ------------------------------------------------------------------------

/// --resume DIR: reads DIR/checkpoint.h5 into ckpt and takes the scene, its overrides and the
/// output directory from it (refusing what cannot be resumed). Returns 0 or the exit code.
int resolve_resume(RunOptions& opt, hopper::Archive& ckpt, std::string& scene_text) {
    const fs::path dir = opt.resume;
    const fs::path cp = dir / "checkpoint.h5";
    if (!fs::exists(cp)) {
        std::cerr << "error: --resume " << dir.string() << ": there is no checkpoint.h5 in that directory (a run writes one every "
                  << "output.checkpoint_every of simulated time and on SIGINT or SIGTERM). Fix: name the --out directory of an "
                  << "interrupted run, or start anew with hopperdem run SCENE --out " << dir.string() << "\n";
        return 2;
    }
    std::string err;
    if (!hopper::io::read_checkpoint(cp, ckpt, err)) {
        std::cerr << "error: --resume " << dir.string() << ": " << err << ". Fix: start the run anew with hopperdem run SCENE --out "
                  << dir.string() << "\n";
        return 2;
    }
    std::uint64_t finished = 0;
    std::string path, sets;
    if (!ckpt.get_text("run/scene_text", scene_text) || !ckpt.get_text("run/scene_path", path) ||
        !ckpt.get_text("run/sets", sets) || !ckpt.get_scalar("run/finished", finished)) {
        std::cerr << "error: --resume " << dir.string() << ": " << ckpt.error() << " in checkpoint.h5 (not written by hopperdem run?)\n";
        return 2;
    }
    if (finished) {
        std::cerr << "error: --resume " << dir.string() << ": the run there has finished; there is nothing to resume. Fix: start "
                  << "a new run with hopperdem run SCENE --out NEWDIR (or --out " << dir.string() << " --overwrite)\n";
        return 2;
    }
    if (!opt.scene.empty() && hopper::io::read_text_file(opt.scene) != scene_text) {
        std::cerr << "error: --resume " << dir.string() << ": the scene file " << opt.scene << " differs from the one the run "
                  << "started with (" << path << ", kept in checkpoint.h5). Fix: leave the scene out (hopperdem run --resume "
                  << dir.string() << "), or start a new run in another --out directory\n";
        return 2;
    }
    if (!opt.sets.empty()) {
        std::cerr << "error: --resume " << dir.string() << ": --set cannot change a resumed run (its overrides are kept in "
                  << "checkpoint.h5). Fix: drop the --set options, or start a new run\n";
        return 2;
    }
    opt.scene = path;
    opt.sets.clear();
    std::stringstream ss(sets);
    for (std::string line; std::getline(ss, line);)
        if (!line.empty()) opt.sets.push_back(line);
    if (!opt.out.empty() && fs::path(opt.out) != dir) {
        std::cerr << "error: --resume " << dir.string() << " writes into that directory: leave out --out (" << opt.out << ")\n";
        return 2;
    }
    opt.out = dir.string();
    return 0;
}

/// A new run into a directory that holds an earlier run: refused (bad input loses no data and
/// never mixes two runs' files), unless --overwrite, which removes the earlier run's files
/// first (earlier_run_files: only those a run writes). An interrupted run is named as such.
/// Then the directory is made. Returns 0 or the exit code.
int prepare_out_dir(const fs::path& out, bool resume, bool overwrite) {
    const std::vector<fs::path> earlier = resume ? std::vector<fs::path>{} : earlier_run_files(out);
    if (!earlier.empty() && !overwrite) {
        hopper::Archive old;
        std::string e2;
        std::uint64_t finished = 1;
        if (fs::exists(out / "checkpoint.h5") && hopper::io::read_checkpoint(out / "checkpoint.h5", old, e2))
            old.get_scalar("run/finished", finished);
        if (!finished) {
            std::cerr << "error: --out " << out.string() << " holds an interrupted run (its checkpoint.h5 is not finished); a new run "
                      << "would overwrite it. Fix: continue it with hopperdem run --resume " << out.string()
                      << ", or choose another --out, or pass --overwrite to discard it\n";
            return 2;
        }
        std::string names;
        for (std::size_t k = 0; k < earlier.size() && k < 3; ++k) names += (k ? ", " : "") + earlier[k].string();
        if (earlier.size() > 3) names += " and " + std::to_string(earlier.size() - 3) + " more";
        std::cerr << "error: --out " << out.string() << " holds an earlier run's files (" << names << "); a new run would mix "
                  << "with them. Fix: pass --overwrite to remove them first (other files are kept), or choose another --out\n";
        return 2;
    }
    std::error_code ec;
    for (const auto& rel : earlier) {
        fs::remove(out / rel, ec);
        if (ec) {
            std::cerr << "error: --overwrite: cannot remove " << (out / rel).string() << ": " << ec.message() << "\n";
            return 2;
        }
    }
    for (const char* sub : {"vtk", "analysis"})
        if (fs::is_directory(out / sub, ec) && fs::is_empty(out / sub, ec)) fs::remove(out / sub, ec);
    fs::create_directories(out, ec);
    if (ec) {
        std::cerr << "error: --out " << out << ": cannot create the directory: " << ec.message() << "\n";
        return 2;
    }
    return 0;
}

// ---- what the run records -----------------------------------------------------------------------

using Kind = ColumnTable::Kind;

/// The run's time series, trace and counters: kept in memory, carried by every checkpoint
/// ("run/timeseries/<column>", "run/trace/<column>", "run/<counter>"), written at the end.
struct RunTables {
    ColumnTable series{{{"time_s", Kind::real}, {"phase", Kind::text}, {"particles", Kind::count}, {"contacts", Kind::count},
                        {"kinetic_J", Kind::real}, {"rotational_J", Kind::real}, {"elastic_J", Kind::real},
                        {"potential_J", Kind::real}, {"total_J", Kind::real}, {"max_overlap_ratio", Kind::real}},
                       6};
    ColumnTable trace{{{"time_s", Kind::real}, {"id", Kind::count}, {"x", Kind::real}, {"y", Kind::real}, {"z", Kind::real},
                       {"vx", Kind::real}, {"vy", Kind::real}, {"vz", Kind::real}, {"wx", Kind::real}, {"wy", Kind::real},
                       {"wz", Kind::real}, {"fx", Kind::real}, {"fy", Kind::real}, {"fz", Kind::real}},
                      12};
    double max_overlap = 0;
    std::uint64_t particle_steps = 0;
    double wall_before = 0;  ///< wall time of the run before it was resumed (unit: s)
    double next_snapshot = 0, next_checkpoint = 0;

    void save(hopper::Archive& ar, double wall) const {
        series.save(ar, "run/timeseries/");
        trace.save(ar, "run/trace/");
        ar.put("run/max_overlap", max_overlap);
        ar.put("run/particle_steps", particle_steps);
        ar.put("run/wall_time_s", wall);
        ar.put("run/next_snapshot_s", next_snapshot);
        ar.put("run/next_checkpoint_s", next_checkpoint);
    }
    std::string load(const hopper::Archive& ar) {
        if (auto e = series.load(ar, "run/timeseries/"); !e.empty()) return e;
        if (auto e = trace.load(ar, "run/trace/"); !e.empty()) return e;
        if (!ar.get_scalar("run/max_overlap", max_overlap) || !ar.get_scalar("run/particle_steps", particle_steps) ||
            !ar.get_scalar("run/wall_time_s", wall_before) || !ar.get_scalar("run/next_snapshot_s", next_snapshot) ||
            !ar.get_scalar("run/next_checkpoint_s", next_checkpoint))
            return ar.error();
        return "";
    }
    /// A row of the time series ("run" in the phase column for a plain scene).
    void add_series_row(const hopper::Run& run) {
        const hopper::Simulation& sim = run.sim();
        const auto e = sim.energies();
        series.add_row({sim.time(), run.hopper() ? run.phase_name() : "run", sim.particles().size(), sim.contacts(),
                        e.kinetic_translational, e.kinetic_rotational, e.elastic, e.potential, e.total(), sim.max_overlap_ratio()});
    }
    /// The traced particles still present, in the order given.
    void add_trace_rows(const hopper::Simulation& sim, const std::vector<unsigned>& ids) {
        if (ids.empty()) return;
        const auto& p = sim.particles();
        std::map<std::uint32_t, std::size_t> index;
        for (std::size_t i = 0; i < p.size(); ++i) index[p.id[i]] = i;
        for (unsigned id : ids) {
            auto it = index.find(id);
            if (it == index.end()) continue;
            const std::size_t i = it->second;
            const Vec3 fc = p.f[i] - p.mass[i] * sim.model().gravity;
            trace.add_row({sim.time(), id, p.x[i].x(), p.x[i].y(), p.x[i].z(), p.v[i].x(), p.v[i].y(), p.v[i].z(), p.w[i].x(),
                           p.w[i].y(), p.w[i].z(), fc.x(), fc.y(), fc.z()});
        }
    }
};

/// The discharge series of a hopper run as a table (discharge.csv and run.h5's /discharge).
ColumnTable discharge_table(const hopper::HopperRun& hop) {
    ColumnTable t({{"t_since_open_s", Kind::real}, {"mass_kg", Kind::real}, {"count", Kind::count}, {"remaining", Kind::count},
                   {"kinetic_J", Kind::real}},
                  10);
    for (const auto& smp : hop.series()) t.add_row({smp.t, smp.mass, smp.count, smp.remaining, smp.kinetic});
    return t;
}

nlohmann::ordered_json psd_json(const hopper::PsdStats& ps) {
    return {{"count", ps.count}, {"mean_m", ps.mean}, {"sigma_over_mu", ps.sigma_over_mu},
            {"d10_number_m", ps.d10_n}, {"d50_number_m", ps.d50_n}, {"d90_number_m", ps.d90_n},
            {"d10_mass_m", ps.d10_m}, {"d50_mass_m", ps.d50_m}, {"d90_mass_m", ps.d90_m},
            {"d32_m", ps.d32}, {"d_min_m", ps.d_min}, {"d_max_m", ps.d_max}};
}

/// summary.json's hopper part: the discharge results, Beverloo's predictions, the PSD.
void hopper_summary(nlohmann::ordered_json& j, const hopper::HopperRun& hop, const hopper::Scene& scene) {
    const auto r = hop.results();
    j["discharge_rate_kg_s"] = r.discharge_rate;
    j["fit_window"] = {{"from_fraction", scene.discharge.fit_from}, {"to_fraction", scene.discharge.fit_to},
                       {"t_start_s", r.fit_t0}, {"t_end_s", r.fit_t1}};
    j["r2"] = r.r2;
    j["mass_discharged_kg"] = r.mass_discharged;
    j["particles_discharged"] = r.count_discharged;
    j["particles_remaining"] = r.particles_remaining;
    j["particles_lost"] = r.particles_lost;
    j["particles_filled"] = r.particles_filled;
    j["discharge_time_s"] = r.discharge_time;
    j["discharge_end"] = r.end_reason;
    j["fill_time_s"] = r.fill_time;
    j["bed_height_m"] = r.bed_height;
    j["bulk_density_kg_m3"] = r.bulk_density;
    j["packing_fraction"] = r.packing_fraction;
    nlohmann::ordered_json bev = nlohmann::ordered_json::object();
    const auto& cs = scene.discharge.correlations;
    bev["C"] = cs.beverloo_c;
    bev["k"] = cs.beverloo_k;
    for (const auto& b : r.beverloo())
        bev[b.diameter_kind] = {{"d_m", b.d}, {"rate_kg_s", b.rate}, {"error_percent", b.error_percent}};
    j["beverloo"] = bev;
    // Every correlation, each with the three diameters (docs/hopper.md, "Correlations").
    nlohmann::ordered_json cor = nlohmann::ordered_json::object();
    for (const auto& c : r.correlations) {
        auto& e = cor[c.name];
        if (!e.contains("reference")) e["reference"] = c.reference;
        e[c.diameter_kind] = {{"d_m", c.d}, {"rate_kg_s", c.rate}, {"error_percent", c.error_percent}};
    }
    cor["constants"] = {{"beverloo_c", cs.beverloo_c}, {"beverloo_k", cs.beverloo_k},
                        {"rose_tanaka_stagnant_angle_deg", cs.stagnant_angle_deg}, {"mankoc_b", cs.mankoc_b}};
    j["correlations"] = cor;
    nlohmann::ordered_json psd = {{"definition", hopper::psd_definition_name(scene.psd.definition)}};
    psd.update(psd_set_json(scene.psd));
    if (scene.psd.definition == hopper::PsdDefinition::tabulated) {
        // The table as given (its set mean and sigma/mu above are the table's).
        psd["basis"] = scene.psd.by_mass ? "mass" : "number";
        for (const auto& c : scene.psd.classes) psd["classes"].push_back({c.d_lo, c.d_hi, c.fraction});
    }
    const nlohmann::ordered_json filled = psd_json(hop.psd_stats_filled());
    for (const auto& [k, v] : filled.items()) psd[k] = v;
    j["psd"] = psd;
    j["discharge_series"] = "discharge.csv";
}

/// run.h5's hopper attributes: the filled bed's PSD and the results.
void hopper_attributes(std::map<std::string, std::map<std::string, double>>& attrs, const hopper::HopperRun& hop) {
    const nlohmann::ordered_json filled = psd_json(hop.psd_stats_filled());
    for (const auto& [k, v] : filled.items()) attrs["/psd/filled"][k] = v.get<double>();
    const auto r = hop.results();
    attrs["/results"] = {{"discharge_rate_kg_s", r.discharge_rate}, {"r2", r.r2}, {"mass_discharged_kg", r.mass_discharged},
                         {"bulk_density_kg_m3", r.bulk_density}, {"packing_fraction", r.packing_fraction},
                         {"bed_height_m", r.bed_height}, {"particles_filled", double(r.particles_filled)}};
}

/// failure_state.csv: every particle at the stop of a run a guard stopped.
void write_failure_state(const fs::path& path, const hopper::Particles& p) {
    std::ostringstream st;
    st << "id,x,y,z,vx,vy,vz,wx,wy,wz,diameter,fx,fy,fz\n";
    st.precision(12);
    for (std::size_t i = 0; i < p.size(); ++i)
        st << p.id[i] << "," << p.x[i].x() << "," << p.x[i].y() << "," << p.x[i].z() << "," << p.v[i].x() << "," << p.v[i].y()
           << "," << p.v[i].z() << "," << p.w[i].x() << "," << p.w[i].y() << "," << p.w[i].z() << "," << 2 * p.radius[i] << ","
           << p.f[i].x() << "," << p.f[i].y() << "," << p.f[i].z() << "\n";
    std::string e2;
    write_atomic(path, st.str(), e2);
}

// ---- the run --------------------------------------------------------------------------------------

/// How the loop ended.
struct Outcome {
    hopper::StepStatus status = hopper::StepStatus::ok;
    int interrupted = 0;  ///< the signal
    bool writer_failed = false;  ///< the output writer failed (RunOutput::failed): stopped, resumable
    bool finished = false;
    double wall = 0;      ///< wall time of the whole run, resumed parts included (unit: s)
};

/// `hopperdem run` once its scene is made runnable: the output, the loop, the summary.
class RunCommand {
public:
    RunCommand(const RunOptions& opt, const hopper::Scene& scene, std::string scene_text, hopper::RunSetup& setup, fs::path out)
        : opt_(opt), scene_(scene), scene_text_(std::move(scene_text)), setup_(setup), run_(*setup.run), sim_(run_.sim()),
          out_(std::move(out)), want_snapshots_(scene.output.snapshots) {
        if (want_snapshots_ && !sim_.particles().force_recording()) sim_.set_force_recording(true);  // the collision force field
    }

    /// Loads the checkpoint's state (the run's and the record's). Returns 0 or the exit code.
    int resume(const hopper::Archive& ckpt);
    /// A new run: the first rows.
    void begin();
    /// A new run from a settled bed (`from`: where it came from, for the log and summary.json).
    /// Returns 0 or the exit code.
    int start_from_bed(const hopper::Archive& bed, const std::string& from);
    /// Write the settled bed to `file` (cache: into the bed cache under key) once it settles.
    void save_bed_at_settle(fs::path file, const hopper::io::BedCache* cache, std::string key) {
        save_bed_file_ = std::move(file);
        save_cache_ = cache;
        bed_key_ = std::move(key);
    }
    int execute();

private:
    void print_header() const;
    bool start_output(std::string& err);
    void checkpoint(bool finished);
    void snapshot();
    /// The settled bed to its file or the cache (the step the bed settled on).
    void save_bed();
    Outcome loop();
    /// The progress line every 64 steps, and the scenario's new log lines.
    void show_progress(Progress& progress);
    /// progress.json (phase, simulated time, fraction, ETA), at most every 10 s of wall time:
    /// what `hopperdem sweep --status` shows of a running case.
    void write_progress(bool now);
    nlohmann::ordered_json summary(const Outcome& o) const;
    /// run.h5's tables, the CSV files and summary.json. False (with err) on a write error.
    bool write_files(nlohmann::ordered_json& j, std::string& err);
    void print_results(const Outcome& o, const nlohmann::ordered_json& j) const;
    /// output.analyze after a finished run: 0, or 1 when the analysis's files cannot be written.
    int analyze_after_run() const;

    const RunOptions& opt_;
    const hopper::Scene& scene_;
    std::string scene_text_;
    hopper::RunSetup& setup_;
    hopper::Run& run_;
    hopper::Simulation& sim_;
    fs::path out_;
    bool want_snapshots_ = false;
    std::uint64_t resumed_from_ = 0;
    std::string bed_from_;         ///< the settled bed this run started from ("": its own fill)
    fs::path save_bed_file_;       ///< where to write the settled bed ("": nowhere)
    const hopper::io::BedCache* save_cache_ = nullptr;
    std::string bed_key_;
    std::string bed_saved_;        ///< where it was written
    bool bed_done_ = false;        ///< saved, or not to be
    std::uint64_t every_ = 1;  ///< steps between time-series rows
    std::size_t log_shown_ = 0;
    RunTables rec_;
    RunOutput output_;
    std::chrono::steady_clock::time_point t0_;
    std::chrono::steady_clock::time_point progress_written_{};
};

int RunCommand::resume(const hopper::Archive& ckpt) {
    std::string err = run_.load(ckpt);
    if (err.empty()) err = rec_.load(ckpt);
    if (!err.empty()) {
        std::cerr << "error: --resume " << opt_.resume << ": the checkpoint does not fit the scene: " << err
                  << ". Fix: start the run anew\n";
        return 2;
    }
    resumed_from_ = sim_.steps();
    std::uint64_t ck_threads = 0;
    ckpt.get_scalar("sim/threads", ck_threads);
    if (int(ck_threads) != sim_.threads() && !opt_.quiet)
        std::fprintf(stderr, "note: the run was checkpointed with %d threads and resumes with %d: it goes on, but not bit "
                     "for bit as it would have (pass --threads %d for that)\n", int(ck_threads), sim_.threads(), int(ck_threads));
    return 0;
}

void RunCommand::begin() {
    rec_.next_checkpoint = scene_.output.checkpoint_every;
    if (want_snapshots_) sim_.refresh_forces();  // collision forces of the first snapshot
    rec_.add_series_row(run_);
    rec_.add_trace_rows(sim_, opt_.trace);
}

int RunCommand::start_from_bed(const hopper::Archive& bed, const std::string& from) {
    hopper::HopperRun* hop = run_.hopper();
    const std::string err = hop ? hop->load_bed(bed) : "the scene is no hopper scene";
    if (!err.empty()) {
        std::cerr << "error: --bed " << from << ": " << err << ". Fix: pass a bed written by hopperdem run --save-bed (or "
                  << "--bed-cache) for a hopper of the same size, or leave --bed out to fill anew\n";
        return 2;
    }
    bed_from_ = from;
    bed_done_ = true;
    if (!opt_.quiet)
        std::fprintf(stderr, "bed: %zu settled particles from %s (t = %.4f s; the fill is skipped, this scene's dt %.3g s and "
                     "contact settings apply)\n", sim_.particles().size(), from.c_str(), sim_.time(), sim_.model().dt);
    // The bed's forces are those of its last step (no refresh: the same bits as the run that
    // filled it); the collision-force field of the snapshots needs them recorded from here on.
    if (want_snapshots_ && !sim_.particles().force_recording()) sim_.set_force_recording(true);
    rec_.next_checkpoint = sim_.time() + scene_.output.checkpoint_every;
    rec_.add_series_row(run_);
    rec_.add_trace_rows(sim_, opt_.trace);
    return 0;
}

void RunCommand::save_bed() {
    bed_done_ = true;
    hopper::Archive ar;
    run_.save(ar);
    std::string err;
    bool ok;
    if (save_cache_) {
        ok = save_cache_->store(fs::path(opt_.scene).stem().string(), bed_key_, scene_.name, std::move(ar), err);
        if (ok) bed_saved_ = save_cache_->file_for(fs::path(opt_.scene).stem().string(), bed_key_).string();
    } else {
        hopper::io::tag_bed(ar, bed_key_, scene_.name);
        std::error_code ec;
        if (save_bed_file_.has_parent_path()) fs::create_directories(save_bed_file_.parent_path(), ec);
        ok = hopper::io::write_checkpoint(ar, save_bed_file_, err);
        if (ok) bed_saved_ = save_bed_file_.string();
    }
    if (!ok) std::fprintf(stderr, "warning: the settled bed could not be written (%s); the run goes on\n", err.c_str());
    else if (!opt_.quiet) std::fprintf(stderr, "bed: the settled bed written to %s\n", bed_saved_.c_str());
}

void RunCommand::print_header() const {
    if (opt_.quiet) return;
    const hopper::TimeStepInfo& dtinfo = setup_.dt;
    std::fprintf(stderr, "hopperdem run %s: %zu particles, %d threads\n", opt_.scene.c_str(), sim_.particles().size(), sim_.threads());
    std::fprintf(stderr, "time step: dt %.3g s; smallest particle d = %.3g m: Rayleigh time %.3g s (dt at most %.3g s), Hertz contact "
                 "%.3g s at %.2f m/s (%.0f steps per contact)\n", sim_.model().dt, dtinfo.d_min, dtinfo.rayleigh, dtinfo.safe,
                 dtinfo.hertz, dtinfo.impact_speed, dtinfo.steps_per_contact);
    if (!dtinfo.note.empty()) std::fprintf(stderr, "%s\n", dtinfo.note.c_str());
    std::fprintf(stderr, "%s", run_.log().c_str());
}

bool RunCommand::start_output(std::string& err) {
    RunOutput::Options oo;
    oo.dir = out_;
    oo.snapshots = want_snapshots_;
    oo.vtk = want_snapshots_ && scene_.output.vtk;
    oo.walls = sim_.model().walls;
    oo.resume = !opt_.resume.empty();
    oo.resume_time = sim_.time();
    auto& m = oo.meta;
    m.scene_name = scene_.name;
    m.scene_file = opt_.scene;
    m.scene_text = scene_text_;
    m.overrides = opt_.sets;
    m.threads = sim_.threads();
    m.dt = sim_.model().dt;
    if (run_.hopper()) {
        m.psd = psd_set_json(scene_.psd);
        m.hopper = {{"cone_height_m", scene_.hopper.cone_height()}, {"cylinder_diameter_m", scene_.hopper.cylinder_diameter},
                    {"outlet_diameter_m", scene_.hopper.outlet_diameter}, {"cone_angle_deg", scene_.hopper.cone_angle_deg}};
    }
    return output_.start(oo, err);
}

void RunCommand::checkpoint(bool finished) {
    const auto c0 = std::chrono::steady_clock::now();
    hopper::Archive ar;
    run_.save(ar);
    ar.put_text("run/scene_text", scene_text_);
    ar.put_text("run/scene_path", opt_.scene);
    std::string sets;
    for (const auto& x : opt_.sets) sets += x + "\n";
    ar.put_text("run/sets", sets);
    ar.put("run/finished", std::uint64_t(finished ? 1 : 0));
    rec_.save(ar, rec_.wall_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count());
    output_.push_checkpoint(std::move(ar));
    output_.copy_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
}

void RunCommand::snapshot() {
    const auto c0 = std::chrono::steady_clock::now();
    hopper::io::SnapshotFrame fr;
    hopper::io::take_frame(sim_, run_.hopper(), fr);
    output_.push_snapshot(std::move(fr));
    output_.copy_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count();
}

void RunCommand::show_progress(Progress& progress) {
    char what[160];
    if (const hopper::HopperRun* hop = run_.hopper()) {
        const auto& ser = hop->series();
        std::snprintf(what, sizeof what, "%s t = %.3f s, %zu particles, %.3f kg out", hop->phase_name(), sim_.time(),
                      sim_.particles().size(), ser.empty() ? 0.0 : ser.back().mass);
    } else {
        std::snprintf(what, sizeof what, "t = %.4f / %.4f s", sim_.time(), scene_.end_time);
    }
    if (run_.log().size() > log_shown_ && !opt_.quiet) {
        progress.done();
        std::fprintf(stderr, "%s", run_.log().substr(log_shown_).c_str());
        log_shown_ = run_.log().size();
    }
    progress.update(run_.progress(), what);
    write_progress(false);
}

void RunCommand::write_progress(bool now) {
    const auto t = std::chrono::steady_clock::now();
    if (!now && t - progress_written_ < std::chrono::seconds(10)) return;
    progress_written_ = t;
    const double el = rec_.wall_before + std::chrono::duration<double>(t - t0_).count();
    const double f = run_.progress();
    nlohmann::ordered_json j;
    j["phase"] = run_.phase_name();
    j["sim_time_s"] = sim_.time();
    j["fraction"] = f;
    j["particles"] = sim_.particles().size();
    j["elapsed_s"] = el;
    j["eta_s"] = f > 1e-6 ? (std::chrono::duration<double>(t - t0_).count()) * (1 - f) / f : -1.0;
    j["unix_time"] = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
    std::string err;
    write_atomic(out_ / "progress.json", j.dump(2) + "\n", err);
}

Outcome RunCommand::loop() {
    Outcome o;
    const double half_dt = 0.5 * sim_.model().dt;
    const double snapshot_every = scene_.output.snapshot_every, checkpoint_every = scene_.output.checkpoint_every;
    SignalScope signals;
    Progress progress(opt_.quiet);
    t0_ = std::chrono::steady_clock::now();
    write_progress(true);
    while (sim_.steps() < run_.end_step()) {
        if (g_signal) { o.interrupted = g_signal; break; }
        if (output_.failed()) { o.writer_failed = true; break; }
        rec_.particle_steps += sim_.particles().size();
        o.status = run_.advance();
        const std::uint64_t s = sim_.steps();
        rec_.max_overlap = std::max(rec_.max_overlap, sim_.max_overlap_ratio());
        rec_.add_trace_rows(sim_, opt_.trace);
        if (s % every_ == 0) rec_.add_series_row(run_);
        if (o.status != hopper::StepStatus::ok) break;
        if (!bed_done_ && (save_cache_ || !save_bed_file_.empty()) && run_.hopper() && run_.hopper()->bed_settled()) save_bed();
        const bool last = run_.finished();
        if (want_snapshots_ && (sim_.time() >= rec_.next_snapshot - half_dt || last)) {
            snapshot();
            while (rec_.next_snapshot <= sim_.time() + half_dt) rec_.next_snapshot += snapshot_every;
        }
        if (last) { o.finished = true; break; }
        if (checkpoint_every > 0 && sim_.time() >= rec_.next_checkpoint - half_dt) {
            while (rec_.next_checkpoint <= sim_.time() + half_dt) rec_.next_checkpoint += checkpoint_every;
            checkpoint(false);
        }
        if ((s & 63) == 0) show_progress(progress);
    }
    o.wall = rec_.wall_before + std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    progress.done();
    return o;
}

nlohmann::ordered_json RunCommand::summary(const Outcome& o) const {
    const hopper::TimeStepInfo& dtinfo = setup_.dt;
    const auto e = sim_.energies();
    nlohmann::ordered_json j;
    j["scene"] = opt_.scene;
    j["status"] = o.status == hopper::StepStatus::failed ? "failed"
                  : o.status != hopper::StepStatus::ok ? "diverged"
                  : o.interrupted || o.writer_failed   ? "interrupted"
                                                       : "completed";
    if (o.status != hopper::StepStatus::ok) j["stop"] = hopper::describe_stop(run_.report());
    if (o.writer_failed) j["stop"] = "the output writer failed (the cause is printed; continue with --resume)";
    if (resumed_from_) j["resumed_from_step"] = resumed_from_;
    if (!bed_from_.empty()) j["bed_from"] = bed_from_;
    if (!bed_saved_.empty()) j["bed_saved"] = bed_saved_;
    j["particles"] = sim_.particles().size();
    j["steps"] = sim_.steps();
    j["dt_s"] = sim_.model().dt;
    j["sim_time_s"] = sim_.time();
    j["wall_time_s"] = o.wall;
    j["ns_per_particle_step"] = rec_.particle_steps ? o.wall * 1e9 / double(rec_.particle_steps) : 0.0;
    j["threads"] = sim_.threads();
    j["max_overlap_ratio"] = rec_.max_overlap;
    j["kinetic_energy_J"] = e.kinetic();
    j["elastic_energy_J"] = e.elastic;
    j["potential_energy_J"] = e.potential;
    if (const hopper::EnergyLedger& led = sim_.energy_ledger(); led.on) {
        // The energy balance since the ledger's mark (the opening of a hopper): the energy now,
        // plus what the contacts dissipated and removed particles carried away, against the
        // energy then. The residual is what the integration made (> 0) or lost (docs/accuracy.md).
        const double diss = led.dissipated_total(), res = led.residual(e);
        auto& b = j["energy_balance"];
        b["from_s"] = led.time_at_mark;
        b["total_at_mark_J"] = led.total_at_mark;
        b["total_now_J"] = e.total();
        b["dissipated_J"] = diss;
        b["dissipated_normal_J"] = led.dissipated.normal;
        b["dissipated_tangential_J"] = led.dissipated.tangential;
        b["dissipated_rolling_J"] = led.dissipated.rolling;
        b["removed_J"] = led.removed;
        b["stiffness_change_J"] = led.dissipated.stiffness;
        b["residual_J"] = res;
        b["residual_of_dissipated"] = diss > 0 ? res / diss : 0.0;
    }
    j["neighbor_rebuilds"] = sim_.profile().rebuilds;
    j["neighbor_local_updates"] = sim_.profile().local_updates;
    char h[32];
    std::snprintf(h, sizeof h, "%016llx", (unsigned long long)sim_.state_hash());
    j["state_hash"] = h;  // FNV-1a of x, v, w: a resumed run and an uninterrupted one agree (same threads)
    if (const hopper::HopperRun* hop = run_.hopper()) {
        // A hopper emptied to its last particle has no state left to hash (state_hash is then
        // FNV-1a's offset basis, 14650fb0739d0383): the discharge series (time, mass, count,
        // remaining, kinetic energy of every sample) carries the bits of the whole discharge.
        std::uint64_t d = hopper::kFnvOffset;
        auto mix = [&](const void* p, std::size_t n) { d = hopper::fnv1a(p, n, d); };
        for (const auto& s : hop->series()) {
            const std::uint64_t cnt = s.count, rem = s.remaining;
            mix(&s.t, sizeof s.t); mix(&s.mass, sizeof s.mass); mix(&cnt, sizeof cnt); mix(&rem, sizeof rem);
            mix(&s.kinetic, sizeof s.kinetic);
        }
        std::snprintf(h, sizeof h, "%016llx", (unsigned long long)d);
        j["discharge_hash"] = h;
    }
    // The time of each stage of the step, by its name (simulation.h: StepProfile).
    for (const auto& [name, t] : sim_.profile().stages()) j["time_share"][std::string(name) + "_s"] = t;
    j["skin_m"] = sim_.skin();
    j["dt_rayleigh_s"] = dtinfo.rayleigh;
    j["dt_safe_s"] = dtinfo.safe;
    j["d_min_present_m"] = dtinfo.d_min;
    j["dt_hertz_contact_s"] = dtinfo.hertz;
    j["impact_speed_m_s"] = dtinfo.impact_speed;
    j["steps_per_contact"] = dtinfo.steps_per_contact;
    if (!dtinfo.note.empty()) j["dt_warning"] = dtinfo.note;
    if (const hopper::HopperRun* hop = run_.hopper()) hopper_summary(j, *hop, scene_);
    j["timeseries"] = "timeseries.csv";
    if (!opt_.trace.empty()) j["trace"] = "trace.csv";
    return j;
}

bool RunCommand::write_files(nlohmann::ordered_json& j, std::string& err) {
    // The time series into run.h5 too, then close it (the writer thread drains first).
    const hopper::HopperRun* hop = run_.hopper();
    std::optional<ColumnTable> discharge;
    if (hop) discharge = discharge_table(*hop);
    std::vector<std::pair<std::string, std::vector<std::pair<std::string, std::vector<double>>>>> tables;
    std::map<std::string, std::map<std::string, double>> attrs;
    tables.push_back({"/timeseries", rec_.series.numeric()});
    if (hop) {
        tables.push_back({"/discharge", discharge->numeric()});
        hopper_attributes(attrs, *hop);
    }
    // A writer that failed loses nothing else: the tables, the CSV files and summary.json are
    // still written, and the writer's cause is returned at the end.
    std::string writer_err;
    const bool writer_ok = output_.finish(tables, attrs, writer_err);
    if (!write_atomic(out_ / "timeseries.csv", rec_.series.csv(), err)) return false;
    if (!opt_.trace.empty() && !write_atomic(out_ / "trace.csv", rec_.trace.csv(), err)) return false;
    if (discharge && !write_atomic(out_ / "discharge.csv", discharge->csv(), err)) return false;
    // The output of the run: sizes, and what writing it cost the engine thread.
    const auto bytes_of = [&](const fs::path& p) { std::error_code ec2; return fs::exists(p) ? fs::file_size(p, ec2) : 0; };
    const std::uintmax_t vtk_bytes = fs::exists(out_ / "vtk") ? directory_bytes(out_ / "vtk") + bytes_of(out_ / "particles.pvd") : 0;
    j["output"] = {{"run_h5", "run.h5"}, {"run_h5_bytes", bytes_of(out_ / "run.h5")}, {"xdmf", want_snapshots_ ? "run.xdmf" : ""},
                   {"snapshots", output_.snapshots_written()}, {"vtk_bytes", vtk_bytes},
                   {"checkpoint_bytes", bytes_of(out_ / "checkpoint.h5")},
                   {"engine_copy_s", output_.copy_seconds}, {"writer_busy_s", output_.writer_seconds},
                   {"checkpoint_write_s", output_.checkpoint_seconds}, {"max_queue", output_.max_queue}};
    // All files of the directory but summary.json itself (written next).
    j["output"]["total_bytes"] = directory_bytes(out_) - bytes_of(out_ / "summary.json");
    if (!write_atomic(out_ / "summary.json", j.dump(2) + "\n", err)) return false;
    if (!writer_ok) { err = writer_err; return false; }
    if (!opt_.quiet)
        std::fprintf(stdout, "output: %s in %s (run.h5 %s, %zu snapshots, VTK %s, checkpoint %s); the engine spent %.3f s copying, "
                     "the writer %.2f s writing\n", human_bytes(j["output"]["total_bytes"].get<std::uintmax_t>()).c_str(), out_.c_str(),
                     human_bytes(bytes_of(out_ / "run.h5")).c_str(), output_.snapshots_written(), human_bytes(vtk_bytes).c_str(),
                     human_bytes(bytes_of(out_ / "checkpoint.h5")).c_str(), output_.copy_seconds, output_.writer_seconds);
    return true;
}

void RunCommand::print_results(const Outcome& o, const nlohmann::ordered_json& j) const {
    if (opt_.quiet) return;
    if (const hopper::HopperRun* hop = run_.hopper()) {
        const auto r = hop->results();
        std::fprintf(stderr, "discharge rate %.4f kg/s (R^2 %.4f), %.3f kg out, %zu remaining, %zu lost; bulk density %.1f kg/m^3\n",
                     r.discharge_rate, r.r2, r.mass_discharged, r.particles_remaining, r.particles_lost, r.bulk_density);
        for (const auto& b : r.correlations)
            if (b.name == "beverloo" || b.diameter_kind == "sauter_d32")
                std::fprintf(stderr, "  %s with d = %s (%.3g m): %.4f kg/s, %+.1f %%\n", b.name.c_str(), b.diameter_kind.c_str(), b.d,
                             b.rate, b.error_percent);
    }
    if (j.contains("energy_balance")) {
        const auto& b = j["energy_balance"];
        std::fprintf(stderr, "energy balance from t = %.4f s: %.4g J then; dissipated %.4g J (normal %.3g, tangential %.3g, rolling "
                     "%.3g), removed %.4g J, the springs' stiffness change %+.3g J; residual %+.3g J (%+.3g %% of the dissipated)\n",
                     b["from_s"].get<double>(), b["total_at_mark_J"].get<double>(), b["dissipated_J"].get<double>(),
                     b["dissipated_normal_J"].get<double>(), b["dissipated_tangential_J"].get<double>(),
                     b["dissipated_rolling_J"].get<double>(), b["removed_J"].get<double>(), b["stiffness_change_J"].get<double>(),
                     b["residual_J"].get<double>(), 100 * b["residual_of_dissipated"].get<double>());
    }
    std::fprintf(stderr, "done: %.4f s simulated in %.2f s wall (%.1f ns per particle-step); wrote %s\n",
                 sim_.time(), o.wall, j["ns_per_particle_step"].get<double>(), (out_ / "summary.json").c_str());
}

int RunCommand::analyze_after_run() const {
    // The run has finished and written its result: an analysis with nothing to analyse (no
    // snapshot in the discharge, nothing discharged) is a note, not bad input; a failed write
    // of the analysis's files is a failure (exit 1).
    AnalyzeOptions ao;
    ao.dir = out_.string();
    ao.quiet = opt_.quiet;
    ao.within_run = true;
    const int rc = analyze_run_dir(ao, scene_.analysis);
    return rc == 2 ? 0 : rc;
}

int RunCommand::execute() {
    const double dt = sim_.model().dt;
    every_ = std::max<std::uint64_t>(1, std::uint64_t(std::llround(scene_.output_every / dt)));
    print_header();
    log_shown_ = run_.log().size();
    std::string err;
    if (!start_output(err)) {
        std::cerr << "error: " << err << "\n";
        return 1;
    }
    t0_ = std::chrono::steady_clock::now();
    if (want_snapshots_ && sim_.time() >= rec_.next_snapshot - 0.5 * dt) {
        snapshot();
        rec_.next_snapshot += scene_.output.snapshot_every;
    }
    const Outcome o = loop();
    if (o.interrupted || o.writer_failed) {
        checkpoint(false);  // (after a writer failure the writer still tries it)
        if (!opt_.quiet)
            std::fprintf(stderr, "%s at step %llu (t = %.4f s): checkpoint written to %s; continue with hopperdem run --resume %s\n",
                         o.writer_failed ? "stopped (the output writer failed)" : o.interrupted == SIGINT ? "interrupted (SIGINT)" : "terminated (SIGTERM)",
                         (unsigned long long)sim_.steps(),
                         sim_.time(), (out_ / "checkpoint.h5").c_str(), out_.c_str());
    } else if (o.finished || o.status != hopper::StepStatus::ok) {
        checkpoint(true);  // marks the run as finished (or stopped by a guard): --resume refuses it, a new run may reuse --out
    }
    if (!opt_.quiet && run_.log().size() > log_shown_) std::fprintf(stderr, "%s", run_.log().substr(log_shown_).c_str());
    nlohmann::ordered_json j = summary(o);
    if (!write_files(j, err)) {
        std::cerr << "error: " << err << "\n";
        return 1;
    }
    print_results(o, j);
    if (o.status == hopper::StepStatus::ok && !o.interrupted && scene_.output.analyze && want_snapshots_ && run_.hopper())
        if (const int rc = analyze_after_run(); rc != 0) return rc;
    if (o.status != hopper::StepStatus::ok) {
        hopper::StepReport rep = run_.report();
        if (rep.cause.empty()) rep.cause = status_text(o.status);
        write_failure_state(out_ / "failure_state.csv", sim_.particles());
        std::cerr << "error: the run stopped at " << hopper::describe_stop(rep) << ". The state at the stop is in "
                  << (out_ / "failure_state.csv").string() << "; checkpoint.h5 and summary.json (\"status\": \""
                  << j["status"].get<std::string>() << "\") are written\n";
        return 1;
    }
    return 0;
}

}  // namespace

int run_scene(const RunOptions& opt_in) {
    RunOptions opt = opt_in;
    // --resume DIR: the scene, its overrides and the state come from DIR/checkpoint.h5.
    hopper::Archive ckpt;
    std::string scene_text;
    if (!opt.resume.empty() && (!opt.bed.empty() || !opt.save_bed.empty() || opt.bed_cache)) {
        std::cerr << "error: --bed, --save-bed and --bed-cache start a run; --resume continues one (its bed is in its checkpoint). "
                     "Fix: leave them out with --resume\n";
        return 2;
    }
    if (!opt.resume.empty()) {
        if (int rc = resolve_resume(opt, ckpt, scene_text)) return rc;
    } else if (opt.scene.empty()) {
        std::cerr << "error: hopperdem run needs a SCENE file (e.g. assets/scenes/lab.toml) or --resume RUN_DIR\n";
        return 2;
    }
    auto loaded = opt.resume.empty() ? hopper::load_scene(opt.scene, opt.sets)
                                     : hopper::load_scene_text(scene_text, opt.scene, opt.sets);
    if (opt.resume.empty()) scene_text = hopper::io::read_text_file(opt.scene);
    if (auto* err = std::get_if<hopper::SceneError>(&loaded)) {
        std::cerr << "error: " << err->message << "\n";
        return 2;
    }
    const auto& scene = std::get<hopper::Scene>(loaded);
    for (unsigned id : opt.trace)
        if (!scene.has_hopper && id >= scene.particles.size()) {
            std::cerr << "error: --trace " << id << ": the scene has " << scene.particles.size()
                      << " particles, ids 0 to " << (scene.particles.size() ? scene.particles.size() - 1 : 0) << "\n";
            return 2;
        }
    auto made = hopper::make_run(scene, opt.threads);
    if (auto* err = std::get_if<hopper::SceneError>(&made)) {
        std::cerr << "error: " << err->message << "\n";
        return 2;
    }
    auto& setup = std::get<hopper::RunSetup>(made);
    const fs::path out = opt.out.empty() ? fs::path("runs") / scene.name : fs::path(opt.out);
    // Settled beds: --bed FILE, --save-bed FILE, --bed-cache (checked before the output directory is touched).
    const bool beds = !opt.bed.empty() || !opt.save_bed.empty() || opt.bed_cache;
    if (beds && !setup.run->hopper()) {
        std::cerr << "error: --bed, --save-bed and --bed-cache need a hopper scene (a [hopper] table); " << opt.scene << " has none\n";
        return 2;
    }
    if (!opt.bed.empty() && (opt.bed_cache || !opt.save_bed.empty())) {
        std::cerr << "error: --bed " << opt.bed << " starts from a bed that is already settled: --save-bed and --bed-cache have "
                     "nothing to store. Fix: leave them out\n";
        return 2;
    }
    const hopper::io::BedCache cache(opt.bed_cache_dir.empty() ? hopper::io::BedCache::default_dir() : fs::path(opt.bed_cache_dir));
    const std::string key = hopper::io::bed_key(scene_text, hopper::canonical_sets(scene_text, opt.sets), setup.run->sim().threads());
    const std::string stem = fs::path(opt.scene).stem().string();
    hopper::Archive bed;
    std::string bed_from;
    if (!opt.bed.empty()) {
        std::string err;
        if (!fs::exists(opt.bed) || !hopper::io::read_checkpoint(opt.bed, bed, err)) {
            std::cerr << "error: --bed " << opt.bed << ": " << (fs::exists(opt.bed) ? err : "no such file")
                      << ". Fix: write one with hopperdem run SCENE --save-bed FILE\n";
            return 2;
        }
        bed_from = opt.bed;
    } else if (opt.bed_cache) {
        std::string why;
        if (cache.find(stem, key, bed, why)) bed_from = cache.file_for(stem, key).string();
        else if (!why.empty() && !opt.quiet) std::fprintf(stderr, "note: the bed cache cannot be used: %s; filling anew\n", why.c_str());
    }
    if (int rc = prepare_out_dir(out, !opt.resume.empty(), opt.overwrite)) return rc;
    RunCommand cmd(opt, scene, scene_text, setup, out);
    if (!opt.resume.empty()) {
        if (int rc = cmd.resume(ckpt)) return rc;
    } else if (!bed_from.empty()) {
        if (int rc = cmd.start_from_bed(bed, bed_from)) return rc;
    } else {
        if (!opt.save_bed.empty()) cmd.save_bed_at_settle(opt.save_bed, nullptr, key);
        else if (opt.bed_cache) cmd.save_bed_at_settle({}, &cache, key);
        cmd.begin();
    }
    return cmd.execute();
}

}  // namespace hopperapp
