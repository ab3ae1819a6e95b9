// The contact stages of the force pass (stages.h): pack, gather and store, each as its scalar
// twin (the reference) and, on x86-64 with GCC, the AVX-512 stage beside it.
//  - pack: the listed pairs examined eight at a time, flat over a block of rows, the touching
//    ones appended to the batch with a compress in registers (each particle's position and
//    radius read as one 32-byte row, the drift's PairSource::xr, and the eight rows transposed;
//    vector gathers measured slower on the development machine, AMD EPYC, and so did lane
//    arrays in memory and compressing stores to memory); an apart pair's springs are read, to
//    zero them, only where its flag (PairSource::seen) says it touched at the last pass;
//  - gather: the packed contacts' velocities, angular velocities, masses and inverse moments
//    of inertia (each particle's as one 64-byte row, the drift's BodySource::vw, or from four
//    arrays without it) and springs (rows of three doubles loaded whole and transposed);
//  - store: springs back, the largest overlap;
//  - scatter: the forces and torques into the rows of force sums (Workspace::ft), eight lanes
//    transposed into rows and each row added as two 32-byte halves.
// Compiled with -ffp-contract=off: the twins round the same, operation for operation.
#include "simd/stages.h"

#include "hopper/neighbor.h"

#include <algorithm>
#include <array>

#ifdef HOPPER_SIMD_AVX512
#include "simd/avx512.h"
#endif

