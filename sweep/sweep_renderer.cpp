// Textured sweep-planes (002). docs/sweep.md has the adjusted projection, the perspective sweep
// and the measured table.
#include "sweep/sweep_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <unordered_map>

#include <glm/gtc/matrix_transform.hpp>
#include <omp.h>

#include "core/errors.h"
#include "core/json_reader.h"
#include "gl/bricks.h"
#include "gl/compositing.h"
#include "gl/errors.h"
#include "raycast/structured_raycaster.h"

namespace hvr::sweep {

namespace {

using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

constexpr float kNoSample = -2.0f;  // cleared buffer: no fragment (outside the plane's polygon)

}  // namespace

// One frame's sweep geometry. Orthographic: buffer row j of every scanline holds the samples at
// t = (k0 + j) * step, the reference ray caster's own lattice. Perspective (002 §5): the sweep
// planes pass through the eye, and rows are uniform in NDC depth (the projection is applied first,
// then turned 90 degrees), so row j is eye depth depth[j], t = depth[j] / cos(angle to the axis).
struct SweepRenderer::Frame {
  View view;  // near/far bracketing the volume grown by a voxel
  bool perspective = false;
  int x0 = 0, y0 = 0, columns = 0, scanlines = 0;  // image region the volume covers
  int rows = 0, channels = 1;
  double k0 = 0.0, step = 0.0;
  double z0 = 0.0, dz = 0.0;  // perspective: NDC depth of row j's centre is z0 + (j + 1/2) dz
  std::vector<double> depth;
  glm::dmat4 clip_from_world{1.0};
  glm::dvec3 grown_lo{0.0}, grown_hi{0.0};
  double t(int j, double inv_cos) const { return perspective ? depth[static_cast<std::size_t>(j)] * inv_cos : (k0 + j) * step; }
  // Perspective: the first row whose t is at or beyond `t_world` on a ray at `cos` to the axis
  // (t grows with the row along every ray).
  int row_at_or_after(double t_world, double cos) const {
    const double n = view.near, f = view.far, e = t_world * cos;
    const double z = (f + n) / (f - n) - 2.0 * f * n / ((f - n) * e);
    return static_cast<int>(std::clamp(std::ceil((z - z0) / dz - 0.5), 0.0, static_cast<double>(rows)));
  }
};

SweepOptions parse_sweep_options(const MethodOptions& options) {
  SweepOptions o;
  JsonReader r(options.json, options.file, "method");
  o.step = r.number("step", o.step, 1e-3, 16.0);
  o.early_termination = r.number("early_termination", o.early_termination, 0.5, 1.0);
  o.resampling = r.choice("resampling", "gpu", {"gpu", "cpu"}) == "gpu" ? Resampling::kGpu : Resampling::kCpu;
  const std::string normals = r.choice("normals", "smooth", {"smooth", "buffer", "gradient_texture"});
  o.normals = normals == "smooth" ? Normals::kSmooth : normals == "buffer" ? Normals::kBuffer : Normals::kGradientTexture;
  o.batch = r.integer("batch", o.batch, 1, 4096);
  o.perspective_correction = r.boolean("perspective_correction", o.perspective_correction);
  const std::string transparent = r.choice("transparent", "none", {"none", "zbuffer", "software"});
  o.transparent = transparent == "none" ? Transparent::kNone : transparent == "zbuffer" ? Transparent::kZbuffer : Transparent::kSoftware;
  o.slice_step = r.number("slice_step", o.slice_step, 1e-3, 16.0);
  r.finish();
  o.threads = options.threads;
  o.context = gl::parse_context_kind(options.gl, "--gl");
  return o;
}

SweepRenderer::SweepRenderer(const SweepOptions& options) : options_(options) {}

void SweepRenderer::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  require_support(scene, name(), {});
  scene_ = &scene;
  const Volume& volume = *scene.volume;
  if (scene.mode == Mode::kMip)
    throw InputError(scene.file + ": mode: sweep renders dvr and iso (MIP is slice3d's and the ray caster's)");
  if (options_.normals == Normals::kBuffer && scene.camera.projection == Projection::kPerspective)
    throw InputError(scene.file + ": method.normals: \"buffer\" differences need the orthographic sweep's regular "
                     "buffer grid (use smooth or gradient_texture)");
  if (options_.transparent != Transparent::kNone && scene.mode != Mode::kIso)
    throw InputError(scene.file + ": method.transparent: is for iso mode (material in front of the surface)");
  empty_domain_ = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  texture_bytes_ = target_bytes_ = 0;
  if (empty_domain_) return;
  const bool gpu = options_.resampling == Resampling::kGpu;
  const bool zbuffer = options_.transparent == Transparent::kZbuffer;
  const bool gradient_texture = options_.normals == Normals::kGradientTexture && scene.mode == Mode::kIso;
  // Grid gradients as a volume only where every sample may need one: shaded DVR, or the CPU
  // version of the gradient texture. Smooth normals make theirs per scanline.
  const bool gradients = (scene.mode == Mode::kDvr && scene.shading.enabled) || (gradient_texture && !gpu);
  grid_.emplace(volume, scene.window, gradients);
  if (!gpu && !zbuffer) return;
  if (!context_) context_ = gl::shared_context(options_.context);
  context_->make_current();
  const glm::ivec3 d = volume.dims();
  const int limit = context_->info().max_3d_texture_size;
  if (d.x > limit || d.y > limit || d.z > limit)
    throw InputError(scene.volume_name + ": exceeds the driver's 3D texture limit " + std::to_string(limit) +
                     " (sweep does not brick)");
  if (!gpu) {  // CPU resampling with the z-buffer pass: only the pass's objects
    vertex_array_.emplace();
    vertices_.emplace();
    slice_programs_.emplace("slice3d.vert", "slice3d.frag");
    transfer_function_.emplace();
    pass_color_.emplace();
    pass_depth_.emplace();
    pass_framebuffer_.emplace();
    scalar_.emplace();
    glBindTexture(GL_TEXTURE_3D, scalar_->id());
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, d.x, d.y, d.z, 0, GL_RED, GL_FLOAT, grid_->samples().data());
    gl::set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
    gl::check("sweep: upload the scalar for the z-buffer pass");
    texture_bytes_ += grid_->samples().size() * sizeof(float);
    return;
  }
  programs_.emplace("sweep.vert", "sweep.frag");
  volume_.emplace();
  target_.emplace();
  framebuffer_.emplace();
  vertex_array_.emplace();
  vertices_.emplace();
  target_width_ = target_height_ = 0;
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, volume_->id());
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  const std::vector<float>& s = grid_->samples();
  if (gradient_texture) {
    // 002 §6's alternative: gradients as a second texture, here packed with the scalar (4x the memory).
    const std::vector<glm::vec3> g = central_difference_gradients(s, d, volume.spacing());
    std::vector<glm::vec4> packed(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) packed[i] = glm::vec4(g[i], s[i]);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_RGBA32F, d.x, d.y, d.z, 0, GL_RGBA, GL_FLOAT, packed.data());
  } else {
      glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, d.x, d.y, d.z, 0, GL_RED, GL_FLOAT, s.data());
  }
  gl::set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
  gl::check("sweep: upload the volume");
  texture_bytes_ += s.size() * (gradient_texture ? sizeof(glm::vec4) : sizeof(float));
  if (zbuffer) {
    // The second pass slices the scalar itself (slice3d's shaders): its own texture only when the
    // sweep's holds gradients.
    slice_programs_.emplace("slice3d.vert", "slice3d.frag");
    transfer_function_.emplace();
    pass_color_.emplace();
    pass_depth_.emplace();
    pass_framebuffer_.emplace();
    if (gradient_texture) {
      scalar_.emplace();
      glBindTexture(GL_TEXTURE_3D, scalar_->id());
      glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, d.x, d.y, d.z, 0, GL_RED, GL_FLOAT, s.data());
      gl::set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
      gl::check("sweep: upload the scalar for the z-buffer pass");
      texture_bytes_ += s.size() * sizeof(float);
    }
  }
}

