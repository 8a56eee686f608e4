// slice2d: the volume as three stacks of 2D textures (texture arrays, one layer per voxel plane,
// no filtering between layers), the stack perpendicular to the dominant view axis drawn back to
// front. With interpolation the planes are spaced so that consecutive planes are `step` apart
// along the view rays, and each fragment blends its two stored neighbours. World space on the
// CPU; the shader works in index space.
#include "gl/slice2d_renderer.h"

#include <chrono>
#include <cmath>

#include "core/errors.h"
#include "core/json_reader.h"
#include "gl/bricks.h"
#include "gl/compositing.h"
#include "gl/errors.h"
#include "gl/shaders.h"

namespace hvr::gl {

Slice2dOptions parse_slice2d_options(const MethodOptions& options) {
  Slice2dOptions o;
  JsonReader r(options.json, options.file, "method");
  o.step = r.number("step", o.step, 1e-3, 16.0);
  o.interpolate = r.boolean("interpolate", o.interpolate);
  o.accumulation = parse_precision(r.string("precision", "rgba16f"), r.where("precision"));
  o.tf_size = r.integer("tf_size", o.tf_size, 2, 65536);
  o.alpha_test = static_cast<float>(r.number("alpha_test", o.alpha_test, 0.0, 1.0));
  o.max_texture_size = r.integer("max_texture_size", 0, 2, 65536);
  r.finish();
  o.context = parse_context_kind(options.gl, "--gl");
  return o;
}

Slice2dRenderer::Slice2dRenderer(const Slice2dOptions& options)
    : context_(shared_context(options.context)), options_(options) {}

namespace {

// The volume's planes perpendicular to `axis`, each laid out (u, v) = the other two axes in
// increasing order, u fastest: layer-major data for a 2D texture array.
template <class T>
std::vector<T> stack_layout(const T* all, glm::ivec3 d, int axis) {
  const int ua = axis == 0 ? 1 : 0, va = axis == 2 ? 1 : 2;
  std::vector<T> out(static_cast<std::size_t>(d.x) * d.y * d.z);
  std::size_t i = 0;
  glm::ivec3 p;
  for (p[axis] = 0; p[axis] < d[axis]; ++p[axis])
    for (p[va] = 0; p[va] < d[va]; ++p[va])
      for (p[ua] = 0; p[ua] < d[ua]; ++p[ua])
        out[i++] = all[(static_cast<std::size_t>(p.z) * d.y + p.y) * d.x + p.x];
  return out;
}

}  // namespace

void Slice2dRenderer::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  require_support(scene, name(), {});
  context_->make_current();
  scene_ = &scene;
  memory_bytes_ = 0;
  const Volume& volume = *scene.volume;
  if (scene.mode == Mode::kIso)
    throw InputError(scene.file + ": mode: slice2d renders dvr and mip (iso-surfaces are gl-iso's)");
  empty_domain_ = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  if (empty_domain_) return;
  const glm::ivec3 d = volume.dims();
  GLint max_layers = 0;
  glGetIntegerv(GL_MAX_ARRAY_TEXTURE_LAYERS, &max_layers);
  int limit = std::min(max_layers, context_->info().max_texture_size);
  if (options_.max_texture_size > 0) limit = std::min(limit, options_.max_texture_size);
  grid_ = make_brick_grid(d, limit, scene.volume_name);
  const ValueMapping mapping = value_mapping(volume, scene.window);
  value_scale_ = mapping.scale;
  value_offset_ = mapping.offset;
  const bool floats = volume.type() == ScalarType::kFloat32;
  std::vector<float> normalised;
  if (floats || scene.shading.enabled) normalised = normalised_samples(volume, scene.window);
  std::vector<glm::vec3> gradients;
  if (scene.shading.enabled) gradients = central_difference_gradients(normalised, d, volume.spacing());
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glActiveTexture(GL_TEXTURE0);
  bricks_.clear();
  bricks_.resize(grid_.extents.size());
  for (std::size_t bi = 0; bi < grid_.extents.size(); ++bi) {
    const BrickExtent& extent = grid_.extents[bi];
    const glm::ivec3 n = extent.hi - extent.lo + 1;
    // This brick's voxels, then each stack's layer-major layout of them.
    std::vector<float> block_f;
    std::vector<std::uint8_t> block_8;
    std::vector<std::uint16_t> block_16;
    if (floats) block_f = extract_block(normalised.data(), d, extent);
    else if (volume.type() == ScalarType::kUint8) block_8 = extract_block(volume.values<std::uint8_t>().data(), d, extent);
    else block_16 = extract_block(volume.values<std::uint16_t>().data(), d, extent);
    std::vector<glm::vec3> block_g;
    if (scene.shading.enabled) block_g = extract_block(gradients.data(), d, extent);
    const std::string what = "slice2d: upload brick " + std::to_string(bi + 1) + "/" + std::to_string(grid_.extents.size());
    for (int axis = 0; axis < 3; ++axis) {
      const int ua = axis == 0 ? 1 : 0, va = axis == 2 ? 1 : 2;
      const GLsizei w = n[ua], h = n[va], layers = n[axis];
      glBindTexture(GL_TEXTURE_2D_ARRAY, bricks_[bi].stacks[axis].id());
      if (floats) {
        const auto data = stack_layout(block_f.data(), n, axis);
        glTexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_R32F, w, h, layers, 0, GL_RED, GL_FLOAT, data.data());
      } else if (volume.type() == ScalarType::kUint8) {
        const auto data = stack_layout(block_8.data(), n, axis);
        glTexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_R8, w, h, layers, 0, GL_RED, GL_UNSIGNED_BYTE, data.data());
      } else {
        const auto data = stack_layout(block_16.data(), n, axis);
        glTexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_R16, w, h, layers, 0, GL_RED, GL_UNSIGNED_SHORT, data.data());
      }
      set_texture_parameters(GL_TEXTURE_2D_ARRAY, GL_LINEAR);  // bilinear within a layer only
      check(what + " stack " + std::string(1, "xyz"[axis]));
      const std::uint64_t texels = static_cast<std::uint64_t>(w) * h * layers;
      memory_bytes_ += texels * (floats ? 4 : volume.type() == ScalarType::kUint8 ? 1 : 2);
      if (scene.shading.enabled) {
        const auto g = stack_layout(block_g.data(), n, axis);
        glBindTexture(GL_TEXTURE_2D_ARRAY, bricks_[bi].gradient_stacks[axis].id());
        glTexImage3D(GL_TEXTURE_2D_ARRAY, 0, GL_RGB32F, w, h, layers, 0, GL_RGB, GL_FLOAT, g.data());
        set_texture_parameters(GL_TEXTURE_2D_ARRAY, GL_LINEAR);
        check(what + " gradient stack " + std::string(1, "xyz"[axis]));
        memory_bytes_ += texels * sizeof(glm::vec3);
      }
    }
  }
  upload_transfer_function(transfer_function_, scene.transfer_function, options_.tf_size);
  memory_bytes_ += static_cast<std::uint64_t>(options_.tf_size) * sizeof(glm::vec4);  // RGBA32F
}

