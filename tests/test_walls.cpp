// Walls: nothing passes through any kind of wall at 5 m/s (mesh walls included, at faces,
// edges and corners); an elastic frictionless collection keeps its energy; STL reading.
#include "fixture.h"

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

using namespace hoptest;
using hopper::Wall;

namespace {

const hopper::Material kSoft = material(1e8, 0.25, 2460);  // the seed's particles (Table 2)

Wall axi_wall(const std::string& type, double rho0, double h0, double rho1, double h1) {
    Wall w;
    w.kind = Wall::Kind::axi;
    w.name = type;
    w.type = type;
    w.axi.rho0 = rho0; w.axi.h0 = h0; w.axi.rho1 = rho1; w.axi.h1 = h1;
    return w;
}

// Writes a closed axis-aligned box [lo, hi] as a binary STL (12 triangles).
std::string write_box_stl(const Vec3& lo, const Vec3& hi) {
    const auto path = (std::filesystem::temp_directory_path() / "hopperdem_box_test.stl").string();
    std::vector<std::array<Vec3, 3>> tris;
    Vec3 c[8];
    for (int k = 0; k < 8; ++k) c[k] = Vec3(k & 1 ? hi.x() : lo.x(), k & 2 ? hi.y() : lo.y(), k & 4 ? hi.z() : lo.z());
    const int faces[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    for (auto& f : faces) {
        tris.push_back({c[f[0]], c[f[1]], c[f[2]]});
        tris.push_back({c[f[0]], c[f[2]], c[f[3]]});
    }
    std::ofstream o(path, std::ios::binary);
    char header[80] = {};
    o.write(header, 80);
    const std::uint32_t n = std::uint32_t(tris.size());
    o.write(reinterpret_cast<const char*>(&n), 4);
    for (auto& t : tris) {
        float rec[12] = {};
        for (int v = 0; v < 3; ++v)
            for (int a = 0; a < 3; ++a) rec[3 + 3 * v + a] = float(t[v][a]);
        o.write(reinterpret_cast<const char*>(rec), 48);
        const std::uint16_t attr = 0;
        o.write(reinterpret_cast<const char*>(&attr), 2);
    }
    return path;
}

// Throws particles from `starts` along `dirs` at 5 m/s and checks `inside` holds throughout.
template <class Inside>
void throw_at(std::vector<Wall> walls, const std::vector<Vec3>& starts, const std::vector<Vec3>& dirs,
              Inside inside, const char* what) {
    auto model = bare_model(kSoft, 1e-5);
    model.particle_wall = {0.9, 0.6, 0.05};
    model.walls = std::move(walls);
    hopper::Particles p;
    for (std::size_t k = 0; k < starts.size(); ++k)
        p.add(starts[k], 5.0 * dirs[k].normalized(), Vec3::Zero(), 0.005, kSoft.density, 0, std::uint32_t(k));
    hopper::Simulation sim(model, p);
    for (int s = 0; s < 3000; ++s) {
        ASSERT_EQ(sim.step(), hopper::StepStatus::ok) << what << ": " << sim.report().cause << " particle " << sim.report().particle << " step " << s;
        for (std::size_t i = 0; i < sim.particles().size(); ++i)
            ASSERT_TRUE(inside(sim.particles().x[i])) << what << ": particle " << i << " passed through at step " << s;
    }
    EXPECT_LT(sim.max_overlap_ratio(), 0.2) << what;
}

}  // namespace

TEST(Walls, NothingPassesThroughAnalyticWalls) {
    // Infinite plane z = 0, thrown down at several angles.
    throw_at({plane_wall(Vec3::Zero(), Vec3::UnitZ())}, {Vec3(0, 0, 0.01), Vec3(0.02, 0, 0.01), Vec3(0, 0.03, 0.005)},
             {Vec3(0, 0, -1), Vec3(1, 0, -1), Vec3(0, -0.3, -1)}, [](const Vec3& x) { return x.z() > 0; }, "plane");
    // Bounded plane (rect), hit in the middle and right at its edge from above.
    Wall rect;
    rect.kind = Wall::Kind::rect;
    rect.rect.half_u = 0.05;
    rect.rect.half_v = 0.05;
    throw_at({rect}, {Vec3(0, 0, 0.01), Vec3(0.049, 0, 0.01)}, {Vec3(0, 0, -1), Vec3(0, 0, -1)},
             [](const Vec3& x) { return x.z() > 0; }, "rect");
    // Annulus (a plane with a hole of 30 mm radius), hit on its solid part and on the hole's rim.
    throw_at({axi_wall("annulus", 0.03, 0, 0.12, 0)}, {Vec3(0.06, 0, 0.01), Vec3(0.031, 0, 0.01), Vec3(0, 0.0305, 0.01)},
             {Vec3(0, 0, -1), Vec3(0, 0, -1), Vec3(0, 0, -1)},
             [](const Vec3& x) { return x.z() > 0 || std::hypot(x.x(), x.y()) < 0.03; }, "annulus");
    // Inside of a cylinder (R = 0.12 m), thrown outwards.
    throw_at({axi_wall("cylinder", 0.12, -1, 0.12, 1)}, {Vec3(0.1, 0, 0), Vec3(0, -0.1, 0.01), Vec3(0.07, 0.07, 0)},
             {Vec3(1, 0, 0), Vec3(0.2, -1, 0.3), Vec3(1, 1, -1)},
             [](const Vec3& x) { return std::hypot(x.x(), x.y()) < 0.12; }, "cylinder");
    // Inside of the seed's cone (outlet radius 0.03 m, top radius 0.12 m, height 0.052 m),
    // thrown at the cone and at the outlet rim.
    const double zc = 0.052;
    auto in_cone = [&](const Vec3& x) {
        if (x.z() < 0 || x.z() > zc) return true;
        const double rw = 0.03 + (0.12 - 0.03) * x.z() / zc;
        return std::hypot(x.x(), x.y()) < rw;
    };
    throw_at({axi_wall("cone", 0.03, 0, 0.12, zc)}, {Vec3(0.05, 0, 0.03), Vec3(0, 0.05, 0.04), Vec3(0.02, 0, 0.005)},
             {Vec3(1, 0, -0.2), Vec3(0, 1, -1), Vec3(1, 0, -0.1)}, in_cone, "cone");
}

TEST(Walls, GateHoldsThenOpens) {
    auto model = bare_model(kSoft, 1e-5);
    model.gravity = Vec3(0, 0, -9.81);
    Wall gate = axi_wall("gate", 0, 0, 0.03, 0);
    gate.is_gate = true;
    gate.open_time = 0.05;
    model.walls = {gate};
    hopper::Particles p;
    model.particle_wall = {0.5, 0.6, 0.05};
    p.add(Vec3(0, 0, 0.004), Vec3::Zero(), Vec3::Zero(), 0.005, kSoft.density, 0, 0);
    hopper::Simulation sim(model, p);
    for (int s = 0; s < 10000; ++s) {
        sim.step();
        if (sim.time() < 0.05) {
            ASSERT_GT(sim.particles().x[0].z(), 0);
        }
    }
    EXPECT_LT(sim.particles().x[0].z(), 0) << "after open_time the particle falls through";
}

TEST(Walls, NothingPassesThroughMeshWalls) {
    const Vec3 lo(-0.05, -0.05, -0.05), hi(0.05, 0.05, 0.05);
    const auto path = write_box_stl(lo, hi);
    auto mesh = std::make_shared<hopper::TriMesh>();
    std::string err;
    ASSERT_TRUE(hopper::read_stl(path, 1.0, Vec3::Zero(), *mesh, err)) << err;
    EXPECT_EQ(mesh->triangle_count(), 12u);
    EXPECT_EQ(mesh->vertices().size(), 8u) << "duplicate vertices merged";
    Wall w;
    w.kind = Wall::Kind::mesh;
    w.name = "box";
    w.mesh = mesh;
    // Thrown at face centres, at a face diagonal (between two triangles), at edges and corners.
    std::vector<Vec3> starts, dirs;
    for (const Vec3& d : {Vec3(1, 0, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(1, 1, 0), Vec3(1, -1, 1),
                          Vec3(-1, -1, -1), Vec3(1, 0.999, 0.2), Vec3(0.3, 0.3, -1)}) {
        // Start radii differ so that no two starting spheres overlap.
        starts.push_back((0.01 + 0.003 * double(starts.size())) * d.normalized());
        dirs.push_back(d);
    }
    auto inside = [&](const Vec3& x) { return (x.array() > lo.array()).all() && (x.array() < hi.array()).all(); };
    throw_at({w}, starts, dirs, inside, "mesh box");
    std::filesystem::remove(path);
}

TEST(Walls, StlErrorsAreClear) {
    hopper::TriMesh m;
    std::string err;
    EXPECT_FALSE(hopper::read_stl("/nonexistent/file.stl", 1, Vec3::Zero(), m, err));
    EXPECT_NE(err.find("cannot open"), std::string::npos);
    const auto path = (std::filesystem::temp_directory_path() / "hopperdem_bad.stl").string();
    std::ofstream(path) << "not an stl";
    EXPECT_FALSE(hopper::read_stl(path, 1, Vec3::Zero(), m, err));
    EXPECT_NE(err.find("neither"), std::string::npos);
    std::ofstream(path) << "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid\n";
    EXPECT_TRUE(hopper::read_stl(path, 0.001, Vec3::Zero(), m, err)) << err;
    EXPECT_EQ(m.triangle_count(), 1u);
    EXPECT_DOUBLE_EQ(m.vertices()[1].x() + m.vertices()[2].x(), 0.001);
    std::filesystem::remove(path);
}

// e = 1 and no friction: the total energy (kinetic + potential + elastic) of a collection
// bouncing in a closed box under gravity stays within 0.1 % of its start over 0.3 s
// (hundreds of collisions). dt is 1/40 of the Hertz contact time, so velocity Verlet's
// energy error per collision is small; 0.1 % is the stated bound (measured: 3e-5).
TEST(Walls, ElasticCollectionConservesEnergy) {
    auto model = bare_model(kSoft, 5e-6);
    model.gravity = Vec3(0, 0, -9.81);
    const double L = 0.06;
    model.walls = {plane_wall(Vec3(0, 0, 0), Vec3::UnitZ()), plane_wall(Vec3(0, 0, L), -Vec3::UnitZ()),
                   plane_wall(Vec3(0, 0, 0), Vec3::UnitX()), plane_wall(Vec3(L, 0, 0), -Vec3::UnitX()),
                   plane_wall(Vec3(0, 0, 0), Vec3::UnitY()), plane_wall(Vec3(0, L, 0), -Vec3::UnitY())};
    std::mt19937_64 rng(5);
    std::uniform_real_distribution<double> u(-1, 1);
    hopper::Particles p;
    int k = 0;
    for (int ix = 0; ix < 6; ++ix)
        for (int iy = 0; iy < 6; ++iy)
            for (int iz = 0; iz < 6; ++iz) {
                const Vec3 x(0.005 + ix * 0.01, 0.005 + iy * 0.01, 0.005 + iz * 0.01);
                p.add(x, Vec3(u(rng), u(rng), u(rng)), Vec3::Zero(), 0.004 + 0.001 * (k % 3), kSoft.density, 0, std::uint32_t(k));
                ++k;
            }
    hopper::Simulation sim(model, p);
    const double e0 = sim.energies().total();
    const double scale = sim.energies().kinetic() + 9.81 * 0.03 * 216 * p.mass[0];
    double worst = 0;
    for (int s = 0; s < 60000; ++s) {
        ASSERT_EQ(sim.step(), hopper::StepStatus::ok);
        if (s % 1000 == 0) worst = std::max(worst, std::abs(sim.energies().total() - e0) / scale);
    }
    std::printf("[measured] elastic collection: worst relative energy drift %.3g over 0.3 s\n", worst);
    EXPECT_LT(worst, 1e-3);
    for (const auto& x : sim.particles().x) ASSERT_TRUE((x.array() > 0).all() && (x.array() < L).all());
}
