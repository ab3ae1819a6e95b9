// GLSL programs loaded at run time from the shader directory: $HOPPER_SHADER_DIR if set,
// else the source tree's shaders/ (the compile definition HOPPER_SHADER_DIR).
#pragma once

#include <string>

namespace hopperapp {

/// The directory the shaders are read from.
std::string shader_dir();

/// A linked program from <dir>/<name>.vert and <dir>/<name>.frag (needs a current context).
/// Throws std::runtime_error naming the file and the compiler's log.
class ShaderProgram {
public:
    ShaderProgram() = default;
    /// `defines` go after the #version line, e.g. "#define FAST_DEPTH\n".
    explicit ShaderProgram(const std::string& name, const std::string& defines = "");
    ~ShaderProgram();
    ShaderProgram(const ShaderProgram&) = delete;
    ShaderProgram& operator=(const ShaderProgram&) = delete;
    ShaderProgram(ShaderProgram&& o) noexcept : id_(o.id_) { o.id_ = 0; }
    ShaderProgram& operator=(ShaderProgram&& o) noexcept;

    unsigned id() const { return id_; }
    void use() const;
    int uniform(const char* name) const;

private:
    unsigned id_ = 0;
};

}  // namespace hopperapp
