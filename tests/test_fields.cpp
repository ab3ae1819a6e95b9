// The field registry (hopper/fields.h): the snapshot fields are the six, the state
// fields cover every array of Particles (so a checkpoint misses none), and the render colour
// menu (app/render/snapshot.cpp) computes each colour from a registry field with its unit.
#include "hopper/fields.h"

#include "render/snapshot.h"

#include <gtest/gtest.h>

#include <set>
#include <sstream>

using hopper::Vec3;

TEST(Fields, SnapshotFieldsAreTheOutputSix) {
    std::vector<std::string> names;
    for (const auto* f : hopper::snapshot_fields()) names.emplace_back(f->name);
    EXPECT_EQ(names, (std::vector<std::string>{"position", "velocity", "angular_velocity", "diameter", "collision_force", "id"}));
    EXPECT_EQ(hopper::find_field("position")->unit, "m");
    EXPECT_EQ(hopper::find_field("velocity")->components, 3);
    EXPECT_EQ(hopper::find_field("no_such_field"), nullptr);
}

TEST(Fields, StateFieldsCoverEveryParticleArray) {
    hopper::Particles p;
    p.set_force_recording(true);
    p.add(Vec3(1, 2, 3), Vec3(4, 5, 6), Vec3(7, 8, 9), 0.004, 2500, 1, 42);
    p.f[0] = Vec3(10, 11, 12);
    p.t[0] = Vec3(13, 14, 15);
    p.force_sum[0] = 16;
    std::set<std::string> names;
    std::size_t state = 0;
    for (const auto& f : hopper::particle_fields()) {
        EXPECT_TRUE(names.insert(std::string(f.name)).second) << "duplicate " << f.name;
        if (!f.state) continue;
        ++state;
        EXPECT_NE(f.store, hopper::FieldStore::derived) << f.name;
        // The extractor reads the array the record names.
        double v[3] = {0, 0, 0};
        f.extract(p, 0, v);
        switch (f.store) {
            case hopper::FieldStore::vec3: EXPECT_EQ(Vec3(v[0], v[1], v[2]), (p.*f.vec3)[0]) << f.name; break;
            case hopper::FieldStore::real: EXPECT_EQ(v[0], (p.*f.real)[0]) << f.name; break;
            case hopper::FieldStore::u32: EXPECT_EQ(v[0], double((p.*f.u32)[0])) << f.name; break;
            case hopper::FieldStore::u16: EXPECT_EQ(v[0], double((p.*f.u16)[0])) << f.name; break;
            case hopper::FieldStore::derived: break;
        }
    }
    // x v w f t radius mass inertia inv_mass inv_inertia material id force_sum: Particles' 13 arrays.
    EXPECT_EQ(state, 13u);
}

TEST(Fields, ColourMenuIsCheckedAgainstTheRegistry) {
    std::stringstream ss(hopperapp::field_names());
    std::size_t n = 0;
    for (std::string name; std::getline(ss, name, ',');) {
        name.erase(0, name.find_first_not_of(' '));
        const auto cf = hopperapp::parse_field(name);
        ASSERT_TRUE(cf) << name;
        const auto& fi = hopperapp::field_info(*cf);
        const auto* src = hopper::find_field(fi.source ? fi.source : "");
        ASSERT_NE(src, nullptr) << name << " names no registry field";
        EXPECT_TRUE(src->snapshot) << name << ": its field is written to the output files too";
        // Displayed unit = the registry's SI unit times the scale.
        if (fi.scale == 1.0) EXPECT_EQ(std::string(fi.unit), std::string(src->unit)) << name;
        else {  // the diameter, shown in millimetres
            EXPECT_EQ(std::string(fi.unit), "mm") << name;
            EXPECT_EQ(std::string(src->unit), "m") << name;
            EXPECT_EQ(fi.scale, 1e3) << name;
        }
        ++n;
    }
    EXPECT_EQ(n, 6u);
    // The scalar colours equal the registry's values in displayed units.
    hopper::Particles p;
    p.set_force_recording(true);
    p.add(Vec3(0.03, 0.04, 0.1), Vec3(0.3, 0.4, -1.2), Vec3(1, 2, 2), 0.005, 2460, 0, 0);
    p.force_sum[0] = 0.7;
    double v[3];
    hopper::find_field("diameter")->extract(p, 0, v);
    EXPECT_FLOAT_EQ(hopperapp::field_value(hopperapp::ColourField::diameter, p.x[0], p.v[0], p.w[0], p.radius[0], 0.7), float(v[0] * 1e3));
    hopper::find_field("collision_force")->extract(p, 0, v);
    EXPECT_FLOAT_EQ(hopperapp::field_value(hopperapp::ColourField::force, p.x[0], p.v[0], p.w[0], p.radius[0], p.force_sum[0]), float(v[0]));
    hopper::find_field("velocity")->extract(p, 0, v);
    EXPECT_FLOAT_EQ(hopperapp::field_value(hopperapp::ColourField::speed, p.x[0], p.v[0], p.w[0], p.radius[0], 0), float(Vec3(v[0], v[1], v[2]).norm()));
    EXPECT_FLOAT_EQ(hopperapp::field_value(hopperapp::ColourField::radial_velocity, p.x[0], p.v[0], p.w[0], p.radius[0], 0), 0.5f);
}
