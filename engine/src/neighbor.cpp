#include "hopper/neighbor.h"

#include "neighbor_reference.h"
#include "simd/stages.h"


#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace hopper {

namespace {

double median_of(std::vector<double> r) {
    auto mid = r.begin() + r.size() / 2;
    std::nth_element(r.begin(), mid, r.end());
    return *mid;
}

// The grid of the neighbour search: cells of twice the median extended radius (larger where
// that would give too many cells), the cell order of grid_axes(), and the particles sorted
// into cells (stable: ascending index inside each cell). Throws where a periodic length is too
// short for the largest particle.
CellGrid make_grid(const Particles& p, const Domain& dom, const std::vector<double>& ext_r, ThreadPool* pool) {
    const std::size_t N = p.size();
    const Vec3 L = dom.length();
    // The bounds and the largest extended radius (the same for any thread count).
    const ExtentBounds eb = extent_bounds(p.x, [&](std::size_t i) { return ext_r[i]; }, pool);
    const double emax = eb.emax;
    Vec3 lo = eb.lo, hi = eb.hi;
    CellGrid g;
    double c = 2.0 * median_of(ext_r);
    for (int a = 0; a < 3; ++a)
        if (dom.periodic[a]) { lo[a] = dom.lo[a]; hi[a] = dom.hi[a]; }
    const Vec3 ext = (hi - lo).cwiseMax(c);
    // Keep the grid to a few cells per particle: a handful of particles in a big box gets
    // big cells.
    const double max_cells = std::max(8.0 * double(N), 4096.0);
    // Count cells as they are laid out below (floor + 1 per axis): a thin axis whose floor is 0
    // must not make the product 0 while the other axes are long (particles flung far apart).
    auto cells_for = [&](double cs) { return ((ext / cs).array().floor() + 1.0).prod(); };
    while (cells_for(c) > 8 * max_cells) c *= 1.25;
    g.lo = lo;
    for (int a = 0; a < 3; ++a) {
        if (dom.periodic[a]) {
            g.n[a] = std::max(1, int(std::floor(L[a] / c)));
            g.cell[a] = L[a] / g.n[a];
            // A short axis (fewer cells than the search stencil spans): the stencil visits a cell
            // at two images, and the distance test keeps the one in reach; that one is unique
            // while the length is at least two extended diameters, 4 emax (Simulation caps the
            // skin shares so that it is, and make_run refuses a length below the floor).
            const int kmax = int(std::ceil(2 * emax / g.cell[a]));
            if (g.n[a] < 2 * kmax + 1 && (L[a] < 4 * emax || g.n[a] < kmax + 1))
                throw std::runtime_error(
                    "periodic length along axis " + std::string(1, "xyz"[a]) + " (" + std::to_string(L[a]) +
                    " m) is too short for the largest particle with its skin: it must be at least " +
                    std::to_string(4 * emax) + " m (two diameters plus the skin); enlarge domain.lo/domain.hi");
        } else {
            g.cell[a] = c;
            g.n[a] = int(std::floor(ext[a] / c)) + 1;
        }
    }
    g.ax = grid_axes(p);
    const int A0 = g.ax[0], A1 = g.ax[1], A2 = g.ax[2];
    g.ncell = std::size_t(g.n[0]) * g.n[1] * g.n[2];
    const std::size_t ncell = g.ncell;
    g.cell_size = c;

    // Counting sort into cells (stable: ascending particle index inside each cell).
    // Each particle's cell (in parallel: the floors and clamps are most of the work), then
    // the counts.
    std::vector<Index> cell_of(N);
    auto cells = [&](std::size_t b, std::size_t e, int) {
        for (std::size_t i = b; i < e; ++i) {
            const auto& x = p.x[i];
            cell_of[i] = Index(g.index(g.coord(x[A0], A0), g.coord(x[A1], A1), g.coord(x[A2], A2)));
        }
    };
    parallel_for(pool, N, cells);
    g.start.assign(ncell + 1, 0);
    for (std::size_t i = 0; i < N; ++i) ++g.start[cell_of[i] + 1];
    for (std::size_t k = 0; k < ncell; ++k) g.start[k + 1] += g.start[k];
    g.items.resize(N);
    {
        std::vector<Index> fill(g.start.begin(), g.start.end() - 1);
        for (std::size_t i = 0; i < N; ++i) g.items[fill[cell_of[i]]++] = Index(i);
    }

    return g;
}

std::vector<double> extended_radii(const Particles& p, double skin, const double* share) {
    // Extended radii e = r + s: the pair (i, j) is listed when |x_j - x_i| < e_i + e_j.
    std::vector<double> ext_r(p.size());
    for (std::size_t i = 0; i < p.size(); ++i) ext_r[i] = p.radius[i] + (share ? share[i] : 0.5 * skin);
    return ext_r;
}

}  // namespace

