// Stiff and extreme cases (issue 7): each either runs stably with physically bounded results or
// is refused with a clear message; never a silent blow-up.
#include "fixture.h"

#include "hopper/contact_law.h"
#include "hopper/hopper.h"
#include "hopper/scene.h"

#include <cmath>
#include <cstdio>
#include <random>

using namespace hoptest;

namespace {

const hopper::Material kSeed = material(1e8, 0.25, 2460);   // Table 2
const hopper::Material kGlass70 = material(7e10, 0.25, 2460);  // real glass

// Rebound speed ratio of a head-on sphere-wall impact at speed v.
double wall_rebound(const hopper::Material& m, double e, double v, double dt) {
    auto model = bare_model(m, dt);
    model.particle_wall = {e, 0.0, 0.0};
    model.walls.push_back(plane_wall(Vec3::Zero(), Vec3::UnitZ()));
    hopper::Particles p;
    p.add(Vec3(0, 0, 0.0025 + 1e-6), Vec3(0, 0, -v), Vec3::Zero(), 0.005, m.density, 0, 0);
    hopper::Simulation sim(model, p);
    for (int s = 0; s < 200000 && !(sim.particles().x[0].z() > 0.0026 && sim.particles().v[0].z() > 0); ++s)
        EXPECT_EQ(sim.step(), hopper::StepStatus::ok);
    return sim.particles().v[0].z() / v;
}

// A box of spheres settled under gravity: returns the simulation after `t` seconds.
std::unique_ptr<hopper::Simulation> settled_box(const hopper::Interaction& pp, const hopper::Interaction& pw, double t,
                                                double dt = 2e-5, int threads = 2) {
    auto model = bare_model(kSeed, dt);
    model.gravity = Vec3(0, 0, -9.81);
    model.particle_particle = pp;
    model.particle_wall = pw;
    model.threads = threads;
    const double L = 0.05;
    model.walls = {plane_wall(Vec3(0, 0, 0), Vec3::UnitZ()), plane_wall(Vec3(0, 0, 0), Vec3::UnitX()),
                   plane_wall(Vec3(L, 0, 0), -Vec3::UnitX()), plane_wall(Vec3(0, 0, 0), Vec3::UnitY()),
                   plane_wall(Vec3(0, L, 0), -Vec3::UnitY())};
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-1, 1);
    hopper::Particles p;
    std::uint32_t id = 0;
    for (int iz = 0; iz < 8; ++iz)
        for (int ix = 0; ix < 8; ++ix)
            for (int iy = 0; iy < 8; ++iy)
                p.add(Vec3(0.0035 + ix * 0.006, 0.0035 + iy * 0.006, 0.0035 + iz * 0.006), Vec3(u(rng), u(rng), 0) * 0.1,
                      Vec3::Zero(), 0.005 + 0.0005 * u(rng), kSeed.density, 0, id++);
    auto sim = std::make_unique<hopper::Simulation>(model, p);
    for (int s = 0; s < int(t / dt); ++s) EXPECT_EQ(sim->step(), hopper::StepStatus::ok);
    return sim;
}

double kinetic_per_particle(const hopper::Simulation& sim) {
    return sim.energies().kinetic() / double(sim.particles().size());
}

std::string scene_error(const std::string& text, const std::vector<std::string>& sets = {}) {
    auto r = hopper::load_scene_text(text, "stiff.toml", sets);
    if (auto e = std::get_if<hopper::SceneError>(&r)) return e->message;
    hopper::Model m;
    hopper::Particles p;
    auto err = hopper::build_model(std::get<hopper::Scene>(r), m, p);
    return err ? err->message : "";
}

}  // namespace

