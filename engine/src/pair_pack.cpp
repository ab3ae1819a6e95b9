// The engine's AVX-512 stages (declared in pair_batch.h and neighbor.h), each chosen at run time
// where the CPU has AVX-512 (else the scalar loops run):
//  - the pack stage: the listed pairs examined eight at a time, flat over a block of rows, the
//    touching ones appended to the batch with a compress in registers (positions and radii read
//    with scalar loads into registers: vector gathers measured slower on the development
//    machine, AMD EPYC, and so did lane arrays in memory and compressing stores to memory);
//  - the gather stage (the packed contacts' velocities, angular velocities and springs: rows
//    of three doubles loaded whole and transposed) and the store stage (springs back, the
//    largest overlap);
//  - the drift and the closing kick, eight particles (three vectors per Vec3 array) at a time;
//  - the run scan of the neighbour search.
// The arithmetic is that of the scalar loops, operation for operation (this file is compiled
// with -ffp-contract=off: no fused multiply-add), so both give the same bits;
// tests/test_contact.cpp runs a bed both ways (Model::vector_pack).
#include "hopper/pair_batch.h"
#include "hopper/neighbor.h"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#define HOPPER_PACK_AVX512 1
#endif

namespace hopper {

#ifdef HOPPER_PACK_AVX512
namespace {

// Eight lanes of a per-particle array, scalar loads into a register.
__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
inline __m512d lanes(const double* a, const std::uint32_t* idx) {
    return _mm512_setr_pd(a[idx[0]], a[idx[1]], a[idx[2]], a[idx[3]], a[idx[4]], a[idx[5]], a[idx[6]], a[idx[7]]);
}

// Three vectors holding the 24 doubles of eight consecutive rows of three (x0 y0 z0 x1 ...),
// deinterleaved into one vector per component.
__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
inline void deinterleave3(__m512d a0, __m512d a1, __m512d a2, __m512d& X, __m512d& Y, __m512d& Z) {
    X = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), a1),
                               _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13), a2);
    Y = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0), a1),
                               _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14), a2);
    Z = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0), a1),
                               _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15), a2);
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
std::uint32_t pack_avx512(PairBatch& b, const PairSource& s, std::uint32_t k, std::uint32_t kend) {
    int n = b.n;
    while (k < kend && n <= PairBatch::kLanes - 8) {
        const std::uint32_t left = kend - k;
        const int cnt = left >= 8 ? 8 : int(left);
        // Indices of the eight lanes (lanes past the list's end read particle 0, masked off).
        alignas(32) std::uint32_t ti[8], tj[8], tk[8];
        for (int q = 0; q < 8; ++q) {
            const bool in = q < cnt;
            tj[q] = in ? s.j[k + q] : 0;
            ti[q] = in ? s.owner[k + q] : 0;
            tk[q] = k + std::uint32_t(q);
        }
        const __mmask8 valid = __mmask8((1u << cnt) - 1);
        // Vectors built from scalar loads in registers (no store to memory and reload, which
        // stalls on store forwarding).
        const double* xj[8];
        const double* xi[8];
        for (int q = 0; q < 8; ++q) { xj[q] = s.x + 3 * std::size_t(tj[q]); xi[q] = s.x + 3 * std::size_t(ti[q]); }
#define HOPPER_LANES(P, o) _mm512_setr_pd(P[0][o], P[1][o], P[2][o], P[3][o], P[4][o], P[5][o], P[6][o], P[7][o])
        const __m512d dx = _mm512_sub_pd(HOPPER_LANES(xj, 0), HOPPER_LANES(xi, 0));
        const __m512d dy = _mm512_sub_pd(HOPPER_LANES(xj, 1), HOPPER_LANES(xi, 1));
        const __m512d dz = _mm512_sub_pd(HOPPER_LANES(xj, 2), HOPPER_LANES(xi, 2));
#undef HOPPER_LANES
        const __m512d rj = lanes(s.r, tj), ri = lanes(s.r, ti);
        // (dx dx + dy dy) + dz dz, as the scalar loop.
        const __m512d d2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
        const __m512d rs = _mm512_add_pd(ri, rj);
        const __mmask8 touch = _mm512_mask_cmp_pd_mask(valid, d2, _mm512_mul_pd(rs, rs), _CMP_LT_OQ);
        // The springs of the listed pairs that do not touch start from zero when they next do.
        if (s.hist) {
            unsigned apart = unsigned(valid) & ~unsigned(touch);
            while (apart) {
                const int q = __builtin_ctz(apart);
                apart &= apart - 1;
                double* h = s.hist + 3 * std::size_t(k + std::uint32_t(q));
                // Most are zero already (the pair has been apart for a while): a load and
                // no store then (no cache line dirtied for nothing).
                std::uint64_t u[3];
                __builtin_memcpy(u, h, sizeof u);
                if ((u[0] | u[1] | u[2]) != 0) { h[0] = 0.0; h[1] = 0.0; h[2] = 0.0; }
            }
        }
        if (touch) {
            // Compress in registers and store whole vectors: the lanes past the touching ones
            // are overwritten by the next group or lie past n (n + 8 <= kLanes here).
#define HOPPER_PUT32(dst, src) \
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), _mm256_maskz_compress_epi32(touch, _mm256_load_si256(reinterpret_cast<const __m256i*>(src))))
            HOPPER_PUT32(b.i + n, ti);
            HOPPER_PUT32(b.j + n, tj);
            HOPPER_PUT32(b.k + n, tk);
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
__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
inline void rows3(const double* base, const std::uint32_t* idx, __m512d& X, __m512d& Y, __m512d& Z) {
    __m256d r[8];
    for (int q = 0; q < 8; ++q) r[q] = _mm256_maskz_loadu_pd(0x7, base + 3 * std::size_t(idx[q]));
    const __m512d a0 = _mm512_insertf64x4(_mm512_castpd256_pd512(r[0]), r[4], 1);
    const __m512d a1 = _mm512_insertf64x4(_mm512_castpd256_pd512(r[1]), r[5], 1);
    const __m512d a2 = _mm512_insertf64x4(_mm512_castpd256_pd512(r[2]), r[6], 1);
    const __m512d a3 = _mm512_insertf64x4(_mm512_castpd256_pd512(r[3]), r[7], 1);
    // t0: x0 x1 z0 z1 | x4 x5 z4 z5, t1: y0 y1 . . | y4 y5 . ., t2, t3 the same for 2, 3, 6, 7.
    const __m512d t0 = _mm512_unpacklo_pd(a0, a1), t1 = _mm512_unpackhi_pd(a0, a1);
    const __m512d t2 = _mm512_unpacklo_pd(a2, a3), t3 = _mm512_unpackhi_pd(a2, a3);
    const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13), hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    X = _mm512_permutex2var_pd(t0, lo, t2);
    Z = _mm512_permutex2var_pd(t0, hi, t2);
    Y = _mm512_permutex2var_pd(t1, lo, t3);
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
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
        rows3(s.v, ti, xi, yi, zi);
        rows3(s.v, tj, xj, yj, zj);
        _mm512_storeu_pd(b.vx + m, _mm512_sub_pd(xi, xj));
        _mm512_storeu_pd(b.vy + m, _mm512_sub_pd(yi, yj));
        _mm512_storeu_pd(b.vz + m, _mm512_sub_pd(zi, zj));
        rows3(s.w, ti, xi, yi, zi);
        rows3(s.w, tj, xj, yj, zj);
        _mm512_storeu_pd(b.wix + m, xi); _mm512_storeu_pd(b.wiy + m, yi); _mm512_storeu_pd(b.wiz + m, zi);
        _mm512_storeu_pd(b.wjx + m, xj); _mm512_storeu_pd(b.wjy + m, yj); _mm512_storeu_pd(b.wjz + m, zj);
        _mm512_storeu_pd(b.mi + m, lanes(s.m, ti));
        _mm512_storeu_pd(b.mj + m, lanes(s.m, tj));
        _mm512_storeu_pd(b.ii + m, lanes(s.iinv, ti));
        _mm512_storeu_pd(b.ij + m, lanes(s.iinv, tj));
        if (s.hist) {
            rows3(s.hist, tk, xi, yi, zi);
            _mm512_storeu_pd(b.hx + m, xi); _mm512_storeu_pd(b.hy + m, yi); _mm512_storeu_pd(b.hz + m, zi);
        }
    }
}

