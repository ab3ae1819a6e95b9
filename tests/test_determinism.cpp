// Determinism: the same state hash after N steps for repeated runs at a fixed thread count;
// 1 and 2 threads agree within round-off.
#include "fixture.h"

#include <random>

using namespace hoptest;

namespace {

hopper::Simulation make_sim(int threads) {
    const auto m = material(1e8, 0.25, 2460);
    auto model = bare_model(m, 2e-5);
    model.gravity = Vec3(0, 0, -9.81);
    model.particle_particle = {0.9, 0.6, 0.01};
    model.particle_wall = {0.9, 0.6, 0.05};
    model.threads = threads;
    hopper::Wall cyl;
    cyl.kind = hopper::Wall::Kind::axi;
    cyl.axi.rho0 = cyl.axi.rho1 = 0.04;
    cyl.axi.h0 = 0;
    cyl.axi.h1 = 0.2;
    model.walls = {cyl, plane_wall(Vec3::Zero(), Vec3::UnitZ())};
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(0, 1);
    hopper::Particles p;
    std::uint32_t id = 0;
    for (int iz = 0; iz < 12; ++iz)
        for (int ix = -5; ix <= 5; ++ix)
            for (int iy = -5; iy <= 5; ++iy) {
                const Vec3 x(ix * 0.007, iy * 0.007, 0.005 + iz * 0.007);
                if (std::hypot(x.x(), x.y()) > 0.034) continue;
                p.add(x, Vec3(u(rng) - 0.5, u(rng) - 0.5, 0), Vec3::Zero(), 0.003 + 0.003 * u(rng), m.density, 0, id++);
            }
    return hopper::Simulation(model, p);
}

}  // namespace

TEST(Determinism, SameHashForRepeatedRuns) {
    for (int threads : {1, 2, 3}) {
        auto a = make_sim(threads);
        auto b = make_sim(threads);
        for (int s = 0; s < 5000; ++s) { a.step(); b.step(); }
        EXPECT_GT(a.contacts(), 50u);
        EXPECT_EQ(a.state_hash(), b.state_hash()) << threads << " threads";
    }
}

TEST(Determinism, OneAndTwoThreadsAgreeWithinRoundOff) {
    auto a = make_sim(1);
    auto b = make_sim(2);
    // Short enough that the granular chaos has not amplified round-off beyond 1e-9 m.
    for (int s = 0; s < 300; ++s) { a.step(); b.step(); }
    double worst = 0;
    for (std::size_t i = 0; i < a.particles().size(); ++i)
        worst = std::max(worst, (a.particles().x[i] - b.particles().x[i]).norm());
    EXPECT_LT(worst, 1e-9);
}
