// The energy ledger's accounting of one contact over one step (Model::energy_ledger; ledger.cpp,
// pair_stage.cpp). Private to the engine.
#pragma once

#include "hopper/contact_law.h"

namespace hopper {

/// One contact's law as the step evaluated it: its geometry, the law's outputs (hertz_mindlin or
/// the contact kernel: force on i, torques on i and j) and its springs before and after.
struct ContactStep {
    Vec3 n = Vec3::Zero();     ///< from i towards j (or the wall)
    double delta = 0;          ///< overlap now (unit: m)
    double delta_old = 0;      ///< overlap at the step's start, the drift undone (<= 0: a new contact)
    double r_eff = 0, li = 0, lj = 0;
    double y_star = 0, g_star = 0;
    Vec3 force = Vec3::Zero(), torque_i = Vec3::Zero(), torque_j = Vec3::Zero();
    double s2_old = 0, s2_new = 0;  ///< |tangential spring|^2 before and after the step
    double m2_old = 0, m2_new = 0;  ///< |rolling spring torque|^2 before and after (epsd)
};

/// What the contact takes out of the particles and its springs in the step: the work of its
/// forces and torques over dt at the full-step velocities vf = v_i - v_j, wfi, wfj (centred in
/// time: the force acts from one half step to the next), less the change of its springs'
/// stored energy (1/2 k_t |s|^2, |M|^2 / (2 k_r) at this step's stiffness); the normal part counts
/// the force beyond Hertz's. The stored energy the stiffness change from delta_old to delta makes
/// comes apart (ContactDissipation::stiffness). docs/accuracy.md.
inline ContactDissipation contact_work(const ContactStep& c, bool tangential, RollingModel rolling, const Vec3& vf,
                                       const Vec3& wfi, const Vec3& wfj, double dt) {
    ContactDissipation d;
    const double sqrt_rd = std::sqrt(c.r_eff * c.delta);
    const double sqrt_rd_old = c.delta_old > 0 ? std::sqrt(c.r_eff * c.delta_old) : sqrt_rd;
    const double fn = -c.force.dot(c.n);
    const double fn_el = (4.0 / 3.0) * c.y_star * sqrt_rd * c.delta;
    // The normal force beyond Hertz's does -(F_n - F_el) vn dt on the pair.
    d.normal = (fn - fn_el) * vf.dot(c.n) * dt;
    Vec3 tq_i = Vec3::Zero(), tq_j = Vec3::Zero();
    if (tangential) {
        // The tangential force and its torques do ft.vc dt on the pair (vc: the contact points'
        // relative velocity; ft is normal to n).
        const Vec3 ft = c.force + fn * c.n;
        const Vec3 vc = vf + (c.li * wfi + c.lj * wfj).cross(c.n);
        const double st = 8.0 * c.g_star * sqrt_rd, st_old = 8.0 * c.g_star * sqrt_rd_old;
        d.tangential = -ft.dot(vc) * dt - 0.5 * st * (c.s2_new - c.s2_old);
        d.stiffness += 0.5 * (st - st_old) * c.s2_old;
        const Vec3 nxft = c.n.cross(ft);
        tq_i = c.li * nxft;
        tq_j = c.lj * nxft;
    }
    if (rolling != RollingModel::none) {
        const Vec3 mi = c.torque_i - tq_i, mj = c.torque_j - tq_j;
        d.rolling = -(mi.dot(wfi) + mj.dot(wfj)) * dt;
        if (rolling == RollingModel::epsd) {
            // The spring holds its torque: |M|^2 / (2 k_r) also changes with k_r.
            const double r2 = c.r_eff * c.r_eff;
            const double kr = 8.0 * c.g_star * sqrt_rd * r2, kr_old = 8.0 * c.g_star * sqrt_rd_old * r2;
            d.rolling -= 0.5 * (c.m2_new - c.m2_old) / kr;
            d.stiffness += 0.5 * c.m2_old * (1.0 / kr - 1.0 / kr_old);
        }
    }
    return d;
}

}  // namespace hopper
