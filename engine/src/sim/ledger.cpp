// The energy ledger (Model::energy_ledger, simulation.h: EnergyLedger). Before the force pass the
// step keeps the contact springs; after its closing kick, the contacts' law is evaluated again as
// the step did (the kept springs, the half-step velocities recovered from the full-step ones and
// the step's forces): the pairs through the contact kernel (pair_stage.cpp, ledger_pairs), the
// walls through the scalar law; each contact's dissipation is contact_work (sim/ledger.h). Each
// thread sums its rows; the sums are added in thread order (the same bits for a thread count).
// A scene without the ledger runs none of this and keeps none of its arrays.
#include "hopper/simulation.h"

#include "sim/ledger.h"
#include "sim/workspace.h"

namespace hopper {

void Simulation::mark_energy_ledger() {
    ledger_ = EnergyLedger{};
    ledger_.on = model_.energy_ledger;
    if (!ledger_.on) return;
    ledger_.time_at_mark = time_;
    ledger_.total_at_mark = energies().total();
}

void Simulation::keep_springs() {
    Workspace& ws = *ws_;
    ws.ledger_hist = pairs_.hist;
    ws.ledger_rhist = pairs_.rhist;
    ws.ledger_loose_hist = loose_.hist;
    ws.ledger_loose_rhist = loose_.rhist;
    ws.ledger_wall_hist = wlist_.hist;
    ws.ledger_wall_rhist = wlist_.rhist;
    ws.wall_touched.assign(wlist_.wall.size(), 0);
}

template <bool Tang, RollingModel Roll, bool Clamp>
void Simulation::ledger_contacts() {
    Workspace& ws = *ws_;
    const std::size_t N = p_.size();
    const double dt = model_.dt, half = 0.5 * dt;
    // The half-step velocities the force pass saw: the closing kick undone (f holds the step's
    // total force, gravity included).
    ws.ledger_vh.resize(N);
    ws.ledger_wh.resize(N);
    for_rows(N, [&](std::size_t b, std::size_t e, int) {
        for (std::size_t i = b; i < e; ++i) {
            ws.ledger_vh[i] = p_.v[i] - half * p_.inv_mass[i] * p_.f[i];
            ws.ledger_wh[i] = p_.w[i] - half * p_.inv_inertia[i] * p_.t[i];
        }
    });
    // The pairs: the contact kernel again, on the kept springs and the half-step velocities.
    ledger_pairs();
    // The walls (the entries the wall stage evaluated): the scalar law.
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        ContactDissipation acc;
        for (std::size_t i = b; i < e; ++i)
            for (Index k = wlist_.offset[i]; k < wlist_.offset[i + 1]; ++k) {
                if (!ws.wall_touched[k]) continue;
                const Wall& wall = model_.walls[wlist_.wall[k]];
                const WallPoint wp = wall.closest(p_.x[i], wlist_.elem[k]);
                const double ri = p_.radius[i], dist = std::sqrt(wp.dist2);
                ContactGeometry g;
                g.n = (wp.point - p_.x[i]) / dist;
                g.delta = ri - dist;
                g.li = ri - 0.5 * g.delta;
                g.lj = 0;
                Vec3 s = ws.ledger_wall_hist.empty() ? Vec3::Zero() : ws.ledger_wall_hist[k];
                Vec3 m = ws.ledger_wall_rhist.empty() ? Vec3::Zero() : ws.ledger_wall_rhist[k];
                ContactStep c;
                c.s2_old = s.squaredNorm();
                c.m2_old = m.squaredNorm();
                const PairConstants& pc = pw_[p_.material[i]];
                const ContactResult r = hertz_mindlin<Tang, Roll, Clamp>(pc, g, ri, p_.mass[i], ws.ledger_vh[i], ws.ledger_wh[i],
                                                                         Vec3::Zero(), ri, 0.0, p_.inertia[i], 0.0, &s, &m, dt);
                c.n = g.n; c.delta = g.delta; c.r_eff = ri; c.li = g.li; c.lj = 0;
                // The overlap at the step's start: the drift undone.
                c.delta_old = ri - std::sqrt(wall.closest(p_.x[i] - dt * ws.ledger_vh[i], wlist_.elem[k]).dist2);
                c.y_star = pc.y_star; c.g_star = pc.g_star;
                c.force = r.force; c.torque_i = r.torque_i; c.torque_j = r.torque_j;
                c.s2_new = s.squaredNorm();
                c.m2_new = m.squaredNorm();
                acc += contact_work(c, Tang, Roll, p_.v[i], p_.w[i], Vec3::Zero(), dt);
            }
        ws.dissipated[std::size_t(tid)] += acc;
    });
    for (const ContactDissipation& d : ws.dissipated) ledger_.dissipated += d;
}

#define HOP_L(t, r, c) template void Simulation::ledger_contacts<t, RollingModel::r, c>();
#define HOP_L2(t, r) HOP_L(t, r, 0) HOP_L(t, r, 1)
HOP_L2(0, none) HOP_L2(0, relative) HOP_L2(0, own_spin) HOP_L2(0, epsd)
HOP_L2(1, none) HOP_L2(1, relative) HOP_L2(1, own_spin) HOP_L2(1, epsd)
#undef HOP_L2
#undef HOP_L

}  // namespace hopper
