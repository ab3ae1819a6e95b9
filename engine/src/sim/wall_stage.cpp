// The wall_contacts stage: each particle of a row block against the walls of its wall list
// (the Hertz-Mindlin law of contact_law.h, evaluated in batches by the contact kernel of
// simd/batch.h), compiled for the parts the scene uses.
#include "hopper/simulation.h"

#include "sim/workspace.h"
#include "simd/batch.h"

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
    // The closest points one entry after another (a mesh's shared edge counted once), the
    // touching ones into a batch of lanes for the contact kernel (simd/batch.h, Wall = true:
    // 8 contacts per instruction instead of one long chain of square roots and divisions each),
    // its forces added to each particle in the entries' order.
    double maxov = 0;
    Index maxat = 0;
    std::size_t ncont = 0;
    const double dt = model_.dt;
    const Index* WOFF = wlist_.offset.data();
    const bool ledger = ledger_.on;
    simd::PairBatch& B = *ws_->batch[std::size_t(tid)];  // the pair stage is done with it
    const simd::PairBatchFn kernel = ws_->wall_kernel;
    B.n = 0;
    // The force pass's sums (Workspace::ft), or f and t directly above the rows' size.
    double* ft = ws_->ft_rows(p_.size());
    auto flush = [&] {
        // Whole vectors, as the pair stage's (a contact's forces do not depend on where in a
        // batch it lands; the lanes past n hold earlier inputs, their results are not read).
        const int n = B.n;
        B.n = (n + 7) & ~7;
        kernel(B, dt);
        B.n = n;
        for (int l = 0; l < B.n; ++l) {
            const std::size_t i = B.i[l], k = B.k[l];
            if (ft) {
                simd::add_ft_row(ft + 8 * i, B.fx[l], B.fy[l], B.fz[l], B.tix[l], B.tiy[l], B.tiz[l]);
            } else {
                p_.f[i] += Vec3(B.fx[l], B.fy[l], B.fz[l]);
                p_.t[i] += Vec3(B.tix[l], B.tiy[l], B.tiz[l]);
            }
            if constexpr (Rec) p_.force_sum[i] += Vec3(B.fx[l], B.fy[l], B.fz[l]).norm();
            if constexpr (Tang) wlist_.hist[k] = Vec3(B.hx[l], B.hy[l], B.hz[l]);
            if constexpr (Roll == RollingModel::epsd) wlist_.rhist[k] = Vec3(B.rhx[l], B.rhy[l], B.rhz[l]);
            const double ov = B.delta[l] / B.ri[l];
            if (ov > maxov) { maxov = ov; maxat = Index(i); }
        }
        ncont += std::size_t(B.n);
        B.n = 0;
    };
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
            if (ledger) ws_->wall_touched[k] = 1;  // the energy ledger's pass looks at it after the kick
            const int l = B.n++;
            const Vec3 d = wp.point - p_.x[i];
            const Vec3& v = p_.v[i];
            const Vec3& w = p_.w[i];
            B.i[l] = std::uint32_t(i);
            B.k[l] = std::uint32_t(k);
            B.dx[l] = d.x(); B.dy[l] = d.y(); B.dz[l] = d.z(); B.d2[l] = wp.dist2;
            B.ri[l] = ri; B.mi[l] = p_.mass[i]; B.ii[l] = p_.inv_inertia[i];
            B.vx[l] = v.x(); B.vy[l] = v.y(); B.vz[l] = v.z();
            B.wix[l] = w.x(); B.wiy[l] = w.y(); B.wiz[l] = w.z();
            if constexpr (Tang) {
                const Vec3& h = wlist_.hist[k];
                B.hx[l] = h.x(); B.hy[l] = h.y(); B.hz[l] = h.z();
            }
            if constexpr (Roll == RollingModel::epsd) {
                const Vec3& h = wlist_.rhist[k];
                B.rhx[l] = h.x(); B.rhy[l] = h.y(); B.rhz[l] = h.z();
            }
            const PairConstants& pc = pw_[p_.material[i]];
            B.ys[l] = pc.y_star; B.gs[l] = pc.g_star; B.damp[l] = pc.damp;
            B.mus[l] = pc.mu_s; B.mur[l] = pc.mu_r; B.ton[l] = pc.t_over_n; B.etr[l] = pc.eta_r;
            if (B.n == simd::PairBatch::kLanes) flush();
        }
    }
    if (B.n > 0) flush();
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
