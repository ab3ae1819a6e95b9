// Shared helpers for the engine tests: small models and impacts without scene files.
#pragma once

#include "hopper/simulation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <random>

namespace hoptest {

using hopper::Vec3;

inline hopper::Material material(double Y, double nu, double rho) {
    hopper::Material m;
    m.youngs_modulus = Y;
    m.poisson_ratio = nu;
    m.density = rho;
    return m;
}

/// A model with no gravity, one particle material, no walls, frictionless and elastic.
inline hopper::Model bare_model(const hopper::Material& m, double dt) {
    hopper::Model model;
    model.materials = {m};
    model.wall_material = m;
    model.gravity = Vec3::Zero();
    model.dt = dt;
    model.particle_particle = {1.0, 0.0, 0.0};
    model.particle_wall = {1.0, 0.0, 0.0};
    model.threads = 1;
    return model;
}

inline hopper::Wall plane_wall(const Vec3& point, const Vec3& normal) {
    hopper::Wall w;
    w.kind = hopper::Wall::Kind::plane;
    w.name = "plane";
    w.plane.point = point;
    w.plane.normal = normal.normalized();
    return w;
}

/// An open box of side L (floor and four side walls) with gravity, two threads and friction,
/// and 216 polydisperse spheres (d = 5 mm +- 30 %) in a 6 x 6 x 6 lattice above its floor with
/// random velocities up to 0.3 m/s: they rain down, settle and rattle (lists, packing tests).
/// Particle k gets material k % nmat (model.materials must hold that many).
inline hopper::Particles raining_box(hopper::Model& model, unsigned seed, int nmat = 1, double L = 0.04) {
    model.particle_particle = {0.9, 0.6, 0.01};
    model.particle_wall = {0.9, 0.6, 0.05};
    model.gravity = Vec3(0, 0, -9.81);
    model.threads = 2;
    model.walls = {plane_wall(Vec3(0, 0, 0), Vec3::UnitZ()), plane_wall(Vec3(0, 0, 0), Vec3::UnitX()),
                   plane_wall(Vec3(L, 0, 0), -Vec3::UnitX()), plane_wall(Vec3(0, 0, 0), Vec3::UnitY()),
                   plane_wall(Vec3(0, L, 0), -Vec3::UnitY())};
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(-1, 1);
    hopper::Particles p;
    std::uint32_t id = 0;
    for (int iz = 0; iz < 6; ++iz)
        for (int ix = 0; ix < 6; ++ix)
            for (int iy = 0; iy < 6; ++iy, ++id)
                p.add(Vec3(0.0035 + ix * 0.0062, 0.0035 + iy * 0.0062, 0.004 + iz * 0.008), Vec3(u(rng), u(rng), u(rng)) * 0.3,
                      Vec3::Zero(), 0.005 * (1 + 0.3 * u(rng)), model.materials[0].density, std::uint16_t(id % std::uint32_t(nmat)), id);
    return p;
}

/// Measured quantities of one impact, read step by step.
struct Impact {
    double duration = 0;     ///< time with a nonzero contact force (unit: s)
    double max_overlap = 0;  ///< (unit: m)
    double max_force = 0;    ///< (unit: N)
};

/// Steps until the contact of particle 0 has ended, recording duration (interpolated at the
/// ends), peak overlap (from the distance to `other` or to the wall) and peak force.
template <class Overlap>
Impact run_impact(hopper::Simulation& sim, Overlap overlap, int max_steps) {
    Impact out;
    bool in = false;
    double t_start = 0;
    double prev_ov = overlap(sim), prev_t = sim.time();
    for (int s = 0; s < max_steps; ++s) {
        EXPECT_EQ(sim.step(), hopper::StepStatus::ok);
        const double ov = overlap(sim);
        const auto& p = sim.particles();
        const Vec3 fc = p.f[0] - p.mass[0] * sim.model().gravity;
        out.max_overlap = std::max(out.max_overlap, ov);
        out.max_force = std::max(out.max_force, fc.norm());
        if (!in && ov > 0) {
            in = true;
            t_start = prev_t + (sim.time() - prev_t) * (-prev_ov) / (ov - prev_ov);
        } else if (in && ov <= 0) {
            const double t_end = prev_t + (sim.time() - prev_t) * prev_ov / (prev_ov - ov);
            out.duration = t_end - t_start;
            return out;
        }
        prev_ov = ov;
        prev_t = sim.time();
    }
    ADD_FAILURE() << "contact did not end within " << max_steps << " steps";
    return out;
}

inline double pair_overlap(const hopper::Simulation& sim) {
    const auto& p = sim.particles();
    return p.radius[0] + p.radius[1] - (p.x[1] - p.x[0]).norm();
}

}  // namespace hoptest
