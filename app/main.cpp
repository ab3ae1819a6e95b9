// hopperdem: the command line. Only main() decides exit codes: 0 done, 1 the run failed
// (a guard stopped it, or something failed below the command), 2 bad input (an unknown
// command included). Nothing thrown reaches std::terminate (guarded below, Run::advance).
#include "analyze_command.h"
#include "bench_command.h"
#include "sweep_command.h"

#ifdef __GLIBC__
#include <malloc.h>
#endif
#include "run_command.h"
#include "study_command.h"
#include "cache_command.h"
#include "hopper/io/beds.h"
#ifdef HOPPER_WITH_RENDER
#include "gui/gui_app.h"
#include "render/render_command.h"
#endif

#include "hopper/params.h"

#include <CLI/CLI.hpp>

#include <exception>
#include <functional>
#include <iostream>
#include <new>
#include <string>
#include <vector>

namespace {

/// The first word that is not an option names the subcommand (the main command takes no
/// option with a value). An unknown one is bad input with or without --help: the message names
/// the nearest command. Returns "" when the command line names a known command or none.
std::string unknown_command(CLI::App& app, int argc, char** argv) {
    std::vector<std::string> names;
    for (const CLI::App* sub : app.get_subcommands({})) names.push_back(sub->get_name());
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a.empty() || a[0] == '-') continue;
        for (const auto& n : names)
            if (a == n) return "";
        std::string all;
        for (const auto& n : names) all += (all.empty() ? "" : ", ") + n;
        return "error: hopperdem: unknown command '" + a + "'; did you mean '" + hopper::nearest_word(a, names) +
               "'? The commands: " + all + " (hopperdem --help)";
    }
    return "";
}

/// What is thrown below a command and not handled there (the run loop turns what a step throws
/// into a failed run itself: Run::advance) ends here: one line and exit 1, never std::terminate.
int guarded(const std::function<int()>& command) {
    try {
        return command();
    } catch (const std::bad_alloc&) {
        std::cerr << "error: hopperdem: out of memory. Fix: a smaller scene, or a machine with more memory\n";
    } catch (const std::exception& e) {
        std::cerr << "error: hopperdem: " << e.what() << " (an unexpected failure: please report it with the command line)\n";
    } catch (...) {
        std::cerr << "error: hopperdem: an unknown exception (please report it with the command line)\n";
    }
    return 1;
}

}  // namespace

int main(int argc, char** argv) {
#ifdef __GLIBC__
    // The engine allocates its neighbour lists anew at each rebuild (every ~12 steps in a fast
    // discharge). With glibc's defaults every block above 128 KiB is mapped and unmapped each
    // time, and the page faults of the next rebuild serialise the engine's threads in the kernel
    // (docs/performance.md: 90 -> 73 ns per particle-step on bench.toml with two threads).
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 512 << 20);
#endif
    CLI::App app{"hopperdem: discrete element simulation of granular hopper discharge"};
    app.require_subcommand(1);

    hopperapp::RunOptions run;
    auto* run_cmd = app.add_subcommand("run", "Run a scene to its end with no display");
    run_cmd->add_option("scene", run.scene, "Scene file (TOML), e.g. assets/scenes/two-spheres.toml (not needed with --resume)");
    run_cmd->add_option("--set", run.sets, "Override a scene key: --set key=value (repeatable); checked like the file")
        ->take_all();
    run_cmd->add_option("--out", run.out, "Output directory (summary.json, timeseries.csv, discharge.csv, run.h5, run.xdmf, particles.pvd, vtk/, checkpoint.h5)");
    run_cmd->add_option("--resume", run.resume, "Continue the interrupted run in this directory from its checkpoint.h5 (same bits as an uninterrupted run at the same thread count)");
    run_cmd->add_option("--threads", run.threads, "Engine threads (default: the scene's simulation.threads, 0 = all hardware threads)");
    run_cmd->add_option("--trace", run.trace, "Comma-separated particle ids whose position, velocity, angular velocity and contact force are written every step to trace.csv")
        ->delimiter(',');
    run_cmd->add_option("--bed", run.bed, "Start from this settled bed (a file written by --save-bed or the bed cache): the fill is skipped, the scene's dt, contact coefficients, materials and discharge settings apply");
    run_cmd->add_option("--save-bed", run.save_bed, "Write the settled bed to this file when it settles (for --bed: one bed, several discharges)");
    run_cmd->add_flag("--bed-cache", run.bed_cache, "Take the settled bed from the bed cache when this scene, its --set and --threads filled one before; else store it there ($HOPPERDEM_BED_CACHE, default runs/bed-cache; hopperdem cache lists and clears it)");
    run_cmd->add_flag("--quiet", run.quiet, "No progress output");
    run_cmd->add_flag("--overwrite", run.overwrite, "--out holds an earlier run: remove that run's files first (without it the run is refused; other files are kept)");

    hopperapp::BenchOptions bench;
    auto* bench_cmd = app.add_subcommand("bench", "Time the discharge of a settled hopper bed (the fill is not timed)");
    bench_cmd->add_option("scene", bench.scene, "Hopper scene (default assets/scenes/bench.toml)");
    bench_cmd->add_option("--threads", bench.threads, "Engine threads (0: all hardware threads)");
    auto* bench_steps = bench_cmd->add_option("--steps", bench.steps, "Timed steps of discharge (default 15000); with --phase fill, at most this many");
    bench_cmd->add_option("--phase", bench.phase, "What is timed: discharge (the cached settled bed) or fill (placement, fill and settling to the settled bed)")
        ->check(CLI::IsMember({"discharge", "fill"}));
    bench_cmd->add_option("--json", bench.json, "Also write the figures to this JSON file");
    bench.cache_dir = hopper::io::BedCache::default_dir().string();
    bench_cmd->add_option("--cache", bench.cache_dir, "Directory of cached settled beds, keyed by the scene text and --set (\"\": no cache; default the bed cache: $HOPPERDEM_BED_CACHE, else runs/bed-cache)");
    bench_cmd->add_option("--export-peer", bench.export_peer, "Write the settled bed and the hopper walls for LIGGGHTS (bench/peers/liggghts/) into this directory and exit without timing");
    bench_cmd->add_flag("--refill", bench.refill, "Fill and settle anew even if a cached bed exists (and rewrite the cache)");
    bench_cmd->add_flag("--parts", bench.parts, "Also time each optional part on and off (interleaved blocks on the same flow) and the guards");
    bench_cmd->add_option("--set", bench.sets, "Override a scene key (repeatable), e.g. --set contact.particle_particle.rolling_friction=0")
        ->take_all();

