// Scene files: every error names the key, its line, the value and the allowed range; --set is
// checked like the file; explicit particles and walls build.
#include "hopper/scene.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

using hopper::load_scene_text;

namespace {

std::string error_of(const std::string& text, const std::vector<std::string>& sets = {}) {
    auto r = load_scene_text(text, "test.toml", sets);
    if (auto e = std::get_if<hopper::SceneError>(&r)) return e->message;
    return "";
}

const char* kGood = R"(
[simulation]
dt = 5e-7
end_time = 0.01
[materials.glass]
youngs_modulus = 4.8e10
density = 2800
[walls.floor]
type = "plane"
[walls.outlet]
type = "annulus"
inner_radius = 0.03
radius = 0.12
outlet = true
[[particles]]
position = [0, 0, 0.01]
diameter = 0.005
)";

}  // namespace

TEST(Scene, GoodSceneBuilds) {
    auto r = load_scene_text(kGood, "test.toml");
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(r)) << std::get<hopper::SceneError>(r).message;
    hopper::Model m;
    hopper::Particles p;
    ASSERT_FALSE(hopper::build_model(std::get<hopper::Scene>(r), m, p).has_value());
    EXPECT_EQ(p.size(), 1u);
    EXPECT_EQ(m.walls.size(), 2u);
    EXPECT_DOUBLE_EQ(m.materials[0].youngs_modulus, 4.8e10);
    EXPECT_DOUBLE_EQ(m.dt, 5e-7);
}

TEST(Scene, UnknownKeySuggestsNearest) {
    const auto msg = error_of("[simulation]\nend_tme = 1\n");
    EXPECT_NE(msg.find("test.toml:2"), std::string::npos) << msg;
    EXPECT_NE(msg.find("unknown key 'simulation.end_tme'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("simulation.end_time"), std::string::npos) << msg;
    const auto m2 = error_of("[materials.glass]\ndensty = 1\n");
    EXPECT_NE(m2.find("materials.glass.density"), std::string::npos) << m2;
}

TEST(Scene, WrongTypeAndOutOfRange) {
    auto msg = error_of("[simulation]\n\nend_time = \"long\"\n");
    EXPECT_NE(msg.find("test.toml:3"), std::string::npos) << msg;
    EXPECT_NE(msg.find("simulation.end_time"), std::string::npos) << msg;
    EXPECT_NE(msg.find("[0, 10000]"), std::string::npos) << msg;
    msg = error_of("[contact.particle_wall]\nrestitution = 1.5\n");
    EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;
    EXPECT_NE(msg.find("(0, 1]"), std::string::npos) << msg;
    msg = error_of("[materials.a]\npoisson_ratio = 0.7\n");
    EXPECT_NE(msg.find("materials.a.poisson_ratio"), std::string::npos) << msg;
    msg = error_of("[walls.w]\ntype = \"sphere\"\n");
    EXPECT_NE(msg.find("one of"), std::string::npos) << msg;
    msg = error_of("[walls.w]\ntype = \"plane\"\nradius = 0.1\n");
    EXPECT_NE(msg.find("does not apply"), std::string::npos) << msg;
    msg = error_of("[walls.w]\ntype = \"cone\"\nr_bottom = 0.03\n");
    EXPECT_NE(msg.find("needs key 'walls.w.r_top'"), std::string::npos) << msg;
    msg = error_of("[simulation\n");
    EXPECT_NE(msg.find("syntax error"), std::string::npos) << msg;
}

TEST(Scene, SetOverridesAreChecked) {
    auto r = load_scene_text(kGood, "test.toml", {"simulation.end_time=0.5", "materials.glass.density=2500",
                                                   "particles.0.diameter=0.004", "contact.particle_particle.friction=0"});
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(r)) << std::get<hopper::SceneError>(r).message;
    const auto& s = std::get<hopper::Scene>(r);
    EXPECT_DOUBLE_EQ(s.end_time, 0.5);
    EXPECT_DOUBLE_EQ(s.materials.at("glass").density, 2500);
    EXPECT_DOUBLE_EQ(s.particles[0].diameter, 0.004);
    auto msg = error_of(kGood, {"simulation.dt=-1"});
    EXPECT_NE(msg.find("--set simulation.dt"), std::string::npos) << msg;
    EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;
    msg = error_of(kGood, {"simulation.ent_time=1"});
    EXPECT_NE(msg.find("simulation.end_time"), std::string::npos) << msg;
    msg = error_of(kGood, {"particles.5.diameter=0.004"});
    EXPECT_NE(msg.find("index 5 does not exist"), std::string::npos) << msg;
    msg = error_of(kGood, {"novalue"});
    EXPECT_NE(msg.find("key=value"), std::string::npos) << msg;
}

TEST(Scene, TimeStepTooLargeIsRefusedWithTheSafeValue) {
    auto r = load_scene_text(kGood, "test.toml", {"simulation.dt=1e-4"});
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(r));
    hopper::Model m;
    hopper::Particles p;
    auto err = hopper::build_model(std::get<hopper::Scene>(r), m, p);
    ASSERT_TRUE(err.has_value());
    EXPECT_NE(err->message.find("Rayleigh time"), std::string::npos) << err->message;
    EXPECT_NE(err->message.find("Fix: set simulation.dt"), std::string::npos) << err->message;
    r = load_scene_text(kGood, "test.toml", {"simulation.dt=\"auto\""});
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(r)) << std::get<hopper::SceneError>(r).message;
    ASSERT_FALSE(hopper::build_model(std::get<hopper::Scene>(r), m, p).has_value());
    EXPECT_GT(m.dt, 1e-8);
    EXPECT_LT(m.dt, 1e-5);
}

TEST(Scene, MissingFile) {
    auto r = hopper::load_scene("/no/such/scene.toml");
    ASSERT_TRUE(std::holds_alternative<hopper::SceneError>(r));
    EXPECT_NE(std::get<hopper::SceneError>(r).message.find("cannot open scene file"), std::string::npos);
}

TEST(Scene, EveryKeyIsDocumented) {
    // docs/scene-format.md carries the generated key table: it must list every record.
    const char* src = HOPPER_SOURCE_DIR;
    std::ifstream in(std::string(src) + "/docs/scene-format.md");
    ASSERT_TRUE(in) << "docs/scene-format.md missing";
    std::stringstream ss;
    ss << in.rdbuf();
    for (const auto& spec : hopper::param_specs())
        EXPECT_NE(ss.str().find("`" + spec.key + "`"), std::string::npos) << spec.key << " is not in docs/scene-format.md";
}
