// Shaders embedded at build time (shaders/*.vert, *.frag) and program building with the info log
// named by the shader's file.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "gl/objects.h"

namespace hvr::gl {

struct EmbeddedShader {
  std::string_view name;
  std::string_view source;
};
const std::vector<EmbeddedShader>& embedded_shaders();

// The source of shaders/<name>; InvariantError when it was not embedded.
std::string_view shader_source(std::string_view name);

// Compiles and links; GlError with "<file>: <info log>" on failure.
Program build_program(std::string_view vertex_name, std::string_view fragment_name);

}  // namespace hvr::gl