namespace hopper::simd {

// ---- scalar twins ----------------------------------------------------------------------------

std::uint32_t pack_scalar(PairBatch& b, const PairSource& s, std::uint32_t k, std::uint32_t kend) {
    int n = b.n;
    const Vec3 L(s.L[0], s.L[1], s.L[2]);
    for (; k < kend && n <= PairBatch::kLanes - 8; ++k) {
        const std::uint32_t i = s.owner[k], j = s.j[k];
        const double* xi = s.x + 3 * std::size_t(i);
        const double* xj = s.x + 3 * std::size_t(j);
        double dx = xj[0] - xi[0], dy = xj[1] - xi[1], dz = xj[2] - xi[2];
        if (s.image) {
            const Vec3 sh = image_shift(s.image[k], L);
            dx += sh.x(); dy += sh.y(); dz += sh.z();
        }
        const double ri = s.r[i], rj = s.r[j];
        const double d2 = (dx * dx + dy * dy) + dz * dz;
        const double rs = ri + rj;
        if (!(d2 < rs * rs)) {
            // The springs of the listed pairs that do not touch start from zero when they next do.
            const bool maybe = !s.seen || s.seen[k];
            if (s.seen) s.seen[k] = 0;
            if (!maybe) continue;
            if (s.hist) {
                double* h = s.hist + 3 * std::size_t(k);
                h[0] = 0.0; h[1] = 0.0; h[2] = 0.0;
            }
            if (s.rhist) {
                double* h = s.rhist + 3 * std::size_t(k);
                h[0] = 0.0; h[1] = 0.0; h[2] = 0.0;
            }
            continue;
        }
        if (s.seen) s.seen[k] = 1;
        b.i[n] = i; b.j[n] = j; b.k[n] = k;
        b.dx[n] = dx; b.dy[n] = dy; b.dz[n] = dz; b.d2[n] = d2; b.ri[n] = ri; b.rj[n] = rj;
        ++n;
    }
    b.n = n;
    return k;
}

void gather_scalar(PairBatch& b, const BodySource& s) {
    for (int m = 0; m < b.n; ++m) {
        const std::size_t i = b.i[m], j = b.j[m];
        const double* vi = s.v + 3 * i;
        const double* vj = s.v + 3 * j;
        b.vx[m] = vi[0] - vj[0]; b.vy[m] = vi[1] - vj[1]; b.vz[m] = vi[2] - vj[2];
        const double* wi = s.w + 3 * i;
        const double* wj = s.w + 3 * j;
        b.wix[m] = wi[0]; b.wiy[m] = wi[1]; b.wiz[m] = wi[2];
        b.wjx[m] = wj[0]; b.wjy[m] = wj[1]; b.wjz[m] = wj[2];
        if (!s.uniform) {
            b.mi[m] = s.m[i]; b.mj[m] = s.m[j];
            b.ii[m] = s.iinv[i]; b.ij[m] = s.iinv[j];
        }
        if (s.hist) {
            const double* h = s.hist + 3 * std::size_t(b.k[m]);
            b.hx[m] = h[0]; b.hy[m] = h[1]; b.hz[m] = h[2];
        }
        if (s.rhist) {
            const double* h = s.rhist + 3 * std::size_t(b.k[m]);
            b.rhx[m] = h[0]; b.rhy[m] = h[1]; b.rhz[m] = h[2];
        }
    }
}

double store_scalar(const PairBatch& b, double* hist, double* rhist, double maxov, int& at) {
    at = -1;
    for (int m = 0; m < b.n; ++m) {
        if (hist) {
            double* h = hist + 3 * std::size_t(b.k[m]);
            h[0] = b.hx[m]; h[1] = b.hy[m]; h[2] = b.hz[m];
        }
        if (rhist) {
            double* h = rhist + 3 * std::size_t(b.k[m]);
            h[0] = b.rhx[m]; h[1] = b.rhy[m]; h[2] = b.rhz[m];
        }
        const double ratio = b.delta[m] / std::min(b.ri[m], b.rj[m]);
        if (ratio > maxov) { maxov = ratio; at = m; }
    }
    return maxov;
}

void scatter_scalar(const PairBatch& b, double* ft, std::uint32_t lo, std::uint32_t hi) {
    for (int m = 0; m < b.n; ++m) {
        add_ft_row(ft + 8 * std::size_t(b.i[m]), b.fx[m], b.fy[m], b.fz[m], b.tix[m], b.tiy[m], b.tiz[m]);
        const std::uint32_t j = b.j[m];
        if (j >= lo && j < hi)  // x + (-f) is x - f, bit for bit
            add_ft_row(ft + 8 * std::size_t(j), -b.fx[m], -b.fy[m], -b.fz[m], b.tjx[m], b.tjy[m], b.tjz[m]);
    }
}

// ---- AVX-512 stages ---------------------------------------------------------------------------

#ifdef HOPPER_SIMD_AVX512

// Byte q of entry m is bit q of m: the pack's eight touch bits as eight flags.
static constexpr auto kBytesOfBits = [] {
    std::array<std::uint64_t, 256> t{};
    for (unsigned m = 0; m < 256; ++m)
        for (unsigned q = 0; q < 8; ++q)
            if (m >> q & 1u) t[m] |= std::uint64_t(1) << (8 * q);
    return t;
}();

// Zeroes the rows of three doubles of the pairs k + q for the set bits q of mask. With the flags
// (PairSource::seen) these are the pairs that touched at the last pass, or every apart pair
// once after the lists change; without them (loose pairs, the ledger's copies) every apart
// pair, most of them zero already: a row that is zero is loaded and not stored (no cache line
// dirtied for nothing).
static inline void zero_rows(double* rows, std::uint32_t k, unsigned mask) {
    while (mask) {
        const int q = __builtin_ctz(mask);
        mask &= mask - 1;
        double* h = rows + 3 * std::size_t(k + std::uint32_t(q));
        std::uint64_t u[3];
        __builtin_memcpy(u, h, sizeof u);
        if ((u[0] | u[1] | u[2]) != 0) { h[0] = 0.0; h[1] = 0.0; h[2] = 0.0; }
    }
}

// Eight rows of four doubles, turned into one vector per component (W: the fourth).
HOPPER_AVX512_TARGET
static inline void lanes_of_rows(const __m256d (&r)[8], __m512d& X, __m512d& Y, __m512d& Z, __m512d& W) {
    transpose_halves(_mm512_insertf64x4(_mm512_castpd256_pd512(r[0]), r[4], 1),
                     _mm512_insertf64x4(_mm512_castpd256_pd512(r[1]), r[5], 1),
                     _mm512_insertf64x4(_mm512_castpd256_pd512(r[2]), r[6], 1),
                     _mm512_insertf64x4(_mm512_castpd256_pd512(r[3]), r[7], 1), X, Y, Z, W);
}

// The body rows (vx, vy, vz, m, wx, wy, wz, 1/I) of eight particles (64-byte aligned: one
// aligned load each), one vector per component.
HOPPER_AVX512_TARGET
static inline void rows8(const double* base, const std::uint32_t* idx, __m512d& VX, __m512d& VY, __m512d& VZ,
                         __m512d& M, __m512d& WX, __m512d& WY, __m512d& WZ, __m512d& II) {
    __m512d r[8];
    for (int q = 0; q < 8; ++q) r[q] = _mm512_load_pd(base + 8 * std::size_t(idx[q]));
    // The low halves (v, m) of rows q and q + 4 side by side (0x44), then the high halves (w, 1/I).
    transpose_halves(_mm512_shuffle_f64x2(r[0], r[4], 0x44), _mm512_shuffle_f64x2(r[1], r[5], 0x44),
                     _mm512_shuffle_f64x2(r[2], r[6], 0x44), _mm512_shuffle_f64x2(r[3], r[7], 0x44), VX, VY, VZ, M);
    transpose_halves(_mm512_shuffle_f64x2(r[0], r[4], 0xee), _mm512_shuffle_f64x2(r[1], r[5], 0xee),
                     _mm512_shuffle_f64x2(r[2], r[6], 0xee), _mm512_shuffle_f64x2(r[3], r[7], 0xee), WX, WY, WZ, II);
}

// Rows (x, y, z, r) of eight particles (32-byte aligned), one vector per component.
HOPPER_AVX512_TARGET
static inline void rows4(const double* base, const std::uint32_t* idx, __m512d& X, __m512d& Y, __m512d& Z, __m512d& R) {
    __m256d r[8];
    for (int q = 0; q < 8; ++q) r[q] = _mm256_load_pd(base + 4 * std::size_t(idx[q]));
    lanes_of_rows(r, X, Y, Z, R);
}

HOPPER_AVX512_TARGET
std::uint32_t pack_avx512(PairBatch& b, const PairSource& s, std::uint32_t k, std::uint32_t kend) {
    int n = b.n;
    while (k < kend && n <= PairBatch::kLanes - 8) {
        const std::uint32_t left = kend - k;
        const int cnt = left >= 8 ? 8 : int(left);
        // Indices of the eight lanes, read from the list itself where it has eight more (a vector
        // load of indices just stored one by one would wait for the stores: a sixth of this
        // stage's time); past the list's end, lanes read particle 0, masked off.
        const std::uint32_t* ti = s.owner + k;
        const std::uint32_t* tj = s.j + k;
        alignas(32) std::uint32_t pi[8], pj[8];
        if (cnt < 8) {
            for (int q = 0; q < 8; ++q) {
                const bool in = q < cnt;
                pj[q] = in ? s.j[k + q] : 0;
                pi[q] = in ? s.owner[k + q] : 0;
            }
            ti = pi;
            tj = pj;
        }
        const __mmask8 valid = __mmask8((1u << cnt) - 1);
        // Each particle's position and radius with one load of its row (x, y, z, r), the rows of
        // eight turned into one vector per component.
        __m512d xi, yi, zi, ri, xj, yj, zj, rj;
        rows4(s.xr, ti, xi, yi, zi, ri);
        rows4(s.xr, tj, xj, yj, zj, rj);
        const __m512d dx = _mm512_sub_pd(xj, xi), dy = _mm512_sub_pd(yj, yi), dz = _mm512_sub_pd(zj, zi);
        // (dx dx + dy dy) + dz dz, as the scalar loop.
        const __m512d d2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
        const __m512d rs = _mm512_add_pd(ri, rj);
        const __mmask8 touch = _mm512_mask_cmp_pd_mask(valid, d2, _mm512_mul_pd(rs, rs), _CMP_LT_OQ);
        // The springs of the listed pairs that do not touch start from zero when they next do:
        // looked at only where the flags say they may not be zero (most apart pairs have been
        // apart for a while; reading their rows was a sixth of this stage's time).
        unsigned apart = unsigned(valid) & ~unsigned(touch);
        if (s.seen) {
            std::uint8_t* f = s.seen + k;
            if (cnt == 8) {
                std::uint64_t was;
                __builtin_memcpy(&was, f, 8);
                apart &= unsigned((was * 0x0102040810204080ull) >> 56);  // byte q (0 or 1) to bit q
                const std::uint64_t now = kBytesOfBits[unsigned(touch)];
                __builtin_memcpy(f, &now, 8);
            } else {
                unsigned was = 0;
                for (int q = 0; q < cnt; ++q) { was |= unsigned(f[q]) << q; f[q] = std::uint8_t((unsigned(touch) >> q) & 1u); }
                apart &= was;
            }
        }
        if (s.hist) zero_rows(s.hist, k, apart);
        if (s.rhist) zero_rows(s.rhist, k, apart);
        if (touch) {
            // Compress in registers and store whole vectors: the lanes past the touching ones
            // are overwritten by the next group or lie past n (n + 8 <= kLanes here).
#define HOPPER_PUT32(dst, src) \
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), _mm256_maskz_compress_epi32(touch, src))
            HOPPER_PUT32(b.i + n, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(ti)));
            HOPPER_PUT32(b.j + n, _mm256_loadu_si256(reinterpret_cast<const __m256i*>(tj)));
            HOPPER_PUT32(b.k + n, _mm256_add_epi32(_mm256_set1_epi32(int(k)), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)));
