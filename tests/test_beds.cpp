// Settled beds (issues 17 and 20): a run from a saved bed continues the run that filled it to
// the same bits; the bed cache stores a bed once and loads it for every run of the same scene,
// overrides and threads that differ only in output or discharge settings, within its size bound;
// bad beds are refused with exit 2; the error-vs-time study discharges the reference's own bed.
#include "subprocess.h"

#include "hopper/io/beds.h"
#include "hopper/io/files.h"
#include "hopper/scene.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace {

const fs::path kDir = fs::temp_directory_path() / "hopperdem_beds_test";
const std::string kScene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
// A short discharge, one thread, no snapshots: seconds per run.
const std::string kShort = " --threads 1 --quiet --overwrite --set discharge.max_time=0.08 --set output.snapshots=false";

int run(const std::string& args, std::string* output = nullptr, const std::string& env = "") {
    return hoptest::run_hopperdem(args, output, env);
}

nlohmann::json summary(const fs::path& dir) {
    std::ifstream in(dir / "summary.json");
    nlohmann::json j;
    if (in) in >> j;
    return j;
}

}  // namespace

// The bed written when it settled, loaded by a second run of the same scene: the same state
// hash at the end (the bed's state is the whole state); with another dt the same bed (count,
// bulk density) but another discharge.
TEST(Beds, RunFromSavedBedGivesTheSameBits) {
    const fs::path d = kDir / "same-bits";
    fs::remove_all(d);
    std::string out;
    ASSERT_EQ(run("run " + kScene + " --out " + (d / "a").string() + " --save-bed " + (d / "bed.h5").string() + kShort, &out), 0) << out;
    ASSERT_TRUE(fs::exists(d / "bed.h5"));
    ASSERT_EQ(run("run " + kScene + " --out " + (d / "b").string() + " --bed " + (d / "bed.h5").string() + kShort, &out), 0) << out;
    ASSERT_EQ(run("run " + kScene + " --out " + (d / "c").string() + " --bed " + (d / "bed.h5").string() + kShort +
                      " --set simulation.dt=1e-5",
                  &out),
              0)
        << out;
    const auto a = summary(d / "a"), b = summary(d / "b"), c = summary(d / "c");
    EXPECT_EQ(a.value("state_hash", "a"), b.value("state_hash", "b")) << "a run from the bed continues the filling run bit for bit";
    EXPECT_EQ(a.value("discharge_hash", "a"), b.value("discharge_hash", "b"));
    EXPECT_NE(a.value("discharge_hash", "a"), c.value("discharge_hash", "a"));
    EXPECT_EQ(b.value("bed_from", ""), (d / "bed.h5").string());
    EXPECT_EQ(a.value("particles_filled", 0), b.value("particles_filled", -1));
    EXPECT_EQ(a.value("particles_filled", 0), c.value("particles_filled", -1)) << "the same bed under another dt";
    EXPECT_EQ(a.value("bulk_density_kg_m3", 0.0), c.value("bulk_density_kg_m3", -1.0));
    EXPECT_EQ(c.value("dt_s", 0.0), 1e-5) << "the scene's dt replaces the bed's";
    EXPECT_NE(a.value("state_hash", "a"), c.value("state_hash", "a"));
    // The fill was skipped: the time series of the run from the bed starts at the settled bed.
    std::ifstream ts(d / "b" / "timeseries.csv");
    std::string header, first;
    std::getline(ts, header);
    std::getline(ts, first);
    EXPECT_GT(std::stod(first.substr(0, first.find(','))), 0.1) << first;
}

// The cache: stored by the first run, loaded by a run that differs only in discharge and output
// keys, not by one with another thread count or PSD; the bound removes the least recently used;
// `hopperdem cache list` and `clear`.
TEST(Beds, CacheLoadsWhatWasFilledBeforeWithinItsBound) {
    const fs::path d = kDir / "cache";
    fs::remove_all(d);
    const std::string env = "HOPPERDEM_BED_CACHE=" + (d / "cache").string();
    std::string out;
    ASSERT_EQ(run("run " + kScene + " --bed-cache --out " + (d / "a").string() + kShort, &out, env), 0) << out;
    EXPECT_TRUE(summary(d / "a").contains("bed_saved"));
    ASSERT_EQ(run("run " + kScene + " --bed-cache --out " + (d / "b").string() + kShort + " --set discharge.max_time=0.04 --set output.vtk=false",
                  &out, env),
              0)
        << out;
    EXPECT_EQ(summary(d / "b").value("bed_from", ""), summary(d / "a").value("bed_saved", "x")) << "loaded from the cache";
    ASSERT_EQ(run("run " + kScene + " --bed-cache --out " + (d / "c").string() + kShort + " --set psd.sigma_over_mu=0.15", &out, env), 0) << out;
    EXPECT_FALSE(summary(d / "c").contains("bed_from")) << "another PSD is another bed";
    // ci-small's own sigma/mu (0.2) restated: the same scene, the same bed.
    ASSERT_EQ(run("run " + kScene + " --bed-cache --out " + (d / "f").string() + kShort + " --set psd.sigma_over_mu=0.2", &out, env), 0) << out;
    EXPECT_EQ(summary(d / "f").value("bed_from", ""), summary(d / "a").value("bed_saved", "x")) << "the scene's own value restated";
    ASSERT_EQ(run("cache list", &out, env), 0);
    EXPECT_NE(out.find("2 beds"), std::string::npos) << out;
    // A bound below one bed: storing a new one removes the others (the new one stays).
    ASSERT_EQ(run("run " + kScene + " --bed-cache --out " + (d / "e").string() + kShort + " --set psd.sigma_over_mu=0.25", &out,
                  env + " HOPPERDEM_BED_CACHE_MAX_MB=0.01"),
              0)
        << out;
    ASSERT_EQ(run("cache list", &out, env), 0);
    EXPECT_NE(out.find("1 bed,"), std::string::npos) << out;
    EXPECT_NE(out.find("ci-small"), std::string::npos) << out;
    ASSERT_EQ(run("cache clear", &out, env), 0);
    EXPECT_NE(out.find("removed 1 cached bed"), std::string::npos) << out;
    ASSERT_EQ(run("cache list", &out, env), 0);
    EXPECT_NE(out.find("0 beds"), std::string::npos) << out;
}

