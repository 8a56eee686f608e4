// KHR_debug output collected per context and turned into GlError at the next check.
#include <mutex>
#include <string>

#include "gl/errors.h"
#include "gl/loader.h"

namespace hvr::gl {

namespace {
std::mutex messages_mutex;
std::string messages;  // errors reported since the last check

void APIENTRY on_debug_message(GLenum /*source*/, GLenum type, GLuint /*id*/, GLenum severity, GLsizei length,
                                 const GLchar* message, const void* /*user*/) {
  if (type != GL_DEBUG_TYPE_ERROR && severity != GL_DEBUG_SEVERITY_HIGH) return;
  std::lock_guard lock(messages_mutex);
  if (!messages.empty()) messages += "; ";
  messages.append(message, length > 0 ? static_cast<std::size_t>(length) : std::char_traits<char>::length(message));
}

std::string error_name(GLenum e) {
  switch (e) {
    case GL_INVALID_ENUM: return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE: return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION: return "GL_INVALID_OPERATION";
    case GL_INVALID_FRAMEBUFFER_OPERATION: return "GL_INVALID_FRAMEBUFFER_OPERATION";
    case GL_OUT_OF_MEMORY: return "GL_OUT_OF_MEMORY";
    default: return "GL error " + std::to_string(e);
  }
}
}  // namespace

void install_debug_output() {
  glEnable(GL_DEBUG_OUTPUT);
  glEnable(GL_DEBUG_OUTPUT_SYNCHRONOUS);
  glDebugMessageCallback(on_debug_message, nullptr);
  glDebugMessageControl(GL_DONT_CARE, GL_DONT_CARE, GL_DONT_CARE, 0, nullptr, GL_TRUE);
}

void check(const std::string& operation) {
  // The error flags say that something failed; the debug log says what.
  std::string codes;
  for (GLenum e = glGetError(); e != GL_NO_ERROR; e = glGetError()) codes += (codes.empty() ? "" : ", ") + error_name(e);
  std::string log;
  {
    std::lock_guard lock(messages_mutex);
    log.swap(messages);
  }
  if (codes.empty() && log.empty()) return;
  throw GlError(operation + ": " + (codes.empty() ? std::string() : codes) +
                (log.empty() ? "" : (codes.empty() ? "" : " (") + log + (codes.empty() ? "" : ")")));
}

}  // namespace hvr::gl