CellGrid cell_grid(const Particles& p, const Domain& dom, double skin, const double* share, ThreadPool* pool) {
    if (p.size() == 0) return {};
    return make_grid(p, dom, extended_radii(p, skin, share), pool);
}

std::vector<Index> grid_order(const Particles& p, const Domain& dom, double skin, const double* share, ThreadPool* pool) {
    return cell_grid(p, dom, skin, share, pool).items;
}

void CellGrid::to_cell_order() { std::iota(items.begin(), items.end(), Index(0)); }

namespace {

/// The search of one particle's row of the half list over the grid's cells (build_pair_list):
/// the candidates of each run of cells along the run axis, the owner and distance tests.
struct RowSearch {
    const Domain& dom;
    const CellGrid& g;
    bool periodic, ident;
    simd::RunScanFn vscan;
    Vec3 L;
    int A0, A1, A2;
    const Vec3* X;
    const double* RAW_X;
    const double* RAD;
    const Index* START;
    const Index* ITEMS;

    /// Rows [b, e): appends each row's partners (and image codes) to J (IMG) and its count to
    /// offset[i + 1]. One loop in one function, its pointers and row buffers in locals: the
    /// row's stores (an image code is a char, which may alias anything) must not force reloads
    /// of the particle arrays or of the buffers (a call per particle measured 11 % slower).
    void rows(std::size_t b, std::size_t e, std::vector<Index>& J, std::vector<std::uint8_t>& IMG, Index* offset) {
        const Vec3* const X = this->X;
        const double* const RAW_X = this->RAW_X;
        const double* const RAD = this->RAD;
        const Index* const START = this->START;
        const Index* const ITEMS = this->ITEMS;
        const bool periodic = this->periodic, ident = this->ident;
        const simd::RunScanFn vscan = this->vscan;
        std::vector<std::pair<Index, std::uint8_t>> row;
        std::vector<Index> rowj;  // the vector scan's rows (no image codes)
        for (std::size_t i = b; i < e; ++i) {
            const Vec3 xi = X[i];
            const double ri = RAD[i];
            const double reach = 2 * ri;
            // Exact cell range of the search cube x +- reach along each axis.
            int c0[3], c1[3];
            for (int a = 0; a < 3; ++a) {
                if (dom.periodic[a]) {
                    c0[a] = int(std::floor((xi[a] - reach - g.lo[a]) / g.cell[a]));
                    c1[a] = int(std::floor((xi[a] + reach - g.lo[a]) / g.cell[a]));
                } else {
                    c0[a] = g.coord(xi[a] - reach, a);
                    c1[a] = g.coord(xi[a] + reach, a);
                }
            }
            std::size_t nrow = 0;
            // Image shift per axis (periodic axes): -1, 0 or +1 period.
            int sh[3] = {0, 0, 0};
            for (int zz = c0[A2]; zz <= c1[A2]; ++zz) {
                int z = zz;
                sh[A2] = 0;
                if (dom.periodic[A2]) { if (z < 0) { z += g.n[A2]; sh[A2] = -1; } else if (z >= g.n[A2]) { z -= g.n[A2]; sh[A2] = 1; } }
                for (int yy = c0[A1]; yy <= c1[A1]; ++yy) {
                    int y = yy;
                    sh[A1] = 0;
                    if (dom.periodic[A1]) { if (y < 0) { y += g.n[A1]; sh[A1] = -1; } else if (y >= g.n[A1]) { y -= g.n[A1]; sh[A1] = 1; } }
                    // Cells along the run axis are contiguous in the sorted items: scan each
                    // run of cells [x0, x1] in one loop (a periodic range that wraps is
                    // scanned cell by cell).
                    auto scan = [&](int x0, int x1, int sx) {
                        sh[A0] = sx;
                        const std::uint8_t code = std::uint8_t((sh[0] + 1) + 3 * (sh[1] + 1) + 9 * (sh[2] + 1));
                        const Vec3 shift = periodic ? image_shift(code, L) : Vec3::Zero();
                        const Index qb = START[g.index(x0, y, z)], qe = START[g.index(x1, y, z) + 1];
                        if (vscan) {
                            // Room for whole-vector stores past the kept partners.
                            if (rowj.size() < nrow + (qe - qb) + 8) rowj.resize(2 * (nrow + (qe - qb)) + 8);
                            nrow = vscan(RAW_X, RAD, qb, qe, Index(i), rowj.data(), nrow);
                            return;
                        }
                        if (row.size() < nrow + (qe - qb)) row.resize(2 * (nrow + (qe - qb)));
                        auto* R = row.data();
                        // Owner test and distance test without branches (both are coin
                        // flips the branch predictor cannot learn): every candidate is
                        // written, the next one overwrites it unless it is kept.
                        auto test = [&](Index j) {
                            const double rj = RAD[j];
                            const double cut = ri + rj;
                            const bool own = (rj < ri) | ((rj == ri) & (j > Index(i)));
                            const Vec3 d = X[j] + shift - xi;
                            const bool near = (d.x() * d.x() + d.y() * d.y()) + d.z() * d.z() < cut * cut;  // as the run scan
                            R[nrow] = {j, code};
                            nrow += std::size_t(own & near);
                        };
                        if (ident)
                            for (Index q = qb; q < qe; ++q) test(q);
                        else
                            for (Index q = qb; q < qe; ++q) test(ITEMS[q]);
                    };
                    if (!dom.periodic[A0]) {
                        scan(c0[A0], c1[A0], 0);
                    } else {
                        for (int xx = c0[A0]; xx <= c1[A0]; ++xx) {
                            int x = xx, sx = 0;
                            if (x < 0) { x += g.n[A0]; sx = -1; } else if (x >= g.n[A0]) { x -= g.n[A0]; sx = 1; }
                            scan(x, x, sx);
                        }
                    }
                }
            }
            // Ascending partners (memory order); the cell scan mostly gives them so already.
            if (vscan) {
                if (!std::is_sorted(rowj.begin(), rowj.begin() + std::ptrdiff_t(nrow))) std::sort(rowj.begin(), rowj.begin() + std::ptrdiff_t(nrow));
                J.insert(J.end(), rowj.begin(), rowj.begin() + std::ptrdiff_t(nrow));
                offset[i + 1] = Index(nrow);
                continue;
            }
            if (!std::is_sorted(row.begin(), row.begin() + std::ptrdiff_t(nrow))) std::sort(row.begin(), row.begin() + std::ptrdiff_t(nrow));
            for (std::size_t r = 0; r < nrow; ++r) {
                J.push_back(row[r].first);
                if (periodic) IMG.push_back(row[r].second);
            }
            offset[i + 1] = Index(nrow);
        }
    }
};

}  // namespace

