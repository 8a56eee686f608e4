// slice3d: the volume as one 3D texture, proxy polygons cut from the domain box by planes
// perpendicular to the view axis on the lattice t = k * step (the ray caster's lattice), drawn back
// to front with "over" on associated colours. World space on the CPU; the fragment shader maps
// world to texture coordinates.
#include "gl/slice3d_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/errors.h"
#include "core/json_reader.h"
#include "gl/bricks.h"
#include "gl/compositing.h"
#include "gl/errors.h"
#include "gl/gl_iso_renderer.h"
#include "gl/shaders.h"
#include "gl/spherical_slicer.h"
#include "gl/hybrid_renderer.h"
#include "gl/slice2d_renderer.h"
#include "gl/tet_iso_renderer.h"
#include "gl/tet_slice_renderer.h"

namespace hvr::gl {

Slice3dOptions parse_slice3d_options(const MethodOptions& options) {
  Slice3dOptions o;
  JsonReader r(options.json, options.file, "method");
  o.step = r.number("step", o.step, 1e-3, 16.0);
  o.slices = r.integer("slices", 0, 0, 100000);
  o.accumulation = parse_precision(r.string("precision", "rgba16f"), r.where("precision"));
  o.tf_size = r.integer("tf_size", o.tf_size, 2, 65536);
  o.alpha_test = static_cast<float>(r.number("alpha_test", o.alpha_test, 0.0, 1.0));
  o.preclassified = r.choice("classification", "post", {"post", "pre"}) == "pre";
  o.max_texture_size = r.integer("max_texture_size", 0, 2, 65536);
  r.finish();
  o.context = parse_context_kind(options.gl, "--gl");
  return o;
}

Slice3dRenderer::Slice3dRenderer(const Slice3dOptions& options)
    : context_(shared_context(options.context)), options_(options) {}

Slice3dRenderer::~Slice3dRenderer() = default;  // here, where SphericalSlicer is complete


void Slice3dRenderer::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  require_support(scene, name(), {.clip = true, .spherical = true});
  memory_bytes_ = 0;
  if (scene.spherical) {  // a volume on a spherical shell: the pixel-texture slicer (docs/spherical.md)
    context_->make_current();
    scene_ = &scene;
    if (!spherical_) spherical_ = std::make_unique<SphericalSlicer>(*context_, options_);
    spherical_->prepare(scene);
    return;
  }
  spherical_.reset();
  context_->make_current();
  scene_ = &scene;
  clip_.reset();
  const Volume& volume = *scene.volume;
  empty_domain_ = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  if (scene.mode == Mode::kIso)
    throw InputError(scene.file + ": mode: slice3d renders dvr and mip (iso-surfaces are gl-iso's)");
  if (empty_domain_) return;
  const glm::ivec3 d = volume.dims();
  const int driver_limit = context_->info().max_3d_texture_size;
  const int limit = options_.max_texture_size > 0 ? std::min(options_.max_texture_size, driver_limit) : driver_limit;
  // Bricks of at most `limit` voxels per axis, sharing boundary planes.
  grid_ = make_brick_grid(d, limit, scene.volume_name);
  const std::size_t brick_total = grid_.extents.size();
  // Integer data stays in its own type; the shader normalises. Float data is sanitised and
  // normalised on upload (NaN/Inf policy of docs/optical-model.md).
  const bool floats = volume.type() == ScalarType::kFloat32;
  std::vector<float> normalised;
  const bool pre = options_.preclassified;
  if (pre && scene.mode == Mode::kMip)
    throw InputError(scene.file + ": method.classification: pre-classification is for dvr (mip takes the scalar's maximum)");
  if (floats || scene.shading.enabled || pre) normalised = normalised_samples(volume, scene.window);
  // Pre-classification: associated RGBA of every voxel (exact TF), the only volume texture needed.
  std::vector<glm::vec4> classified;
  if (pre) {
    classified.resize(normalised.size());
    for (std::size_t i = 0; i < normalised.size(); ++i) {
      const glm::vec4 c = scene.transfer_function.evaluate(normalised[i]);
      classified[i] = glm::vec4(glm::vec3(c) * c.a, c.a);
    }
  }
  std::vector<glm::vec3> gradients;
  if (scene.shading.enabled) gradients = central_difference_gradients(normalised, d, volume.spacing());
  const ValueMapping mapping = value_mapping(volume, scene.window);
  value_scale_ = mapping.scale;
  value_offset_ = mapping.offset;
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glActiveTexture(GL_TEXTURE0);
  bricks_.clear();
  bricks_.reserve(brick_total);
  for (const BrickExtent& extent : grid_.extents) {
    Brick brick;
    brick.lo = extent.lo;
    brick.hi = extent.hi;
    const glm::ivec3 n = brick.hi - brick.lo + 1;
    auto extract = [&](const auto* all) { return extract_block(all, d, extent); };
    const std::string what = "slice3d: upload brick " + std::to_string(bricks_.size() + 1) + "/" + std::to_string(brick_total);
    glBindTexture(GL_TEXTURE_3D, pre ? brick.classified.id() : brick.volume.id());
    if (pre) {
      const auto data = extract(classified.data());
      glTexImage3D(GL_TEXTURE_3D, 0, GL_RGBA32F, n.x, n.y, n.z, 0, GL_RGBA, GL_FLOAT, data.data());
    } else if (floats) {
      const auto data = extract(normalised.data());
      glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, n.x, n.y, n.z, 0, GL_RED, GL_FLOAT, data.data());
    } else if (volume.type() == ScalarType::kUint8) {
      const auto data = extract(volume.values<std::uint8_t>().data());
      glTexImage3D(GL_TEXTURE_3D, 0, GL_R8, n.x, n.y, n.z, 0, GL_RED, GL_UNSIGNED_BYTE, data.data());
    } else {
      const auto data = extract(volume.values<std::uint16_t>().data());
      glTexImage3D(GL_TEXTURE_3D, 0, GL_R16, n.x, n.y, n.z, 0, GL_RED, GL_UNSIGNED_SHORT, data.data());
    }
    set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
    check(what);
    const std::uint64_t texels = static_cast<std::uint64_t>(n.x) * n.y * n.z;
    memory_bytes_ += texels * (pre ? sizeof(glm::vec4) : floats ? 4 : volume.type() == ScalarType::kUint8 ? 1 : 2);
    if (scene.shading.enabled) {  // the gradient texture exists only when something is shaded
      const auto g = extract(gradients.data());
      glBindTexture(GL_TEXTURE_3D, brick.gradient.id());
      glTexImage3D(GL_TEXTURE_3D, 0, GL_RGB32F, n.x, n.y, n.z, 0, GL_RGB, GL_FLOAT, g.data());
      set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
      check(what + " gradients");
      memory_bytes_ += texels * sizeof(glm::vec3);
    }
    bricks_.push_back(std::move(brick));
  }
  upload_transfer_function(transfer_function_, scene.transfer_function, options_.tf_size);
  memory_bytes_ += static_cast<std::uint64_t>(options_.tf_size) * sizeof(glm::vec4);  // RGBA32F
  if (scene.clip) {
    clip_.emplace();
    clip_->prepare(*scene.clip);
  }
}

