// `hopperdem sweep` end to end (issue 18): a bad study file exits 2 and runs nothing; a two-case
// study under `mpirun -np 2` gives the same summaries (state hashes) as the cases run one after
// another; a sweep killed mid-case resumes it bit for bit and leaves the finished case alone.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

extern char** environ;

namespace fs = std::filesystem;

namespace {

const fs::path kDir = fs::temp_directory_path() / "hopperdem_sweep_test";

// Each test works in its own folder (ctest runs them in parallel).
fs::path dir_of(const std::string& test) { return kDir / test; }

int sh(const std::string& cmd, std::string* output = nullptr) {
    static int n = 0;
    fs::create_directories(kDir);
    const auto log = kDir / ("cmd-" + std::to_string(getpid()) + "-" + std::to_string(n++) + ".log");
    const int rc = std::system((cmd + " > " + log.string() + " 2>&1").c_str());
    if (output) {
        std::ifstream in(log);
        std::stringstream ss;
        ss << in.rdbuf();
        *output = ss.str();
    }
    return WEXITSTATUS(rc);
}

/// Two short ci-small cases (the second a grid of one point), one thread each.
fs::path write_study(const fs::path& dir, const std::string& name, double max_time, const std::string& extra = "") {
    fs::create_directories(dir);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    const fs::path p = dir / (name + ".toml");
    std::ofstream(p) << "[study]\nname = \"" << name << "\"\nthreads = 1\n" << extra
                     << "set = [\"output.snapshots=false\", \"output.vtk=false\", \"discharge.max_time=" << max_time
                     << "\", \"output.checkpoint_every=0.05\"]\n\n[[case]]\nname = \"a\"\nscene = \"" << scene
                     << "\"\nseed = 1\n\n[[grid]]\nname = \"g\"\nscene = \"" << scene
                     << "\"\n[grid.over]\n\"simulation.seed\" = [2]\n";
    return p;
}

std::string hash_of(const fs::path& dir) {
    std::ifstream in(dir / "summary.json");
    if (!in) return "";
    const auto j = nlohmann::json::parse(in);
    return j.value("status", "") + ":" + j.value("state_hash", "");
}

const char* kB = "g_seed-2";  // the grid case's directory

}  // namespace

TEST(Sweep, BadStudyFileRunsNothing) {
    const fs::path kDir = dir_of("bad");
    fs::remove_all(kDir);
    std::string out;
    const auto bad = write_study(kDir, "bad", 0.2, "thread = 2\n");
    EXPECT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + bad.string() + " --out " + (kDir / "bad-out").string(), &out), 2);
    EXPECT_NE(out.find("unknown key 'thread'"), std::string::npos) << out;
    EXPECT_NE(out.find("Did you mean 'threads'"), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(kDir / "bad-out")) << "nothing written";
    // A case's override that the scene refuses: the case is named, nothing runs.
    const auto bad2 = write_study(kDir, "bad2", 0.2, "stop_fraction = 0.5\n");
    std::ofstream(bad2, std::ios::app) << "\n[[case]]\nname = \"c\"\nscene = \"" << HOPPER_SOURCE_DIR
                                       << "/assets/scenes/ci-small.toml\"\nset = [\"psd.sigma_over_mu=-1\"]\n";
    EXPECT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + bad2.string() + " --out " + (kDir / "bad2-out").string(), &out), 2);
    EXPECT_NE(out.find("case 'c'"), std::string::npos) << out;
    EXPECT_NE(out.find("psd.sigma_over_mu"), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(kDir / "bad2-out"));
    // Unknown case for --case: exit 2 with the list.
    const auto good = write_study(kDir, "good", 0.2);
    EXPECT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + good.string() + " --case zz --out " + (kDir / "zz").string(), &out), 2);
    EXPECT_NE(out.find("no such case"), std::string::npos) << out;
}

