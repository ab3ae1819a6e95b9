#include "render/glfw_context.h"

#include "render/gl.h"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <stdexcept>

namespace hopperapp {

GlfwContext::GlfwContext(int width, int height, const std::string& title, bool visible) {
    if (!glfwInit()) {
        const char* why = nullptr;
        glfwGetError(&why);
        throw std::runtime_error(std::string("GLFW: cannot initialise (no display?): ") + (why ? why : "unknown reason"));
    }
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    glfwWindowHint(GLFW_VISIBLE, visible ? GLFW_TRUE : GLFW_FALSE);
    glfwWindowHint(GLFW_DEPTH_BITS, 24);
    window_ = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
    if (!window_) {
        const char* why = nullptr;
        glfwGetError(&why);
        glfwTerminate();
        throw std::runtime_error(std::string("GLFW: cannot open an OpenGL 3.3 core window: ") + (why ? why : "unknown reason"));
    }
}

GlfwContext::~GlfwContext() {
    if (window_) glfwDestroyWindow(window_);
    glfwTerminate();
}

bool GlfwContext::make_current() {
    glfwMakeContextCurrent(window_);
    return glfwGetCurrentContext() == window_;
}

GlContext::Size GlfwContext::size() const {
    Size s;
    glfwGetFramebufferSize(window_, &s.width, &s.height);
    return s;
}

void* GlfwContext::proc_address(const char* name) const {
    return reinterpret_cast<void*>(glfwGetProcAddress(name));
}

bool GlfwContext::read_rgb(std::vector<std::uint8_t>& rgb) {
    if (!gl::loaded()) return false;
    gl::Finish();
    const Size s = size();
    const std::size_t w = std::size_t(s.width), h = std::size_t(s.height);
    std::vector<std::uint8_t> up(w * h * 3);
    gl::PixelStorei(GL_PACK_ALIGNMENT, 1);
    gl::ReadPixels(0, 0, s.width, s.height, GL_RGB, GL_UNSIGNED_BYTE, up.data());
    rgb.resize(up.size());
    for (std::size_t row = 0; row < h; ++row)  // bottom-up -> top-down
        std::copy(up.begin() + std::ptrdiff_t((h - 1 - row) * w * 3), up.begin() + std::ptrdiff_t((h - row) * w * 3),
                  rgb.begin() + std::ptrdiff_t(row * w * 3));
    return true;
}

std::unique_ptr<GlfwContext> GlfwContext::create_current(int width, int height, const std::string& title, bool visible) {
    auto ctx = std::make_unique<GlfwContext>(width, height, title, visible);
    if (!ctx->make_current()) throw std::runtime_error("GLFW: cannot make the window's context current");
    std::string err;
    const auto loader = +[](const char* name) -> void* { return reinterpret_cast<void*>(glfwGetProcAddress(name)); };
    if (!gl::load(loader, err)) throw std::runtime_error("GLFW: " + err);
    return ctx;
}

}  // namespace hopperapp
