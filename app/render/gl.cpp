#include "render/gl.h"

namespace hopperapp::gl {

#define HOPPER_GL_DEFINE(type, name) type name = nullptr;
HOPPER_GL_FUNCTIONS(HOPPER_GL_DEFINE)
#undef HOPPER_GL_DEFINE

namespace {
bool g_loaded = false;
}

bool load(ProcLoader loader, std::string& error) {
    g_loaded = false;
    if (!loader) {
        error = "no GL entry-point loader";
        return false;
    }
#define HOPPER_GL_LOAD(type, name)                                          \
    name = reinterpret_cast<type>(loader("gl" #name));                      \
    if (!name) {                                                            \
        error = "the OpenGL context has no entry point gl" #name;           \
        return false;                                                       \
    }
    HOPPER_GL_FUNCTIONS(HOPPER_GL_LOAD)
#undef HOPPER_GL_LOAD
    g_loaded = true;
    return true;
}

bool loaded() { return g_loaded; }

}  // namespace hopperapp::gl