NeighborStats build_pair_list(const Particles& p, const Domain& dom, double skin, ThreadPool& pool,
                              PairList& out, const double* share, const CellGrid* grid) {
    const std::size_t N = p.size();
    out.offset.assign(N + 1, 0);
    out.j.clear();
    out.image.clear();
    out.hist.clear();
    out.rhist.clear();
    NeighborStats stats;
    if (N == 0) return stats;

    const bool periodic = dom.any_periodic();
    const Vec3 L = dom.length();
    const std::vector<double> ext_r = extended_radii(p, skin, share);
    // The rebuild's grid (cell_grid(), the particles then put in its order), or a new one.
    const bool given = grid && grid->items.size() == N;
    CellGrid own;
    if (!given) own = make_grid(p, dom, ext_r, &pool);
    const CellGrid& g = given ? *grid : own;
    const int A0 = g.ax[0], A1 = g.ax[1], A2 = g.ax[2];
    stats.cells = g.ncell;
    stats.cell_size = g.cell_size;
    // Particles already in the grid's cell order (the rebuild sorts them with grid_order()):
    // the candidates of a run of cells are a contiguous range of particles.
    bool ident = true;
    for (std::size_t q = 0; q < N && ident; ++q) ident = g.items[q] == Index(q);
    stats.in_cell_order = ident;
    // Particles in cell order, no periodic axis: the candidates of a run of cells are a range
    // of particles, tested eight at a time where the CPU has AVX-512.
    // (simd/stages.h: the AVX-512 run scan or its scalar twin; the same pairs either way).
    const simd::RunScanFn vscan = ident && !periodic ? simd::stages().run_scan : nullptr;

    // Rows, built per thread block, then joined in block order (deterministic).
    const int T = pool.size();
    std::vector<std::vector<Index>> tj(T);
    std::vector<std::vector<std::uint8_t>> timg(T);
    static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 arrays are read as 3 doubles per entry");
    pool.parallel_for(N, [&](std::size_t b, std::size_t e, int tid) {
        // Thread-local vectors, moved into place at the end, so that the two threads'
        // push_backs do not write the headers of tj[0] and tj[1], which share a cache line
        // (measured neutral here; docs/performance.md).
        std::vector<Index> J;
        std::vector<std::uint8_t> IMG;
        J.reserve(4 * (e - b));
        // Raw pointers: the row pushes must not force reloads of the particle arrays.
        RowSearch rs{dom, g, periodic, ident, vscan, L, A0, A1, A2, p.x.data(), reinterpret_cast<const double*>(p.x.data()),
                     ext_r.data(), g.start.data(), g.items.data()};
        rs.rows(b, e, J, IMG, out.offset.data());
        tj[tid] = std::move(J);
        timg[tid] = std::move(IMG);
    });
    for (std::size_t i = 0; i < N; ++i) out.offset[i + 1] += out.offset[i];
    out.j.resize(out.offset[N]);
    if (periodic) out.image.resize(out.offset[N]);
    for (int t = 0; t < T; ++t) {
        const std::size_t first = pool.serial(N) ? 0 : pool.block(N, t).first;
        std::copy(tj[t].begin(), tj[t].end(), out.j.begin() + out.offset[first]);
        if (periodic) std::copy(timg[t].begin(), timg[t].end(), out.image.begin() + out.offset[first]);
    }
    return stats;
}

