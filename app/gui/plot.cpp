#include "gui/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace hopperapp {

std::vector<double> nice_ticks(double lo, double hi, int target) {
    std::vector<double> t;
    if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return t;
    const double raw = (hi - lo) / std::max(1, target);
    const double p = std::pow(10.0, std::floor(std::log10(raw)));
    double step = p;
    for (double m : {1.0, 2.0, 5.0, 10.0})
        if (m * p >= raw) { step = m * p; break; }
    for (double v = std::ceil(lo / step - 1e-9) * step; v <= hi + 1e-9 * step; v += step) t.push_back(std::abs(v) < 1e-12 * step ? 0.0 : v);
    return t;
}

std::string tick_label(double v, double step) {
    char b[32];
    const int digits = step > 0 ? std::max(0, -int(std::floor(std::log10(step) + 1e-9))) : 2;
    if (std::abs(v) >= 1e5 || (v != 0 && std::abs(v) < 1e-3)) std::snprintf(b, sizeof b, "%.1e", v);
    else std::snprintf(b, sizeof b, "%.*f", std::min(digits, 6), v);
    return b;
}

ImU32 curve_colour(int k) {
    static const ImU32 pal[] = {IM_COL32(255, 196, 61, 255),  IM_COL32(86, 180, 233, 255),  IM_COL32(230, 97, 1, 255),
                                IM_COL32(0, 191, 140, 255),   IM_COL32(204, 121, 167, 255), IM_COL32(240, 228, 66, 255),
                                IM_COL32(160, 160, 255, 255), IM_COL32(255, 120, 120, 255)};
    return pal[std::size_t(k) % (sizeof pal / sizeof pal[0])];
}

namespace {

struct Frame {
    ImVec2 p0, p1;   ///< the plotting area (pixels)
    double x0, x1, y0, y1;
    float sx(double x) const { return p0.x + float((x - x0) / (x1 - x0)) * (p1.x - p0.x); }
    float sy(double y) const { return p1.y - float((y - y0) / (y1 - y0)) * (p1.y - p0.y); }
};

/// Title, axes, ticks and labels; returns the plotting frame.
Frame draw_axes(const PlotSpec& spec, double x0, double x1, double y0, double y1, ImVec4& rect) {
    ImDrawList* dl = ImGui::GetWindowDrawList();
    const float fh = ImGui::GetFontSize();
    const float w = std::max(120.0f, ImGui::GetContentRegionAvail().x);
    const ImVec2 o = ImGui::GetCursorScreenPos();
    const float h = spec.height;
    ImGui::Dummy(ImVec2(w, h));
    rect = ImVec4(o.x, o.y, o.x + w, o.y + h);
    const auto xt = nice_ticks(x0, x1, 5), yt = nice_ticks(y0, y1, 4);
    const double xstep = xt.size() > 1 ? xt[1] - xt[0] : x1 - x0, ystep = yt.size() > 1 ? yt[1] - yt[0] : y1 - y0;
    float ylab_w = 0;
    for (double v : yt) ylab_w = std::max(ylab_w, ImGui::CalcTextSize(tick_label(v, ystep).c_str()).x);
    Frame f;
    f.p0 = ImVec2(o.x + ylab_w + 0.6f * fh, o.y + (spec.title.empty() ? 0.4f : 1.3f) * fh);
    f.p1 = ImVec2(o.x + w - 0.5f * fh, o.y + h - 2.3f * fh);
    f.x0 = x0; f.x1 = x1; f.y0 = y0; f.y1 = y1;
    const ImU32 grid = IM_COL32(255, 255, 255, 28), axis = IM_COL32(210, 210, 215, 255), text = IM_COL32(225, 225, 230, 255);
    dl->AddRectFilled(f.p0, f.p1, IM_COL32(20, 22, 28, 220));
    for (double v : xt) {
        const float x = f.sx(v);
        dl->AddLine(ImVec2(x, f.p0.y), ImVec2(x, f.p1.y), grid);
        const std::string s = tick_label(v, xstep);
        dl->AddText(ImVec2(x - 0.5f * ImGui::CalcTextSize(s.c_str()).x, f.p1.y + 0.15f * fh), text, s.c_str());
    }
    for (double v : yt) {
        const float y = f.sy(v);
        dl->AddLine(ImVec2(f.p0.x, y), ImVec2(f.p1.x, y), grid);
        const std::string s = tick_label(v, ystep);
        dl->AddText(ImVec2(f.p0.x - 0.3f * fh - ImGui::CalcTextSize(s.c_str()).x, y - 0.5f * fh), text, s.c_str());
    }
    dl->AddRect(f.p0, f.p1, axis);
    if (!spec.title.empty()) dl->AddText(ImVec2(f.p0.x, o.y), text, spec.title.c_str());
    const std::string xl = spec.x_label + (spec.y_label.empty() ? "" : "     y: " + spec.y_label);
    dl->AddText(ImVec2(f.p0.x, f.p1.y + 1.15f * fh), IM_COL32(170, 170, 180, 255), xl.c_str());
    return f;
}

void range_of(const std::vector<float>& v, double& lo, double& hi) {
    for (float x : v)
        if (std::isfinite(x)) { lo = std::min(lo, double(x)); hi = std::max(hi, double(x)); }
}

void pad(double& lo, double& hi, bool from_zero) {
    if (from_zero) { lo = std::min(lo, 0.0); hi = std::max(hi, 0.0); }
    if (!(hi > lo)) { hi = lo + 1; }
    const double m = 0.04 * (hi - lo);
    if (!(from_zero && lo == 0)) lo -= m;
    hi += m;
}

}  // namespace

