// The SIMD layer's stages: the steps of the force pass and the integrator that run eight
// particles or pairs at a time with hand-written AVX-512 code where the CPU allows it (cpu.h),
// each with its scalar twin defined once beside it (same file, same arithmetic operation for
// operation: the reference, used for the vector stage's tail and wherever AVX-512 is not
// allowed). Every translation unit that must give the same bits as a twin is compiled with
// -ffp-contract=off (engine/CMakeLists.txt); tests/test_contact.cpp runs a bed through both.
//
//   stage     twins in      what it does
//   pack      pack.cpp      listed pairs -> the touching ones into a contact batch
//   gather    pack.cpp      the packed contacts' velocities, masses, springs
//   store     pack.cpp      springs back to their pairs, the largest overlap
//   scatter   pack.cpp      the forces and torques into the thread's rows of force sums
//   drift     integrate.cpp half kick and drift, the skin check
//   kick      integrate.cpp gravity and the closing half kick
//   run_scan  run_scan.cpp  the neighbour search over a run of cells
//
// Private to the engine: not part of its API.
#pragma once

#include "simd/batch.h"

#include <cstddef>
#include <cstdint>

namespace hopper::simd {

/// What the pack stage reads: positions (a Vec3 array as 3 doubles per particle), radii, the
/// flat half list with each pair's owner, the springs (3 doubles per pair, null without
/// friction), and with a periodic domain each pair's image code and the box lengths.
struct PairSource {
    const double* x = nullptr;
    const double* r = nullptr;
    /// The same positions and radii as rows (x, y, z, r) of 32 bytes, 32-byte aligned: the
    /// AVX-512 pack reads a particle with one load (the scalar twin reads x and r).
    const double* xr = nullptr;
    const std::uint32_t* owner = nullptr;  ///< row (particle i) of each pair
    const std::uint32_t* j = nullptr;      ///< partner of each pair
    double* hist = nullptr;
    double* rhist = nullptr;               ///< rolling spring torques (3 doubles per pair; RollingModel::epsd), else null
    /// Per pair, 0 where its springs are known to be zero, else 1 (null: not known, every apart
    /// pair's springs are zeroed); the pack keeps it: 1 for a touching pair, 0 once zeroed.
    std::uint8_t* seen = nullptr;
    const std::uint8_t* image = nullptr;   ///< periodic image code of j (neighbor.h); null: none
    double L[3] = {0, 0, 0};               ///< periodic box lengths (with image)
};

/// Pack stage: examines the listed pairs [k, kend), appends the touching ones to the batch (i,
/// j, k, d = x_j - x_i (+ image shift), d2, ri, rj), zeroes the springs (and rolling springs) of the others
/// (where src.seen says they may be non-zero; it is kept up to date), and
/// stops when the batch has no room for eight more (a vector of candidates). Returns the first
/// pair not examined.
using PairPackFn = std::uint32_t (*)(PairBatch& b, const PairSource& src, std::uint32_t k, std::uint32_t kend);

/// What the gather stage reads for each packed contact: velocities and angular velocities (Vec3
/// arrays as 3 doubles per particle), masses, inverse moments of inertia, the springs (3
/// doubles per pair, null without friction).
struct BodySource {
    const double* v = nullptr;
    const double* w = nullptr;
    const double* m = nullptr;
    const double* iinv = nullptr;
    const double* hist = nullptr;
    const double* rhist = nullptr;  ///< rolling spring torques (RollingModel::epsd), else null
    /// The same v, m, w and 1/I as rows (vx, vy, vz, m, wx, wy, wz, 1/I) of 64 bytes, 64-byte
    /// aligned (null: none): the AVX-512 gather reads a particle with one load, one cache line,
    /// instead of four arrays (the scalar twin reads the arrays).
    const double* vw = nullptr;
    /// Every particle has one mass and inverse moment of inertia (PairBatch::uniform_m, _ii,
    /// read by the Uniform kernels): the lanes' masses and inverses are not gathered.
    bool uniform = false;
};
/// Gather stage: fills the per-contact inputs (v_i - v_j, w_i, w_j, masses, inverse moments
/// of inertia, springs, rolling springs) of the batch's lanes [0, n) from i, j, k (the vector stage fills up to
/// n rounded up to 8; those lanes' results are not read).
using PairGatherFn = void (*)(PairBatch& b, const BodySource& src);

/// Store stage: writes the springs of the batch's lanes [0, n) back to hist and the rolling
/// springs to rhist (3 doubles per pair, at each lane's k; null: none) and returns the largest
/// delta / min(ri, rj) of the lanes where it exceeds maxov, with its lane in at (maxov and -1
/// where none does).
using PairStoreFn = double (*)(const PairBatch& b, double* hist, double* rhist, double maxov, int& at);

/// Scatter stage: adds the batch's lanes [0, n) to the rows of force sums (Workspace::ft: per
/// particle fx, fy, fz, 0, tx, ty, tz, 0, 64-byte aligned): to i's row f and t_i, to j's row -f
/// and t_j where j lies in [lo, hi) (the thread's own rows; the caller keeps the others as
/// ghosts), lane after lane, i before j: each sum's terms in the order the lanes give.
using PairScatterFn = void (*)(const PairBatch& b, double* ft, std::uint32_t lo, std::uint32_t hi);

/// One particle's row of the pack (x, y, z, r: Workspace::xr) and of the gather (vx, vy, vz, m,
/// wx, wy, wz, 1/I: Workspace::vw), as the drift writes them (its AVX-512 stage: store_rows4,
/// store_rows8) and the pair pass where the drift did not.
inline void put_xr_row(double* q, const double* x, double r) { q[0] = x[0]; q[1] = x[1]; q[2] = x[2]; q[3] = r; }
inline void put_vw_row(double* q, const double* v, double m, const double* w, double ii) {
    q[0] = v[0]; q[1] = v[1]; q[2] = v[2]; q[3] = m;
    q[4] = w[0]; q[5] = w[1]; q[6] = w[2]; q[7] = ii;
}

/// Adds a force and a torque to a row of force sums (fx, fy, fz, 0, tx, ty, tz, 0: the
/// scatter stage's layout), as the scalar twin, the ghost merge and the walls do.
inline void add_ft_row(double* a, double fx, double fy, double fz, double tx, double ty, double tz) {
    a[0] += fx; a[1] += fy; a[2] += fz;
    a[4] += tx; a[5] += ty; a[6] += tz;
}

/// Drift of the particles [b, e): v += dt/2 f/m, w += dt/2 t/I, (with zero) f = t = 0, x += dt v (and,
/// with xr, the rows x, y, z, r of the new positions and the radii r for the pack; with vw,
/// the rows vx, vy, vz, m, wx, wy, wz, 1/I of the new velocities for the gather); returns
/// how many have moved further from their position at the build than their share of the skin
/// (share[i], or sqrt(trigger) with share null), and writes the first `cap` of them, in
/// ascending order, to movers (null: none written). Vec3 arrays as 3 doubles per particle.
struct DriftArgs {
    double *x, *v, *w, *f, *t;
    const double *x0, *im, *ii, *share;
    double trigger, half, dt;
    bool zero = false;           ///< zero f and t (a force pass without rows of force sums)
    double* xr = nullptr;        ///< rows of 4 doubles (PairSource::xr), null: none
    const double* r = nullptr;   ///< radii (with xr)
    double* vw = nullptr;        ///< rows of 8 doubles (BodySource::vw) of the new v and w, null: none
    const double* m = nullptr;   ///< masses (with vw; ii gives the 1/I)
    std::uint32_t* movers = nullptr;
    std::size_t cap = 0;
};
using DriftFn = std::size_t (*)(const DriftArgs& a, std::size_t b, std::size_t e);

/// Gravity and the closing half kick of the particles [b, e): f = (the force pass's sum) + m g,
/// t = (its torque), v += dt/2 f/m, w += dt/2 t/I; the sums are read from the rows ft (fx, fy,
/// fz, 0, tx, ty, tz, 0: Workspace::ft), or with ft null from f and t themselves; returns
/// whether a velocity is not finite.
struct KickArgs {
    double* f;
    double* t;
    const double* ft;
    double *v, *w;
    const double *m, *im, *ii;
    double gx, gy, gz, half;
};
using KickFn = bool (*)(const KickArgs& a, std::size_t b, std::size_t e);

/// Run scan of the neighbour search (particles in cell order, no periodic axis): tests the
/// particles [qb, qe) as partners of particle i (x: 3 doubles per particle, e: extended radii)
/// with the owner rule (the larger extended radius, the higher index of equal ones) and the
/// distance test |x_q - x_i| < e_i + e_q, and appends the kept ones to out[nrow...] (out has
/// room for eight past the last candidate). Returns the new count.
using RunScanFn = std::size_t (*)(const double* x, const double* e, std::uint32_t qb, std::uint32_t qe, std::uint32_t i,
                                  std::uint32_t* out, std::size_t nrow);

// The scalar twins: the reference arithmetic of every stage.
std::uint32_t pack_scalar(PairBatch& b, const PairSource& src, std::uint32_t k, std::uint32_t kend);
void gather_scalar(PairBatch& b, const BodySource& src);
double store_scalar(const PairBatch& b, double* hist, double* rhist, double maxov, int& at);
void scatter_scalar(const PairBatch& b, double* ft, std::uint32_t lo, std::uint32_t hi);
std::size_t drift_scalar(const DriftArgs& a, std::size_t b, std::size_t e);
bool kick_scalar(const KickArgs& a, std::size_t b, std::size_t e);
std::size_t run_scan_scalar(const double* x, const double* e, std::uint32_t qb, std::uint32_t qe, std::uint32_t i,
                            std::uint32_t* out, std::size_t nrow);

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define HOPPER_SIMD_AVX512 1
// The AVX-512 stages (call them only where cpu_isa() is avx512: stages() does).
std::uint32_t pack_avx512(PairBatch& b, const PairSource& src, std::uint32_t k, std::uint32_t kend);
void gather_avx512(PairBatch& b, const BodySource& src);
double store_avx512(const PairBatch& b, double* hist, double* rhist, double maxov, int& at);
void scatter_avx512(const PairBatch& b, double* ft, std::uint32_t lo, std::uint32_t hi);
std::size_t drift_avx512(const DriftArgs& a, std::size_t b, std::size_t e);
bool kick_avx512(const KickArgs& a, std::size_t b, std::size_t e);
std::size_t run_scan_avx512(const double* x, const double* e, std::uint32_t qb, std::uint32_t qe, std::uint32_t i,
                            std::uint32_t* out, std::size_t nrow);
#endif

/// One set of stages.
struct Stages {
    PairPackFn pack = &pack_scalar;          ///< no periodic axis
    PairGatherFn gather = &gather_scalar;
    PairStoreFn store = &store_scalar;
    PairScatterFn scatter = &scatter_scalar;
    DriftFn drift = &drift_scalar;
    KickFn kick = &kick_scalar;
    RunScanFn run_scan = &run_scan_scalar;
    const char* name = "scalar";             ///< "avx512" or "scalar"
};
/// The AVX-512 stages where the CPU allows them (cpu.h) and `vector` is set, else the scalar
/// twins. (A periodic domain always packs with pack_scalar: the image shift has no vector stage.)
const Stages& stages(bool vector = true);

}  // namespace hopper::simd
