// The integration stages (stages.h): the drift (half kick, drift, skin check) and the closing
// kick (gravity, half kick), each as its scalar twin (the reference, also the AVX-512 stages'
// tail) and, on x86-64 with GCC, the AVX-512 stage beside it: eight particles at a time, their
// Vec3 arrays read as three whole vectors, a per-particle factor spread over its three
// components by a permute. Compiled with -ffp-contract=off.
#include "simd/stages.h"

#include <algorithm>

#ifdef HOPPER_SIMD_AVX512
#include "simd/avx512.h"
#endif

namespace hopper::simd {

std::size_t drift_scalar(const DriftArgs& a, std::size_t b, std::size_t e) {
    std::size_t moved = 0;
    for (std::size_t i = b; i < e; ++i) {
        const double hm = a.half * a.im[i], hi = a.half * a.ii[i];
        double* v = a.v + 3 * i; double* w = a.w + 3 * i; double* f = a.f + 3 * i; double* t = a.t + 3 * i;
        double* x = a.x + 3 * i; const double* x0 = a.x0 + 3 * i;
        double dd[3];
        for (int c = 0; c < 3; ++c) {
            v[c] = v[c] + hm * f[c];
            w[c] = w[c] + hi * t[c];
            if (a.zero) { f[c] = 0.0; t[c] = 0.0; }
            x[c] = x[c] + a.dt * v[c];
            dd[c] = x[c] - x0[c];
        }
        if (a.xr) put_xr_row(a.xr + 4 * i, x, a.r[i]);
        if (a.vw) put_vw_row(a.vw + 8 * i, v, a.m[i], w, a.ii[i]);
        // Each particle against its own share of the skin (the adaptive skin) or skin/2.
        const double s2 = a.share ? a.share[i] * a.share[i] : a.trigger;
        if ((dd[0] * dd[0] + dd[1] * dd[1]) + dd[2] * dd[2] > s2) {
            if (moved < a.cap) a.movers[moved] = std::uint32_t(i);
            ++moved;
        }
    }
    return moved;
}

bool kick_scalar(const KickArgs& a, std::size_t b, std::size_t e) {
    double bad = 0;
    for (std::size_t i = b; i < e; ++i) {
        const double m = a.m[i], hm = a.half * a.im[i], hi = a.half * a.ii[i];
        double* f = a.f + 3 * i;
        double* t = a.t + 3 * i;
        if (a.ft) {
            const double* s = a.ft + 8 * i;
            f[0] = s[0] + m * a.gx; f[1] = s[1] + m * a.gy; f[2] = s[2] + m * a.gz;
            t[0] = s[4]; t[1] = s[5]; t[2] = s[6];
        } else {
            f[0] += m * a.gx; f[1] += m * a.gy; f[2] += m * a.gz;
        }
        double* v = a.v + 3 * i;
        v[0] += hm * f[0]; v[1] += hm * f[1]; v[2] += hm * f[2];
        double* w = a.w + 3 * i;
        w[0] += hi * t[0]; w[1] += hi * t[1]; w[2] += hi * t[2];
        bad += (v[0] - v[0]) + (v[1] - v[1]) + (v[2] - v[2]);  // NaN for a non-finite velocity
    }
    return !(bad == 0);
}

#ifdef HOPPER_SIMD_AVX512

// The integration stages (stages.h): eight particles at a time, their Vec3 arrays read as
// three whole vectors, a per-particle factor spread over its three components by a permute.
HOPPER_AVX512_TARGET
static inline void spread3(__m512d a, __m512d& e0, __m512d& e1, __m512d& e2) {
    e0 = _mm512_permutexvar_pd(_mm512_setr_epi64(0, 0, 0, 1, 1, 1, 2, 2), a);
    e1 = _mm512_permutexvar_pd(_mm512_setr_epi64(2, 3, 3, 3, 4, 4, 4, 5), a);
    e2 = _mm512_permutexvar_pd(_mm512_setr_epi64(5, 5, 6, 6, 6, 7, 7, 7), a);
}

// The rows (x, y, z, r) of eight particles from their positions (three vectors of xyz triples)
// and radii, written to rows (32-byte aligned, 4 doubles each).
HOPPER_AVX512_TARGET
static inline void store_rows4(__m512d x0, __m512d x1, __m512d x2, __m512d R, double* rows) {
    __m512d X, Y, Z;
    deinterleave3(x0, x1, x2, X, Y, Z);
    __m512d r04, r15, r26, r37;  // rows q (low half) and q + 4 (high half)
    transpose_halves(X, Y, Z, R, r04, r15, r26, r37);
    _mm256_store_pd(rows + 0, _mm512_castpd512_pd256(r04));
    _mm256_store_pd(rows + 4, _mm512_castpd512_pd256(r15));
    _mm256_store_pd(rows + 8, _mm512_castpd512_pd256(r26));
    _mm256_store_pd(rows + 12, _mm512_castpd512_pd256(r37));
    _mm256_store_pd(rows + 16, _mm512_extractf64x4_pd(r04, 1));
    _mm256_store_pd(rows + 20, _mm512_extractf64x4_pd(r15, 1));
    _mm256_store_pd(rows + 24, _mm512_extractf64x4_pd(r26, 1));
    _mm256_store_pd(rows + 28, _mm512_extractf64x4_pd(r37, 1));
}

// The rows (vx, vy, vz, m, wx, wy, wz, 1/I) of eight particles from their velocities and
// angular velocities (three vectors of xyz triples each), masses and inverse moments of
// inertia, written to rows (64-byte aligned, 8 doubles each: one cache line).
HOPPER_AVX512_TARGET
static inline void store_rows8(__m512d v0, __m512d v1, __m512d v2, __m512d M, __m512d w0, __m512d w1, __m512d w2,
                               __m512d II, double* rows) {
    __m512d X, Y, Z, a[4], b[4];
    deinterleave3(v0, v1, v2, X, Y, Z);
    transpose_halves(X, Y, Z, M, a[0], a[1], a[2], a[3]);  // (v, m) of rows q and q + 4
    deinterleave3(w0, w1, w2, X, Y, Z);
    transpose_halves(X, Y, Z, II, b[0], b[1], b[2], b[3]);  // (w, 1/I) of the same
    // Row q: the low halves of a[q] and b[q] (0x44), row q + 4 their high halves (0xee).
    for (int q = 0; q < 4; ++q) {
        _mm512_store_pd(rows + 8 * q, _mm512_shuffle_f64x2(a[q], b[q], 0x44));
        _mm512_store_pd(rows + 8 * (q + 4), _mm512_shuffle_f64x2(a[q], b[q], 0xee));
    }
}

HOPPER_AVX512_TARGET
std::size_t drift_avx512(const DriftArgs& a, std::size_t b, std::size_t e) {
    const __m512d h = _mm512_set1_pd(a.half), dt = _mm512_set1_pd(a.dt);
    std::size_t moved = 0;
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
        const __m512d w0 = _mm512_add_pd(_mm512_loadu_pd(a.w + o), _mm512_mul_pd(n0, _mm512_loadu_pd(a.t + o)));
        const __m512d w1 = _mm512_add_pd(_mm512_loadu_pd(a.w + o + 8), _mm512_mul_pd(n1, _mm512_loadu_pd(a.t + o + 8)));
        const __m512d w2 = _mm512_add_pd(_mm512_loadu_pd(a.w + o + 16), _mm512_mul_pd(n2, _mm512_loadu_pd(a.t + o + 16)));
        _mm512_storeu_pd(a.w + o, w0); _mm512_storeu_pd(a.w + o + 8, w1); _mm512_storeu_pd(a.w + o + 16, w2);
        if (a.zero) {
            const __m512d zero = _mm512_setzero_pd();
            _mm512_storeu_pd(a.f + o, zero); _mm512_storeu_pd(a.f + o + 8, zero); _mm512_storeu_pd(a.f + o + 16, zero);
            _mm512_storeu_pd(a.t + o, zero); _mm512_storeu_pd(a.t + o + 8, zero); _mm512_storeu_pd(a.t + o + 16, zero);
        }
        if (a.vw) store_rows8(v0, v1, v2, _mm512_loadu_pd(a.m + i), w0, w1, w2, _mm512_loadu_pd(a.ii + i), a.vw + 8 * i);
        const __m512d x0 = _mm512_add_pd(_mm512_loadu_pd(a.x + o), _mm512_mul_pd(dt, v0));
        const __m512d x1 = _mm512_add_pd(_mm512_loadu_pd(a.x + o + 8), _mm512_mul_pd(dt, v1));
        const __m512d x2 = _mm512_add_pd(_mm512_loadu_pd(a.x + o + 16), _mm512_mul_pd(dt, v2));
        _mm512_storeu_pd(a.x + o, x0); _mm512_storeu_pd(a.x + o + 8, x1); _mm512_storeu_pd(a.x + o + 16, x2);
        if (a.xr) store_rows4(x0, x1, x2, _mm512_loadu_pd(a.r + i), a.xr + 4 * i);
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
        // (rare: a particle has used its share) the movers, in ascending order
        if (const __mmask8 m = _mm512_cmp_pd_mask(d2sum, lim, _CMP_GT_OQ))
            for (int l = 0; l < 8; ++l)
                if (m & (1u << l)) {
                    if (moved < a.cap) a.movers[moved] = std::uint32_t(i + l);
                    ++moved;
                }
    }
    // The tail (fewer than eight particles): the scalar twin, its movers after these.
    DriftArgs t = a;
    t.movers = a.movers + std::min(moved, a.cap);
    t.cap = a.cap - std::min(moved, a.cap);
    return moved + drift_scalar(t, i, e);
}

