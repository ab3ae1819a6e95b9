// The overlay drawn with Dear ImGui into the same frame: simulated time, particle count,
// discharged mass and a live plot of it against time (hopper runs), and the colour bar with
// the field's name, unit and range.
#pragma once

#include "render/snapshot.h"

#include <algorithm>
#include <memory>
#include <string>

struct ImGuiContext;

namespace hopperapp {

class ImGuiGl3Renderer;

struct PixelRect {
    float x0 = 0, y0 = 0, x1 = 0, y1 = 0;  ///< pixels, top-left origin
};

class Overlay {
public:
    /// Creates its own ImGui context and GL resources for frames of about this height (the
    /// font size follows it). Needs a current GL context with gl::load() done. The font is
    /// DejaVu Sans when found ($HOPPER_FONT, or the Debian path), else ImGui's default.
    explicit Overlay(int frame_height);
    ~Overlay();
    Overlay(const Overlay&) = delete;
    Overlay& operator=(const Overlay&) = delete;

    /// Extra line under the title (e.g. "side section, front half cut away").
    void set_caption(const std::string& caption) { caption_ = caption; }
    /// Draws the overlay for this snapshot into the bound framebuffer of this size.
    void draw(const Snapshot& snap, const ColourRange& range, int width, int height);

    /// The colour bar's gradient in the last frame: its top shows the colormap at 1 (range
    /// hi), its bottom at 0 (range lo).
    PixelRect colour_bar() const { return bar_; }
    /// Right edge of the info panel and left edge of the colour bar's panel, as fractions of
    /// a frame of this width (estimates before the first frame): the scene is framed between.
    float info_panel_fraction(int width) const { return std::min(0.4f, 372 * scale_ / float(std::max(width, 1))); }
    float bar_panel_fraction(int width) const { return std::max(0.6f, 1.0f - 150 * scale_ / float(std::max(width, 1))); }
    float font_size() const { return font_px_; }

private:
    void build(const Snapshot& snap, const ColourRange& range, int width, int height);

    ImGuiContext* ctx_ = nullptr;
    std::unique_ptr<ImGuiGl3Renderer> gl_;
    float font_px_ = 16;
    float scale_ = 1;
    std::string caption_;
    PixelRect bar_;
};

/// "12,345"
std::string thousands(std::size_t n);
/// The interface font: $HOPPER_FONT, else DejaVu Sans where Debian puts it; "" if none.
std::string find_ui_font();
/// The colour bar window at the right edge, vertically centred, in the current ImGui frame:
/// the field's name and unit, the gradient with ticks, and `range_note` under it. `scale`:
/// the interface scale; `flags`: ImGuiWindowFlags. Returns the gradient's rectangle.
PixelRect colour_bar_window(ColourField field, const ColourRange& range, float scale, int width, int height,
                            const char* range_note, int flags);
/// A number for a colour-bar label: 3 significant digits, no exponent for 1e-3..1e5.
std::string short_number(double v);

}  // namespace hopperapp