#undef HOPPER_PUT32
            _mm512_storeu_pd(b.dx + n, _mm512_maskz_compress_pd(touch, dx));
            _mm512_storeu_pd(b.dy + n, _mm512_maskz_compress_pd(touch, dy));
            _mm512_storeu_pd(b.dz + n, _mm512_maskz_compress_pd(touch, dz));
            _mm512_storeu_pd(b.d2 + n, _mm512_maskz_compress_pd(touch, d2));
            _mm512_storeu_pd(b.ri + n, _mm512_maskz_compress_pd(touch, ri));
            _mm512_storeu_pd(b.rj + n, _mm512_maskz_compress_pd(touch, rj));
            n += __builtin_popcount(unsigned(touch));
        }
        k += std::uint32_t(cnt);
    }
    b.n = n;
    return k;
}

// Rows of three doubles (Vec3 arrays) of eight particles, loaded with masked 256-bit loads (the
// fourth lane is not read, so the last particle of an array is safe), turned into one vector
// per component.
HOPPER_AVX512_TARGET
static inline void rows3(const double* base, const std::uint32_t* idx, __m512d& X, __m512d& Y, __m512d& Z) {
    __m256d r[8];
    for (int q = 0; q < 8; ++q) r[q] = _mm256_maskz_loadu_pd(0x7, base + 3 * std::size_t(idx[q]));
    __m512d unused;
    lanes_of_rows(r, X, Y, Z, unused);
}