// Y = 70 GPa at the seed's dt: refused with the safe dt; "auto" reduces it; at that dt it runs.
TEST(Stability, StiffGlassRefusedAtSeedDtAndRunsAtSafeDt) {
    const char* scene = R"(
[simulation]
dt = 2e-5
gravity = [0, 0, 0]
[materials.glass]
youngs_modulus = 7e10
density = 2460
[[particles]]
position = [0, 0, 0.0026]
velocity = [0, 0, -1]
diameter = 0.005
)";
    const auto msg = scene_error(scene);
    EXPECT_NE(msg.find("too large for the particles present"), std::string::npos) << msg;
    EXPECT_NE(msg.find("Fix: set simulation.dt = "), std::string::npos) << msg;
    auto r = hopper::load_scene_text(scene, "stiff.toml", {"simulation.dt=\"auto\""});
    hopper::Model m;
    hopper::Particles p;
    ASSERT_FALSE(hopper::build_model(std::get<hopper::Scene>(r), m, p).has_value());
    EXPECT_LT(m.dt, 2e-6);
    // At that dt a 5 m/s wall impact of real glass rebounds at the set restitution.
    EXPECT_NEAR(wall_rebound(kGlass70, 0.9, 5.0, m.dt), 0.9, 0.02 * 0.9);
}

// Extreme restitutions measured within 2 %.
TEST(Stability, ExtremeRestitution) {
    for (double e : {0.01, 0.999}) {
        const double tc = hopper::hertz_contact_time(hopper::effective_youngs(kSeed, kSeed), 0.0025,
                                                     kSeed.density * 4.0 / 3.0 * hopper::kPi * std::pow(0.0025, 3), 1.0);
        // The damped contact of e = 0.01 is short: resolve it finely.
        const double got = wall_rebound(kSeed, e, 1.0, tc / (e < 0.1 ? 5000 : 500));
        std::printf("[measured] restitution set %.3f measured %.5f\n", e, got);
        EXPECT_NEAR(got, e, 0.02 * e);
    }
}

// Friction extremes: mu_s = 0 and 1, mu_r = 0 and 0.5: a settling box stays bounded and comes
// to rest (no creep, no rolling-friction chatter).
TEST(Stability, FrictionExtremesSettle) {
    struct Case { double mus, mur; };
    for (auto c : {Case{0.0, 0.0}, Case{1.0, 0.0}, Case{0.6, 0.5}, Case{1.0, 0.5}}) {
        auto sim = settled_box({0.5, c.mus, c.mur}, {0.5, c.mus, c.mur}, 0.6);
        const double ke = kinetic_per_particle(*sim);
        std::printf("[measured] mu_s %.1f mu_r %.1f: kinetic energy per particle after 0.6 s %.3g J, max overlap %.4f\n", c.mus,
                    c.mur, ke, sim->max_overlap_ratio());
        EXPECT_LT(sim->max_overlap_ratio(), 0.05);
        // Frictionless spheres keep rattling longer; bounded well below 1 mm/s per particle.
        EXPECT_LT(ke, c.mus == 0 ? 1e-8 : 1e-9);
        for (const auto& x : sim->particles().x) ASSERT_TRUE(x.z() > 0 && x.z() < 0.1);
    }
}

// A bed at rest for 2 s: the kinetic energy decays and stays near zero.
TEST(Stability, BedAtRestStaysAtRest) {
    auto sim = settled_box({0.99, 0.6, 0.01}, {0.99, 0.6, 0.05}, 1.5);
    // Kinetic energy per particle every 0.25 s over 2 s more.
    std::vector<double> ke;
    for (int s = 1; s <= int(2.0 / 2e-5); ++s) {
        ASSERT_EQ(sim->step(), hopper::StepStatus::ok);
        if (s % 12500 == 0) ke.push_back(kinetic_per_particle(*sim));
    }
    for (std::size_t k = 0; k < ke.size(); ++k) std::printf("[measured] bed at rest, t = %.2f s: kinetic energy per particle %.3g J\n", 1.75 + 0.25 * k, ke[k]);
    // It decays and stays near zero over the last second: 1e-13 J per particle is a speed of
    // 35 um/s for a 5 mm sphere. The bed is a marginal packing and its path depends on
    // round-off (the summation order: thread count, which particle of a pair owns it, the
    // compiler's fusing in the kernel): one realisation in the eight tried (adaptive skin, two
    // threads) has a rattler slip at t = 3.00 s (1.0e-11 J per particle, back to 2.5e-16 J at
    // 3.25 s), others keep 1.7e-11 J at 1.75 s; the sanitizer build of session 17's wall stage
    // is at 2.5e-12 J at 1.75 s and slips at 2.00 s (2.1e-11 J, 1.8e-13 J at 2.25 s). A slip
    // that dies within one sample is physics; creep (an integrator gaining energy) rises from
    // sample to sample. So at most one isolated sample may exceed the first, at most one
    // isolated sample over the last second may exceed 1e-13 J, and the last one may not.
    int rises = 0;
    for (std::size_t k = 1; k < ke.size(); ++k)
        if (ke[k] >= ke[0]) {
            ++rises;
            if (k > 1) { EXPECT_FALSE(ke[k - 1] >= ke[0]) << "two samples in a row above the first at " << k; }
        }
    EXPECT_LE(rises, 1);
    int above = 0;
    for (std::size_t k = ke.size() / 2; k < ke.size(); ++k) {
        above += ke[k] >= 1e-13;
        if (k > ke.size() / 2) { EXPECT_FALSE(ke[k] >= 1e-13 && ke[k - 1] >= 1e-13) << "two samples in a row at " << k; }
    }
    EXPECT_LE(above, 1);
    EXPECT_LT(ke.back(), 1e-13);
}