// Eight rows (fx, fy, fz, 0, tx, ty, tz, 0) of 64 bytes (aligned) as the 24 doubles of eight
// Vec3 of f (F0 F1 F2: fx0 fy0 fz0 fx1 ...) and eight of t.
HOPPER_AVX512_TARGET
static inline void rows_to_vec3(const double* rows, __m512d& F0, __m512d& F1, __m512d& F2, __m512d& T0, __m512d& T1,
                                __m512d& T2) {
    __m512d r[8];
    for (int q = 0; q < 8; ++q) r[q] = _mm512_load_pd(rows + 8 * q);
    // Rows q and q + 1 side by side: their f (elements 0-2 and 8-10) and t (4-6 and 12-14).
    const __m512i fa = _mm512_setr_epi64(0, 1, 2, 8, 9, 10, 0, 0), ta = _mm512_setr_epi64(4, 5, 6, 12, 13, 14, 0, 0);
    const __m512d f01 = _mm512_permutex2var_pd(r[0], fa, r[1]), t01 = _mm512_permutex2var_pd(r[0], ta, r[1]);
    const __m512d f23 = _mm512_permutex2var_pd(r[2], fa, r[3]), t23 = _mm512_permutex2var_pd(r[2], ta, r[3]);
    const __m512d f45 = _mm512_permutex2var_pd(r[4], fa, r[5]), t45 = _mm512_permutex2var_pd(r[4], ta, r[5]);
    const __m512d f67 = _mm512_permutex2var_pd(r[6], fa, r[7]), t67 = _mm512_permutex2var_pd(r[6], ta, r[7]);
    // 0-5 of the first pair, 0-1 of the second; 2-5 of the second, 0-3 of the third; 4-5 of the
    // third, 0-5 of the fourth.
    const __m512i k0 = _mm512_setr_epi64(0, 1, 2, 3, 4, 5, 8, 9), k1 = _mm512_setr_epi64(2, 3, 4, 5, 8, 9, 10, 11),
                  k2 = _mm512_setr_epi64(4, 5, 8, 9, 10, 11, 12, 13);
    F0 = _mm512_permutex2var_pd(f01, k0, f23); T0 = _mm512_permutex2var_pd(t01, k0, t23);
    F1 = _mm512_permutex2var_pd(f23, k1, f45); T1 = _mm512_permutex2var_pd(t23, k1, t45);
    F2 = _mm512_permutex2var_pd(f45, k2, f67); T2 = _mm512_permutex2var_pd(t45, k2, t67);
}

