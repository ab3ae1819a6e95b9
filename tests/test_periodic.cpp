// Periodic boundaries: a contact across the boundary is found, its forces are equal and
// opposite, and a particle leaving one side enters at the other.
#include "fixture.h"
#include "hopper/run.h"
#include "hopper/scene.h"

#include <cmath>
#include <cstdlib>
#include <random>

using namespace hoptest;

TEST(Periodic, ContactAcrossBoundaryEqualAndOpposite) {
    for (int axis = 0; axis < 3; ++axis) {
        const auto glass = material(1e8, 0.25, 2460);
        auto model = bare_model(glass, 1e-6);
        model.particle_particle = {0.9, 0.5, 0.1};
        model.domain.lo = Vec3::Zero();
        model.domain.hi = Vec3(0.1, 0.1, 0.1);
        model.domain.periodic = {axis == 0, axis == 1, axis == 2};
        hopper::Particles p;
        Vec3 a = Vec3::Constant(0.05), b = a;
        a[axis] = 0.0024;   // 2.4 mm from the low side
        b[axis] = 0.0976;   // 2.4 mm from the high side: 4.8 mm apart through the boundary
        p.add(a, Vec3::Zero(), Vec3(1, 2, 3), 0.005, glass.density, 0, 0);
        p.add(b, Vec3(0, 0.01, 0), Vec3::Zero(), 0.005, glass.density, 0, 1);
        hopper::Simulation sim(model, p);
        const auto& q = sim.particles();
        ASSERT_EQ(sim.contacts(), 1u) << "axis " << axis;
        EXPECT_GT(q.f[0][axis], 0) << "pushed away from the boundary, into the box";
        EXPECT_LT(q.f[1][axis], 0);
        EXPECT_NEAR((q.f[0] + q.f[1]).norm(), 0.0, 1e-12 * q.f[0].norm());
        for (int s = 0; s < 10; ++s) sim.step();
        EXPECT_NEAR((q.f[0] + q.f[1]).norm(), 0.0, 1e-9 * q.f[0].norm());
    }
}

TEST(Periodic, ParticleWrapsAround) {
    const auto glass = material(1e8, 0.25, 2460);
    auto model = bare_model(glass, 1e-4);
    model.domain.lo = Vec3::Zero();
    model.domain.hi = Vec3(0.1, 0.1, 0.1);
    model.domain.periodic = {true, true, true};
    hopper::Particles p;
    p.add(Vec3(0.095, 0.05, 0.05), Vec3(1, 0, 0), Vec3::Zero(), 0.005, glass.density, 0, 0);
    hopper::Simulation sim(model, p);
    for (int s = 0; s < 200; ++s) sim.step();  // 20 mm at 1 m/s
    sim.invalidate_lists();
    sim.refresh_forces();
    EXPECT_NEAR(sim.particles().x[0].x(), 0.015, 1e-9);
}

// Issue 19's scene (tests/scenes/thin-periodic.toml): a periodic axis of 4 diameters, particles
// falling 17 cm onto a floor. The adaptive skin grows with their speed; the search handles a
// short axis (a cell seen at two images, the one in reach kept) and the shares are capped so
// that it never needs more than the length known at load: the run reaches its end.
TEST(Periodic, FourDiameterAxisRunsToItsEnd) {
    auto loaded = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/tests/scenes/thin-periodic.toml");
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded)) << std::get<hopper::SceneError>(loaded).message;
    auto made = hopper::make_run(std::get<hopper::Scene>(loaded), 1);
    ASSERT_TRUE(std::holds_alternative<hopper::RunSetup>(made)) << std::get<hopper::SceneError>(made).message;
    hopper::Run& run = *std::get<hopper::RunSetup>(made).run;
    hopper::StepStatus st = hopper::StepStatus::ok;
    while (st == hopper::StepStatus::ok && !run.finished()) st = run.advance();
    EXPECT_EQ(st, hopper::StepStatus::ok) << hopper::describe_stop(run.report());
    EXPECT_TRUE(run.finished());
    EXPECT_GT(run.sim().steps(), 40000u);
}

