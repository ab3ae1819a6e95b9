#include "gui/ui_layer.h"

#include "render/gl.h"
#include "render/imgui_gl3.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace hopperapp {

UiLayer::UiLayer() : program_("composite") {
    gl::GenVertexArrays(1, &vao_);  // no attributes: the corners come from gl_VertexID
}

UiLayer::~UiLayer() {
    if (fbo_) gl::DeleteFramebuffers(1, &fbo_);
    if (tex_) gl::DeleteTextures(1, &tex_);
    if (vao_) gl::DeleteVertexArrays(1, &vao_);
}

void UiLayer::update(const ImDrawData* data, ImGuiGl3Renderer& renderer, int width, int height) {
    if (width != w_ || height != h_ || !fbo_) {
        if (!tex_) gl::GenTextures(1, &tex_);
        gl::BindTexture(GL_TEXTURE_2D, tex_);
        gl::TexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, width, height, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
        gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
        gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
        gl::BindTexture(GL_TEXTURE_2D, 0);
        if (!fbo_) gl::GenFramebuffers(1, &fbo_);
        gl::BindFramebuffer(GL_FRAMEBUFFER, fbo_);
        gl::FramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex_, 0);
        if (gl::CheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
            gl::BindFramebuffer(GL_FRAMEBUFFER, 0);
            throw std::runtime_error("the interface layer's framebuffer is incomplete");
        }
        w_ = width;
        h_ = height;
    }
    gl::BindFramebuffer(GL_FRAMEBUFFER, fbo_);
    gl::Disable(GL_SCISSOR_TEST);
    gl::Viewport(0, 0, width, height);
    gl::ClearColor(0, 0, 0, 0);
    gl::Clear(GL_COLOR_BUFFER_BIT);
    renderer.render(data);  // its blending leaves premultiplied colour over transparent black
    gl::BindFramebuffer(GL_FRAMEBUFFER, 0);
}

void UiLayer::composite(int width, int height, const std::vector<ImVec4>& opaque, const ImVec4& blended) {
    if (!valid()) return;
    gl::Disable(GL_SCISSOR_TEST);
    gl::Disable(GL_DEPTH_TEST);
    gl::BindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
    gl::BindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    auto clampi = [](float v, int hi) { return std::clamp(int(std::lround(v)), 0, hi); };
    for (const ImVec4& r : opaque) {
        const int x0 = clampi(r.x, std::min(width, w_)), x1 = clampi(r.z, std::min(width, w_));
        const int y0 = clampi(float(h_) - r.w, h_), y1 = clampi(float(h_) - r.y, h_);  // to lower-left origin
        if (x1 <= x0 || y1 <= y0) continue;
        gl::BlitFramebuffer(x0, y0, x1, y1, x0, y0 + (height - h_), x1, y1 + (height - h_), GL_COLOR_BUFFER_BIT, GL_NEAREST);
    }
    gl::BindFramebuffer(GL_FRAMEBUFFER, 0);
    // The floating windows over the scene: the layer blended over that rectangle.
    const float x0 = std::max(0.0f, blended.x), x1 = std::min(float(w_), blended.z);
    const float y0 = std::max(0.0f, blended.y), y1 = std::min(float(h_), blended.w);
    if (x1 <= x0 || y1 <= y0) return;
    gl::Viewport(0, 0, width, height);
    gl::Enable(GL_BLEND);
    gl::BlendEquation(GL_FUNC_ADD);
    gl::BlendFuncSeparate(GL_ONE, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    program_.use();
    const float W = float(width), H = float(height);
    gl::Uniform4f(program_.uniform("u_rect"), 2 * x0 / W - 1, 1 - 2 * y1 / H, 2 * x1 / W - 1, 1 - 2 * y0 / H);
    gl::Uniform4f(program_.uniform("u_uv"), x0 / float(w_), 1 - y1 / float(h_), x1 / float(w_), 1 - y0 / float(h_));
    gl::Uniform1i(program_.uniform("u_texture"), 0);
    gl::ActiveTexture(GL_TEXTURE0);
    gl::BindTexture(GL_TEXTURE_2D, tex_);
    gl::BindVertexArray(vao_);
    gl::DrawArrays(GL_TRIANGLE_STRIP, 0, 4);
    gl::BindVertexArray(0);
    gl::BindTexture(GL_TEXTURE_2D, 0);
    gl::UseProgram(0);
    gl::Disable(GL_BLEND);
}

}  // namespace hopperapp
