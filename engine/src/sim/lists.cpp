// The lists stage and what changes the lists: the rebuild (neighbour and wall lists, contact
// history carried over, particles reordered into the grid's cell order), the in-place
// compaction after particles are removed, each pair's owner and the force passes' row blocks.
#include "hopper/simulation.h"

#include "hopper/fields.h"
#include "sim/workspace.h"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace hopper {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

void Simulation::list_rebuild(const std::vector<std::int64_t>& new_to_old) {
    const auto t0 = Clock::now();
    const Domain& dom = model_.domain;
    const std::size_t N = p_.size();
    if (dom.any_periodic()) {
        const Vec3 L = dom.length();
        for (std::size_t i = 0; i < N; ++i)
            for (int a = 0; a < 3; ++a)
                if (dom.periodic[a]) {
                    double& c = p_.x[i][a];
                    c -= L[a] * std::floor((c - dom.lo[a]) / L[a]);
                    if (c >= dom.hi[a]) c = dom.lo[a];
                }
    }
    const double* share = nullptr;
    if (model_.skin_steps > 0) {
        // Adaptive skin: a particle's share is what it travels in skin_steps steps at its
        // present speed, between skin/20 and skin/2.
        share_.resize(N);
        const double span = model_.skin_steps * model_.dt, lo = 0.05 * skin_, hi = 0.5 * skin_;
        // A short periodic axis (a thin slab): each particle's extended radius stays within a
        // quarter of the shortest periodic length, so that a pair is in reach through one
        // image only (neighbor.cpp); make_run refuses a length below 4 (r_max + skin/20).
        const double quarter = 0.2499999 * dom.min_periodic_length();
        // (a scene without a periodic axis never scans the radii for it)
        const double rmax = N && dom.any_periodic() ? *std::max_element(p_.radius.begin(), p_.radius.end()) : 0.0;
        if (dom.any_periodic() && rmax + hi > quarter) {
            for_rows(N, [&](std::size_t b, std::size_t e, int) {
                for (std::size_t i = b; i < e; ++i)
                    share_[i] = std::clamp(span * p_.v[i].norm(), lo, std::max(lo, std::min(hi, quarter - p_.radius[i])));
            });
        } else {
            for_rows(N, [&](std::size_t b, std::size_t e, int) {
                for (std::size_t i = b; i < e; ++i) share_[i] = std::clamp(span * p_.v[i].norm(), lo, hi);
            });
        }
        share = share_.data();
    } else {
        share_.clear();
        share_.shrink_to_fit();
    }
    std::vector<std::int64_t> composed;
    const std::vector<std::int64_t>* map = &new_to_old;
    if (model_.sort_threshold > 0 && N >= model_.sort_threshold) {
        // The grid's own cell order: the search then scans contiguous ranges of particles.
        // Each thread writes the rows it owns in the force passes (the blocks of the last
        // build: close enough, the lists change little between builds).
        const auto order = grid_order(p_, dom, skin_, share);
        permute_particles(order);
        if (share) share = share_.data();  // the shares were permuted too (another buffer)
        composed.resize(N);
        for (std::size_t k = 0; k < N; ++k) composed[k] = new_to_old.empty() ? std::int64_t(order[k]) : new_to_old[order[k]];
        map = &composed;
    }
    PairList fresh;
    build_pair_list(p_, dom, skin_, *pool_, fresh, share);
    WallList wfresh;
    build_wall_list(p_, model_.walls, skin_, *pool_, wfresh, share);
    const bool rolling_springs = parts_.rolling == RollingModel::epsd;
    if (parts_.tangential || rolling_springs) {
        transfer_history(pairs_, *map, fresh, pool_.get(), parts_.tangential, rolling_springs);
        transfer_history(wlist_, *map, wfresh, parts_.tangential, rolling_springs);
    }
    pairs_ = std::move(fresh);
    wlist_ = std::move(wfresh);
    x_at_build_.resize(N);
    for_rows(N, [&](std::size_t b, std::size_t e, int) { std::copy(p_.x.begin() + b, p_.x.begin() + e, x_at_build_.begin() + b); });
    lists_changed();
    need_rebuild_ = false;
    ++prof_.rebuilds;
    prof_.list_rebuild += seconds_since(t0);
}

void Simulation::permute_particles(const std::vector<Index>& order) {
    // Particles::permute, in parallel: each thread gathers its block of rows into a scratch
    // array, which then trades places with the field (no allocation after the first build).
    // Every stored field of the registry, and the skin shares.
    const std::size_t N = order.size();
    auto gather = [&](auto& field, auto& scratch) {
        if (field.size() != N) return;  // an optional field left empty
        scratch.resize(N);
        for_rows(N, [&](std::size_t b, std::size_t e, int) {
            for (std::size_t k = b; k < e; ++k) scratch[k] = field[order[k]];
        });
        field.swap(scratch);
    };
    Workspace& ws = *ws_;
    auto scratch_for = [&](auto& field) -> auto& {
        using T = typename std::decay_t<decltype(field)>::value_type;
        if constexpr (std::is_same_v<T, Vec3>) return ws.perm_v;
        else if constexpr (std::is_same_v<T, double>) return ws.perm_d;
        else if constexpr (std::is_same_v<T, std::uint32_t>) return ws.perm_u32;
        else return ws.perm_u16;
    };
    for_each_array(p_, [&](const ParticleField&, auto& field) { gather(field, scratch_for(field)); });
    gather(share_, ws.perm_d);
}