// Draws `count` scanlines from `first` into one framebuffer, each in its own band of rows, and
// reads the whole band stack back with one glReadPixels.
void SweepRenderer::resample_gpu(const Frame& f, int first, int count, std::vector<float>& out) {
  const View& view = f.view;
  const Volume& volume = *scene_->volume;
  const int width = f.columns, height = f.rows * count;
  if (width != target_width_ || height != target_height_) {
    glBindTexture(GL_TEXTURE_2D, target_->id());
    glTexImage2D(GL_TEXTURE_2D, 0, f.channels == 4 ? GL_RGBA32F : GL_R32F, width, height, 0, f.channels == 4 ? GL_RGBA : GL_RED,
                 GL_FLOAT, nullptr);
    gl::set_texture_parameters(GL_TEXTURE_2D, GL_NEAREST);
    target_bytes_ = static_cast<std::uint64_t>(width) * height * (f.channels == 4 ? 4 : 1) * sizeof(float);
    glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_->id());
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, target_->id(), 0);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw gl::GlError("sweep: " + std::to_string(width) + "x" + std::to_string(height) + " sample buffer is incomplete");
    target_width_ = width;
    target_height_ = height;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_->id());
  const GLenum buffers[] = {GL_COLOR_ATTACHMENT0};
  glDrawBuffers(1, buffers);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  glViewport(0, 0, width, height);
  glClearColor(kNoSample, kNoSample, kNoSample, kNoSample);
  glClear(GL_COLOR_BUFFER_BIT);
  const GLuint p = programs_->get({{"HVR_NOPERSPECTIVE", !options_.perspective_correction}}).id();
  glUseProgram(p);
  const glm::dvec3 n(volume.dims());
  const glm::dvec3 scale = 1.0 / (volume.spacing() * n), offset = (-volume.origin() / volume.spacing() + 0.5) / n;
  glUniform3f(glGetUniformLocation(p, "u_texture_from_world_scale"), float(scale.x), float(scale.y), float(scale.z));
  glUniform3f(glGetUniformLocation(p, "u_texture_from_world_offset"), float(offset.x), float(offset.y), float(offset.z));
  glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, volume_->id());

  // Every scanline's polygon (its sweep plane cut from the grown box) in one buffer.
  std::vector<float> vertices;
  std::vector<std::pair<GLint, GLsizei>> ranges;
  std::vector<glm::mat4> matrices;
  for (int b = 0; b < count; ++b) {
    const int y = first + b;
    glm::dvec3 normal, along;
    glm::dmat4 m(0.0);
    if (!f.perspective) {
      // The plane of the scanline's rays: origins along `right`, direction `forward`; framebuffer
      // x = column, y = sample index: the view turned 90 degrees about the scanline.
      const glm::dvec3 o = view.pixel_ray(f.x0 + 0.5, y + 0.5).origin;
      const glm::dvec3 r = view.pixel_ray(f.x0 + 1.5, y + 0.5).origin - o;
      normal = view.up;
      along = view.forward;
      const glm::dvec3 ax = r / glm::dot(r, r) * (2.0 / f.columns);
      const glm::dvec3 ay = view.forward / f.step * (2.0 / f.rows);
      for (int c = 0; c < 3; ++c) {
        m[c][0] = ax[c];
        m[c][1] = ay[c];
      }
      m[3][0] = (2.0 / f.columns) * (0.5 - glm::dot(o, r) / glm::dot(r, r)) - 1.0;
      m[3][1] = (2.0 / f.rows) * (0.5 - glm::dot(o, view.forward) / f.step - f.k0) - 1.0;
      m[3][3] = 1.0;
    } else {
      // Through the eye; after the perspective projection the rays are parallel, and the turn
      // makes NDC depth the framebuffer's y (002 §5).
      const double ndc_y = 1.0 - 2.0 * (y + 0.5) / view.height;
      along = glm::normalize(view.forward + view.up * (ndc_y * view.tan_half_fov_y));
      normal = glm::normalize(glm::cross(view.right, along));
      const double alpha = static_cast<double>(view.width) / f.columns;
      const double beta = alpha - 2.0 * f.x0 / f.columns - 1.0;
      const double gamma = 2.0 / (f.rows * f.dz), delta = -2.0 * f.z0 / (f.rows * f.dz) - 1.0;
      const glm::dmat4& pv = f.clip_from_world;
      for (int c = 0; c < 4; ++c) {
        m[c][0] = alpha * pv[c][0] + beta * pv[c][3];
        m[c][1] = gamma * pv[c][2] + delta * pv[c][3];
        m[c][3] = pv[c][3];
      }
    }
    const double c = glm::dot(f.perspective ? view.eye : view.pixel_ray(f.x0 + 0.5, y + 0.5).origin, normal);
    const GLint start = static_cast<GLint>(vertices.size() / 3);
    gl::append_plane_polygon(f.grown_lo, f.grown_hi, normal, c, view.right, along, vertices);
    ranges.emplace_back(start, static_cast<GLsizei>(vertices.size() / 3) - start);
    matrices.emplace_back(m);
  }
  glBindVertexArray(vertex_array_->id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_->id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(), GL_STREAM_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  const GLint matrix = glGetUniformLocation(p, "u_clip_from_world");
  for (int b = 0; b < count; ++b) {
    if (ranges[static_cast<std::size_t>(b)].second == 0) continue;
    glViewport(0, b * f.rows, width, f.rows);
    glUniformMatrix4fv(matrix, 1, GL_FALSE, &matrices[static_cast<std::size_t>(b)][0][0]);
    glDrawArrays(GL_TRIANGLES, ranges[static_cast<std::size_t>(b)].first, ranges[static_cast<std::size_t>(b)].second);
  }
  out.resize(static_cast<std::size_t>(width) * height * f.channels);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, f.channels == 4 ? GL_RGBA : GL_RED, GL_FLOAT, out.data());
  gl::check("sweep: " + std::to_string(count) + " sweep planes, " + std::to_string(width) + "x" + std::to_string(height));
}

