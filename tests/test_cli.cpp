// The command line end to end: `hopperdem run` on the two-sphere scene reproduces the Hertz
// contact duration within 1 %; bad input exits 2 with one clear line and writes nothing.
#include "hopper/contact_law.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace fs = std::filesystem;

namespace {


int run(const std::string& args, std::string* output = nullptr) {
    const auto log = fs::temp_directory_path() / "hopperdem_cli_test.log";
    const int rc = std::system((std::string(HOPPERDEM_BIN) + " " + args + " > " + log.string() + " 2>&1").c_str());
    if (output) {
        std::ifstream in(log);
        std::stringstream ss;
        ss << in.rdbuf();
        *output = ss.str();
    }
    return WEXITSTATUS(rc);
}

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
