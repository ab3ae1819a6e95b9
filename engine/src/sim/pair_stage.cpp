// The pair_contacts stage: each thread walks the listed pairs of its rows flat (pack stage:
// the touching ones into a contact batch), fills the batch's inputs (gather stage), evaluates
// the contact law on whole vectors (the kernel), writes the springs back (store stage) and
// scatters the forces: its own particles directly, other threads' particles as ghosts for the
// ghost_merge stage. The stages are the AVX-512 ones or their scalar twins (simd/stages.h): the
// same bits either way.
#include "hopper/simulation.h"

#include "sim/workspace.h"

#include <algorithm>
#include <chrono>

namespace hopper {

namespace {

// The six pair constants of one lane of a contact batch.
inline void put_constants(simd::PairBatch& B, int l, const PairConstants& pc) {
    B.ys[l] = pc.y_star; B.gs[l] = pc.g_star; B.damp[l] = pc.damp;
    B.mus[l] = pc.mu_s; B.mur[l] = pc.mu_r; B.ton[l] = pc.t_over_n; B.etr[l] = pc.eta_r;
}

/// What one thread's pass over its rows reads and writes.
struct PairRows {
    simd::PairBatch& B;
    const simd::Stages& st;
    simd::PairPackFn pack;
    simd::PairBatchFn kernel;
    simd::PairSource src;
    simd::BodySource body;
    const PairConstants* PP;
    const std::uint16_t* MAT;
    std::size_t nm;
    double dt;
    Vec3* F;
    Vec3* Tq;
    double* FS;                 ///< force sums (force recording), else null
    double* hist;               ///< springs, else null
    double* rhist;              ///< rolling springs (RollingModel::epsd), else null
    Index lo, hi;               ///< the thread's rows
    std::vector<ContactGhost>* ghosts;
    double maxov = 0;
    Index maxat = 0;
    std::size_t ncont = 0;

    template <bool Rec>
    void flush() {
        // The per-contact inputs of the packed pairs, the constants where materials differ.
        st.gather(B, body);
        if (nm != 1)
            for (int m = 0; m < B.n; ++m) put_constants(B, m, PP[std::size_t(MAT[B.i[m]]) * nm + MAT[B.j[m]]]);
        // Whole vectors of eight lanes (the lanes past n hold an earlier batch's inputs, their
        // results are not read): every contact then goes through the kernel's vector body,
        // never its remainder loop, whose rounding may differ. A contact's forces do not
        // depend on where in a batch it lands.
        const int n = B.n;
        B.n = (n + 7) & ~7;
        kernel(B, dt);
        B.n = n;
        int at = -1;
        const double r = st.store(B, hist, rhist, maxov, at);
        if (at >= 0) { maxov = r; maxat = B.ri[at] < B.rj[at] ? B.i[at] : B.j[at]; }
        for (int l = 0; l < n; ++l) {
            const Index i = B.i[l], j = B.j[l];
            const Vec3 f(B.fx[l], B.fy[l], B.fz[l]);
            const Vec3 tj(B.tjx[l], B.tjy[l], B.tjz[l]);
            F[i] += f;
            Tq[i] += Vec3(B.tix[l], B.tiy[l], B.tiz[l]);
            double fm = 0;
            if constexpr (Rec) { fm = f.norm(); FS[i] += fm; }
            if (j >= lo && j < hi) {
                F[j] -= f;
                Tq[j] += tj;
                if constexpr (Rec) FS[j] += fm;
            } else {
                ghosts->push_back(ContactGhost{j, -f, tj, fm});
            }
        }
        ncont += std::size_t(n);
        B.n = 0;
    }

