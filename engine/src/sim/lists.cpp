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
    ws_->xr_fresh = false;  // the particles may be wrapped and reordered
    ws_->vw_fresh = false;
    fold_loose_pairs();  // the old lists, whole, for the history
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
                for (std::size_t i = b; i < e; ++i) share_[i] = fresh_share(i);
            });
        }
        share = share_.data();
    } else {
        share_.clear();
        share_.shrink_to_fit();
    }
    std::vector<std::int64_t> composed;
    const std::vector<std::int64_t>* map = &new_to_old;
    CellGrid grid;
    if (model_.sort_threshold > 0 && N >= model_.sort_threshold) {
        // The grid's own cell order: the search then scans contiguous ranges of particles.
        // Each thread writes the rows it owns in the force passes (the blocks of the last
        // build: close enough, the lists change little between builds).
        grid = cell_grid(p_, dom, skin_, share, pool_.get());
        const std::vector<Index>& order = grid.items;
        permute_particles(order);
        if (share) share = share_.data();  // the shares were permuted too (another buffer)
        composed.resize(N);
        for (std::size_t k = 0; k < N; ++k) composed[k] = new_to_old.empty() ? std::int64_t(order[k]) : new_to_old[order[k]];
        map = &composed;
        grid.to_cell_order();  // the search's grid: the same particles, now in its order
    }
    PairList fresh;
    build_pair_list(p_, dom, skin_, *pool_, fresh, share, &grid);  // (no sort: empty, a grid of its own)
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
    skin_used_ = false;
    local_added_ = 0;
    ++prof_.rebuilds;
    prof_.list_rebuild += seconds_since(t0);
}

double Simulation::fresh_share(std::size_t i) const {
    // What the particle travels in skin_steps steps at its present speed, between skin/20 and
    // skin/2 (no periodic axis: list_rebuild caps it further for a short one).
    const double span = model_.skin_steps * model_.dt;
    return std::clamp(span * p_.v[i].norm(), 0.05 * skin_, 0.5 * skin_);
}

namespace {

/// Appends count[g] entries at the end of row rows[g] (ascending rows) of CSR lists of `size`
/// entries, in place: each array (null: one the lists do not have) grows by the total and its
/// entries after each such row move up; the new entries are left to fill(row, first new entry,
/// count), called after the offsets are updated.
template <class Fill, class... Arrays>
void append_to_rows(std::vector<Index>& offset, const std::vector<std::pair<Index, Index>>& rows, std::size_t size,
                    Fill&& fill, Arrays*... arrays) {
    std::size_t total = 0;
    for (const auto& r : rows) total += r.second;
    if (total == 0) return;
    auto grow = [&](auto* a) { if (a) a->resize(size + total); };
    (grow(arrays), ...);
    // From the last row down: the entries after row r move up by the new entries of the rows
    // up to r (one move per stretch between such rows).
    std::size_t shift = total, end = size;
    for (std::size_t g = rows.size(); g-- > 0;) {
        const std::size_t from = offset[rows[g].first + 1];
        auto up = [&](auto* a) {
            if (a) std::move_backward(a->begin() + std::ptrdiff_t(from), a->begin() + std::ptrdiff_t(end), a->begin() + std::ptrdiff_t(end + shift));
        };
        (up(arrays), ...);
        shift -= rows[g].second;
        end = from;
    }
    std::size_t g = 0, acc = 0;
    const std::size_t N = offset.size() - 1;
    for (std::size_t i = 0; i < N; ++i) {
        offset[i] += Index(acc);
        if (g < rows.size() && rows[g].first == i) acc += rows[g++].second;
    }
    offset[N] += Index(acc);
    for (const auto& r : rows) fill(r.first, std::size_t(offset[r.first + 1]) - r.second, std::size_t(r.second));
}

/// The array, or null where the lists do not have it.
template <class V>
V* if_present(V& v, bool present) { return present ? &v : nullptr; }

}  // namespace

void Simulation::lists_update() {
    std::size_t total = 0;
    for (std::size_t t = 0; t < ws_->nmovers.size(); ++t) total += ws_->nmovers[t];
    const std::size_t N = p_.size();
    const bool local = model_.local_update_max > 0 && total <= model_.local_update_max && !model_.domain.any_periodic() &&
                       share_.size() == N && x_at_build_.size() == N && pairs_.offset.size() == N + 1 &&
                       wlist_.offset.size() == N + 1 && 16 * local_added_ <= pairs_.pairs();
    if (!local) {
        list_rebuild();
        return;
    }
    // The movers of the drift, in ascending order (each thread's rows follow the last one's).
    std::vector<Index> movers;
    movers.reserve(total);
    for (std::size_t t = 0; t < ws_->nmovers.size(); ++t)
        movers.insert(movers.end(), ws_->movers[t].begin(), ws_->movers[t].begin() + std::ptrdiff_t(ws_->nmovers[t]));
    update_movers(movers);
}

