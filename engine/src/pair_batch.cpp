#include "hopper/pair_batch.h"

namespace hopper {

namespace {

template <bool T, bool R, bool C>
void batch_baseline(PairBatch& b, double dt) { pair_batch_body<T, R, C>(b, dt); }

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define HOPPER_X86_DISPATCH 1
// The same body, compiled for AVX2+FMA and for AVX-512 (GCC inlines the always_inline body
// into a function whose instruction set is a superset of its own).
template <bool T, bool R, bool C>
__attribute__((target("avx2,fma"))) void batch_avx2(PairBatch& b, double dt) { pair_batch_body<T, R, C>(b, dt); }
template <bool T, bool R, bool C>
__attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"))) void batch_avx512(PairBatch& b, double dt) {
    pair_batch_body<T, R, C>(b, dt);
}
#endif

enum class Isa { baseline, avx2, avx512 };

Isa detect() {
#ifdef HOPPER_X86_DISPATCH
    __builtin_cpu_init();
    if (__builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512vl"))
        return Isa::avx512;
    if (__builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) return Isa::avx2;
#endif
    return Isa::baseline;
}

const Isa kIsa = detect();

#define HOP_TABLE(fn) \
    { &fn<0, 0, 0>, &fn<0, 0, 1>, &fn<0, 1, 0>, &fn<0, 1, 1>, &fn<1, 0, 0>, &fn<1, 0, 1>, &fn<1, 1, 0>, &fn<1, 1, 1> }

}  // namespace

PairBatchFn pair_batch_kernel(bool tang, bool roll, bool clamp) {
    const int k = (tang ? 4 : 0) + (roll ? 2 : 0) + (clamp ? 1 : 0);
    static constexpr PairBatchFn base[8] = HOP_TABLE(batch_baseline);
#ifdef HOPPER_X86_DISPATCH
    static constexpr PairBatchFn avx2[8] = HOP_TABLE(batch_avx2);
    static constexpr PairBatchFn avx512[8] = HOP_TABLE(batch_avx512);
    if (kIsa == Isa::avx512) return avx512[k];
    if (kIsa == Isa::avx2) return avx2[k];
#endif
    return base[k];
}

std::vector<NamedPairBatchFn> pair_batch_kernels(bool tang, bool roll, bool clamp) {
    const int k = (tang ? 4 : 0) + (roll ? 2 : 0) + (clamp ? 1 : 0);
    static constexpr PairBatchFn base[8] = HOP_TABLE(batch_baseline);
    std::vector<NamedPairBatchFn> out{{"baseline", base[k]}};
#ifdef HOPPER_X86_DISPATCH
    static constexpr PairBatchFn avx2[8] = HOP_TABLE(batch_avx2);
    static constexpr PairBatchFn avx512[8] = HOP_TABLE(batch_avx512);
    if (kIsa == Isa::avx2 || kIsa == Isa::avx512) out.push_back({"avx2", avx2[k]});
    if (kIsa == Isa::avx512) out.push_back({"avx512", avx512[k]});
#endif
    return out;
}

const char* pair_batch_isa() {
    switch (kIsa) {
        case Isa::avx512: return "avx512";
        case Isa::avx2: return "avx2";
        default: return "baseline";
    }
}

}  // namespace hopper
