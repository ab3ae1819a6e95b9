#include "render/shader.h"

#include "render/gl.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <vector>

#ifndef HOPPER_SHADER_DIR
#define HOPPER_SHADER_DIR "shaders"
#endif

namespace hopperapp {

std::string shader_dir() {
    if (const char* env = std::getenv("HOPPER_SHADER_DIR"); env && *env) return env;
    return HOPPER_SHADER_DIR;
}

namespace {

std::string read_text(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in)
        throw std::runtime_error("cannot read shader " + path +
                                 " (set HOPPER_SHADER_DIR to the directory holding the .vert/.frag files)");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

GLuint compile(GLenum kind, const std::string& path, const std::string& defines) {
    std::string src = read_text(path);
    if (!defines.empty()) {
        const auto eol = src.find('\n');
        src.insert(eol == std::string::npos ? src.size() : eol + 1, defines);
    }
    const GLuint s = gl::CreateShader(kind);
    const char* p = src.c_str();
    gl::ShaderSource(s, 1, &p, nullptr);
    gl::CompileShader(s);
    GLint ok = 0;
    gl::GetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        GLint len = 0;
        gl::GetShaderiv(s, GL_INFO_LOG_LENGTH, &len);
        std::vector<char> log(std::size_t(std::max(len, 1)));
        gl::GetShaderInfoLog(s, GLsizei(log.size()), nullptr, log.data());
        gl::DeleteShader(s);
        throw std::runtime_error("shader " + path + " does not compile: " + std::string(log.data()));
    }
    return s;
}

}  // namespace

ShaderProgram::ShaderProgram(const std::string& name, const std::string& defines) {
    const std::string base = shader_dir() + "/" + name;
    const GLuint vs = compile(GL_VERTEX_SHADER, base + ".vert", defines);
    GLuint fs = 0;
    try {
        fs = compile(GL_FRAGMENT_SHADER, base + ".frag", defines);
    } catch (...) {
        gl::DeleteShader(vs);
        throw;
    }
    id_ = gl::CreateProgram();
    gl::AttachShader(id_, vs);
    gl::AttachShader(id_, fs);
    gl::LinkProgram(id_);
    gl::DeleteShader(vs);
    gl::DeleteShader(fs);
    GLint ok = 0;
    gl::GetProgramiv(id_, GL_LINK_STATUS, &ok);
    if (!ok) {
        GLint len = 0;
        gl::GetProgramiv(id_, GL_INFO_LOG_LENGTH, &len);
        std::vector<char> log(std::size_t(std::max(len, 1)));
        gl::GetProgramInfoLog(id_, GLsizei(log.size()), nullptr, log.data());
        gl::DeleteProgram(id_);
        id_ = 0;
        throw std::runtime_error("shader program " + base + " does not link: " + std::string(log.data()));
    }
}

ShaderProgram::~ShaderProgram() {
    if (id_) gl::DeleteProgram(id_);
}

ShaderProgram& ShaderProgram::operator=(ShaderProgram&& o) noexcept {
    if (this != &o) {
        if (id_) gl::DeleteProgram(id_);
        id_ = o.id_;
        o.id_ = 0;
    }
    return *this;
}

void ShaderProgram::use() const { gl::UseProgram(id_); }

int ShaderProgram::uniform(const char* name) const { return gl::GetUniformLocation(id_, name); }

}  // namespace hopperapp