void ReferenceGrid::build(const std::vector<Vec3>& x, const std::vector<double>& radius, const std::vector<double>& share,
                          ThreadPool* pool) {
    // Cells of twice the largest extended radius: a mover's partners lie in the 3 x 3 x 3 cells
    // around it (fewer, larger cells where a few particles span a large box).
    const std::size_t N = x.size();
    const ExtentBounds eb = extent_bounds(x, [&](std::size_t i) { return radius[i] + share[i]; }, pool);
    lo = eb.lo;
    emax = eb.emax;
    const Vec3 hi = eb.hi;
    cell = std::max(2 * emax, 1e-9);
    const Vec3 ext = hi - lo;
    const double max_cells = std::max(8.0 * double(N), 4096.0);
    auto cells_for = [&](double c) { return ((ext / c).array().floor() + 1.0).prod(); };
    while (cells_for(cell) > max_cells) cell *= 1.25;
    for (int a = 0; a < 3; ++a) n[a] = int(std::floor(ext[a] / cell)) + 1;
    const std::size_t ncell = std::size_t(n[0]) * std::size_t(n[1]) * std::size_t(n[2]);
    std::vector<Index> cells(N);
    parallel_for(pool, N, [&](std::size_t b, std::size_t e, int) {
        for (std::size_t i = b; i < e; ++i) cells[i] = cell_of(x[i]);
    });
    start.assign(ncell + 1, 0);
    for (std::size_t i = 0; i < N; ++i) ++start[cells[i] + 1];
    for (std::size_t k = 0; k < ncell; ++k) start[k + 1] += start[k];
    items.resize(N);
    std::vector<Index> fill(start.begin(), start.end() - 1);
    for (std::size_t i = 0; i < N; ++i) items[fill[cells[i]]++] = Index(i);
    moved.assign(N, 0);
    filed.assign(N, 0);
    apart.clear();
    valid = true;
}

void ReferenceGrid::relist(const std::vector<Index>& changed, const std::vector<Vec3>& x, const std::vector<double>& radius,
                           const std::vector<double>& share, ThreadPool* pool) {
    if (16 * (apart.size() + changed.size()) > items.size()) {
        build(x, radius, share, pool);
        return;
    }
    for (Index k : changed) {
        emax = std::max(emax, radius[k] + share[k]);
        const Index c = cell_of(x[k]);
        if (moved[k]) {
            if (filed[k] == c) continue;
            apart.erase(std::lower_bound(apart.begin(), apart.end(), std::make_pair(filed[k], k)));
        }
        moved[k] = 1;
        filed[k] = c;
        apart.insert(std::lower_bound(apart.begin(), apart.end(), std::make_pair(c, k)), std::make_pair(c, k));
    }
}

