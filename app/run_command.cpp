#include "run_command.h"

#include "progress.h"

#include "hopper/hopper.h"
#include "hopper/scene.h"
#include "hopper/simulation.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <thread>

namespace hopperapp {

namespace fs = std::filesystem;
using hopper::Vec3;

namespace {

/// Writes a file atomically: a temporary beside it, then rename.
bool write_atomic(const fs::path& path, const std::string& data, std::string& err) {
    const fs::path tmp = path.string() + ".tmp";
    {
        std::ofstream o(tmp, std::ios::binary);
        if (!o) { err = "cannot write " + tmp.string(); return false; }
        o << data;
        if (!o) { err = "write failed: " + tmp.string(); return false; }
    }
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec) { err = "cannot rename " + tmp.string() + ": " + ec.message(); return false; }
    return true;
}

const char* status_text(hopper::StepStatus s) {
    switch (s) {
        case hopper::StepStatus::ok: return "ok";
        case hopper::StepStatus::non_finite: return "non-finite value (NaN or infinity): the time step is too large for the stiffness, or the initial state overlaps badly";
        case hopper::StepStatus::overlap_too_large: return "overlap too large";
        case hopper::StepStatus::escaped: return "a particle escaped";
        case hopper::StepStatus::energy_rising: return "energy rising";
    }
    return "?";
}

}  // namespace