Image Slice2dRenderer::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  context_->make_current();
  const Scene& scene = *scene_;
  if (empty_domain_) return Image(view.width, view.height, scene.background);
  const auto start = std::chrono::steady_clock::now();
  const Volume& volume = *scene.volume;
  const glm::dvec3 lo = volume.world_min(), hi = volume.world_max();

  // The stack: the axis the view looks along most; ties go to the lower axis (deterministic).
  // For perspective the central ray decides, as in the paper.
  int axis = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(view.forward[a]) > std::abs(view.forward[axis])) axis = a;
  const double cos_axis = std::abs(view.forward[axis]);
  // Plane spacing along the axis, world units: stored slices only (plain), or `step` along the
  // central ray (interpolated).
  const double spacing = options_.interpolate ? options_.step * scene.reference_length * cos_axis
                                              : volume.spacing()[axis];
  const int planes = static_cast<int>(std::floor((hi[axis] - lo[axis]) / spacing + 1e-9)) + 1;
  const int ua = axis == 0 ? 1 : 0, va = axis == 2 ? 1 : 2;
  // Back to front: from the end farther from the eye (orthographic: along the view direction).
  const bool far_is_high = view.projection == Projection::kOrthographic ? view.forward[axis] > 0
                                                                        : view.eye[axis] < 0.5 * (lo[axis] + hi[axis]);
  const bool mip = scene.mode == Mode::kMip;
  OffscreenTarget& target = targets_.get(view.width, view.height, mip ? Precision::kRgba32f : options_.accumulation);
  target.bind();
  begin_compositing(mip);
  // Orthographic: every fragment's segment has the same length, so the correction goes into the table.
  const bool corrected = view.projection == Projection::kOrthographic && !mip;
  const float k_frame = static_cast<float>(spacing / cos_axis / scene.reference_length);
  if (corrected && k_frame != corrected_k_) {
    upload_corrected_transfer_function(corrected_transfer_function_, scene.transfer_function, options_.tf_size, k_frame);
    corrected_k_ = k_frame;
  }
  const GLuint p =
      programs_.get({{"HVR_MIP", mip}, {"HVR_SHADING", scene.shading.enabled}, {"HVR_CORRECTED_TABLE", corrected}}).id();
  glUseProgram(p);
  set_common_uniforms(p, view, scene, ValueMapping{value_scale_, value_offset_}, options_.tf_size, options_.alpha_test);
  const glm::dvec3 scale = 1.0 / volume.spacing();
  glUniform3f(glGetUniformLocation(p, "u_index_from_world_scale"), float(scale.x), float(scale.y), float(scale.z));
  glUniform1i(glGetUniformLocation(p, "u_axis"), axis);
  glUniform1f(glGetUniformLocation(p, "u_spacing_over_reference"), static_cast<float>(spacing / scene.reference_length));
  glUniform1i(glGetUniformLocation(p, "u_stack"), 0);
  glUniform1i(glGetUniformLocation(p, "u_transfer_function"), 1);
  glUniform1i(glGetUniformLocation(p, "u_gradient_stack"), 2);
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, corrected ? corrected_transfer_function_.id() : transfer_function_.id());
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_.id());
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  Query fragments;  // fragments that reached blending, for FrameStats
  glBeginQuery(GL_SAMPLES_PASSED, fragments.id());
  std::vector<float> vertices;
  for (const std::size_t bi : visibility_order(grid_, view, volume)) {
    const BrickExtent& extent = grid_.extents[bi];
    const BrickBoxes boxes = brick_boxes(volume, extent);
    // The global planes that cross this brick's (slightly larger) cut box, back to front.
    vertices.clear();
    for (int n = 0; n < planes; ++n) {
      const int j = far_is_high ? planes - 1 - n : n;
      const double x = lo[axis] + j * spacing;
      if (x < boxes.cut_lo[axis] || x > boxes.cut_hi[axis]) continue;
      glm::dvec3 corner[4];
      for (int c = 0; c < 4; ++c) {
        corner[c][axis] = x;
        corner[c][ua] = (c == 1 || c == 2) ? boxes.cut_hi[ua] : boxes.cut_lo[ua];
        corner[c][va] = (c >= 2) ? boxes.cut_hi[va] : boxes.cut_lo[va];
      }
      for (int idx : {0, 1, 2, 0, 2, 3})
        vertices.insert(vertices.end(), {float(corner[idx].x), float(corner[idx].y), float(corner[idx].z)});
    }
    if (vertices.empty()) continue;
    set_brick_uniforms(p, volume, extent);
    const glm::dvec3 offset = -volume.origin() / volume.spacing() - glm::dvec3(extent.lo);
    const glm::dvec3 dims(extent.hi - extent.lo + 1);
    glUniform3f(glGetUniformLocation(p, "u_index_from_world_offset"), float(offset.x), float(offset.y), float(offset.z));
    glUniform3f(glGetUniformLocation(p, "u_dims"), float(dims.x), float(dims.y), float(dims.z));
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D_ARRAY, bricks_[bi].stacks[axis].id());
    glActiveTexture(GL_TEXTURE2);
    glBindTexture(GL_TEXTURE_2D_ARRAY, bricks_[bi].gradient_stacks[axis].id());
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(), GL_STREAM_DRAW);
    glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vertices.size() / 3));
  }
  return finish_frame(fragments, target, scene, start,
                      "slice2d: draw " + std::to_string(planes) + " slices of stack " + std::string(1, "xyz"[axis]) + " in " +
                          std::to_string(bricks_.size()) + " bricks", stats);
}

void register_methods_2d() {
  register_method("slice2d",
                  "Axis-aligned 2D-texture stacks (OpenGL), the stack chosen by the dominant view axis.\n"
                  "  step         sampling distance along the central ray, reference lengths (default 0.5)\n"
                  "  interpolate  intermediate slices blended from their two stored neighbours (default\n"
                  "               true); false draws the stored slices only (spacing / cos of the view angle)\n"
                  "  precision    accumulation: rgba8, rgba16f (default), rgba32f\n"
                  "  tf_size      transfer-function table entries (default 4096)\n"
                  "  max_texture_size  brick the volume above this many voxels per axis (default: the driver's limits)\n"
                  "  alpha_test   discard fragments with opacity at or below this (default 0: the transparent ones)\n",
                  [](const MethodOptions& o) { return std::make_unique<Slice2dRenderer>(parse_slice2d_options(o)); });
}

}  // namespace hvr::gl