void Simulation::update_movers(const std::vector<Index>& movers) {
    // The lists stay valid if every pair not listed was at least its two extended radii apart
    // at the two particles' last references, and neither has since moved more than its share
    // (the references may be of different times). A mover takes its present position as its
    // reference and a fresh share; its pairs now in reach join the loose pairs and its walls
    // now in reach its wall row; the listed ones stay (a stale entry costs a distance test per
    // step until the next build). Each search visits the cells around the mover only.
    const auto t0 = Clock::now();
    Workspace& ws = *ws_;
    for (Index k : movers) {
        x_at_build_[k] = p_.x[k];
        share_[k] = fresh_share(k);
    }
    ReferenceGrid& g = ws.ref_grid;
    if (!g.valid) g.build(x_at_build_, p_.radius, share_, pool_.get());
    else g.relist(movers, x_at_build_, p_.radius, share_, pool_.get());
    auto listed = [&](Index a, Index b) {
        for (Index q = pairs_.offset[a]; q < pairs_.offset[a + 1]; ++q)
            if (pairs_.j[q] == b) return true;
        const auto lo = std::lower_bound(loose_.owner.begin(), loose_.owner.end(), a);
        for (auto q = std::size_t(lo - loose_.owner.begin()); q < loose_.size() && loose_.owner[q] == a; ++q)
            if (loose_.j[q] == b) return true;
        return false;
    };
    // New pairs, each owned by its mover (a pair of two movers once, by the lower one), in
    // ascending (owner, partner) order like the loose pairs.
    std::vector<std::pair<Index, Index>> add;
    std::vector<Index> cand;
    for (Index k : movers) {
        const Vec3 xk = x_at_build_[k];
        const double ek = p_.radius[k] + share_[k];
        cand.clear();
        auto test = [&](Index j) {
            const Vec3 d = x_at_build_[j] - xk;
            const double cut = ek + p_.radius[j] + share_[j];
            if ((d.x() * d.x() + d.y() * d.y()) + d.z() * d.z() < cut * cut && j != k) cand.push_back(j);
        };
        g.visit(xk, ek + g.emax, test);
        std::sort(cand.begin(), cand.end());
        for (Index j : cand) {
            if (j < k && std::binary_search(movers.begin(), movers.end(), j)) continue;
            if (listed(k, j) || listed(j, k)) continue;
            add.emplace_back(k, j);
        }
    }
    if (!add.empty()) {
        // Merged into the loose pairs (both sorted), new springs at rest.
        LoosePairs out;
        const std::size_t n = loose_.size() + add.size();
        const bool h = parts_.tangential, r = parts_.rolling == RollingModel::epsd;
        out.owner.reserve(n);
        out.j.reserve(n);
        if (h) out.hist.reserve(n);
        if (r) out.rhist.reserve(n);
        std::size_t q = 0, a = 0;
        while (q < loose_.size() || a < add.size()) {
            const bool old = a == add.size() ||
                             (q < loose_.size() && std::make_pair(loose_.owner[q], loose_.j[q]) < add[a]);
            if (old) {
                out.owner.push_back(loose_.owner[q]);
                out.j.push_back(loose_.j[q]);
                if (h) out.hist.push_back(loose_.hist[q]);
                if (r) out.rhist.push_back(loose_.rhist[q]);
                ++q;
            } else {
                out.owner.push_back(add[a].first);
                out.j.push_back(add[a].second);
                if (h) out.hist.push_back(Vec3::Zero());
                if (r) out.rhist.push_back(Vec3::Zero());
                ++a;
            }
        }
        loose_ = std::move(out);
    }
    // New walls in reach of each mover, at the end of its wall row.
    std::vector<std::uint16_t> add_w, W;
    std::vector<Index> add_e, E, tris;
    std::vector<std::pair<Index, Index>> wrow;
    for (Index k : movers) {
        W.clear();
        E.clear();
        wall_candidates(p_.x[k], p_.radius[k] + share_[k], model_.walls, W, E, tris);
        Index n = 0;
        for (std::size_t c = 0; c < W.size(); ++c) {
            bool have = false;
            for (Index q = wlist_.offset[k]; q < wlist_.offset[k + 1] && !have; ++q)
                have = wlist_.wall[q] == W[c] && wlist_.elem[q] == E[c];
            if (have) continue;
            add_w.push_back(W[c]);
            add_e.push_back(E[c]);
            ++n;
        }
        if (n) wrow.emplace_back(k, n);
    }
    if (!add_w.empty()) {
        const bool wh = parts_.tangential, wr = parts_.rolling == RollingModel::epsd;
        std::size_t next = 0;
        append_to_rows(
            wlist_.offset, wrow, wlist_.wall.size(),
            [&](Index, std::size_t at, std::size_t n) {
                for (std::size_t q = 0; q < n; ++q, ++next) {
                    wlist_.wall[at + q] = add_w[next];
                    wlist_.elem[at + q] = add_e[next];
                    if (wh) wlist_.hist[at + q].setZero();
                    if (wr) wlist_.rhist[at + q].setZero();
                }
            },
            &wlist_.wall, &wlist_.elem, if_present(wlist_.hist, wh), if_present(wlist_.rhist, wr));
        balance_rows();  // the row blocks follow the lists (as a resumed run sets them)
    }
    local_added_ += add.size() + add_w.size();
    skin_used_ = false;
    ++prof_.local_updates;
    prof_.movers += movers.size();
    const double took = seconds_since(t0);
    prof_.list_rebuild += took;
    prof_.local_update += took;
}

