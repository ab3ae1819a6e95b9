#include "render/overlay.h"

#include "render/colormap.h"
#include "render/imgui_gl3.h"

#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

namespace hopperapp {

namespace {

ImU32 colour_u32(Colormap map, float t, float alpha = 1.0f) {
    const auto c = colormap8(map, t);
    return IM_COL32(c[0], c[1], c[2], int(std::lround(alpha * 255)));
}

}  // namespace

std::string find_ui_font() {
    if (const char* env = std::getenv("HOPPER_FONT"); env && *env && std::filesystem::exists(env)) return env;
    for (const char* p : {"/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/dejavu/DejaVuSans.ttf"})
        if (std::filesystem::exists(p)) return p;
    return "";
}

std::string thousands(std::size_t n) {
    const std::string digits = std::to_string(n);
    std::string s;
    s.reserve(digits.size() + digits.size() / 3);
    for (std::size_t i = 0; i < digits.size(); ++i) {
        if (i > 0 && (digits.size() - i) % 3 == 0) s.push_back(',');
        s.push_back(digits[i]);
    }
    return s;
}

std::string short_number(double v) {
    char b[32];
    const double a = std::abs(v);
    if (a == 0) return "0";
    if (a >= 1e-3 && a < 1e5) {
        const int digits = std::max(0, 2 - int(std::floor(std::log10(a))));
        std::snprintf(b, sizeof b, "%.*f", digits, v);
    } else {
        std::snprintf(b, sizeof b, "%.2e", v);
    }
    return b;
}

PixelRect colour_bar_window(ColourField field, const ColourRange& range, float s, int width, int height,
                            const char* range_note, int flags) {
    const FieldInfo& fi = field_info(field);
    const Colormap map = field_colormap(field);
    const float bar_w = 22 * s, bar_h = std::round(0.52f * float(height));
    ImGui::SetNextWindowPos(ImVec2(float(width) - 12 * s, 0.5f * float(height)), ImGuiCond_Always, ImVec2(1.0f, 0.5f));
    ImGui::Begin("##colourbar", nullptr, flags);
    ImGui::TextUnformatted(fi.label);
    ImGui::TextDisabled("(%s)", fi.unit);
    float label_w = 0;
    const int ticks = 5;
    std::string tick_txt[ticks];
    for (int k = 0; k < ticks; ++k) {
        tick_txt[k] = short_number(range.lo + (range.hi - range.lo) * double(ticks - 1 - k) / double(ticks - 1));
        label_w = std::max(label_w, ImGui::CalcTextSize(tick_txt[k].c_str()).x);
    }
    const float fh = ImGui::GetFontSize();
    ImGui::Dummy(ImVec2(0, 0.3f * fh));
    ImVec2 p = ImGui::GetCursorScreenPos();
    p.x += 6 * s;  // room for the tick marks
    ImDrawList* dl = ImGui::GetWindowDrawList();
    const int segs = 64;
    for (int k = 0; k < segs; ++k) {
        const float y0 = p.y + bar_h * float(k) / float(segs), y1 = p.y + bar_h * float(k + 1) / float(segs);
        const float t0 = 1.0f - float(k) / float(segs), t1 = 1.0f - float(k + 1) / float(segs);
        const ImU32 c0 = colour_u32(map, t0), c1 = colour_u32(map, t1);
        dl->AddRectFilledMultiColor(ImVec2(p.x, y0), ImVec2(p.x + bar_w, y1), c0, c0, c1, c1);
    }
    const PixelRect bar{p.x, p.y, p.x + bar_w, p.y + bar_h};
    for (int k = 0; k < ticks; ++k) {
        const float y = p.y + bar_h * float(k) / float(ticks - 1);
        // Tick marks on the left of the bar, labels on the right (a mark beside a label would
        // read as a minus sign).
        dl->AddLine(ImVec2(p.x - 5 * s, y), ImVec2(p.x, y), IM_COL32(230, 230, 235, 255), 1.0f);
        dl->AddText(ImVec2(p.x + bar_w + 6 * s, y - 0.5f * fh), IM_COL32(235, 235, 240, 255), tick_txt[k].c_str());
    }
    ImGui::Dummy(ImVec2(6 * s + bar_w + 8 * s + label_w, bar_h + 0.5f * fh));
    ImGui::TextDisabled("%s", range_note);
    ImGui::End();
    return bar;
}

Overlay::Overlay(int frame_height) {
    ImGuiContext* prev = ImGui::GetCurrentContext();
    ctx_ = ImGui::CreateContext();
    ImGui::SetCurrentContext(ctx_);
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;
    io.LogFilename = nullptr;
    scale_ = std::max(0.6f, float(frame_height) / 720.0f);
    font_px_ = std::max(11.0f, std::round(17.0f * scale_));
    const std::string font = find_ui_font();
    ImFontConfig cfg;
    cfg.OversampleH = 2;
    cfg.OversampleV = 2;
    if (font.empty() || !io.Fonts->AddFontFromFileTTF(font.c_str(), font_px_, &cfg)) {
        ImFontConfig def;
        def.SizePixels = std::round(13.0f * std::max(1.0f, std::round(scale_)));
        io.Fonts->AddFontDefault(&def);
    }
    ImGuiStyle& st = ImGui::GetStyle();
    ImGui::StyleColorsDark(&st);
    st.WindowRounding = 6 * scale_;
    st.WindowPadding = ImVec2(10 * scale_, 8 * scale_);
    st.ItemSpacing = ImVec2(6 * scale_, 3 * scale_);
    st.WindowBorderSize = 0;
    st.Colors[ImGuiCol_WindowBg] = ImVec4(0.06f, 0.07f, 0.09f, 0.62f);
    st.Colors[ImGuiCol_FrameBg] = ImVec4(0.15f, 0.16f, 0.20f, 0.80f);
    st.Colors[ImGuiCol_PlotLines] = ImVec4(0.99f, 0.78f, 0.30f, 1.00f);
    try {
        gl_ = std::make_unique<ImGuiGl3Renderer>();
    } catch (...) {
        ImGui::DestroyContext(ctx_);
        ImGui::SetCurrentContext(prev);
        throw;
    }
    ImGui::SetCurrentContext(prev);
}

Overlay::~Overlay() {
    ImGuiContext* prev = ImGui::GetCurrentContext();
    ImGui::SetCurrentContext(ctx_);
    gl_.reset();
    ImGui::DestroyContext(ctx_);
    ImGui::SetCurrentContext(prev == ctx_ ? nullptr : prev);
}

void Overlay::build(const Snapshot& snap, const ColourRange& range, int width, int height) {
    ImGuiIO& io = ImGui::GetIO();
    io.DisplaySize = ImVec2(float(width), float(height));
    io.DeltaTime = 1.0f / 30.0f;
    ImGui::NewFrame();
    const float s = scale_;
    const ImGuiWindowFlags flags = ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize |
                                   ImGuiWindowFlags_NoSavedSettings | ImGuiWindowFlags_NoInputs |
                                   ImGuiWindowFlags_NoFocusOnAppearing | ImGuiWindowFlags_NoNav;

    // Info panel, top left.
    ImGui::SetNextWindowPos(ImVec2(12 * s, 12 * s), ImGuiCond_Always);
    ImGui::Begin("##info", nullptr, flags);
    ImGui::Text("hopperdem  -  %s", snap.scene.c_str());
    if (!caption_.empty()) ImGui::TextDisabled("%s", caption_.c_str());
    ImGui::Separator();
    if (snap.time == 0 || snap.time >= 0.1) ImGui::Text("t = %.3f s", snap.time);
    else ImGui::Text("t = %.4g s", snap.time);  // short scenes (two spheres: microseconds)
    if (snap.hopper) {
        ImGui::SameLine();
        if (snap.phase == "discharging" || snap.phase == "done")
            ImGui::TextDisabled("%s, %.2f s since opening", snap.phase.c_str(), snap.time_since_open);
        else
            ImGui::TextDisabled("%s", snap.phase.c_str());
    }
    ImGui::Text("particles %s", thousands(snap.size()).c_str());
    if (snap.hopper) {
        if (snap.discharged_count > 0 || snap.discharged_mass <= 0)
            ImGui::Text("discharged %.3f kg  (%s particles)", snap.discharged_mass, thousands(snap.discharged_count).c_str());
        else  // the count unknown (a replay of a run file still being written)
            ImGui::Text("discharged %.3f kg", snap.discharged_mass);
        if (snap.discharge_rate > 0) ImGui::Text("rate %.3f kg/s (fit so far)", snap.discharge_rate);
        const float plot_w = 300 * s, plot_h = 90 * s;
        float hi = 0;
        for (float m : snap.series_mass) hi = std::max(hi, m);
        hi = hi > 0 ? hi * 1.08f : 1.0f;
        char label[64];
        std::snprintf(label, sizeof label, "max %.2f kg", double(hi / 1.08f));
        if (snap.series_mass.size() >= 2) {
            ImGui::PlotLines("##mass", snap.series_mass.data(), int(snap.series_mass.size()), 0, label, 0.0f, hi,
                             ImVec2(plot_w, plot_h));
            ImGui::TextDisabled("discharged mass vs time: 0 to %.2f s", double(snap.series_t.back()));
        } else {
            ImGui::Dummy(ImVec2(plot_w, 0));
            ImGui::TextDisabled("discharged mass vs time: after the outlet opens");
        }
    }
    ImGui::End();

    // Colour bar, right.
    bar_ = colour_bar_window(snap.field, range, s, width, height,
                             range.automatic ? (field_info(snap.field).is_signed ? "auto: +-p99 of |value|" : "auto: p1 to p99")
                                             : "fixed (--range)",
                             flags);
    ImGui::Render();
}

void Overlay::draw(const Snapshot& snap, const ColourRange& range, int width, int height) {
    ImGuiContext* prev = ImGui::GetCurrentContext();
    ImGui::SetCurrentContext(ctx_);
    // Two passes: auto-resized windows take their size in the first, so every frame (a
    // single still too) is laid out from its own content.
    build(snap, range, width, height);
    build(snap, range, width, height);
    gl_->render(ImGui::GetDrawData());
    ImGui::SetCurrentContext(prev);
}

}  // namespace hopperapp
