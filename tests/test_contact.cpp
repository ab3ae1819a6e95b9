// Particle-level benchmarks of Chung & Ooi (2011, Granular Matter 13:643-656) and the
// restitution, friction and rolling-friction parts of the contact law, against analytic answers.
#include "fixture.h"

#include "hopper/contact_law.h"
#include "simd/batch.h"
#include "simd/cpu.h"
#include "simd/stages.h"
#include "sim/workspace.h"

#include <cstring>
#include <random>
#include <type_traits>

#include <cstdio>

using namespace hoptest;
using hopper::Simulation;

namespace {

// Materials of Chung & Ooi (2011), Table 1 of the benchmark paper.
const hopper::Material kGlass = material(4.8e10, 0.20, 2800);
const hopper::Material kLimestone = material(2.0e10, 0.25, 2500);
const hopper::Material kAlAlloy = material(7.0e10, 0.33, 2699);
const hopper::Material kMgAlloy = material(4.0e10, 0.35, 1800);
const hopper::Material kAlOxide = material(3.8e11, 0.23, 4000);
const hopper::Material kRigid = material(1e20, 0.23, 1);  // a wall that does not deform

struct PairCase {
    hopper::Material a, b;
    double ra, rb, v;  // radii (m), approach speed (m/s)
};

// Head-on impact of two spheres; compares duration, peak overlap and peak force with Hertz.
void check_pair_against_hertz(const PairCase& c) {
    const double ma = c.a.density * 4.0 / 3.0 * hopper::kPi * std::pow(c.ra, 3);
    const double mb = c.b.density * 4.0 / 3.0 * hopper::kPi * std::pow(c.rb, 3);
    const double ystar = hopper::effective_youngs(c.a, c.b);
    const double reff = c.ra * c.rb / (c.ra + c.rb), meff = ma * mb / (ma + mb);
    const double tc = hopper::hertz_contact_time(ystar, reff, meff, c.v);
    const double dmax = hopper::hertz_max_overlap(ystar, reff, meff, c.v);
    const double fmax = 4.0 / 3.0 * ystar * std::sqrt(reff) * std::pow(dmax, 1.5);

    auto model = bare_model(c.a, tc / 2000);
    model.materials.push_back(c.b);
    hopper::Particles p;
    // Momentum-balanced velocities: the centre of mass is at rest.
    const double va = c.v * mb / (ma + mb), vb = -c.v * ma / (ma + mb);
    const double gap = 1e-4 * (c.ra + c.rb);
    p.add(Vec3(-c.ra - gap, 0, 0), Vec3(va, 0, 0), Vec3::Zero(), 2 * c.ra, c.a.density, 0, 0);
    p.add(Vec3(c.rb + gap, 0, 0), Vec3(vb, 0, 0), Vec3::Zero(), 2 * c.rb, c.b.density, 1, 1);
    Simulation sim(model, p);
    const auto imp = run_impact(sim, pair_overlap, 200000);
    // Tolerances: dt = tc/2000 makes the integration error of velocity Verlet ~1e-6; 0.2 %
    // leaves room for the interpolated start and end of the contact.
    EXPECT_NEAR(imp.duration / tc, 1.0, 2e-3);
    EXPECT_NEAR(imp.max_overlap / dmax, 1.0, 2e-3);
    EXPECT_NEAR(imp.max_force / fmax, 1.0, 2e-3);
    std::printf("[measured] pair r=%g/%g m v=%g m/s: duration %.4g s (Hertz %.4g), overlap %.4g m (%.4g), force %.4g N (%.4g)\n",
                c.ra, c.rb, c.v, imp.duration, tc, imp.max_overlap, dmax, imp.max_force, fmax);
    // Elastic: the rebound speed equals the approach speed (energy conserved to 1e-4).
    const double vrel = sim.particles().v[1].x() - sim.particles().v[0].x();
    EXPECT_NEAR(vrel / c.v, 1.0, 1e-4);
}

// One sphere on a plane wall, head-on, at speed v; returns the rebound speed ratio and impact.
struct WallImpactResult {
    Impact impact;
    Vec3 v_after, w_after;
};
WallImpactResult wall_impact(const hopper::Material& sphere, const hopper::Material& wall, double r,
                             const Vec3& v0, const hopper::Interaction& in, double dt_fraction = 2000,
                             bool clamp = false) {
    const double m = sphere.density * 4.0 / 3.0 * hopper::kPi * r * r * r;
    const double ystar = hopper::effective_youngs(sphere, wall);
    const double tc = hopper::hertz_contact_time(ystar, r, m, std::abs(v0.z()));
    auto model = bare_model(sphere, tc / dt_fraction);
    model.wall_material = wall;
    model.particle_wall = in;
    model.clamp_normal_force = clamp;
    model.walls.push_back(plane_wall(Vec3::Zero(), Vec3::UnitZ()));
    hopper::Particles p;
    p.add(Vec3(0, 0, r * (1 + 1e-4)), v0, Vec3::Zero(), 2 * r, sphere.density, 0, 0);
    Simulation sim(model, p);
    auto ov = [](const Simulation& s) { return s.particles().radius[0] - s.particles().x[0].z(); };
    WallImpactResult res;
    res.impact = run_impact(sim, ov, 400000);
    res.v_after = sim.particles().v[0];
    res.w_after = sim.particles().w[0];
    return res;
}

}  // namespace

// Test 1: elastic normal impact of two identical spheres (glass and limestone, R = 10 mm,
// 10 m/s each).
TEST(ChungOoi, Test1_TwoIdenticalSpheres) {
    check_pair_against_hertz({kGlass, kGlass, 0.010, 0.010, 20.0});
    check_pair_against_hertz({kLimestone, kLimestone, 0.010, 0.010, 20.0});
}