// Impacts at 10 m/s on a wall and on a packed bed: nothing passes through, overlaps bounded.
TEST(Stability, TenMetresPerSecondImpacts) {
    const double e_wall = wall_rebound(kSeed, 0.99, 10.0, 1e-5);
    EXPECT_NEAR(e_wall, 0.99, 0.03);
    auto sim = settled_box({0.9, 0.6, 0.01}, {0.9, 0.6, 0.05}, 0.3, 1e-5);
    auto& p = sim->mutable_particles();
    p.add(Vec3(0.025, 0.025, 0.08), Vec3(0, 0, -10), Vec3::Zero(), 0.005, kSeed.density, 0, 9999);
    sim->refresh_forces();
    double max_ov = 0;
    for (int s = 0; s < 3000; ++s) {
        ASSERT_EQ(sim->step(), hopper::StepStatus::ok) << sim->report().cause;
        max_ov = std::max(max_ov, sim->max_overlap_ratio());
    }
    std::printf("[measured] 10 m/s onto a packed bed: largest overlap %.3f of the smaller radius\n", max_ov);
    EXPECT_LT(max_ov, 0.35);
    for (const auto& x : sim->particles().x) ASSERT_GT(x.z(), 0.0) << "nothing goes through the floor";
}

// Elastic collisions: the energy error of velocity Verlet shrinks as dt^2.
TEST(Stability, EnergyErrorConvergesAtSecondOrder) {
    std::vector<double> dts, errs;
    for (double steps_per_contact : {10.0, 20.0, 40.0, 80.0}) {
        const double v = 1.0;
        const double m = kSeed.density * 4.0 / 3.0 * hopper::kPi * std::pow(0.0025, 3);
        const double tc = hopper::hertz_contact_time(hopper::effective_youngs(kSeed, kSeed), 0.00125, 0.5 * m, 2 * v);
        const double dt = tc / steps_per_contact;
        auto model = bare_model(kSeed, dt);
        hopper::Particles p;
        p.add(Vec3(-0.0025 - 0.37 * dt * v, 0, 0), Vec3(v, 0, 0), Vec3::Zero(), 0.005, kSeed.density, 0, 0);
        p.add(Vec3(0.0025 + 0.37 * dt * v, 0, 0), Vec3(-v, 0, 0), Vec3::Zero(), 0.005, kSeed.density, 0, 1);
        hopper::Simulation sim(model, p);
        const double e0 = sim.energies().total();
        for (int s = 0; s < int(3 * steps_per_contact); ++s) sim.step();
        ASSERT_LT(sim.contacts(), 1u);
        dts.push_back(dt);
        errs.push_back(std::abs(sim.energies().total() - e0) / e0);
    }
    const double order = std::log(errs.front() / errs.back()) / std::log(dts.front() / dts.back());
    for (std::size_t k = 0; k < dts.size(); ++k) std::printf("[measured] elastic collision dt %.3g s: energy error %.3g\n", dts[k], errs[k]);
    std::printf("[measured] observed order %.2f\n", order);
    // Velocity Verlet is second order; with the Hertz law the observed order is a little above
    // two (Danby, Shrimpton & Palmer 2013, Comput. Chem. Eng. 58:211).
    EXPECT_GT(order, 1.8);
    EXPECT_LT(order, 3.2);
}

