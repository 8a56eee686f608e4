# Writes OUT: a C++ source holding every shader in FILES (relative to DIR) as a raw string, so the
# binary never reads shaders/ at run time.
string(REPLACE ":" ";" FILES "${FILES}")
set(body "// Generated from shaders/ by shaders/embed.cmake; do not edit.\n#include \"gl/shaders.h\"\n\nnamespace hvr::gl {\nconst std::vector<EmbeddedShader>& embedded_shaders() {\n  static const std::vector<EmbeddedShader> shaders = {\n")
foreach(f ${FILES})
  file(READ "${DIR}/${f}" text)
  string(APPEND body "    {\"${f}\", R\"hvrshader(${text})hvrshader\"},\n")
endforeach()
string(APPEND body "  };\n  return shaders;\n}\n}  // namespace hvr::gl\n")
file(WRITE "${OUT}.tmp" "${body}")
file(RENAME "${OUT}.tmp" "${OUT}")