// Test 2: elastic normal impact of a sphere on a wall of another material (aluminium alloy
// sphere, R = 0.1 m, 0.2 m/s, on a magnesium alloy wall; and the reverse).
TEST(ChungOoi, Test2_SphereOnWallOfAnotherMaterial) {
    for (auto [s, w] : {std::pair{kAlAlloy, kMgAlloy}, std::pair{kMgAlloy, kAlAlloy}}) {
        const double r = 0.1, v = 0.2;
        const double m = s.density * 4.0 / 3.0 * hopper::kPi * r * r * r;
        const double ystar = hopper::effective_youngs(s, w);
        const double tc = hopper::hertz_contact_time(ystar, r, m, v);
        const double dmax = hopper::hertz_max_overlap(ystar, r, m, v);
        const double fmax = 4.0 / 3.0 * ystar * std::sqrt(r) * std::pow(dmax, 1.5);
        const auto res = wall_impact(s, w, r, Vec3(0, 0, -v), {1.0, 0.0, 0.0});
        EXPECT_NEAR(res.impact.duration / tc, 1.0, 2e-3);
        EXPECT_NEAR(res.impact.max_overlap / dmax, 1.0, 2e-3);
        EXPECT_NEAR(res.impact.max_force / fmax, 1.0, 2e-3);
        EXPECT_NEAR(res.v_after.z() / v, 1.0, 1e-4);
    }
}

// Test 3: normal impact with damping: measured restitution equals the set value, within 1 %,
// for sphere-sphere and sphere-wall, e = 0.99, 0.5, 0.1 (the normal force may turn slightly
// attractive at the end of the contact: see docs/contact-model.md).
TEST(ChungOoi, Test3_RestitutionSphereWall) {
    for (double e : {0.99, 0.5, 0.1}) {
        const auto res = wall_impact(kGlass, kGlass, 0.005, Vec3(0, 0, -1.0), {e, 0.0, 0.0});
        EXPECT_NEAR(res.v_after.z() / 1.0, e, 0.01 * e) << "e = " << e;
        std::printf("[measured] sphere-wall e set %.2f measured %.5f\n", e, res.v_after.z());
    }
}

TEST(ChungOoi, Test3_RestitutionSphereSphere) {
    for (double e : {0.99, 0.5, 0.1}) {
        auto model = bare_model(kGlass, 1e-8);
        model.particle_particle = {e, 0.0, 0.0};
        hopper::Particles p;
        p.add(Vec3(-0.00501, 0, 0), Vec3(0.5, 0, 0), Vec3::Zero(), 0.01, kGlass.density, 0, 0);
        p.add(Vec3(0.00501, 0, 0), Vec3(-0.5, 0, 0), Vec3::Zero(), 0.01, kGlass.density, 0, 1);
        Simulation sim(model, p);
        run_impact(sim, pair_overlap, 100000);
        const double vrel = sim.particles().v[1].x() - sim.particles().v[0].x();
        EXPECT_NEAR(vrel / 1.0, e, 0.01 * e) << "e = " << e;
        std::printf("[measured] sphere-sphere e set %.2f measured %.5f\n", e, vrel);
    }
}

// With the normal force clamped at zero the effective restitution rises at low e
// (documented in docs/contact-model.md).
TEST(ContactLaw, ClampedNormalForceRaisesLowRestitution) {
    const auto r05 = wall_impact(kGlass, kGlass, 0.005, Vec3(0, 0, -1.0), {0.5, 0.0, 0.0}, 2000, true);
    const auto r01 = wall_impact(kGlass, kGlass, 0.005, Vec3(0, 0, -1.0), {0.1, 0.0, 0.0}, 2000, true);
    std::printf("[measured] clamped normal force: e 0.5 -> %.4f, e 0.1 -> %.4f\n", r05.v_after.z(), r01.v_after.z());
    EXPECT_NEAR(r05.v_after.z(), 0.55, 0.03);
    EXPECT_NEAR(r01.v_after.z(), 0.25, 0.04);
}

// Test 5 (spheres of different sizes and materials): Hertz with r* and m*.
TEST(ChungOoi, Test5_SpheresOfDifferentSizes) {
    check_pair_against_hertz({kGlass, kGlass, 0.010, 0.005, 1.0});
    check_pair_against_hertz({kGlass, kLimestone, 0.010, 0.001, 5.0});
    check_pair_against_hertz({kAlOxide, kGlass, 0.0025, 0.025, 3.9});
}

// Test 4: oblique impact of an alumina sphere (R = 2.5 mm) on a rigid plane at 3.9 m/s over a
// range of incident angles (mu = 0.092, e = 0.98 as in Chung & Ooi, after Kharaz et al. 2001).
// Gross sliding (tan(theta) > 7/2 mu (1 + e)) has closed-form answers from impulse theory:
//   v_t' = v_t - mu (1 + e) v_n,   w' R = 5/2 mu (1 + e) v_n.
// Below it the contact sticks over part of the impact (Mindlin's tangential compliance makes the
// tangential force oscillate): the spin grows with the angle, bounded by the sliding value, and
// peaks at the transition.
TEST(ChungOoi, Test4_ObliqueImpactOnWall) {
    const double mu = 0.092, e = 0.98, r = 0.0025, V = 3.9;
    const double theta_c = std::atan(3.5 * mu * (1 + e));
    double prev_wr = -1;
    double peak_wr = 0;
    for (double deg : {5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 45.0, 55.0, 65.0, 75.0, 85.0}) {
        const double th = deg * hopper::kPi / 180;
        const double vt = V * std::sin(th), vn = V * std::cos(th);
        const auto res = wall_impact(kAlOxide, kRigid, r, Vec3(vt, 0, -vn), {e, mu, 0.0}, 1000);
        const double vt_after = res.v_after.x();
        const double wr = res.w_after.y() * r;  // positive w_y rolls in +x
        EXPECT_NEAR(res.v_after.z() / vn, e, 0.01 * e) << deg;
        if (th > theta_c * 1.15) {
            // Sliding throughout: impulse theory, within 1 %.
            EXPECT_NEAR(vt_after / vt, 1 - mu * (1 + e) / std::tan(th), 0.01) << deg;
            EXPECT_NEAR(wr / (2.5 * mu * (1 + e) * vn), 1.0, 0.01) << deg;
            EXPECT_LT(wr, prev_wr + 1e-12) << "spin falls with angle in the sliding regime, " << deg;
        } else if (th < theta_c * 0.85) {
            // Sticking: spin grows with angle, the tangential velocity at rebound is reduced.
            EXPECT_GT(wr, prev_wr) << deg;
            EXPECT_LT(vt_after / vt, 1.0) << deg;
            // Friction bounds the tangential impulse: mu times the normal one.
            EXPECT_LE(wr, 2.5 * mu * (1 + e) * vn * 1.001) << deg;
        }
        std::printf("[measured] oblique %4.0f deg: vt'/vt %.4f  w'R/vt %.4f  w'R/(2.5 mu (1+e) vn) %.4f  e_n %.4f\n", deg,
                    vt_after / vt, wr / vt, wr / (2.5 * mu * (1 + e) * vn), res.v_after.z() / vn);
        peak_wr = std::max(peak_wr, wr);
        prev_wr = wr;
    }
    // The spin peaks at the transition, at 5/2 mu (1 + e) v_n there (impulse theory).
    EXPECT_NEAR(peak_wr / (2.5 * mu * (1 + e) * V * std::cos(theta_c)), 1.0, 0.15);
}