HOPPER_AVX512_TARGET
void gather_avx512(PairBatch& b, const BodySource& s) {
    const int n = b.n;
    for (int m = 0; m < n; m += 8) {
        // Lanes past n hold indices of an earlier batch, perhaps of particles since removed:
        // they read particle i of lane 0 instead (their results are not read).
        alignas(32) std::uint32_t ti[8], tj[8], tk[8];
        for (int q = 0; q < 8; ++q) {
            const bool in = m + q < n;
            ti[q] = in ? b.i[m + q] : b.i[0];
            tj[q] = in ? b.j[m + q] : b.i[0];
            tk[q] = in ? b.k[m + q] : b.k[0];
        }
        __m512d xi, yi, zi, xj, yj, zj;
        if (s.vw) {
            // One cache line per particle: v, m, w, 1/I together.
            __m512d mi, ii, wxi, wyi, wzi, mj, ij, wxj, wyj, wzj;
            rows8(s.vw, ti, xi, yi, zi, mi, wxi, wyi, wzi, ii);
            rows8(s.vw, tj, xj, yj, zj, mj, wxj, wyj, wzj, ij);
            _mm512_storeu_pd(b.vx + m, _mm512_sub_pd(xi, xj));
            _mm512_storeu_pd(b.vy + m, _mm512_sub_pd(yi, yj));
            _mm512_storeu_pd(b.vz + m, _mm512_sub_pd(zi, zj));
            _mm512_storeu_pd(b.wix + m, wxi); _mm512_storeu_pd(b.wiy + m, wyi); _mm512_storeu_pd(b.wiz + m, wzi);
            _mm512_storeu_pd(b.wjx + m, wxj); _mm512_storeu_pd(b.wjy + m, wyj); _mm512_storeu_pd(b.wjz + m, wzj);
            if (!s.uniform) {
                _mm512_storeu_pd(b.mi + m, mi); _mm512_storeu_pd(b.mj + m, mj);
                _mm512_storeu_pd(b.ii + m, ii); _mm512_storeu_pd(b.ij + m, ij);
            }
        } else {
            rows3(s.v, ti, xi, yi, zi);
            rows3(s.v, tj, xj, yj, zj);
            _mm512_storeu_pd(b.vx + m, _mm512_sub_pd(xi, xj));
            _mm512_storeu_pd(b.vy + m, _mm512_sub_pd(yi, yj));
            _mm512_storeu_pd(b.vz + m, _mm512_sub_pd(zi, zj));
            rows3(s.w, ti, xi, yi, zi);
            rows3(s.w, tj, xj, yj, zj);
            _mm512_storeu_pd(b.wix + m, xi); _mm512_storeu_pd(b.wiy + m, yi); _mm512_storeu_pd(b.wiz + m, zi);
            _mm512_storeu_pd(b.wjx + m, xj); _mm512_storeu_pd(b.wjy + m, yj); _mm512_storeu_pd(b.wjz + m, zj);
            if (!s.uniform) {
                _mm512_storeu_pd(b.mi + m, lanes(s.m, ti));
                _mm512_storeu_pd(b.mj + m, lanes(s.m, tj));
                _mm512_storeu_pd(b.ii + m, lanes(s.iinv, ti));
                _mm512_storeu_pd(b.ij + m, lanes(s.iinv, tj));
            }
        }
        if (s.hist) {
            rows3(s.hist, tk, xi, yi, zi);
            _mm512_storeu_pd(b.hx + m, xi); _mm512_storeu_pd(b.hy + m, yi); _mm512_storeu_pd(b.hz + m, zi);
        }
        if (s.rhist) {
            rows3(s.rhist, tk, xi, yi, zi);
            _mm512_storeu_pd(b.rhx + m, xi); _mm512_storeu_pd(b.rhy + m, yi); _mm512_storeu_pd(b.rhz + m, zi);
        }
    }
}