TEST(Sweep, MpiRanksGiveTheSameSummariesAsOneAfterAnother) {
    if (sh("command -v mpirun") != 0) GTEST_SKIP() << "mpirun not installed (scripts/setup installs openmpi-bin)";
    const fs::path kDir = dir_of("mpi");
    const auto study = write_study(kDir, "pair", 0.2);
    fs::remove_all(kDir / "seq");
    fs::remove_all(kDir / "mpi");
    std::string out;
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + study.string() + " --out " + (kDir / "seq").string(), &out), 0) << out;
    ASSERT_EQ(sh("mpirun --allow-run-as-root --oversubscribe -np 2 " + std::string(HOPPERDEM_BIN) + " sweep " + study.string() +
                     " --out " + (kDir / "mpi").string(),
                 &out),
              0)
        << out;
    EXPECT_NE(out.find("rank 1 of 2"), std::string::npos) << "the second rank ran a case: " << out;
    for (const char* c : {"a", kB}) {
        const auto a = hash_of(kDir / "seq" / c), b = hash_of(kDir / "mpi" / c);
        EXPECT_EQ(a.rfind("completed:", 0), 0u) << c << ": " << a;
        EXPECT_EQ(a, b) << c;
        std::printf("[measured] case %s: one after another %s, under mpirun -np 2 %s\n", c, a.c_str(), b.c_str());
    }
    EXPECT_TRUE(fs::exists(kDir / "mpi" / "study.md")) << "rank 0 collected";
}

TEST(Sweep, KilledSweepResumesTheCaseAndSkipsTheFinishedOne) {
    const fs::path kDir = dir_of("kill");
    const auto study = write_study(kDir, "kill", 0.6);
    for (const char* d : {"ref", "kill"}) fs::remove_all(kDir / d);
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + study.string() + " --out " + (kDir / "ref").string()), 0);
    // The same sweep, stopped (SIGTERM) once the second case has written a checkpoint.
    std::vector<std::string> args = {HOPPERDEM_BIN, "sweep", study.string(), "--out", (kDir / "kill").string()};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    pid_t pid = 0;
    ASSERT_EQ(posix_spawn(&pid, HOPPERDEM_BIN, nullptr, nullptr, argv.data(), environ), 0);
    const auto t0 = std::chrono::steady_clock::now();
    while (!fs::exists(kDir / "kill" / kB / "checkpoint.h5") && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
    ASSERT_TRUE(fs::exists(kDir / "kill" / kB / "checkpoint.h5"));
    kill(pid, SIGTERM);
    int status = 0;
    waitpid(pid, &status, 0);
    EXPECT_EQ(WEXITSTATUS(status), 128 + SIGTERM) << "the sweep says it was stopped";
    ASSERT_EQ(hash_of(kDir / "kill" / "a"), hash_of(kDir / "ref" / "a"));
    EXPECT_NE(hash_of(kDir / "kill" / kB).rfind("completed:", 0), 0u) << "the second case was stopped before its end";
    const auto mtime = fs::last_write_time(kDir / "kill" / "a" / "summary.json");
    std::string out;
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + study.string() + " --out " + (kDir / "kill").string(), &out), 0) << out;
    EXPECT_NE(out.find("case 0 a: done, skipped"), std::string::npos) << out;
    EXPECT_NE(out.find("resuming from its checkpoint"), std::string::npos) << out;
    EXPECT_EQ(fs::last_write_time(kDir / "kill" / "a" / "summary.json"), mtime) << "the finished case was not redone";
    EXPECT_EQ(hash_of(kDir / "kill" / kB), hash_of(kDir / "ref" / kB)) << "resumed bit for bit";
    // --status and --collect read what is there and run nothing.
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + study.string() + " --status --out " + (kDir / "kill").string(), &out), 0);
    EXPECT_NE(out.find("done"), std::string::npos) << out;
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + study.string() + " --collect --out " + (kDir / "kill").string(), &out), 0);
    EXPECT_NE(out.find("2 of 2 cases finished"), std::string::npos) << out;
    EXPECT_TRUE(fs::exists(kDir / "kill" / "figures" / "rate_vs_width.svg"));
    EXPECT_TRUE(fs::exists(kDir / "kill" / "figures" / "rate_vs_width.png"));
}

// The analysis figures come from gnuplot as SVG and PNG, with axis labels with units (no
// hand-drawn glyph font).
TEST(Figures, AnalysisFiguresAreSvgAndPng) {
    const fs::path dir = dir_of("figures");
    fs::remove_all(dir);
    std::string out;
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " run " + HOPPER_SOURCE_DIR + "/assets/scenes/ci-small.toml --out " + (dir / "run").string() +
                     " --quiet --threads 1 --set output.vtk=false --set output.snapshot_every=0.02 --set discharge.max_time=0.4",
                 &out),
              0)
        << out;
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " analyze " + (dir / "run").string(), &out), 0) << out;
    for (const char* f : {"velocity_map", "time_series", "forces"}) {
        for (const char* ext : {".svg", ".png"}) {
            const auto p = dir / "run" / "analysis" / (std::string(f) + ext);
            ASSERT_TRUE(fs::exists(p)) << p;
            EXPECT_GT(fs::file_size(p), 5000u) << p << ": a figure, not an empty page";
        }
    }
    std::ifstream in(dir / "run" / "analysis" / "time_series.svg");
    std::stringstream ss;
    ss << in.rdbuf();
    EXPECT_NE(ss.str().find("time since opening (s)"), std::string::npos) << "the x label with its unit, as text in the SVG";
    EXPECT_NE(ss.str().find("<svg"), std::string::npos);
}