// Coulomb limit: a block of spheres sliding... a single sphere sliding on a plane with no spin
// decelerates at mu g while it slides, and reaches rolling at v = 5/7 v0 (rigid-body answer).
TEST(ContactLaw, SlidingSphereReachesRollingAtFiveSevenths) {
    auto model = bare_model(kGlass, 2e-6);
    model.gravity = Vec3(0, 0, -9.81);
    model.particle_wall = {0.5, 0.3, 0.0};
    model.walls.push_back(plane_wall(Vec3::Zero(), Vec3::UnitZ()));
    const double r = 0.005, v0 = 1.0;
    const double m = kGlass.density * 4.0 / 3.0 * hopper::kPi * r * r * r;
    const double ystar = hopper::effective_youngs(kGlass, kGlass);
    const double d0 = std::pow(m * 9.81 * 0.75 / (ystar * std::sqrt(r)), 2.0 / 3.0);  // static overlap
    hopper::Particles p;
    p.add(Vec3(0, 0, r - d0), Vec3(v0, 0, 0), Vec3::Zero(), 2 * r, kGlass.density, 0, 0);
    Simulation sim(model, p);
    // Rolling is reached at t = 2 v0 / (7 mu g) = 0.0971 s.
    for (int s = 0; s < int(0.2 / model.dt); ++s) sim.step();
    const auto& q = sim.particles();
    EXPECT_NEAR(q.v[0].x() / v0, 5.0 / 7.0, 0.01);
    EXPECT_NEAR(q.w[0].y() * r / q.v[0].x(), 1.0, 0.01);  // rolling without slip
}

// Rolling friction: a sphere rolling on a plane under M_r = mu_r F_n R decelerates at
// 5/7 mu_r g (rigid body, rolling without slip), and stops without chatter, under each rolling
// model (on a wall the constant-torque models are one: the wall does not spin; the epsd spring
// reaches its plastic limit within a millisecond and then gives the same torque).
TEST(ContactLaw, RollingFrictionDecelerationAndRest) {
    for (auto model_kind : {hopper::RollingModel::relative, hopper::RollingModel::own_spin, hopper::RollingModel::epsd}) {
        SCOPED_TRACE(hopper::rolling_model_name(model_kind));
        auto model = bare_model(kGlass, 2e-6);
        model.gravity = Vec3(0, 0, -9.81);
        model.rolling_model = model_kind;
        const double mur = 0.05;
        model.particle_wall = {0.5, 0.6, mur};
        model.walls.push_back(plane_wall(Vec3::Zero(), Vec3::UnitZ()));
        const double r = 0.005, v0 = 0.2;
        const double m = kGlass.density * 4.0 / 3.0 * hopper::kPi * r * r * r;
        const double ystar = hopper::effective_youngs(kGlass, kGlass);
        const double d0 = std::pow(m * 9.81 * 0.75 / (ystar * std::sqrt(r)), 2.0 / 3.0);
        hopper::Particles p;
        p.add(Vec3(0, 0, r - d0), Vec3(v0, 0, 0), Vec3(0, v0 / r, 0), 2 * r, kGlass.density, 0, 0);
        Simulation sim(model, p);
        const double t1 = 0.2;
        for (int s = 0; s < int(t1 / model.dt); ++s) sim.step();
        const double expected = v0 - 5.0 / 7.0 * mur * 9.81 * t1;
        std::printf("[measured] rolling model %s: v(0.2 s) = %.5f m/s, rigid body %.5f\n", hopper::rolling_model_name(model_kind),
                    sim.particles().v[0].x(), expected);
        EXPECT_NEAR(sim.particles().v[0].x(), expected, 0.02 * v0);
        // It comes to rest at t = 0.58 s and stays there (no rolling-friction chatter).
        for (int s = 0; s < int(0.6 / model.dt); ++s) sim.step();
        EXPECT_LT(std::abs(sim.particles().v[0].x()), 1e-5);
        EXPECT_LT(std::abs(sim.particles().w[0].y()), 1e-5 / r);
    }
}

// A sphere at rest on a slope whose gravity torque about the contact point is below the
// rolling limit (tan 1.5 deg = 0.026 < mu_r = 0.05, and mu_s holds it against sliding): the
// epsd spring holds it (no creep: it settles within microns and stays), while a constant torque
// can only oppose a spin that exists, so the sphere creeps down the slope at a speed that the
// per-step cap bounds (about dt times the unbalanced angular acceleration: documented in
// docs/contact-model.md, measured here).
TEST(ContactLaw, RollingResistanceOnASlopeBelowTheLimit) {
    const double theta = 1.5 * hopper::kPi / 180, r = 0.005, mur = 0.05;
    double creep[3] = {0, 0, 0};
    int k = 0;
    for (auto model_kind : {hopper::RollingModel::relative, hopper::RollingModel::own_spin, hopper::RollingModel::epsd}) {
        auto model = bare_model(kGlass, 2e-6);
        model.gravity = 9.81 * Vec3(std::sin(theta), 0, -std::cos(theta));  // the slope's frame: the plane stays z = 0
        model.rolling_model = model_kind;
        model.particle_wall = {0.5, 0.6, mur};
        model.walls.push_back(plane_wall(Vec3::Zero(), Vec3::UnitZ()));
        const double m = kGlass.density * 4.0 / 3.0 * hopper::kPi * r * r * r;
        const double ystar = hopper::effective_youngs(kGlass, kGlass);
        const double d0 = std::pow(m * 9.81 * std::cos(theta) * 0.75 / (ystar * std::sqrt(r)), 2.0 / 3.0);
        hopper::Particles p;
        p.add(Vec3(0, 0, r - d0), Vec3::Zero(), Vec3::Zero(), 2 * r, kGlass.density, 0, 0);
        Simulation sim(model, p);
        for (int s = 0; s < int(0.1 / model.dt); ++s) sim.step();  // settle
        const double x0 = sim.particles().x[0].x();
        for (int s = 0; s < int(0.2 / model.dt); ++s) sim.step();
        creep[k] = (sim.particles().x[0].x() - x0) / 0.2;  // mean speed down the slope (unit: m/s)
        std::printf("[measured] rolling model %s on a 1.5 deg slope (limit 2.9 deg): creep %.3e m/s\n",
                    hopper::rolling_model_name(model_kind), creep[k]);
        ++k;
    }
    // Rolling freely the sphere would be at 5/7 g sin(theta) t = 0.05 m/s after 0.2 s.
    EXPECT_LT(std::abs(creep[2]), 1e-6) << "the epsd spring holds the sphere";
    for (int c = 0; c < 2; ++c) EXPECT_LT(std::abs(creep[c]), 1e-3) << "constant torque: creep bounded by the cap";
}