// The run scan of the neighbour search (neighbor.h): eight consecutive candidates at a time.
__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
std::size_t run_scan_avx512(const double* x, const double* e, Index qb, Index qe, Index i, Index* out, std::size_t nrow) {
    const double* xi = x + 3 * std::size_t(i);
    const __m512d cx = _mm512_set1_pd(xi[0]), cy = _mm512_set1_pd(xi[1]), cz = _mm512_set1_pd(xi[2]);
    const __m512d ei = _mm512_set1_pd(e[i]);
    const __m256i vi = _mm256_set1_epi32(int(i));
    const __m256i iota = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    for (Index q = qb; q < qe; q += 8) {
        const unsigned cnt = qe - q >= 8 ? 8u : unsigned(qe - q);
        const __mmask8 valid = __mmask8((1u << cnt) - 1);
        const unsigned n3 = 3 * cnt;
        const __mmask8 m0 = __mmask8(n3 >= 8 ? 0xFFu : (1u << n3) - 1);
        const __mmask8 m1 = __mmask8(n3 >= 16 ? 0xFFu : n3 > 8 ? (1u << (n3 - 8)) - 1 : 0u);
        const __mmask8 m2 = __mmask8(n3 >= 24 ? 0xFFu : n3 > 16 ? (1u << (n3 - 16)) - 1 : 0u);
        const double* p = x + 3 * std::size_t(q);
        const __m512d a0 = _mm512_maskz_loadu_pd(m0, p), a1 = _mm512_maskz_loadu_pd(m1, p + 8), a2 = _mm512_maskz_loadu_pd(m2, p + 16);
        __m512d X, Y, Z;
        deinterleave3(a0, a1, a2, X, Y, Z);
        const __m512d ej = _mm512_maskz_loadu_pd(valid, e + q);
        const __m512d dx = _mm512_sub_pd(X, cx), dy = _mm512_sub_pd(Y, cy), dz = _mm512_sub_pd(Z, cz);
        const __m512d d2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(dx, dx), _mm512_mul_pd(dy, dy)), _mm512_mul_pd(dz, dz));
        const __m512d cut = _mm512_add_pd(ei, ej);
        const __mmask8 near = _mm512_mask_cmp_pd_mask(valid, d2, _mm512_mul_pd(cut, cut), _CMP_LT_OQ);
        const __m256i j = _mm256_add_epi32(_mm256_set1_epi32(int(q)), iota);
        // Owner: the larger extended radius, the higher index of equal ones.
        const __mmask8 own = _mm512_cmp_pd_mask(ej, ei, _CMP_LT_OQ) |
                             (_mm512_cmp_pd_mask(ej, ei, _CMP_EQ_OQ) & _mm256_cmpgt_epu32_mask(j, vi));
        const __mmask8 keep = near & own;
        _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + nrow), _mm256_maskz_compress_epi32(keep, j));
        nrow += std::size_t(__builtin_popcount(unsigned(keep)));
    }
    return nrow;
}

