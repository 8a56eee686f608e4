// Context selection (auto: EGL, then OSMesa), description, and the process-wide shared contexts.
#include "gl/context.h"

#include <map>
#include <mutex>

#include "core/errors.h"
#include "gl/context_backends.h"
#include "gl/errors.h"
#include "gl/loader.h"

namespace hvr::gl {

ContextKind parse_context_kind(std::string_view text, std::string_view what) {
  if (text == "auto") return ContextKind::kAuto;
  if (text == "egl") return ContextKind::kEgl;
  if (text == "osmesa") return ContextKind::kOsmesa;
  throw InputError(std::string(what) + ": \"" + std::string(text) + "\" is not one of auto, egl, osmesa");
}

namespace {
thread_local const Context* g_loaded_for = nullptr;  // whose entry points the loader holds
}  // namespace

Context::~Context() {
  if (g_loaded_for == this) g_loaded_for = nullptr;
}

void forget_loaded_functions() { g_loaded_for = nullptr; }

void Context::make_current() {
  bind();
  if (g_loaded_for != this && get_proc_ != nullptr) {
    load_functions(get_proc_, info_.backend);
    g_loaded_for = this;
  }
}

void Context::load_and_describe(void* (*get_proc)(const char*)) {
  get_proc_ = get_proc;
  load_functions(get_proc, "opengl");
  g_loaded_for = this;
  install_debug_output();
  auto str = [](GLenum e) {
    const auto* s = reinterpret_cast<const char*>(glGetString(e));
    return s ? std::string(s) : std::string("?");
  };
  info_.vendor = str(GL_VENDOR);
  info_.renderer = str(GL_RENDERER);
  info_.version = str(GL_VERSION);
  glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &info_.max_3d_texture_size);
  glGetIntegerv(GL_MAX_TEXTURE_SIZE, &info_.max_texture_size);
  glGetIntegerv(GL_MAX_COMBINED_TEXTURE_IMAGE_UNITS, &info_.max_texture_units);
  check("describe context");
}

std::unique_ptr<Context> create_context(ContextKind kind) {
  std::string egl_why, osmesa_why;
  if (kind != ContextKind::kOsmesa)
    if (auto c = create_egl_context(egl_why)) return c;
  if (kind != ContextKind::kEgl)
    if (auto c = create_osmesa_context(osmesa_why)) return c;
  std::string message = "no OpenGL context:";
  if (kind != ContextKind::kOsmesa) message += " egl: " + egl_why + ";";
  if (kind != ContextKind::kEgl) message += " osmesa: " + osmesa_why;
  throw GlError(message);
}

std::shared_ptr<Context> shared_context(ContextKind kind) {
  static std::mutex mutex;
  static std::map<ContextKind, std::shared_ptr<Context>> contexts;
  std::lock_guard lock(mutex);
  auto& c = contexts[kind];
  if (!c) c = create_context(kind);
  c->make_current();
  return c;
}

std::vector<std::string> describe_backends() {
  std::vector<std::string> out;
  for (const auto& [kind, name] : {std::pair{ContextKind::kEgl, "egl"}, std::pair{ContextKind::kOsmesa, "osmesa"}}) {
    try {
      auto c = shared_context(kind);
      const auto& i = c->info();
      out.push_back(std::string(name) + ": " + i.backend + ", " + i.vendor + ", " + i.renderer + ", OpenGL " +
                    i.version + ", max 3D texture " + std::to_string(i.max_3d_texture_size) +
                    ", max 2D texture " + std::to_string(i.max_texture_size) + ", texture units " +
                    std::to_string(i.max_texture_units));
    } catch (const std::exception& e) {
      out.push_back(std::string(name) + ": unavailable (" + e.what() + ")");
    }
  }
  return out;
}

}  // namespace hvr::gl
