// The contact kernels of batch.h (particle pairs, and particle-wall lanes for the wall stage)
// compiled for three instruction sets, the best one the CPU allows (cpu.h) picked at run time.
//
// This is the one translation unit of the engine compiled without -ffp-contract=off: GCC may
// fuse multiplies and adds in the AVX2 and AVX-512 builds. Both the scalar and the AVX-512
// paths of the force pass call the same kernel, so they still give the same bits; the kernel
// builds of different instruction sets agree to rounding (tests/test_contact.cpp).
#include "simd/batch.h"
#include "simd/cpu.h"

namespace hopper::simd {

namespace {

// W: the particle-wall build (pair_batch_body's Wall), U: the uniform bed's (Uniform).
template <bool T, RollingModel R, bool C, bool W, bool U>
void batch_baseline(PairBatch& b, double dt) { pair_batch_body<T, R, C, W, U>(b, dt); }

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define HOPPER_X86_DISPATCH 1
// The same body, compiled for AVX2+FMA and for AVX-512 (GCC inlines the always_inline body
// into a function whose instruction set is a superset of its own).
template <bool T, RollingModel R, bool C, bool W, bool U>
__attribute__((target("avx2,fma"))) void batch_avx2(PairBatch& b, double dt) { pair_batch_body<T, R, C, W, U>(b, dt); }
template <bool T, RollingModel R, bool C, bool W, bool U>
__attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"))) void batch_avx512(PairBatch& b, double dt) {
    pair_batch_body<T, R, C, W, U>(b, dt);
}
#endif

constexpr RollingModel R0 = RollingModel::none, R1 = RollingModel::relative, R2 = RollingModel::own_spin,
                       R3 = RollingModel::epsd;
#define HOP_ROW(fn, t, w, u) &fn<t, R0, 0, w, u>, &fn<t, R0, 1, w, u>, &fn<t, R1, 0, w, u>, &fn<t, R1, 1, w, u>, &fn<t, R2, 0, w, u>, &fn<t, R2, 1, w, u>, &fn<t, R3, 0, w, u>, &fn<t, R3, 1, w, u>
#define HOP_TABLE(fn, w, u) { HOP_ROW(fn, 0, w, u), HOP_ROW(fn, 1, w, u) }

int parts_index(bool tang, RollingModel roll, bool clamp) { return (tang ? 8 : 0) + 2 * int(roll) + (clamp ? 1 : 0); }

// Every build this CPU can run of the kernel for these parts, baseline first.
template <bool W, bool U>
std::vector<NamedPairBatchFn> builds(bool tang, RollingModel roll, bool clamp) {
    const int k = parts_index(tang, roll, clamp);
    static constexpr PairBatchFn base[16] = HOP_TABLE(batch_baseline, W, U);
    std::vector<NamedPairBatchFn> out{{"baseline", base[k]}};
#ifdef HOPPER_X86_DISPATCH
    static constexpr PairBatchFn avx2[16] = HOP_TABLE(batch_avx2, W, U);
    static constexpr PairBatchFn avx512[16] = HOP_TABLE(batch_avx512, W, U);
    const Isa isa = cpu_isa();
    if (isa == Isa::avx2 || isa == Isa::avx512) out.push_back({"avx2", avx2[k]});
    if (isa == Isa::avx512) out.push_back({"avx512", avx512[k]});
#endif
    return out;
}

}  // namespace

std::vector<NamedPairBatchFn> pair_batch_kernels(bool tang, RollingModel roll, bool clamp, bool uniform) {
    return uniform ? builds<false, true>(tang, roll, clamp) : builds<false, false>(tang, roll, clamp);
}
std::vector<NamedPairBatchFn> wall_batch_kernels(bool tang, RollingModel roll, bool clamp) { return builds<true, false>(tang, roll, clamp); }
PairBatchFn pair_batch_kernel(bool tang, RollingModel roll, bool clamp, bool uniform) {
    return pair_batch_kernels(tang, roll, clamp, uniform).back().fn;
}
PairBatchFn wall_batch_kernel(bool tang, RollingModel roll, bool clamp) { return wall_batch_kernels(tang, roll, clamp).back().fn; }

const char* pair_batch_isa() { return isa_name(cpu_isa()); }

}  // namespace hopper::simd