// The integration stages (pair_batch.h): eight particles at a time, their Vec3 arrays read as
// three whole vectors, a per-particle factor spread over its three components by a permute.
__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
inline void spread3(__m512d a, __m512d& e0, __m512d& e1, __m512d& e2) {
    e0 = _mm512_permutexvar_pd(_mm512_setr_epi64(0, 0, 0, 1, 1, 1, 2, 2), a);
    e1 = _mm512_permutexvar_pd(_mm512_setr_epi64(2, 3, 3, 3, 4, 4, 4, 5), a);
    e2 = _mm512_permutexvar_pd(_mm512_setr_epi64(5, 5, 6, 6, 6, 7, 7, 7), a);
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
bool drift_avx512(const DriftArgs& a, std::size_t b, std::size_t e) {
    const __m512d h = _mm512_set1_pd(a.half), dt = _mm512_set1_pd(a.dt), zero = _mm512_setzero_pd();
    __mmask8 any = 0;
    std::size_t i = b;
    for (; i + 8 <= e; i += 8) {
        __m512d m0, m1, m2, n0, n1, n2;
        spread3(_mm512_mul_pd(h, _mm512_loadu_pd(a.im + i)), m0, m1, m2);
        spread3(_mm512_mul_pd(h, _mm512_loadu_pd(a.ii + i)), n0, n1, n2);
        const std::size_t o = 3 * i;
        __m512d v0 = _mm512_loadu_pd(a.v + o), v1 = _mm512_loadu_pd(a.v + o + 8), v2 = _mm512_loadu_pd(a.v + o + 16);
        v0 = _mm512_add_pd(v0, _mm512_mul_pd(m0, _mm512_loadu_pd(a.f + o)));
        v1 = _mm512_add_pd(v1, _mm512_mul_pd(m1, _mm512_loadu_pd(a.f + o + 8)));
        v2 = _mm512_add_pd(v2, _mm512_mul_pd(m2, _mm512_loadu_pd(a.f + o + 16)));
        _mm512_storeu_pd(a.v + o, v0); _mm512_storeu_pd(a.v + o + 8, v1); _mm512_storeu_pd(a.v + o + 16, v2);
        _mm512_storeu_pd(a.w + o, _mm512_add_pd(_mm512_loadu_pd(a.w + o), _mm512_mul_pd(n0, _mm512_loadu_pd(a.t + o))));
        _mm512_storeu_pd(a.w + o + 8, _mm512_add_pd(_mm512_loadu_pd(a.w + o + 8), _mm512_mul_pd(n1, _mm512_loadu_pd(a.t + o + 8))));
        _mm512_storeu_pd(a.w + o + 16, _mm512_add_pd(_mm512_loadu_pd(a.w + o + 16), _mm512_mul_pd(n2, _mm512_loadu_pd(a.t + o + 16))));
        _mm512_storeu_pd(a.f + o, zero); _mm512_storeu_pd(a.f + o + 8, zero); _mm512_storeu_pd(a.f + o + 16, zero);
        _mm512_storeu_pd(a.t + o, zero); _mm512_storeu_pd(a.t + o + 8, zero); _mm512_storeu_pd(a.t + o + 16, zero);
        const __m512d x0 = _mm512_add_pd(_mm512_loadu_pd(a.x + o), _mm512_mul_pd(dt, v0));
        const __m512d x1 = _mm512_add_pd(_mm512_loadu_pd(a.x + o + 8), _mm512_mul_pd(dt, v1));
        const __m512d x2 = _mm512_add_pd(_mm512_loadu_pd(a.x + o + 16), _mm512_mul_pd(dt, v2));
        _mm512_storeu_pd(a.x + o, x0); _mm512_storeu_pd(a.x + o + 8, x1); _mm512_storeu_pd(a.x + o + 16, x2);
        // The squared displacement since the build, (dx dx + dy dy) + dz dz per particle.
        const __m512d d0 = _mm512_sub_pd(x0, _mm512_loadu_pd(a.x0 + o));
        const __m512d d1 = _mm512_sub_pd(x1, _mm512_loadu_pd(a.x0 + o + 8));
        const __m512d d2 = _mm512_sub_pd(x2, _mm512_loadu_pd(a.x0 + o + 16));
        const __m512d q0 = _mm512_mul_pd(d0, d0), q1 = _mm512_mul_pd(d1, d1), q2 = _mm512_mul_pd(d2, d2);
        __m512d sx, sy, sz;
        deinterleave3(q0, q1, q2, sx, sy, sz);
        const __m512d d2sum = _mm512_add_pd(_mm512_add_pd(sx, sy), sz);
        __m512d lim = _mm512_set1_pd(a.trigger);
        if (a.share) { const __m512d sh = _mm512_loadu_pd(a.share + i); lim = _mm512_mul_pd(sh, sh); }
        any |= _mm512_cmp_pd_mask(d2sum, lim, _CMP_GT_OQ);
    }
    bool moved = any != 0;
    for (; i < e; ++i) {
        const double hm = a.half * a.im[i], hi = a.half * a.ii[i];
        double* v = a.v + 3 * i; double* w = a.w + 3 * i; double* f = a.f + 3 * i; double* t = a.t + 3 * i;
        double* x = a.x + 3 * i; const double* x0 = a.x0 + 3 * i;
        double dd[3];
        for (int c = 0; c < 3; ++c) {
            v[c] = v[c] + hm * f[c];
            w[c] = w[c] + hi * t[c];
            f[c] = 0.0; t[c] = 0.0;
            x[c] = x[c] + a.dt * v[c];
            dd[c] = x[c] - x0[c];
        }
        const double s2 = a.share ? a.share[i] * a.share[i] : a.trigger;
        moved |= (dd[0] * dd[0] + dd[1] * dd[1]) + dd[2] * dd[2] > s2;
    }
    return moved;
}

__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
bool kick_avx512(const KickArgs& a, std::size_t b, std::size_t e) {
    const __m512d h = _mm512_set1_pd(a.half);
    // Gravity's components in the pattern of three vectors of eight components.
    const __m512d g0 = _mm512_setr_pd(a.gx, a.gy, a.gz, a.gx, a.gy, a.gz, a.gx, a.gy);
    const __m512d g1 = _mm512_setr_pd(a.gz, a.gx, a.gy, a.gz, a.gx, a.gy, a.gz, a.gx);
    const __m512d g2 = _mm512_setr_pd(a.gy, a.gz, a.gx, a.gy, a.gz, a.gx, a.gy, a.gz);
    __m512d bad = _mm512_setzero_pd();
    std::size_t i = b;
    for (; i + 8 <= e; i += 8) {
        __m512d m0, m1, m2, k0, k1, k2, n0, n1, n2;
        spread3(_mm512_loadu_pd(a.m + i), m0, m1, m2);
        spread3(_mm512_mul_pd(h, _mm512_loadu_pd(a.im + i)), k0, k1, k2);
        spread3(_mm512_mul_pd(h, _mm512_loadu_pd(a.ii + i)), n0, n1, n2);
        const std::size_t o = 3 * i;
        const __m512d f0 = _mm512_add_pd(_mm512_loadu_pd(a.f + o), _mm512_mul_pd(m0, g0));
        const __m512d f1 = _mm512_add_pd(_mm512_loadu_pd(a.f + o + 8), _mm512_mul_pd(m1, g1));
        const __m512d f2 = _mm512_add_pd(_mm512_loadu_pd(a.f + o + 16), _mm512_mul_pd(m2, g2));
        _mm512_storeu_pd(a.f + o, f0); _mm512_storeu_pd(a.f + o + 8, f1); _mm512_storeu_pd(a.f + o + 16, f2);
        const __m512d v0 = _mm512_add_pd(_mm512_loadu_pd(a.v + o), _mm512_mul_pd(k0, f0));
        const __m512d v1 = _mm512_add_pd(_mm512_loadu_pd(a.v + o + 8), _mm512_mul_pd(k1, f1));
        const __m512d v2 = _mm512_add_pd(_mm512_loadu_pd(a.v + o + 16), _mm512_mul_pd(k2, f2));
        _mm512_storeu_pd(a.v + o, v0); _mm512_storeu_pd(a.v + o + 8, v1); _mm512_storeu_pd(a.v + o + 16, v2);
        _mm512_storeu_pd(a.w + o, _mm512_add_pd(_mm512_loadu_pd(a.w + o), _mm512_mul_pd(n0, _mm512_loadu_pd(a.t + o))));
        _mm512_storeu_pd(a.w + o + 8, _mm512_add_pd(_mm512_loadu_pd(a.w + o + 8), _mm512_mul_pd(n1, _mm512_loadu_pd(a.t + o + 8))));
        _mm512_storeu_pd(a.w + o + 16, _mm512_add_pd(_mm512_loadu_pd(a.w + o + 16), _mm512_mul_pd(n2, _mm512_loadu_pd(a.t + o + 16))));
        // NaN for a non-finite velocity.
        bad = _mm512_add_pd(bad, _mm512_add_pd(_mm512_sub_pd(v0, v0), _mm512_add_pd(_mm512_sub_pd(v1, v1), _mm512_sub_pd(v2, v2))));
    }
    bool nonfinite = _mm512_cmp_pd_mask(bad, _mm512_setzero_pd(), _CMP_NEQ_UQ) != 0;
    double sbad = 0;
    for (; i < e; ++i) {
        const double m = a.m[i], hm = a.half * a.im[i], hi = a.half * a.ii[i];
        double* f = a.f + 3 * i;
        f[0] += m * a.gx; f[1] += m * a.gy; f[2] += m * a.gz;
        double* v = a.v + 3 * i;
        v[0] += hm * f[0]; v[1] += hm * f[1]; v[2] += hm * f[2];
        double* w = a.w + 3 * i;
        const double* t = a.t + 3 * i;
        w[0] += hi * t[0]; w[1] += hi * t[1]; w[2] += hi * t[2];
        sbad += (v[0] - v[0]) + (v[1] - v[1]) + (v[2] - v[2]);
    }
    return nonfinite || !(sbad == 0);
}

// The store stage (pair_batch.h): the springs of the batch back to their pairs, eight at a
// time (the kernel's SoA lanes turned into rows of three), and the largest overlap ratio.
__attribute__((target("avx512f,avx512dq,avx512vl,avx2")))
double store_avx512(const PairBatch& b, double* hist, double maxov, int& at) {
    const int n = b.n;
    at = -1;
    for (int m = 0; m < n; m += 8) {
        const int cnt = n - m >= 8 ? 8 : n - m;
        const __mmask8 valid = __mmask8((1u << cnt) - 1);
        if (hist) {
            const __m512d hx = _mm512_loadu_pd(b.hx + m), hy = _mm512_loadu_pd(b.hy + m), hz = _mm512_loadu_pd(b.hz + m);
            // t0: x0 y0 x2 y2 | x4 y4 x6 y6, t1: x1 y1 x3 y3 | ..., t2/t3: z0 z0 z2 z2 | ... and z1 z1 z3 z3 | ...
            const __m512d t0 = _mm512_unpacklo_pd(hx, hy), t1 = _mm512_unpackhi_pd(hx, hy);
            const __m512d t2 = _mm512_unpacklo_pd(hz, hz), t3 = _mm512_unpackhi_pd(hz, hz);
            const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 2, 3, 10, 11), hi = _mm512_setr_epi64(4, 5, 12, 13, 6, 7, 14, 15);
            // Rows (x y z .) of the lanes: r02 holds lanes 0 and 2, r46 lanes 4 and 6, r13, r57 the odd ones.
            const __m512d r02 = _mm512_permutex2var_pd(t0, lo, t2), r46 = _mm512_permutex2var_pd(t0, hi, t2);
            const __m512d r13 = _mm512_permutex2var_pd(t1, lo, t3), r57 = _mm512_permutex2var_pd(t1, hi, t3);
            const __m256d row[8] = {_mm512_castpd512_pd256(r02), _mm512_castpd512_pd256(r13), _mm512_extractf64x4_pd(r02, 1),
                                    _mm512_extractf64x4_pd(r13, 1), _mm512_castpd512_pd256(r46), _mm512_castpd512_pd256(r57),
                                    _mm512_extractf64x4_pd(r46, 1), _mm512_extractf64x4_pd(r57, 1)};
            for (int q = 0; q < cnt; ++q) _mm256_mask_storeu_pd(hist + 3 * std::size_t(b.k[m + q]), 0x7, row[q]);
        }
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

bool has_avx512() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
}

}  // namespace
// The stage where this CPU has AVX-512, else null.
#define HOPPER_STAGE(fn) (has_avx512() ? (fn) : nullptr)
#else
#define HOPPER_STAGE(fn) nullptr
#endif

RunScanFn run_scan_kernel() { static const RunScanFn f = HOPPER_STAGE(&run_scan_avx512); return f; }
PairStoreFn pair_store_kernel() { static const PairStoreFn f = HOPPER_STAGE(&store_avx512); return f; }
DriftFn drift_kernel() { static const DriftFn f = HOPPER_STAGE(&drift_avx512); return f; }
KickFn kick_kernel() { static const KickFn f = HOPPER_STAGE(&kick_avx512); return f; }
PairGatherFn pair_gather_kernel() { static const PairGatherFn f = HOPPER_STAGE(&gather_avx512); return f; }
PairPackFn pair_pack_kernel() { static const PairPackFn f = HOPPER_STAGE(&pack_avx512); return f; }
#undef HOPPER_STAGE

}  // namespace hopper
