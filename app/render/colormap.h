// Perceptual colormaps, applied on the CPU: viridis (sequential: sizes, speeds, forces) and
// Moreland's cool-warm (diverging, for signed fields: blue negative, grey zero, red positive).
#pragma once

#include <array>
#include <cstdint>

namespace hopperapp {

enum class Colormap { viridis, coolwarm };

/// Colour at t in [0, 1] (clamped; NaN gives the low end), sRGB components in [0, 1].
std::array<float, 3> colormap(Colormap map, float t);
/// The same rounded to 8 bits.
std::array<std::uint8_t, 3> colormap8(Colormap map, float t);
const char* colormap_name(Colormap map);

}  // namespace hopperapp
