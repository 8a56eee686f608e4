// A glad-style OpenGL loader of our own: one X-macro list of the functions hvr uses, typed by the
// Khronos glcorearb.h prototypes, resolved at run time through the current context's
// GetProcAddress. The same binary serves OSMesa and EGL.
#pragma once

#include <GL/glcorearb.h>

#include <string>

// X(return-type-less name, PFN type). Add a function here before using it.
#define HVR_GL_FUNCTIONS(X)                                                  \
  X(glGetString, PFNGLGETSTRINGPROC)                                         \
  X(glGetStringi, PFNGLGETSTRINGIPROC)                                       \
  X(glGetIntegerv, PFNGLGETINTEGERVPROC)                                     \
  X(glGetError, PFNGLGETERRORPROC)                                           \
  X(glEnable, PFNGLENABLEPROC)                                               \
  X(glDisable, PFNGLDISABLEPROC)                                             \
  X(glIsEnabled, PFNGLISENABLEDPROC)                                         \
  X(glBlendFunc, PFNGLBLENDFUNCPROC)                                         \
  X(glBlendEquation, PFNGLBLENDEQUATIONPROC)                                 \
  X(glClipControl, PFNGLCLIPCONTROLPROC)                                     \
  X(glIsTexture, PFNGLISTEXTUREPROC)                                         \
  X(glIsBuffer, PFNGLISBUFFERPROC)                                           \
  X(glIsFramebuffer, PFNGLISFRAMEBUFFERPROC)                                 \
  X(glIsRenderbuffer, PFNGLISRENDERBUFFERPROC)                               \
  X(glIsVertexArray, PFNGLISVERTEXARRAYPROC)                                 \
  X(glIsProgram, PFNGLISPROGRAMPROC)                                         \
  X(glIsQuery, PFNGLISQUERYPROC)                                             \
  X(glClearColor, PFNGLCLEARCOLORPROC)                                       \
  X(glDepthFunc, PFNGLDEPTHFUNCPROC)                                         \
  X(glDepthMask, PFNGLDEPTHMASKPROC)                                         \
  X(glClearDepth, PFNGLCLEARDEPTHPROC)                                       \
  X(glColorMask, PFNGLCOLORMASKPROC)                                         \
  X(glClear, PFNGLCLEARPROC)                                                 \
  X(glViewport, PFNGLVIEWPORTPROC)                                           \
  X(glReadPixels, PFNGLREADPIXELSPROC)                                       \
  X(glPixelStorei, PFNGLPIXELSTOREIPROC)                                     \
  X(glFinish, PFNGLFINISHPROC)                                               \
  X(glGenTextures, PFNGLGENTEXTURESPROC)                                     \
  X(glDeleteTextures, PFNGLDELETETEXTURESPROC)                               \
  X(glBindTexture, PFNGLBINDTEXTUREPROC)                                     \
  X(glActiveTexture, PFNGLACTIVETEXTUREPROC)                                 \
  X(glTexImage2D, PFNGLTEXIMAGE2DPROC)                                       \
  X(glTexImage3D, PFNGLTEXIMAGE3DPROC)                                       \
  X(glTexParameteri, PFNGLTEXPARAMETERIPROC)                                 \
  X(glGenBuffers, PFNGLGENBUFFERSPROC)                                       \
  X(glDeleteBuffers, PFNGLDELETEBUFFERSPROC)                                 \
  X(glBindBuffer, PFNGLBINDBUFFERPROC)                                       \
  X(glBufferData, PFNGLBUFFERDATAPROC)                                       \
  X(glGenVertexArrays, PFNGLGENVERTEXARRAYSPROC)                             \
  X(glDeleteVertexArrays, PFNGLDELETEVERTEXARRAYSPROC)                       \
  X(glBindVertexArray, PFNGLBINDVERTEXARRAYPROC)                             \
  X(glEnableVertexAttribArray, PFNGLENABLEVERTEXATTRIBARRAYPROC)             \
  X(glVertexAttribPointer, PFNGLVERTEXATTRIBPOINTERPROC)                     \
  X(glDrawArrays, PFNGLDRAWARRAYSPROC)                                       \
  X(glGenFramebuffers, PFNGLGENFRAMEBUFFERSPROC)                             \
  X(glDeleteFramebuffers, PFNGLDELETEFRAMEBUFFERSPROC)                       \
  X(glBindFramebuffer, PFNGLBINDFRAMEBUFFERPROC)                             \
  X(glFramebufferTexture2D, PFNGLFRAMEBUFFERTEXTURE2DPROC)                   \
  X(glFramebufferRenderbuffer, PFNGLFRAMEBUFFERRENDERBUFFERPROC)             \
  X(glCheckFramebufferStatus, PFNGLCHECKFRAMEBUFFERSTATUSPROC)               \
  X(glGenRenderbuffers, PFNGLGENRENDERBUFFERSPROC)                           \
  X(glDeleteRenderbuffers, PFNGLDELETERENDERBUFFERSPROC)                     \
  X(glBindRenderbuffer, PFNGLBINDRENDERBUFFERPROC)                           \
  X(glRenderbufferStorage, PFNGLRENDERBUFFERSTORAGEPROC)                     \
  X(glDrawBuffers, PFNGLDRAWBUFFERSPROC)                                     \
  X(glReadBuffer, PFNGLREADBUFFERPROC)                                       \
  X(glCreateShader, PFNGLCREATESHADERPROC)                                   \
  X(glDeleteShader, PFNGLDELETESHADERPROC)                                   \
  X(glShaderSource, PFNGLSHADERSOURCEPROC)                                   \
  X(glCompileShader, PFNGLCOMPILESHADERPROC)                                 \
  X(glGetShaderiv, PFNGLGETSHADERIVPROC)                                     \
  X(glGetShaderInfoLog, PFNGLGETSHADERINFOLOGPROC)                           \
  X(glCreateProgram, PFNGLCREATEPROGRAMPROC)                                 \
  X(glDeleteProgram, PFNGLDELETEPROGRAMPROC)                                 \
  X(glAttachShader, PFNGLATTACHSHADERPROC)                                   \
  X(glLinkProgram, PFNGLLINKPROGRAMPROC)                                     \
  X(glGetProgramiv, PFNGLGETPROGRAMIVPROC)                                   \
  X(glGetProgramInfoLog, PFNGLGETPROGRAMINFOLOGPROC)                         \
  X(glUseProgram, PFNGLUSEPROGRAMPROC)                                       \
  X(glGetUniformLocation, PFNGLGETUNIFORMLOCATIONPROC)                       \
  X(glUniform1i, PFNGLUNIFORM1IPROC)                                         \
  X(glUniform1f, PFNGLUNIFORM1FPROC)                                         \
  X(glUniform1fv, PFNGLUNIFORM1FVPROC)                                       \
  X(glUniform3f, PFNGLUNIFORM3FPROC)                                         \
  X(glUniform4f, PFNGLUNIFORM4FPROC)                                         \
  X(glUniformMatrix4fv, PFNGLUNIFORMMATRIX4FVPROC)                           \
  X(glDebugMessageCallback, PFNGLDEBUGMESSAGECALLBACKPROC)                   \
  X(glDebugMessageControl, PFNGLDEBUGMESSAGECONTROLPROC)                     \
  X(glGenQueries, PFNGLGENQUERIESPROC)                                       \
  X(glDeleteQueries, PFNGLDELETEQUERIESPROC)                                 \
  X(glBeginQuery, PFNGLBEGINQUERYPROC)                                       \
  X(glEndQuery, PFNGLENDQUERYPROC)                                           \
  X(glGetQueryObjectui64v, PFNGLGETQUERYOBJECTUI64VPROC)                     \
  X(glStencilFunc, PFNGLSTENCILFUNCPROC)                                     \
  X(glStencilOp, PFNGLSTENCILOPPROC)                                         \
  X(glStencilMask, PFNGLSTENCILMASKPROC)                                     \
  X(glCullFace, PFNGLCULLFACEPROC)                                           \
  X(glDrawElements, PFNGLDRAWELEMENTSPROC)                                   \
  X(glClearBufferfv, PFNGLCLEARBUFFERFVPROC)                                 \
  X(glClearBufferfi, PFNGLCLEARBUFFERFIPROC)                                 \
  X(glClearBufferiv, PFNGLCLEARBUFFERIVPROC)                                 \
  X(glScissor, PFNGLSCISSORPROC)                                             \
  X(glGetFramebufferAttachmentParameteriv, PFNGLGETFRAMEBUFFERATTACHMENTPARAMETERIVPROC)