// Angular momentum of a colliding pair (no gravity, no walls): the tangential force and the
// epsd rolling torque are equal and opposite about the contact, so the total angular momentum
// (spins plus orbital, about the origin) is conserved for any radii; the relative-spin torque
// only for equal radii (R_i w and R_j w); EDEM's own-spin torque does not promise it (each
// particle is slowed against the ground frame).
TEST(ContactLaw, RollingModelsAngularMomentum) {
    auto run = [](hopper::RollingModel kind, double rj) {
        auto model = bare_model(kGlass, 1e-6);
        model.gravity = Vec3::Zero();
        model.rolling_model = kind;
        model.particle_particle = {0.5, 0.5, 0.2};
        const double ri = 0.005;
        hopper::Particles p;
        // Touching from the start along an oblique normal, approaching at 0.6 m/s.
        const Vec3 n = Vec3(1, 0.3, 0.1).normalized();
        p.add(Vec3(0, 0, 0), Vec3(0.3, 0.05, 0), Vec3(0, 40, 10), 2 * ri, kGlass.density, 0, 0);
        p.add((ri + rj - 1e-7) * n, Vec3(-0.3, 0, 0), Vec3(30, -20, 0), 2 * rj, kGlass.density, 0, 1);
        auto L = [](const hopper::Simulation& s) {
            const auto& q = s.particles();
            Vec3 l = Vec3::Zero();
            for (std::size_t i = 0; i < q.size(); ++i) l += q.inertia[i] * q.w[i] + q.mass[i] * q.x[i].cross(q.v[i]);
            return l;
        };
        Simulation sim(model, p);
        const Vec3 l0 = L(sim);
        std::size_t touching = 0;
        for (int s = 0; s < 400; ++s) {
            sim.step();
            touching += sim.contacts();
        }
        EXPECT_GT(touching, 20u) << "the pair was in contact";
        return std::make_pair((L(sim) - l0).norm() / l0.norm(), sim.particles().w[0].norm());
    };
    using R = hopper::RollingModel;
    const auto epsd = run(R::epsd, 0.003), rel_eq = run(R::relative, 0.005), rel = run(R::relative, 0.003),
               own = run(R::own_spin, 0.003);
    std::printf("[measured] relative change of the pair's angular momentum: epsd %.2e, relative (equal radii) %.2e, "
                "relative (3:5) %.2e, own spin %.2e\n", epsd.first, rel_eq.first, rel.first, own.first);
    EXPECT_LT(epsd.first, 1e-9);
    EXPECT_LT(rel_eq.first, 1e-9);
    EXPECT_GT(rel.first, 1e-6) << "unequal radii: the relative model is not expected to conserve it";
    EXPECT_GT(own.first, 1e-6) << "own spin: not conserved (EDEM's model)";
}

// A pair that separates and touches again with its lists unchanged starts from a zero spring
// (the pack zeroes an apart pair's spring where its flag says it touched at the last pass,
// Workspace::pair_seen): the second impact gives the bits of the same impact in a simulation
// built afresh at the moment before it (a new list, new springs). A spring carried over from
// the first impact (a flag wrong) would change the rebound by order one of its tangential part.
TEST(ContactLaw, SpringStartsFromZeroWhenAPairTouchesAgain) {
    const auto glass = material(1e8, 0.25, 2460);
    auto model = bare_model(glass, 1e-6);
    model.particle_particle = {0.9, 0.6, 0.0};
    model.skin = 0.004;      // a fixed skin of 4 mm: the particles travel far less between the impacts
    model.skin_steps = 0;
    const double r = 0.0025;
    hopper::Particles p;
    p.add(Vec3(0, 0, 0), Vec3::Zero(), Vec3::Zero(), 2 * r, glass.density, 0, 0);
    p.add(Vec3(2 * r + 1e-6, 0.0005, 0), Vec3(-0.2, 0.02, 0), Vec3::Zero(), 2 * r, glass.density, 0, 1);
    Simulation a(model, p);
    auto touching = [&](const Simulation& s) {
        return (s.particles().x[1] - s.particles().x[0]).norm() < 2 * r;
    };
    auto impact = [&](Simulation& s) {
        int n = 0;
        while (!touching(s) && n < 20000) { ASSERT_EQ(s.step(), hopper::StepStatus::ok); ++n; }
        while (touching(s) && n < 40000) { ASSERT_EQ(s.step(), hopper::StepStatus::ok); ++n; }
        for (int k = 0; k < 20; ++k) ASSERT_EQ(s.step(), hopper::StepStatus::ok);  // apart: the spring is zeroed
        ASSERT_LT(n, 40000) << "no impact";
    };
    impact(a);
    // The first impact built a spring: the sliding velocity changed.
    const Vec3 vt1 = a.particles().v[1] - a.particles().v[0];
    EXPECT_GT(std::abs(vt1.y() - 0.02), 1e-3);
    // Send them at each other again, the lists as they are (the same pair, no rebuild).
    const std::size_t rebuilds = a.profile().rebuilds;
    a.mutable_particles().v[0] = Vec3::Zero();
    a.mutable_particles().v[1] = Vec3(-0.2, 0.02, 0);
    a.mutable_particles().w[0] = Vec3::Zero();
    a.mutable_particles().w[1] = Vec3::Zero();
    a.mutable_particles().x[1] = a.particles().x[0] + Vec3(2 * r + 1e-6, 0.0005, 0);
    Simulation b(model, a.particles());  // the same moment, a new simulation: new lists, zero springs
    impact(a);
    impact(b);
    EXPECT_EQ(a.profile().rebuilds, rebuilds) << "the lists were rebuilt: the test no longer tests the flags";
    for (int i = 0; i < 2; ++i) {
        EXPECT_EQ(a.particles().v[i], b.particles().v[i]) << i;
        EXPECT_EQ(a.particles().w[i], b.particles().w[i]) << i;
    }
    std::printf("[measured] second impact: sliding velocity after %.6g m/s (fresh simulation %.6g), %zu rebuilds\n",
                (a.particles().v[1] - a.particles().v[0]).y(), (b.particles().v[1] - b.particles().v[0]).y(),
                a.profile().rebuilds);
}

