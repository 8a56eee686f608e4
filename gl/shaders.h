// Shaders embedded at build time (shaders/*.vert, *.frag) and program building with the info log
// named by the shader's file.
#pragma once

#include <map>
#include <string>
#include <utility>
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

// Compiles and links; GlError with "<file>: <info log>" on failure. `defines` ("HVR_MIP 1", ...)
// are inserted as #define lines after each source's #version line (line numbers in the info log
// then count from the #version line + the defines).
Program build_program(std::string_view vertex_name, std::string_view fragment_name,
                      const std::vector<std::string>& defines = {});

// The compiled variants of one shader pair, each built on first use. `flags` become
// "#define NAME 1" or "#define NAME 0".
class ShaderVariants {
 public:
  ShaderVariants(std::string vertex_name, std::string fragment_name)
      : vertex_(std::move(vertex_name)), fragment_(std::move(fragment_name)) {}
  const Program& get(const std::vector<std::pair<std::string, bool>>& flags);

 private:
  std::string vertex_, fragment_;
  std::map<std::string, Program> programs_;
};

}  // namespace hvr::gl