void Simulation::lists_changed() {
    // What follows from the lists: each pair's row (the pack stage walks the list flat), and
    // the row blocks of the force passes.
    const std::size_t N = p_.size();
    balance_rows();
    auto& owner = ws_->pair_owner;
    if (pairs_.offset.size() == N + 1) {
        owner.resize(pairs_.j.size());
        for_rows(N, [&](std::size_t b, std::size_t e, int) {
            for (std::size_t i = b; i < e; ++i)
                std::fill(owner.begin() + pairs_.offset[i], owner.begin() + pairs_.offset[i + 1], Index(i));
        });
    } else {
        owner.clear();
    }
}

void Simulation::balance_rows() {
    // Blocks of rows of about equal work for the force passes: a particle costs about two pair
    // checks (zeroing, gravity, the kick), a wall candidate two. Blocks by particle count
    // alone leave one thread waiting where the other has the dense bed and the walls.
    const std::size_t N = p_.size();
    const int T = pool_->serial(N) ? 1 : pool_->size();
    auto& split_ = ws_->split;
    split_.assign(std::size_t(T) + 1, N);
    split_[0] = 0;
    if (T == 1 || pairs_.offset.size() != N + 1 || wlist_.offset.size() != N + 1) {
        for (int t = 1; t < T; ++t) split_[t] = pool_->block(N, t).first;
        return;
    }
    const double total = 2.0 * double(N) + double(pairs_.pairs()) + 2.0 * double(wlist_.entries());
    double acc = 0;
    int t = 1;
    for (std::size_t i = 0; i < N && t < T; ++i) {
        acc += 2.0 + double(pairs_.offset[i + 1] - pairs_.offset[i]) + 2.0 * double(wlist_.offset[i + 1] - wlist_.offset[i]);
        while (t < T && acc * T >= total * t) split_[t++] = i + 1;
    }
}

void Simulation::remove_particles(const std::vector<char>& keep) {
    const std::size_t Nold = p_.size();
    if (e_valid_) {
        // The energy guard's baseline loses what the removed particles carry away.
        double gone = 0;
        for (std::size_t i = 0; i < Nold; ++i)
            if (!keep[i])
                gone += 0.5 * p_.mass[i] * p_.v[i].squaredNorm() + 0.5 * p_.inertia[i] * p_.w[i].squaredNorm() -
                        p_.mass[i] * model_.gravity.dot(p_.x[i]);
        e_low_ -= gone;
    }
    auto old_to_new = p_.compact(keep);
    if (need_rebuild_ || pairs_.offset.size() != Nold + 1 || wlist_.offset.size() != Nold + 1 || x_at_build_.size() != Nold ||
        (model_.skin_steps > 0 && share_.size() != Nold)) {
        std::vector<std::int64_t> new_to_old(p_.size());
        for (std::size_t i = 0; i < Nold; ++i)
            if (old_to_new[i] >= 0) new_to_old[old_to_new[i]] = std::int64_t(i);
        list_rebuild(new_to_old);  // the history follows the surviving particles
        return;
    }
    compact_lists(keep, old_to_new);
}

void Simulation::compact_lists(const std::vector<char>& keep, const std::vector<std::int64_t>& old_to_new) {
    const std::size_t Nold = keep.size();
    // The lists stay valid for the survivors (their skin is untouched): drop the rows and the
    // pairs of the removed particles and renumber, in place, instead of a rebuild (a discharge
    // removes a few particles every few dozen steps).
    const auto t0 = Clock::now();
    const bool tang = !pairs_.hist.empty(), per = !pairs_.image.empty(), roll = !pairs_.rhist.empty();
    std::size_t w = 0, row = 0;
    for (std::size_t i = 0; i < Nold; ++i) {
        const Index kb = pairs_.offset[i], ke = pairs_.offset[i + 1];
        if (!keep[i]) continue;
        pairs_.offset[row] = Index(w);
        for (Index k = kb; k < ke; ++k) {
            const Index j = pairs_.j[k];
            if (!keep[j]) continue;
            pairs_.j[w] = Index(old_to_new[j]);
            if (tang) pairs_.hist[w] = pairs_.hist[k];
            if (roll) pairs_.rhist[w] = pairs_.rhist[k];
            if (per) pairs_.image[w] = pairs_.image[k];
            ++w;
        }
        x_at_build_[row] = x_at_build_[i];
        if (!share_.empty()) share_[row] = share_[i];
        ++row;
    }
    pairs_.offset[row] = Index(w);
    pairs_.offset.resize(row + 1);
    pairs_.j.resize(w);
    if (tang) pairs_.hist.resize(w);
    if (roll) pairs_.rhist.resize(w);
    if (per) pairs_.image.resize(w);
    x_at_build_.resize(row);
    if (!share_.empty()) share_.resize(row);
    const bool wtang = !wlist_.hist.empty(), wroll = !wlist_.rhist.empty();
    w = 0;
    row = 0;
    for (std::size_t i = 0; i < Nold; ++i) {
        const Index kb = wlist_.offset[i], ke = wlist_.offset[i + 1];
        if (!keep[i]) continue;
        wlist_.offset[row] = Index(w);
        for (Index k = kb; k < ke; ++k, ++w) {
            wlist_.wall[w] = wlist_.wall[k];
            wlist_.elem[w] = wlist_.elem[k];
            if (wtang) wlist_.hist[w] = wlist_.hist[k];
            if (wroll) wlist_.rhist[w] = wlist_.rhist[k];
        }
        ++row;
    }
    wlist_.offset[row] = Index(w);
    wlist_.offset.resize(row + 1);
    wlist_.wall.resize(w);
    wlist_.elem.resize(w);
    if (wtang) wlist_.hist.resize(w);
    if (wroll) wlist_.rhist.resize(w);
    lists_changed();
    prof_.list_rebuild += seconds_since(t0);
}

}  // namespace hopper
