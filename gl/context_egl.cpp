// EGL context without any window system: the device platform (EGL_EXT_platform_device; on Mesa
// this includes the software device, EGL_MESA_device_software), hardware devices first, then
// Mesa's surfaceless platform. Surfaceless contexts render into framebuffer objects.
#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "gl/context_backends.h"
#include "gl/errors.h"
#include "gl/loader.h"

namespace hvr::gl {

namespace {

void* get_proc(const char* name) { return reinterpret_cast<void*>(eglGetProcAddress(name)); }

bool has_extension(const char* list, const char* name) {
  if (list == nullptr) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = std::strstr(list, name); p != nullptr; p = std::strstr(p + 1, name))
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  return false;
}

class EglContext final : public Context {
 public:
  EglContext(EGLDisplay display, EGLContext context, std::string backend) : display_(display), context_(context) {
    bind();
    load_and_describe(&get_proc);
    info_.backend = std::move(backend);
  }
  // The context is destroyed; the display is not terminated. EGL displays are process-wide (a
  // library beside hvr may share this one), and eglTerminate makes Mesa unload its driver, after
  // which LeakSanitizer reads the driver's still-referenced allocations as leaks.
  ~EglContext() override {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    eglDestroyContext(display_, context_);
  }
  void bind() override {
    if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_))
      throw GlError("egl: eglMakeCurrent failed (error 0x" + std::to_string(eglGetError()) + ")");
  }

 private:
  EGLDisplay display_;
  EGLContext context_;
};

// A 4.5 (else 3.3) core context on an initialised display, or EGL_NO_CONTEXT.
EGLContext create_on(EGLDisplay display, std::string& why) {
  if (!eglBindAPI(EGL_OPENGL_API)) {
    why = "no desktop OpenGL API";
    return EGL_NO_CONTEXT;
  }
  const EGLint config_attribs[] = {EGL_SURFACE_TYPE, EGL_PBUFFER_BIT, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint count = 0;
  if (!eglChooseConfig(display, config_attribs, &config, 1, &count) || count == 0) {
    const EGLint any[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE, 0, EGL_NONE};
    if (!eglChooseConfig(display, any, &config, 1, &count) || count == 0) {
      why = "no OpenGL config";
      return EGL_NO_CONTEXT;
    }
  }
  for (const auto& [major, minor] : {std::pair{4, 5}, std::pair{3, 3}}) {
    const EGLint attribs[] = {EGL_CONTEXT_MAJOR_VERSION, major, EGL_CONTEXT_MINOR_VERSION, minor,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    EGLContext context = eglCreateContext(display, config, EGL_NO_CONTEXT, attribs);
    if (context != EGL_NO_CONTEXT) return context;
  }
  why = "no OpenGL 4.5 or 3.3 core context";
  return EGL_NO_CONTEXT;
}

}  // namespace

std::unique_ptr<Context> create_egl_context(std::string& why) {
  const char* client = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  auto get_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(eglGetProcAddress("eglGetPlatformDisplayEXT"));
  auto query_devices = reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  auto query_device_string = reinterpret_cast<PFNEGLQUERYDEVICESTRINGEXTPROC>(eglGetProcAddress("eglQueryDeviceStringEXT"));
  if (get_display == nullptr) {
    why = "EGL has no eglGetPlatformDisplayEXT";
    return nullptr;
  }
  struct Candidate {
    EGLDisplay display;
    std::string name;
  };
  std::vector<Candidate> candidates, software;
  if (query_devices != nullptr && has_extension(client, "EGL_EXT_platform_device")) {
    EGLDeviceEXT devices[16];
    EGLint n = 0;
    if (query_devices(16, devices, &n)) {
      for (EGLint i = 0; i < n; ++i) {
        const char* ext = query_device_string ? query_device_string(devices[i], EGL_EXTENSIONS) : nullptr;
        EGLDisplay d = get_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
        if (d == EGL_NO_DISPLAY) continue;
        const bool is_software = has_extension(ext, "EGL_MESA_device_software");
        (is_software ? software : candidates)
            .push_back({d, "egl device " + std::to_string(i) + (is_software ? " (software)" : "")});
      }
    }
  }
  candidates.insert(candidates.end(), software.begin(), software.end());  // hardware first
  if (has_extension(client, "EGL_MESA_platform_surfaceless")) {
    EGLDisplay d = get_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (d != EGL_NO_DISPLAY) candidates.push_back({d, "egl surfaceless"});
  }
  std::string reasons;
  for (const auto& c : candidates) {
    EGLint major = 0, minor = 0;
    if (!eglInitialize(c.display, &major, &minor)) {
      reasons += (reasons.empty() ? "" : "; ") + c.name + ": eglInitialize failed";
      continue;
    }
    std::string reason;
    EGLContext context = create_on(c.display, reason);
    if (context != EGL_NO_CONTEXT) return std::make_unique<EglContext>(c.display, context, c.name);
    reasons += (reasons.empty() ? "" : "; ") + c.name + ": " + reason;
    eglTerminate(c.display);
  }
  why = candidates.empty() ? "no EGL device or surfaceless platform" : reasons;
  return nullptr;
}

}  // namespace hvr::gl
