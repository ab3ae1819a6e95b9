#include "simd/stages.h"

#include "simd/cpu.h"

namespace hopper::simd {

namespace {

Stages vector_stages() {
    Stages s;  // the scalar twins
#ifdef HOPPER_SIMD_AVX512
    if (cpu_isa() == Isa::avx512) {
        s.pack = &pack_avx512;
        s.gather = &gather_avx512;
        s.store = &store_avx512;
        s.scatter = &scatter_avx512;
        s.drift = &drift_avx512;
        s.kick = &kick_avx512;
        s.run_scan = &run_scan_avx512;
        s.name = "avx512";
    }
#endif
    return s;
}

}  // namespace

const Stages& stages(bool vector) {
    static const Stages scalar{};
    static const Stages best = vector_stages();
    return vector ? best : scalar;
}

}  // namespace hopper::simd