// Wide PSDs in a hopper (sigma/mu = 0.7 with size ratios of 10 and 20; 1.0 with 30, since no
// lognormal of mean 5 mm truncated to a ratio of 20 is that wide, which is refused clearly): the
// smallest particles neither tunnel through the walls nor fly off, during filling and discharge.
TEST(Stability, WidePsdSmallestParticlesStayIn) {
    {
        auto r = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml",
                                    {"psd.sigma_over_mu=1.0", "psd.d_min=0.0015", "psd.d_max=0.03"});
        ASSERT_TRUE(std::holds_alternative<hopper::SceneError>(r));
        EXPECT_NE(std::get<hopper::SceneError>(r).message.find("widen the truncation bounds"), std::string::npos);
    }
    struct Case { double cv, dmin, dmax; };
    for (auto c : {Case{0.7, 0.002, 0.02}, Case{0.7, 0.001, 0.02}, Case{1.0, 0.0015, 0.045}}) {
        auto r = hopper::load_scene(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml",
                                    {"hopper.cylinder_diameter=0.12", "hopper.outlet_diameter=0.06", "fill.bed_height=0",
                                     "fill.count=1500", "psd.sigma_over_mu=" + std::to_string(c.cv),
                                     "psd.d_min=" + std::to_string(c.dmin), "psd.d_max=" + std::to_string(c.dmax),
                                     "discharge.max_time=0.3",
                                     // e = 0.99: large particles landing splash small ones high up
                                     "hopper.cylinder_top=1.0"});
        ASSERT_TRUE(std::holds_alternative<hopper::Scene>(r)) << std::get<hopper::SceneError>(r).message;
        auto scene = std::get<hopper::Scene>(r);
        hopper::Model model;
        hopper::Particles none;
        ASSERT_FALSE(hopper::build_model(scene, model, none).has_value());
        model.threads = 2;
        hopper::HopperRun run(model, scene.hopper, scene.psd, scene.fill, scene.discharge, 5);
        hopper::TimeStepInfo info;
        ASSERT_FALSE(hopper::check_time_step(scene, model.materials, run.sim().particles(), info).has_value());
        run.sim().set_dt(info.dt);
        double max_ov = 0;
        while (run.phase() != hopper::HopperRun::Phase::done) {
            ASSERT_EQ(run.advance(), hopper::StepStatus::ok) << run.report().cause;
            max_ov = std::max(max_ov, run.sim().max_overlap_ratio());
        }
        const auto res = run.results();
        std::printf("[measured] sigma/mu %.1f (sizes %.2f-%.1f mm): %zu particles, dt %.3g s, largest overlap %.3f, lost %zu\n", c.cv,
                    c.dmin * 1e3, c.dmax * 1e3, res.particles_filled, info.dt, max_ov, res.particles_lost);
        EXPECT_EQ(res.particles_lost, 0u);
        // Bounded by the overlap guard (0.35 of the smaller radius): a 45 mm sphere landing on a
        // 1.5 mm one at Y = 0.1 GPa presses it to about 0.3.
        EXPECT_LT(max_ov, 0.35);
        for (const auto& v : run.sim().particles().v) ASSERT_LT(v.norm(), 5.0) << "nothing flies off";
    }
}

// Initial overlaps of 20 % of the radius (a bad fill): refused with a clear message.
TEST(Stability, BadInitialOverlapRefused) {
    const char* scene = R"(
[simulation]
dt = 1e-6
[materials.glass]
density = 2460
[[particles]]
position = [0, 0, 0]
diameter = 0.005
[[particles]]
position = [0.0045, 0, 0]
diameter = 0.005
)";
    auto r = hopper::load_scene_text(scene, "bad.toml");
    ASSERT_TRUE(std::holds_alternative<hopper::Scene>(r));
    const auto& sc = std::get<hopper::Scene>(r);
    hopper::Model m;
    hopper::Particles p;
    ASSERT_FALSE(hopper::build_model(sc, m, p).has_value());
    hopper::Simulation sim(m, p);
    auto err = hopper::check_initial_overlap(sc, sim);
    ASSERT_TRUE(err.has_value());
    EXPECT_NE(err->message.find("overlaps by 20"), std::string::npos) << err->message;
    EXPECT_NE(err->message.find("Fix:"), std::string::npos);
}

