// Shared helpers for the engine tests: small models and impacts without scene files.
#pragma once

#include "hopper/simulation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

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
