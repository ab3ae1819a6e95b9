// The energy ledger (Model::energy_ledger): what the contacts dissipate, against the energy the
// particles lose, in impacts with an analytic answer and in a raining box; its residual (the
// integrator's energy error) falls with dt; it changes no bit of the dynamics and survives a
// checkpoint.
#include "fixture.h"

#include "hopper/archive.h"
#include "hopper/contact_law.h"
#include "subprocess.h"

#include <nlohmann/json.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>

using namespace hoptest;
using hopper::Simulation;

namespace {

const hopper::Material kGlass = material(1e8, 0.25, 2460);  // the seed's particles

double contact_time(double r, double v) {
    const double m = kGlass.density * 4.0 / 3.0 * hopper::kPi * r * r * r;
    return hopper::hertz_contact_time(hopper::effective_youngs(kGlass, kGlass), r / 2, m / 2, v);
}

// Two equal spheres head-on at relative speed v, restitution e: the pair loses (1 - e^2) of its
// kinetic energy, all of it to the normal damping.
void check_head_on(double e, bool clamp, double steps_per_contact) {
    const double r = 0.0025, v = 1.0;
    auto model = bare_model(kGlass, contact_time(r, v) / steps_per_contact);
    model.particle_particle = {e, 0.0, 0.0};
    model.clamp_normal_force = clamp;
    model.energy_ledger = true;
    hopper::Particles p;
    p.add(Vec3(-r * 1.0001, 0, 0), Vec3(0.5 * v, 0, 0), Vec3::Zero(), 2 * r, kGlass.density, 0, 0);
    p.add(Vec3(r * 1.0001, 0, 0), Vec3(-0.5 * v, 0, 0), Vec3::Zero(), 2 * r, kGlass.density, 0, 1);
    Simulation sim(model, p);
    const double e0 = sim.energies().total();
    run_impact(sim, pair_overlap, 100000);
    const auto& led = sim.energy_ledger();
    const double lost = e0 - sim.energies().total();
    ASSERT_TRUE(led.on);
    EXPECT_GT(led.dissipated.normal, 0);
    EXPECT_EQ(led.dissipated.tangential, 0);
    EXPECT_EQ(led.dissipated.rolling, 0);
    // The kinetic energy lost is what the ledger says was dissipated: the residual is velocity
    // Verlet's energy error, second order in dt (measured 5.6e-4 to 7.0e-4 of the loss at 50
    // steps per contact, 8e-6 to 1e-5 at 400: 64 times less for 8 times the steps); the bounds
    // leave a factor of about 3 to 10 above it.
    const double tol = steps_per_contact >= 400 ? 1e-4 : 2e-3;
    EXPECT_NEAR(led.dissipated_total() / lost, 1.0, tol) << "e " << e << " clamp " << clamp;
    EXPECT_NEAR(led.residual(sim.energies()) / lost, 0.0, tol);
    std::printf("[measured] head-on e %.2f clamp %d, %g steps per contact: lost %.6g J, dissipated %.6g J, residual %.3g of it\n",
                e, int(clamp), steps_per_contact, lost, led.dissipated_total(), led.residual(sim.energies()) / lost);
}

/// A sphere thrown obliquely onto a plane wall with friction and rolling resistance, under
/// gravity: it bounces, slides, then rolls and slows (every part of the wall law dissipates).
Simulation oblique_on_wall(hopper::RollingModel roll, double dt) {
    const double r = 0.0025;
    auto model = bare_model(kGlass, dt);
    model.gravity = Vec3(0, 0, -9.81);
    model.particle_wall = {0.5, 0.3, 0.05};
    model.rolling_model = roll;
    model.energy_ledger = true;
    model.walls.push_back(plane_wall(Vec3::Zero(), Vec3::UnitZ()));
    hopper::Particles p;
    p.add(Vec3(0, 0, r * 1.001), Vec3(0.6, 0.2, -0.5), Vec3(0, 30, 0), 2 * r, kGlass.density, 0, 0);
    return Simulation(model, p);
}

}  // namespace

TEST(EnergyLedger, HeadOnImpactDissipatesWhatTheRestitutionTakes) {
    for (double e : {0.9, 0.5, 0.1})
        for (bool clamp : {false, true}) {
            check_head_on(e, clamp, 50);
            check_head_on(e, clamp, 400);
        }
}

TEST(EnergyLedger, ObliqueImpactThenRollingOnAWallBalances) {
    for (auto roll : {hopper::RollingModel::own_spin, hopper::RollingModel::relative, hopper::RollingModel::epsd}) {
        const double dt = contact_time(0.0025, 0.5) / 50;
        Simulation sim = oblique_on_wall(roll, dt);
        const double e0 = sim.energies().total();
        const int steps = int(0.05 / dt);  // 50 ms: bounces, sliding, rolling
        for (int s = 0; s < steps; ++s) ASSERT_EQ(sim.step(), hopper::StepStatus::ok);
        const auto& led = sim.energy_ledger();
        const double lost = e0 - sim.energies().total();
        EXPECT_GT(led.dissipated.normal, 0);
        EXPECT_GT(led.dissipated.tangential, 0);
        EXPECT_GT(led.dissipated.rolling, 0);
        // The stiffness change of the springs makes energy here (about 8 % of the loss): without
        // it in the ledger the residual would be 0.08. With it, 3e-4 to 4e-4 of the loss at 50
        // steps per normal contact; the bound is 1e-3.
        EXPECT_GT(led.dissipated.stiffness, 0);
        EXPECT_NEAR(led.residual(sim.energies()) / lost, 0.0, 1e-3) << rolling_model_name(roll);
        std::printf("[measured] oblique on a wall, %s: lost %.6g J; dissipated normal %.4g, tangential %.4g, rolling %.4g J; "
                    "made by the stiffness change %.3g J; residual %.3g of the loss\n",
                    rolling_model_name(roll), lost, led.dissipated.normal, led.dissipated.tangential, led.dissipated.rolling,
                    led.dissipated.stiffness, led.residual(sim.energies()) / lost);
    }
}

