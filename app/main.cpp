// hopperdem: the command line. Only main() decides exit codes: 0 done, 1 the run failed
// (divergence), 2 bad input.
#include "run_command.h"

#include "hopper/params.h"

#include <CLI/CLI.hpp>

#include <iostream>

int main(int argc, char** argv) {
    CLI::App app{"hopperdem: discrete element simulation of granular hopper discharge"};
    app.require_subcommand(1);

    hopperapp::RunOptions run;
    auto* run_cmd = app.add_subcommand("run", "Run a scene to its end with no display");
    run_cmd->add_option("scene", run.scene, "Scene file (TOML), e.g. assets/scenes/two-spheres.toml")->required();
    run_cmd->add_option("--set", run.sets, "Override a scene key: --set key=value (repeatable); checked like the file")
        ->take_all();
    run_cmd->add_option("--out", run.out, "Output directory (summary.json, timeseries.csv, trace.csv)");
    run_cmd->add_option("--threads", run.threads, "Engine threads (default: the scene's simulation.threads, 0 = all hardware threads)");
    run_cmd->add_option("--trace", run.trace, "Comma-separated particle ids whose position, velocity, angular velocity and contact force are written every step to trace.csv")
        ->delimiter(',');
    run_cmd->add_flag("--quiet", run.quiet, "No progress output");

    auto* keys_cmd = app.add_subcommand("keys", "List every scene key with its unit, range and meaning (Markdown)");

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        const int code = app.exit(e);
        return code == 0 ? 0 : 2;
    }
    if (*run_cmd) return hopperapp::run_scene(run);
    if (*keys_cmd) {
        std::cout << hopper::params_markdown();
        return 0;
    }
    return 2;
}
