// The Simulation's private working state: the kernels and stages chosen for the model, the
// per-thread buffers of the force pass, the row blocks and the permutation's scratch arrays.
// None of it is state of the run (checkpoints do not hold it). Private to the engine.
#pragma once

#include "hopper/simulation.h"
#include "simd/stages.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <vector>

namespace hopper {

/// A contact's contribution to a particle outside the thread's own rows, applied by its owner in
/// the ghost_merge stage.
struct ContactGhost {
    Index j;
    Vec3 f, t;
    double fs;  ///< force magnitude (force recording)
};

/// The cells of the particles' list references (x_at_build, extended radii) at one moment: where
/// the local list updates look for a mover's new partners (lists.cpp). Built at the first
/// update after a build (renumbered, not rebuilt, when particles are removed); the particles
/// whose reference changed since are flagged and kept apart, in cells of their new reference.
struct ReferenceGrid {
    bool valid = false;
    Vec3 lo = Vec3::Zero();
    double cell = 0;
    double emax = 0;  ///< the largest extended radius of any particle since the build
    std::array<int, 3> n{1, 1, 1};
    std::vector<Index> start, items;
    std::vector<char> moved;                    ///< per particle: its reference changed since the build
    std::vector<Index> filed;                   ///< per particle: its cell in apart (where moved)
    std::vector<std::pair<Index, Index>> apart; ///< (cell, particle) of those, each once, sorted

    /// (pool: the bounds and the cells in parallel; null: this thread. The same grid either way.)
    void build(const std::vector<Vec3>& x, const std::vector<double>& radius, const std::vector<double>& share,
               ThreadPool* pool = nullptr);
    /// Flags the particles whose reference changed and files them by their new reference (all
    /// anew when they are many: then the grid is built again instead).
    void relist(const std::vector<Index>& changed, const std::vector<Vec3>& x, const std::vector<double>& radius,
                const std::vector<double>& share, ThreadPool* pool = nullptr);
    Index cell_of(const Vec3& x) const {
        int c[3];
        for (int a = 0; a < 3; ++a) c[a] = std::clamp(int(std::floor((x[a] - lo[a]) / cell)), 0, n[a] - 1);
        return Index((std::size_t(c[2]) * std::size_t(n[1]) + std::size_t(c[1])) * std::size_t(n[0]) + std::size_t(c[0]));
    }
    /// fn(j) for every particle filed in the cells that the cube x +- reach touches, once each.
    template <class F>
    void visit(const Vec3& x, double reach, F&& fn) const {
        int c0[3], c1[3];
        for (int a = 0; a < 3; ++a) {
            c0[a] = std::clamp(int(std::floor((x[a] - reach - lo[a]) / cell)), 0, n[a] - 1);
            c1[a] = std::clamp(int(std::floor((x[a] + reach - lo[a]) / cell)), 0, n[a] - 1);
        }
        for (int z = c0[2]; z <= c1[2]; ++z)
            for (int y = c0[1]; y <= c1[1]; ++y) {
                const std::size_t row = (std::size_t(z) * std::size_t(n[1]) + std::size_t(y)) * std::size_t(n[0]);
                const Index cb = Index(row + std::size_t(c0[0])), ce = Index(row + std::size_t(c1[0]));
                for (Index q = start[cb]; q < start[ce + 1]; ++q)
                    if (!moved[items[q]]) fn(items[q]);
                if (apart.empty()) continue;
                auto it = std::lower_bound(apart.begin(), apart.end(), std::make_pair(cb, Index(0)));
                for (; it != apart.end() && it->first <= ce; ++it) fn(it->second);
            }
    }
};

/// The energy ledger's pass over the pairs (Simulation::ledger_pairs, pair_stage.cpp): the
/// full-step velocities (the work), the half-step ones (the overlap at the step's start), the
/// parts of the law, and the sum of one thread's rows.
struct PairLedgerInputs {
    const double* vf = nullptr;
    const double* wf = nullptr;
    const double* vh = nullptr;
    bool tang = false;
    RollingModel roll = RollingModel::none;
    ContactDissipation sum;
};

/// What one pass over the rows reads and writes (Simulation::pair_pass): the pair_contacts
/// stage's (the live springs and velocities, forces scattered) or the energy ledger's (kept
/// springs, half-step velocities, the dissipation summed per thread into sums).
struct Simulation::PairPassArgs {
    /// The springs (those of the parts the law uses: null otherwise) and velocities of a pass.
    PairPassArgs(const LawParts& parts, std::vector<Vec3>& h, std::vector<Vec3>& rh, std::vector<Vec3>& lh,
                 std::vector<Vec3>& lrh, const std::vector<Vec3>& vel, const std::vector<Vec3>& spin);
    double* hist = nullptr;
    double* rhist = nullptr;
    double* loose_hist = nullptr;
    double* loose_rhist = nullptr;
    const double* v = nullptr;
    const double* w = nullptr;
    const PairLedgerInputs* ledger = nullptr;  ///< the ledger's pass; null in the stage
    std::vector<ContactDissipation>* sums = nullptr;
};

namespace detail {
/// The largest bed whose force pass sums into rows (Workspace::ft, force_rows()); a variable
/// so that tests can run small beds both ways (tests/test_contact.cpp).
inline std::size_t force_rows_max = 65536;
}  // namespace detail

struct Simulation::Workspace {
    // Chosen by setup_constants() for the parts the scene uses.
    simd::PairBatchFn kernel = nullptr;            ///< the contact kernel (Tang, Roll, Clamp)
    simd::PairBatchFn uniform_kernel = nullptr;    ///< its build for a uniform bed (pair_batch_body's Uniform)
    /// Every particle has the same radius, mass and inverse moment of inertia (lists_changed):
    /// the pair stage then runs uniform_kernel and gathers no masses (the same bits).
    bool uniform = false;
    simd::PairBatchFn wall_kernel = nullptr;       ///< its particle-wall build (the wall stage)
    const simd::Stages* stages = nullptr;          ///< AVX-512 stages or scalar twins (Model::vector_pack)
    simd::PairPackFn pack = nullptr;               ///< stages->pack; pack_scalar with a periodic axis
    void (Simulation::*walls)(std::size_t, std::size_t, int) = nullptr;  ///< wall_contacts<...>
    /// The energy ledger's pass (Model::energy_ledger): ledger_contacts<...>.
    void (Simulation::*ledger)() = nullptr;