HOPPER_AVX512_TARGET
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
        __m512d s0, s1, s2, u0, u1, u2;
        if (a.ft) rows_to_vec3(a.ft + 8 * i, s0, s1, s2, u0, u1, u2);
        else {
            s0 = _mm512_loadu_pd(a.f + o); s1 = _mm512_loadu_pd(a.f + o + 8); s2 = _mm512_loadu_pd(a.f + o + 16);
            u0 = _mm512_loadu_pd(a.t + o); u1 = _mm512_loadu_pd(a.t + o + 8); u2 = _mm512_loadu_pd(a.t + o + 16);
        }
        const __m512d f0 = _mm512_add_pd(s0, _mm512_mul_pd(m0, g0));
        const __m512d f1 = _mm512_add_pd(s1, _mm512_mul_pd(m1, g1));
        const __m512d f2 = _mm512_add_pd(s2, _mm512_mul_pd(m2, g2));
        _mm512_storeu_pd(a.f + o, f0); _mm512_storeu_pd(a.f + o + 8, f1); _mm512_storeu_pd(a.f + o + 16, f2);
        const __m512d v0 = _mm512_add_pd(_mm512_loadu_pd(a.v + o), _mm512_mul_pd(k0, f0));
        const __m512d v1 = _mm512_add_pd(_mm512_loadu_pd(a.v + o + 8), _mm512_mul_pd(k1, f1));
        const __m512d v2 = _mm512_add_pd(_mm512_loadu_pd(a.v + o + 16), _mm512_mul_pd(k2, f2));
        _mm512_storeu_pd(a.v + o, v0); _mm512_storeu_pd(a.v + o + 8, v1); _mm512_storeu_pd(a.v + o + 16, v2);
        if (a.ft) { _mm512_storeu_pd(a.t + o, u0); _mm512_storeu_pd(a.t + o + 8, u1); _mm512_storeu_pd(a.t + o + 16, u2); }
        _mm512_storeu_pd(a.w + o, _mm512_add_pd(_mm512_loadu_pd(a.w + o), _mm512_mul_pd(n0, u0)));
        _mm512_storeu_pd(a.w + o + 8, _mm512_add_pd(_mm512_loadu_pd(a.w + o + 8), _mm512_mul_pd(n1, u1)));
        _mm512_storeu_pd(a.w + o + 16, _mm512_add_pd(_mm512_loadu_pd(a.w + o + 16), _mm512_mul_pd(n2, u2)));
        // NaN for a non-finite velocity.
        bad = _mm512_add_pd(bad, _mm512_add_pd(_mm512_sub_pd(v0, v0), _mm512_add_pd(_mm512_sub_pd(v1, v1), _mm512_sub_pd(v2, v2))));
    }
    bool nonfinite = _mm512_cmp_pd_mask(bad, _mm512_setzero_pd(), _CMP_NEQ_UQ) != 0;
    // The tail (fewer than eight particles): the scalar twin.
    const bool tail = kick_scalar(a, i, e);
    return nonfinite || tail;
}

#endif  // HOPPER_SIMD_AVX512

}  // namespace hopper::simd