Image Slice3dRenderer::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  if (spherical_) return spherical_->render(view, stats);
  context_->make_current();
  const Scene& scene = *scene_;
  if (empty_domain_) return Image(view.width, view.height, scene.background);
  const auto start = std::chrono::steady_clock::now();
  const Volume& volume = *scene.volume;
  const glm::dvec3 lo = volume.world_min(), hi = volume.world_max();

  // Planes perpendicular to the view axis at distance t = k * step from the eye (plane).
  const double diameter = glm::length(hi - lo);
  const double step = options_.slices > 0 ? diameter / options_.slices : options_.step * scene.reference_length;
  OffscreenTarget& target =
      targets_.get(view.width, view.height, scene.mode == Mode::kMip ? Precision::kRgba32f : options_.accumulation);
  target.bind();
  const bool mip = scene.mode == Mode::kMip;
  begin_compositing(mip);

  // Orthographic: every fragment's segment is `step` long, so the opacity correction goes into the
  // table once per frame instead of a pow() per fragment.
  const bool corrected = view.projection == Projection::kOrthographic && !options_.preclassified && !mip;
  const float k_frame = static_cast<float>(step / scene.reference_length);
  if (corrected && k_frame != corrected_k_) {
    upload_corrected_transfer_function(corrected_transfer_function_, scene.transfer_function, options_.tf_size, k_frame);
    corrected_k_ = k_frame;
  }
  const GLuint p = programs_
                       .get({{"HVR_MIP", mip}, {"HVR_PRE", options_.preclassified}, {"HVR_SHADING", scene.shading.enabled},
                             {"HVR_CORRECTED_TABLE", corrected}, {"HVR_ALPHA_TEST", options_.alpha_test > 0.0f}})
                       .id();
  glUseProgram(p);
  set_common_uniforms(p, view, scene, ValueMapping{value_scale_, value_offset_}, options_.tf_size, options_.alpha_test);
  glUniform1f(glGetUniformLocation(p, "u_step_over_reference"), static_cast<float>(step / scene.reference_length));
  glUniform1i(glGetUniformLocation(p, "u_preclassified"), options_.preclassified ? 1 : 0);
  glUniform1i(glGetUniformLocation(p, "u_classified"), 3);
  glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
  glUniform1i(glGetUniformLocation(p, "u_transfer_function"), 1);
  glUniform1i(glGetUniformLocation(p, "u_gradient"), 2);
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, corrected ? corrected_transfer_function_.id() : transfer_function_.id());
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_.id());
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  // Clipping draws slice by slice, each after its stencil passes (004 §2.1); with a clip the
  // fragment count includes the stencil passes' fragments.
  if (clip_) clip_->begin_frame(glm::mat4(view.clip_from_view * view.view_from_world));
  std::vector<StencilClip::Slice> ranges;

  std::size_t triangles = 0;
  Query fragments;  // fragments that reached blending, for FrameStats and the fill-rate comparison
  glBeginQuery(GL_SAMPLES_PASSED, fragments.id());
  std::vector<float> vertices;
  for (const std::size_t index : visibility_order(grid_, view, volume)) {
    const Brick& brick = bricks_[index];
    const BrickBoxes boxes = brick_boxes(volume, grid_.extents[index]);
    const glm::dvec3 blo = boxes.lo, clo = boxes.cut_lo, chi = boxes.cut_hi;
    set_brick_uniforms(p, volume, grid_.extents[index]);
    vertices.clear();
    ranges.clear();
    for (const double c : view_slice_offsets(clo, chi, view, step)) {  // back to front
      const std::size_t before = vertices.size();
      append_plane_polygon(clo, chi, view.forward, c, view.right, view.up, vertices);
      if (clip_ && vertices.size() > before)
        ranges.push_back({c, static_cast<GLint>(before / 3), static_cast<GLsizei>((vertices.size() - before) / 3)});
    }
    if (vertices.empty()) continue;
    // World -> this brick's texture coordinates: voxel centres on texel centres.
    const glm::dvec3 n(brick.hi - brick.lo + 1);
    const glm::dvec3 scale = 1.0 / (volume.spacing() * n);
    const glm::dvec3 offset = (-(blo) / volume.spacing() + 0.5) / n;
    glUniform3f(glGetUniformLocation(p, "u_texture_from_world_scale"), float(scale.x), float(scale.y), float(scale.z));
    glUniform3f(glGetUniformLocation(p, "u_texture_from_world_offset"), float(offset.x), float(offset.y), float(offset.z));
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_3D, brick.volume.id());
    glActiveTexture(GL_TEXTURE2);
    glBindTexture(GL_TEXTURE_3D, brick.gradient.id());
    glActiveTexture(GL_TEXTURE3);
    glBindTexture(GL_TEXTURE_3D, brick.classified.id());
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(), GL_STREAM_DRAW);
    if (!clip_) {
      glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vertices.size() / 3));
    } else {
      clip_->draw_slices(view.forward, ranges, vertices.data(), [&](GLint first, GLsizei count, bool clipped) {
        if (clipped) {
          clip_->restrict_to_kept();
        } else {
          clip_->end();
        }
        glDrawArrays(GL_TRIANGLES, first, count);
      });
    }
    triangles += vertices.size() / 9;
  }
  if (clip_) clip_->end();
  return finish_frame(fragments, target, scene, start,
                      "slice3d: draw " + std::to_string(triangles) + " triangles in " + std::to_string(bricks_.size()) + " bricks", stats);
}

void register_methods() {
  register_methods_2d();
  register_hybrid_method();
  register_tet_iso_method();
  register_tet_slice_method();
  register_gl_iso_method();
  register_method("slice3d",
                  "View-aligned 3D-texture slicing (OpenGL).\n"
                  "  step       slice spacing in reference lengths (default 0.5)\n"
                  "  slices     number of slices across the bounding sphere (overrides step)\n"
                  "  precision  accumulation: rgba8, rgba16f (default), rgba32f\n"
                  "  tf_size    transfer-function table entries (default 4096)\n"
                  "  alpha_test discard fragments with opacity at or below this (default 0: the transparent ones)\n"
                  "  classification  post (default: interpolate, then classify) or pre (classify voxels,\n"
                  "             interpolate associated colour; dvr only)\n"
                  "  max_texture_size  brick the volume above this many voxels per axis (default: the driver's limit)\n",
                  [](const MethodOptions& o) { return std::make_unique<Slice3dRenderer>(parse_slice3d_options(o)); });
}

}  // namespace hvr::gl
