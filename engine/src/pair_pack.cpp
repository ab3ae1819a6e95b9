// The force pass's pack stage in AVX-512 (see pair_batch.h): the listed pairs are examined
// eight at a time, flat over a block of rows, the touching ones appended to the batch with a
// compress in registers. The positions and radii are read with scalar loads into registers:
// vector gathers measured slower on the development machine (AMD EPYC, docs/performance.md),
// and so did lane arrays in memory (store forwarding) and compressing stores to memory. The arithmetic is that of the scalar loop in
// simulation.cpp, operation for operation (this file is compiled with -ffp-contract=off: no
// fused multiply-add), so both give the same bits; tests/test_contact.cpp runs a bed both ways.
#include "hopper/pair_batch.h"
#include "hopper/neighbor.h"

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#include <immintrin.h>
#define HOPPER_PACK_AVX512 1
#endif

namespace hopper {

#ifdef HOPPER_PACK_AVX512
namespace {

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
        const __m512d rj = _mm512_setr_pd(s.r[tj[0]], s.r[tj[1]], s.r[tj[2]], s.r[tj[3]], s.r[tj[4]], s.r[tj[5]], s.r[tj[6]], s.r[tj[7]]);
        const __m512d ri = _mm512_setr_pd(s.r[ti[0]], s.r[ti[1]], s.r[ti[2]], s.r[ti[3]], s.r[ti[4]], s.r[ti[5]], s.r[ti[6]], s.r[ti[7]]);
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
inline __m512d lanes(const double* a, const std::uint32_t* idx) {
    return _mm512_setr_pd(a[idx[0]], a[idx[1]], a[idx[2]], a[idx[3]], a[idx[4]], a[idx[5]], a[idx[6]], a[idx[7]]);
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
    // Deinterleaving the 24 doubles of eight positions (x0 y0 z0 x1 ...) into x, y and z.
    const __m512i px1 = _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), px2 = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13);
    const __m512i py1 = _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0), py2 = _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14);
    const __m512i pz1 = _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0), pz2 = _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15);
    for (Index q = qb; q < qe; q += 8) {
        const unsigned cnt = qe - q >= 8 ? 8u : unsigned(qe - q);
        const __mmask8 valid = __mmask8((1u << cnt) - 1);
        const unsigned n3 = 3 * cnt;
        const __mmask8 m0 = __mmask8(n3 >= 8 ? 0xFFu : (1u << n3) - 1);
        const __mmask8 m1 = __mmask8(n3 >= 16 ? 0xFFu : n3 > 8 ? (1u << (n3 - 8)) - 1 : 0u);
        const __mmask8 m2 = __mmask8(n3 >= 24 ? 0xFFu : n3 > 16 ? (1u << (n3 - 16)) - 1 : 0u);
        const double* p = x + 3 * std::size_t(q);
        const __m512d a0 = _mm512_maskz_loadu_pd(m0, p), a1 = _mm512_maskz_loadu_pd(m1, p + 8), a2 = _mm512_maskz_loadu_pd(m2, p + 16);
        const __m512d X = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, px1, a1), px2, a2);
        const __m512d Y = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, py1, a1), py2, a2);
        const __m512d Z = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, pz1, a1), pz2, a2);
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

bool has_avx512() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
}

}  // namespace
#endif

RunScanFn run_scan_kernel() {
#ifdef HOPPER_PACK_AVX512
    static const bool ok = has_avx512();
    if (ok) return &run_scan_avx512;
#endif
    return nullptr;
}

PairGatherFn pair_gather_kernel() {
#ifdef HOPPER_PACK_AVX512
    static const bool ok = has_avx512();
    if (ok) return &gather_avx512;
#endif
    return nullptr;
}

PairPackFn pair_pack_kernel() {
#ifdef HOPPER_PACK_AVX512
    static const bool ok = has_avx512();
    if (ok) return &pack_avx512;
#endif
    return nullptr;
}

}  // namespace hopper
