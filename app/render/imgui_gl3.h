// Draws Dear ImGui's draw data with the render layer's own GL loader (render/gl.h). The
// OpenGL3 backend in Debian's libimgui.a loads GL through its embedded loader, which opens
// libGL.so.1 (GLX); under OSMesa that finds no context and its init fails ("Failed to
// initialize OpenGL loader!"), so this small renderer takes its place: a VAO, the font atlas
// as a texture, one draw call per command with its clip rectangle.
#pragma once

#include <memory>

struct ImDrawData;

namespace hopperapp {

class ImGuiGl3Renderer {
public:
    /// Needs a current context with gl::load() done and a current ImGui context; uploads the
    /// font atlas of ImGui::GetIO().Fonts. Throws std::runtime_error (shader errors).
    ImGuiGl3Renderer();
    ~ImGuiGl3Renderer();
    ImGuiGl3Renderer(const ImGuiGl3Renderer&) = delete;
    ImGuiGl3Renderer& operator=(const ImGuiGl3Renderer&) = delete;

    /// Draws into the bound framebuffer (viewport = the display size). Leaves blending off.
    void render(const ImDrawData* data);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace hopperapp