// The Table 1 constants: the corrected 1/G* and the restitution-to-beta map.
TEST(ContactLaw, EffectiveModuli) {
    const auto a = material(1e8, 0.25, 2460);
    EXPECT_NEAR(hopper::effective_youngs(a, a), 1e8 / (2 * (1 - 0.0625)), 1e-3);
    // G = Y / (2 (1 + v)); G* = G / (2 (2 - v)) for identical materials.
    const double G = 1e8 / 2.5;
    EXPECT_NEAR(hopper::effective_shear(a, a), G / (2 * 1.75), 1e-3);
    EXPECT_DOUBLE_EQ(hopper::damping_beta(1.0), 0.0);
    EXPECT_NEAR(hopper::damping_beta(0.5), 0.2155, 1e-4);
}

// The batched SIMD kernel (simd/batch.h, used by the force pass) against the scalar law it
// restates: random contacts that stick and slide, roll and do not, in every build this CPU can
// run. Tolerance 1e-9 relative to each quantity's scale: the two differ only by rounding (fused
// multiply-adds, another order of a few products); a wrong sign, a missing term or a branch
// turned into the wrong select is off by order one.
namespace {
/// wall: the particle-wall build of the kernel (j an infinitely large, heavy wall at rest, the
/// law the wall stage used to evaluate one contact at a time).
void check_batch_against_scalar(bool wall) {
    using namespace hopper;
    using namespace hopper::simd;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1, 1), pos(0, 1);
    const double dt = 2e-5;
    // Every combination: tangential on/off, the four rolling models, clamped or not.
    for (int variant = 0; variant < 16; ++variant) {
        const bool tang = variant & 8, clamp = variant & 1;
        const RollingModel roll = RollingModel((variant >> 1) & 3);
        for (const auto& kern : wall ? wall_batch_kernels(tang, roll, clamp) : pair_batch_kernels(tang, roll, clamp)) {
            PairBatch b;
            b.n = 45;  // not a multiple of any vector width
            struct Ref { ContactResult c; Vec3 h; double ov; Vec3 rh; };
            std::vector<Ref> ref(b.n);
            Material ma{"a", 1e8, 0.25, 2460}, mb{"b", 7e10, 0.3, 7800};
            int sliding = 0;
            for (int l = 0; l < b.n; ++l) {
                const PairConstants pc = make_pair_constants(l % 3 ? ma : mb, ma, Interaction{0.3 + 0.6 * pos(rng), 0.5, 0.05});
                const double ri = 0.001 + 0.009 * pos(rng), rj = wall ? 0.0 : 0.001 + 0.009 * pos(rng);
                Vec3 n(u(rng), u(rng), u(rng));
                n.normalize();
                const double delta = (0.001 + 0.05 * pos(rng)) * (wall ? ri : std::min(ri, rj));
                const Vec3 d = (ri + rj - delta) * n;
                const double mi = 2460 * 4.18879 * ri * ri * ri, mj = 2460 * 4.18879 * rj * rj * rj;
                const double Ii = 0.4 * mi * ri * ri, Ij = 0.4 * mj * rj * rj;
                const Vec3 vrel(u(rng), u(rng), u(rng)), wi = 50 * Vec3(u(rng), u(rng), u(rng)),
                           wj = wall ? Vec3::Zero() : (l % 5 == 0) ? wi : Vec3(50 * Vec3(u(rng), u(rng), u(rng)));
                // Springs from none to far beyond the Coulomb limit.
                const Vec3 h = (l % 4 == 0) ? Vec3::Zero() : Vec3(std::pow(10.0, -7 + 4 * pos(rng)) * Vec3(u(rng), u(rng), u(rng)));
                b.dx[l] = d.x(); b.dy[l] = d.y(); b.dz[l] = d.z(); b.d2[l] = d.squaredNorm();
                b.ri[l] = ri; b.mi[l] = mi; b.ii[l] = 1 / Ii;
                // A wall lane leaves j's inputs as they were (the kernel must not read them).
                if (!wall) { b.rj[l] = rj; b.mj[l] = mj; b.ij[l] = 1 / Ij; }
                else { b.rj[l] = b.mj[l] = b.ij[l] = std::nan(""); }
                b.vx[l] = vrel.x(); b.vy[l] = vrel.y(); b.vz[l] = vrel.z();
                b.wix[l] = wi.x(); b.wiy[l] = wi.y(); b.wiz[l] = wi.z();
                if (!wall) { b.wjx[l] = wj.x(); b.wjy[l] = wj.y(); b.wjz[l] = wj.z(); }
                else { b.wjx[l] = b.wjy[l] = b.wjz[l] = std::nan(""); }
                b.hx[l] = h.x(); b.hy[l] = h.y(); b.hz[l] = h.z();
                // Rolling springs from none to beyond the plastic limit (epsd).
                const Vec3 rh = (l % 3 == 0) ? Vec3::Zero() : Vec3(std::pow(10.0, -8 + 5 * pos(rng)) * Vec3(u(rng), u(rng), u(rng)));
                b.rhx[l] = rh.x(); b.rhy[l] = rh.y(); b.rhz[l] = rh.z();
                b.ys[l] = pc.y_star; b.gs[l] = pc.g_star; b.damp[l] = pc.damp; b.mus[l] = pc.mu_s; b.mur[l] = pc.mu_r;
                b.ton[l] = pc.t_over_n; b.etr[l] = pc.eta_r;
                // The scalar law on the same contact, as the force pass called it before.
                const double dist = d.norm();
                ContactGeometry g{d / dist, ri + rj - dist, 0, 0};
                g.li = ri - 0.5 * g.delta;
                g.lj = wall ? 0.0 : rj - 0.5 * g.delta;
                Vec3 hs = h, rhs = rh;
                ContactResult c;
                auto call = [&](auto T, auto R, auto C) {
                    c = hertz_mindlin<decltype(T)::value, decltype(R)::value, decltype(C)::value>(
                        pc, g, wall ? ri : ri * rj / (ri + rj), wall ? mi : mi * mj / (mi + mj), vrel, wi, wj, ri, rj, Ii,
                        wall ? 0.0 : Ij, &hs, &rhs, dt);
                };
                using F = std::false_type;
                using Tr = std::true_type;
                auto with_roll = [&](auto T, auto C) {
                    switch (roll) {
                        case RollingModel::none: call(T, std::integral_constant<RollingModel, RollingModel::none>{}, C); break;
                        case RollingModel::relative: call(T, std::integral_constant<RollingModel, RollingModel::relative>{}, C); break;
                        case RollingModel::own_spin: call(T, std::integral_constant<RollingModel, RollingModel::own_spin>{}, C); break;
                        case RollingModel::epsd: call(T, std::integral_constant<RollingModel, RollingModel::epsd>{}, C); break;
                    }
                };
                if (tang) { if (clamp) with_roll(Tr{}, Tr{}); else with_roll(Tr{}, F{}); }
                else { if (clamp) with_roll(F{}, Tr{}); else with_roll(F{}, F{}); }
                if (tang && (c.force + c.fn * g.n).norm() >= 0.999999 * pc.mu_s * std::abs(c.fn)) ++sliding;
                ref[l] = {c, hs, g.delta / (wall ? ri : std::min(ri, rj)), rhs};
            }
            kern.fn(b, dt);
            for (int l = 0; l < b.n; ++l) {
                SCOPED_TRACE(std::string(kern.isa) + (wall ? " wall" : " pair") + " variant " + std::to_string(variant) + " lane " + std::to_string(l));
                const auto& r = ref[l];
                const double fs = r.c.force.norm() + 1e-30, ts = r.c.torque_i.norm() + r.c.torque_j.norm() + 1e-30;
                EXPECT_LT((Vec3(b.fx[l], b.fy[l], b.fz[l]) - r.c.force).norm(), 1e-9 * fs);
                EXPECT_LT((Vec3(b.tix[l], b.tiy[l], b.tiz[l]) - r.c.torque_i).norm(), 1e-9 * ts);
                if (!wall) {
                    EXPECT_LT((Vec3(b.tjx[l], b.tjy[l], b.tjz[l]) - r.c.torque_j).norm(), 1e-9 * ts);
                }
                if (tang) {
                    EXPECT_LT((Vec3(b.hx[l], b.hy[l], b.hz[l]) - r.h).norm(), 1e-9 * (r.h.norm() + 1e-30));
                }
                if (roll == RollingModel::epsd) {
                    EXPECT_LT((Vec3(b.rhx[l], b.rhy[l], b.rhz[l]) - r.rh).norm(), 1e-9 * (r.rh.norm() + 1e-30));
                }
                EXPECT_NEAR(b.delta[l] / (wall ? b.ri[l] : std::min(b.ri[l], b.rj[l])), r.ov, 1e-12);
            }
            // The sample covers both sides of the Coulomb limit.
            if (tang) {
                EXPECT_GT(sliding, 3) << kern.isa;
                EXPECT_LT(sliding, b.n - 3) << kern.isa;
            }
        }
    }
}
}  // namespace

