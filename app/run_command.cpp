#include "run_command.h"

#include "progress.h"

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
    hopper::Model model;
    hopper::Particles particles;
    if (auto err = hopper::build_model(scene, model, particles)) {
        std::cerr << "error: " << err->message << "\n";
        return 2;
    }
    if (opt.threads >= 0) model.threads = opt.threads;
    if (model.threads <= 0) model.threads = int(std::max(1u, std::thread::hardware_concurrency()));
    for (unsigned id : opt.trace)
        if (id >= particles.size()) {
            std::cerr << "error: --trace " << id << ": the scene has " << particles.size()
                      << " particles, ids 0 to " << (particles.size() ? particles.size() - 1 : 0) << "\n";
            return 2;
        }

    std::unique_ptr<hopper::Simulation> sim;
    try {
        sim = std::make_unique<hopper::Simulation>(std::move(model), std::move(particles));
    } catch (const std::exception& e) {
        std::cerr << "error: " << e.what() << "\n";
        return 2;
    }
    fs::path out = opt.out.empty() ? fs::path("runs") / scene.name : fs::path(opt.out);
    std::error_code ec;
    fs::create_directories(out, ec);
    if (ec) {
        std::cerr << "error: --out " << out << ": cannot create the directory: " << ec.message() << "\n";
        return 2;
    }
    const double dt = sim->model().dt;
    const auto total_steps = std::uint64_t(std::llround(scene.end_time / dt));
    const auto every = std::max<std::uint64_t>(1, std::uint64_t(std::llround(scene.output_every / dt)));
    if (!opt.quiet)
        std::fprintf(stderr, "hopperdem run %s: %zu particles, dt %.3g s, %llu steps, %d threads\n",
                     opt.scene.c_str(), sim->particles().size(), dt, (unsigned long long)total_steps, sim->threads());

    std::ostringstream ts, tr;
    ts << "time_s,particles,contacts,kinetic_J,rotational_J,elastic_J,potential_J,total_J,max_overlap_ratio\n";
    tr << "time_s,id,x,y,z,vx,vy,vz,wx,wy,wz,fx,fy,fz\n";
    auto row = [&] {
        const auto e = sim->energies();
        ts << sim->time() << "," << sim->particles().size() << "," << sim->contacts() << ","
           << e.kinetic_translational << "," << e.kinetic_rotational << "," << e.elastic << ","
           << e.potential << "," << e.total() << "," << sim->max_overlap_ratio() << "\n";
    };
    std::map<std::uint32_t, std::size_t> trace_index;
    auto trace_row = [&] {
        if (opt.trace.empty()) return;
        const auto& p = sim->particles();
        if (trace_index.empty() || trace_index.size() != opt.trace.size()) {
            trace_index.clear();
            for (std::size_t i = 0; i < p.size(); ++i) trace_index[p.id[i]] = i;
        }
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
        status = sim->step();
        max_overlap = std::max(max_overlap, sim->max_overlap_ratio());
        trace_row();
        if (s % every == 0) row();
        if (status != hopper::StepStatus::ok) break;
        if ((s & 63) == 0) {
            char what[96];
            std::snprintf(what, sizeof what, "t = %.4f / %.4f s", sim->time(), scene.end_time);
            progress.update(double(s) / double(total_steps), what);
        }
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    progress.done();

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
    j["skin_m"] = sim->skin();
    j["timeseries"] = "timeseries.csv";
    if (!opt.trace.empty()) j["trace"] = "trace.csv";
    std::string err;
    bool ok = write_atomic(out / "timeseries.csv", ts.str(), err);
    if (ok && !opt.trace.empty()) ok = write_atomic(out / "trace.csv", tr.str(), err);
    if (ok) ok = write_atomic(out / "summary.json", j.dump(2) + "\n", err);
    if (!ok) {
        std::cerr << "error: " << err << "\n";
        return 1;
    }
    if (!opt.quiet)
        std::fprintf(stderr, "done: %.4f s simulated in %.2f s wall (%.1f ns per particle-step); wrote %s\n",
                     sim->time(), wall, j["ns_per_particle_step"].get<double>(), (out / "summary.json").c_str());
    if (status != hopper::StepStatus::ok) {
        std::cerr << "error: the run stopped at step " << sim->steps() << " (t = " << sim->time()
                  << " s): " << status_text(status) << "\n";
        return 1;
    }
    return 0;
}

}  // namespace hopperapp