// The same samples taken by the CPU: trilinear on the grid at every buffer position inside the
// grown box (where the GPU would rasterise a fragment).
void SweepRenderer::resample_cpu(const Frame& f, int first, int count, std::vector<float>& out) const {
  const Volume& volume = *scene_->volume;
  const glm::dvec3 upper = grid_->upper();
  out.assign(static_cast<std::size_t>(f.columns) * f.rows * count * f.channels, kNoSample);
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int b = 0; b < count; ++b)
    for (int i = 0; i < f.columns; ++i) {
      const Ray ray = f.view.pixel_ray(f.x0 + i + 0.5, first + b + 0.5);
      const raycast::IndexRay ir = raycast::index_ray(ray, volume.origin(), volume.spacing());
      const double inv_cos = f.perspective ? 1.0 / glm::dot(ray.direction, f.view.forward) : 1.0;
      for (int j = 0; j < f.rows; ++j) {
        const glm::dvec3 p = ir.origin + f.t(j, inv_cos) * ir.direction;
        if (glm::any(glm::lessThan(p, glm::dvec3(-1.0))) || glm::any(glm::greaterThan(p, upper + 1.0))) continue;
        float* o = &out[((static_cast<std::size_t>(b) * f.rows + j) * f.columns + i) * f.channels];
        if (f.channels == 4) {
          const glm::vec3 g = grid_->gradient(p);
          o[0] = g.x;
          o[1] = g.y;
          o[2] = g.z;
          o[3] = grid_->sample(p);
        } else {
          o[0] = grid_->sample(p);
        }
      }
    }
}

