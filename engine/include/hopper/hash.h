// FNV-1a (64-bit), the one checksum of hopperdem: the state and discharge hashes that the
// bit-exact tests compare, the bed cache's file names, the per-entry and per-dataset checksums
// of checkpoints and run files, and the whole-file seals in their user blocks. Chain calls by
// passing the previous result as `h`.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace hopper {

inline constexpr std::uint64_t kFnvOffset = 1469598103934665603ull;

inline std::uint64_t fnv1a(const void* data, std::size_t bytes, std::uint64_t h = kFnvOffset) {
    const auto* c = static_cast<const unsigned char*>(data);
    for (std::size_t k = 0; k < bytes; ++k) {
        h ^= c[k];
        h *= 1099511628211ull;
    }
    return h;
}

inline std::uint64_t fnv1a(std::string_view text, std::uint64_t h = kFnvOffset) {
    return fnv1a(text.data(), text.size(), h);
}

}  // namespace hopper