TEST(PairBatch, MatchesTheScalarLawInEveryInstructionSet) { check_batch_against_scalar(false); }

// The wall stage's lanes (sim/wall_stage.cpp): the same law with r* = R_i, m* = m_i, the contact
// point on the wall and j's inputs NaN (so that a lane reading them fails).
TEST(WallBatch, MatchesTheScalarWallLawInEveryInstructionSet) { check_batch_against_scalar(true); }

// The uniform bed's kernel builds (pair_batch_body's Uniform: one radius, mass and inverse
// moment of inertia for every particle, read from the batch's uniform_* instead of the lanes)
// against the general builds of the same instruction set on such a batch: every output equal
// bit for bit (the same expressions; the compiler only takes r* and m* out of the loop).
TEST(PairBatch, UniformBuildsGiveTheGeneralBuildsBits) {
    using namespace hopper;
    using namespace hopper::simd;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-1, 1), pos(0, 1);
    const double dt = 2e-5, r = 0.0025, m = 2460 * 4.18879 * r * r * r, iinv = 1 / (0.4 * m * r * r);
    const PairConstants pc = make_pair_constants(material(1e8, 0.25, 2460), material(1e8, 0.25, 2460), Interaction{0.5, 0.5, 0.05});
    for (int variant = 0; variant < 16; ++variant) {
        const bool tang = variant & 8, clamp = variant & 1;
        const RollingModel roll = RollingModel((variant >> 1) & 3);
        const auto general = pair_batch_kernels(tang, roll, clamp), uniform = pair_batch_kernels(tang, roll, clamp, true);
        ASSERT_EQ(general.size(), uniform.size());
        for (std::size_t k = 0; k < general.size(); ++k) {
            auto a = std::make_unique<PairBatch>();
            for (int l = 0; l < PairBatch::kLanes; ++l) {
                Vec3 n(u(rng), u(rng), u(rng));
                n.normalize();
                const Vec3 d = (2 * r - (0.001 + 0.05 * pos(rng)) * r) * n;
                a->dx[l] = d.x(); a->dy[l] = d.y(); a->dz[l] = d.z(); a->d2[l] = d.squaredNorm();
                a->ri[l] = a->rj[l] = r; a->mi[l] = a->mj[l] = m; a->ii[l] = a->ij[l] = iinv;
                a->vx[l] = u(rng); a->vy[l] = u(rng); a->vz[l] = u(rng);
                a->wix[l] = 50 * u(rng); a->wiy[l] = 50 * u(rng); a->wiz[l] = 50 * u(rng);
                a->wjx[l] = 50 * u(rng); a->wjy[l] = 50 * u(rng); a->wjz[l] = 50 * u(rng);
                const double hs = std::pow(10.0, -7 + 4 * pos(rng)), rs = std::pow(10.0, -8 + 5 * pos(rng));
                a->hx[l] = hs * u(rng); a->hy[l] = hs * u(rng); a->hz[l] = hs * u(rng);
                a->rhx[l] = rs * u(rng); a->rhy[l] = rs * u(rng); a->rhz[l] = rs * u(rng);
                a->ys[l] = pc.y_star; a->gs[l] = pc.g_star; a->damp[l] = pc.damp; a->mus[l] = pc.mu_s; a->mur[l] = pc.mu_r;
                a->ton[l] = pc.t_over_n; a->etr[l] = pc.eta_r;
            }
            auto b = std::make_unique<PairBatch>(*a);
            // The uniform build must not read the lanes' radii, masses and inverses.
            for (int l = 0; l < PairBatch::kLanes; ++l) b->ri[l] = b->rj[l] = b->mi[l] = b->mj[l] = b->ii[l] = b->ij[l] = std::nan("");
            b->uniform_r = r; b->uniform_m = m; b->uniform_ii = iinv;
            a->n = b->n = 64;  // whole vectors, as the force pass calls them
            general[k].fn(*a, dt);
            uniform[k].fn(*b, dt);
            SCOPED_TRACE(std::string(general[k].isa) + " variant " + std::to_string(variant));
            auto same = [](const double* x, const double* y) { return std::memcmp(x, y, sizeof(double) * PairBatch::kLanes) == 0; };
            EXPECT_TRUE(same(a->fx, b->fx) && same(a->fy, b->fy) && same(a->fz, b->fz));
            EXPECT_TRUE(same(a->tix, b->tix) && same(a->tiy, b->tiy) && same(a->tiz, b->tiz));
            EXPECT_TRUE(same(a->tjx, b->tjx) && same(a->tjy, b->tjy) && same(a->tjz, b->tjz));
            EXPECT_TRUE(same(a->hx, b->hx) && same(a->hy, b->hy) && same(a->hz, b->hz));
            EXPECT_TRUE(same(a->rhx, b->rhx) && same(a->rhy, b->rhy) && same(a->rhz, b->rhz));
            EXPECT_TRUE(same(a->delta, b->delta));
            // And the law is not trivially zero: forces of the size of the overlaps'.
            double fsum = 0;
            for (int l = 0; l < PairBatch::kLanes; ++l) fsum += std::abs(a->fx[l]) + std::abs(a->fy[l]) + std::abs(a->fz[l]);
            EXPECT_GT(fsum, 1.0);
        }
    }
}

