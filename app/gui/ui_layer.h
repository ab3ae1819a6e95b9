// The GUI's interface as a cached layer: Dear ImGui's draw data is rendered into a texture
// only when the interface changed (input, or new figures at a limited rate), and every frame
// puts it over the scene: the opaque panels copied (a blit), the floating windows over the
// scene blended. On a software renderer (llvmpipe) this takes the interface's thousands of
// small text triangles out of most frames.
#pragma once

#include "render/shader.h"

#include <imgui.h>

#include <vector>

namespace hopperapp {

class ImGuiGl3Renderer;

class UiLayer {
public:
    /// Needs a current GL 3.3 context with gl::load() done. Throws std::runtime_error.
    UiLayer();
    ~UiLayer();
    UiLayer(const UiLayer&) = delete;
    UiLayer& operator=(const UiLayer&) = delete;

    /// Renders the draw data into the layer (resized to width x height, cleared transparent).
    void update(const ImDrawData* data, ImGuiGl3Renderer& renderer, int width, int height);
    /// Over the default framebuffer: `opaque` rectangles (pixels, top-left origin) copied,
    /// then the layer blended (premultiplied) over `blended`. Leaves framebuffer 0 bound.
    void composite(int width, int height, const std::vector<ImVec4>& opaque, const ImVec4& blended);
    bool valid() const { return w_ > 0; }

private:
    unsigned fbo_ = 0, tex_ = 0, vao_ = 0;
    int w_ = 0, h_ = 0;
    ShaderProgram program_;
};

}  // namespace hopperapp