Index wall_candidates(const Vec3& x, double reach, const std::vector<Wall>& walls, std::vector<std::uint16_t>& W,
                      std::vector<Index>& E, std::vector<Index>& tris) {
    const double reach2 = reach * reach;
    Index count = 0;
    for (std::size_t w = 0; w < walls.size(); ++w) {
        const Wall& wall = walls[w];
        if (wall.kind == Wall::Kind::mesh) {
            wall.mesh->query(x, reach, tris);
            for (Index tri : tris)
                if (wall.closest(x, tri).dist2 < reach2) {
                    W.push_back(std::uint16_t(w));
                    E.push_back(tri);
                    ++count;
                }
        } else if (wall.closest(x).dist2 < reach2) {
            W.push_back(std::uint16_t(w));
            E.push_back(0);
            ++count;
        }
    }
    return count;
}

void build_wall_list(const Particles& p, const std::vector<Wall>& walls, double skin,
                     ThreadPool& pool, WallList& out, const double* share) {
    const std::size_t N = p.size();
    out.offset.assign(N + 1, 0);
    out.wall.clear();
    out.elem.clear();
    out.hist.clear();
    out.rhist.clear();
    const int T = pool.size();
    std::vector<std::vector<std::uint16_t>> tw(T);
    std::vector<std::vector<Index>> te(T);
    pool.parallel_for(N, [&](std::size_t b, std::size_t e, int tid) {
        std::vector<std::uint16_t> W;  // thread-local (see build_pair_list)
        std::vector<Index> E;
        std::vector<Index> tris;
        for (std::size_t i = b; i < e; ++i) {
            const double reach = p.radius[i] + (share ? share[i] : 0.5 * skin);
            out.offset[i + 1] = wall_candidates(p.x[i], reach, walls, W, E, tris);
        }
        tw[tid] = std::move(W);
        te[tid] = std::move(E);
    });
    for (std::size_t i = 0; i < N; ++i) out.offset[i + 1] += out.offset[i];
    out.wall.resize(out.offset[N]);
    out.elem.resize(out.offset[N]);
    for (int t = 0; t < T; ++t) {
        const std::size_t first = pool.serial(N) ? 0 : pool.block(N, t).first;
        std::copy(tw[t].begin(), tw[t].end(), out.wall.begin() + out.offset[first]);
        std::copy(te[t].begin(), te[t].end(), out.elem.begin() + out.offset[first]);
    }
}