// The AVX-512 stages of the SIMD layer (simd/stages.h: pack, gather, store, drift, kick)
// against their scalar twins: a polydisperse bed raining into a box, two materials (per-lane
// pair constants) and one, two threads, with friction and rolling friction: the states after
// 12,000 steps must be equal bit for bit (both compute every input with the same operations;
// only the batch boundaries differ, which no lane sees since the kernel always runs whole
// vectors). Without the padding to whole vectors this failed (a torque 1e-22 N m off at step
// 4,977). Where the CPU (or HOPPER_SIMD) allows no AVX-512, both runs take the scalar twins:
// the scalar path still runs and prints its hashes on every machine.
//
// A second pair of runs sorts the particles at every rebuild (the grid order, the parallel
// permutation, the run scan) and removes every 7th particle at step 6,000 (a batch's padding
// lanes then may hold indices of removed particles; 185 particles leave the drift and the kick
// a tail that is not a whole vector).
namespace {
/// The raining bed of the bit-comparison tests, 12,000 steps; sorted: particles reordered at
/// every rebuild and every 7th removed at step 6,000. Returns the state hash, the contacts and
/// the particles left.
struct BedRun {
    std::uint64_t hash;
    std::size_t contacts, left;
};
BedRun run_bed(bool vec, bool sorted, int nmat, hopper::RollingModel roll) {
    const auto glass = material(1e8, 0.25, 2460);
    auto model = bare_model(glass, 2e-5);
    if (nmat == 2) model.materials.push_back(material(5e7, 0.3, 2460));
    model.vector_pack = vec;
    model.rolling_model = roll;
    if (sorted) model.sort_threshold = 64;
    const auto p = raining_box(model, 11, nmat);
    hopper::Simulation sim(model, p);
    for (int s = 0; s < 12000; ++s) {
        EXPECT_EQ(sim.step(), hopper::StepStatus::ok) << sim.report().cause;
        if (sorted && s == 6000) {
            std::vector<char> keep(sim.particles().size(), 1);
            for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = sim.particles().id[i] % 7 != 3;
            sim.remove_particles(keep);
        }
    }
    return {sim.state_hash(), sim.contacts(), sim.particles().size()};
}
}  // namespace

// The scatter stage: the AVX-512 rows (eight lanes transposed, two 32-byte additions per
// particle) against the scalar twin's, bit for bit, on a batch of 61 lanes (a tail that is not a
// whole vector) with runs of one owner, partners repeated within a vector, and partners outside
// the thread's rows (left to the caller as ghosts: their rows must stay untouched).
TEST(PairBatch, ScatterStagesGiveTheScalarRows) {
    using hopper::simd::PairBatch;
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    auto b = std::make_unique<PairBatch>();
    constexpr std::uint32_t N = 40, lo = 4, hi = 30;
    b->n = 61;
    std::uint32_t owner = lo;
    for (int l = 0; l < PairBatch::kLanes; ++l) {
        if (rng() % 3 == 0 && owner + 1 < hi) ++owner;  // runs of one owner, as the list gives them
        b->i[l] = owner;
        b->j[l] = std::uint32_t(rng() % N);             // some below lo or past hi: ghosts
        if (b->j[l] == owner) b->j[l] = (owner + 1) % N;
        b->fx[l] = u(rng); b->fy[l] = u(rng); b->fz[l] = u(rng) * 1e-7;
        b->tix[l] = u(rng) * 1e-3; b->tiy[l] = u(rng); b->tiz[l] = -0.0;
        b->tjx[l] = u(rng) * 1e3; b->tjy[l] = u(rng); b->tjz[l] = u(rng);
    }
    // 64-byte aligned rows with a marker in the rows outside [lo, hi).
    auto aligned = [](std::vector<double>& v) {
        auto p = reinterpret_cast<std::uintptr_t>(v.data());
        return reinterpret_cast<double*>((p + 63) & ~std::uintptr_t(63));
    };
    std::vector<double> a(8 * N + 8), c(8 * N + 8);
    for (auto* v : {&a, &c})
        for (std::uint32_t q = 0; q < N; ++q)
            for (int k = 0; k < 8; ++k) aligned(*v)[8 * q + k] = (q < lo || q >= hi) ? 42.0 : 0.0;
    hopper::simd::scatter_scalar(*b, aligned(a), lo, hi);
    const auto& st = hopper::simd::stages(true);
    std::printf("[measured] scatter stage %s\n", st.name);
    st.scatter(*b, aligned(c), lo, hi);
    const double* ra = aligned(a);
    const double* rc = aligned(c);
    EXPECT_EQ(std::memcmp(ra, rc, 8 * N * sizeof(double)), 0);
    // The sums themselves: f on i, -f on j (own rows only), zero padding, markers kept.
    for (std::uint32_t q = 0; q < N; ++q) {
        double fx = 0;
        for (int l = 0; l < b->n; ++l) {
            if (b->i[l] == q) fx += b->fx[l];
            if (b->j[l] == q && q >= lo && q < hi) fx -= b->fx[l];
        }
        if (q < lo || q >= hi) {
            EXPECT_EQ(rc[8 * q], 42.0) << q;
            continue;
        }
        EXPECT_NEAR(rc[8 * q], fx, 1e-12) << q;
        EXPECT_EQ(rc[8 * q + 3], 0.0);
        EXPECT_EQ(rc[8 * q + 7], 0.0);
        EXPECT_FALSE(std::signbit(rc[8 * q + 3]));
    }
}