// --collect's table of the seed's highlights: three finished cases written by hand (summary.json
// and analysis/analysis.json, in an order other than their widths), so each verdict is known:
// the rate falls at every step (holds), the angle grows then falls back below its start (does
// not hold), |w_r| by number dips then ends higher (holds overall), Mankoc's error shrinks in
// size (does not hold), a case without an analysis leaves its cells empty.
TEST(Sweep, CollectJudgesTheSeedsHighlightsAcrossTheWidths) {
    const fs::path dir = dir_of("highlights");
    fs::remove_all(dir);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    fs::create_directories(dir);
    std::ofstream(dir / "h.toml") << "[study]\nname = \"h\"\n\n[[case]]\nname = \"wide\"\nscene = \"" << scene
                                  << "\"\n\n[[case]]\nname = \"mono\"\nscene = \"" << scene << "\"\n\n[[case]]\nname = \"mid\"\nscene = \""
                                  << scene << "\"\n\n[[case]]\nname = \"bare\"\nscene = \"" << scene << "\"\n";
    struct C {
        const char* name;
        double cv, rate, mankoc, angle, wr_n;
        bool analysis;
    };
    for (const C c : {C{"wide", 0.7, 1.0, -5.0, 14.0, 3.0, true}, C{"mono", 0.0, 1.5, -11.0, 14.5, 1.4, true},
                      C{"mid", 0.3, 1.4, -8.0, 15.0, 1.3, true}, C{"bare", 0.5, 1.2, -6.0, 0, 0, false}}) {
        const fs::path d = dir / "out" / c.name;
        fs::create_directories(d / "analysis");
        nlohmann::json s = {{"status", "completed"},
                            {"psd", {{"sigma_over_mu", c.cv}}},
                            {"discharge_rate_kg_s", c.rate},
                            {"correlations", {{"mankoc", {{"sauter_d32", {{"error_percent", c.mankoc}}}}}}}};
        std::ofstream(d / "summary.json") << s.dump();
        if (c.analysis)
            std::ofstream(d / "analysis" / "analysis.json")
                << nlohmann::json{{"angle_particles_deg", c.angle}, {"number_mean_abs_wr_rad_s", c.wr_n}}.dump();
    }
    std::string out;
    ASSERT_EQ(sh(std::string(HOPPERDEM_BIN) + " sweep " + (dir / "h.toml").string() + " --collect --out " + (dir / "out").string(), &out), 0)
        << out;
    std::ifstream in(dir / "out" / "highlights.csv");
    ASSERT_TRUE(in) << out;
    std::map<std::string, std::string> row;
    std::string line, header;
    std::getline(in, header);
    EXPECT_EQ(header, "quantity,highlight,mono,mid,bare,wide,change,steps_seed_way,steps,verdict") << "ordered by sigma/mu";
    while (std::getline(in, line)) row[line.substr(1, line.find('"', 1) - 1)] = line;
    EXPECT_NE(row["discharge rate (kg/s)"].find("1.5000,1.4000,1.2000,1.0000,\"-33.3 %\",\"3 of 3\",holds"), std::string::npos)
        << row["discharge rate (kg/s)"];
    EXPECT_NE(row["velocity angle from the downward vertical, mass-weighted (deg)"].find("14.50,15.00,,14.00,\"-0.50\",\"1 of 2\",does not hold"),
              std::string::npos)
        << row["velocity angle from the downward vertical, mass-weighted (deg)"];
    EXPECT_NE(row["mean |w_r|, by number (rad/s)"].find(",\"+114.3 %\",\"1 of 2\",holds overall"), std::string::npos)
        << row["mean |w_r|, by number (rad/s)"];
    EXPECT_NE(row["Mankoc error, d32 (%)"].find("-11.0,-8.0,-6.0,-5.0,\"-6.0\",\"0 of 3\",does not hold"), std::string::npos)
        << row["Mankoc error, d32 (%)"];
    std::ifstream md(dir / "out" / "study.md");
    std::stringstream ss;
    ss << md.rdbuf();
    EXPECT_NE(ss.str().find("## The seed's highlights across the finished widths"), std::string::npos);
    EXPECT_NE(ss.str().find("| mono (sigma/mu 0.00) |"), std::string::npos);
}