// The raining box (216 spheres, friction and rolling, walls, two threads): the residual falls
// as dt does.
TEST(EnergyLedger, ResidualOfARainingBoxFallsWithDt) {
    double res[3] = {0, 0, 0};
    const double dts[3] = {4e-6, 2e-6, 1e-6};
    for (int k = 0; k < 3; ++k) {
        hopper::Model model = bare_model(kGlass, dts[k]);
        model.rolling_model = hopper::RollingModel::own_spin;
        model.energy_ledger = true;
        hopper::Particles p = raining_box(model, 7);
        Simulation sim(model, p);
        const double e0 = sim.energies().total();
        const int steps = int(0.03 / dts[k] + 0.5);
        for (int s = 0; s < steps; ++s) ASSERT_EQ(sim.step(), hopper::StepStatus::ok);
        const auto& led = sim.energy_ledger();
        const double lost = e0 - sim.energies().total();
        res[k] = led.residual(sim.energies()) / lost;
        std::printf("[measured] raining box dt %.0e: lost %.5g J, dissipated %.5g J (normal %.3g, tangential %.3g, rolling %.3g), "
                    "made by the stiffness change %.3g J, residual %.3g of the loss\n",
                    dts[k], lost, led.dissipated_total(), led.dissipated.normal, led.dissipated.tangential, led.dissipated.rolling,
                    led.dissipated.stiffness, res[k]);
    }
    // Measured: -1.4e-3, -7.6e-4, -5.8e-4 of the loss (the stiffness change of the springs, 2 % of
    // it, accounted): bounded at 5e-3, and falling with dt.
    EXPECT_LT(std::abs(res[0]), 5e-3);
    EXPECT_LT(std::abs(res[1]), std::abs(res[0]));
    EXPECT_LT(std::abs(res[2]), std::abs(res[1]));
}

TEST(EnergyLedger, ChangesNoBitAndSurvivesACheckpoint) {
    hopper::Model model = bare_model(kGlass, 2e-6);
    model.rolling_model = hopper::RollingModel::own_spin;
    hopper::Particles p = raining_box(model, 3);
    hopper::Model with = model;
    with.energy_ledger = true;
    Simulation a(model, p), b(with, p);
    for (int s = 0; s < 3000; ++s) {
        ASSERT_EQ(a.step(), hopper::StepStatus::ok);
        ASSERT_EQ(b.step(), hopper::StepStatus::ok);
    }
    EXPECT_EQ(a.state_hash(), b.state_hash());
    EXPECT_FALSE(a.energy_ledger().on);
    EXPECT_EQ(a.energy_ledger().dissipated_total(), 0);
    // Resumed from a checkpoint, the ledger goes on to the same bits.
    hopper::Archive ar;
    b.save(ar);
    Simulation c(with, p);
    ASSERT_EQ(c.load(ar), "");
    for (int s = 0; s < 2000; ++s) {
        ASSERT_EQ(b.step(), hopper::StepStatus::ok);
        ASSERT_EQ(c.step(), hopper::StepStatus::ok);
    }
    EXPECT_EQ(b.state_hash(), c.state_hash());
    EXPECT_EQ(b.energy_ledger().dissipated.tangential, c.energy_ledger().dissipated.tangential);
    EXPECT_EQ(b.energy_ledger().dissipated.normal, c.energy_ledger().dissipated.normal);
    EXPECT_EQ(b.energy_ledger().total_at_mark, c.energy_ledger().total_at_mark);
    EXPECT_GT(b.energy_ledger().dissipated_total(), 0);
}

// End to end: a hopper run with the ledger reports the balance of its discharge in summary.json,
// from the opening.
TEST(EnergyLedger, HopperRunReportsTheBalanceOfItsDischarge) {
    const auto out = std::filesystem::temp_directory_path() / "hopperdem_ledger_run";
    std::filesystem::remove_all(out);
    const std::string scene = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    ASSERT_EQ(hoptest::run_hopperdem("run " + scene + " --out " + out.string() +
                                     " --quiet --threads 1 --set simulation.energy_ledger=true --set discharge.stop_fraction=0.3"
                                     " --set output.snapshots=false --set output.analyze=false"),
              0);
    std::ifstream in(out / "summary.json");
    const nlohmann::json j = nlohmann::json::parse(in);
    ASSERT_TRUE(j.contains("energy_balance"));
    const auto& b = j["energy_balance"];
    EXPECT_GT(b["from_s"].get<double>(), 0.1);  // the opening, after the fill (ci-small settles in about 0.28 s)
    EXPECT_GT(b["dissipated_J"].get<double>(), 0);
    EXPECT_GT(b["removed_J"].get<double>(), 0);
    // ci-small to empty at the seed's dt: -7.3e-4 of the dissipated (docs/accuracy.md); 5e-3 bounds it.
    EXPECT_LT(std::abs(b["residual_of_dissipated"].get<double>()), 5e-3);
    std::printf("[measured] ci-small, 30 %% out: dissipated %.4g J, removed %.4g J, residual %.3g of the dissipated\n",
                b["dissipated_J"].get<double>(), b["removed_J"].get<double>(), b["residual_of_dissipated"].get<double>());
}
