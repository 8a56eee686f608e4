// Shared compositing helpers of the slicing methods.
#include "gl/compositing.h"

#include <cmath>
#include <string>
#include <vector>

#include "core/errors.h"
#include "gl/errors.h"
#include "gl/loader.h"

namespace hvr::gl {

void begin_compositing(bool mip) {
  // From transparent black in both modes: the background goes under the slices on the CPU after
  // the read-back (composite_background), in float, so an accumulation target of 8 or 16 bits
  // never rounds it ("over" is associative: slices over (0 over B) = (slices over 0) over B).
  glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glDisable(GL_DEPTH_TEST);
  glEnable(GL_BLEND);
  if (mip) {
    glBlendEquation(GL_MAX);
    glBlendFunc(GL_ONE, GL_ONE);
  } else {
    glBlendEquation(GL_FUNC_ADD);
    glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);  // "over", back to front, associated colour
  }
}

void end_compositing() {
  glDisable(GL_BLEND);
  glBlendEquation(GL_FUNC_ADD);
}

Image finish_frame(const Query& fragments, const OffscreenTarget& target, const Scene& scene,
                   std::chrono::steady_clock::time_point start, const std::string& operation, FrameStats& stats) {
  glEndQuery(GL_SAMPLES_PASSED);
  glFinish();
  GLuint64 fragment_count = 0;
  glGetQueryObjectui64v(fragments.id(), GL_QUERY_RESULT, &fragment_count);
  stats.fragments += fragment_count;
  check(operation);
  const auto drawn = std::chrono::steady_clock::now();
  Image image = target.read();
  end_compositing();
  if (scene.mode == Mode::kMip) classify_mip(image, scene);
  else composite_background(image, scene.background);
  const auto done = std::chrono::steady_clock::now();
  stats.phases_ms.emplace_back("slices", std::chrono::duration<double, std::milli>(drawn - start).count());
  stats.phases_ms.emplace_back("readback", std::chrono::duration<double, std::milli>(done - drawn).count());
  return image;
}

void composite_background(Image& image, const glm::vec4& background) {
  if (background == glm::vec4(0.0f)) return;
  for (auto& px : image.pixels()) px += (1.0f - px.a) * background;
}

void classify_mip(Image& image, const Scene& scene) {
  for (auto& px : image.pixels()) {
    if (px.a <= 0.0f) {
      px = scene.background;
      continue;
    }
    const glm::vec4 c = scene.transfer_function.evaluate(px.r);
    const glm::vec4 assoc(glm::vec3(c) * c.a, c.a);
    px = assoc + (1.0f - assoc.a) * scene.background;
  }
}

ValueMapping value_mapping(const Volume& volume, const ValueWindow& window) {
  if (volume.type() == ScalarType::kFloat32) return {};
  const double width = window.hi - window.lo;
  const double type_max = volume.type() == ScalarType::kUint8 ? 255.0 : 65535.0;
  if (!(width > 0)) return {0.0f, 0.0f};
  return {static_cast<float>(type_max / width), static_cast<float>(-window.lo / width)};
}

void set_texture_parameters(GLenum target, GLint filter) {
  glTexParameteri(target, GL_TEXTURE_MIN_FILTER, filter);
  glTexParameteri(target, GL_TEXTURE_MAG_FILTER, filter);
  glTexParameteri(target, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(target, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glTexParameteri(target, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
}

void upload_transfer_function(const Texture& texture, const TransferFunction& tf, int size) {
  // The option allows up to 65536 entries; a driver may hold fewer in one row (llvmpipe: 16384).
  GLint limit = 0;
  glGetIntegerv(GL_MAX_TEXTURE_SIZE, &limit);
  if (size > limit)
    throw InputError("method.tf_size: " + std::to_string(size) + " entries exceed this driver's 2D texture limit of " +
                     std::to_string(limit));
  const auto lut = tf.lut(size);
  glBindTexture(GL_TEXTURE_2D, texture.id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, size, 1, 0, GL_RGBA, GL_FLOAT, lut.data());
  set_texture_parameters(GL_TEXTURE_2D, GL_LINEAR);
  check("upload transfer function");
}

void upload_corrected_transfer_function(const Texture& texture, const TransferFunction& tf, int size, float k) {
  std::vector<glm::vec4> table = tf.lut(size);
  for (auto& e : table) e.a = e.a >= 1.0f ? 1.0f : static_cast<float>(-std::expm1(k * std::log1p(-double(e.a))));
  glBindTexture(GL_TEXTURE_2D, texture.id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, size, 1, 0, GL_RGBA, GL_FLOAT, table.data());
  set_texture_parameters(GL_TEXTURE_2D, GL_LINEAR);
  check("upload corrected transfer function");
}

void set_common_uniforms(GLuint p, const View& view, const Scene& scene, const ValueMapping& mapping, int tf_size,
                         float alpha_test) {
  glUniform1f(glGetUniformLocation(p, "u_alpha_test"), alpha_test);
  const glm::mat4 clip_from_world(view.clip_from_view * view.view_from_world);
  glUniformMatrix4fv(glGetUniformLocation(p, "u_clip_from_world"), 1, GL_FALSE, &clip_from_world[0][0]);
  glUniform1f(glGetUniformLocation(p, "u_value_scale"), mapping.scale);
  glUniform1f(glGetUniformLocation(p, "u_value_offset"), mapping.offset);
  glUniform1f(glGetUniformLocation(p, "u_tf_size"), static_cast<float>(tf_size));
  glUniform1i(glGetUniformLocation(p, "u_perspective"), view.projection == Projection::kPerspective);
  const glm::vec3 eye(view.eye), forward(view.forward);
  glUniform3f(glGetUniformLocation(p, "u_eye"), eye.x, eye.y, eye.z);
  glUniform3f(glGetUniformLocation(p, "u_forward"), forward.x, forward.y, forward.z);
  glUniform1i(glGetUniformLocation(p, "u_mode"), scene.mode == Mode::kMip ? 1 : 0);
  glUniform1i(glGetUniformLocation(p, "u_shading"), scene.shading.enabled ? 1 : 0);
  const glm::vec3 light = light_to_world(view, scene.shading);
  glUniform3f(glGetUniformLocation(p, "u_light_to_world"), light.x, light.y, light.z);
  glUniform4f(glGetUniformLocation(p, "u_phong"), scene.shading.ambient, scene.shading.diffuse,
              scene.shading.specular, scene.shading.shininess);
}

}  // namespace hvr::gl
