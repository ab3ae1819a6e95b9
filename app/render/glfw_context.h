// GlContext on a GLFW window: an OpenGL 3.3 core context for the GUI, the same render layer as
// the OSMesa buffer. Needs a display (an X server, or Xvfb).
#pragma once

#include "render/gl_context.h"

#include <memory>
#include <string>

struct GLFWwindow;

namespace hopperapp {

class GlfwContext final : public GlContext {
public:
    /// Opens a window (hidden when `visible` is false). Throws std::runtime_error with the
    /// reason (no display, no OpenGL 3.3 core).
    GlfwContext(int width, int height, const std::string& title, bool visible);
    ~GlfwContext() override;
    GlfwContext(const GlfwContext&) = delete;
    GlfwContext& operator=(const GlfwContext&) = delete;

    bool make_current() override;
    Size size() const override;
    void* proc_address(const char* name) const override;
    bool read_rgb(std::vector<std::uint8_t>& rgb) override;

    GLFWwindow* window() const { return window_; }

    /// Creates the window, makes its context current and loads the GL entry points.
    static std::unique_ptr<GlfwContext> create_current(int width, int height, const std::string& title, bool visible);

private:
    GLFWwindow* window_ = nullptr;
};

}  // namespace hopperapp
