#include "render/osmesa_context.h"

#include "render/gl.h"

#include <GL/osmesa.h>

#include <stdexcept>
#include <vector>

namespace hopperapp {

struct OsMesaContext::Impl {
    OSMesaContext ctx = nullptr;
    std::vector<std::uint8_t> buffer;  // RGBA, rows bottom-up (OSMesa's default)
};

OsMesaContext::OsMesaContext(int width, int height) : impl_(std::make_unique<Impl>()), width_(width), height_(height) {
    if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
        throw std::runtime_error("OSMesa: bad framebuffer size " + std::to_string(width) + "x" + std::to_string(height));
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           24,
                           OSMESA_STENCIL_BITS,
                           0,
                           OSMESA_ACCUM_BITS,
                           0,
                           OSMESA_PROFILE,
                           OSMESA_CORE_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           3,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           3,
                           0};
    impl_->ctx = OSMesaCreateContextAttribs(attribs, nullptr);
    if (!impl_->ctx) throw std::runtime_error("OSMesa: cannot create an OpenGL 3.3 core context (OSMesaCreateContextAttribs failed)");
    impl_->buffer.assign(std::size_t(width) * std::size_t(height) * 4, 0);
}

OsMesaContext::~OsMesaContext() {
    if (impl_ && impl_->ctx) OSMesaDestroyContext(impl_->ctx);
}

bool OsMesaContext::make_current() {
    return OSMesaMakeCurrent(impl_->ctx, impl_->buffer.data(), GL_UNSIGNED_BYTE, width_, height_) == GL_TRUE;
}

void* OsMesaContext::proc_address(const char* name) const {
    return reinterpret_cast<void*>(OSMesaGetProcAddress(name));
}

bool OsMesaContext::read_rgb(std::vector<std::uint8_t>& rgb) {
    if (!gl::loaded()) return false;
    gl::Finish();
    const std::size_t w = std::size_t(width_), h = std::size_t(height_);
    rgb.resize(w * h * 3);
    const std::uint8_t* src = impl_->buffer.data();
    for (std::size_t row = 0; row < h; ++row) {
        const std::uint8_t* s = src + (h - 1 - row) * w * 4;  // bottom-up -> top-down
        std::uint8_t* d = rgb.data() + row * w * 3;
        for (std::size_t x = 0; x < w; ++x) {
            d[3 * x + 0] = s[4 * x + 0];
            d[3 * x + 1] = s[4 * x + 1];
            d[3 * x + 2] = s[4 * x + 2];
        }
    }
    return true;
}

std::unique_ptr<OsMesaContext> OsMesaContext::create_current(int width, int height) {
    auto ctx = std::make_unique<OsMesaContext>(width, height);
    if (!ctx->make_current()) throw std::runtime_error("OSMesa: cannot make the context current (OSMesaMakeCurrent failed)");
    std::string err;
    const auto loader = +[](const char* name) -> void* { return reinterpret_cast<void*>(OSMesaGetProcAddress(name)); };
    if (!gl::load(loader, err)) throw std::runtime_error("OSMesa: " + err);
    return ctx;
}

}  // namespace hopperapp