namespace hvr::gl {

// The entry points, hvr_ prefixed; the macros below give them their GL names in hvr's code.
#define HVR_GL_DECLARE(name, type) extern type hvr_##name;
HVR_GL_FUNCTIONS(HVR_GL_DECLARE)
#undef HVR_GL_DECLARE

using GetProcAddress = void* (*)(const char* name);

// Resolves every function in the list for the current context. Throws GlError naming the first
// function the driver does not provide.
void load_functions(GetProcAddress get_proc, const std::string& context_name);

}  // namespace hvr::gl

#define glGetString ::hvr::gl::hvr_glGetString
#define glGetStringi ::hvr::gl::hvr_glGetStringi
#define glGetIntegerv ::hvr::gl::hvr_glGetIntegerv
#define glGetError ::hvr::gl::hvr_glGetError
#define glEnable ::hvr::gl::hvr_glEnable
#define glDisable ::hvr::gl::hvr_glDisable
#define glIsEnabled ::hvr::gl::hvr_glIsEnabled
#define glBlendFunc ::hvr::gl::hvr_glBlendFunc
#define glBlendEquation ::hvr::gl::hvr_glBlendEquation
#define glClearColor ::hvr::gl::hvr_glClearColor
#define glIsTexture ::hvr::gl::hvr_glIsTexture
#define glIsBuffer ::hvr::gl::hvr_glIsBuffer
#define glIsFramebuffer ::hvr::gl::hvr_glIsFramebuffer
#define glIsRenderbuffer ::hvr::gl::hvr_glIsRenderbuffer
#define glIsVertexArray ::hvr::gl::hvr_glIsVertexArray
#define glIsProgram ::hvr::gl::hvr_glIsProgram
#define glIsQuery ::hvr::gl::hvr_glIsQuery
#define glClipControl ::hvr::gl::hvr_glClipControl
#define glDepthFunc ::hvr::gl::hvr_glDepthFunc
#define glDepthMask ::hvr::gl::hvr_glDepthMask
#define glClearDepth ::hvr::gl::hvr_glClearDepth
#define glColorMask ::hvr::gl::hvr_glColorMask
#define glClear ::hvr::gl::hvr_glClear
#define glViewport ::hvr::gl::hvr_glViewport
#define glReadPixels ::hvr::gl::hvr_glReadPixels
#define glPixelStorei ::hvr::gl::hvr_glPixelStorei
#define glFinish ::hvr::gl::hvr_glFinish
#define glGenTextures ::hvr::gl::hvr_glGenTextures
#define glDeleteTextures ::hvr::gl::hvr_glDeleteTextures
#define glBindTexture ::hvr::gl::hvr_glBindTexture
#define glActiveTexture ::hvr::gl::hvr_glActiveTexture
#define glTexImage2D ::hvr::gl::hvr_glTexImage2D
#define glTexImage3D ::hvr::gl::hvr_glTexImage3D
#define glTexParameteri ::hvr::gl::hvr_glTexParameteri
#define glGenBuffers ::hvr::gl::hvr_glGenBuffers
#define glDeleteBuffers ::hvr::gl::hvr_glDeleteBuffers
#define glBindBuffer ::hvr::gl::hvr_glBindBuffer
#define glBufferData ::hvr::gl::hvr_glBufferData
#define glGenVertexArrays ::hvr::gl::hvr_glGenVertexArrays
#define glDeleteVertexArrays ::hvr::gl::hvr_glDeleteVertexArrays
#define glBindVertexArray ::hvr::gl::hvr_glBindVertexArray
#define glEnableVertexAttribArray ::hvr::gl::hvr_glEnableVertexAttribArray
#define glVertexAttribPointer ::hvr::gl::hvr_glVertexAttribPointer
#define glDrawArrays ::hvr::gl::hvr_glDrawArrays
#define glGenFramebuffers ::hvr::gl::hvr_glGenFramebuffers
#define glDeleteFramebuffers ::hvr::gl::hvr_glDeleteFramebuffers
#define glBindFramebuffer ::hvr::gl::hvr_glBindFramebuffer
#define glFramebufferTexture2D ::hvr::gl::hvr_glFramebufferTexture2D
#define glFramebufferRenderbuffer ::hvr::gl::hvr_glFramebufferRenderbuffer
#define glCheckFramebufferStatus ::hvr::gl::hvr_glCheckFramebufferStatus
#define glGenRenderbuffers ::hvr::gl::hvr_glGenRenderbuffers
#define glDeleteRenderbuffers ::hvr::gl::hvr_glDeleteRenderbuffers
#define glBindRenderbuffer ::hvr::gl::hvr_glBindRenderbuffer
#define glRenderbufferStorage ::hvr::gl::hvr_glRenderbufferStorage
#define glDrawBuffers ::hvr::gl::hvr_glDrawBuffers
#define glReadBuffer ::hvr::gl::hvr_glReadBuffer
#define glCreateShader ::hvr::gl::hvr_glCreateShader
#define glDeleteShader ::hvr::gl::hvr_glDeleteShader
#define glShaderSource ::hvr::gl::hvr_glShaderSource
#define glCompileShader ::hvr::gl::hvr_glCompileShader
#define glGetShaderiv ::hvr::gl::hvr_glGetShaderiv
#define glGetShaderInfoLog ::hvr::gl::hvr_glGetShaderInfoLog
#define glCreateProgram ::hvr::gl::hvr_glCreateProgram
#define glDeleteProgram ::hvr::gl::hvr_glDeleteProgram
#define glAttachShader ::hvr::gl::hvr_glAttachShader
#define glLinkProgram ::hvr::gl::hvr_glLinkProgram
#define glGetProgramiv ::hvr::gl::hvr_glGetProgramiv
#define glGetProgramInfoLog ::hvr::gl::hvr_glGetProgramInfoLog
#define glUseProgram ::hvr::gl::hvr_glUseProgram
#define glGetUniformLocation ::hvr::gl::hvr_glGetUniformLocation
#define glUniform1i ::hvr::gl::hvr_glUniform1i
#define glUniform1f ::hvr::gl::hvr_glUniform1f
#define glUniform1fv ::hvr::gl::hvr_glUniform1fv
#define glUniform3f ::hvr::gl::hvr_glUniform3f
#define glUniform4f ::hvr::gl::hvr_glUniform4f
#define glUniformMatrix4fv ::hvr::gl::hvr_glUniformMatrix4fv
#define glDebugMessageCallback ::hvr::gl::hvr_glDebugMessageCallback
#define glDebugMessageControl ::hvr::gl::hvr_glDebugMessageControl
#define glGenQueries ::hvr::gl::hvr_glGenQueries
#define glDeleteQueries ::hvr::gl::hvr_glDeleteQueries
#define glBeginQuery ::hvr::gl::hvr_glBeginQuery
#define glEndQuery ::hvr::gl::hvr_glEndQuery
#define glGetQueryObjectui64v ::hvr::gl::hvr_glGetQueryObjectui64v
#define glStencilFunc ::hvr::gl::hvr_glStencilFunc
#define glStencilOp ::hvr::gl::hvr_glStencilOp
#define glStencilMask ::hvr::gl::hvr_glStencilMask
#define glCullFace ::hvr::gl::hvr_glCullFace
#define glDrawElements ::hvr::gl::hvr_glDrawElements
#define glClearBufferfv ::hvr::gl::hvr_glClearBufferfv
#define glClearBufferfi ::hvr::gl::hvr_glClearBufferfi
#define glClearBufferiv ::hvr::gl::hvr_glClearBufferiv
#define glScissor ::hvr::gl::hvr_glScissor
#define glGetFramebufferAttachmentParameteriv ::hvr::gl::hvr_glGetFramebufferAttachmentParameteriv