    // Per thread of the force pass.
    using Ghost = ContactGhost;
    std::vector<std::unique_ptr<simd::PairBatch>> batch;
    std::vector<std::vector<Ghost>> ghosts;  ///< contributions to particles outside the thread's rows
    std::vector<double> max_overlap;
    std::vector<Index> max_overlap_at;
    std::vector<std::size_t> contacts;
    std::vector<char> nonfinite;
    // The energy ledger (Model::energy_ledger; empty without it): the springs before the force
    // pass, the wall-list entries the pass evaluated, each thread's dissipation of the step.
    std::vector<Vec3> ledger_hist, ledger_rhist, ledger_loose_hist, ledger_loose_rhist, ledger_wall_hist, ledger_wall_rhist;
    std::vector<Vec3> ledger_vh, ledger_wh;  ///< the half-step velocities, the closing kick undone
    std::vector<char> wall_touched;
    std::vector<ContactDissipation> dissipated;
    /// The drift's movers (particles past their share of the skin), per thread: their count
    /// and the first Model::local_update_max + 1 of them.
    std::vector<std::size_t> nmovers;
    std::vector<std::vector<std::uint32_t>> movers;
    /// The local list updates' grid.
    ReferenceGrid ref_grid;

    /// Positions and radii as rows (x, y, z, r) for the AVX-512 pack (simd::PairSource::xr),
    /// written by the drift for the step's force pass (xr_fresh); a force pass after anything
    /// else fills them first (pair_pass). 32-byte rows from xr_rows(); only where pack_rows().
    std::vector<double> xr;
    bool xr_fresh = false;
    bool pack_rows() const { return pack != &simd::pack_scalar; }
    double* xr_rows(std::size_t n) {
        if (xr.size() < 4 * n + 4) xr.resize(4 * n + 4);
        auto p = reinterpret_cast<std::uintptr_t>(xr.data());
        return reinterpret_cast<double*>((p + 31) & ~std::uintptr_t(31));
    }
    /// Velocities, masses, angular velocities and inverse moments of inertia as rows (vx, vy,
    /// vz, m, wx, wy, wz, 1/I) for the AVX-512 gather (simd::BodySource::vw): one cache line
    /// per particle instead of four arrays. Written by the drift like xr (vw_fresh), filled by
    /// pair_pass otherwise; 64-byte rows from vw_rows(); only where body_rows(n).
    std::vector<double> vw;
    bool vw_fresh = false;
    /// The rows pay where the bed's data stay in the caches (bench.toml, 26,547 particles: 7.5 %
    /// less time per particle-step); at 182,706 (paper-mono) they measured about 5 % more, the
    /// drift's extra 64 bytes per particle written to memory outweighing the gather's fewer
    /// loads (the gather reads as many bytes either way). docs/performance.md, session 16.
    static constexpr std::size_t kBodyRowsMax = 65536;
    bool body_rows(std::size_t n) const { return stages && stages->gather != &simd::gather_scalar && n <= kBodyRowsMax; }
    double* vw_rows(std::size_t n) {
        if (vw.size() < 8 * n + 8) vw.resize(8 * n + 8);
        auto p = reinterpret_cast<std::uintptr_t>(vw.data());
        return reinterpret_cast<double*>((p + 63) & ~std::uintptr_t(63));
    }
    /// The force pass's sums, per particle a row (fx, fy, fz, 0, tx, ty, tz, 0) of 64 bytes,
    /// 64-byte aligned (ft_rows()), where force_rows(n): each thread zeroes its rows before its
    /// pair pass, the scatter stage adds the pairs' forces and torques, the ghost merge and the
    /// walls theirs, and the closing stage (the kick, or gravity alone) writes f = sum + m g and
    /// t = sum; the particles' f and t are written there only.
    std::vector<double> ft;
    /// The rows pay where the bed's data stay in the caches (bench.toml: 2 to 4 % less time per
    /// particle-step); at paper-mono's 182,572 particles they cost 3 to 5 % more (their extra
    /// 64 bytes per particle zeroed, scattered to and read back each step): above this size the
    /// pairs, ghosts and walls add to f and t directly, which the drift zeroes.
    static bool force_rows(std::size_t n) { return n <= detail::force_rows_max; }
    /// The drift has zeroed the forces and torques for a force pass without rows.
    bool forces_zeroed = false;
    /// The rows of a bed of n particles (sized here), null where !force_rows(n).
    double* ft_rows(std::size_t n) {
        if (!force_rows(n)) return nullptr;
        if (ft.size() < 8 * n + 8) ft.resize(8 * n + 8);
        auto p = reinterpret_cast<std::uintptr_t>(ft.data());
        return reinterpret_cast<double*>((p + 63) & ~std::uintptr_t(63));
    }
    std::vector<Index> pair_owner;   ///< row of each listed pair (the pack walks the list flat)
    std::size_t pair_ahead = 0;      ///< the largest j - owner of the listed pairs (lists_changed)
    /// The pair stage's look-ahead (pair_stage.cpp) runs where the bed's data do not stay in the
    /// caches: above the body rows' size (on bench.toml's 26,547 particles it costs more than it
    /// saves, docs/performance.md, session 19); lists_changed() finds pair_ahead only there.
    static bool look_ahead(std::size_t n) { return n > kBodyRowsMax; }
    /// Per listed pair, 0 where its springs are known to be zero (it was apart at the last pass
    /// and the pack zeroed them), 1 where they may not be; all 1 when the lists change
    /// (lists_changed), eight bytes of padding. The pack then reads the springs of an apart
    /// pair only where it touched at the last pass.
    std::vector<std::uint8_t> pair_seen;
    std::vector<std::size_t> split;  ///< row blocks of the force passes, one per thread (lists_changed)
    // Scratch arrays of the permutation (one per element type, kept between builds).
    std::vector<Vec3> perm_v;
    std::vector<double> perm_d;
    std::vector<std::uint16_t> perm_u16;
    std::vector<std::uint32_t> perm_u32;

