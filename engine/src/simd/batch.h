// The particle-particle contact law of contact_law.h (hertz_mindlin), evaluated on a batch of
// contacts laid out as structure-of-arrays, so that the compiler turns the lane loop into SIMD
// code (square roots and divisions of 2, 4 or 8 contacts at once instead of one long chain of
// latencies per contact). The force pass gathers the touching pairs of a block of rows into a
// batch, calls one of these kernels, and scatters the results. Branches of the scalar law
// (Coulomb cap, rolling torque, spring rotation) are selects here; the figures are the same
// law to rounding (tests/test_contact.cpp compares both).
//
// The kernel is compiled for three instruction sets (x86-64 baseline, AVX2+FMA, AVX-512) and
// chosen once at run time from what the CPU has (simd/cpu.h, pair_batch_kernel()); other architectures
// get the baseline build.
//
// Private to the engine (engine/src/simd/): not part of its API.
#pragma once

#include "hopper/contact_law.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace hopper::simd {

struct alignas(64) PairBatch {
    static constexpr int kLanes = 64;
    int n = 0;
    // Bookkeeping (not touched by the kernel).
    std::uint32_t i[kLanes], j[kLanes], k[kLanes];
    // Inputs: d = x_j - x_i (unit: m), its squared length, radii, masses, inverse moments of
    // inertia, v_i - v_j, angular velocities, tangential spring, pair constants.
    double dx[kLanes], dy[kLanes], dz[kLanes], d2[kLanes];
    double ri[kLanes], rj[kLanes], mi[kLanes], mj[kLanes], ii[kLanes], ij[kLanes];
    double vx[kLanes], vy[kLanes], vz[kLanes];
    double wix[kLanes], wiy[kLanes], wiz[kLanes], wjx[kLanes], wjy[kLanes], wjz[kLanes];
    double hx[kLanes], hy[kLanes], hz[kLanes];
    double ys[kLanes], gs[kLanes], damp[kLanes], mus[kLanes], mur[kLanes], ton[kLanes], etr[kLanes];
    // The rolling spring torque (RollingModel::epsd only; in and out).
    double rhx[kLanes], rhy[kLanes], rhz[kLanes];
    // Outputs: force on i (j gets the opposite), torques, overlap (unit: m). The spring is
    // written back into hx, hy, hz.
    double fx[kLanes], fy[kLanes], fz[kLanes];
    double tix[kLanes], tiy[kLanes], tiz[kLanes], tjx[kLanes], tjy[kLanes], tjz[kLanes];
    double delta[kLanes];
    // One radius, mass and inverse moment of inertia for every particle of the bed (a
    // monodisperse bed of one material: the Uniform kernels read these instead of ri, rj, mi,
    // mj, ii, ij, and the gather leaves those out).
    double uniform_r = 0, uniform_m = 0, uniform_ii = 0;
};

/// Evaluates the batch in place. Tang: tangential spring with history; Roll: the rolling
/// model (contact_law.h); Clamp: total normal force clamped at zero.
using PairBatchFn = void (*)(PairBatch& b, double dt);

