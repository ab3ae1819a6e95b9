// Plots drawn with Dear ImGui's draw lists: line plots with axes, 1-2-5 ticks, several labelled
// curves and a legend (the discharge comparison), and a two-series histogram (the PSD by
// number and by mass). Only ImGui; no GL, no state between frames.
#pragma once

#include <imgui.h>

#include <string>
#include <vector>

namespace hopperapp {

struct PlotCurve {
    std::string label;             ///< legend text; "" leaves it out of the legend
    std::vector<float> x, y;
    ImU32 colour = IM_COL32(255, 200, 80, 255);
    float thickness = 2.0f;
    bool dashed = false;
};

struct PlotSpec {
    std::string title, x_label, y_label;
    bool x_from_zero = true, y_from_zero = true;  ///< include 0 in the axis range
    float height = 160;                            ///< pixels (the width fills the window)
    bool legend = true;
};

/// Draws the plot as one ImGui item. Returns the item's screen rectangle (tests read pixels).
ImVec4 plot_lines(const char* id, const PlotSpec& spec, const std::vector<PlotCurve>& curves);

/// Bars of two series over the same bin edges (n + 1 edges), side by side in each bin.
ImVec4 plot_histogram(const char* id, const PlotSpec& spec, const std::vector<float>& edges,
                      const std::vector<float>& a, const char* a_label, ImU32 a_colour, const std::vector<float>& b,
                      const char* b_label, ImU32 b_colour);

/// Tick positions at 1, 2 or 5 times a power of ten covering [lo, hi] with about `target` ticks.
std::vector<double> nice_ticks(double lo, double hi, int target = 5);
/// A tick label with as few digits as the tick step needs.
std::string tick_label(double v, double step);

/// A distinct colour for curve k (a qualitative palette).
ImU32 curve_colour(int k);

}  // namespace hopperapp
