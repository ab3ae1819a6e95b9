// The pair_contacts stage: each thread walks the listed pairs of its rows flat (pack stage:
// the touching ones into a contact batch), fills the batch's inputs (gather stage), evaluates
// the contact law on whole vectors (the kernel), writes the springs back (store stage) and
// scatters the forces (scatter stage) into its rows of force sums (Workspace::ft; the closing
// kick moves them into the particles' f and t), other threads' particles as ghosts for the
// ghost_merge stage. The stages are the AVX-512 ones or their scalar twins (simd/stages.h): the
// same bits either way.
#include "hopper/simulation.h"

#include "sim/ledger.h"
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
    double* ft;                 ///< the rows of force sums (Workspace::ft), null: f and t directly
    Vec3* F;                    ///< the particles' forces and torques (without ft rows)
    Vec3* Tq;
    double* FS;                 ///< force sums (force recording), else null
    double* hist;               ///< springs, else null
    double* rhist;              ///< rolling springs (RollingModel::epsd), else null
    Index lo, hi;               ///< the thread's rows
    std::vector<ContactGhost>* ghosts;
    double maxov = 0;
    Index maxat = 0;
    std::size_t ncont = 0;
    // The look-ahead: the rows of the partners the next batches will reach first (a listed
    // pair's j lies at most `ahead` rows past its owner, Workspace::pair_ahead) are fetched
    // while this batch is evaluated, so that the pack, the gather and the scatter find them in
    // the caches. The arrays (base, bytes per row, the row past the last one worth fetching:
    // the forces only in the thread's own rows, which it alone writes) and the rows fetched.
    const char* pf_base[8] = {};
    std::size_t pf_size[8] = {}, pf_end[8] = {};
    int npf = 0;
    std::size_t pf_row = 0, ahead = 0;
    void prefetch_to(std::size_t upto) {
        if (upto <= pf_row) return;
        for (int s = 0; s < npf; ++s) {
            const char* b = pf_base[s];
            const std::size_t sz = pf_size[s];
            for (std::size_t a = (pf_row * sz) & ~std::size_t(63), ae = std::min(upto, pf_end[s]) * sz; a < ae; a += 64)
                __builtin_prefetch(b + a);
        }
        pf_row = upto;
    }
    // The energy ledger's pass (Simulation::ledger_pairs): the law evaluated again on the kept
    // springs and the half-step velocities (body), its work taken at the full-step ones; the
    // forces are not scattered.
    using Ledger = PairLedgerInputs;
    Ledger* ledger = nullptr;

    /// The ledger's part of a batch the kernel has evaluated; s2, m2: |spring|^2 and
    /// |rolling spring|^2 of each lane before it.
    void ledger_batch(const double* s2, const double* m2) {
        Ledger& L = *ledger;
        for (int l = 0; l < B.n; ++l) {
            const std::size_t i = B.i[l], j = B.j[l];
            const Vec3 d(B.dx[l], B.dy[l], B.dz[l]);
            const double ri = B.ri[l], rj = B.rj[l], rs = ri + rj;
            ContactStep c;
            c.n = d / std::sqrt(B.d2[l]);
            c.delta = B.delta[l];
            // The overlap at the step's start: the drift undone.
            c.delta_old = rs - (d - dt * (Vec3(L.vh + 3 * j) - Vec3(L.vh + 3 * i))).norm();
            c.r_eff = ri * rj / rs;
            c.li = ri - 0.5 * c.delta;
            c.lj = rj - 0.5 * c.delta;
            c.y_star = B.ys[l];
            c.g_star = B.gs[l];
            c.force = Vec3(B.fx[l], B.fy[l], B.fz[l]);
            c.torque_i = Vec3(B.tix[l], B.tiy[l], B.tiz[l]);
            c.torque_j = Vec3(B.tjx[l], B.tjy[l], B.tjz[l]);
            c.s2_old = s2[l];
            c.m2_old = m2[l];
            if (L.tang) c.s2_new = B.hx[l] * B.hx[l] + B.hy[l] * B.hy[l] + B.hz[l] * B.hz[l];
            if (L.roll == RollingModel::epsd) c.m2_new = B.rhx[l] * B.rhx[l] + B.rhy[l] * B.rhy[l] + B.rhz[l] * B.rhz[l];
            L.sum += contact_work(c, L.tang, L.roll, Vec3(L.vf + 3 * i) - Vec3(L.vf + 3 * j), Vec3(L.wf + 3 * i),
                                  Vec3(L.wf + 3 * j), dt);
        }
    }

    // The scatter into the rows of force sums: the thread's own rows in the stage, the others'
    // as ghosts (and the force sums), lane after lane as the stage takes them.
    template <bool Rec>
    void scatter_rows(int n) {
        st.scatter(B, ft, std::uint32_t(lo), std::uint32_t(hi));
        const simd::PairBatch& R = B;
        double* __restrict fs = FS;
        const Index blo = lo, bhi = hi;
        for (int l = 0; l < n; ++l) {
            const Index i = R.i[l], j = R.j[l];
            const bool own = j >= blo && j < bhi;
            if (!Rec && own) continue;
            const double fx = R.fx[l], fy = R.fy[l], fz = R.fz[l];
            double fm = 0;
            if constexpr (Rec) { fm = Vec3(fx, fy, fz).norm(); fs[i] += fm; }
            if (own) {
                if constexpr (Rec) fs[j] += fm;
            } else {
                ghosts->push_back(ContactGhost{j, Vec3(-fx, -fy, -fz), Vec3(R.tjx[l], R.tjy[l], R.tjz[l]), fm});
            }
        }
    }

    // The scatter into the particles' f and t (a bed above detail::force_rows_max), its
    // pointers held in registers (a store through F may alias any double, so members and the
    // batch's address would be read again after each).
    template <bool Rec>
    void scatter_direct(int n) {
        const simd::PairBatch& R = B;
        double* __restrict f3 = reinterpret_cast<double*>(F);
        double* __restrict t3 = reinterpret_cast<double*>(Tq);
        double* __restrict fs = FS;
        const Index blo = lo, bhi = hi;
        for (int l = 0; l < n; ++l) {
            const Index i = R.i[l], j = R.j[l];
            const double fx = R.fx[l], fy = R.fy[l], fz = R.fz[l];
            const double tjx = R.tjx[l], tjy = R.tjy[l], tjz = R.tjz[l];
            double* fi = f3 + 3 * std::size_t(i);
            double* ti = t3 + 3 * std::size_t(i);
            fi[0] += fx; fi[1] += fy; fi[2] += fz;
            ti[0] += R.tix[l]; ti[1] += R.tiy[l]; ti[2] += R.tiz[l];
            double fm = 0;
            if constexpr (Rec) { fm = Vec3(fx, fy, fz).norm(); fs[i] += fm; }
            if (j >= blo && j < bhi) {
                double* fj = f3 + 3 * std::size_t(j);
                double* tj = t3 + 3 * std::size_t(j);
                fj[0] -= fx; fj[1] -= fy; fj[2] -= fz;
                tj[0] += tjx; tj[1] += tjy; tj[2] += tjz;
                if constexpr (Rec) fs[j] += fm;
            } else {
                ghosts->push_back(ContactGhost{j, Vec3(-fx, -fy, -fz), Vec3(tjx, tjy, tjz), fm});
            }
        }
    }

    template <bool Rec>
    void flush() {
        if (npf && B.n) prefetch_to(std::size_t(B.i[B.n - 1]) + ahead);
        // The per-contact inputs of the packed pairs, the constants where materials differ.
        st.gather(B, body);
        if (nm != 1)
            for (int m = 0; m < B.n; ++m) put_constants(B, m, PP[std::size_t(MAT[B.i[m]]) * nm + MAT[B.j[m]]]);
        // Whole vectors of eight lanes (the lanes past n hold an earlier batch's inputs, their
        // results are not read): every contact then goes through the kernel's vector body,
        // never its remainder loop, whose rounding may differ. A contact's forces do not
        // depend on where in a batch it lands.
        const int n = B.n;
        double s2[simd::PairBatch::kLanes], m2[simd::PairBatch::kLanes];
        if (ledger)
            for (int l = 0; l < n; ++l) {
                s2[l] = ledger->tang ? B.hx[l] * B.hx[l] + B.hy[l] * B.hy[l] + B.hz[l] * B.hz[l] : 0.0;
                m2[l] = ledger->roll == RollingModel::epsd ? B.rhx[l] * B.rhx[l] + B.rhy[l] * B.rhy[l] + B.rhz[l] * B.rhz[l] : 0.0;
            }
        B.n = (n + 7) & ~7;
        kernel(B, dt);
        B.n = n;
        if (ledger) {
            ledger_batch(s2, m2);
            B.n = 0;
            return;
        }
        int at = -1;
        const double r = st.store(B, hist, rhist, maxov, at);
        if (at >= 0) { maxov = r; maxat = B.ri[at] < B.rj[at] ? B.i[at] : B.j[at]; }
        if (ft) scatter_rows<Rec>(n);
        else scatter_direct<Rec>(n);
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
    pair_pass(PairPassArgs(parts_, pairs_.hist, pairs_.rhist, loose_.hist, loose_.rhist, p_.v, p_.w));
    prof_.pair_contacts += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void Simulation::ledger_pairs() {
    Workspace& ws = *ws_;
    PairLedgerInputs L;
    L.vf = raw(p_.v); L.wf = raw(p_.w); L.vh = raw(ws.ledger_vh);
    L.tang = parts_.tangential;
    L.roll = parts_.rolling;
    PairPassArgs a(parts_, ws.ledger_hist, ws.ledger_rhist, ws.ledger_loose_hist, ws.ledger_loose_rhist, ws.ledger_vh,
                   ws.ledger_wh);
    a.ledger = &L;
    a.sums = &ws.dissipated;
    pair_pass(a);
}

void Simulation::pair_pass(const PairPassArgs& a) {
    const std::size_t N = p_.size();
    Workspace& ws = *ws_;
    // The vector pack reads positions and radii as rows, the vector gather velocities, masses
    // and inverse moments of inertia (not for the ledger's pass: it reads other velocities):
    // the drift's, or filled here, in one pass, where the particles have changed since (a
    // rebuild's reordering, a pass with no drift before).
    const bool ledger = a.ledger != nullptr;
    const bool rows = ws.pack_rows(), body = ws.body_rows(N) && !ledger;
    double* xr = rows ? ws.xr_rows(N) : nullptr;
    double* vw = body ? ws.vw_rows(N) : nullptr;
    const bool fill_xr = rows && !ws.xr_fresh, fill_vw = body && !ws.vw_fresh;
    if (fill_xr || fill_vw) {
        for_rows(N, [&](std::size_t b, std::size_t e, int) {
            for (std::size_t i = b; i < e; ++i) {
                if (fill_xr) simd::put_xr_row(xr + 4 * i, p_.x[i].data(), p_.radius[i]);
                if (fill_vw) simd::put_vw_row(vw + 8 * i, p_.v[i].data(), p_.mass[i], p_.w[i].data(), p_.inv_inertia[i]);
            }
        });
        ws.xr_fresh = ws.xr_fresh || fill_xr;
        ws.vw_fresh = ws.vw_fresh || fill_vw;
    }
    const int T = pool_->serial(N) ? 1 : pool_->size();
    if (!ledger) ws.begin_pass(T);
    else a.sums->assign(std::size_t(T), ContactDissipation{});
    if (ws.pair_owner.size() != pairs_.j.size()) lists_changed();
    const std::size_t nm = model_.materials.size();
    const Vec3 L = model_.domain.length();
    const bool rec = parts_.record_force && !ledger;
    // The rows of force sums (each thread zeroes its own), or, above their size, f and t
    // directly (the step's drift has zeroed them; a pass with no drift before zeroes them here).
    double* ft = ledger ? nullptr : ws.ft_rows(N);
    const bool zero = !ledger && !ft && !ws.forces_zeroed;
    if (!ledger) ws.forces_zeroed = false;
    for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
        // Each thread owns the rows [b, e): it writes the forces of its own particles directly
        // (their rows of force sums, or f and t) and keeps what it adds to other threads'
        // particles as ghosts, applied by their owner in the ghost_merge stage in thread order
        // (race-free, and deterministic for a thread count).
        if (ft) std::fill(ft + 8 * b, ft + 8 * e, 0.0);
        if (zero) for (std::size_t i = b; i < e; ++i) { p_.f[i].setZero(); p_.t[i].setZero(); }
        if (rec) std::fill(p_.force_sum.begin() + std::ptrdiff_t(b), p_.force_sum.begin() + std::ptrdiff_t(e), 0.0);
        // A thread-local vector (its capacity kept in the workspace between passes), so that
        // the two threads' push_backs do not write the headers of ghosts[0] and ghosts[1],
        // which share a cache line.
        std::vector<ContactGhost> ghosts;
        if (!ledger) ghosts.swap(ws.ghosts[tid]);
        ghosts.clear();
        simd::PairBatch& B = *ws.batch[tid];
        // One particle material: the pair constants are the same in every lane, set once.
        if (nm == 1)
            for (int l = 0; l < simd::PairBatch::kLanes; ++l) put_constants(B, l, pp_[0]);
        // A uniform bed: its one radius, mass and inverse moment of inertia, for every lane.
        const bool uni = ws.uniform;
        if (uni) {
            B.uniform_r = p_.radius[0];
            B.uniform_m = p_.mass[0];
            B.uniform_ii = p_.inv_inertia[0];
        }
        PairRows rows{B, *ws.stages, ws.pack, uni ? ws.uniform_kernel : ws.kernel, {}, {}, pp_.data(), p_.material.data(), nm, model_.dt,
                      ft, p_.f.data(), p_.t.data(), rec ? p_.force_sum.data() : nullptr, a.hist, a.rhist, Index(b), Index(e), &ghosts};
        PairLedgerInputs led;
        if (ledger) { led = *a.ledger; rows.ledger = &led; }
        rows.src.x = raw(p_.x); rows.src.r = p_.radius.data(); rows.src.xr = xr;
        rows.src.owner = ws.pair_owner.data(); rows.src.j = pairs_.j.data(); rows.src.hist = a.hist;
        rows.src.rhist = a.rhist;
        // The flags of the springs known to be zero (not for the ledger's pass: its springs are
        // copies, and the flags are the step's).
        if (!ledger && ws.pair_seen.size() == pairs_.j.size() + 8) rows.src.seen = ws.pair_seen.data();
        if (!pairs_.image.empty()) {
            rows.src.image = pairs_.image.data();
            rows.src.L[0] = L.x(); rows.src.L[1] = L.y(); rows.src.L[2] = L.z();
        }
        rows.body.v = a.v; rows.body.w = a.w; rows.body.m = p_.mass.data();
        rows.body.iinv = p_.inv_inertia.data(); rows.body.hist = a.hist; rows.body.rhist = a.rhist;
        rows.body.vw = vw;
        rows.body.uniform = uni;
        // The look-ahead (Workspace::look_ahead): the arrays a partner is read from.
        if (ws.pair_ahead > 0 && !ledger && Workspace::look_ahead(N)) {
            auto add = [&](const void* base, std::size_t sz, std::size_t end) {
                rows.pf_base[rows.npf] = static_cast<const char*>(base);
                rows.pf_size[rows.npf] = sz;
                rows.pf_end[rows.npf++] = end;
            };
            if (xr) add(xr, 4 * sizeof(double), N);
            add(a.v, sizeof(Vec3), N);
            add(a.w, sizeof(Vec3), N);
            add(p_.mass.data(), sizeof(double), N);
            add(p_.inv_inertia.data(), sizeof(double), N);
            if (ft) add(ft, 8 * sizeof(double), e);
            else {
                add(p_.f.data(), sizeof(Vec3), e);
                add(p_.t.data(), sizeof(Vec3), e);
            }
            rows.ahead = ws.pair_ahead;
            rows.pf_row = b;
        }
        if (rec) rows.run<true>(pairs_.offset[b], pairs_.offset[e]);
        else rows.run<false>(pairs_.offset[b], pairs_.offset[e]);
        // The loose pairs of the thread's rows (local list updates since the last build).
        if (!loose_.j.empty()) {
            const auto lb = std::lower_bound(loose_.owner.begin(), loose_.owner.end(), Index(b));
            const auto le = std::lower_bound(lb, loose_.owner.end(), Index(e));
            if (lb != le) {
                rows.hist = a.loose_hist; rows.rhist = a.loose_rhist;
                rows.src.owner = loose_.owner.data(); rows.src.j = loose_.j.data(); rows.src.hist = a.loose_hist;
                rows.src.rhist = a.loose_rhist;
                rows.src.seen = nullptr;
                rows.body.hist = a.loose_hist; rows.body.rhist = a.loose_rhist;
                const Index kb = Index(lb - loose_.owner.begin()), ke = Index(le - loose_.owner.begin());
                if (rec) rows.run<true>(kb, ke);
                else rows.run<false>(kb, ke);
            }
        }
        if (ledger) {
            (*a.sums)[std::size_t(tid)] = led.sum;
            return;
        }
        ws.ghosts[tid].swap(ghosts);
        ws.max_overlap[tid] = rows.maxov;
        ws.max_overlap_at[tid] = rows.maxat;
        ws.contacts[tid] = rows.ncont;
    });
}

}  // namespace hopper
