// The guards' measures of a state: energies (the energy guard of Model::max_energy_rise) and
// the state hash (bitwise identity of runs, resumes and code paths).
#include "hopper/simulation.h"

#include "hopper/hash.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace hopper {

void Simulation::reset_energy_guard() {
    e_valid_ = false;
    e_active_max_ = 0;
}

void Simulation::check_energy() {
    const Energies e = energies();
    const double total = e.total(), active = e.kinetic() + e.elastic;
    if (!e_valid_) {
        e_low_ = total;
        e_active_max_ = active;
        e_valid_ = true;
        return;
    }
    e_active_max_ = std::max(e_active_max_, active);
    const double rise = total - e_low_;
    // An absolute floor keeps round-off of a bed at rest (energies of 1e-12 J) from counting.
    if (rise > model_.max_energy_rise * e_active_max_ && rise > 1e-9 * double(std::max<std::size_t>(1, p_.size()))) {
        std::size_t at = 0;
        double ke_max = -1;
        for (std::size_t i = 0; i < p_.size(); ++i) {
            const double k = 0.5 * p_.mass[i] * p_.v[i].squaredNorm();
            if (k > ke_max) { ke_max = k; at = i; }
        }
        report_.status = StepStatus::energy_rising;
        report_.particle = p_.size() ? p_.id[at] : 0;
        report_.value = rise;
        std::ostringstream o;
        o << "the total energy rose by " << rise << " J (" << (e_active_max_ > 0 ? 100 * rise / e_active_max_ : 0.0)
          << " % of the largest kinetic plus elastic energy, " << e_active_max_ << " J) with no energy input; particle "
          << report_.particle << " has the largest kinetic energy";
        report_.cause = o.str();
        report_.remedy = "the time step is too large for the stiffest contacts (the integrator gains energy): reduce "
                         "simulation.dt or set it to \"auto\"; or lower a Young's modulus. simulation.max_energy_rise "
                         "sets the guard (0 turns it off)";
        return;
    }
    e_low_ = std::min(e_low_, total);
}

double Simulation::kinetic_energy() const {
    Energies e;
    for (std::size_t i = 0; i < p_.size(); ++i) {
        e.kinetic_translational += 0.5 * p_.mass[i] * p_.v[i].squaredNorm();
        e.kinetic_rotational += 0.5 * p_.inertia[i] * p_.w[i].squaredNorm();
    }
    return e.kinetic();
}

Energies Simulation::energies() const {
    Energies e;
    const std::size_t N = p_.size();
    for (std::size_t i = 0; i < N; ++i) {
        e.kinetic_translational += 0.5 * p_.mass[i] * p_.v[i].squaredNorm();
        e.kinetic_rotational += 0.5 * p_.inertia[i] * p_.w[i].squaredNorm();
        e.potential -= p_.mass[i] * model_.gravity.dot(p_.x[i]);
    }
    const std::size_t nm = model_.materials.size();
    const Vec3 L = model_.domain.length();
    const bool per = model_.domain.any_periodic();
    // A listed pair's elastic energy (its springs: null where the scene has none).
    auto pair_energy = [&](Index i, Index j, const Vec3& shift, const Vec3* hist, const Vec3* rhist) {
        const Vec3 d = p_.x[j] - p_.x[i] + shift;
        const double rs = p_.radius[i] + p_.radius[j];
        const double delta = rs - d.norm();
        if (delta <= 0) return;
        const auto& pc = pp_[p_.material[i] * nm + p_.material[j]];
        const double reff = p_.radius[i] * p_.radius[j] / rs;
        e.elastic += (8.0 / 15.0) * pc.y_star * std::sqrt(reff) * (delta * delta * std::sqrt(delta));  // delta^2.5 without pow
        if (hist) e.elastic += 0.5 * 8.0 * pc.g_star * std::sqrt(reff * delta) * hist->squaredNorm();
        // The rolling spring (RollingModel::epsd): |M|^2 / (2 k_r), k_r = k_t r*^2.
        if (rhist) e.elastic += 0.5 * rhist->squaredNorm() / (8.0 * pc.g_star * std::sqrt(reff * delta) * reff * reff);
    };
    for (std::size_t q = 0; q < loose_.size(); ++q)
        pair_energy(loose_.owner[q], loose_.j[q], Vec3::Zero(), loose_.hist.empty() ? nullptr : &loose_.hist[q],
                    loose_.rhist.empty() ? nullptr : &loose_.rhist[q]);
    for (std::size_t i = 0; i < N; ++i) {
        for (Index k = pairs_.offset[i]; k < pairs_.offset[i + 1]; ++k)
            pair_energy(Index(i), pairs_.j[k], per ? image_shift(pairs_.image[k], L) : Vec3::Zero(),
                        pairs_.hist.empty() ? nullptr : &pairs_.hist[k], pairs_.rhist.empty() ? nullptr : &pairs_.rhist[k]);
        for (Index k = wlist_.offset[i]; k < wlist_.offset[i + 1]; ++k) {
            const Wall& wall = model_.walls[wlist_.wall[k]];
            if (!wall.enabled) continue;
            const WallPoint wp = wall.closest(p_.x[i], wlist_.elem[k]);
            const double delta = p_.radius[i] - std::sqrt(wp.dist2);
            if (delta <= 0) continue;
            const auto& pc = pw_[p_.material[i]];
            e.elastic += (8.0 / 15.0) * pc.y_star * std::sqrt(p_.radius[i]) * (delta * delta * std::sqrt(delta));
            if (!wlist_.hist.empty())
                e.elastic += 0.5 * 8.0 * pc.g_star * std::sqrt(p_.radius[i] * delta) * wlist_.hist[k].squaredNorm();
            if (!wlist_.rhist.empty()) {
                const double ri = p_.radius[i];
                e.elastic += 0.5 * wlist_.rhist[k].squaredNorm() / (8.0 * pc.g_star * std::sqrt(ri * delta) * ri * ri);
            }
        }
    }
    return e;
}

std::uint64_t Simulation::state_hash() const {
    std::uint64_t h = fnv1a(p_.x.data(), p_.x.size() * sizeof(Vec3));
    h = fnv1a(p_.v.data(), p_.v.size() * sizeof(Vec3), h);
    return fnv1a(p_.w.data(), p_.w.size() * sizeof(Vec3), h);
}

}  // namespace hopper