// What is no settled bed, or no bed for this run, is refused with exit 2 and the fix; nothing runs.
TEST(Beds, BadBedsAreRefused) {
    const fs::path d = kDir / "bad";
    fs::remove_all(d);
    std::string out;
    EXPECT_EQ(run("run " + kScene + " --bed " + (d / "none.h5").string() + " --out " + (d / "x").string(), &out), 2);
    EXPECT_NE(out.find("no such file"), std::string::npos) << out;
    ASSERT_EQ(run("run " + kScene + " --out " + (d / "a").string() + kShort, &out), 0) << out;
    EXPECT_EQ(run("run " + kScene + " --bed " + (d / "a" / "checkpoint.h5").string() + " --out " + (d / "y").string(), &out), 2);
    EXPECT_NE(out.find("has discharged for"), std::string::npos) << out;
    EXPECT_FALSE(fs::exists(d / "y" / "summary.json"));
    const std::string spheres = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/two-spheres.toml";
    EXPECT_EQ(run("run " + spheres + " --save-bed " + (d / "s.h5").string() + " --out " + (d / "z").string(), &out), 2);
    EXPECT_NE(out.find("need a hopper scene"), std::string::npos) << out;
    EXPECT_EQ(run("run --resume " + (d / "a").string() + " --bed-cache", &out), 2);
    EXPECT_NE(out.find("--resume continues one"), std::string::npos) << out;
}

// The error-vs-time study's dt rungs discharge the reference's settled bed: the same count and
// bulk density in every rung, each run started from the bed the reference wrote.
TEST(Beds, StudyRungsDischargeTheReferenceBed) {
    const fs::path d = kDir / "study";
    fs::remove_all(d);
    std::string out;
    ASSERT_EQ(run("study error-vs-time " + kScene + " --out " + d.string() +
                      " --threads 1 --seeds 1 --groups dt --set discharge.max_time=0.4 --set output.vtk=false",
                  &out),
              0)
        << out;
    const auto ref = summary(d / "reference-seed1");
    ASSERT_FALSE(ref.empty()) << out;
    int rungs = 0;
    for (const auto& e : fs::directory_iterator(d)) {
        if (!e.is_directory() || e.path().filename().string().rfind("dt-", 0) != 0) continue;
        const auto s = summary(e.path());
        ++rungs;
        EXPECT_EQ(s.value("bed_from", ""), (d / "bed-seed1.h5").string()) << e.path();
        EXPECT_EQ(s.value("particles_filled", -1), ref.value("particles_filled", 0)) << e.path();
        EXPECT_EQ(s.value("bulk_density_kg_m3", -1.0), ref.value("bulk_density_kg_m3", 0.0)) << e.path();
    }
    EXPECT_EQ(rungs, 4) << "dt 1x, 2x, 4x and auto";
    std::ifstream csv(d / "ladder.csv");
    std::stringstream ss;
    ss << csv.rdbuf();
    EXPECT_NE(ss.str().find("dt 2x,dt,1,"), std::string::npos) << ss.str();
    EXPECT_EQ(ss.str().find("nan"), std::string::npos) << ss.str();
}

// The bed cache's key takes the overrides as they change the scene: the same scene by another
// list (an override restating the scene's value, an earlier value overridden, another order)
// is the same key, so that a refill back to a width already seen finds its bed (issue 20).
TEST(Beds, KeysOfTheSameSceneByOtherOverridesAgree) {
    const std::string text = hopper::io::read_text_file(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/watch.toml");
    ASSERT_FALSE(text.empty());
    auto key = [&](const std::vector<std::string>& sets) { return hopper::io::bed_key(text, hopper::canonical_sets(text, sets), 1); };
    const std::string plain = key({});
    EXPECT_EQ(key({"psd.sigma_over_mu=0.3"}), plain);                               // the scene's own value
    EXPECT_EQ(key({"psd.sigma_over_mu=0.5", "psd.sigma_over_mu=0.3"}), plain);      // back to it
    EXPECT_EQ(key({"output.vtk=false"}), plain);                                    // does not shape the bed
    EXPECT_NE(key({"psd.sigma_over_mu=0.5"}), plain);
    EXPECT_EQ(key({"psd.sigma_over_mu=0.5", "fill.bed_height=0.05"}), key({"fill.bed_height=0.05", "psd.sigma_over_mu=0.5"}));
    EXPECT_EQ(key({"psd.sigma_over_mu=0.50"}), key({"psd.sigma_over_mu=0.5"}));
}
