#include "bench_command.h"

#include "peer_export.h"

#include "hopper/hopper.h"
#include "hopper/io/beds.h"
#include "hopper/io/files.h"
#include "hopper/io/h5.h"
#include "hopper/scene.h"

#include <nlohmann/json.hpp>

#include <sys/resource.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <iostream>
#include <limits>
#include <thread>

namespace hopperapp {

namespace {

template <class V>
std::size_t bytes_of(const V& v) { return v.capacity() * sizeof(typename V::value_type); }

// Bytes held by the particle arrays and the lists (contact history included).
std::size_t state_bytes(const hopper::Simulation& sim) {
    const auto& p = sim.particles();
    std::size_t b = bytes_of(p.x) + bytes_of(p.v) + bytes_of(p.w) + bytes_of(p.f) + bytes_of(p.t) +
                    bytes_of(p.radius) + bytes_of(p.mass) + bytes_of(p.inertia) + bytes_of(p.inv_mass) +
                    bytes_of(p.inv_inertia) + bytes_of(p.material) + bytes_of(p.id) + bytes_of(p.force_sum);
    const auto& l = sim.pair_list();
    b += bytes_of(l.offset) + bytes_of(l.j) + bytes_of(l.hist) + bytes_of(l.image);
    const auto& w = sim.wall_list();
    b += bytes_of(w.offset) + bytes_of(w.wall) + bytes_of(w.elem) + bytes_of(w.hist);
    return b + sim.scratch_bytes();
}

/// Each optional part on and off, timed on the same discharge: blocks of `block` steps of every
/// variant in turn, so that all see the same flow (a switch costs nothing measurable; turning the
/// tangential force back on restarts its springs from zero, which does not matter for timing).
int bench_parts(hopper::Run& run, const BenchOptions& opt) {
    hopper::Simulation& sim = run.sim();
    const hopper::Interaction pp = sim.model().particle_particle, pw = sim.model().particle_wall;
    struct Variant {
        const char* name;
        hopper::Interaction pp, pw;
        bool record;
        double wall = 0, particle_steps = 0;
    };
    hopper::Interaction pp_nr = pp, pw_nr = pw, pp_nt = pp, pw_nt = pw;
    pp_nr.rolling_friction = pw_nr.rolling_friction = 0;
    pp_nt.friction = pw_nt.friction = pp_nt.rolling_friction = pw_nt.rolling_friction = 0;
    std::vector<Variant> vs = {{"every part the scene uses (Table 2)", pp, pw, false},
                               {"rolling friction off (mu_r = 0)", pp_nr, pw_nr, false},
                               {"tangential force and rolling off (mu_s = mu_r = 0)", pp_nt, pw_nt, false},
                               {"force recording on (colour or output by force)", pp, pw, true}};
    const long long block = 250;
    const int rounds = int(std::max<long long>(1, opt.steps / (block * (long long)vs.size())));
    for (int r = 0; r < rounds && run.phase() != hopper::RunPhase::done; ++r)
        for (auto& v : vs) {
            sim.set_interactions(v.pp, v.pw);
            if (sim.particles().force_recording() != v.record) sim.set_force_recording(v.record);
            const auto t0 = std::chrono::steady_clock::now();
            for (long long k = 0; k < block && run.phase() != hopper::RunPhase::done; ++k) {
                v.particle_steps += double(sim.particles().size());
                if (run.advance() != hopper::StepStatus::ok) {
                    std::cerr << "error: the discharge stopped (" << v.name << ") at " << hopper::describe_stop(run.report()) << "\n";
                    return 1;
                }
            }
            v.wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        }
    sim.set_interactions(pp, pw);
    sim.set_force_recording(false);
    std::printf("\nparts on and off (%d rounds of %lld steps each, interleaved):\n", rounds, block);
    const double base = vs[0].particle_steps > 0 ? 1e9 * vs[0].wall / vs[0].particle_steps : 0;
    for (const auto& v : vs) {
        const double ns = v.particle_steps > 0 ? 1e9 * v.wall / v.particle_steps : 0;
        std::printf("  %-52s %7.1f ns per particle-step (%+.0f %%)\n", v.name, ns, base > 0 ? 100 * (ns / base - 1) : 0.0);
    }
    // The energy guard: one look (energies(): a pass over particles and contact lists) per
    // Model::energy_check_every steps.
    const int looks = 20;
    const auto t0 = std::chrono::steady_clock::now();
    double sink = 0;
    for (int k = 0; k < looks; ++k) sink += sim.energies().total();
    const double look = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / looks;
    const double step = base * 1e-9 * double(sim.particles().size());
    std::printf("  energy guard: one look %.3f ms = %.2f steps; at one look per %llu steps: %.2f %% of the run%s\n", 1e3 * look,
                step > 0 ? look / step : 0.0, (unsigned long long)sim.model().energy_check_every,
                step > 0 ? 100 * look / (step * double(sim.model().energy_check_every)) : 0.0, sink == 12345.678 ? " " : "");
    std::printf("  overlap and non-finite guards: inside loops that run anyway (one comparison per contact, one check per particle)\n");
    return 0;
}

}  // namespace

int time_discharge(hopper::Run& run, const BenchOptions& opt);
int time_fill(const hopper::Scene& scene, const BenchOptions& opt);

int bench_scene(const BenchOptions& opt) {
    auto loaded = hopper::load_scene(opt.scene, opt.sets);
    if (auto* err = std::get_if<hopper::SceneError>(&loaded)) {
        std::cerr << "error: " << err->message << "\n";
        return 2;
    }
    auto& scene = std::get<hopper::Scene>(loaded);
    if (!scene.has_hopper) {
        std::cerr << "error: " << opt.scene << " is not a hopper scene (no [hopper] table); bench times a discharge\n";
        return 2;
    }
    if (opt.phase == "fill") return time_fill(scene, opt);
    // Threads: --threads, else the scene's, else all hardware threads (make_run resolves 0 and -1).
    auto made = hopper::make_run(scene, opt.threads);
    if (auto* err = std::get_if<hopper::SceneError>(&made)) {
        std::cerr << "error: " << err->message << "\n";
        return 2;
    }
    hopper::Run& run = *std::get<hopper::RunSetup>(made).run;
    // The settled bed is cached (a checkpoint keyed by the scene text and its overrides), so that
    // repeated benches time the same bed and skip the fill. The neighbour-list settings
    // (simulation.skin, simulation.skin_steps) change how fast, not what, the engine computes:
    // they are left out of the key, so that they can be compared on one bed.
    namespace fs = std::filesystem;
    const hopper::io::BedCache cache(opt.cache_dir.empty() ? fs::path() : fs::path(opt.cache_dir));
    const std::string scene_text = hopper::io::read_text_file(opt.scene);
    const std::string key = hopper::io::bed_key(scene_text, hopper::canonical_sets(scene_text, opt.sets), -1, {"simulation.skin"});
    const std::string stem = fs::path(opt.scene).stem().string();
    bool loaded_bed = false;
    if (!opt.cache_dir.empty() && !opt.refill) {
        hopper::Archive ar;
        std::string why;
        if (cache.find(stem, key, ar, why)) {
            if (auto* hop = run.hopper(); hop && (why = hop->load_bed(ar)).empty()) {
                loaded_bed = true;
                std::fprintf(stderr, "bench %s: settled bed of %zu particles from %s (--refill to fill anew)\n", opt.scene.c_str(),
                             run.sim().particles().size(), cache.file_for(stem, key).c_str());
            }
        }
        if (!loaded_bed && !why.empty()) {
            std::fprintf(stderr, "bench: the cached bed cannot be used (%s): filling anew\n", why.c_str());
            made = hopper::make_run(scene, opt.threads);
        }
    }
    hopper::Run& brun = *std::get<hopper::RunSetup>(made).run;
    if (!loaded_bed) {
        std::fprintf(stderr, "bench %s: filling %zu particles (untimed) ...\n", opt.scene.c_str(), brun.sim().particles().size());
        while (brun.phase() == hopper::RunPhase::filling)
            if (brun.advance() != hopper::StepStatus::ok) {
                std::cerr << "error: the fill stopped at " << hopper::describe_stop(brun.report()) << "\n";
                return 1;
            }
        if (!opt.cache_dir.empty()) {
            hopper::Archive ar;
            brun.save(ar);
            std::string err;
            if (!cache.store(stem, key, scene.name, std::move(ar), err))
                std::fprintf(stderr, "bench: could not cache the settled bed in %s (%s)\n", cache.dir().c_str(), err.c_str());
        }
    }
    if (!opt.export_peer.empty()) return export_peer(brun, scene, opt.export_peer);
    return time_discharge(brun, opt);
}

/// The fill and settling timed from the placement to the settled bed (or --steps of it), with
/// the same figures as the discharge (docs/performance.md, "The fill").
int time_fill(const hopper::Scene& scene, const BenchOptions& opt) {
    auto made = hopper::make_run(scene, opt.threads);
    if (auto* err = std::get_if<hopper::SceneError>(&made)) {
        std::cerr << "error: " << err->message << "\n";
        return 2;
    }
    return time_discharge(*std::get<hopper::RunSetup>(made).run, opt);
}

int time_discharge(hopper::Run& run, const BenchOptions& opt) {
    const bool fill = run.phase() == hopper::RunPhase::filling;
    const char* what = fill ? "fill" : "discharge";
    const auto settled = run.hopper()->results();  // bench_scene takes hopper scenes only
    const hopper::StepProfile before = run.sim().profile();
    const std::size_t n0 = run.sim().particles().size();
    double bed_mass0 = 0;
    for (double m : run.sim().particles().mass) bed_mass0 += m;
    std::uint64_t particle_steps = 0;
    std::size_t max_bytes = 0, max_n = n0;  // the fill grows the bed: its largest count for the bytes per particle
    const auto t0 = std::chrono::steady_clock::now();
    long long done = 0;
    // The discharge: --steps steps (or to its end). The fill: to the settled bed, or --steps.
    const long long limit = fill && !opt.steps_given ? std::numeric_limits<long long>::max() : opt.steps;
    for (; done < limit && run.phase() != hopper::RunPhase::done && (!fill || run.phase() == hopper::RunPhase::filling); ++done) {
        particle_steps += run.sim().particles().size();
        if (run.advance() != hopper::StepStatus::ok) {
            std::cerr << "error: the " << what << " stopped at " << hopper::describe_stop(run.report()) << "\n";
            return 1;
        }
        if ((done & 1023) == 0) max_bytes = std::max(max_bytes, state_bytes(run.sim()));
        max_n = std::max(max_n, run.sim().particles().size());
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const auto& pr = run.sim().profile();
    // The time of each stage of the step over the timed steps (simulation.h: StepProfile).
    std::vector<std::pair<const char*, double>> stage;
    double tsum = 0;
    {
        const auto now = pr.stages(), then = before.stages();
        for (std::size_t k = 0; k < now.size(); ++k) {
            stage.emplace_back(now[k].first, now[k].second - then[k].second);
            tsum += stage.back().second;
        }
    }
    const double tn = pr.list_rebuild - before.list_rebuild;
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    const double ns = wall * 1e9 / double(particle_steps);
    const double mean_particles = double(particle_steps) / double(std::max<long long>(1, done));
    // Per particle of the bed: the discharge's at its start (the arrays keep their size as it
    // empties), the fill's at its fullest (it starts with one batch).
    const double bpp = double(max_bytes) / double(std::max<std::size_t>(1, fill ? max_n : n0));
    // The fill's log (batches, the cut, the settled bed) to stderr, the figures to stdout.
    if (fill) std::fputs(run.log().c_str(), stderr);
    std::printf("scene                  %s\n", opt.scene.c_str());
    if (fill) {
        const auto r = run.hopper()->results();
        std::printf("phase                  fill and settling (%s)\n",
                    run.phase() == hopper::RunPhase::filling ? "stopped by --steps before the bed settled" : "to the settled bed");
        std::printf("particles              %zu placed first, %zu in the settled bed (bed %.4f m, packing %.4f)\n", n0,
                    run.sim().particles().size(), r.bed_height, r.packing_fraction);
    } else {
        std::printf("particles              %zu at the start of the timed discharge (bed %.4f m, %.3f kg)\n", n0, settled.bed_height,
                    bed_mass0);
    }
    std::printf("threads                %d\n", run.sim().threads());
    std::printf("steps                  %lld (dt %.3g s, %.3f s simulated)\n", done, run.sim().model().dt, done * run.sim().model().dt);
    std::printf("wall time              %.3f s\n", wall);
    std::printf("ns per particle-step   %.2f\n", ns);
    std::printf("steps per second       %.1f\n", double(done) / wall);
    std::printf("peak memory (RSS)      %.1f MiB\n", double(ru.ru_maxrss) / 1024.0);
    std::printf("bytes per particle     %.0f (particle arrays, lists, contact history, scratch)\n", bpp);
    std::printf("pairs, contacts        %.2f listed pairs, %.2f contacts (particle and wall) per particle\n",
                double(run.sim().pair_list().pairs()) / double(run.sim().particles().size()),
                double(run.sim().contacts()) / double(run.sim().particles().size()));
    const std::size_t nreb = pr.rebuilds - before.rebuilds;
    const std::size_t nloc = pr.local_updates - before.local_updates, nmov = pr.movers - before.movers;
    const double tl = pr.local_update - before.local_update;
    std::printf("neighbour rebuilds     %zu (every %.1f steps, %.2f ms each), local updates %zu (%.1f movers each, %.3f ms each)\n", nreb,
                nreb ? double(done) / double(nreb) : 0.0, nreb ? 1e3 * (tn - tl) / double(nreb) : 0.0, nloc,
                nloc ? double(nmov) / double(nloc) : 0.0, nloc ? 1e3 * tl / double(nloc) : 0.0);
    std::printf("contact kernel         %s (stages %s)\n", hopper::contact_kernel_isa(), run.sim().stages_name());
    std::printf("time share            ");
    for (const auto& [name, t] : stage) std::printf(" %s %.1f %%%s", name, 100 * t / tsum, name == stage.back().first ? "" : ",");
    std::printf("\n");
    if (!opt.json.empty()) {
        nlohmann::ordered_json j;
        j["scene"] = opt.scene;
        j["phase"] = what;
        j["sets"] = opt.sets;
        j["ns_per_particle_step"] = ns;
        j["particles"] = n0;
        j["bed_mass_kg"] = bed_mass0;
        j["mean_particles"] = mean_particles;
        j["particles_end"] = run.sim().particles().size();  // what is left after the timed steps
        j["mass_discharged_kg"] = run.hopper()->results().mass_discharged - settled.mass_discharged;
        j["steps"] = done;
        j["threads"] = run.sim().threads();
        j["dt_s"] = run.sim().model().dt;
        j["wall_time_s"] = wall;
        j["steps_per_second"] = double(done) / wall;
        j["peak_rss_mib"] = double(ru.ru_maxrss) / 1024.0;
        j["bytes_per_particle"] = bpp;
        j["rebuilds"] = nreb;
        j["local_updates"] = nloc;
        j["rebuild_time_s"] = tn - tl;
        j["local_update_time_s"] = tl;
        j["movers"] = nmov;
        j["kernel_isa"] = hopper::contact_kernel_isa();
        j["stages_isa"] = run.sim().stages_name();
        for (const auto& [name, t] : stage) j["share"][name] = t / tsum;
        if (fill) {
            const auto r = run.hopper()->results();
            j["particles_settled"] = run.sim().particles().size();
            j["bed_height_m"] = r.bed_height;
            j["packing_fraction"] = r.packing_fraction;
            j["fill_time_s"] = r.fill_time;
        }
        std::ofstream(opt.json) << j.dump(2) << "\n";
    }
    if (fill) return 0;
    if (opt.parts) return bench_parts(run, opt);
    return 0;
}

}  // namespace hopperapp
