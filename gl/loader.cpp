// Resolution of the GL function list (gl/loader.h).
#include "gl/loader.h"

#include "gl/errors.h"

namespace hvr::gl {

#define HVR_GL_DEFINE(name, type) type hvr_##name = nullptr;
HVR_GL_FUNCTIONS(HVR_GL_DEFINE)
#undef HVR_GL_DEFINE

void load_functions(GetProcAddress get_proc, const std::string& context_name) {
#define HVR_GL_LOAD(name, type)                                                                \
  hvr_##name = reinterpret_cast<type>(get_proc(#name));                                        \
  if (hvr_##name == nullptr) throw GlError(context_name + ": the driver lacks " #name);
  HVR_GL_FUNCTIONS(HVR_GL_LOAD)
#undef HVR_GL_LOAD
}

}  // namespace hvr::gl