    template <bool Rec>
    void run(Index kb, Index ke) {
        B.n = 0;
        for (Index k = kb; k < ke;) {
            k = pack(B, src, k, ke);
            if (B.n > simd::PairBatch::kLanes - 8) flush<Rec>();
        }
        if (B.n) flush<Rec>();
    }
};

}  // namespace

void Simulation::pair_contacts() {
    const auto t0 = std::chrono::steady_clock::now();
    const std::size_t N = p_.size();
    Workspace& ws = *ws_;
    ws.begin_pass(pool_->serial(N) ? 1 : pool_->size());
    if (ws.pair_owner.size() != pairs_.j.size()) lists_changed();
    const std::size_t nm = model_.materials.size();
    const Vec3 L = model_.domain.length();
    const bool rec = parts_.record_force;
    // The step's drift has zeroed the forces and torques (no pass of its own over them).
    const bool zero = !ws.forces_zeroed;
    ws.forces_zeroed = false;
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        // Each thread owns the rows [b, e): it writes the forces of its own particles directly
        // and keeps what it adds to other threads' particles as ghosts, applied by their owner
        // in the ghost_merge stage in thread order (race-free, and deterministic for a thread
        // count).
        if (zero) for (std::size_t i = b; i < e; ++i) { p_.f[i].setZero(); p_.t[i].setZero(); }
        if (rec) std::fill(p_.force_sum.begin() + std::ptrdiff_t(b), p_.force_sum.begin() + std::ptrdiff_t(e), 0.0);
        // A thread-local vector (its capacity kept in the workspace between passes), so that
        // the two threads' push_backs do not write the headers of ghosts[0] and ghosts[1],
        // which share a cache line.
        std::vector<ContactGhost> ghosts;
        ghosts.swap(ws.ghosts[tid]);
        ghosts.clear();
        simd::PairBatch& B = *ws.batch[tid];
        // One particle material: the pair constants are the same in every lane, set once.
        if (nm == 1)
            for (int l = 0; l < simd::PairBatch::kLanes; ++l) put_constants(B, l, pp_[0]);
        double* hist = parts_.tangential ? raw(pairs_.hist) : nullptr;
        double* rhist = parts_.rolling == RollingModel::epsd ? raw(pairs_.rhist) : nullptr;
        PairRows rows{B, *ws.stages, ws.pack, ws.kernel, {}, {}, pp_.data(), p_.material.data(), nm, model_.dt,
                      p_.f.data(), p_.t.data(), rec ? p_.force_sum.data() : nullptr, hist, rhist, Index(b), Index(e), &ghosts};
        rows.src.x = raw(p_.x); rows.src.r = p_.radius.data();
        rows.src.owner = ws.pair_owner.data(); rows.src.j = pairs_.j.data(); rows.src.hist = hist;
        rows.src.rhist = rhist;
        if (!pairs_.image.empty()) {
            rows.src.image = pairs_.image.data();
            rows.src.L[0] = L.x(); rows.src.L[1] = L.y(); rows.src.L[2] = L.z();
        }
        rows.body.v = raw(p_.v); rows.body.w = raw(p_.w); rows.body.m = p_.mass.data();
        rows.body.iinv = p_.inv_inertia.data(); rows.body.hist = hist; rows.body.rhist = rhist;
        if (rec) rows.run<true>(pairs_.offset[b], pairs_.offset[e]);
        else rows.run<false>(pairs_.offset[b], pairs_.offset[e]);
        // The loose pairs of the thread's rows (local list updates since the last build).
        if (!loose_.j.empty()) {
            const auto lb = std::lower_bound(loose_.owner.begin(), loose_.owner.end(), Index(b));
            const auto le = std::lower_bound(lb, loose_.owner.end(), Index(e));
            if (lb != le) {
                double* lh = parts_.tangential ? raw(loose_.hist) : nullptr;
                double* lr = parts_.rolling == RollingModel::epsd ? raw(loose_.rhist) : nullptr;
                rows.hist = lh; rows.rhist = lr;
                rows.src.owner = loose_.owner.data(); rows.src.j = loose_.j.data(); rows.src.hist = lh; rows.src.rhist = lr;
                rows.body.hist = lh; rows.body.rhist = lr;
                const Index kb = Index(lb - loose_.owner.begin()), ke = Index(le - loose_.owner.begin());
                if (rec) rows.run<true>(kb, ke);
                else rows.run<false>(kb, ke);
            }
        }
        ws.ghosts[tid].swap(ghosts);
        ws.max_overlap[tid] = rows.maxov;
        ws.max_overlap_at[tid] = rows.maxat;
        ws.contacts[tid] = rows.ncont;
    });
    prof_.pair_contacts += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace hopper