// 002 §6's optimised path: the surface image and its depth go into a framebuffer, then an ordinary
// back-to-front 3D-texture pass (slice3d's shaders, slices on the ray caster's lattice) adds the
// semi-transparent material; the depth test drops every fragment behind the surface.
Image SweepRenderer::zbuffer_pass(const Frame& f, const Image& surface) {
  const Scene& scene = *scene_;
  const Volume& volume = *scene.volume;
  const View& view = f.view;
  const int w = view.width, h = view.height;
  std::vector<glm::vec4> color(static_cast<std::size_t>(w) * h);
  std::vector<float> depth(color.size(), 1.0f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t gl_index = static_cast<std::size_t>(h - 1 - y) * w + x;  // GL rows: bottom first
      color[gl_index] = surface.at(x, y);
      const double t = hit_t_[static_cast<std::size_t>(y) * w + x];
      if (std::isnan(t)) {
        color[gl_index] = scene.background;
        continue;
      }
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      const glm::dvec4 clip = f.clip_from_world * glm::dvec4(ray.origin + t * ray.direction, 1.0);
      depth[gl_index] = static_cast<float>(0.5 * (clip.z / clip.w) + 0.5);
    }
  glBindTexture(GL_TEXTURE_2D, pass_color_->id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, w, h, 0, GL_RGBA, GL_FLOAT, color.data());
  gl::set_texture_parameters(GL_TEXTURE_2D, GL_NEAREST);
  glBindTexture(GL_TEXTURE_2D, pass_depth_->id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH_COMPONENT32F, w, h, 0, GL_DEPTH_COMPONENT, GL_FLOAT, depth.data());
  gl::set_texture_parameters(GL_TEXTURE_2D, GL_NEAREST);
  glBindFramebuffer(GL_FRAMEBUFFER, pass_framebuffer_->id());
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, pass_color_->id(), 0);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_TEXTURE_2D, pass_depth_->id(), 0);
  if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
    throw gl::GlError("sweep: the z-buffer pass's framebuffer is incomplete");
  const GLenum buffers[] = {GL_COLOR_ATTACHMENT0};
  glDrawBuffers(1, buffers);
  glViewport(0, 0, w, h);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_FALSE);
  glEnable(GL_BLEND);
  glBlendEquation(GL_FUNC_ADD);
  glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);  // "over", back to front, associated colour

  const GLuint p = slice_programs_
                       ->get({{"HVR_MIP", false}, {"HVR_PRE", false}, {"HVR_SHADING", false},
                              {"HVR_CORRECTED_TABLE", false}, {"HVR_ALPHA_TEST", true}})
                       .id();
  glUseProgram(p);
  constexpr int kTable = 4096;
  gl::upload_transfer_function(*transfer_function_, scene.transfer_function, kTable);
  gl::set_common_uniforms(p, view, scene, gl::ValueMapping{1.0f, 0.0f}, kTable, 0.0f);
  const double step = options_.slice_step * scene.reference_length;
  glUniform1f(glGetUniformLocation(p, "u_step_over_reference"), static_cast<float>(options_.slice_step));
  const gl::BrickExtent all{glm::ivec3(0), volume.dims() - 1};
  gl::set_brick_uniforms(p, volume, all);
  const gl::BrickBoxes boxes = gl::brick_boxes(volume, all);
  const glm::dvec3 n(volume.dims());
  const glm::dvec3 scale = 1.0 / (volume.spacing() * n), offset = (-boxes.lo / volume.spacing() + 0.5) / n;
  glUniform3f(glGetUniformLocation(p, "u_texture_from_world_scale"), float(scale.x), float(scale.y), float(scale.z));
  glUniform3f(glGetUniformLocation(p, "u_texture_from_world_offset"), float(offset.x), float(offset.y), float(offset.z));
  glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
  glUniform1i(glGetUniformLocation(p, "u_transfer_function"), 1);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, scalar_ ? scalar_->id() : volume_->id());
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, transfer_function_->id());
  std::vector<float> vertices;
  for (const double c : gl::view_slice_offsets(boxes.cut_lo, boxes.cut_hi, view, step))  // back to front
    gl::append_plane_polygon(boxes.cut_lo, boxes.cut_hi, view.forward, c, view.right, view.up, vertices);
  glBindVertexArray(vertex_array_->id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_->id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(), GL_STREAM_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vertices.size() / 3));
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_FLOAT, color.data());
  glDepthMask(GL_TRUE);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  gl::check("sweep: z-buffer pass, " + std::to_string(vertices.size() / 9) + " triangles");
  Image out(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) out.at(x, y) = color[static_cast<std::size_t>(h - 1 - y) * w + x];
  return out;
}