void transfer_history(const PairList& old, const std::vector<std::int64_t>& new_to_old, PairList& fresh, ThreadPool* pool,
                      bool springs, bool rolling) {
    const std::size_t N = fresh.offset.size() - 1;
    if (springs) fresh.hist.assign(fresh.j.size(), Vec3::Zero());
    if (rolling) fresh.rhist.assign(fresh.j.size(), Vec3::Zero());
    const bool from_h = springs && !old.hist.empty(), from_r = rolling && !old.rhist.empty();
    if (!from_h && !from_r) return;
    const bool identity = new_to_old.empty();
    auto to_old = [&](Index i) -> std::int64_t { return identity ? std::int64_t(i) : new_to_old[i]; };
    const std::size_t Nold = old.offset.empty() ? 0 : old.offset.size() - 1;
    // The old pair (oi, oj): its index, or -1.
    auto find = [&](std::int64_t oi, std::int64_t oj) -> std::int64_t {
        if (oi < 0 || oj < 0 || std::size_t(oi) >= Nold) return -1;
        for (Index k = old.offset[oi]; k < old.offset[oi + 1]; ++k)
            if (old.j[k] == Index(oj)) return std::int64_t(k);
        return -1;
    };
    // Rows are independent: each writes only its own pairs' springs. A pair found the other
    // way round (the other particle owns it now) takes its springs with the sign flipped:
    // both are stored in the frame of the owner.
    auto rows = [&](std::size_t b, std::size_t e, int) {
        for (std::size_t i = b; i < e; ++i) {
            const std::int64_t oi = to_old(Index(i));
            for (Index k = fresh.offset[i]; k < fresh.offset[i + 1]; ++k) {
                const std::int64_t oj = to_old(fresh.j[k]);
                double sign = 1;
                std::int64_t q = find(oi, oj);
                if (q < 0) { q = find(oj, oi); sign = -1; }
                if (q < 0) continue;
                if (from_h) fresh.hist[k] = sign * old.hist[std::size_t(q)];
                if (from_r) fresh.rhist[k] = sign * old.rhist[std::size_t(q)];
            }
        }
    };
    parallel_for(pool, N, rows);
}

void transfer_history(const WallList& old, const std::vector<std::int64_t>& new_to_old, WallList& fresh, bool springs,
                      bool rolling) {
    const std::size_t N = fresh.offset.size() - 1;
    if (springs) fresh.hist.assign(fresh.wall.size(), Vec3::Zero());
    if (rolling) fresh.rhist.assign(fresh.wall.size(), Vec3::Zero());
    const bool from_h = springs && !old.hist.empty(), from_r = rolling && !old.rhist.empty();
    if (!from_h && !from_r) return;
    const std::size_t Nold = old.offset.empty() ? 0 : old.offset.size() - 1;
    for (std::size_t i = 0; i < N; ++i) {
        const std::int64_t oi = new_to_old.empty() ? std::int64_t(i) : new_to_old[i];
        if (oi < 0 || std::size_t(oi) >= Nold) continue;
        for (Index k = fresh.offset[i]; k < fresh.offset[i + 1]; ++k)
            for (Index q = old.offset[oi]; q < old.offset[oi + 1]; ++q)
                if (old.wall[q] == fresh.wall[k] && old.elem[q] == fresh.elem[k]) {
                    if (from_h) fresh.hist[k] = old.hist[q];
                    if (from_r) fresh.rhist[k] = old.rhist[q];
                    break;
                }
    }
}

std::array<int, 3> grid_axes(const Particles& p) {
    std::array<int, 3> ax{0, 1, 2};
    if (p.size() == 0) return ax;
    Vec3 lo = p.x[0], hi = p.x[0];
    for (const auto& x : p.x) { lo = lo.cwiseMin(x); hi = hi.cwiseMax(x); }
    const Vec3 ext = hi - lo;
    // Shortest extent first, longest last; equal extents keep x, y, z order.
    std::stable_sort(ax.begin(), ax.end(), [&](int a, int b) { return ext[a] < ext[b]; });
    return ax;
}

std::vector<std::pair<Index, Index>> all_pairs(const Particles& p, const Domain& dom, double skin,
                                               const double* share) {
    std::vector<std::pair<Index, Index>> out;
    const Vec3 L = dom.length();
    for (Index i = 0; i < p.size(); ++i)
        for (Index j = i + 1; j < p.size(); ++j) {
            Vec3 d = p.x[j] - p.x[i];
            for (int a = 0; a < 3; ++a)
                if (dom.periodic[a]) d[a] -= L[a] * std::round(d[a] / L[a]);
            const double cut = share ? p.radius[i] + share[i] + p.radius[j] + share[j] : p.radius[i] + p.radius[j] + skin;
            if (d.squaredNorm() < cut * cut) out.emplace_back(i, j);
        }
    return out;
}

}  // namespace hopper
