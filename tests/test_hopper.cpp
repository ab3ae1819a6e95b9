// The hopper scenario on ci-small.toml: fill without overlaps, a settled bed, a discharge in
// which every particle is accounted for, and a steady rate.
#include "hopper/archive.h"
#include "hopper/hopper.h"
#include "hopper/scene.h"

#include <gtest/gtest.h>

#include <cmath>

using namespace hopper;

namespace {

struct Loaded {
    Scene scene;
    Model model;
};

Loaded load_ci_small(const std::vector<std::string>& sets = {}) {
    auto r = load_scene(std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml", sets);
    EXPECT_TRUE(std::holds_alternative<Scene>(r));
    Loaded l{std::get<Scene>(r), {}};
    Particles none;
    EXPECT_FALSE(build_model(l.scene, l.model, none).has_value());
    l.model.threads = 2;
    return l;
}

std::unique_ptr<HopperRun> make_run(Loaded& l) {
    auto run = std::make_unique<HopperRun>(l.model, l.scene.hopper, l.scene.psd, l.scene.fill, l.scene.discharge,
                                           std::uint64_t(l.scene.seed));
    TimeStepInfo info;
    EXPECT_FALSE(check_time_step(l.scene, l.model.materials, run->sim().particles(), info).has_value());
    run->sim().set_dt(info.dt);
    return run;
}

}  // namespace

TEST(Hopper, GeometryOfTheSeed) {
    HopperSpec h;  // Table 2 defaults
    EXPECT_NEAR(h.cone_height(), 0.052, 5e-4);  // (0.12 - 0.03) / tan(60 deg) = 0.05196 m
    const auto walls = hopper_walls(h, 0.6);
    ASSERT_EQ(walls.size(), 3u);
    // A point on the cone's inner surface half-way up is at distance 0 from it.
    const double z = 0.026, r = 0.03 + z * std::tan(60 * kPi / 180);
    EXPECT_NEAR(walls[0].closest(Vec3(r, 0, z)).dist2, 0.0, 1e-20);
    EXPECT_TRUE(walls[2].is_gate);
}

TEST(Hopper, BeverlooAndFit) {
    // W = C rho_b sqrt(g) (D0 - k d)^2.5.
    EXPECT_NEAR(beverloo_rate(0.58, 1.5, 1500, 9.81, 0.06, 0.005), 0.58 * 1500 * std::sqrt(9.81) * std::pow(0.0525, 2.5), 1e-12);
    EXPECT_EQ(beverloo_rate(0.58, 1.5, 1500, 9.81, 0.006, 0.005), 0.0);
    double a, b, r2;
    fit_line({0, 1, 2, 3}, {1, 3, 5, 7}, a, b, r2);
    EXPECT_DOUBLE_EQ(a, 2);
    EXPECT_DOUBLE_EQ(b, 1);
    EXPECT_DOUBLE_EQ(r2, 1);
}

// The modified correlations against their closed forms and limits (docs/hopper.md, "Correlations").
TEST(Hopper, ModifiedCorrelations) {
    // Rose and Tanaka: no factor for a wall flatter than the stagnant zone (the seed's 60 deg cone
    // with phi_d = 45 deg); (tan theta tan phi_d)^-0.35 for a steeper one; continuous at the switch.
    EXPECT_DOUBLE_EQ(rose_tanaka_factor(60, 45), 1.0);
    EXPECT_NEAR(rose_tanaka_factor(20, 45), std::pow(std::tan(20 * kPi / 180), -0.35), 1e-12);
    EXPECT_NEAR(rose_tanaka_factor(20, 45), 1.42438, 1e-5);  // tan 20 deg = 0.36397
    EXPECT_NEAR(rose_tanaka_factor(45 - 1e-9, 45), 1.0, 1e-8);
    EXPECT_GT(rose_tanaka_factor(10, 45), rose_tanaka_factor(30, 45)) << "a steeper cone discharges faster";
    // Fowler and Glastonbury: 0.236 rho_b A sqrt(2 g D0) (D0/d)^0.185.
    const double A = 0.25 * kPi * 0.06 * 0.06;
    EXPECT_NEAR(fowler_glastonbury_rate(1500, 9.81, 0.06, 0.005), 0.236 * 1500 * A * std::sqrt(2 * 9.81 * 0.06) * std::pow(12.0, 0.185),
                1e-12);
    // Mankoc et al.: Beverloo with k = 1 times 1 - exp(-b (D0/d - 1)) / 2: half of it as D0 -> d
    // (relative), Beverloo's k = 1 form for D0 >> d.
    const double bev1 = beverloo_rate(0.58, 1.0, 1500, 9.81, 0.06, 0.005);
    EXPECT_NEAR(mankoc_rate(0.58, 0.05, 1500, 9.81, 0.06, 0.005), bev1 * (1 - 0.5 * std::exp(-0.05 * 11)), 1e-12);
    EXPECT_NEAR(mankoc_rate(0.58, 1e3, 1500, 9.81, 0.06, 0.005), bev1, 1e-12);
    EXPECT_NEAR(mankoc_rate(0.58, 0.05, 1500, 9.81, 0.0050001, 0.005) / beverloo_rate(0.58, 1.0, 1500, 9.81, 0.0050001, 0.005), 0.5,
                1e-5);
    EXPECT_EQ(mankoc_rate(0.58, 0.05, 1500, 9.81, 0.004, 0.005), 0.0);
    // The set: four forms with three diameters each, Beverloo first, errors against the simulated rate.
    CorrelationInputs in;
    in.bulk_density = 1500;
    in.outlet_diameter = 0.06;
    in.cone_angle_deg = 60;
    in.d_mean = 0.005;
    in.d50_mass = 0.006;
    in.d32 = 0.0055;
    const auto all = discharge_correlations(in, CorrelationSpec{}, 2.0);
    ASSERT_EQ(all.size(), 12u);
    EXPECT_EQ(all[0].name, "beverloo");
    EXPECT_EQ(all[2].diameter_kind, "sauter_d32");
    EXPECT_NEAR(all[0].rate, beverloo_rate(0.58, 1.5, 1500, 9.81, 0.06, 0.005), 1e-12);
    EXPECT_NEAR(all[0].error_percent, (all[0].rate - 2.0) / 2.0 * 100, 1e-9);
    for (const auto& c : all) {
        EXPECT_GT(c.rate, 0) << c.name << " " << c.diameter_kind;
        EXPECT_FALSE(c.reference.empty());
    }
    EXPECT_DOUBLE_EQ(all[3].rate, all[0].rate) << "Rose and Tanaka equal Beverloo for the seed's flat cone";
}

// The cut needs only the part of the bed that stays at rest (its top, cut away, may still
// rattle); the bed after the cut must then be at rest as a whole before it counts as settled:
// at the step the bed is marked settled, the whole bed's mean kinetic energy (translation and
// rotation) is below fill.ke_threshold. ci-small's bed (e = 0.99) is cut while its top still
// moves, which the log says (with the cut waiting for the whole bed, as before session 16, the
// last expectation fails).
TEST(Hopper, CutOnceThePartBelowIsAtRestSettledOnceTheWholeBedIs) {
    auto l = load_ci_small();
    auto run = make_run(l);
    while (!run->bed_settled()) ASSERT_EQ(run->advance(), StepStatus::ok) << run->log();
    const auto& p = run->sim().particles();
    double ke = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
        ke += 0.5 * p.mass[i] * p.v[i].squaredNorm() + 0.5 * p.inertia[i] * p.w[i].squaredNorm();
    std::printf("[measured] ci-small settled at t = %.4f s, mean kinetic energy %.3g J per particle (threshold %.3g)\n",
                run->sim().time(), ke / double(p.size()), l.scene.fill.ke_threshold);
    EXPECT_LT(ke / double(p.size()), l.scene.fill.ke_threshold) << run->log();
    EXPECT_NE(run->log().find("removed"), std::string::npos) << run->log();
    EXPECT_NE(run->log().find("the part below at rest, the top still moving"), std::string::npos) << run->log();
}

TEST(Hopper, FillDischargeAndAccounting) {
    auto l = load_ci_small();
    auto run = make_run(l);
    // Placement: no overlaps at all (random sequential placement keeps a gap).
    run->sim().refresh_forces();
    EXPECT_EQ(run->sim().max_overlap_ratio(), 0.0);
    EXPECT_EQ(run->sim().contacts(), 0u);
    const std::size_t placed = run->sim().particles().size();
    EXPECT_GT(placed, 800u);
    // Fill and settle.
    while (run->phase() == HopperRun::Phase::filling) ASSERT_EQ(run->advance(), StepStatus::ok);
    const auto settled = run->results();
    EXPECT_NEAR(settled.bed_height, l.scene.fill.bed_height, 0.01) << run->log();
    EXPECT_GT(settled.packing_fraction, 0.5);
    EXPECT_LT(settled.packing_fraction, 0.66);
    EXPECT_LT(run->sim().max_overlap_ratio(), 0.05) << "settled bed overlaps stay small";
    const auto& p = run->sim().particles();
    double ke = 0;
    for (std::size_t i = 0; i < p.size(); ++i) ke += 0.5 * p.mass[i] * p.v[i].squaredNorm();
    EXPECT_LT(ke / double(p.size()), 2 * l.scene.fill.ke_threshold) << "the bed is at rest when the outlet opens";
    // Discharge to the end.
    while (run->phase() != HopperRun::Phase::done) ASSERT_EQ(run->advance(), StepStatus::ok);
    const auto r = run->results();
    EXPECT_EQ(r.particles_lost, 0u);
    EXPECT_EQ(r.count_discharged + r.particles_remaining, r.particles_filled) << "every particle accounted for";
    EXPECT_GT(r.discharge_rate, 0);
    EXPECT_GT(r.r2, 0.98);
    EXPECT_LT(r.fit_t0, r.fit_t1);
    std::printf("[measured] ci-small: %zu particles, bed %.4f m, packing %.3f, rate %.4f kg/s, R^2 %.4f, %zu remaining\n",
                r.particles_filled, r.bed_height, r.packing_fraction, r.discharge_rate, r.r2, r.particles_remaining);
    EXPECT_EQ(r.end_reason, "empty");
    EXPECT_EQ(r.correlations.size(), 12u);
    for (const auto& b : r.correlations) {
        EXPECT_GT(b.rate, 0);
        std::printf("[measured]   %s %s d = %.3f mm: %.4f kg/s (%+.1f %%)\n", b.name.c_str(), b.diameter_kind.c_str(), b.d * 1e3,
                    b.rate, b.error_percent);
    }
}

// A discharge stopped at its stop fraction goes on from its checkpoint when the scene asks for
// more (the paper study's half of the bed, then to empty, or a movie after the end): loaded with
// discharge.stop_fraction 0.6 the run discharges until 0.6 has left; loaded with the same 0.3 it
// stays done.
TEST(Hopper, FinishedDischargeGoesOnWhenTheSceneAsksForMore) {
    auto l = load_ci_small({"discharge.stop_fraction=0.3"});
    auto run = make_run(l);
    while (run->phase() != HopperRun::Phase::done) ASSERT_EQ(run->advance(), StepStatus::ok);
    const auto first = run->results();
    ASSERT_EQ(first.end_reason, "stop_fraction");
    const double out1 = first.mass_discharged / (first.mass_discharged + [&] {
        double m = 0;
        for (double x : run->sim().particles().mass) m += x;
        return m;
    }());
    EXPECT_GE(out1, 0.3);
    Archive ar;
    run->save(ar);

    auto same = load_ci_small({"discharge.stop_fraction=0.3"});
    auto again = make_run(same);
    ASSERT_EQ(again->load(ar), "");
    EXPECT_EQ(again->phase(), HopperRun::Phase::done) << "the same stop fraction: nothing more to do";

    auto more = load_ci_small({"discharge.stop_fraction=0.6"});
    auto on = make_run(more);
    ASSERT_EQ(on->load(ar), "");
    ASSERT_EQ(on->phase(), HopperRun::Phase::discharging) << on->log();
    EXPECT_NE(on->log().find("goes on from the checkpoint"), std::string::npos);
    const double t0 = on->sim().time();
    while (on->phase() != HopperRun::Phase::done) ASSERT_EQ(on->advance(), StepStatus::ok);
    const auto r = on->results();
    double left = 0;
    for (double x : on->sim().particles().mass) left += x;
    EXPECT_EQ(r.end_reason, "stop_fraction");
    EXPECT_GE(r.mass_discharged / (r.mass_discharged + left), 0.6);
    EXPECT_GT(on->sim().time(), t0);
    EXPECT_EQ(r.particles_lost, 0u);
    EXPECT_EQ(r.count_discharged + r.particles_remaining, r.particles_filled) << "every particle accounted for";
    std::printf("[measured] ci-small: stopped at %.3f of the bed out (t = %.3f s), went on to %.3f (t = %.3f s)\n", out1, t0,
                r.mass_discharged / (r.mass_discharged + left), on->sim().time());
}

// What counts as lost: a particle knocked back up under the cone next to the outlet's lip (it
// left through the outlet; the falling stream of a wide PSD throws small spheres sideways) is
// not lost and is counted as discharged once it falls; one outside the cylinder wall (tunnelled)
// stops the run as escaped.
TEST(Hopper, UnderTheLipIsDischargedOutsideTheWallIsLost) {
    auto l = load_ci_small();
    auto run = make_run(l);
    while (run->phase() != HopperRun::Phase::discharging) ASSERT_EQ(run->advance(), StepStatus::ok);
    const double r0 = 0.5 * l.scene.hopper.outlet_diameter;
    auto& p = run->sim().mutable_particles();
    // Particle 0: 7.8 mm outside the lip, just above the outlet plane, moving out and up (as in
    // paper-cv70 at t = 3.185 s).
    p.x[0] = Vec3(r0 + 0.0078, 0, 6.6e-5);
    p.v[0] = Vec3(0.76, 0, 0.09);
    run->sim().refresh_forces();
    for (int s = 0; s < 2000 && run->phase() == HopperRun::Phase::discharging; ++s) ASSERT_EQ(run->advance(), StepStatus::ok) << run->log();
    EXPECT_EQ(run->results().particles_lost, 0u) << run->log();
    // A particle outside the cylinder, half way up: tunnelled.
    const double R = 0.5 * l.scene.hopper.cylinder_diameter;
    p.x[1] = Vec3(R + 0.01, 0, l.scene.hopper.cone_height() + 0.02);
    p.v[1] = Vec3::Zero();
    run->sim().refresh_forces();
    StepStatus st = StepStatus::ok;
    for (int s = 0; s < 200 && st == StepStatus::ok; ++s) st = run->advance();
    EXPECT_EQ(st, StepStatus::escaped);
    EXPECT_EQ(run->results().particles_lost, 1u);
}

// A jam is reported as a jam: an outlet of 2.4 mean diameters arches at once, and the discharge
// ends by stall_time with most of the bed left (the study never turns it into an error figure).
TEST(Hopper, OutletTooSmallIsReportedAsJammed) {
    auto l = load_ci_small({"hopper.outlet_diameter=0.012"});
    auto run = make_run(l);
    while (run->phase() != HopperRun::Phase::done) ASSERT_EQ(run->advance(), StepStatus::ok);
    const auto r = run->results();
    EXPECT_EQ(r.end_reason, "jammed") << r.particles_remaining << " of " << r.particles_filled << " left";
    EXPECT_GT(r.particles_remaining, r.particles_filled / 2);
    std::printf("[measured] outlet 12 mm: %s, %zu of %zu particles left, %zu out\n", r.end_reason.c_str(), r.particles_remaining,
                r.particles_filled, r.count_discharged);
}

TEST(Hopper, SameSeedSameFill) {
    auto l = load_ci_small();
    auto a = make_run(l), b = make_run(l);
    EXPECT_EQ(a->sim().state_hash(), b->sim().state_hash());
    auto l2 = load_ci_small({"simulation.seed=2"});
    auto c = make_run(l2);
    EXPECT_NE(a->sim().state_hash(), c->sim().state_hash());
}

// A first batch sized too small (packing guess 0.45 instead of about 0.58) is topped up by
// further batches above the bed until the target height is reached.
TEST(Hopper, ShortFillIsToppedUpInBatches) {
    auto l = load_ci_small({"fill.packing_guess=0.45"});
    auto run = make_run(l);
    while (run->phase() == HopperRun::Phase::filling) ASSERT_EQ(run->advance(), StepStatus::ok);
    const auto r = run->results();
    EXPECT_NE(run->log().find("added a batch"), std::string::npos) << run->log();
    EXPECT_NEAR(r.bed_height, l.scene.fill.bed_height, 0.006) << run->log();
}

// The batched fill (fill.batch_height): several batches, each placed without overlaps just
// above the bed once the last has landed; the bed settles at the target with about the count of
// the one-batch fill, and the largest overlap during the fill (large particles landing on small
// ones) is smaller than after the one-batch fill's fall from a loose column twice as tall.
TEST(Hopper, BatchedFillLandsGently) {
    auto one = load_ci_small();
    auto a = make_run(one);
    while (a->phase() == HopperRun::Phase::filling) ASSERT_EQ(a->advance(), StepStatus::ok);
    EXPECT_EQ(a->batches(), 1) << a->log();

    auto l = load_ci_small({"fill.batch_height=0.04"});
    auto run = make_run(l);
    run->sim().refresh_forces();
    EXPECT_EQ(run->sim().max_overlap_ratio(), 0.0) << "the first batch is placed without overlaps";
    double zmax = 0;
    for (std::size_t i = 0; i < run->sim().particles().size(); ++i)
        zmax = std::max(zmax, run->sim().particles().x[i].z() + run->sim().particles().radius[i]);
    EXPECT_LE(zmax, 0.04 + 1e-12) << "the first batch's region is at most fill.batch_height tall";
    int batches = run->batches();
    std::size_t count = run->sim().particles().size();
    while (run->phase() == HopperRun::Phase::filling) {
        ASSERT_EQ(run->advance(), StepStatus::ok) << run->log();
        if (run->batches() != batches) {
            // Just placed: the new particles touch nothing (the bed's own contacts stay small).
            EXPECT_GT(run->sim().particles().size(), count);
            EXPECT_LT(run->sim().max_overlap_ratio(), 0.02) << "batch " << run->batches() << "\n" << run->log();
            batches = run->batches();
        }
        count = run->sim().particles().size();
    }
    EXPECT_GE(run->batches(), 3) << run->log();
    const auto r = run->results(), ra = a->results();
    EXPECT_NEAR(r.bed_height, l.scene.fill.bed_height, 0.006) << run->log();
    EXPECT_GT(r.packing_fraction, 0.5);
    EXPECT_LT(r.packing_fraction, 0.66);
    EXPECT_NEAR(double(r.particles_filled), double(ra.particles_filled), 0.05 * double(ra.particles_filled))
        << "about the count of the one-batch fill";
    const auto& p = run->sim().particles();
    double ke = 0;
    for (std::size_t i = 0; i < p.size(); ++i) ke += 0.5 * p.mass[i] * p.v[i].squaredNorm();
    EXPECT_LT(ke / double(p.size()), 2 * l.scene.fill.ke_threshold) << "the bed is at rest when the outlet opens";
    EXPECT_GT(run->fill_peak_overlap(), 0.0);
    EXPECT_LT(run->fill_peak_overlap(), 0.8 * a->fill_peak_overlap()) << "the batches land more gently";
    std::printf("[measured] ci-small fill: one batch %zu particles, peak overlap %.4f, fill %.3f s; %d batches of at most "
                "0.04 m: %zu particles, peak overlap %.4f, fill %.3f s\n",
                ra.particles_filled, a->fill_peak_overlap(), ra.fill_time, run->batches(), r.particles_filled,
                run->fill_peak_overlap(), r.fill_time);
    // The same seed, the same batched fill.
    auto again = make_run(l);
    EXPECT_EQ(again->sim().state_hash(), make_run(l)->sim().state_hash());
}

TEST(Hopper, BatchHeightOutOfRangeIsRefused) {
    const std::string path = std::string(HOPPER_SOURCE_DIR) + "/assets/scenes/ci-small.toml";
    for (const char* bad : {"fill.batch_height=0.01", "fill.batch_height=-0.1"}) {
        auto r = load_scene(path, {bad});
        ASSERT_TRUE(std::holds_alternative<SceneError>(r)) << bad;
        const auto& m = std::get<SceneError>(r).message;
        EXPECT_NE(m.find("fill.batch_height"), std::string::npos) << m;
        std::printf("[error] %s: %s\n", bad, m.c_str());
    }
    EXPECT_NE(std::get<SceneError>(load_scene(path, {"fill.batch_height=0.01"})).message.find("0.04"), std::string::npos);
    EXPECT_TRUE(std::holds_alternative<Scene>(load_scene(path, {"fill.batch_height=0.04"})));
    EXPECT_TRUE(std::holds_alternative<Scene>(load_scene(path, {"fill.batch_height=0"})));
}