// Lanes [m, m + cnt) of three SoA arrays written back as rows of three at each lane's k (the
// kernel's lanes turned into rows, eight at a time).
HOPPER_AVX512_TARGET
static inline void store_rows(const PairBatch& b, const double* X, const double* Y, const double* Z, double* rows, int m,
                              int cnt) {
    const __m512d hx = _mm512_loadu_pd(X + m), hy = _mm512_loadu_pd(Y + m), hz = _mm512_loadu_pd(Z + m);
    // Rows (x y z .) of the lanes: r04 holds lanes 0 and 4, r15 lanes 1 and 5, and so on.
    __m512d r04, r15, r26, r37;
    transpose_halves(hx, hy, hz, hz, r04, r15, r26, r37);
    const __m256d row[8] = {_mm512_castpd512_pd256(r04), _mm512_castpd512_pd256(r15), _mm512_castpd512_pd256(r26),
                            _mm512_castpd512_pd256(r37), _mm512_extractf64x4_pd(r04, 1), _mm512_extractf64x4_pd(r15, 1),
                            _mm512_extractf64x4_pd(r26, 1), _mm512_extractf64x4_pd(r37, 1)};
    for (int q = 0; q < cnt; ++q) _mm256_mask_storeu_pd(rows + 3 * std::size_t(b.k[m + q]), 0x7, row[q]);
}