    /// Sizes the per-thread buffers for nbuf threads and clears the per-pass counters.
    void begin_pass(int nbuf) {
        while (int(batch.size()) < nbuf) batch.push_back(std::make_unique<simd::PairBatch>());
        if (int(ghosts.size()) < nbuf) ghosts.resize(nbuf);
        max_overlap.assign(nbuf, 0.0);
        max_overlap_at.assign(nbuf, 0);
        contacts.assign(nbuf, 0);
        nonfinite.assign(nbuf, 0);
    }
    std::size_t bytes() const {
        std::size_t b = pair_owner.capacity() * sizeof(Index) + pair_seen.capacity() + (xr.capacity() + vw.capacity() + ft.capacity()) * sizeof(double) + perm_v.capacity() * sizeof(Vec3) +
                        perm_d.capacity() * sizeof(double) + perm_u16.capacity() * sizeof(std::uint16_t) +
                        perm_u32.capacity() * sizeof(std::uint32_t) + batch.size() * sizeof(simd::PairBatch);
        for (const auto& v : ghosts) b += v.capacity() * sizeof(Ghost);
        for (const auto& v : movers) b += v.capacity() * sizeof(std::uint32_t);
        b += (ref_grid.start.capacity() + ref_grid.items.capacity() + ref_grid.filed.capacity()) *
                 sizeof(Index) +
             ref_grid.moved.capacity() + ref_grid.apart.capacity() * sizeof(std::pair<Index, Index>);
        return b;
    }
};

/// A Vec3 array as 3 doubles per particle (the stages' view of it).
inline double* raw(std::vector<Vec3>& v) { return reinterpret_cast<double*>(v.data()); }
inline const double* raw(const std::vector<Vec3>& v) { return reinterpret_cast<const double*>(v.data()); }
static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 arrays are read as 3 doubles per entry");

inline Simulation::PairPassArgs::PairPassArgs(const LawParts& parts, std::vector<Vec3>& h, std::vector<Vec3>& rh,
                                              std::vector<Vec3>& lh, std::vector<Vec3>& lrh, const std::vector<Vec3>& vel,
                                              const std::vector<Vec3>& spin) {
    const bool epsd = parts.rolling == RollingModel::epsd;
    hist = parts.tangential ? raw(h) : nullptr;
    rhist = epsd ? raw(rh) : nullptr;
    loose_hist = parts.tangential ? raw(lh) : nullptr;
    loose_rhist = epsd ? raw(lrh) : nullptr;
    v = raw(vel);
    w = raw(spin);
}

template <class F>
void Simulation::for_rows(std::size_t n, F&& fn) {
    if (pool_->serial(n)) { fn(std::size_t(0), n, 0); return; }
    auto& split = ws_->split;
    if (split.size() != std::size_t(pool_->size()) + 1 || split.back() != n) balance_rows();
    pool_->run([&](int tid) { fn(split[tid], split[tid + 1], tid); });
}

}  // namespace hopper