/// Wall: the lanes are particle-wall contacts (the wall stage, sim/wall_stage.cpp), the law of
/// hertz_mindlin with the wall as an infinitely large, heavy body at rest: d = the wall's
/// closest point - x_i, r* = R_i, m* = m_i, the contact point on the wall (l_j = 0), no spin of
/// j; rj, mj, ij and wj are not read, and the torques on j are not written.
/// Uniform (particle pairs only): every particle has the batch's uniform_r, uniform_m and
/// uniform_ii; the same expressions then do not depend on the lane, and the compiler takes
/// r*, m* and their divisions out of the loop: the same bits as the general kernel on such a
/// bed (tests/test_contact.cpp), two of its seven divisions per lane fewer.
template <bool Tang, RollingModel Roll, bool Clamp, bool Wall = false, bool Uniform = false>
[[gnu::always_inline]] inline void pair_batch_body(PairBatch& b, double dt) {
    static_assert(!(Wall && Uniform), "the wall kernels read each lane's particle");
    const int n = b.n;
    constexpr double kTiny = 1e-300;
    const double ur = b.uniform_r, um = b.uniform_m, uii = b.uniform_ii;
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC ivdep
#endif
    for (int l = 0; l < n; ++l) {
        const double dist = std::sqrt(b.d2[l]);
        const double inv = 1.0 / dist;
        const double nx = b.dx[l] * inv, ny = b.dy[l] * inv, nz = b.dz[l] * inv;
        const double ri = Uniform ? ur : b.ri[l], rj = Wall ? 0.0 : Uniform ? ur : b.rj[l], rs = ri + rj;
        const double mi_ = Uniform ? um : b.mi[l], mj_ = Wall ? 0.0 : Uniform ? um : b.mj[l];
        const double ii_ = Uniform ? uii : b.ii[l], ij_ = Wall ? 0.0 : Uniform ? uii : b.ij[l];
        const double delta = rs - dist;
        const double reff = Wall ? ri : ri * rj / rs;
        const double meff = Wall ? mi_ : mi_ * mj_ / (mi_ + mj_);
        const double sqrt_rd = std::sqrt(reff * delta);
        const double ys = b.ys[l];
        const double fn_el = (4.0 / 3.0) * ys * sqrt_rd * delta;
        const double sn = 2.0 * ys * sqrt_rd;
        const double vx = b.vx[l], vy = b.vy[l], vz = b.vz[l];
        const double vn = vx * nx + vy * ny + vz * nz;
        const double gn = b.damp[l] * std::sqrt(sn * meff);
        double fn = fn_el + gn * vn;
        if constexpr (Clamp) fn = std::max(fn, 0.0);
        const double fn_abs = std::fabs(fn);
        double fx = -fn * nx, fy = -fn * ny, fz = -fn * nz;
        double tix = 0, tiy = 0, tiz = 0, tjx = 0, tjy = 0, tjz = 0;
        const double wix = b.wix[l], wiy = b.wiy[l], wiz = b.wiz[l];
        const double wjx = Wall ? 0.0 : b.wjx[l], wjy = Wall ? 0.0 : b.wjy[l], wjz = Wall ? 0.0 : b.wjz[l];
        if constexpr (Tang) {
            const double li = ri - 0.5 * delta, lj = Wall ? 0.0 : rj - 0.5 * delta;
            // vc = vrel + (li wi + lj wj) x n; vt = vc - (vc.n) n
            const double ax = li * wix + lj * wjx, ay = li * wiy + lj * wjy, az = li * wiz + lj * wjz;
            const double cx = vx + (ay * nz - az * ny);
            const double cy = vy + (az * nx - ax * nz);
            const double cz = vz + (ax * ny - ay * nx);
            const double cn = cx * nx + cy * ny + cz * nz;
            const double vtx = cx - cn * nx, vty = cy - cn * ny, vtz = cz - cn * nz;
            // The spring, turned into the current tangent plane with its length kept.
            double sx = b.hx[l], sy = b.hy[l], sz = b.hz[l];
            const double s2 = sx * sx + sy * sy + sz * sz;
            const double sn_ = sx * nx + sy * ny + sz * nz;
            sx -= sn_ * nx; sy -= sn_ * ny; sz -= sn_ * nz;
            const double p2 = sx * sx + sy * sy + sz * sz;
            // Square roots and divisions unconditional on arguments bounded by max(), selects
            // after: a division behind a branch "could trap" and keeps GCC from vectorising
            // the loop where the instruction set has no masked division (AVX2, SSE2).
            const double keep_r = std::sqrt(s2 / std::max(p2, kTiny));
            const double keep = p2 > 0 ? keep_r : 1.0;
            sx = sx * keep + vtx * dt; sy = sy * keep + vty * dt; sz = sz * keep + vtz * dt;
            const double st = 8.0 * b.gs[l] * sqrt_rd;
            const double gt = gn * b.ton[l];
            double ftx = -st * sx - gt * vtx, fty = -st * sy - gt * vty, ftz = -st * sz - gt * vtz;
            const double ft2 = ftx * ftx + fty * fty + ftz * ftz;
            const double limit = b.mus[l] * fn_abs;
            const bool slide = ft2 > limit * limit;
            const double cap_r = limit / std::sqrt(std::max(ft2, kTiny));
            const double cap = slide ? cap_r : 1.0;
            ftx *= cap; fty *= cap; ftz *= cap;
            const double ist = 1.0 / st;
            sx = slide ? -(ftx + gt * vtx) * ist : sx;
            sy = slide ? -(fty + gt * vty) * ist : sy;
            sz = slide ? -(ftz + gt * vtz) * ist : sz;
            b.hx[l] = sx; b.hy[l] = sy; b.hz[l] = sz;
            fx += ftx; fy += fty; fz += ftz;
            const double qx = ny * ftz - nz * fty, qy = nz * ftx - nx * ftz, qz = nx * fty - ny * ftx;
            tix = li * qx; tiy = li * qy; tiz = li * qz;
            tjx = lj * qx; tjy = lj * qy; tjz = lj * qz;
        }
        if constexpr (Roll == RollingModel::relative) {
            // M_r = -mu_r |F_n| R_i w_rel/|w_rel|, capped so that it cannot reverse the relative
            // rotation within one step.
            const double rx = wix - wjx, ry = wiy - wjy, rz = wiz - wjz;
            const double wn = std::sqrt(rx * rx + ry * ry + rz * rz);
            const double mur = b.mur[l];
            const double mi = mur * fn_abs * ri, mj = mur * fn_abs * rj;
            const double rate = Wall ? dt * (mi * ii_) : dt * (mi * ii_ + mj * ij_);
            const bool on = (wn > 0) & (mur > 0);
            // scale / wn with scale = min(1, wn / rate): one division, 1 / max(rate, wn).
            const double big = std::max(rate, wn);
            const double a_r = 1.0 / std::max(big, kTiny);
            const double a = on ? a_r : 0.0;
            tix -= a * mi * rx; tiy -= a * mi * ry; tiz -= a * mi * rz;
            tjx += a * mj * rx; tjy += a * mj * ry; tjz += a * mj * rz;
        } else if constexpr (Roll == RollingModel::own_spin) {
            // Each particle against its own spin: -mu_r |F_n| R w/|w|, capped so that this
            // contact alone cannot reverse the spin within one step (1 / max(rate, |w|)).
            const double mur = b.mur[l];
            const double mi = mur * fn_abs * ri, mj = mur * fn_abs * rj;
            const double wni = std::sqrt(wix * wix + wiy * wiy + wiz * wiz);
            const double wnj = std::sqrt(wjx * wjx + wjy * wjy + wjz * wjz);
            const double ai_r = 1.0 / std::max(std::max(dt * mi * ii_, wni), kTiny);
            const double aj_r = Wall ? 0.0 : 1.0 / std::max(std::max(dt * mj * ij_, wnj), kTiny);
            const double ai = (wni > 0) & (mur > 0) ? ai_r : 0.0;
            const double aj = (wnj > 0) & (mur > 0) ? aj_r : 0.0;
            tix -= ai * mi * wix; tiy -= ai * mi * wiy; tiz -= ai * mi * wiz;
            tjx -= aj * mj * wjx; tjy -= aj * mj * wjy; tjz -= aj * mj * wjz;
        } else if constexpr (Roll == RollingModel::epsd) {
            // The rolling spring (k_r = k_t r*^2) on the relative spin less its twist, capped
            // at mu_r |F_n| r*.
            const double rx = wix - wjx, ry = wiy - wjy, rz = wiz - wjz;
            const double rn = rx * nx + ry * ny + rz * nz;
            const double ux = rx - rn * nx, uy = ry - rn * ny, uz = rz - rn * nz;
            const double kdt = 8.0 * b.gs[l] * sqrt_rd * reff * reff * dt;
            double mx = b.rhx[l] + kdt * ux, my = b.rhy[l] + kdt * uy, mz = b.rhz[l] + kdt * uz;
            const double mag = std::sqrt(mx * mx + my * my + mz * mz);
            const double lim = b.mur[l] * fn_abs * reff;
            const bool plastic = mag > lim;
            const double cap_r = lim / std::max(mag, kTiny);
            const double cap = plastic ? cap_r : 1.0;
            mx *= cap; my *= cap; mz *= cap;
            b.rhx[l] = mx; b.rhy[l] = my; b.rhz[l] = mz;
            // The dashpot while the spring is elastic: C_r = 2 eta_r sqrt(I_r k_r), I' = 3.5 I.
            const double inv_ir = Wall ? ii_ / 3.5 : ii_ / 3.5 + ij_ / 3.5;
            const double kr = 8.0 * b.gs[l] * sqrt_rd * reff * reff;
            const double cr_r = 2.0 * b.etr[l] * std::sqrt(kr / inv_ir);
            const double cr = plastic ? 0.0 : cr_r;
            mx += cr * ux; my += cr * uy; mz += cr * uz;
            tix -= mx; tiy -= my; tiz -= mz;
            tjx += mx; tjy += my; tjz += mz;
        }
        b.fx[l] = fx; b.fy[l] = fy; b.fz[l] = fz;
        b.tix[l] = tix; b.tiy[l] = tiy; b.tiz[l] = tiz;
        if constexpr (!Wall) { b.tjx[l] = tjx; b.tjy[l] = tjy; b.tjz[l] = tjz; }
        b.delta[l] = delta;
    }
}

/// The kernel for these parts (uniform: pair_batch_body's Uniform), built for the best
/// instruction set this CPU has.
PairBatchFn pair_batch_kernel(bool tang, RollingModel roll, bool clamp, bool uniform = false);
/// Name of the instruction set pair_batch_kernel() picked ("avx512", "avx2", "baseline").
const char* pair_batch_isa();
/// Every build of the kernel this CPU can run, by instruction set name (for tests).
struct NamedPairBatchFn {
    const char* isa;
    PairBatchFn fn;
};
std::vector<NamedPairBatchFn> pair_batch_kernels(bool tang, RollingModel roll, bool clamp, bool uniform = false);
/// The same for particle-wall lanes (pair_batch_body<..., Wall = true>).
PairBatchFn wall_batch_kernel(bool tang, RollingModel roll, bool clamp);
std::vector<NamedPairBatchFn> wall_batch_kernels(bool tang, RollingModel roll, bool clamp);

}  // namespace hopper::simd
