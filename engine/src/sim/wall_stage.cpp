// The wall_contacts stage: each particle of a row block against the walls of its wall list
// (the scalar Hertz-Mindlin law of contact_law.h), compiled for the parts the scene uses.
#include "hopper/simulation.h"

#include "sim/workspace.h"

#include <cmath>
#include <cstdint>
#include <cstring>

namespace hopper {

namespace {
// The spring of a wall-list entry that does not touch starts from zero when it next does: only
// written where it is not zero already (bit for bit; most such entries have been apart a
// while, and a store to every one of them each step dirties their cache lines).
inline void zero_spring(Vec3& h) {
    std::uint64_t u[3];
    static_assert(sizeof(Vec3) == sizeof u, "a spring is three doubles");
    std::memcpy(u, h.data(), sizeof u);
    if ((u[0] | u[1] | u[2]) != 0) h.setZero();
}
}  // namespace

template <bool Tang, RollingModel Roll, bool Rec, bool Clamp>
void Simulation::wall_contacts(std::size_t b, std::size_t e, int tid) {
    double maxov = 0;
    Index maxat = 0;
    std::size_t ncont = 0;
    const double dt = model_.dt;
    const Index* WOFF = wlist_.offset.data();
    const bool ledger = ledger_.on;
    for (std::size_t i = b; i < e; ++i) {
        if (WOFF[i] == WOFF[i + 1]) continue;  // most particles are nowhere near a wall
        const double ri = p_.radius[i];
        Vec3 used[8];
        std::uint16_t used_wall[8];
        int nused = 0;
        for (Index k = WOFF[i]; k < WOFF[i + 1]; ++k) {
            const Wall& wall = model_.walls[wlist_.wall[k]];
            if (!wall.enabled) {
                if constexpr (Tang) zero_spring(wlist_.hist[k]);
                continue;
            }
            const WallPoint wp = wall.closest(p_.x[i], wlist_.elem[k]);
            if (wp.dist2 >= ri * ri || wp.dist2 <= 1e-24 * ri * ri) {
                if constexpr (Tang) zero_spring(wlist_.hist[k]);
                continue;
            }
            if (wall.kind == Wall::Kind::mesh && wp.feature == 1) {
                // An edge or vertex shared by several triangles counts once.
                bool dup = false;
                for (int u = 0; u < nused; ++u)
                    if (used_wall[u] == wlist_.wall[k] && (used[u] - wp.point).squaredNorm() <= 1e-20 * ri * ri) dup = true;
                if (dup) {
                    if constexpr (Tang) zero_spring(wlist_.hist[k]);
                    continue;
                }
                if (nused < 8) { used[nused] = wp.point; used_wall[nused] = wlist_.wall[k]; ++nused; }
            }
            const double dist = std::sqrt(wp.dist2);
            ContactGeometry geo;
            geo.n = (wp.point - p_.x[i]) / dist;
            geo.delta = ri - dist;
            geo.li = ri - 0.5 * geo.delta;
            geo.lj = 0;
            Vec3 dummy, rdummy;
            Vec3* hist = &dummy;
            if constexpr (Tang) hist = &wlist_.hist[k];
            Vec3* rhist = &rdummy;
            if constexpr (Roll == RollingModel::epsd) rhist = &wlist_.rhist[k];
            if (ledger) ws_->wall_touched[k] = 1;  // the energy ledger's pass looks at it after the kick
            const auto c = hertz_mindlin<Tang, Roll, Clamp>(pw_[p_.material[i]], geo, ri, p_.mass[i], p_.v[i], p_.w[i],
                                                            Vec3::Zero(), ri, 0.0, p_.inertia[i], 0.0, hist, rhist, dt);
            p_.f[i] += c.force;
            p_.t[i] += c.torque_i;
            if constexpr (Rec) p_.force_sum[i] += c.force.norm();
            if (geo.delta / ri > maxov) { maxov = geo.delta / ri; maxat = Index(i); }
            ++ncont;
        }
    }
    if (maxov > ws_->max_overlap[tid]) {
        ws_->max_overlap[tid] = maxov;
        ws_->max_overlap_at[tid] = maxat;
    }
    ws_->contacts[tid] += ncont;
}

// Every combination of parts (setup_constants() picks one).
#define HOP_W(t, r, f, c) template void Simulation::wall_contacts<t, RollingModel::r, f, c>(std::size_t, std::size_t, int);
#define HOP_W4(t, r) HOP_W(t, r, 0, 0) HOP_W(t, r, 0, 1) HOP_W(t, r, 1, 0) HOP_W(t, r, 1, 1)
HOP_W4(0, none) HOP_W4(0, relative) HOP_W4(0, own_spin) HOP_W4(0, epsd)
HOP_W4(1, none) HOP_W4(1, relative) HOP_W4(1, own_spin) HOP_W4(1, epsd)
#undef HOP_W4
#undef HOP_W

}  // namespace hopper
