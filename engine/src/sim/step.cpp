// The step and its stages (simulation.h): drift, list rebuild, the force pass (pair contacts,
// then per row block the ghost merge, the wall contacts and the closing gravity and kick),
// the guards. The pair and wall contact stages are in pair_stage.cpp and wall_stage.cpp.
#include "hopper/simulation.h"

#include "sim/workspace.h"

#include <algorithm>
#include <chrono>
#include <sstream>

namespace hopper {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

StepStatus Simulation::step() {
    drift();
    if (need_rebuild_) list_rebuild();
    else if (skin_used_) lists_update();
    if (ledger_.on) keep_springs();
    force_pass(&Simulation::gravity_and_kick);
    if (ledger_.on) (this->*ws_->ledger)();  // the energy ledger (ledger.cpp)
    check_guards();
    return report_.status;
}

void Simulation::compute_forces() {
    if (need_rebuild_) list_rebuild();
    else if (skin_used_) lists_update();
    force_pass(&Simulation::gravity);
}

void Simulation::drift() {
    // Half kick with the last forces, then the drift; each particle is checked against its
    // share of the skin. The rows of the force passes: each thread drifts the particles whose
    // forces it writes (a particle's data crossing between the two cores costs more than the
    // drift itself). The force pass sums its forces in rows of its own (Workspace::ft), which
    // the closing stage moves into f and t; above the rows' size it adds to f and t, which the
    // drift then zeroes.
    const auto t0 = Clock::now();
    const std::size_t N = p_.size();
    const double* share = share_.size() == N ? share_.data() : nullptr;
    if (model_.skin_steps > 0 && !share) need_rebuild_ = true;
    simd::DriftArgs da;
    da.x = raw(p_.x); da.v = raw(p_.v); da.w = raw(p_.w); da.f = raw(p_.f); da.t = raw(p_.t); da.x0 = raw(x_at_build_);
    da.im = p_.inv_mass.data(); da.ii = p_.inv_inertia.data(); da.share = share;
    da.trigger = 0.25 * skin_ * skin_;  // (skin/2)^2
    da.half = 0.5 * model_.dt;
    da.dt = model_.dt;
    const bool zero = !ws_->force_rows(N);
    da.zero = zero;
    if (zero && !ws_->ft.empty()) { ws_->ft.clear(); ws_->ft.shrink_to_fit(); }  // a bed grown past the rows' size
    // The pack's rows of positions and radii, written as the positions change.
    const bool rows = ws_->pack_rows();
    if (rows) { da.xr = ws_->xr_rows(N); da.r = p_.radius.data(); }
    // The gather's rows of velocities, masses and inverse moments of inertia, the same way.
    const bool body = ws_->body_rows(N);
    if (body) { da.vw = ws_->vw_rows(N); da.m = p_.mass.data(); }
    else if (!ws_->vw.empty()) { ws_->vw.clear(); ws_->vw.shrink_to_fit(); }  // a bed grown past the rows' size
    const simd::DriftFn stage = ws_->stages->drift;
    // The movers are recorded where the lists may be updated for them alone (lists_update).
    const std::size_t cap = model_.local_update_max > 0 && share ? model_.local_update_max + 1 : 0;
    const auto T = std::size_t(pool_->size());
    ws_->nmovers.assign(T, 0);
    if (ws_->movers.size() < T) ws_->movers.resize(T);
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        simd::DriftArgs a = da;
        auto& m = ws_->movers[std::size_t(tid)];
        if (m.size() < cap) m.resize(cap);
        a.movers = m.data();
        a.cap = cap;
        ws_->nmovers[std::size_t(tid)] = stage(a, b, e);
    });
    for (std::size_t n : ws_->nmovers) skin_used_ |= (n != 0);
    ws_->forces_zeroed = zero;
    ws_->xr_fresh = rows;
    ws_->vw_fresh = body;
    time_ += model_.dt;
    ++steps_;
    open_due_gates();
    prof_.drift += seconds_since(t0);
}

void Simulation::force_pass(void (Simulation::*closing)(std::size_t, std::size_t, int)) {
    pair_contacts();
    // Per block of rows (owner only: no race), one pass with no barrier between the stages.
    const std::size_t N = p_.size();
    const auto walls = ws_->walls;
    // The stages' times as thread 0 (the caller) sees them: no clock reads on the other threads.
    std::array<double, 3> took{0, 0, 0};
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        if (tid != 0) {
            merge_ghosts(b, e, tid);
            (this->*walls)(b, e, tid);
            (this->*closing)(b, e, tid);
            return;
        }
        const auto t0 = Clock::now();
        merge_ghosts(b, e, tid);
        const auto t1 = Clock::now();
        (this->*walls)(b, e, tid);
        const auto t2 = Clock::now();
        (this->*closing)(b, e, tid);
        const auto t3 = Clock::now();
        took = {std::chrono::duration<double>(t1 - t0).count(), std::chrono::duration<double>(t2 - t1).count(),
                std::chrono::duration<double>(t3 - t2).count()};
    });
    ws_->xr_fresh = false;  // the next pass reads rows written after it
    ws_->vw_fresh = false;
    prof_.ghost_merge += took[0];
    prof_.wall_contacts += took[1];
    prof_.gravity_kick += took[2];
    max_overlap_ = 0;
    n_contacts_ = 0;
    for (std::size_t t = 0; t < ws_->max_overlap.size(); ++t) {
        if (ws_->max_overlap[t] > max_overlap_) max_overlap_at_ = ws_->max_overlap_at[t];
        max_overlap_ = std::max(max_overlap_, ws_->max_overlap[t]);
        n_contacts_ += ws_->contacts[t];
    }
}

