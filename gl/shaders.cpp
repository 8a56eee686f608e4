// Program building from embedded shader sources.
#include "gl/shaders.h"

#include "core/errors.h"
#include "gl/errors.h"

namespace hvr::gl {

std::string_view shader_source(std::string_view name) {
  for (const auto& s : embedded_shaders())
    if (s.name == name) return s.source;
  throw InvariantError("shader " + std::string(name) + " is not embedded (add it to gl/CMakeLists.txt)");
}

namespace {
Shader compile(GLenum type, std::string_view name, const std::vector<std::string>& defines) {
  Shader shader(type);
  std::string source(shader_source(name));
  const auto eol = source.find('\n');
  std::string prefix;
  for (const auto& d : defines) prefix += "#define " + d + "\n";
  source.insert(eol == std::string::npos ? source.size() : eol + 1, prefix);
  const GLchar* text = source.data();
  const GLint length = static_cast<GLint>(source.size());
  glShaderSource(shader.id(), 1, &text, &length);
  glCompileShader(shader.id());
  GLint ok = 0;
  glGetShaderiv(shader.id(), GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[4096] = {};
    glGetShaderInfoLog(shader.id(), sizeof log, nullptr, log);
    // Mesa's log lines read "0:LINE(COLUMN): error: ..."; the file name makes them findable.
    throw GlError("shaders/" + std::string(name) + ": compile failed: " + log);
  }
  return shader;
}
}  // namespace

Program build_program(std::string_view vertex_name, std::string_view fragment_name,
                      const std::vector<std::string>& defines) {
  Shader vs = compile(GL_VERTEX_SHADER, vertex_name, defines);
  Shader fs = compile(GL_FRAGMENT_SHADER, fragment_name, defines);
  Program program;
  glAttachShader(program.id(), vs.id());
  glAttachShader(program.id(), fs.id());
  glLinkProgram(program.id());
  GLint ok = 0;
  glGetProgramiv(program.id(), GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096] = {};
    glGetProgramInfoLog(program.id(), sizeof log, nullptr, log);
    throw GlError("shaders/" + std::string(vertex_name) + " + " + std::string(fragment_name) + ": link failed: " + log);
  }
  check("link " + std::string(fragment_name));
  return program;
}

const Program& ShaderVariants::get(const std::vector<std::pair<std::string, bool>>& flags) {
  std::vector<std::string> defines;
  std::string key;
  for (const auto& [name, on] : flags) {
    defines.push_back(name + (on ? " 1" : " 0"));
    key += on ? '1' : '0';
  }
  auto it = programs_.find(key);
  if (it == programs_.end()) it = programs_.emplace(key, build_program(vertex_, fragment_, defines)).first;
  return it->second;
}

}  // namespace hvr::gl
