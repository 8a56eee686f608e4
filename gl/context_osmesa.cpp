// OSMesa context, loaded at run time (dlopen) so the binary builds and runs where Mesa no longer
// ships it (Mesa >= 25.1). The OSMesa constants are written here, from Mesa's GL/osmesa.h, so the
// build needs no OSMesa header either.
#include <dlfcn.h>

#include <memory>
#include <string>

#include "gl/context_backends.h"
#include "gl/errors.h"
#include "gl/loader.h"

namespace hvr::gl {

namespace {

using OSMesaContextHandle = struct osmesa_context*;
using CreateContextAttribs = OSMesaContextHandle (*)(const int* attribs, OSMesaContextHandle share);
using MakeCurrent = unsigned char (*)(OSMesaContextHandle, void* buffer, GLenum type, GLsizei w, GLsizei h);
using DestroyContext = void (*)(OSMesaContextHandle);
using ProcAddress = void* (*)(const char*);

constexpr int kOsmesaFormat = 0x22, kOsmesaDepthBits = 0x30, kOsmesaStencilBits = 0x31,
              kOsmesaAccumBits = 0x32, kOsmesaProfile = 0x33, kOsmesaCoreProfile = 0x34,
              kOsmesaMajor = 0x36, kOsmesaMinor = 0x37;

ProcAddress g_get_proc = nullptr;
void* get_proc(const char* name) { return g_get_proc(name); }

class OsmesaContext final : public Context {
 public:
  OsmesaContext(void* library, OSMesaContextHandle context, MakeCurrent make, DestroyContext destroy)
      : library_(library), context_(context), make_(make), destroy_(destroy) {
    bind();
    load_and_describe(&get_proc);
    info_.backend = "osmesa";
  }
  ~OsmesaContext() override {
    destroy_(context_);
    // The library stays loaded: Mesa keeps thread-local state that outlives the context.
  }
  void bind() override {
    // Rendering goes to framebuffer objects; the 1x1 buffer only satisfies MakeCurrent.
    if (!make_(context_, buffer_, GL_UNSIGNED_BYTE, 1, 1)) throw GlError("osmesa: OSMesaMakeCurrent failed");
  }

 private:
  void* library_;
  OSMesaContextHandle context_;
  MakeCurrent make_;
  DestroyContext destroy_;
  unsigned char buffer_[4] = {};
};

}  // namespace

std::unique_ptr<Context> create_osmesa_context(std::string& why) {
  void* library = nullptr;
  for (const char* name : {"libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"})
    if ((library = dlopen(name, RTLD_NOW | RTLD_LOCAL)) != nullptr) break;
  if (library == nullptr) {
    why = "libOSMesa is not installed (Mesa 25.1 and later no longer ship it)";
    return nullptr;
  }
  auto create = reinterpret_cast<CreateContextAttribs>(dlsym(library, "OSMesaCreateContextAttribs"));
  auto make = reinterpret_cast<MakeCurrent>(dlsym(library, "OSMesaMakeCurrent"));
  auto destroy = reinterpret_cast<DestroyContext>(dlsym(library, "OSMesaDestroyContext"));
  g_get_proc = reinterpret_cast<ProcAddress>(dlsym(library, "OSMesaGetProcAddress"));
  if (!create || !make || !destroy || !g_get_proc) {
    why = "libOSMesa lacks OSMesaCreateContextAttribs/MakeCurrent/GetProcAddress";
    return nullptr;
  }
  for (const auto& [major, minor] : {std::pair{4, 5}, std::pair{3, 3}}) {
    const int attribs[] = {kOsmesaFormat, GL_RGBA, kOsmesaDepthBits, 24, kOsmesaStencilBits, 8,
                           kOsmesaAccumBits, 0, kOsmesaProfile, kOsmesaCoreProfile,
                           kOsmesaMajor, major, kOsmesaMinor, minor, 0};
    if (OSMesaContextHandle context = create(attribs, nullptr))
      return std::make_unique<OsmesaContext>(library, context, make, destroy);
  }
  why = "OSMesaCreateContextAttribs gave no OpenGL 4.5 or 3.3 core context";
  return nullptr;
}

}  // namespace hvr::gl
