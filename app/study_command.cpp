#include "study_command.h"

#include <nlohmann/json.hpp>

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <vector>

namespace hopperapp {

namespace fs = std::filesystem;

namespace {

struct Rung {
    std::string name;                 ///< what is cheaper
    std::string group;                ///< dt, youngs_modulus, skin, bed
    std::vector<std::string> sets;
};

struct Outcome {
    bool ok = false;
    bool jammed = false;  ///< the flow stopped with most of the bed left: reported as a jam, no error figure
    int exit_code = 0;  ///< the rung's `hopperdem run`
    double rate = 0, bulk = 0, tdis = 0, wall = 0;
    double overlap = 0;         ///< largest overlap ratio of the run
    long filled = 0;            ///< particles in the settled bed
    /// The energy balance's residual over the discharge, as a fraction of what the contacts
    /// dissipated (summary.json energy_balance; runs with simulation.energy_ledger = true).
    bool has_energy = false;
    double energy = 0;
    std::string note;
};

std::string fmt(double x, int prec = 3) {
    std::ostringstream o;
    o.precision(prec);
    o << x;
    return o.str();
}

std::string self_exe() {
    char buf[4096];
    const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
    return n > 0 ? std::string(buf, std::size_t(n)) : "hopperdem";
}

Outcome run_rung(const std::string& scene, const Rung& r, const fs::path& dir, int threads, const std::string& bed_args) {
    // The study times the engine: no snapshots, VTK or analysis (checkpoints only at the end).
    // Each rung owns its directory: a study run again replaces its earlier rungs (--overwrite).
    std::string cmd = "'" + self_exe() + "' run '" + scene + "' --quiet --overwrite --out '" + dir.string() +
                      "' --set output.snapshots=false --set output.analyze=false --set output.checkpoint_every=0";
    if (threads > 0) cmd += " --threads " + std::to_string(threads);
    for (const auto& s : r.sets) cmd += " --set '" + s + "'";
    cmd += bed_args;
    cmd += " > '" + (dir.string() + ".log") + "' 2>&1";
    fs::create_directories(dir.parent_path());
    const int rc = std::system(cmd.c_str());
    Outcome o;
    o.exit_code = WIFEXITED(rc) ? WEXITSTATUS(rc) : 1;
    std::ifstream in(dir / "summary.json");
    if (!in) { o.note = "no summary (exit " + std::to_string(WEXITSTATUS(rc)) + ")"; return o; }
    nlohmann::json j;
    in >> j;
    o.wall = j.value("wall_time_s", 0.0);
    o.overlap = j.value("max_overlap_ratio", 0.0);
    o.filled = j.value("particles_filled", 0L);
    if (j.contains("energy_balance")) {
        o.has_energy = true;
        o.energy = j["energy_balance"].value("residual_of_dissipated", 0.0);
    }
    if (WEXITSTATUS(rc) != 0 || j.value("status", "") != "completed") {
        o.note = "stopped by a guard (see " + dir.string() + ".log)";
        return o;
    }
    if (j.value("discharge_end", "") == "jammed") {
        // A jam is not a rate: the flow stopped with most of the bed left (an arch over the outlet).
        o.note = "jammed: the flow stopped " + fmt(j.value("discharge_time_s", 0.0)) + " s after the opening with " +
                 std::to_string(j.value("particles_remaining", 0)) + " of " + std::to_string(j.value("particles_filled", 0)) +
                 " particles left";
        o.jammed = true;
        return o;
    }
    o.ok = true;
    o.rate = j.value("discharge_rate_kg_s", 0.0);
    o.bulk = j.value("bulk_density_kg_m3", 0.0);
    o.tdis = j.value("discharge_time_s", 0.0);
    return o;
}

// A log-log scatter of error against wall time, as SVG (no display or plotting library needed).
std::string svg_plot(const std::vector<Rung>& rungs, const std::vector<Outcome>& out, const Outcome& ref) {
    const double W = 640, H = 420, L = 70, R = 20, T = 30, B = 50;
    double tmin = 1e300, tmax = 0, emin = 1e300, emax = 0;
    for (std::size_t k = 0; k < out.size(); ++k) {
        if (!out[k].ok) continue;
        const double e = std::max(1e-4, std::abs(out[k].rate / ref.rate - 1));
        tmin = std::min(tmin, out[k].wall); tmax = std::max(tmax, out[k].wall);
        emin = std::min(emin, e); emax = std::max(emax, e);
    }
    tmin = std::pow(10, std::floor(std::log10(tmin))); tmax = std::pow(10, std::ceil(std::log10(tmax)));
    emin = std::pow(10, std::floor(std::log10(emin))); emax = std::pow(10, std::ceil(std::log10(emax)));
    if (tmax <= tmin) tmax = tmin * 10;
    if (emax <= emin) emax = emin * 10;
    auto X = [&](double t) { return L + (W - L - R) * (std::log10(t) - std::log10(tmin)) / (std::log10(tmax) - std::log10(tmin)); };
    auto Y = [&](double e) { return H - B - (H - T - B) * (std::log10(e) - std::log10(emin)) / (std::log10(emax) - std::log10(emin)); };
    std::ostringstream s;
    s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='12'>\n";
    s << "<rect width='100%' height='100%' fill='white'/>\n";
    s << "<rect x='" << L << "' y='" << T << "' width='" << W - L - R << "' height='" << H - T - B << "' fill='none' stroke='black'/>\n";
    for (double t = tmin; t <= tmax * 1.001; t *= 10)
        s << "<text x='" << X(t) << "' y='" << H - B + 16 << "' text-anchor='middle'>" << fmt(t) << "</text>\n";
    for (double e = emin; e <= emax * 1.001; e *= 10)
        s << "<text x='" << L - 6 << "' y='" << Y(e) + 4 << "' text-anchor='end'>" << fmt(100 * e) << " %</text>\n";
    s << "<text x='" << (W + L) / 2 << "' y='" << H - 12 << "' text-anchor='middle'>wall time (s)</text>\n";
    s << "<text x='16' y='" << H / 2 << "' transform='rotate(-90 16 " << H / 2 << ")' text-anchor='middle'>|error in discharge rate|</text>\n";
    const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#7f7f7f"};
    const char* groups[] = {"dt", "youngs_modulus", "skin", "bed", "reference", "scatter"};
    for (std::size_t k = 0; k < out.size(); ++k) {
        if (!out[k].ok) continue;
        int g = 0;
        for (int q = 0; q < 6; ++q) if (rungs[k].group == groups[q]) g = q;
        const double e = std::max(1e-4, std::abs(out[k].rate / ref.rate - 1));
        s << "<circle cx='" << X(out[k].wall) << "' cy='" << Y(e) << "' r='5' fill='" << colours[g] << "'/>\n";
        s << "<text x='" << X(out[k].wall) + 7 << "' y='" << Y(e) - 6 << "' font-size='10'>" << rungs[k].name << "</text>\n";
    }
    for (int q = 0; q < 6; ++q)
        s << "<circle cx='" << L + 12 << "' cy='" << T + 14 + 16 * q << "' r='5' fill='" << colours[q] << "'/><text x='" << L + 22
          << "' y='" << T + 18 + 16 * q << "'>" << groups[q] << "</text>\n";
    s << "</svg>\n";
    return s.str();
}

}  // namespace

int study_error_vs_time(const StudyOptions& opt) {
    if (opt.kind != "error-vs-time") {
        std::cerr << "error: study '" << opt.kind << "' is not known; the studies are: error-vs-time\n";
        return 2;
    }
    if (!fs::exists(opt.scene)) {
        std::cerr << "error: cannot open scene file '" << opt.scene << "'\n";
        return 2;
    }
    if (opt.first_seed < 1 || opt.first_seed > 1000000) {
        std::cerr << "error: --first-seed " << opt.first_seed << " is out of range [1, 1000000]: the seed of the reference's first "
                  << "fill (the others follow it). Fix: e.g. --first-seed 1\n";
        return 2;
    }
    if (opt.seeds < 1 || opt.seeds > 20) {
        std::cerr << "error: --seeds " << opt.seeds << " is out of range [1, 20]: the number of random fills of the reference "
                  << "(the scatter band). Fix: e.g. --seeds 3\n";
        return 2;
    }
    // The ladder: the reference is half the seed's dt; each rung makes one setting cheaper. The
    // rungs of dt, Young's modulus and skin discharge the reference's own settled bed (loaded,
    // then the rung's setting applied), so that the fill's randomness is out of their error;
    // the shorter beds fill their own. The Young's-modulus rungs let the bed settle for 0.05 s
    // under their stiffness before the outlet opens (its overlaps were the reference's).
    const std::string big = "simulation.allow_large_dt=true";
    const std::string resettle = "discharge.open_delay=0.05";
    const std::vector<Rung> ladder = {
        {"dt 1x", "dt", {"simulation.dt=2e-5", big}},
        {"dt 2x", "dt", {"simulation.dt=4e-5", big}},
        {"dt 4x", "dt", {"simulation.dt=8e-5", big}},
        {"dt auto", "dt", {"simulation.dt=\"auto\""}},
        {"Y 1 GPa", "youngs_modulus", {"materials.glass.youngs_modulus=1e9", "wall_material.youngs_modulus=1e9", "simulation.dt=\"auto\"", resettle}},
        {"Y 0.1 GPa (auto dt)", "youngs_modulus", {"simulation.dt=\"auto\"", resettle}},
        {"Y 30 MPa", "youngs_modulus", {"materials.glass.youngs_modulus=3e7", "wall_material.youngs_modulus=3e7", "simulation.dt=\"auto\"", resettle}},
        {"Y 10 MPa", "youngs_modulus", {"materials.glass.youngs_modulus=1e7", "wall_material.youngs_modulus=1e7", "simulation.dt=\"auto\"", resettle}},
        {"skin 0.05 d", "skin", {"simulation.dt=1e-5", big, "simulation.skin=0.00025"}},
        {"skin 0.3 d", "skin", {"simulation.dt=1e-5", big, "simulation.skin=0.0015"}},
        {"bed 3/4", "bed", {"simulation.dt=1e-5", big, "fill.bed_height=" + fmt(0.75 * opt.bed_height, 6)}},
        {"bed 1/2", "bed", {"simulation.dt=1e-5", big, "fill.bed_height=" + fmt(0.5 * opt.bed_height, 6)}},
    };
    auto wanted = [&](const std::string& group) {
        if (opt.groups.empty()) return true;
        for (const auto& g : opt.groups) if (g == group) return true;
        return false;
    };
    for (const auto& g : opt.groups)
        if (g != "dt" && g != "youngs_modulus" && g != "skin" && g != "bed") {
            std::cerr << "error: --groups: '" << g << "' is no group of the ladder; the groups are dt, youngs_modulus, skin, bed\n";
            return 2;
        }
    const fs::path out = opt.out.empty() ? fs::path("runs/study-error-vs-time") : fs::path(opt.out);
    const Rung ref_rung{"dt 0.5x (reference)", "reference", {"simulation.dt=1e-5", big}};
    // Fills are numbered from 1 here; their seeds from --first-seed.
    auto seed_of = [&](int s) { return s + opt.first_seed - 1; };
    auto with = [&](Rung r, int seed) {
        r.sets.push_back("simulation.seed=" + std::to_string(seed));
        r.sets.insert(r.sets.end(), opt.sets.begin(), opt.sets.end());
        return r;
    };
    // The reference on each seed's fill, each writing its settled bed.
    std::vector<Outcome> refs;
    for (int s = 1; s <= opt.seeds; ++s) {
        std::fprintf(stderr, "study: reference, seed %d (%d of %d) ...\n", seed_of(s), s, opt.seeds);
        const fs::path bed = out / ("bed-seed" + std::to_string(seed_of(s)) + ".h5");
        refs.push_back(run_rung(opt.scene, with(ref_rung, seed_of(s)), out / ("reference-seed" + std::to_string(seed_of(s))), opt.threads,
                                " --save-bed '" + bed.string() + "'"));
        if (refs.back().jammed) {
            // A jam of the reference is a result of that fill (an arch over the outlet): its bed
            // is left out of the rungs and of the scatter band.
            std::fprintf(stderr, "study: the reference on seed %d %s: its bed is left out\n", seed_of(s), refs.back().note.c_str());
        } else if (!refs.back().ok) {
            std::cerr << "error: the reference run (seed " << seed_of(s) << ") failed: " << refs.back().note << "\n";
            return refs.back().exit_code == 2 ? 2 : 1;  // the scene or a --set is bad input for every rung
        }
    }
    std::size_t ref0 = 0;
    while (ref0 < refs.size() && !refs[ref0].ok) ++ref0;
    if (ref0 == refs.size()) {
        std::cerr << "error: the reference jammed on every seed's fill (" << refs.size() << "): the outlet is too small for "
                  << "this PSD; the study needs a flowing reference. Fix: a wider outlet, or more seeds (--seeds)\n";
        return 1;
    }
    // Each rung: on every seed's bed (bed-sharing groups), or its own fill of seed 1 (bed).
    struct Row {
        const Rung* rung;
        std::vector<Outcome> runs;  ///< one per seed (bed: one)
        std::vector<double> err;    ///< rate error against the same seed's reference
        std::vector<std::size_t> seed;  ///< the seed (from 0) of each run
    };
    std::vector<Row> rows;
    for (const auto& r : ladder) {
        if (!wanted(r.group)) continue;
        Row row{&r, {}, {}, {}};
        const bool own_fill = r.group == "bed";
        for (int s = own_fill ? int(ref0) + 1 : 1; s <= (own_fill ? int(ref0) + 1 : opt.seeds); ++s) {
            if (!refs[std::size_t(s - 1)].ok) continue;  // that seed's reference jammed
            std::fprintf(stderr, "study: %s%s ...\n", r.name.c_str(), own_fill ? " (its own fill)" : (", bed of seed " + std::to_string(seed_of(s))).c_str());
            const fs::path bed = out / ("bed-seed" + std::to_string(seed_of(s)) + ".h5");
            std::string dir = r.name;
            for (char& c : dir) if (!std::isalnum(static_cast<unsigned char>(c))) c = '-';
            row.runs.push_back(run_rung(opt.scene, with(r, seed_of(s)), out / (dir + "-seed" + std::to_string(seed_of(s))), opt.threads,
                                        own_fill ? std::string() : " --bed '" + bed.string() + "'"));
            row.seed.push_back(std::size_t(s - 1));
            const Outcome& o = row.runs.back();
            if (!o.ok) std::fprintf(stderr, "study: %s: %s\n", r.name.c_str(), o.note.c_str());
            else row.err.push_back(o.rate / refs[std::size_t(s - 1)].rate - 1);
        }
        rows.push_back(std::move(row));
    }
    // The scatter band: the reference's rate over the seeds' fills.
    double mean = 0, sd = 0;
    std::size_t nok = 0;
    for (const auto& r : refs) if (r.ok) { mean += r.rate; ++nok; }
    mean /= double(nok);
    for (const auto& r : refs) if (r.ok) sd += (r.rate - mean) * (r.rate - mean);
    sd = nok > 1 ? std::sqrt(sd / double(nok - 1)) : 0.0;
    const Outcome& ref = refs[ref0];
    auto pct = [](double e) { return fmt(100 * e, 3) + " %"; };
    std::ostringstream md, csv;
    md << "Reference (dt 1e-5 s) over " << nok << " random fill" << (nok > 1 ? "s" : "") << ": rate " << fmt(mean, 5) << " kg/s";
    if (nok < refs.size()) md << " (" << refs.size() - nok << " more jammed: left out)";
    if (nok > 1) md << ", standard deviation " << pct(sd / mean) << " of it (the scatter band: a rung's error below it is not resolved by one fill)";
    md << ". Each rung of dt, Young's modulus and skin discharges the reference's settled bed of each seed; its error is against the "
          "same bed's reference (mean, and the range over the seeds). The shorter beds fill their own (seed 1).\n\n";
    // The energy balance's column where the runs kept the ledger (--set simulation.energy_ledger=true).
    bool energy = false;
    for (const auto& o : refs) energy |= o.has_energy;
    for (const auto& row : rows)
        for (const auto& o : row.runs) energy |= o.has_energy;
    auto energy_cell = [&](double e, bool has) { return energy ? (has ? " " + pct(e) + " |" : " |") : std::string(); };
    md << "| setting | beds | rate (kg/s) | rate error (mean) | range over beds | bulk density error | discharge time error | largest overlap | wall time (s) |"
       << (energy ? " energy residual (of the dissipated) |" : "") << "\n"
       << "|---|---|---|---|---|---|---|---|---|" << (energy ? "---|" : "") << "\n";
    csv << "setting,group,ok,rate_kg_s,rate_error,bulk_density,bulk_error,discharge_time_s,time_error,wall_time_s,rate_error_min,rate_error_max,beds,max_overlap_ratio,scatter_sd,energy_residual\n";
    for (std::size_t s = 0; s < refs.size(); ++s) {
        const auto& o = refs[s];
        if (!o.ok) {
            md << "| reference, seed " << seed_of(int(s) + 1) << " | own fill | " << o.note << " | | | | | | " << fmt(o.wall) << " |"
               << energy_cell(0, false) << "\n";
            csv << "reference, seed " << seed_of(int(s) + 1) << ",scatter,jam,,,,,,," << o.wall << ",,,1,,,\n";
            continue;
        }
        md << "| reference, seed " << seed_of(int(s) + 1) << " | own fill | " << fmt(o.rate, 5) << " | " << pct(o.rate / ref.rate - 1) << " | | "
           << pct(o.bulk / ref.bulk - 1) << " | " << pct(o.tdis / ref.tdis - 1) << " | " << fmt(o.overlap, 3) << " | " << fmt(o.wall) << " |"
           << energy_cell(o.energy, o.has_energy) << "\n";
        csv << (s == ref0 ? std::string("dt 0.5x (reference)") : "reference, seed " + std::to_string(seed_of(int(s) + 1))) << ","
            << (s == ref0 ? "reference" : "scatter") << ",1," << o.rate << "," << o.rate / ref.rate - 1 << "," << o.bulk << ","
            << o.bulk / ref.bulk - 1 << "," << o.tdis << "," << o.tdis / ref.tdis - 1 << "," << o.wall << ",,," << 1 << "," << o.overlap
            << "," << (nok > 1 ? sd / mean : 0.0) << "," << (o.has_energy ? fmt(o.energy, 6) : std::string()) << "\n";
    }
    std::vector<Rung> plot_rungs;
    std::vector<Outcome> plot_out;
    for (const auto& row : rows) {
        const Rung& r = *row.rung;
        std::vector<const Outcome*> ok;
        for (const auto& o : row.runs) if (o.ok) ok.push_back(&o);
        if (ok.empty()) {
            const Outcome& o = row.runs.front();
            md << "| " << r.name << " | " << row.runs.size() << " | " << o.note << " | | | | | | " << fmt(o.wall) << " |"
               << energy_cell(0, false) << "\n";
            csv << r.name << "," << r.group << (o.jammed ? ",jam" : ",0") << ",,,,,,," << o.wall << ",,," << row.runs.size() << ",,,\n";
            continue;
        }
        double e = 0, emin = 1e300, emax = -1e300, rate = 0, bulk = 0, tdis = 0, wall = 0, ov = 0, be = 0, te = 0;
        double en = 0;  // the energy residual, mean over the runs that kept the ledger
        int nen = 0;
        for (std::size_t k = 0; k < row.runs.size(); ++k) {
            const Outcome& o = row.runs[k];
            if (!o.ok) continue;
            const Outcome& rf = refs[row.seed[k]];
            const double ek = o.rate / rf.rate - 1;
            e += ek; emin = std::min(emin, ek); emax = std::max(emax, ek);
            rate += o.rate; bulk += o.bulk; tdis += o.tdis; wall += o.wall; ov = std::max(ov, o.overlap);
            be += o.bulk / rf.bulk - 1; te += o.tdis / rf.tdis - 1;
            if (o.has_energy) { en += o.energy; ++nen; }
        }
        if (nen) en /= nen;
        const double n = double(ok.size());
        e /= n; rate /= n; bulk /= n; tdis /= n; wall /= n; be /= n; te /= n;
        std::string beds = std::to_string(ok.size());
        if (ok.size() < row.runs.size())
            for (const auto& o : row.runs)
                if (!o.ok) {
                    beds += " of " + std::to_string(row.runs.size()) + " (another: " + o.note + ")";
                    break;
                }
        if (r.group == "bed") beds = "own fill";
        md << "| " << r.name << " | " << beds << " | " << fmt(rate, 5) << " | " << pct(e) << " | "
           << (ok.size() > 1 ? pct(emin) + " .. " + pct(emax) : std::string()) << " | " << pct(be) << " | " << pct(te) << " | "
           << fmt(ov, 3) << " | " << fmt(wall) << " |" << energy_cell(en, nen > 0) << "\n";
        csv << r.name << "," << r.group << ",1," << rate << "," << e << "," << bulk << "," << be << "," << tdis << "," << te << ","
            << wall << "," << emin << "," << emax << "," << ok.size() << "," << ov << ",," << (nen ? fmt(en, 6) : std::string()) << "\n";
        Outcome p;
        p.ok = true;
        p.rate = ref.rate * (1 + e);
        p.wall = wall;
        plot_rungs.push_back(r);
        plot_out.push_back(p);
    }
    if (nok > 1) {
        Outcome p;
        p.ok = true;
        p.rate = ref.rate * (1 + sd / mean);
        p.wall = ref.wall;
        plot_rungs.push_back({"scatter (1 sd)", "scatter", {}});
        plot_out.push_back(p);
    }
    fs::create_directories(out);
    std::ofstream(out / "table.md") << md.str();
    std::ofstream(out / "ladder.csv") << csv.str();
    std::ofstream(out / "error-vs-time.svg") << svg_plot(plot_rungs, plot_out, ref);
    std::cout << md.str();
    std::fprintf(stderr, "study: wrote %s, %s and %s\n", (out / "table.md").c_str(), (out / "ladder.csv").c_str(),
                 (out / "error-vs-time.svg").c_str());
    return 0;
}

}  // namespace hopperapp
