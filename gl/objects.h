// Move-only owners of GL names (STYLE.md): each name has exactly one owner. Loader entry points
// are run-time pointers, so the create/destroy calls sit in traits structs.
#pragma once

#include <utility>

#include "gl/loader.h"

namespace hvr::gl {

template <class Traits>
class GlObject {
 public:
  GlObject() { Traits::create(1, &id_); }
  ~GlObject() { if (id_ != 0) Traits::destroy(1, &id_); }
  GlObject(GlObject&& other) noexcept : id_(std::exchange(other.id_, 0)) {}
  GlObject& operator=(GlObject&& other) noexcept { std::swap(id_, other.id_); return *this; }
  GlObject(const GlObject&) = delete;
  GlObject& operator=(const GlObject&) = delete;
  GLuint id() const { return id_; }

 private:
  GLuint id_ = 0;
};

struct TextureTraits {
  static void create(GLsizei n, GLuint* ids) { glGenTextures(n, ids); }
  static void destroy(GLsizei n, const GLuint* ids) { glDeleteTextures(n, ids); }
};
struct BufferTraits {
  static void create(GLsizei n, GLuint* ids) { glGenBuffers(n, ids); }
  static void destroy(GLsizei n, const GLuint* ids) { glDeleteBuffers(n, ids); }
};
struct VertexArrayTraits {
  static void create(GLsizei n, GLuint* ids) { glGenVertexArrays(n, ids); }
  static void destroy(GLsizei n, const GLuint* ids) { glDeleteVertexArrays(n, ids); }
};
struct FramebufferTraits {
  static void create(GLsizei n, GLuint* ids) { glGenFramebuffers(n, ids); }
  static void destroy(GLsizei n, const GLuint* ids) { glDeleteFramebuffers(n, ids); }
};
struct RenderbufferTraits {
  static void create(GLsizei n, GLuint* ids) { glGenRenderbuffers(n, ids); }
  static void destroy(GLsizei n, const GLuint* ids) { glDeleteRenderbuffers(n, ids); }
};
struct QueryTraits {
  static void create(GLsizei n, GLuint* ids) { glGenQueries(n, ids); }
  static void destroy(GLsizei n, const GLuint* ids) { glDeleteQueries(n, ids); }
};
using Texture = GlObject<TextureTraits>;
using Query = GlObject<QueryTraits>;
using Buffer = GlObject<BufferTraits>;
using VertexArray = GlObject<VertexArrayTraits>;
using Framebuffer = GlObject<FramebufferTraits>;
using Renderbuffer = GlObject<RenderbufferTraits>;

// Shaders and programs have single-name create/delete calls.
class Shader {
 public:
  explicit Shader(GLenum type) : id_(glCreateShader(type)) {}
  ~Shader() { if (id_ != 0) glDeleteShader(id_); }
  Shader(Shader&& o) noexcept : id_(std::exchange(o.id_, 0)) {}
  Shader& operator=(Shader&& o) noexcept { std::swap(id_, o.id_); return *this; }
  Shader(const Shader&) = delete;
  Shader& operator=(const Shader&) = delete;
  GLuint id() const { return id_; }

 private:
  GLuint id_ = 0;
};

class Program {
 public:
  Program() : id_(glCreateProgram()) {}
  ~Program() { if (id_ != 0) glDeleteProgram(id_); }
  Program(Program&& o) noexcept : id_(std::exchange(o.id_, 0)) {}
  Program& operator=(Program&& o) noexcept { std::swap(id_, o.id_); return *this; }
  Program(const Program&) = delete;
  Program& operator=(const Program&) = delete;
  GLuint id() const { return id_; }

 private:
  GLuint id_ = 0;
};

}  // namespace hvr::gl
