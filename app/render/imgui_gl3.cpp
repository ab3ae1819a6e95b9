#include "render/imgui_gl3.h"

#include "render/gl.h"
#include "render/shader.h"

#include <imgui.h>

#include <cstddef>

namespace hopperapp {

struct ImGuiGl3Renderer::Impl {
    ShaderProgram program{"imgui"};
    GLuint vao = 0, vbo = 0, ebo = 0, font = 0;
};

ImGuiGl3Renderer::ImGuiGl3Renderer() : impl_(std::make_unique<Impl>()) {
    auto& m = *impl_;
    gl::GenVertexArrays(1, &m.vao);
    gl::BindVertexArray(m.vao);
    gl::GenBuffers(1, &m.vbo);
    gl::GenBuffers(1, &m.ebo);
    gl::BindBuffer(GL_ARRAY_BUFFER, m.vbo);
    gl::BindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
    gl::EnableVertexAttribArray(0);
    gl::VertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(ImDrawVert), reinterpret_cast<const void*>(offsetof(ImDrawVert, pos)));
    gl::EnableVertexAttribArray(1);
    gl::VertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, sizeof(ImDrawVert), reinterpret_cast<const void*>(offsetof(ImDrawVert, uv)));
    gl::EnableVertexAttribArray(2);
    gl::VertexAttribPointer(2, 4, GL_UNSIGNED_BYTE, GL_TRUE, sizeof(ImDrawVert), reinterpret_cast<const void*>(offsetof(ImDrawVert, col)));
    gl::BindVertexArray(0);

    ImGuiIO& io = ImGui::GetIO();
    unsigned char* pixels = nullptr;
    int w = 0, h = 0;
    io.Fonts->GetTexDataAsRGBA32(&pixels, &w, &h);
    gl::GenTextures(1, &m.font);
    gl::BindTexture(GL_TEXTURE_2D, m.font);
    gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    gl::TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    gl::PixelStorei(GL_UNPACK_ALIGNMENT, 1);
    gl::TexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, w, h, 0, GL_RGBA, GL_UNSIGNED_BYTE, pixels);
    gl::BindTexture(GL_TEXTURE_2D, 0);
    io.Fonts->SetTexID(reinterpret_cast<ImTextureID>(static_cast<std::uintptr_t>(m.font)));
    io.BackendRendererName = "hopperdem_gl3";
    io.BackendFlags |= ImGuiBackendFlags_RendererHasVtxOffset;
}

ImGuiGl3Renderer::~ImGuiGl3Renderer() {
    auto& m = *impl_;
    gl::DeleteTextures(1, &m.font);
    gl::DeleteBuffers(1, &m.vbo);
    gl::DeleteBuffers(1, &m.ebo);
    gl::DeleteVertexArrays(1, &m.vao);
    if (ImGui::GetCurrentContext()) ImGui::GetIO().Fonts->SetTexID(ImTextureID{});
}

void ImGuiGl3Renderer::render(const ImDrawData* dd) {
    if (!dd) return;
    const float fb_w = dd->DisplaySize.x * dd->FramebufferScale.x, fb_h = dd->DisplaySize.y * dd->FramebufferScale.y;
    if (fb_w <= 0 || fb_h <= 0) return;
    auto& m = *impl_;
    gl::Enable(GL_BLEND);
    gl::BlendEquation(GL_FUNC_ADD);
    gl::BlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    gl::Disable(GL_CULL_FACE);
    gl::Disable(GL_DEPTH_TEST);
    gl::Enable(GL_SCISSOR_TEST);
    gl::Viewport(0, 0, GLsizei(fb_w), GLsizei(fb_h));
    const float L = dd->DisplayPos.x, R = dd->DisplayPos.x + dd->DisplaySize.x;
    const float T = dd->DisplayPos.y, B = dd->DisplayPos.y + dd->DisplaySize.y;
    const float proj[16] = {2.0f / (R - L), 0, 0, 0, 0, 2.0f / (T - B), 0, 0, 0, 0, -1, 0,
                            (R + L) / (L - R), (T + B) / (B - T), 0, 1};
    m.program.use();
    gl::Uniform1i(m.program.uniform("u_texture"), 0);
    gl::UniformMatrix4fv(m.program.uniform("u_proj"), 1, GL_FALSE, proj);
    gl::ActiveTexture(GL_TEXTURE0);
    gl::BindVertexArray(m.vao);
    gl::BindBuffer(GL_ARRAY_BUFFER, m.vbo);
    gl::BindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
    const ImVec2 clip_off = dd->DisplayPos, clip_scale = dd->FramebufferScale;
    for (int n = 0; n < dd->CmdListsCount; ++n) {
        const ImDrawList* cl = dd->CmdLists[n];
        gl::BufferData(GL_ARRAY_BUFFER, GLsizeiptr(cl->VtxBuffer.Size) * GLsizeiptr(sizeof(ImDrawVert)), cl->VtxBuffer.Data,
                       GL_STREAM_DRAW);
        gl::BufferData(GL_ELEMENT_ARRAY_BUFFER, GLsizeiptr(cl->IdxBuffer.Size) * GLsizeiptr(sizeof(ImDrawIdx)), cl->IdxBuffer.Data,
                       GL_STREAM_DRAW);
        for (int i = 0; i < cl->CmdBuffer.Size; ++i) {
            const ImDrawCmd& cmd = cl->CmdBuffer[i];
            if (cmd.UserCallback) {
                if (cmd.UserCallback != ImDrawCallback_ResetRenderState) cmd.UserCallback(cl, &cmd);
                continue;
            }
            const float x0 = (cmd.ClipRect.x - clip_off.x) * clip_scale.x, y0 = (cmd.ClipRect.y - clip_off.y) * clip_scale.y;
            const float x1 = (cmd.ClipRect.z - clip_off.x) * clip_scale.x, y1 = (cmd.ClipRect.w - clip_off.y) * clip_scale.y;
            if (x1 <= x0 || y1 <= y0) continue;
            gl::Scissor(GLint(x0), GLint(fb_h - y1), GLsizei(x1 - x0), GLsizei(y1 - y0));
            gl::BindTexture(GL_TEXTURE_2D, GLuint(reinterpret_cast<std::uintptr_t>(cmd.GetTexID())));
            gl::DrawElementsBaseVertex(GL_TRIANGLES, GLsizei(cmd.ElemCount), sizeof(ImDrawIdx) == 2 ? GL_UNSIGNED_SHORT : GL_UNSIGNED_INT,
                                       reinterpret_cast<const void*>(std::uintptr_t(cmd.IdxOffset) * sizeof(ImDrawIdx)),
                                       GLint(cmd.VtxOffset));
        }
    }
    gl::Disable(GL_SCISSOR_TEST);
    gl::Disable(GL_BLEND);
    gl::BindVertexArray(0);
    gl::BindTexture(GL_TEXTURE_2D, 0);
    gl::UseProgram(0);
}

}  // namespace hopperapp