ImVec4 plot_lines(const char* id, const PlotSpec& spec, const std::vector<PlotCurve>& curves) {
    ImGui::PushID(id);
    double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
    for (const auto& c : curves) {
        range_of(c.x, x0, x1);
        range_of(c.y, y0, y1);
    }
    if (!std::isfinite(x0)) { x0 = 0; x1 = 1; y0 = 0; y1 = 1; }
    pad(x0, x1, spec.x_from_zero);
    pad(y0, y1, spec.y_from_zero);
    ImVec4 rect;
    const Frame f = draw_axes(spec, x0, x1, y0, y1, rect);
    ImDrawList* dl = ImGui::GetWindowDrawList();
    dl->PushClipRect(f.p0, f.p1, true);
    std::vector<ImVec2> pts;
    for (const auto& c : curves) {
        const std::size_t n = std::min(c.x.size(), c.y.size());
        pts.clear();
        for (std::size_t i = 0; i < n; ++i) pts.emplace_back(f.sx(c.x[i]), f.sy(c.y[i]));
        if (pts.size() < 2) continue;
        if (c.dashed) {
            for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
                // Dashes of about 8 px along each segment.
                const ImVec2 a = pts[i], b = pts[i + 1];
                const float len = std::hypot(b.x - a.x, b.y - a.y);
                const int nd = std::max(1, int(len / 8.0f));
                for (int k = 0; k < nd; k += 2) {
                    const float t0 = float(k) / float(nd), t1 = float(std::min(k + 1, nd)) / float(nd);
                    dl->AddLine(ImVec2(a.x + t0 * (b.x - a.x), a.y + t0 * (b.y - a.y)),
                                ImVec2(a.x + t1 * (b.x - a.x), a.y + t1 * (b.y - a.y)), c.colour, c.thickness);
                }
            }
        } else {
            dl->AddPolyline(pts.data(), int(pts.size()), c.colour, ImDrawFlags_None, c.thickness);
        }
    }
    dl->PopClipRect();
    if (spec.legend) {
        const float fh = ImGui::GetFontSize();
        ImVec2 p(f.p0.x + 0.5f * fh, f.p0.y + 0.3f * fh);
        for (const auto& c : curves) {
            if (c.label.empty()) continue;
            dl->AddLine(ImVec2(p.x, p.y + 0.5f * fh), ImVec2(p.x + 1.4f * fh, p.y + 0.5f * fh), c.colour, c.thickness + 1);
            dl->AddText(ImVec2(p.x + 1.8f * fh, p.y), IM_COL32(230, 230, 235, 255), c.label.c_str());
            p.y += 1.05f * fh;
        }
    }
    ImGui::PopID();
    return rect;
}

ImVec4 plot_histogram(const char* id, const PlotSpec& spec, const std::vector<float>& edges, const std::vector<float>& a,
                      const char* a_label, ImU32 a_colour, const std::vector<float>& b, const char* b_label,
                      ImU32 b_colour) {
    ImGui::PushID(id);
    double x0 = edges.empty() ? 0 : edges.front(), x1 = edges.empty() ? 1 : edges.back();
    double y0 = 0, y1 = 0;
    range_of(a, y0, y1);
    range_of(b, y0, y1);
    if (!(x1 > x0)) x1 = x0 + 1;
    if (!(y1 > 0)) y1 = 1;
    y1 *= 1.08;
    ImVec4 rect;
    const Frame f = draw_axes(spec, x0, x1, y0, y1, rect);
    ImDrawList* dl = ImGui::GetWindowDrawList();
    for (std::size_t i = 0; i + 1 < edges.size(); ++i) {
        const float l = f.sx(edges[i]), r = f.sx(edges[i + 1]), m = 0.5f * (l + r);
        if (i < a.size() && a[i] > 0) dl->AddRectFilled(ImVec2(l + 0.5f, f.sy(a[i])), ImVec2(m, f.p1.y), a_colour);
        if (i < b.size() && b[i] > 0) dl->AddRectFilled(ImVec2(m, f.sy(b[i])), ImVec2(r - 0.5f, f.p1.y), b_colour);
    }
    if (spec.legend) {
        const float fh = ImGui::GetFontSize();
        const float x = f.p1.x - 9 * fh;
        dl->AddRectFilled(ImVec2(x, f.p0.y + 0.4f * fh), ImVec2(x + fh, f.p0.y + 1.2f * fh), a_colour);
        dl->AddText(ImVec2(x + 1.4f * fh, f.p0.y + 0.3f * fh), IM_COL32(230, 230, 235, 255), a_label);
        dl->AddRectFilled(ImVec2(x, f.p0.y + 1.5f * fh), ImVec2(x + fh, f.p0.y + 2.3f * fh), b_colour);
        dl->AddText(ImVec2(x + 1.4f * fh, f.p0.y + 1.4f * fh), IM_COL32(230, 230, 235, 255), b_label);
    }
    ImGui::PopID();
    return rect;
}

}  // namespace hopperapp
