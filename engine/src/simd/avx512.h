// Helpers shared by the AVX-512 stages (x86-64, GCC). Private to the engine.
#pragma once

#include <cstdint>
#include <immintrin.h>

namespace hopper::simd {

#define HOPPER_AVX512_TARGET __attribute__((target("avx512f,avx512dq,avx512vl,avx2")))

// Eight lanes of a per-particle array, scalar loads into a register.
HOPPER_AVX512_TARGET
static inline __m512d lanes(const double* a, const std::uint32_t* idx) {
    return _mm512_setr_pd(a[idx[0]], a[idx[1]], a[idx[2]], a[idx[3]], a[idx[4]], a[idx[5]], a[idx[6]], a[idx[7]]);
}

// Three vectors holding the 24 doubles of eight consecutive rows of three (x0 y0 z0 x1 ...),
// deinterleaved into one vector per component.
HOPPER_AVX512_TARGET
static inline void deinterleave3(__m512d a0, __m512d a1, __m512d a2, __m512d& X, __m512d& Y, __m512d& Z) {
    X = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, _mm512_setr_epi64(0, 3, 6, 9, 12, 15, 0, 0), a1),
                               _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 10, 13), a2);
    Y = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, _mm512_setr_epi64(1, 4, 7, 10, 13, 0, 0, 0), a1),
                               _mm512_setr_epi64(0, 1, 2, 3, 4, 8, 11, 14), a2);
    Z = _mm512_permutex2var_pd(_mm512_permutex2var_pd(a0, _mm512_setr_epi64(2, 5, 8, 11, 14, 0, 0, 0), a1),
                               _mm512_setr_epi64(0, 1, 2, 3, 4, 9, 12, 15), a2);
}

// Two 4x4 transposes at once, one in each 256-bit half: lane c of o_k's half is lane k of a_c's
// half. Four vectors of eight lanes (X, Y, Z, W) become the eight rows (X[q], Y[q], Z[q], W[q]),
// o_k holding row k in its low half and row k + 4 in its high half; and the other way round.
HOPPER_AVX512_TARGET
static inline void transpose_halves(__m512d a0, __m512d a1, __m512d a2, __m512d a3, __m512d& o0, __m512d& o1,
                                    __m512d& o2, __m512d& o3) {
    // t0: a0[0] a1[0] a0[2] a1[2] | the same of the high halves, t1: a0[1] a1[1] a0[3] a1[3] | ...,
    // t2, t3 the same of a2 and a3.
    const __m512d t0 = _mm512_unpacklo_pd(a0, a1), t1 = _mm512_unpackhi_pd(a0, a1);
    const __m512d t2 = _mm512_unpacklo_pd(a2, a3), t3 = _mm512_unpackhi_pd(a2, a3);
    const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13), hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
    o0 = _mm512_permutex2var_pd(t0, lo, t2);
    o2 = _mm512_permutex2var_pd(t0, hi, t2);
    o1 = _mm512_permutex2var_pd(t1, lo, t3);
    o3 = _mm512_permutex2var_pd(t1, hi, t3);
}

}  // namespace hopper::simd