// Run::advance never throws: what is thrown below a step (here injected with
// HOPPER_FAULT_STEP) stops the run as a guard does, with the step and the cause; later calls
// do not step again.
TEST(Periodic, ExceptionBelowTheStepStopsTheRunAsFailed) {
    auto loaded = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/tests/scenes/thin-periodic.toml");
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded));
    setenv("HOPPER_FAULT_STEP", "1500", 1);
    auto made = hopper::make_run(std::get<hopper::Scene>(loaded), 1);
    unsetenv("HOPPER_FAULT_STEP");
    ASSERT_TRUE(std::holds_alternative<hopper::RunSetup>(made));
    hopper::Run& run = *std::get<hopper::RunSetup>(made).run;
    hopper::StepStatus st = hopper::StepStatus::ok;
    while (st == hopper::StepStatus::ok && !run.finished()) st = run.advance();
    ASSERT_EQ(st, hopper::StepStatus::failed);
    const hopper::StepReport& rep = run.report();
    EXPECT_EQ(rep.step, 1500u);
    EXPECT_NE(rep.cause.find("HOPPER_FAULT_STEP"), std::string::npos) << rep.cause;
    EXPECT_NE(hopper::describe_stop(rep).find("step 1500"), std::string::npos);
    EXPECT_EQ(run.advance(), hopper::StepStatus::failed);
    EXPECT_EQ(run.sim().steps(), 1500u);
}

namespace {

/// A slab of spheres (4.5 to 5 mm) periodic along y with length Ly, packed with small overlaps
/// (at most 0.3 % of a diameter, images included), with random velocities and spins; friction,
/// damping and rolling friction on. `copies` > 1 repeats it along y (length copies * Ly).
hopper::Simulation slab(double Ly, int copies, std::uint64_t seed, std::vector<std::uint32_t>* base_id = nullptr) {
    const auto glass = material(1e8, 0.25, 2460);
    auto model = bare_model(glass, 1e-6);
    model.particle_particle = {0.5, 0.6, 0.05};
    model.domain.lo = Vec3(0, 0, 0);
    model.domain.hi = Vec3(0.04, copies * Ly, 0.04);
    model.domain.periodic = {false, true, false};
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> U(0, 1);
    std::vector<Vec3> x, v, w;
    std::vector<double> d;
    // A random aggregate: each new sphere placed touching (0.2 % overlap) a random earlier one.
    for (int tries = 0; tries < 200000 && x.size() < 90; ++tries) {
        const double dc = 0.0045 + 0.0005 * U(rng);
        Vec3 c(0.02, 0.5 * Ly, 0.02);
        if (!x.empty()) {
            const std::size_t k = std::size_t(rng() % x.size());
            Vec3 u(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5);
            if (u.norm() < 1e-3) continue;
            c = x[k] + u.normalized() * (0.998 * 0.5 * (dc + d[k]));
            c.y() -= Ly * std::floor(c.y() / Ly);
            if (c.x() < 0 || c.x() > 0.04 || c.z() < 0 || c.z() > 0.04) continue;
        }
        bool ok = true;
        for (std::size_t k = 0; k < x.size() && ok; ++k) {
            Vec3 dx = c - x[k];
            dx.y() -= Ly * std::round(dx.y() / Ly);
            ok = dx.norm() > 0.997 * 0.5 * (dc + d[k]);
        }
        if (!ok) continue;
        x.push_back(c);
        d.push_back(dc);
        v.push_back(Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5) * 0.02);
        w.push_back(Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5) * 20.0);
    }
    hopper::Particles p;
    std::uint32_t id = 0;
    for (int c = 0; c < copies; ++c)
        for (std::size_t k = 0; k < x.size(); ++k) {
            p.add(x[k] + Vec3(0, c * Ly, 0), v[k], w[k], d[k], glass.density, 0, id++);
            if (base_id) base_id->push_back(std::uint32_t(k));
        }
    return hopper::Simulation(model, p);
}

}  // namespace