Image SweepRenderer::render(const View& frame_view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  const Scene& scene = *scene_;
  Image image(frame_view.width, frame_view.height, scene.background);
  hit_t_.assign(static_cast<std::size_t>(frame_view.width) * frame_view.height, std::numeric_limits<double>::quiet_NaN());
  if (empty_domain_) return image;
  const auto start = Clock::now();
  const Volume& volume = *scene.volume;
  const bool gpu = options_.resampling == Resampling::kGpu;
  const bool zbuffer = options_.transparent == Transparent::kZbuffer;
  if (gpu || zbuffer) context_->make_current();
  const bool iso = scene.mode == Mode::kIso;
  if (scene.shading.enabled && !iso && !grid_->has_gradients())
    throw InputError(scene.file + ": shading: turned on after prepare (the gradients are made there)");

  // ---- the frame's geometry ----
  Frame f;
  f.view = frame_view;
  View& view = f.view;
  f.perspective = view.projection == Projection::kPerspective;
  f.channels = iso && options_.normals == Normals::kGradientTexture ? 4 : 1;
  f.step = options_.step * scene.reference_length;
  f.grown_lo = volume.world_min() - volume.spacing();
  f.grown_hi = volume.world_max() + volume.spacing();
  const glm::dvec3 centre = 0.5 * (f.grown_lo + f.grown_hi);
  const double radius = 1.01 * glm::length(0.5 * (f.grown_hi - f.grown_lo));
  const double d_centre = glm::dot(centre - view.eye, view.forward);
  view.far = d_centre + radius;
  view.near = f.perspective ? std::max(d_centre - radius, view.far * 1e-4) : d_centre - radius;
  view.clip_from_view = f.perspective
                            ? glm::perspective(2.0 * std::atan(view.tan_half_fov_y), view.aspect(), view.near, view.far)
                            : glm::ortho(-view.half_height * view.aspect(), view.half_height * view.aspect(),
                                         -view.half_height, view.half_height, view.near, view.far);
  f.clip_from_world = view.clip_from_view * view.view_from_world;
  // Only the region the volume covers is swept and read (002 §5).
  double x_lo = 1e300, x_hi = -1e300, y_lo = 1e300, y_hi = -1e300, z_lo = 1e300, z_hi = -1e300, e_max = 0.0, t_lo = 1e300,
         t_hi = -1e300;
  bool behind = false;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 q((c & 1) ? f.grown_hi.x : f.grown_lo.x, (c & 2) ? f.grown_hi.y : f.grown_lo.y,
                       (c & 4) ? f.grown_hi.z : f.grown_lo.z);
    const glm::dvec4 clip = f.clip_from_world * glm::dvec4(q, 1.0);
    behind = behind || clip.w <= 0.0;
    const glm::dvec3 ndc = glm::dvec3(clip) / clip.w;
    x_lo = std::min(x_lo, (ndc.x + 1.0) * 0.5 * view.width);
    x_hi = std::max(x_hi, (ndc.x + 1.0) * 0.5 * view.width);
    y_lo = std::min(y_lo, (1.0 - ndc.y) * 0.5 * view.height);
    y_hi = std::max(y_hi, (1.0 - ndc.y) * 0.5 * view.height);
    z_lo = std::min(z_lo, ndc.z);
    z_hi = std::max(z_hi, ndc.z);
    e_max = std::max(e_max, glm::dot(q - view.eye, view.forward));
    t_lo = std::min(t_lo, glm::dot(q - view.eye, view.forward));
    t_hi = std::max(t_hi, glm::dot(q - view.eye, view.forward));
  }
  if (behind)
    throw InputError(scene.file + ": camera: part of the volume is behind the eye (the perspective sweep needs all of "
                     "it in front of the eye plane)");
  f.x0 = std::clamp(static_cast<int>(std::floor(x_lo)) - 1, 0, view.width);
  const int x1 = std::clamp(static_cast<int>(std::ceil(x_hi)) + 1, 0, view.width);
  f.y0 = std::clamp(static_cast<int>(std::floor(y_lo)) - 1, 0, view.height);
  const int y1 = std::clamp(static_cast<int>(std::ceil(y_hi)) + 1, 0, view.height);
  f.columns = x1 - f.x0;
  f.scanlines = y1 - f.y0;
  if (f.columns <= 0 || f.scanlines <= 0) return image;
  if (!f.perspective) {
    f.k0 = std::floor(t_lo / f.step);
    f.rows = static_cast<int>(std::ceil(t_hi / f.step) - f.k0) + 1;
  } else {
    // Rows uniform in NDC depth, at most `step` apart along any ray: NDC depth is A - B / e (eye
    // depth e), so a row step dz spans e^2 dz / B of depth and 1/cos of that along the ray.
    double cos_min = 1.0;
    for (const auto& [px, py] : {std::pair{0.0, 0.0}, {1.0 * view.width, 0.0}, {0.0, 1.0 * view.height},
                                 {1.0 * view.width, 1.0 * view.height}})
      cos_min = std::min(cos_min, glm::dot(view.pixel_ray(px, py).direction, view.forward));
    const double b = 2.0 * view.far * view.near / (view.far - view.near);
    f.dz = f.step * cos_min * b / (e_max * e_max);
    f.z0 = z_lo;
    f.rows = static_cast<int>(std::ceil((z_hi - z_lo) / f.dz)) + 1;
    f.depth.resize(static_cast<std::size_t>(f.rows));
    const double n = view.near, fa = view.far;
    for (int j = 0; j < f.rows; ++j) {
      const double z = f.z0 + (j + 0.5) * f.dz;
      f.depth[static_cast<std::size_t>(j)] = 2.0 * fa * n / ((fa + n) - z * (fa - n));
    }
  }
  const int max_height = gpu ? context_->info().max_texture_size : 1 << 30;
  if (f.rows > max_height)
    throw InputError(scene.file + ": method.step: " + std::to_string(f.rows) + " samples per ray exceed the " +
                     std::to_string(max_height) + "-row framebuffer");
  const bool buffer_normals = iso && options_.normals == Normals::kBuffer;
  // Buffer normals read the scanlines above and below: each batch also sweeps its two neighbours.
  const int halo = buffer_normals ? 1 : 0;
  const int batch = std::max(1, std::min(options_.batch, max_height / f.rows - 2 * halo));

  raycast::MarchSettings settings = raycast::make_march_settings(scene, options_.step, options_.early_termination);
  settings.light_to_world = light_to_world(view, scene.shading);
  const TransferFunction& tf = scene.transfer_function;
  const float inv_ref = static_cast<float>(1.0 / scene.reference_length);
  const glm::dvec3 upper = grid_->upper();
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  const double pw = 2.0 * view.half_height * view.aspect() / view.width, ph = 2.0 * view.half_height / view.height;

  double grpipe_ms = 0.0, sample_ms = 0.0, comp_ms = 0.0, grad_ms = 0.0;
  std::uint64_t samples = 0, rays = 0;
  std::vector<float> buffer;
  struct Hit {
    int row = -1;        // the sample at or after the crossing
    float fraction = 0;  // crossing between row - 1 (0) and row (1)
    double t = 0;
  };
  std::vector<Hit> hits;
  // Iso with software transparency: the material in front of each pixel's surface.
  const bool software_front = iso && options_.transparent == Transparent::kSoftware;
  std::vector<glm::vec4> fronts;
  for (int first = f.y0; first < f.y0 + f.scanlines; first += batch) {
    const int count = std::min(batch, f.y0 + f.scanlines - first);
    const int s0 = std::max(0, first - halo), s1 = std::min(view.height, first + count + halo);
    const auto t0 = Clock::now();
    if (gpu) resample_gpu(f, s0, s1 - s0, buffer);
    else resample_cpu(f, s0, s1 - s0, buffer);
    const auto t1 = Clock::now();
    (gpu ? grpipe_ms : sample_ms) += ms_between(t0, t1);
    // value(b, j, i) for scanline s0 + b
    auto value = [&](int b, int j, int i) {
      return buffer[((static_cast<std::size_t>(b) * f.rows + j) * f.columns + i) * f.channels + (f.channels - 1)];
    };
    // Front to back over rows [j_first, j_end) of column i of buffer scanline bb, up to t_end: each
    // sample stands for the part of [t_in, t_end] nearer to it than to its neighbours (the
    // reference's weights: a full step inside, partial at the ends).
    auto composite = [&](int bb, int i, int j_first, int j_end, double t_in, double t_end, double inv_cos,
                         const raycast::IndexRay& ir, const glm::vec3& to_viewer, std::uint64_t& n) {
      glm::vec4 acc(0.0f);
      for (int j = j_first; j < j_end && acc.a < settings.early_termination; ++j) {
        const double t = f.t(j, inv_cos);
        if (t > t_end) break;
        const float v = value(bb, j, i);
        ++n;
        if (v == kNoSample) continue;
        glm::vec4 c = tf.evaluate(v);
        if (c.a <= 0.0f) continue;
        const double lo = j == j_first ? t_in : 0.5 * (f.t(j - 1, inv_cos) + t);
        const double mid = j + 1 == j_end ? t_end : 0.5 * (t + f.t(j + 1, inv_cos));
        const double hi = std::min(mid, t_end);
        if (settings.shading && !iso)  // in front of an iso-surface the material is unshaded (002 §6)
          c = glm::vec4(raycast::shade(glm::vec3(c), grid_->gradient(ir.origin + t * ir.direction), to_viewer, settings), c.a);
        const bool full = !f.perspective && j != j_first && j + 1 != j_end && hi == mid;
        acc += (1.0f - acc.a) * (full ? settings.full_step.segment(c) : associated_segment(c, static_cast<float>(hi - lo) * inv_ref));
      }
      return acc;
    };
    hits.assign(static_cast<std::size_t>(count) * f.columns, Hit{});
    fronts.assign(software_front ? hits.size() : 0, glm::vec4(0.0f));
    std::uint64_t batch_samples = 0, batch_rays = 0;
    // One task per pixel of the batch (scanlines times columns), so small batches use every thread.
#pragma omp parallel for schedule(dynamic, 64) num_threads(threads) reduction(+ : batch_samples, batch_rays)
    for (int task = 0; task < count * f.columns; ++task) {
      const int b = task / f.columns, i = task % f.columns;
      const int y = first + b, bb = y - s0;
      {
        const int x = f.x0 + i;
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        const raycast::IndexRay ir = raycast::index_ray(ray, volume.origin(), volume.spacing());
        const raycast::Span chord = raycast::clip_to_box(ir, upper, 0.0);
        if (chord.empty()) continue;
        ++batch_rays;
        const double cos = f.perspective ? glm::dot(ray.direction, view.forward) : 1.0, inv_cos = 1.0 / cos;
        // The samples inside the chord: orthographic, exactly the reference's k = ceil(t_in / step)
        // .. floor(t_out / step).
        int j_first, j_end;
        if (!f.perspective) {
          j_first = static_cast<int>(std::max(0.0, std::ceil(chord.t_in / f.step) - f.k0));
          j_end = static_cast<int>(std::clamp(std::floor(chord.t_out / f.step) - f.k0 + 1.0, 0.0, 1.0 * f.rows));
        } else {
          j_first = f.row_at_or_after(chord.t_in, cos);
          j_end = f.row_at_or_after(chord.t_out, cos);
          if (j_end < f.rows && f.t(j_end, inv_cos) <= chord.t_out) ++j_end;
        }
        const glm::vec3 to_viewer = -glm::vec3(ray.direction);
        if (j_first >= j_end) {
          // A chord shorter than a step, between two rows: the reference's rule, one sample at its
          // midpoint standing for the whole chord (taken on the CPU: no buffer row holds it).
          if (iso) continue;
          const double t = 0.5 * (chord.t_in + chord.t_out);
          glm::vec4 c = tf.evaluate(grid_->sample(ir.origin + t * ir.direction));
          if (settings.shading && c.a > 0.0f)
            c = glm::vec4(raycast::shade(glm::vec3(c), grid_->gradient(ir.origin + t * ir.direction), to_viewer, settings), c.a);
          const glm::vec4 acc = associated_segment(c, static_cast<float>(chord.t_out - chord.t_in) * inv_ref);
          image.at(x, y) = acc + (1.0f - acc.a) * scene.background;
          ++batch_samples;
          continue;
        }
        if (!iso) {
          const glm::vec4 acc = composite(bb, i, j_first, j_end, chord.t_in, chord.t_out, inv_cos, ir, to_viewer, batch_samples);
          image.at(x, y) = acc + (1.0f - acc.a) * scene.background;
        } else {
          // The first change of inside-ness from the chord's first sample, linearly placed.
          float prev = value(bb, j_first, i);
          const bool inside = prev != kNoSample && raycast::inside_iso(prev, settings.iso_value);
          ++batch_samples;
          for (int j = j_first + 1; j < j_end; ++j) {
            const float v = value(bb, j, i);
            ++batch_samples;
            if (v == kNoSample || prev == kNoSample) {
              prev = v;
              continue;
            }
            if (raycast::inside_iso(v, settings.iso_value) != inside) {
              Hit& h = hits[static_cast<std::size_t>(b) * f.columns + i];
              h.row = j;
              h.fraction = std::clamp((settings.iso_value - prev) / (v - prev), 0.0f, 1.0f);
              const double ta = f.t(j - 1, inv_cos), tb = f.t(j, inv_cos);
              h.t = ta + (tb - ta) * h.fraction;
              break;
            }
            prev = v;
          }
          if (software_front) {
            const Hit& h = hits[static_cast<std::size_t>(b) * f.columns + i];
            const glm::vec4 acc = composite(bb, i, j_first, j_end, chord.t_in, h.row >= 0 ? h.t : chord.t_out, inv_cos, ir,
                                            to_viewer, batch_samples);
            fronts[static_cast<std::size_t>(b) * f.columns + i] = acc;
            if (h.row < 0) image.at(x, y) = acc + (1.0f - acc.a) * scene.background;
          }
        }
      }
    }
    samples += batch_samples;
    rays += batch_rays;
    const auto t2 = Clock::now();
    comp_ms += ms_between(t1, t2);
    if (!iso) continue;
    // Normals and shading of the hits (002 §3): smooth (grid gradients at the 8 neighbours, cached
    // per scanline), buffer differences, or the resampled gradient texture.
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (int b = 0; b < count; ++b) {
      const int y = first + b, bb = y - s0;
      std::unordered_map<std::size_t, glm::vec3> cache;  // this scanline's grid gradients
      for (int i = 0; i < f.columns; ++i) {
        const Hit& h = hits[static_cast<std::size_t>(b) * f.columns + i];
        if (h.row < 0) continue;
        const int x = f.x0 + i;
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        glm::vec3 g(0.0f);
        if (options_.normals == Normals::kSmooth) {
          const raycast::IndexRay ir = raycast::index_ray(ray, volume.origin(), volume.spacing());
          const raycast::detail::Trilinear w = raycast::detail::locate(ir.origin + h.t * ir.direction, volume.dims());
          const glm::ivec3 d = volume.dims();
          glm::vec3 corner[8];
          for (int c = 0; c < 8; ++c) {
            const std::size_t at = w.base + ((c & 1) ? w.dx : 0) + ((c & 2) ? w.dy : 0) + ((c & 4) ? w.dz : 0);
            auto it = cache.find(at);
            if (it == cache.end()) {
              const glm::ivec3 v(static_cast<int>(at % static_cast<std::size_t>(d.x)),
                                 static_cast<int>(at / static_cast<std::size_t>(d.x) % static_cast<std::size_t>(d.y)),
                                 static_cast<int>(at / (static_cast<std::size_t>(d.x) * d.y)));
              it = cache.emplace(at, central_difference_gradient(grid_->samples(), d, volume.spacing(), v)).first;
            }
            corner[c] = it->second;
          }
          // Trilinear in the same order as the grid's own interpolation (raycast::detail::interpolate).
          const glm::vec3 c00 = corner[0] + (corner[1] - corner[0]) * w.fx, c10 = corner[2] + (corner[3] - corner[2]) * w.fx;
          const glm::vec3 c01 = corner[4] + (corner[5] - corner[4]) * w.fx, c11 = corner[6] + (corner[7] - corner[6]) * w.fx;
          const glm::vec3 c0 = c00 + (c10 - c00) * w.fy, c1 = c01 + (c11 - c01) * w.fy;
          g = c0 + (c1 - c0) * w.fz;
        } else if (options_.normals == Normals::kGradientTexture) {
          const float* a = &buffer[((static_cast<std::size_t>(bb) * f.rows + h.row - 1) * f.columns + i) * 4];
          const float* c = &buffer[((static_cast<std::size_t>(bb) * f.rows + h.row) * f.columns + i) * 4];
          g = glm::vec3(a[0], a[1], a[2]) * (1.0f - h.fraction) + glm::vec3(c[0], c[1], c[2]) * h.fraction;
        } else {
          // Central differences in the buffers at the nearer sample: along the scanline (pixel
          // width), along the rays (step), across scanlines (the neighbours' buffers).
          const int j = h.fraction < 0.5f ? h.row - 1 : h.row;
          auto at = [&](int sb, int sj, int si) -> std::optional<float> {
            if (sb < 0 || sb >= s1 - s0 || sj < 0 || sj >= f.rows || si < 0 || si >= f.columns) return std::nullopt;
            const float v = value(sb, sj, si);
            return v == kNoSample ? std::nullopt : std::optional<float>(v);
          };
          auto diff = [&](std::optional<float> lo, std::optional<float> hi, std::optional<float> mid, double spacing) {
            if (lo && hi) return static_cast<float>((*hi - *lo) / (2.0 * spacing));
            if (hi && mid) return static_cast<float>((*hi - *mid) / spacing);
            if (lo && mid) return static_cast<float>((*mid - *lo) / spacing);
            return 0.0f;
          };
          const auto mid = at(bb, j, i);
          const float gx = diff(at(bb, j, i - 1), at(bb, j, i + 1), mid, pw);
          const float gt = diff(at(bb, j - 1, i), at(bb, j + 1, i), mid, f.step);
          const float gy = diff(at(bb + 1, j, i), at(bb - 1, j, i), mid, ph);  // row y - 1 is above
          g = glm::vec3(view.right) * gx + glm::vec3(view.forward) * gt + glm::vec3(view.up) * gy;
        }
        glm::vec3 color = settings.iso_color;
        if (settings.shading) color = raycast::shade(color, g, -glm::vec3(ray.direction), settings);
        glm::vec4 pixel(color, 1.0f);
        if (software_front) {
          const glm::vec4 front = fronts[static_cast<std::size_t>(b) * f.columns + i];
          pixel = front + (1.0f - front.a) * pixel;
        }
        image.at(x, y) = pixel;
        hit_t_[static_cast<std::size_t>(y) * view.width + x] = h.t;
      }
    }
    grad_ms += ms_between(t2, Clock::now());
  }
  if (zbuffer) {
    const auto t0 = Clock::now();
    image = zbuffer_pass(f, image);
    grpipe_ms += ms_between(t0, Clock::now());
  }
  stats.samples += samples;
  stats.rays += rays;
  stats.phases_ms.emplace_back("grpipe", grpipe_ms);
  stats.phases_ms.emplace_back("sample", sample_ms);
  stats.phases_ms.emplace_back("comp", comp_ms);
  stats.phases_ms.emplace_back("grad", grad_ms);
  stats.phases_ms.emplace_back("other", ms_between(start, Clock::now()) - grpipe_ms - sample_ms - comp_ms - grad_ms);
  return image;
}

void register_methods() {
  register_method("sweep",
                  "Textured sweep-planes (002): the GPU resamples one plane per scanline, the CPU composites.\n"
                  "  step                    sample spacing along the rays, reference lengths (default 0.25)\n"
                  "  early_termination       dvr: stop a ray at this opacity (default 1 = off)\n"
                  "  resampling              gpu (default) or cpu (the same samples, software: 002's SW column)\n"
                  "  normals                 iso: smooth (default: grid gradients at the 8 neighbours),\n"
                  "                          buffer (differences in the sweep buffers; orthographic), gradient_texture\n"
                  "  batch                   scanlines per framebuffer read (default 16)\n"
                  "  perspective_correction  false: screen-linear interpolation, 002 §5's caveat (default true)\n",
                  [](const MethodOptions& o) { return std::make_unique<SweepRenderer>(parse_sweep_options(o)); });
}

}  // namespace hvr::sweep
