// Neighbour search: a uniform cell grid with a Verlet skin. Each particle carries a share s_i
// of the skin (the same skin/2 for all, or its own: the adaptive skin of docs/architecture.md)
// and an extended radius e_i = r_i + s_i; the pair (i, j) is listed when |x_j - x_i| < e_i + e_j
// and stays valid while no particle has moved more than its own share. Each pair is found
// once, by the particle with the larger extended radius (equal: the lower index), which
// searches only as far as 2 e_i; small particles therefore search few cells and size ratios of
// 10:1 and more need no all-pairs fallback. Contact history lives beside the list, not in a hash map, and is
// carried over on every rebuild.
#pragma once

#include "hopper/particles.h"
#include "hopper/thread_pool.h"
#include "hopper/walls.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <vector>

namespace hopper {

/// The simulation box. Non-periodic axes are unbounded for the grid (it follows the particles);
/// periodic axes wrap positions into [lo, hi).
struct Domain {
    Vec3 lo = Vec3::Constant(-1);   ///< (unit: m)
    Vec3 hi = Vec3::Constant(1);    ///< (unit: m)
    std::array<bool, 3> periodic{false, false, false};
    bool any_periodic() const { return periodic[0] || periodic[1] || periodic[2]; }
    Vec3 length() const { return hi - lo; }
    /// The shortest periodic length (infinity without a periodic axis) (unit: m).
    double min_periodic_length() const {
        double l = std::numeric_limits<double>::infinity();
        for (int a = 0; a < 3; ++a)
            if (periodic[a]) l = std::min(l, hi[a] - lo[a]);
        return l;
    }
};

/// Half neighbour list in CSR form: row i (owner) holds partners j.
struct PairList {
    std::vector<Index> offset;       ///< size N+1
    std::vector<Index> j;            ///< partner of each pair
    std::vector<Vec3> hist;          ///< tangential spring of each pair (unit: m); empty without friction
    std::vector<Vec3> rhist;         ///< rolling spring torque of each pair (unit: N m); empty unless RollingModel::epsd
    std::vector<std::uint8_t> image; ///< periodic image code of j, (sx+1)+3(sy+1)+9(sz+1); empty if not periodic
    std::size_t pairs() const { return j.size(); }
};

/// Pairs outside the CSR rows: those the local list updates added since the last build (no
/// periodic axis), each with its owner, sorted by owner, then partner. The pair stage walks
/// them after the rows; the next build folds them into the rows.
struct LoosePairs {
    std::vector<Index> owner, j;
    std::vector<Vec3> hist;   ///< as PairList::hist
    std::vector<Vec3> rhist;  ///< as PairList::rhist
    std::size_t size() const { return j.size(); }
};

/// Particle-wall candidates in CSR form: row i holds (wall, element) entries.
struct WallList {
    std::vector<Index> offset;        ///< size N+1
    std::vector<std::uint16_t> wall;  ///< wall index
    std::vector<Index> elem;          ///< triangle index for meshes, 0 otherwise
    std::vector<Vec3> hist;           ///< tangential spring (unit: m); empty without friction
    std::vector<Vec3> rhist;          ///< rolling spring torque (unit: N m); empty unless RollingModel::epsd
    std::size_t entries() const { return wall.size(); }
};

/// Image shift vector of an image code.
inline Vec3 image_shift(std::uint8_t code, const Vec3& L) {
    const int sx = code % 3 - 1, sy = (code / 3) % 3 - 1, sz = code / 9 - 1;
    return Vec3(sx * L.x(), sy * L.y(), sz * L.z());
}
inline constexpr std::uint8_t kNoImage = 13;

struct CellGrid;

struct NeighborStats {
    std::size_t cells = 0;
    double cell_size = 0;   ///< (unit: m)
    bool in_cell_order = false;  ///< the particles were in the grid's cell order (grid_order())
};

/// The bounding box of the positions x and the largest ext(i) (an extended radius): found per
/// block of pool (null: the calling thread), then joined. A minimum and a maximum are exact in
/// any order, so the result is the same for any thread count. An empty x gives zeros.
struct ExtentBounds {
    Vec3 lo = Vec3::Zero(), hi = Vec3::Zero();
    double emax = 0;
};
template <class Ext>
ExtentBounds extent_bounds(const std::vector<Vec3>& x, Ext&& ext, ThreadPool* pool) {
    const std::size_t N = x.size();
    if (N == 0) return {};
    std::vector<ExtentBounds> part(std::size_t(blocks(pool, N)), ExtentBounds{x[0], x[0], 0.0});
    parallel_for(pool, N, [&](std::size_t b, std::size_t e, int tid) {
        ExtentBounds& r = part[std::size_t(tid)];  // an empty block keeps x[0] and 0
        for (std::size_t i = b; i < e; ++i) {
            r.lo = r.lo.cwiseMin(x[i]);
            r.hi = r.hi.cwiseMax(x[i]);
            r.emax = std::max(r.emax, ext(i));
        }
    });
    ExtentBounds all = part[0];
    for (const ExtentBounds& r : part) {
        all.lo = all.lo.cwiseMin(r.lo);
        all.hi = all.hi.cwiseMax(r.hi);
        all.emax = std::max(all.emax, r.emax);
    }
    return all;
}

/// Builds the half pair list: pairs closer than r_i + r_j + s_i + s_j, where s_i is share[i]
/// or, with share null, skin/2 for every particle (unit: m).
/// Throws std::runtime_error if a periodic length is too short for the largest particle.
/// grid: the grid of these particles in this order (cell_grid(), then to_cell_order()), else
/// built here.
NeighborStats build_pair_list(const Particles& p, const Domain& dom, double skin, ThreadPool& pool,
                              PairList& out, const double* share = nullptr, const CellGrid* grid = nullptr);

/// The walls (mesh walls: their triangles) nearer to x than reach, appended to W (wall index)
/// and E (triangle, 0 for other walls); returns how many. tris: scratch of the mesh query.
Index wall_candidates(const Vec3& x, double reach, const std::vector<Wall>& walls, std::vector<std::uint16_t>& W,
                      std::vector<Index>& E, std::vector<Index>& tris);

/// Builds the particle-wall candidate list (walls within r_i + s_i, s_i as above).
void build_wall_list(const Particles& p, const std::vector<Wall>& walls, double skin,
                     ThreadPool& pool, WallList& out, const double* share = nullptr);

/// Carries contact history from `old` to `fresh`: the tangential springs (springs) and the
/// rolling springs (rolling); each array of `fresh` is sized (zeros) when asked for, filled
/// where `old` has it. new_to_old maps the current particle index to its index when `old` was
/// built (empty: identity). Pairs are matched by particle, in either order (the sign of a
/// spring flips with the order).
void transfer_history(const PairList& old, const std::vector<std::int64_t>& new_to_old, PairList& fresh,
                      ThreadPool* pool = nullptr, bool springs = true, bool rolling = false);
void transfer_history(const WallList& old, const std::vector<std::int64_t>& new_to_old,
                      WallList& fresh, bool springs = true, bool rolling = false);

/// The axes of the cell order, from the fastest to the slowest varying: by the particles'
/// extent, shortest first and longest last (equal extents: x, y, z). The longest axis is the
/// major one, so that a contiguous block of the order (one thread's rows) meets the next block
/// across the smallest section of the bed: in a hopper, a vertical plane, not a horizontal one
/// (docs/performance.md: the particles near the cut are read by both threads every step).
std::array<int, 3> grid_axes(const Particles& p);

/// The permutation that orders particles by the cells of the grid build_pair_list() would
/// build for them (major axis of grid_axes(), then the middle, then the run axis; ascending
/// index inside a cell), for memory locality: new index k holds old particle order[k].
/// Particles in this order make build_pair_list() scan contiguous ranges of particles
/// (NeighborStats::in_cell_order). Deterministic, the same for any pool (null: this thread).
std::vector<Index> grid_order(const Particles& p, const Domain& dom, double skin, const double* share = nullptr,
                              ThreadPool* pool = nullptr);

/// The neighbour search's grid: cells of twice the median extended radius (larger where that
/// would give too many cells), the cell order of grid_axes(), and the particles sorted by cell.
struct CellGrid {
    Vec3 lo = Vec3::Zero();
    Vec3 cell = Vec3::Zero();  // per-axis cell size
    std::array<int, 3> n{1, 1, 1};
    // Axes from fastest to slowest varying cell index (grid_axes): the run axis, whose cells
    // are contiguous in the sorted items, then the middle and the major axis.
    std::array<int, 3> ax{0, 1, 2};
    std::vector<Index> start;  // size ncell+1
    std::vector<Index> items;  // particle indices sorted by cell, then by index
    std::size_t ncell = 0;
    double cell_size = 0;      // the cell edge of the non-periodic axes

    int coord(double x, int a) const {
        int c = int(std::floor((x - lo[a]) / cell[a]));
        return std::clamp(c, 0, n[a] - 1);
    }
    /// Cell index of the cell coordinates along the run, middle and major axes.
    std::size_t index(int run, int mid, int major) const {
        return (std::size_t(major) * n[ax[1]] + mid) * n[ax[0]] + run;
    }

    /// After the particles were reordered by items (grid_order()'s permutation): the same
    /// cells, each particle its own item (the grid build_pair_list() would build again).
    void to_cell_order();
};

/// The grid itself (grid_order() is its items); a rebuild sorts the particles by it and hands it
/// to build_pair_list() after to_cell_order(), instead of a second grid of the same particles.
CellGrid cell_grid(const Particles& p, const Domain& dom, double skin, const double* share = nullptr,
                   ThreadPool* pool = nullptr);

}  // namespace hopper
