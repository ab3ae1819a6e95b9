// GlContext on an OSMesa off-screen buffer: Mesa's llvmpipe, an OpenGL 4.5 core context
// (asked for as 3.3 core) with a 24-bit depth buffer, no display needed.
#pragma once

#include "render/gl_context.h"

#include <memory>
#include <string>

namespace hopperapp {

class OsMesaContext final : public GlContext {
public:
    /// Creates the context and its RGBA buffer. Throws std::runtime_error with the reason.
    OsMesaContext(int width, int height);
    ~OsMesaContext() override;
    OsMesaContext(const OsMesaContext&) = delete;
    OsMesaContext& operator=(const OsMesaContext&) = delete;

    bool make_current() override;
    Size size() const override { return {width_, height_}; }
    void* proc_address(const char* name) const override;
    bool read_rgb(std::vector<std::uint8_t>& rgb) override;

    /// Creates the context, makes it current and loads the GL entry points (gl::load).
    /// Throws std::runtime_error with the reason.
    static std::unique_ptr<OsMesaContext> create_current(int width, int height);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    int width_ = 0, height_ = 0;
};

}  // namespace hopperapp
