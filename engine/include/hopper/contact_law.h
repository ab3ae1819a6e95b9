// Hertz-Mindlin (no-slip) contact law of the seed's Table 1, built from named parts:
// normal (Hertz), normal damping, tangential spring with history and damping, Coulomb limit,
// rolling resistance (three models, RollingModel). See docs/contact-model.md.
#pragma once

#include "hopper/types.h"

#include <cmath>
#include <vector>

namespace hopper {

/// Elastic properties of one material.
struct Material {
    std::string name;
    double youngs_modulus = 1e8;  ///< Y (unit: Pa)
    double poisson_ratio = 0.25;  ///< nu (unit: -)
    double density = 2460.0;      ///< rho (unit: kg/m^3); unused for walls
};

/// Interaction coefficients of one contact class (particle-particle or particle-wall).
struct Interaction {
    double restitution = 0.99;      ///< e (unit: -), 0 < e <= 1
    double friction = 0.6;          ///< mu_s, Coulomb static friction (unit: -)
    double rolling_friction = 0.01; ///< mu_r (unit: -)
    /// RollingModel::epsd: viscous damping ratio eta_r of the rolling spring while it is below
    /// its plastic limit (Ai et al. 2011; 0.3 there) (unit: -)
    double rolling_damping = 0.3;
};

/// Rolling resistance models (docs/contact-model.md). Each contact class's mu_r scales it.
enum class RollingModel : int {
    none = 0,      ///< no rolling torque (chosen by itself when every mu_r is 0)
    /// M_r,i = -mu_r |F_n| R_i w_rel/|w_rel| on i and the opposite direction (with R_j) on j,
    /// w_rel = w_i - w_j: resists the relative spin only (hopperdem before session 6).
    relative = 1,
    /// EDEM's standard model, a constant directional torque from each particle's own spin:
    /// M_r,i = -mu_r |F_n| R_i w_i/|w_i| on i, M_r,j = -mu_r |F_n| R_j w_j/|w_j| on j.
    own_spin = 2,
    /// Elastic-plastic spring-dashpot (Ai et al. 2011, model C; LIGGGHTS' epsd): a torque
    /// spring per contact, M += k_r w_roll dt with k_r = k_t R*^2 (k_t the tangential
    /// stiffness, as LIGGGHTS' epsd2) and w_roll the relative spin less its twist about the
    /// normal, capped at mu_r |F_n| R*; while below the cap a dashpot C_r = 2 eta_r sqrt(I_r k_r)
    /// (I_r = 1/(1/I_i' + 1/I_j'), I' = I + m r^2 = 3.5 I about the contact point of a solid
    /// sphere). -(M + C_r w_roll) on i, the opposite on j.
    epsd = 3,
};
/// The model's scene-file word: "none", "relative", "own_spin", "epsd".
inline const char* rolling_model_name(RollingModel m) {
    switch (m) {
        case RollingModel::relative: return "relative";
        case RollingModel::own_spin: return "own_spin";
        case RollingModel::epsd: return "epsd";
        default: return "none";
    }
}

/// Pair constants of Table 1 precomputed for one (material, material) pair.
struct PairConstants {
    double y_star = 0;     ///< effective Young's modulus Y* (unit: Pa)
    double g_star = 0;     ///< effective shear modulus G* (unit: Pa)
    double beta = 0;       ///< -ln(e)/sqrt(ln^2 e + pi^2) >= 0 (sign flipped from Table 1)
    double damp = 0;       ///< 2 sqrt(5/6) beta (unit: -)
    double mu_s = 0;       ///< static friction coefficient
    double mu_r = 0;       ///< rolling friction coefficient
    double eta_r = 0;      ///< rolling viscous damping ratio (RollingModel::epsd)
    double t_over_n = 0;   ///< sqrt(S_t / S_n) = sqrt(4 G* / Y*): tangential damping from the normal one
};

/// 1/Y* = (1-v_i^2)/Y_i + (1-v_j^2)/Y_j.
inline double effective_youngs(const Material& a, const Material& b) {
    return 1.0 / ((1 - a.poisson_ratio * a.poisson_ratio) / a.youngs_modulus +
                  (1 - b.poisson_ratio * b.poisson_ratio) / b.youngs_modulus);
}
/// 1/G* = 2(2-v_i)(1+v_i)/Y_i + 2(2-v_j)(1+v_j)/Y_j (Table 1 with its typo fixed).
inline double effective_shear(const Material& a, const Material& b) {
    return 1.0 / (2 * (2 - a.poisson_ratio) * (1 + a.poisson_ratio) / a.youngs_modulus +
                  2 * (2 - b.poisson_ratio) * (1 + b.poisson_ratio) / b.youngs_modulus);
}
/// Damping ratio magnitude from the restitution coefficient (Table 1's beta, made positive).
inline double damping_beta(double e) {
    if (e >= 1.0) return 0.0;
    const double le = std::log(e);
    return -le / std::sqrt(le * le + kPi * kPi);
}

inline PairConstants make_pair_constants(const Material& a, const Material& b,
                                         const Interaction& in) {
    PairConstants c;
    c.y_star = effective_youngs(a, b);
    c.g_star = effective_shear(a, b);
    c.beta = damping_beta(in.restitution);
    c.damp = 2.0 * std::sqrt(5.0 / 6.0) * c.beta;
    c.mu_s = in.friction;
    c.mu_r = in.rolling_friction;
    c.eta_r = in.rolling_damping;
    c.t_over_n = std::sqrt(4.0 * c.g_star / c.y_star);
    return c;
}

/// Which optional parts of the law a scene uses; chosen once, compiled into the kernel.
struct LawParts {
    bool tangential = true;   ///< any mu_s > 0: tangential spring with history
    /// The rolling model where any mu_r > 0, else none (the torque compiled out).
    RollingModel rolling = RollingModel::own_spin;
    bool record_force = false;///< sum of contact force magnitudes per particle
    bool clamp_normal = false;///< clamp the total normal force at zero (no attraction)
};

/// Inputs of one contact, in the frame of particle i. n points from i towards the other body.
struct ContactGeometry {
    Vec3 n;        ///< unit normal, from i towards j (or the wall)
    double delta;  ///< overlap (unit: m), > 0
    double li;     ///< lever arm of i to the contact point (unit: m)
    double lj;     ///< lever arm of j (0 for a wall)
};

/// Result of one contact: force on i (j gets the opposite), torques on i and j.
struct ContactResult {
    Vec3 force;     ///< on i (unit: N)
    Vec3 torque_i;  ///< (unit: N m)
    Vec3 torque_j;  ///< (unit: N m)
    double fn;      ///< normal force, signed (> 0 repulsive) (unit: N)
};

/// The contact kernel. r_eff = r*, m_eff = m*; vrel = v_i - v_j at the centres;
/// wi, wj angular velocities; xi the tangential spring history and rh the rolling spring
/// torque (Rolling = epsd), both updated in place. ri, rj are the radii used by the constant
/// torque models (rj = 0 and Ij = 0 for a wall).
template <bool Tangential, RollingModel Rolling, bool ClampNormal>
[[gnu::always_inline]] inline ContactResult hertz_mindlin(const PairConstants& pc, const ContactGeometry& g,
                                   double r_eff, double m_eff, const Vec3& vrel, const Vec3& wi,
                                   [[maybe_unused]] const Vec3& wj, [[maybe_unused]] double ri,
                                   [[maybe_unused]] double rj, [[maybe_unused]] double Ii,
                                   [[maybe_unused]] double Ij, [[maybe_unused]] Vec3* xi,
                                   [[maybe_unused]] Vec3* rh, [[maybe_unused]] double dt) {
    ContactResult out;
    const double sqrt_rd = std::sqrt(r_eff * g.delta);
    // Normal: F = 4/3 Y* sqrt(r*) delta^{3/2}; S_n = 2 Y* sqrt(r* delta).
    const double fn_el = (4.0 / 3.0) * pc.y_star * sqrt_rd * g.delta;
    const double sn = 2.0 * pc.y_star * sqrt_rd;
    const double vn = vrel.dot(g.n);  // > 0 approaching
    const double gn = pc.damp * std::sqrt(sn * m_eff);  // normal damping coefficient (unit: kg/s)
    double fn = fn_el + gn * vn;
    if constexpr (ClampNormal) fn = fn > 0 ? fn : 0.0;
    out.fn = fn;
    out.force = -fn * g.n;
    out.torque_i.setZero();
    out.torque_j.setZero();
    const double fn_abs = std::abs(fn);

    if constexpr (Tangential) {
        // Relative velocity of the contact point of i with respect to that of j.
        const Vec3 vc = vrel + (g.li * wi + g.lj * wj).cross(g.n);
        const Vec3 vt = vc - vc.dot(g.n) * g.n;
        // Keep the spring in the current tangent plane, with its length (rotation of history).
        Vec3 s = *xi;
        const double s2 = s.squaredNorm();
        if (s2 > 0) {
            s -= s.dot(g.n) * g.n;
            const double p2 = s.squaredNorm();
            if (p2 > 0) s *= std::sqrt(s2 / p2);
        }
        s += vt * dt;
        const double st = 8.0 * pc.g_star * sqrt_rd;
        const double gt = gn * pc.t_over_n;  // 2 sqrt(5/6) beta sqrt(S_t m*), without another sqrt
        Vec3 ft = -st * s - gt * vt;
        const double ft2 = ft.squaredNorm();
        const double limit = pc.mu_s * fn_abs;
        if (ft2 > limit * limit) {
            // Sliding: scale to the Coulomb limit and rescale the stored spring so that
            // spring + damping equals the limited force.
            ft *= limit / std::sqrt(ft2);
            s = -(ft + gt * vt) / st;
        }
        *xi = s;
        out.force += ft;
        const Vec3 nxft = g.n.cross(ft);
        out.torque_i = g.li * nxft;
        out.torque_j = g.lj * nxft;
    }

    if constexpr (Rolling == RollingModel::relative) {
        // M_r = -mu_r |F_n| R_i w_rel/|w_rel|, capped so that it cannot reverse the relative
        // rotation within one step (no chatter at rest).
        const Vec3 wrel = wi - wj;
        const double wn = wrel.norm();
        if (wn > 0 && pc.mu_r > 0) {
            const double mi = pc.mu_r * fn_abs * ri;
            const double mj = pc.mu_r * fn_abs * rj;
            const double rate = dt * (mi / Ii + (Ij > 0 ? mj / Ij : 0.0));
            const double scale = rate > wn ? wn / rate : 1.0;
            const Vec3 what = wrel / wn;
            out.torque_i -= (scale * mi) * what;
            out.torque_j += (scale * mj) * what;
        }
    } else if constexpr (Rolling == RollingModel::own_spin) {
        // Each particle against its own spin, M_r = -mu_r |F_n| R w/|w|, capped so that this
        // contact alone cannot reverse the spin within one step.
        auto own = [&](const Vec3& w, double r, double I) -> Vec3 {
            const double wn = w.norm();
            if (!(wn > 0 && pc.mu_r > 0 && I > 0)) return Vec3::Zero();
            const double m = pc.mu_r * fn_abs * r;
            const double rate = dt * m / I;
            const double scale = rate > wn ? wn / rate : 1.0;
            return -(scale * m / wn) * w;
        };
        out.torque_i += own(wi, ri, Ii);
        out.torque_j += own(wj, rj, Ij);
    } else if constexpr (Rolling == RollingModel::epsd) {
        // The rolling spring: the relative spin less its twist about the normal, k_r = k_t r*^2,
        // capped at mu_r |F_n| r* (the plastic limit).
        const Vec3 wrel = wi - wj;
        const Vec3 wroll = wrel - wrel.dot(g.n) * g.n;
        const double kr = 8.0 * pc.g_star * sqrt_rd * r_eff * r_eff;
        Vec3 m = *rh + (kr * dt) * wroll;
        const double mag = m.norm(), lim = pc.mu_r * fn_abs * r_eff;
        const bool plastic = mag > lim;
        if (plastic) m *= lim / mag;
        *rh = m;
        // The dashpot while the spring is elastic (Ij = 0: a wall, infinitely heavy).
        const double inv_ir = 1.0 / (3.5 * Ii) + (Ij > 0 ? 1.0 / (3.5 * Ij) : 0.0);
        const double cr = plastic ? 0.0 : 2.0 * pc.eta_r * std::sqrt(kr / inv_ir);
        const Vec3 mt = m + cr * wroll;
        out.torque_i -= mt;
        out.torque_j += mt;
    }
    return out;
}

/// What one contact dissipated in one step, by part of the law (unit: J; the energy ledger,
/// Model::energy_ledger).
struct ContactDissipation {
    double normal = 0;      ///< normal damping (and, with the clamp, the elastic energy not returned)
    double tangential = 0;  ///< tangential damping and Coulomb sliding
    double rolling = 0;     ///< rolling resistance
    /// Not dissipated but made by the law: the springs' stiffness follows the overlap (k_t = 8 G*
    /// sqrt(r* delta), k_r = k_t r*^2) with the spring held, which changes their stored energy
    /// with no work done (the incremental no-slip Mindlin spring is not conservative). > 0: the
    /// contact added energy.
    double stiffness = 0;
    ContactDissipation& operator+=(const ContactDissipation& d) {
        normal += d.normal; tangential += d.tangential; rolling += d.rolling; stiffness += d.stiffness;
        return *this;
    }
};

/// Hertz contact duration of a head-on elastic impact at approach speed v (unit: s).
inline double hertz_contact_time(double y_star, double r_eff, double m_eff, double v) {
    return 2.868 * std::pow(m_eff * m_eff / (r_eff * y_star * y_star * v), 0.2);
}
/// Hertz peak overlap of a head-on elastic impact at approach speed v (unit: m).
inline double hertz_max_overlap(double y_star, double r_eff, double m_eff, double v) {
    return std::pow(15.0 * m_eff * v * v / (16.0 * y_star * std::sqrt(r_eff)), 0.4);
}
/// Rayleigh time step of a sphere (unit: s).
inline double rayleigh_time(double radius, double density, double youngs, double nu) {
    const double g = youngs / (2 * (1 + nu));
    return kPi * radius * std::sqrt(density / g) / (0.1631 * nu + 0.8766);
}

}  // namespace hopper