int run_scene(const RunOptions& opt) {
    auto loaded = hopper::load_scene(opt.scene, opt.sets);
    if (auto* err = std::get_if<hopper::SceneError>(&loaded)) {
        std::cerr << "error: " << err->message << "\n";
        return 2;
    }
    auto& scene = std::get<hopper::Scene>(loaded);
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
    hopper::HopperRun* hop = setup.hopper.get();
    const hopper::TimeStepInfo& dtinfo = setup.dt;
    hopper::Simulation* sim = &setup.sim();
    fs::path out = opt.out.empty() ? fs::path("runs") / scene.name : fs::path(opt.out);
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec) {
        std::cerr << "error: --out " << out << ": cannot create the directory: " << ec.message() << "\n";
        return 2;
    }
    const double dt = sim->model().dt;
    const bool until_done = hop && !scene.end_time_set;
    const double end_time = until_done ? 1e300 : scene.end_time;
    const auto total_steps = until_done ? std::uint64_t(-1) : std::uint64_t(std::llround(scene.end_time / dt));
    const auto every = std::max<std::uint64_t>(1, std::uint64_t(std::llround(scene.output_every / dt)));
    if (!opt.quiet) {
        std::fprintf(stderr, "hopperdem run %s: %zu particles, %d threads\n", opt.scene.c_str(), sim->particles().size(), sim->threads());
        std::fprintf(stderr, "time step: dt %.3g s; smallest particle d = %.3g m: Rayleigh time %.3g s (dt at most %.3g s), Hertz contact "
                     "%.3g s at %.2f m/s (%.0f steps per contact)\n", dt, dtinfo.d_min, dtinfo.rayleigh, dtinfo.safe, dtinfo.hertz,
                     dtinfo.impact_speed, dtinfo.steps_per_contact);
        if (!dtinfo.note.empty()) std::fprintf(stderr, "%s\n", dtinfo.note.c_str());
        if (hop) std::fprintf(stderr, "%s", hop->log().c_str());
    }
    std::size_t log_shown = hop ? hop->log().size() : 0;

    std::ostringstream ts, tr;
    ts << "time_s,phase,particles,contacts,kinetic_J,rotational_J,elastic_J,potential_J,total_J,max_overlap_ratio\n";
    tr << "time_s,id,x,y,z,vx,vy,vz,wx,wy,wz,fx,fy,fz\n";
    auto row = [&] {
        const auto e = sim->energies();
        ts << sim->time() << "," << (hop ? hop->phase_name() : "run") << "," << sim->particles().size() << ","
           << sim->contacts() << "," << e.kinetic_translational << "," << e.kinetic_rotational << "," << e.elastic << ","
           << e.potential << "," << e.total() << "," << sim->max_overlap_ratio() << "\n";
    };
    std::map<std::uint32_t, std::size_t> trace_index;
    auto trace_row = [&] {
        if (opt.trace.empty()) return;
        const auto& p = sim->particles();
        trace_index.clear();
        for (std::size_t i = 0; i < p.size(); ++i) trace_index[p.id[i]] = i;
        tr.precision(12);
        for (unsigned id : opt.trace) {
            auto it = trace_index.find(id);
            if (it == trace_index.end()) continue;
            const std::size_t i = it->second;
            const Vec3 fc = p.f[i] - p.mass[i] * sim->model().gravity;
            tr << sim->time() << "," << id << "," << p.x[i].x() << "," << p.x[i].y() << "," << p.x[i].z() << ","
               << p.v[i].x() << "," << p.v[i].y() << "," << p.v[i].z() << "," << p.w[i].x() << "," << p.w[i].y()
               << "," << p.w[i].z() << "," << fc.x() << "," << fc.y() << "," << fc.z() << "\n";
        }
    };
    row();
    trace_row();
    Progress progress(opt.quiet);
    double max_overlap = 0;
    hopper::StepStatus status = hopper::StepStatus::ok;
    const auto t0 = std::chrono::steady_clock::now();
    std::uint64_t particle_steps = 0;
    for (std::uint64_t s = 1; s <= total_steps; ++s) {
        particle_steps += sim->particles().size();
        status = hop ? hop->advance() : sim->step();
        max_overlap = std::max(max_overlap, sim->max_overlap_ratio());
        trace_row();
        if (s % every == 0) row();
        if (status != hopper::StepStatus::ok) break;
        if (hop && hop->phase() == hopper::HopperRun::Phase::done) break;
        if (sim->time() >= end_time) break;
        if ((s & 63) == 0) {
            char what[160];
            double frac;
            if (hop) {
                const auto& ser = hop->series();
                const double left = ser.empty() ? 1.0 : double(ser.back().remaining);
                const double filled = double(hop->results().particles_filled);
                frac = hop->phase() == hopper::HopperRun::Phase::filling ? 0.0 : (filled > 0 ? 1.0 - left / filled : 0.0);
                std::snprintf(what, sizeof what, "%s t = %.3f s, %zu particles, %.3f kg out", hop->phase_name(),
                              sim->time(), sim->particles().size(), ser.empty() ? 0.0 : ser.back().mass);
                if (hop->log().size() > log_shown && !opt.quiet) {
                    progress.done();
                    std::fprintf(stderr, "%s", hop->log().substr(log_shown).c_str());
                    log_shown = hop->log().size();
                }
            } else {
                frac = double(s) / double(total_steps);
                std::snprintf(what, sizeof what, "t = %.4f / %.4f s", sim->time(), scene.end_time);
            }
            progress.update(frac, what);
        }
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    progress.done();
    if (hop && !opt.quiet && hop->log().size() > log_shown) std::fprintf(stderr, "%s", hop->log().substr(log_shown).c_str());

    const auto e = sim->energies();
    nlohmann::ordered_json j;
    j["scene"] = opt.scene;
    j["status"] = status == hopper::StepStatus::ok ? "completed" : "diverged";
    j["particles"] = sim->particles().size();
    j["steps"] = sim->steps();
    j["dt_s"] = dt;
    j["sim_time_s"] = sim->time();
    j["wall_time_s"] = wall;
    j["ns_per_particle_step"] = particle_steps ? wall * 1e9 / double(particle_steps) : 0.0;
    j["threads"] = sim->threads();
    j["max_overlap_ratio"] = max_overlap;
    j["kinetic_energy_J"] = e.kinetic();
    j["elastic_energy_J"] = e.elastic;
    j["potential_energy_J"] = e.potential;
    j["neighbor_rebuilds"] = sim->profile().rebuilds;
    {
        const auto& pr = sim->profile();
        j["time_share"] = {{"neighbor_s", pr.t_neighbor}, {"pair_contacts_s", pr.t_pairs}, {"wall_contacts_s", pr.t_walls},
                           {"integration_s", pr.t_integrate}};
    }
    j["skin_m"] = sim->skin();
    j["dt_rayleigh_s"] = dtinfo.rayleigh;
    j["dt_safe_s"] = dtinfo.safe;
    j["d_min_present_m"] = dtinfo.d_min;
    j["dt_hertz_contact_s"] = dtinfo.hertz;
    j["impact_speed_m_s"] = dtinfo.impact_speed;
    j["steps_per_contact"] = dtinfo.steps_per_contact;
    if (!dtinfo.note.empty()) j["dt_warning"] = dtinfo.note;
    std::ostringstream ds;
    if (hop) {
        const auto r = hop->results();
        const auto& ps = hop->psd_stats_filled();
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
        j["fill_time_s"] = r.fill_time;
        j["bed_height_m"] = r.bed_height;
        j["bulk_density_kg_m3"] = r.bulk_density;
        j["packing_fraction"] = r.packing_fraction;
        nlohmann::ordered_json bev = nlohmann::ordered_json::object();
        bev["C"] = scene.discharge.beverloo_c;
        bev["k"] = scene.discharge.beverloo_k;
        for (const auto& b : r.beverloo)
            bev[b.diameter_kind] = {{"d_m", b.d}, {"rate_kg_s", b.rate}, {"error_percent", b.error_percent}};
        j["beverloo"] = bev;
        j["psd"] = {{"set_mean_m", scene.psd.mean_diameter}, {"set_sigma_over_mu", scene.psd.sigma_over_mu},
                    {"d_min_bound_m", scene.psd.lower()}, {"d_max_bound_m", scene.psd.upper()},
                    {"count", ps.count}, {"mean_m", ps.mean}, {"sigma_over_mu", ps.sigma_over_mu},
                    {"d10_number_m", ps.d10_n}, {"d50_number_m", ps.d50_n}, {"d90_number_m", ps.d90_n},
                    {"d10_mass_m", ps.d10_m}, {"d50_mass_m", ps.d50_m}, {"d90_mass_m", ps.d90_m},
                    {"d32_m", ps.d32}, {"d_min_m", ps.d_min}, {"d_max_m", ps.d_max}};
        ds << "t_since_open_s,mass_kg,count,remaining,kinetic_J\n";
        ds.precision(10);
        for (const auto& smp : hop->series())
            ds << smp.t << "," << smp.mass << "," << smp.count << "," << smp.remaining << "," << smp.kinetic << "\n";
        j["discharge_series"] = "discharge.csv";
    }
    j["timeseries"] = "timeseries.csv";
    if (!opt.trace.empty()) j["trace"] = "trace.csv";
    std::string err;
    bool ok = write_atomic(out / "timeseries.csv", ts.str(), err);
    if (ok && !opt.trace.empty()) ok = write_atomic(out / "trace.csv", tr.str(), err);
    if (ok && hop) ok = write_atomic(out / "discharge.csv", ds.str(), err);
    if (ok) ok = write_atomic(out / "summary.json", j.dump(2) + "\n", err);
    if (!ok) {
        std::cerr << "error: " << err << "\n";
        return 1;
    }
    if (hop && !opt.quiet) {
        const auto r = hop->results();
        std::fprintf(stderr, "discharge rate %.4f kg/s (R^2 %.4f), %.3f kg out, %zu remaining, %zu lost; bulk density %.1f kg/m^3\n",
                     r.discharge_rate, r.r2, r.mass_discharged, r.particles_remaining, r.particles_lost, r.bulk_density);
        for (const auto& b : r.beverloo)
            std::fprintf(stderr, "  Beverloo with d = %s (%.3g m): %.4f kg/s, %+.1f %%\n", b.diameter_kind.c_str(), b.d, b.rate,
                         b.error_percent);
    }
    if (!opt.quiet)
        std::fprintf(stderr, "done: %.4f s simulated in %.2f s wall (%.1f ns per particle-step); wrote %s\n",
                     sim->time(), wall, j["ns_per_particle_step"].get<double>(), (out / "summary.json").c_str());
    if (status != hopper::StepStatus::ok) {
        const auto& rep = hop ? hop->report() : sim->report();
        std::ostringstream st;
        st << "id,x,y,z,vx,vy,vz,wx,wy,wz,diameter,fx,fy,fz\n";
        st.precision(12);
        const auto& p = sim->particles();
        for (std::size_t i = 0; i < p.size(); ++i)
            st << p.id[i] << "," << p.x[i].x() << "," << p.x[i].y() << "," << p.x[i].z() << "," << p.v[i].x() << "," << p.v[i].y()
               << "," << p.v[i].z() << "," << p.w[i].x() << "," << p.w[i].y() << "," << p.w[i].z() << "," << 2 * p.radius[i] << ","
               << p.f[i].x() << "," << p.f[i].y() << "," << p.f[i].z() << "\n";
        std::string e2;
        write_atomic(out / "failure_state.csv", st.str(), e2);
        std::cerr << "error: the run stopped at step " << rep.step << " (t = " << rep.time << " s), particle " << rep.particle << ": "
                  << (rep.cause.empty() ? status_text(status) : rep.cause) << ". What to do: " << rep.remedy
                  << ". The state at the stop is in " << (out / "failure_state.csv").string() << "\n";
        return 1;
    }
    return 0;
}

}  // namespace hopperapp