// The store stage (stages.h): the springs of the batch back to their pairs, eight at a time,
// and the largest overlap ratio.
HOPPER_AVX512_TARGET
double store_avx512(const PairBatch& b, double* hist, double* rhist, double maxov, int& at) {
    const int n = b.n;
    at = -1;
    for (int m = 0; m < n; m += 8) {
        const int cnt = n - m >= 8 ? 8 : n - m;
        const __mmask8 valid = __mmask8((1u << cnt) - 1);
        if (hist) store_rows(b, b.hx, b.hy, b.hz, hist, m, cnt);
        if (rhist) store_rows(b, b.rhx, b.rhy, b.rhz, rhist, m, cnt);
        // Overlap over the smaller radius; a lane is looked at only where it beats maxov.
        const __m512d ratio = _mm512_div_pd(_mm512_loadu_pd(b.delta + m), _mm512_min_pd(_mm512_loadu_pd(b.ri + m), _mm512_loadu_pd(b.rj + m)));
        __mmask8 above = _mm512_mask_cmp_pd_mask(valid, ratio, _mm512_set1_pd(maxov), _CMP_GT_OQ);
        if (above) {
            alignas(64) double r[8];
            _mm512_store_pd(r, ratio);
            for (int q = 0; q < cnt; ++q)
                if (r[q] > maxov) { maxov = r[q]; at = m + q; }
        }
    }
    return maxov;
}

// Eight lanes at a time turned into eight rows (fx, fy, fz, 0, tx, ty, tz, 0) for i and eight
// for j (-f, t_j): two 32-byte loads, additions and stores per particle instead of six scalar
// ones. The zero columns add zeros (and -0 to a zero on j's side: +0 either way).
HOPPER_AVX512_TARGET
void scatter_avx512(const PairBatch& b, double* ft, std::uint32_t lo, std::uint32_t hi) {
    const __m512d zero = _mm512_setzero_pd();
    const __m512d sign = _mm512_set1_pd(-0.0);
    for (int m0 = 0; m0 < b.n; m0 += 8) {
        __m512d o[4], p[4], q[4];
        transpose_halves(_mm512_loadu_pd(b.fx + m0), _mm512_loadu_pd(b.fy + m0), _mm512_loadu_pd(b.fz + m0), zero, o[0], o[1],
                         o[2], o[3]);
        transpose_halves(_mm512_loadu_pd(b.tix + m0), _mm512_loadu_pd(b.tiy + m0), _mm512_loadu_pd(b.tiz + m0), zero, p[0],
                         p[1], p[2], p[3]);
        transpose_halves(_mm512_loadu_pd(b.tjx + m0), _mm512_loadu_pd(b.tjy + m0), _mm512_loadu_pd(b.tjz + m0), zero, q[0],
                         q[1], q[2], q[3]);
        // Lane k's rows in the low halves of o[k] (f), p[k] (t_i), q[k] (t_j), lane k + 4's in
        // the high halves: two 32-byte additions per particle (a 64-byte store read back by the
        // next lane of the same particle waits for the store on this CPU; 32-byte ones forward).
        __m256d fi[8], ti[8], fj[8], tj[8];
        for (int k = 0; k < 4; ++k) {
            const __m512d neg = _mm512_xor_pd(o[k], sign);
            fi[k] = _mm512_castpd512_pd256(o[k]); fi[k + 4] = _mm512_extractf64x4_pd(o[k], 1);
            ti[k] = _mm512_castpd512_pd256(p[k]); ti[k + 4] = _mm512_extractf64x4_pd(p[k], 1);
            fj[k] = _mm512_castpd512_pd256(neg); fj[k + 4] = _mm512_extractf64x4_pd(neg, 1);
            tj[k] = _mm512_castpd512_pd256(q[k]); tj[k + 4] = _mm512_extractf64x4_pd(q[k], 1);
        }
        const int nl = std::min(8, b.n - m0);
        for (int l = 0; l < nl; ++l) {
            double* a = ft + 8 * std::size_t(b.i[m0 + l]);
            _mm256_store_pd(a, _mm256_add_pd(_mm256_load_pd(a), fi[l]));
            _mm256_store_pd(a + 4, _mm256_add_pd(_mm256_load_pd(a + 4), ti[l]));
            const std::uint32_t j = b.j[m0 + l];
            if (j >= lo && j < hi) {
                double* c = ft + 8 * std::size_t(j);
                _mm256_store_pd(c, _mm256_add_pd(_mm256_load_pd(c), fj[l]));
                _mm256_store_pd(c + 4, _mm256_add_pd(_mm256_load_pd(c + 4), tj[l]));
            }
        }
    }
}
#endif  // HOPPER_SIMD_AVX512

}  // namespace hopper::simd
