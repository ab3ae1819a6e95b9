// One frame from one snapshot: colours from the field and its range, the camera (a named view
// framed on the first snapshot, or set by the caller), the cut-away plane, spheres and walls,
// the overlay, multisampled (alpha-to-coverage edges on the spheres) and resolved into the
// context's default framebuffer. GL work only; the caller reads the pixels.
#pragma once

#include "render/camera.h"
#include "render/gl_context.h"
#include "render/overlay.h"
#include "render/renderer.h"
#include "render/snapshot.h"

#include <limits>
#include <memory>
#include <optional>
#include <string>

namespace hopperapp {

enum class CutMode { automatic, on, off };

struct FrameSettings {
    View view = View::side;
    CutMode cut = CutMode::automatic;  ///< automatic: on for side and iso, off for top
    RangeSpec range;
    bool overlay = true;
    int samples = 4;                   ///< multisampling; 1: none
    bool exact_depth = true;           ///< true sphere depth per fragment; false: faster on software GL (DrawOptions)
};

class FrameRenderer {
public:
    /// `context` must be current with gl::load() done. Throws std::runtime_error.
    FrameRenderer(GlContext& context, FrameSettings settings);
    ~FrameRenderer();
    FrameRenderer(const FrameRenderer&) = delete;
    FrameRenderer& operator=(const FrameRenderer&) = delete;

    /// Draws the snapshot. The first call frames the camera on it unless set_camera() was used.
    void render(const Snapshot& snap);

    void set_camera(const Camera& camera) { camera_ = camera; }
    /// Live changes (the GUI): cut-away plane, colour range, view (the caller frames the
    /// camera again, or the next render() does when there is none).
    void set_cut(CutMode cut) { settings_.cut = cut; }
    void set_range(const RangeSpec& range) { settings_.range = range; }
    void set_view(View view) { settings_.view = view; }
    void set_exact_depth(bool on) { settings_.exact_depth = on; }
    void reset_camera() { camera_.reset(); }
    /// Draw into this part of the default framebuffer only (pixels, lower-left origin; the GUI
    /// leaves out what its panels cover); width 0: the whole framebuffer.
    void set_viewport(int x, int y, int width, int height) { vp_ = {x, y, width, height}; }
    const std::optional<Camera>& camera() const { return camera_; }
    /// The box a named view frames: particles and the walls below their top, and the outflow
    /// region below the outlet (Snapshot::remove_below).
    static Box frame_box(const Snapshot& snap);

    const ColourRange& last_range() const { return range_; }
    bool cut_active() const { return cut_active_; }
    const FrameSettings& settings() const { return settings_; }
    Overlay* overlay() { return overlay_.get(); }
    SceneRenderer& scene() { return *scene_; }

private:
    void ensure_target(int width, int height);

    GlContext& context_;
    FrameSettings settings_;
    std::unique_ptr<SceneRenderer> scene_;
    std::unique_ptr<Overlay> overlay_;
    std::optional<Camera> camera_;
    ColourRange range_;
    bool cut_active_ = false;
    std::vector<SphereInstance> instances_;
    std::vector<SphereInstance> sorted_;                  ///< front-to-back copy (exact_depth off)
    std::vector<std::pair<float, std::uint32_t>> order_;  ///< (depth, index) for that sort
    std::string wall_signature_;
    float wall_top_ = std::numeric_limits<float>::infinity();  ///< walls drawn up to this z
    unsigned fbo_ = 0, colour_rb_ = 0, depth_rb_ = 0;
    int fbo_w_ = 0, fbo_h_ = 0, fbo_samples_ = 0;
    struct { int x = 0, y = 0, w = 0, h = 0; } vp_;
};

/// A caption for the overlay: "side view, section through the axis (front half cut away)".
std::string view_caption(View view, bool cut);

}  // namespace hopperapp
