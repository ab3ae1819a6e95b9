// Where the render layer draws: a current OpenGL 3.3 core context with a default framebuffer
// of a known size. Kept tiny and free of GL headers so that the OSMesa buffer (headless, now)
// and a GLFW window (the GUI, later) can both stand behind it.
#pragma once

#include <cstdint>
#include <vector>

namespace hopperapp {

class GlContext {
public:
    struct Size {
        int width = 0;
        int height = 0;
    };

    virtual ~GlContext() = default;

    /// Makes the context current on the calling thread. Returns false on failure.
    virtual bool make_current() = 0;
    /// Size of the default framebuffer in pixels.
    virtual Size size() const = 0;
    /// Address of a GL entry point ("glGenBuffers"), or null: what gl::load() needs.
    virtual void* proc_address(const char* name) const = 0;
    /// Finishes rendering and copies the default framebuffer out as 8-bit RGB, rows top-down
    /// (the order of image files and of ffmpeg's rawvideo input). Returns false on failure.
    virtual bool read_rgb(std::vector<std::uint8_t>& rgb) = 0;
};

}  // namespace hopperapp