// The same comparison for the other rolling models (EDEM's own-spin torque, the epsd spring
// with its per-contact history through gather, store, pack, compaction and rebuilds).
TEST(PairBatch, VectorStagesGiveTheScalarBitsForEveryRollingModel) {
    for (auto roll : {hopper::RollingModel::own_spin, hopper::RollingModel::epsd}) {
        const BedRun a = run_bed(false, true, 1, roll), b = run_bed(true, true, 1, roll);
        std::printf("[measured] rolling model %s, sorted, 1/7 removed: %zu particles, %zu contacts, state hash scalar %016llx, "
                    "vector %016llx\n", hopper::rolling_model_name(roll), b.left, b.contacts, (unsigned long long)a.hash,
                    (unsigned long long)b.hash);
        EXPECT_GT(b.contacts, 250u);
        EXPECT_EQ(a.hash, b.hash) << hopper::rolling_model_name(roll);
    }
}

// The two ways the force pass sums its forces (rows of force sums below
// detail::force_rows_max particles; above it the pairs, ghosts and walls add to f and t, which
// the drift zeroes) give the same bits: the raining bed both ways, with its rebuilds, sorting
// and removals, two materials, two threads (the ghosts), scalar and vector stages.
TEST(PairBatch, ForceRowsGiveTheDirectSumsBits) {
    const std::size_t keep = hopper::detail::force_rows_max;
    for (int vec = 0; vec < 2; ++vec) {
        hopper::detail::force_rows_max = keep;
        const BedRun a = run_bed(vec == 1, true, 2, hopper::RollingModel::own_spin);
        hopper::detail::force_rows_max = 0;
        const BedRun b = run_bed(vec == 1, true, 2, hopper::RollingModel::own_spin);
        hopper::detail::force_rows_max = keep;
        std::printf("[measured] %s stages: state hash with force rows %016llx, direct %016llx (%zu contacts)\n",
                    vec ? "vector" : "scalar", (unsigned long long)a.hash, (unsigned long long)b.hash, a.contacts);
        EXPECT_GT(a.contacts, 250u);
        EXPECT_EQ(a.hash, b.hash);
    }
}

TEST(PairBatch, VectorPackGivesTheScalarBits) {
    const bool avx512 = hopper::simd::stages(true).pack != &hopper::simd::pack_scalar;
    std::printf("[measured] SIMD: kernel %s, stages %s (HOPPER_SIMD caps them)\n", hopper::contact_kernel_isa(),
                hopper::simd::stages(true).name);
    for (int sorted = 0; sorted < 2; ++sorted)
        for (int nmat : {1, 2}) {
            const BedRun a = run_bed(false, sorted, nmat, hopper::RollingModel::relative);
            const BedRun b = run_bed(true, sorted, nmat, hopper::RollingModel::relative);
            std::printf("[measured] %s, %d material(s): %zu particles, %zu contacts at the end, state hash scalar %016llx, vector %016llx\n",
                        sorted ? "sorted, 1/7 removed" : "unsorted", nmat, b.left, b.contacts, (unsigned long long)a.hash,
                        (unsigned long long)b.hash);
            EXPECT_GT(b.contacts, 250u) << "the bed should be dense";
            EXPECT_EQ(a.hash, b.hash) << nmat << " material(s), sorted " << sorted;
        }
    // The switch itself: the vector stages are in use where the CPU allows them.
    auto model = bare_model(material(1e8, 0.25, 2460), 2e-5);
    for (int vec = 0; vec < 2; ++vec) {
        model.vector_pack = vec == 1;
        hopper::Simulation sim(model, raining_box(model, 11, 1));
        EXPECT_EQ(sim.vector_pack_active(), vec == 1 && avx512);
    }
}

// A checkpoint of a bed with the epsd rolling springs resumes bit for bit (the springs are
// saved by name beside the tangential ones, and follow the pairs through rebuilds).
TEST(PairBatch, EpsdCheckpointResumesBitForBit) {
    auto model = bare_model(material(1e8, 0.25, 2460), 2e-5);
    model.rolling_model = hopper::RollingModel::epsd;
    model.threads = 2;
    const auto p = raining_box(model, 5, 1);
    hopper::Simulation a(model, p);
    for (int s = 0; s < 6000; ++s) ASSERT_EQ(a.step(), hopper::StepStatus::ok);
    hopper::Archive ar;
    a.save(ar);
    for (int s = 0; s < 3000; ++s) ASSERT_EQ(a.step(), hopper::StepStatus::ok);
    hopper::Simulation b(model, p);
    ASSERT_EQ(b.load(ar), "");
    for (int s = 0; s < 3000; ++s) ASSERT_EQ(b.step(), hopper::StepStatus::ok);
    EXPECT_EQ(a.state_hash(), b.state_hash());
    EXPECT_EQ(a.pair_list().rhist.size(), a.pair_list().j.size());
    // A scene with another rolling model refuses the checkpoint instead of resuming wrongly.
    model.rolling_model = hopper::RollingModel::own_spin;
    hopper::Simulation c(model, p);
    EXPECT_NE(c.load(ar), "");
}
