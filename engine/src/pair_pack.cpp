// The force pass's pack stage in AVX-512 (see pair_batch.h): the listed pairs are examined
// eight at a time, flat over a block of rows, the touching ones appended to the batch with a
// compress in registers. The positions and radii are read with scalar loads into lane arrays:
// vector gathers measured slower on the development machine (AMD EPYC, docs/performance.md),
// and so were compressing stores to memory. The arithmetic is that of the scalar loop in
// simulation.cpp, operation for operation (this file is compiled with -ffp-contract=off: no
// fused multiply-add), so both give the same bits; tests/test_contact.cpp runs a bed both ways.
#include "hopper/pair_batch.h"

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
        alignas(64) double t[8][8];
        alignas(32) std::uint32_t ti[8], tj[8], tk[8];
        for (int q = 0; q < cnt; ++q) {
            const std::uint32_t j = s.j[k + q], i = s.owner[k + q];
            const double* xj = s.x + 3 * std::size_t(j);
            const double* xi = s.x + 3 * std::size_t(i);
            t[0][q] = xj[0]; t[1][q] = xj[1]; t[2][q] = xj[2]; t[3][q] = s.r[j];
            t[4][q] = xi[0]; t[5][q] = xi[1]; t[6][q] = xi[2]; t[7][q] = s.r[i];
            ti[q] = i; tj[q] = j; tk[q] = k + std::uint32_t(q);
        }
        for (int q = cnt; q < 8; ++q) {
            for (int a = 0; a < 8; ++a) t[a][q] = 0.0;
            ti[q] = tj[q] = tk[q] = 0;
        }
        const __mmask8 valid = __mmask8((1u << cnt) - 1);
        const __m512d dx = _mm512_sub_pd(_mm512_load_pd(t[0]), _mm512_load_pd(t[4]));
        const __m512d dy = _mm512_sub_pd(_mm512_load_pd(t[1]), _mm512_load_pd(t[5]));
        const __m512d dz = _mm512_sub_pd(_mm512_load_pd(t[2]), _mm512_load_pd(t[6]));
        const __m512d rj = _mm512_load_pd(t[3]), ri = _mm512_load_pd(t[7]);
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
                h[0] = 0.0; h[1] = 0.0; h[2] = 0.0;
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

bool has_avx512() {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl");
}

}  // namespace
#endif

PairPackFn pair_pack_kernel() {
#ifdef HOPPER_PACK_AVX512
    static const bool ok = has_avx512();
    if (ok) return &pack_avx512;
#endif
    return nullptr;
}

}  // namespace hopper
