// The command line end to end: `hopperdem run` on the two-sphere scene reproduces the Hertz
// contact duration within 1 %; bad input exits 2 with one clear line and writes nothing.
#include "hopper/contact_law.h"
#include "subprocess.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace {


/// `hopperdem ARGS` (its log named by the process id: ctest runs these tests side by side).
int run(const std::string& args, std::string* output = nullptr) { return hoptest::run_hopperdem(args, output); }

}  // namespace

TEST(Cli, TwoSpheresHertzContactDuration) {
    const auto out = fs::temp_directory_path() / "hopperdem_cli_two";
    fs::remove_all(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/two-spheres.toml";
    ASSERT_EQ(run("run " + scene + " --out " + out.string() + " --trace 0 --quiet"), 0);
    ASSERT_TRUE(fs::exists(out / "summary.json"));
    ASSERT_TRUE(fs::exists(out / "timeseries.csv"));
    std::ifstream in(out / "trace.csv");
    std::string line;
    std::getline(in, line);
    double t_first = -1, t_last = -1, prev_t = 0, dt = 0;
    while (std::getline(in, line)) {
        std::stringstream ss(line);
        std::string cell;
        std::vector<double> v;
        while (std::getline(ss, cell, ',')) v.push_back(std::stod(cell));
        const double t = v[0], fx = v[11];
        if (std::abs(fx) > 0) {
            if (t_first < 0) t_first = t;
            t_last = t;
        }
        dt = t - prev_t;
        prev_t = t;
    }
    // Steps with force span [t_first, t_last]; the contact lasts that plus one step, +- a step.
    const double measured = t_last - t_first + dt;
    hopper::Material glass;
    glass.youngs_modulus = 4.8e10;
    glass.poisson_ratio = 0.2;
    glass.density = 2800;
    const double m = 2800 * 4.0 / 3.0 * hopper::kPi * 1e-6;
    const double tc = hopper::hertz_contact_time(hopper::effective_youngs(glass, glass), 0.005, m / 2, 20.0);
    EXPECT_NEAR(measured / tc, 1.0, 0.01) << measured << " vs " << tc;
    // dt = 1e-7 resolves 40 us to 0.25 %.
}

TEST(Cli, BadInputExitsTwoAndWritesNothing) {
    const auto out = fs::temp_directory_path() / "hopperdem_cli_bad";
    fs::remove_all(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/two-spheres.toml";
    std::string msg;
    EXPECT_EQ(run("run " + scene + " --out " + out.string() + " --set contact.particle_particle.restitution=2", &msg), 2);
    EXPECT_NE(msg.find("contact.particle_particle.restitution"), std::string::npos) << msg;
    EXPECT_NE(msg.find("(0, 1]"), std::string::npos) << msg;
    EXPECT_FALSE(fs::exists(out));
    EXPECT_EQ(run("run /no/such.toml --out " + out.string(), &msg), 2);
    EXPECT_NE(msg.find("cannot open scene file"), std::string::npos) << msg;
    EXPECT_EQ(run("run " + scene + " --bogus", &msg), 2);
    EXPECT_EQ(run("run --help", &msg), 0);
    EXPECT_NE(msg.find("--set"), std::string::npos);
}

// An unknown command is bad input, with or without --help, and the message names the nearest
// command (issue 19): before, `hopperdem swep --help` printed the main help and exited 0.
TEST(Cli, UnknownCommandExitsTwoAndNamesTheNearest) {
    std::string msg;
    EXPECT_EQ(run("rnu --help", &msg), 2);
    EXPECT_NE(msg.find("unknown command 'rnu'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("did you mean 'run'"), std::string::npos) << msg;
    EXPECT_EQ(run("swep --help", &msg), 2);
    EXPECT_NE(msg.find("unknown command 'swep'"), std::string::npos) << msg;
    EXPECT_EQ(run("anlyze /tmp", &msg), 2);
    EXPECT_NE(msg.find("did you mean 'analyze'"), std::string::npos) << msg;
    EXPECT_EQ(run("--help", &msg), 0);
    EXPECT_EQ(run("", &msg), 2);  // no command at all
}

namespace {
// tests/scenes/thin-periodic.toml: the scene (a periodic axis of 4 diameters); a fault
// injected below the step (HOPPER_FAULT_STEP) makes it throw at run time.
const std::string kThinPeriodic = std::string(HOPPER_SOURCE_DIR) + "/tests/scenes/thin-periodic.toml";

std::string slurp(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}
}  // namespace

// What is thrown below a step ends the run as a guard does: exit 1 (not 134 from
// std::terminate) with the step and the cause, summary.json ("status": "failed"), the failure
// state and a finished checkpoint written on the way out.
TEST(Cli, ExceptionBelowTheStepExitsOneWithTheFailureState) {
    const auto dir = fs::temp_directory_path() / "hopperdem_cli_thin";
    fs::remove_all(dir);
    std::string msg;
    ASSERT_EQ(hoptest::run_hopperdem("run " + kThinPeriodic + " --out " + (dir / "out").string() + " --quiet", &msg,
                                     "HOPPER_FAULT_STEP=2000"),
              1)
        << msg;
    EXPECT_NE(msg.find("the run stopped at step 2000"), std::string::npos) << msg;
    EXPECT_NE(msg.find("HOPPER_FAULT_STEP"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("terminate"), std::string::npos) << msg;
    const std::string summary = slurp(dir / "out" / "summary.json");
    EXPECT_NE(summary.find("\"status\": \"failed\""), std::string::npos) << summary;
    EXPECT_NE(summary.find("\"stop\": \"step "), std::string::npos) << summary;
    EXPECT_TRUE(fs::exists(dir / "out" / "failure_state.csv"));
    EXPECT_TRUE(fs::exists(dir / "out" / "checkpoint.h5"));
    // The run is over (the checkpoint is marked finished): --resume refuses it as bad input.
    EXPECT_EQ(run("run --resume " + (dir / "out").string(), &msg), 2) << msg;
    fs::remove_all(dir);
}

// What the output writer throws (here injected: HOPPER_FAULT_WRITE=2, its third job) never
// reaches std::terminate: the run stops at its next step with the cause (exit 1), the tables,
// CSV files and summary.json ("status": "interrupted") are written, the writer still writes the
// checkpoint of the stop, and --resume carries the run to the bits of one never stopped.
TEST(Cli, WriterFailureStopsTheRunAndItResumesToTheSameBits) {
    const auto dir = fs::temp_directory_path() / "hopperdem_cli_writer";
    fs::remove_all(dir);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    const std::string sets = " --threads 1 --set discharge.max_time=0.2 --quiet";
    std::string msg;
    ASSERT_EQ(hoptest::run_hopperdem("run " + scene + " --out " + (dir / "a").string() + sets, &msg, "HOPPER_FAULT_WRITE=2"), 1) << msg;
    EXPECT_NE(msg.find("the output writer failed: a fault injected"), std::string::npos) << msg;
    EXPECT_EQ(msg.find("terminate"), std::string::npos) << msg;
    EXPECT_NE(slurp(dir / "a" / "summary.json").find("\"status\": \"interrupted\""), std::string::npos);
    EXPECT_TRUE(fs::exists(dir / "a" / "discharge.csv"));
    ASSERT_TRUE(fs::exists(dir / "a" / "checkpoint.h5"));
    ASSERT_EQ(run("run --resume " + (dir / "a").string() + " --threads 1 --quiet", &msg), 0) << msg;
    ASSERT_EQ(run("run " + scene + " --out " + (dir / "b").string() + sets, &msg), 0) << msg;
    auto hash_of = [&](const fs::path& d) {
        const std::string j = slurp(d / "summary.json");
        const auto at = j.find("\"discharge_hash\"");
        return at == std::string::npos ? std::string("none") : j.substr(at, 37);
    };
    EXPECT_EQ(hash_of(dir / "a"), hash_of(dir / "b"));
    EXPECT_NE(hash_of(dir / "a"), "none");
    // The resumed run's file is sealed again and reads whole.
    EXPECT_EQ(run("analyze " + (dir / "a").string(), &msg), 0) << msg;
    fs::remove_all(dir);
}

// A finished run exits 0 even when output.analyze finds nothing to analyse (the outlet had
// barely opened): a note, not "bad input"; `hopperdem analyze DIR` alone still refuses (2).
TEST(Cli, FinishedRunWithNothingToAnalyseExitsZero) {
    const auto dir = fs::temp_directory_path() / "hopperdem_cli_noanalysis";
    fs::remove_all(dir);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    std::string msg;
    ASSERT_EQ(run("run " + scene + " --out " + dir.string() + " --set discharge.max_time=0.001 --set output.analyze=true --threads 1",
                  &msg),
              0)
        << msg;
    EXPECT_NE(msg.find("note: output.analyze: nothing to analyse"), std::string::npos) << msg;
    EXPECT_NE(slurp(dir / "summary.json").find("\"status\": \"completed\""), std::string::npos);
    EXPECT_EQ(run("analyze " + dir.string(), &msg), 2) << msg;
    EXPECT_NE(msg.find("nothing was discharged"), std::string::npos) << msg;
    fs::remove_all(dir);
}

// An --out directory that holds an earlier run is refused (exit 2, the files named, the fix),
// so that two runs' files never mix; --overwrite removes the earlier run's files first and
// keeps every other file.
TEST(Cli, EarlierRunInOutRefusedUnlessOverwrite) {
    const auto dir = fs::temp_directory_path() / "hopperdem_cli_stale";
    fs::remove_all(dir);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/two-spheres.toml";
    const std::string args = "run " + scene + " --out " + dir.string() + " --quiet";
    ASSERT_EQ(run(args), 0);
    // An earlier failed run's leftovers, and a file of the user's.
    std::ofstream(dir / "failure_state.csv") << "id\n";
    fs::create_directories(dir / "vtk");
    std::ofstream(dir / "vtk" / "particles_000099.vtp") << "old";
    std::ofstream(dir / "notes.txt") << "mine";
    std::ofstream(dir / "vtk" / "mine.vtp") << "mine";
    const auto before = fs::last_write_time(dir / "summary.json");
    std::string msg;
    EXPECT_EQ(run(args, &msg), 2);
    EXPECT_NE(msg.find("holds an earlier run's files (summary.json"), std::string::npos) << msg;
    EXPECT_NE(msg.find("--overwrite"), std::string::npos) << msg;
    EXPECT_EQ(fs::last_write_time(dir / "summary.json"), before) << "refused: nothing written";
    EXPECT_TRUE(fs::exists(dir / "failure_state.csv"));
    ASSERT_EQ(run(args + " --overwrite", &msg), 0) << msg;
    EXPECT_FALSE(fs::exists(dir / "failure_state.csv")) << "the earlier run's files are removed";
    EXPECT_FALSE(fs::exists(dir / "vtk" / "particles_000099.vtp"));
    EXPECT_TRUE(fs::exists(dir / "summary.json"));
    EXPECT_EQ(slurp(dir / "notes.txt"), "mine") << "other files are kept";
    EXPECT_EQ(slurp(dir / "vtk" / "mine.vtp"), "mine");
    fs::remove_all(dir);
}