// The overlap guard stops a run and names the particle, the cause and a remedy.
TEST(Stability, OverlapGuardStopsWithReport) {
    auto model = bare_model(kSeed, 1e-5);
    model.max_overlap_ratio = 0.05;
    model.walls.push_back(plane_wall(Vec3::Zero(), Vec3::UnitZ()));
    hopper::Particles p;
    p.add(Vec3(0, 0, 0.0026), Vec3(0, 0, -10), Vec3::Zero(), 0.005, kSeed.density, 0, 42);
    hopper::Simulation sim(model, p);
    hopper::StepStatus st = hopper::StepStatus::ok;
    for (int s = 0; s < 1000 && st == hopper::StepStatus::ok; ++s) st = sim.step();
    EXPECT_EQ(st, hopper::StepStatus::overlap_too_large);
    EXPECT_EQ(sim.report().particle, 42u);
    EXPECT_NE(sim.report().cause.find("overlap"), std::string::npos);
    EXPECT_FALSE(sim.report().remedy.empty());
}

// A resting 4 x 4 column of seed spheres on a plane, e = 0.9, mu_s = 0.5.
hopper::Simulation resting_column(double dt, double max_overlap) {
    auto model = bare_model(kSeed, dt);
    model.gravity = Vec3(0, 0, -9.81);
    model.particle_particle = {0.9, 0.5, 0.0};
    model.particle_wall = {0.9, 0.5, 0.0};
    model.max_overlap_ratio = max_overlap;
    model.energy_check_every = 20;
    model.walls = {plane_wall(Vec3::Zero(), Vec3::UnitZ())};
    hopper::Particles p;
    std::uint32_t id = 0;
    for (int iz = 0; iz < 4; ++iz)
        for (int ix = 0; ix < 4; ++ix)
            p.add(Vec3(ix * 0.00499, 0, 0.00249 + iz * 0.00499), Vec3::Zero(), Vec3::Zero(), 0.005, kSeed.density, 0, id++);
    return hopper::Simulation(model, p);
}

// The energy guard: contacts with e <= 1 only dissipate, so a total energy that rises (here:
// a resting column of seed spheres integrated at several times the critical time step, with the
// overlap guard off to leave it to this one) stops the run with the cause and a remedy, before
// anything turns non-finite. The same column at the seed's dt never trips it (every step of the
// other tests here runs with it on, at its default cadence).
TEST(Stability, EnergyGuardStopsAnUnstableTimeStep) {
    for (double dt : {1.2e-4, 2.5e-4}) {  // 1.8 and 3.7 times the Rayleigh time (6.7e-5 s)
        hopper::Simulation sim = resting_column(dt, 0.0);  // overlap guard off: the energy guard alone
        hopper::StepStatus st = hopper::StepStatus::ok;
        int s = 0;
        for (; s < 200000 && st == hopper::StepStatus::ok; ++s) st = sim.step();
        std::printf("EnergyGuard: dt %.2g s: %s after %d steps: %s\n", dt, st == hopper::StepStatus::energy_rising ? "stopped" : "not stopped", s,
                    sim.report().cause.c_str());
        EXPECT_EQ(st, hopper::StepStatus::energy_rising) << "dt " << dt;
        EXPECT_NE(sim.report().cause.find("total energy rose"), std::string::npos);
        EXPECT_NE(sim.report().remedy.find("simulation.dt"), std::string::npos);
    }
    // The seed's dt: 0.5 s of the same column, no trip.
    hopper::Simulation sim = resting_column(2e-5, 0.35);
    for (int s = 0; s < 25000; ++s) ASSERT_EQ(sim.step(), hopper::StepStatus::ok) << sim.report().cause;
}