void Simulation::merge_ghosts(std::size_t b, std::size_t e, int tid) {
    // The other threads' contributions to this block's particles, in thread order (the sums
    // are then the same for a given thread count, whatever the threads' timing).
    const int nbuf = int(ws_->max_overlap.size());
    if (nbuf <= 1) return;
    const bool rec = parts_.record_force;
    double* ft = ws_->ft_rows(p_.size());
    for (int t = 0; t < nbuf; ++t) {
        if (t == tid) continue;  // a thread's own ghosts lie outside its block
        for (const ContactGhost& gh : ws_->ghosts[t])
            if (gh.j >= b && gh.j < e) {
                if (ft) {
                    simd::add_ft_row(ft + 8 * std::size_t(gh.j), gh.f.x(), gh.f.y(), gh.f.z(), gh.t.x(), gh.t.y(), gh.t.z());
                } else {
                    p_.f[gh.j] += gh.f;
                    p_.t[gh.j] += gh.t;
                }
                if (rec) p_.force_sum[gh.j] += gh.fs;
            }
    }
}

void Simulation::gravity_and_kick(std::size_t b, std::size_t e, int tid) {
    // Gravity, then the step's closing half kick while the forces are at hand.
    if (b >= e) return;
    simd::KickArgs ka;
    ka.f = raw(p_.f); ka.t = raw(p_.t); ka.v = raw(p_.v); ka.w = raw(p_.w);
    ka.ft = ws_->ft_rows(p_.size());
    ka.m = p_.mass.data(); ka.im = p_.inv_mass.data(); ka.ii = p_.inv_inertia.data();
    ka.gx = model_.gravity.x(); ka.gy = model_.gravity.y(); ka.gz = model_.gravity.z();
    ka.half = 0.5 * model_.dt;
    ws_->nonfinite[tid] = ws_->stages->kick(ka, b, e);
}

void Simulation::gravity(std::size_t b, std::size_t e, int) {
    if (b >= e) return;
    double* F = raw(p_.f);
    double* T = raw(p_.t);
    const double* M = p_.mass.data();
    const double gx = model_.gravity.x(), gy = model_.gravity.y(), gz = model_.gravity.z();
    const double* ft = ws_->ft_rows(p_.size());
    if (!ft) {
        for (std::size_t i = b; i < e; ++i) {
            const double m = M[i];
            double* f = F + 3 * i;
            f[0] += m * gx; f[1] += m * gy; f[2] += m * gz;
        }
        return;
    }
    for (std::size_t i = b; i < e; ++i) {
        const double m = M[i];
        const double* a = ft + 8 * i;
        double* f = F + 3 * i;
        double* t = T + 3 * i;
        f[0] = a[0] + m * gx; f[1] = a[1] + m * gy; f[2] = a[2] + m * gz;
        t[0] = a[4]; t[1] = a[5]; t[2] = a[6];
    }
}

void Simulation::check_guards() {
    const std::size_t N = p_.size();
    report_ = StepReport{};
    for (char c : ws_->nonfinite)
        if (c) {
            std::size_t i = 0;
            while (i < N && p_.v[i].allFinite() && p_.x[i].allFinite()) ++i;
            report_.status = StepStatus::non_finite;
            report_.particle = i < N ? p_.id[i] : 0;
            report_.cause = "a non-finite velocity (NaN or infinity)";
            report_.remedy = "reduce simulation.dt (try \"auto\"), or check the initial state for large overlaps";
            break;
        }
    if (report_.status == StepStatus::ok && model_.max_overlap_ratio > 0 && max_overlap_ > model_.max_overlap_ratio) {
        report_.status = StepStatus::overlap_too_large;
        report_.particle = N ? p_.id[max_overlap_at_] : 0;
        report_.value = max_overlap_;
        std::ostringstream o;
        o << "an overlap of " << 100 * max_overlap_ << " % of the smaller radius (the guard is "
          << 100 * model_.max_overlap_ratio << " %)";
        report_.cause = o.str();
        report_.remedy = "the contacts are too soft for the impact speeds, or dt is too large: reduce simulation.dt, raise the "
                         "Young's modulus, or raise simulation.max_overlap_ratio if such overlaps are intended";
    }
    // The baseline is taken at the first step after a reset, then looked at every few steps.
    if (report_.status == StepStatus::ok && model_.max_energy_rise > 0 && model_.energy_check_every > 0 &&
        (!e_valid_ || steps_ % model_.energy_check_every == 0))
        check_energy();
    report_.step = steps_;
    report_.time = time_;
}

}  // namespace hopper
