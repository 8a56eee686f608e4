// Headless OpenGL contexts: EGL (device platform, including Mesa's software device, or the
// surfaceless platform) and OSMesa (loaded at run time: Mesa 25.1 removed it). No X server.
#pragma once

#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace hvr::gl {

enum class ContextKind { kAuto, kEgl, kOsmesa };

// Parses "auto" | "egl" | "osmesa"; throws InputError naming `what` otherwise.
ContextKind parse_context_kind(std::string_view text, std::string_view what = "--gl");

struct ContextInfo {
  std::string backend;             // "egl (device 0)", "osmesa", ...
  std::string vendor, renderer, version;
  int max_3d_texture_size = 0, max_texture_size = 0, max_texture_units = 0;
};

class Context {
 public:
  virtual ~Context();
  // Makes this context current on the calling thread and points the loader's functions at it
  // (OSMesa and EGL resolve the same names to different entry points).
  void make_current();
  const ContextInfo& info() const { return info_; }

 protected:
  virtual void bind() = 0;                                  // the backend's MakeCurrent
  void load_and_describe(void* (*get_proc)(const char*));  // once, after the first bind
  ContextInfo info_;

 private:
  void* (*get_proc_)(const char*) = nullptr;
};

// A context of the kind asked for (auto: EGL, then OSMesa), OpenGL 4.5 core or at least 3.3.
// Throws GlError saying what each backend answered when none gives a context.
std::unique_ptr<Context> create_context(ContextKind kind);

// The process-wide context of a kind, created on first use and kept until exit, so that
// renderers can share textures and the driver is initialised once.
std::shared_ptr<Context> shared_context(ContextKind kind);

// Makes the next make_current() reload the loader's entry points (after something replaced them).
void forget_loaded_functions();

// Each backend this machine offers, or why it does not (for `hvr info --gl`).
std::vector<std::string> describe_backends();

}  // namespace hvr::gl
