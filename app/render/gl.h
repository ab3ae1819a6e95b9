// A tiny OpenGL 3.3 core loader: one function pointer per GL entry point the render layer uses,
// filled from whatever the context provides (OSMesaGetProcAddress now, glfwGetProcAddress
// later). Only the types and constants come from <GL/glcorearb.h>; no GL library is linked.
#pragma once

#include <GL/glcorearb.h>

#include <string>

// X(type, name): every entry point, loaded from "gl" #name.
#define HOPPER_GL_FUNCTIONS(X)                                                                    \
    X(PFNGLGETSTRINGPROC, GetString)                                                              \
    X(PFNGLGETINTEGERVPROC, GetIntegerv)                                                          \
    X(PFNGLGETERRORPROC, GetError)                                                                \
    X(PFNGLVIEWPORTPROC, Viewport)                                                                \
    X(PFNGLSCISSORPROC, Scissor)                                                                  \
    X(PFNGLCLEARCOLORPROC, ClearColor)                                                            \
    X(PFNGLCLEARDEPTHPROC, ClearDepth)                                                            \
    X(PFNGLCLEARPROC, Clear)                                                                      \
    X(PFNGLENABLEPROC, Enable)                                                                    \
    X(PFNGLDISABLEPROC, Disable)                                                                  \
    X(PFNGLISENABLEDPROC, IsEnabled)                                                              \
    X(PFNGLBLENDFUNCSEPARATEPROC, BlendFuncSeparate)                                              \
    X(PFNGLBLENDEQUATIONPROC, BlendEquation)                                                      \
    X(PFNGLDEPTHFUNCPROC, DepthFunc)                                                              \
    X(PFNGLDEPTHMASKPROC, DepthMask)                                                              \
    X(PFNGLCULLFACEPROC, CullFace)                                                                \
    X(PFNGLPIXELSTOREIPROC, PixelStorei)                                                          \
    X(PFNGLREADPIXELSPROC, ReadPixels)                                                            \
    X(PFNGLFINISHPROC, Finish)                                                                    \
    X(PFNGLGENVERTEXARRAYSPROC, GenVertexArrays)                                                  \
    X(PFNGLBINDVERTEXARRAYPROC, BindVertexArray)                                                  \
    X(PFNGLDELETEVERTEXARRAYSPROC, DeleteVertexArrays)                                            \
    X(PFNGLGENBUFFERSPROC, GenBuffers)                                                            \
    X(PFNGLBINDBUFFERPROC, BindBuffer)                                                            \
    X(PFNGLBUFFERDATAPROC, BufferData)                                                            \
    X(PFNGLDELETEBUFFERSPROC, DeleteBuffers)                                                      \
    X(PFNGLVERTEXATTRIBPOINTERPROC, VertexAttribPointer)                                          \
    X(PFNGLENABLEVERTEXATTRIBARRAYPROC, EnableVertexAttribArray)                                  \
    X(PFNGLVERTEXATTRIBDIVISORPROC, VertexAttribDivisor)                                          \
    X(PFNGLDRAWARRAYSPROC, DrawArrays)                                                            \
    X(PFNGLDRAWARRAYSINSTANCEDPROC, DrawArraysInstanced)                                          \
    X(PFNGLDRAWELEMENTSBASEVERTEXPROC, DrawElementsBaseVertex)                                    \
    X(PFNGLCREATESHADERPROC, CreateShader)                                                        \
    X(PFNGLSHADERSOURCEPROC, ShaderSource)                                                        \
    X(PFNGLCOMPILESHADERPROC, CompileShader)                                                      \
    X(PFNGLGETSHADERIVPROC, GetShaderiv)                                                          \
    X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog)                                                \
    X(PFNGLDELETESHADERPROC, DeleteShader)                                                        \
    X(PFNGLCREATEPROGRAMPROC, CreateProgram)                                                      \
    X(PFNGLATTACHSHADERPROC, AttachShader)                                                        \
    X(PFNGLLINKPROGRAMPROC, LinkProgram)                                                          \
    X(PFNGLGETPROGRAMIVPROC, GetProgramiv)                                                        \
    X(PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog)                                              \
    X(PFNGLDELETEPROGRAMPROC, DeleteProgram)                                                      \
    X(PFNGLUSEPROGRAMPROC, UseProgram)                                                            \
    X(PFNGLGETUNIFORMLOCATIONPROC, GetUniformLocation)                                            \
    X(PFNGLUNIFORM1IPROC, Uniform1i)                                                              \
    X(PFNGLUNIFORM1FPROC, Uniform1f)                                                              \
    X(PFNGLUNIFORM3FPROC, Uniform3f)                                                              \
    X(PFNGLUNIFORM4FPROC, Uniform4f)                                                              \
    X(PFNGLUNIFORMMATRIX4FVPROC, UniformMatrix4fv)                                                \
    X(PFNGLGENTEXTURESPROC, GenTextures)                                                          \
    X(PFNGLBINDTEXTUREPROC, BindTexture)                                                          \
    X(PFNGLACTIVETEXTUREPROC, ActiveTexture)                                                      \
    X(PFNGLTEXIMAGE2DPROC, TexImage2D)                                                            \
    X(PFNGLTEXPARAMETERIPROC, TexParameteri)                                                      \
    X(PFNGLDELETETEXTURESPROC, DeleteTextures)                                                    \
    X(PFNGLGENFRAMEBUFFERSPROC, GenFramebuffers)                                                  \
    X(PFNGLBINDFRAMEBUFFERPROC, BindFramebuffer)                                                  \
    X(PFNGLDELETEFRAMEBUFFERSPROC, DeleteFramebuffers)                                            \
    X(PFNGLFRAMEBUFFERRENDERBUFFERPROC, FramebufferRenderbuffer)                                  \
    X(PFNGLFRAMEBUFFERTEXTURE2DPROC, FramebufferTexture2D)                                        \
    X(PFNGLCHECKFRAMEBUFFERSTATUSPROC, CheckFramebufferStatus)                                    \
    X(PFNGLBLITFRAMEBUFFERPROC, BlitFramebuffer)                                                  \
    X(PFNGLGENRENDERBUFFERSPROC, GenRenderbuffers)                                                \
    X(PFNGLBINDRENDERBUFFERPROC, BindRenderbuffer)                                                \
    X(PFNGLRENDERBUFFERSTORAGEMULTISAMPLEPROC, RenderbufferStorageMultisample)                    \
    X(PFNGLDELETERENDERBUFFERSPROC, DeleteRenderbuffers)

namespace hopperapp::gl {

#define HOPPER_GL_DECLARE(type, name) extern type name;
HOPPER_GL_FUNCTIONS(HOPPER_GL_DECLARE)
#undef HOPPER_GL_DECLARE

/// The context's way of finding an entry point ("glGenBuffers" -> address, or null).
using ProcLoader = void* (*)(const char* name);

/// Fills every pointer above for the current context. Returns false and names the first
/// missing entry point in `error`. Call again after making another context current if that
/// context's entry points may differ (OSMesa's do not).
bool load(ProcLoader loader, std::string& error);

/// True after a successful load().
bool loaded();

}  // namespace hopperapp::gl
