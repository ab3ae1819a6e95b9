#include "analyze_command.h"

#include "figures.h"
#include "run_scene.h"

#include "hopper/io/analysis.h"
#include "hopper/io/h5.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

namespace hopperapp {

namespace fs = std::filesystem;

namespace {

bool plot_velocity_map(const hopper::io::AnalysisResult& r, const fs::path& stem, std::string& err) {
    std::vector<fig::Cell> cells;
    std::vector<fig::Arrow> arrows;
    double vmax = 0;
    for (const auto& b : r.map) if (b.occupied) vmax = std::max(vmax, std::hypot(b.vr, b.vz));
    if (vmax <= 0) vmax = 1;
    // Only the occupied bins (splashed particles above the bed are left out); arrows scaled so
    // that the fastest spans 0.9 of a bin.
    for (const auto& b : r.map) {
        if (!b.occupied) continue;
        cells.push_back({b.r0, b.z0, b.r0 + r.bin, b.z0 + r.bin, std::hypot(b.vr, b.vz)});
        const double s = 0.9 * r.bin / vmax;
        arrows.push_back({b.r0 + 0.5 * r.bin - 0.5 * b.vr * s, b.z0 + 0.5 * r.bin - 0.5 * b.vz * s, b.vr * s, b.vz * s});
    }
    char title[160];
    std::snprintf(title, sizeof title, "Mean velocity (v_r, v_z) in the first half of the discharge: %.1f deg from the downward vertical",
                  r.angle_particles_deg);
    return fig::write_vector_map(stem, cells, arrows, title, "r (m)", "z (m)", "speed (m/s)", err);
}

bool plot_time_series(const hopper::io::AnalysisResult& r, const fs::path& stem, std::string& err) {
    fig::Series vr{"|v_r|", {}, {}, {}, "lines", "#1f77b4"}, wr{"radial |{/Symbol w}_r|", {}, {}, {}, "lines", "#ff7f0e"},
        wz{"vertical |{/Symbol w}_z|", {}, {}, {}, "lines", "#2ca02c"};
    for (const auto& row : r.series) {
        vr.x.push_back(row.t);
        vr.y.push_back(row.abs_vr);
        wr.x.push_back(row.t);
        wr.y.push_back(row.abs_wr);
        wz.x.push_back(row.t);
        wz.y.push_back(row.abs_wz);
    }
    return fig::write_figure(stem,
                             {{"Mass-weighted mean radial velocity magnitude", "time since opening (s)", "|v_r| (m/s)", {vr}},
                              {"Mean angular velocity components", "time since opening (s)", "|{/Symbol w}| (rad/s)", {wr, wz}}},
                             err);
}

bool plot_forces(const hopper::io::AnalysisResult& r, double z_profile, const fs::path& stem, std::string& err) {
    fig::Series hist{"", {}, {}, {}, "boxes", "#1f77b4"};
    for (std::size_t k = 0; k + 1 < r.hist_edges.size() && k < r.hist_fraction.size(); ++k) {
        hist.x.push_back(0.5 * (r.hist_edges[k] + r.hist_edges[k + 1]));
        hist.y.push_back(r.hist_fraction[k]);
        hist.err.push_back(r.hist_edges[k + 1] - r.hist_edges[k]);
    }
    fig::Series mean{"mean", r.profile_r, r.profile_mean, {}, "linespoints", "#d62728"};
    fig::Series spread{"± standard deviation over snapshots", r.profile_r, r.profile_mean, r.profile_std, "errorbars", "#d62728"};
    char title[160];
    std::snprintf(title, sizeof title, "Collision force across the section at the cone height (z = %.3f m)", z_profile);
    return fig::write_figure(stem,
                             {{"Distribution of collision force magnitudes (last bin: all above)", "collision force (N)",
                               "fraction of particles", {hist}},
                              {title, "r (m)", "collision force (N)", {mean, spread}}},
                             err);
}

}  // namespace

int analyze_run_dir(const AnalyzeOptions& opt, const hopper::Scene::Analysis& st) {
    const fs::path dir = opt.dir;
    hopper::io::AnalysisSpec spec;
    spec.bin = st.bin_size;
    spec.z_profile = st.z_profile;
    spec.slab = st.slab;
    spec.mass_fraction = st.mass_fraction;
    hopper::io::AnalysisResult r;
    hopper::io::AnalysisSpec used;
    std::string err;
    if (!hopper::io::analyze_run(dir / "run.h5", spec, r, err, &used)) {
        if (opt.within_run)
            std::cerr << "note: output.analyze: nothing to analyse: " << err << "; the run itself is complete (summary.json)\n";
        else
            std::cerr << "error: hopperdem analyze " << dir.string() << ": " << err << "\n";
        return 2;
    }
    const fs::path out = dir / "analysis";
    bool ok = hopper::io::write_analysis_csv(r, used, out, err);
    // The figures as SVG and PNG (gnuplot; figures.h).
    if (ok) ok = plot_velocity_map(r, out / "velocity_map", err);
    if (ok) ok = plot_time_series(r, out / "time_series", err);
    if (ok) ok = plot_forces(r, used.z_profile, out / "forces", err);
    if (!ok) {
        std::cerr << "error: " << err << "\n";
        return 1;
    }
    if (!opt.quiet)
        std::fprintf(stderr,
                     "analysis of %zu snapshots (t = %.3f .. %.3f s after opening, %.3f of %.3f kg out): velocity angle from "
                     "down %.2f deg (binned %.2f deg), |v_r| %.4f m/s, |w_r| %.3f rad/s, |w_z| %.3f rad/s (by number: %.4f m/s, %.3f, "
                     "%.3f rad/s), collision force mean %.4f N, profile fluctuation %.4f N at z = %.4f m; wrote %s\n",
                     r.snapshots, r.t_start, r.t_end, r.mass_end, r.mass_total, r.angle_particles_deg, r.angle_map_deg, r.abs_vr,
                     r.abs_wr, r.abs_wz, r.n_abs_vr, r.n_abs_wr, r.n_abs_wz, r.force_mean, r.profile_fluctuation, used.z_profile,
                     out.c_str());
    return 0;
}

int analyze_command(const AnalyzeOptions& opt) {
    const fs::path h5 = fs::path(opt.dir) / "run.h5";
    hopper::io::RunReader rd;
    std::string err;
    if (!rd.open(h5, err)) {
        const bool damaged = err.find("damaged") != std::string::npos;
        std::cerr << "error: hopperdem analyze " << opt.dir << ": " << err
                  << (damaged ? ". Fix: run the scene again into a new --out (the file cannot be repaired; a checkpoint.h5 beside it "
                                "resumes the run, not the snapshots before it)\n"
                              : ". Fix: name the --out directory of a hopperdem run with output.snapshots = true\n");
        return 2;
    }
    auto loaded = load_run_scene(rd, "run.h5");
    hopper::Scene::Analysis settings;
    if (auto* sc = std::get_if<hopper::Scene>(&loaded)) settings = sc->analysis;
    return analyze_run_dir(opt, settings);
}

}  // namespace hopperapp