void Simulation::fold_loose_pairs() {
    ws_->ref_grid.valid = false;
    if (loose_.owner.empty()) return;
    std::vector<std::pair<Index, Index>> rows;
    for (std::size_t q = 0; q < loose_.size(); ++q) {
        if (rows.empty() || rows.back().first != loose_.owner[q]) rows.emplace_back(loose_.owner[q], 0);
        ++rows.back().second;
    }
    const bool h = parts_.tangential, r = parts_.rolling == RollingModel::epsd;
    std::size_t next = 0;
    append_to_rows(
        pairs_.offset, rows, pairs_.j.size(),
        [&](Index, std::size_t at, std::size_t n) {
            for (std::size_t q = 0; q < n; ++q, ++next) {
                pairs_.j[at + q] = loose_.j[next];
                if (h) pairs_.hist[at + q] = loose_.hist[next];
                if (r) pairs_.rhist[at + q] = loose_.rhist[next];
            }
        },
        &pairs_.j, if_present(pairs_.hist, h), if_present(pairs_.rhist, r));
    loose_ = LoosePairs{};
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
    // What follows from the lists: each pair's row (the pack stage walks the list flat), the
    // row blocks of the force passes, and whether the bed is uniform (one radius, mass and
    // moment of inertia, bit for bit: a monodisperse bed of one material).
    const std::size_t N = p_.size();
    balance_rows();
    bool uniform = N > 0;
    for (std::size_t i = 1; i < N && uniform; ++i)
        uniform = p_.radius[i] == p_.radius[0] && p_.mass[i] == p_.mass[0] && p_.inv_inertia[i] == p_.inv_inertia[0];
    ws_->uniform = uniform;
    auto& owner = ws_->pair_owner;
    if (pairs_.offset.size() == N + 1) {
        owner.resize(pairs_.j.size());
        ws_->pair_seen.resize(pairs_.j.size() + 8);
        // The pair stage's look-ahead: the largest j - owner, only for a bed that uses it.
        const bool reach = Workspace::look_ahead(N);
        std::vector<std::size_t> ahead(std::size_t(pool_->size()), 0);
        for_rows(N, [&](std::size_t b, std::size_t e, int tid) {
            std::size_t far = 0;
            for (std::size_t i = b; i < e; ++i) {
                std::fill(owner.begin() + pairs_.offset[i], owner.begin() + pairs_.offset[i + 1], Index(i));
                if (reach)
                    for (auto k = pairs_.offset[i]; k < pairs_.offset[i + 1]; ++k)
                        if (std::size_t(pairs_.j[k]) > i) far = std::max(far, std::size_t(pairs_.j[k]) - i);
            }
            ahead[std::size_t(tid)] = far;
            // Every pair's springs may be non-zero (moved, carried over or loaded).
            std::fill(ws_->pair_seen.begin() + pairs_.offset[b], ws_->pair_seen.begin() + pairs_.offset[e], std::uint8_t(1));
        });
        ws_->pair_ahead = *std::max_element(ahead.begin(), ahead.end());
    } else {
        owner.clear();
        ws_->pair_seen.clear();
        ws_->pair_ahead = 0;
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
    if (e_valid_ || ledger_.on) {
        // The energy guard's baseline loses what the removed particles carry away; the ledger
        // counts it.
        double gone = 0;
        for (std::size_t i = 0; i < Nold; ++i)
            if (!keep[i])
                gone += 0.5 * p_.mass[i] * p_.v[i].squaredNorm() + 0.5 * p_.inertia[i] * p_.w[i].squaredNorm() -
                        p_.mass[i] * model_.gravity.dot(p_.x[i]);
        if (e_valid_) e_low_ -= gone;
        if (ledger_.on) ledger_.removed += gone;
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
    {
        // The loose pairs: renumbered (the order holds), those of removed particles dropped.
        std::size_t lw = 0;
        for (std::size_t q = 0; q < loose_.size(); ++q) {
            if (!keep[loose_.owner[q]] || !keep[loose_.j[q]]) continue;
            loose_.owner[lw] = Index(old_to_new[loose_.owner[q]]);
            loose_.j[lw] = Index(old_to_new[loose_.j[q]]);
            if (!loose_.hist.empty()) loose_.hist[lw] = loose_.hist[q];
            if (!loose_.rhist.empty()) loose_.rhist[lw] = loose_.rhist[q];
            ++lw;
        }
        loose_.owner.resize(lw);
        loose_.j.resize(lw);
        if (!loose_.hist.empty()) loose_.hist.resize(lw);
        if (!loose_.rhist.empty()) loose_.rhist.resize(lw);
        // The local updates' grid keeps its cells: the survivors renumbered in place.
        ReferenceGrid& g = ws_->ref_grid;
        if (g.valid) {
            std::size_t gw = 0;
            const std::size_t ncell = g.start.size() - 1;
            for (std::size_t c = 0; c < ncell; ++c) {
                const Index qb = g.start[c], qe = g.start[c + 1];
                g.start[c] = Index(gw);
                for (Index q = qb; q < qe; ++q)
                    if (keep[g.items[q]]) g.items[gw++] = Index(old_to_new[g.items[q]]);
            }
            g.start[ncell] = Index(gw);
            g.items.resize(gw);
            std::size_t mw = 0;
            for (std::size_t i = 0; i < keep.size(); ++i)
                if (keep[i]) { g.moved[mw] = g.moved[i]; g.filed[mw] = g.filed[i]; ++mw; }
            g.moved.resize(mw);
            g.filed.resize(mw);
            std::size_t aw = 0;
            for (const auto& [c, i] : g.apart)
                if (keep[i]) g.apart[aw++] = {c, Index(old_to_new[i])};
            g.apart.resize(aw);  // still sorted: the renumbering keeps the order
        }
    }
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