// A thin slab (2.5 of the largest diameters along its periodic axis) and the same slab
// replicated three times in a periodic box three times as long: the same contacts and the same
// forces on every particle and on each of its copies, at the start and after 150 and 300 steps
// of friction, damping and rolling (tolerance: the sums run in other orders, 1e-9 of the
// largest force).
TEST(Periodic, ThinSlabMatchesTheReplicatedBox) {
    const double Ly = 2.5 * 0.005;
    hopper::Simulation thin = slab(Ly, 1, 5);
    std::vector<std::uint32_t> base;
    hopper::Simulation wide = slab(Ly, 3, 5, &base);
    const std::size_t n = thin.particles().size();
    ASSERT_GT(n, 50u);
    ASSERT_EQ(wide.particles().size(), 3 * n);
    EXPECT_GT(thin.contacts(), n / 2) << "a packed slab";
    EXPECT_EQ(wide.contacts(), 3 * thin.contacts());
    const auto& a = thin.particles();
    const auto& b = wide.particles();
    double worst = 0;
    std::size_t contacts0 = thin.contacts();
    for (int stage = 0; stage < 3; ++stage) {
        for (int s = 0; s < (stage == 0 ? 0 : 150); ++s) {
            thin.step();
            wide.step();
        }
        EXPECT_EQ(wide.contacts(), 3 * thin.contacts()) << "after " << 150 * stage << " steps";
        std::vector<std::size_t> at(n);
        for (std::size_t i = 0; i < n; ++i) at[a.id[i]] = i;
        double fmax = 0;
        for (std::size_t i = 0; i < n; ++i) fmax = std::max(fmax, a.f[i].norm());
        ASSERT_GT(fmax, 0);
        for (std::size_t k = 0; k < b.size(); ++k) {
            const std::size_t i = at[base[b.id[k]]];
            worst = std::max(worst, (b.f[k] - a.f[i]).norm() / fmax);
            Vec3 dx = b.x[k] - a.x[i];
            dx.y() -= Ly * std::round(dx.y() / Ly);
            EXPECT_LT(dx.norm(), 1e-12) << "particle " << b.id[k] << " after " << 150 * stage << " steps";
        }
    }
    EXPECT_LT(worst, 1e-9);
    std::printf("[measured] thin slab (2.5 d) of %zu particles, %zu contacts at the start, %zu after 300 steps: largest force "
                "difference to the replicated box %.2e of the largest force\n",
                n, contacts0, thin.contacts(), worst);
}

// A thin slab with no external force conserves its momentum across the periodic boundary
// (every pair's forces equal and opposite, through whichever image it touches).
TEST(Periodic, ThinSlabConservesMomentum) {
    hopper::Simulation sim = slab(2.5 * 0.005, 1, 9);
    auto momentum = [&] {
        Vec3 P = Vec3::Zero();
        double scale = 0;
        const auto& p = sim.particles();
        for (std::size_t i = 0; i < p.size(); ++i) {
            P += p.v[i] / p.inv_mass[i];
            scale += p.v[i].norm() / p.inv_mass[i];
        }
        return std::make_pair(P, scale);
    };
    const auto [P0, s0] = momentum();
    for (int s = 0; s < 3000; ++s) sim.step();
    const auto [P1, s1] = momentum();
    EXPECT_LT((P1 - P0).norm(), 1e-12 * s0) << "momentum drift across the boundary";
    (void)s1;
}

// Below the length a periodic axis needs (two of the largest diameters plus the least skin
// share), one clear refusal at load, naming the axis, the length needed and the fix.
TEST(Periodic, AxisBelowTwoDiametersIsRefusedAtLoad) {
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/tests/scenes/thin-periodic.toml";
    auto loaded = hopper::load_scene(scene, {"domain.hi=[0.05, 0.0101, 0.5]"});
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(loaded)) << std::get<hopper::SceneError>(loaded).message;
    auto made = hopper::make_run(std::get<hopper::Scene>(loaded), 1);
    ASSERT_TRUE(std::holds_alternative<hopper::SceneError>(made));
    const std::string& msg = std::get<hopper::SceneError>(made).message;
    EXPECT_NE(msg.find("periodic length along y"), std::string::npos) << msg;
    EXPECT_NE(msg.find("Fix:"), std::string::npos) << msg;
    // 2.5 diameters (12.5 mm) is above it and runs.
    auto ok = hopper::load_scene(scene, {"domain.hi=[0.05, 0.0125, 0.5]", "simulation.end_time=0.01"});
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(ok));
    auto made2 = hopper::make_run(std::get<hopper::Scene>(ok), 1);
    ASSERT_TRUE(std::holds_alternative<hopper::RunSetup>(made2)) << std::get<hopper::SceneError>(made2).message;
}