#ifdef HOPPER_WITH_RENDER
    // `hopperdem render` and `hopperdem gui`: registered by the render layer (app/render/, app/gui/).
    std::function<int()> render_main = hopperapp::add_render_commands(app);
    std::function<int()> gui_main = hopperapp::add_gui_command(app);
#endif

    hopperapp::StudyOptions study;
    auto* study_cmd = app.add_subcommand("study", "Run a study: error-vs-time SCENE (a ladder of cheaper settings against the finest)");
    study_cmd->add_option("kind", study.kind, "Which study: error-vs-time")->required();
    study_cmd->add_option("scene", study.scene, "Hopper scene, e.g. assets/scenes/ci-small.toml")->required();
    study_cmd->add_option("--out", study.out, "Output directory (default runs/study-error-vs-time)");
    study_cmd->add_option("--threads", study.threads, "Engine threads of each run");
    study_cmd->add_option("--bed-height", study.bed_height, "The scene's bed height, for the shorter-bed rungs (m)");
    study_cmd->add_option("--set", study.sets, "Override a scene key in every run (repeatable)")->take_all();
    study_cmd->add_option("--seeds", study.seeds, "Random fills of the reference (the scatter band); each rung discharges every one of their settled beds (default 3)");
    study_cmd->add_option("--first-seed", study.first_seed, "simulation.seed of the reference's first fill; the others follow (default 1)");
    study_cmd->add_option("--groups", study.groups, "Run only these groups of the ladder: dt, youngs_modulus, skin, bed (comma-separated; default all)")->delimiter(',');

    hopperapp::AnalyzeOptions analyze;
    auto* analyze_cmd = app.add_subcommand("analyze", "The seed's measurements over the first half of the discharge, from RUN_DIR/run.h5: CSV and PNG plots in RUN_DIR/analysis/");
    analyze_cmd->add_option("run_dir", analyze.dir, "A run directory (the --out of hopperdem run)")->required();
    analyze_cmd->add_flag("--quiet", analyze.quiet, "No summary line");

    hopperapp::SweepOptions sweep;
    auto* sweep_cmd = app.add_subcommand("sweep", "Run a study file's cases (each in OUT/<case>: finished ones skipped, interrupted ones resumed), then collect their table; under mpirun the ranks share the cases");
    sweep_cmd->add_option("study", sweep.study, "Study file (TOML), e.g. assets/studies/paper.toml (docs/sweep.md)")->required();
    sweep_cmd->add_option("--out", sweep.out, "Output directory (default runs/<study name>)");
    sweep_cmd->add_option("--case", sweep.only_case, "Run only this case (its index from 0, or its name): one task of a scheduler's job array");
    sweep_cmd->add_option("--threads", sweep.threads, "Engine threads of each case (default: the study's [study] threads, else each scene's)");
    sweep_cmd->add_flag("--collect", sweep.collect, "Build the study's table (OUT/study.md, OUT/study.csv) from whatever has finished; run nothing");
    sweep_cmd->add_flag("--status", sweep.status, "Show each case's state (done, running, interrupted, waiting, failed) and ETA; run nothing");

    std::string cache_action, cache_dir = hopper::io::BedCache::default_dir().string();
    auto* cache_cmd = app.add_subcommand("cache", "The settled-bed cache (run --bed-cache, bench, the GUI's refill): list or clear it");
    cache_cmd->add_option("action", cache_action, "list (each bed, its size and when last used) or clear (remove every cached bed)")
        ->required()->check(CLI::IsMember({"list", "clear"}));
    cache_cmd->add_option("--dir", cache_dir, "The cache's directory (default $HOPPERDEM_BED_CACHE, else runs/bed-cache)");

    auto* keys_cmd = app.add_subcommand("keys", "List every scene key with its unit, range and meaning (Markdown)");

    if (const std::string bad = unknown_command(app, argc, argv); !bad.empty()) {
        std::cerr << bad << "\n";
        return 2;
    }
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : 2;
    }
    return guarded([&]() -> int {
        if (*run_cmd) return hopperapp::run_scene(run);
        if (*bench_cmd) {
            bench.steps_given = bench_steps->count() > 0;
            return hopperapp::bench_scene(bench);
        }
        if (*analyze_cmd) return hopperapp::analyze_command(analyze);
        if (*study_cmd) return hopperapp::study_error_vs_time(study);
        if (*sweep_cmd) return hopperapp::sweep_command(sweep);
#ifdef HOPPER_WITH_RENDER
        for (auto* f : {&render_main, &gui_main}) {
            const int rc = (*f)();
            if (rc >= 0) return rc;
        }
#endif
        if (*cache_cmd) return hopperapp::cache_command(cache_action, cache_dir);
        if (*keys_cmd) {
            std::cout << hopper::params_markdown();
            return 0;
        }
        return 2;
    });
}
