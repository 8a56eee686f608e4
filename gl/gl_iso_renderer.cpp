// gl-iso (004 §3): alpha-test iso-surfaces by view-aligned 3D-texture slicing, front to back on the
// slice3d lattice (t = k * step from the eye plane), the depth test keeping the first sample per
// pixel that passes; shading in image space afterwards. World space on the CPU; the shaders map
// world to texture coordinates. The passes of one frame (docs/gl-iso.md):
//   1 boundary depth  the box's faces write the depth one slice spacing behind the entry point
//   2 boundary mark   slices with the alpha test; those in front of (1) set the stencil bit: rays
//                     whose first sample is inside the surface
//   3 exterior        slices with the alpha test (s >= iso) where the bit is clear
//   4 interior        slices with the reversed test (s < iso) where the bit is set
//   5 shading         gradient: the colour-matrix pass over the framebuffer of gradients;
//                     gradient-less: the material at the surface points, there shifted toward the
//                     light and toward the viewer, subtracted by blending, then scaled and biased
// side "exterior" runs pass 3 alone over every pixel (the paper's single pass), "interior" 1, 2, 4;
// boundary "faces" replaces 1 and 2 by the box's textured front faces. Under a clip, 3 and 4 run
// slice by slice after the stencil clip's passes (004 §2.1).
#include "gl/gl_iso_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>

#include "core/errors.h"
#include "core/json_reader.h"
#include "gl/compositing.h"
#include "gl/errors.h"
#include "gl/framebuffer.h"
#include "gl/state_scope.h"

namespace hvr::gl {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Per-pass wall time: waits for the GL, then books the time since the last mark to `phase`.
struct Phases {
  std::vector<std::pair<std::string, double>>& out;
  Clock::time_point mark = Clock::now();
  void book(const char* phase) {
    glFinish();
    out.emplace_back(phase, ms_since(mark));
    mark = Clock::now();
  }
};

// The stencil bit of pass 2: the ray's first slice sample lies inside the surface.
constexpr GLuint kInsideBit = 0x01;
constexpr int kGainBins = 256;


void set_nearest_2d() {
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

void attach(const Framebuffer& f, const Texture& color, const Texture& depth_stencil) {
  attach_color_and_depth_stencil(f, color, depth_stencil, "gl-iso");
}

void uniform3(GLuint p, const char* name, const glm::dvec3& v) {
  glUniform3f(glGetUniformLocation(p, name), static_cast<float>(v.x), static_cast<float>(v.y), static_cast<float>(v.z));
}

// A normalised value in [0, 1] as a texel of `max` levels.
template <class T>
T quantise(float s, float max) {
  return static_cast<T>(std::lround(std::clamp(s, 0.0f, 1.0f) * max));
}

// One brick's texels, x fastest: the value texel (raw integer, or the normalised value quantised),
// preceded, for the gradient texture, by the unit gradient encoded as 0.5 n + 0.5 (004 §3: "scaled
// and translated by a factor of 0.5" into the range a texture holds).
template <class T>
std::vector<T> brick_texels(const Volume& volume, const BrickExtent& b, const std::vector<float>& normalised,
                            const std::vector<glm::vec3>& gradients, bool raw, bool rgba) {
  const float max = static_cast<float>(std::numeric_limits<T>::max());
  const glm::ivec3 d = volume.dims(), n = b.hi - b.lo + 1;
  std::vector<T> out(static_cast<std::size_t>(n.x) * n.y * n.z * (rgba ? 4 : 1));
  const T* raw_values = raw ? volume.values<T>().data() : nullptr;
  std::size_t o = 0;
  for (int k = b.lo.z; k <= b.hi.z; ++k)
    for (int j = b.lo.y; j <= b.hi.y; ++j)
      for (int i = b.lo.x; i <= b.hi.x; ++i) {
        const std::size_t v = (static_cast<std::size_t>(k) * d.y + j) * d.x + i;
        if (rgba) {
          const glm::vec3 g = gradients[v];
          const float len = glm::length(g);
          // A zero gradient encodes the zero vector: ambient only (docs/gl-iso.md).
          const glm::vec3 unit = len > 1e-12f ? g / len : glm::vec3(0.0f);
          for (int c = 0; c < 3; ++c) out[o++] = quantise<T>(0.5f * unit[c] + 0.5f, max);
        }
        out[o++] = raw ? raw_values[v] : quantise<T>(normalised[v], max);
      }
  return out;
}

template <class T>
void upload_texels(const std::vector<T>& texels, glm::ivec3 n, bool rgba) {
  constexpr bool byte = sizeof(T) == 1;
  const GLint internal = rgba ? (byte ? GL_RGBA8 : GL_RGBA16) : (byte ? GL_R8 : GL_R16);
  glTexImage3D(GL_TEXTURE_3D, 0, internal, n.x, n.y, n.z, 0, rgba ? GL_RGBA : GL_RED,
               byte ? GL_UNSIGNED_BYTE : GL_UNSIGNED_SHORT, texels.data());
}

// The box as 12 triangles, counter-clockwise seen from outside (GL's front faces).
std::vector<float> box_triangles(const glm::dvec3& lo, const glm::dvec3& hi) {
  std::vector<float> out;
  auto corner = [&](int c) {
    return glm::vec3(static_cast<float>((c & 1) ? hi.x : lo.x), static_cast<float>((c & 2) ? hi.y : lo.y),
                     static_cast<float>((c & 4) ? hi.z : lo.z));
  };
  // Each face as the corners with one axis bit fixed, in the order 00, 10, 11, 01 of the next two
  // axes (cyclically): counter-clockwise about +axis, so reversed on the low side.
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      const int a1 = 1 << ((axis + 1) % 3), a2 = 1 << ((axis + 2) % 3), fixed = side ? (1 << axis) : 0;
      int quad[4] = {fixed, fixed | a1, fixed | a1 | a2, fixed | a2};
      if (side == 0) std::swap(quad[1], quad[3]);
      for (const int q : {quad[0], quad[1], quad[2], quad[0], quad[2], quad[3]}) {
        const glm::vec3 p = corner(q);
        out.insert(out.end(), {p.x, p.y, p.z});
      }
    }
  return out;
}

}  // namespace

// The frame's targets, made anew when the image size changes. One depth/stencil texture shared by
// every framebuffer: the payload (what the surface passes write: gradients, texture coordinates),
// the forward differences, and the output.
struct GlIsoRenderer::Targets {
  int width = 0, height = 0;
  Texture depth_stencil, payload, difference, output;
  Framebuffer payload_fbo, difference_fbo, output_fbo;

  Targets(int w, int h) : width(w), height(h) {
    glActiveTexture(GL_TEXTURE0);
    for (const Texture* t : {&payload, &difference, &output}) {
      glBindTexture(GL_TEXTURE_2D, t->id());
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, w, h, 0, GL_RGBA, GL_FLOAT, nullptr);
      set_nearest_2d();
    }
    glBindTexture(GL_TEXTURE_2D, depth_stencil.id());
    // Float depth: the hit distance read back from it is exact to float precision.
    glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH32F_STENCIL8, w, h, 0, GL_DEPTH_STENCIL, GL_FLOAT_32_UNSIGNED_INT_24_8_REV,
                 nullptr);
    set_nearest_2d();
    attach(payload_fbo, payload, depth_stencil);
    attach(difference_fbo, difference, depth_stencil);
    attach(output_fbo, output, depth_stencil);
    check("gl-iso: create the " + std::to_string(w) + "x" + std::to_string(h) + " targets");
  }
};

GlIsoOptions parse_gl_iso_options(const MethodOptions& options) {
  GlIsoOptions o;
  JsonReader r(options.json, options.file, "method");
  o.shading = r.choice("shading", "gradient", {"gradient", "gradientless"}) == "gradient" ? GlIsoShading::kGradient
                                                                                         : GlIsoShading::kGradientless;
  const std::string side = r.choice("side", "both", {"both", "exterior", "interior"});
  o.side = side == "both" ? GlIsoSide::kBoth : side == "exterior" ? GlIsoSide::kExterior : GlIsoSide::kInterior;
  o.boundary = r.choice("boundary", "slices", {"slices", "faces"}) == "slices" ? GlIsoBoundary::kSlices
                                                                               : GlIsoBoundary::kFaces;
  if (r.has("boundary") && o.side == GlIsoSide::kExterior)
    r.fail("boundary", "is used only with side = \"both\" or \"interior\"");
  o.step = r.number("step", o.step, 1e-3, 16.0);
  o.slices = r.integer("slices", 0, 0, 100000);
  o.difference_step = r.number("difference_step", o.difference_step, 1e-3, 16.0);
  o.gain = r.number("gain", 0.0, 1e-6, 1e9);
  for (const char* key : {"difference_step", "gain"})
    if (r.has(key) && o.shading != GlIsoShading::kGradientless)
      r.fail(key, "is used only with shading = \"gradientless\"");
  o.bits = r.integer("bits", 0, 8, 16);
  if (o.bits != 0 && o.bits != 8 && o.bits != 16) r.fail("bits", "must be 8 or 16, not " + std::to_string(o.bits));
  o.max_texture_size = r.integer("max_texture_size", 0, 2, 65536);
  r.finish();
  o.context = parse_context_kind(options.gl, "--gl");
  return o;
}

GlIsoRenderer::GlIsoRenderer(const GlIsoOptions& options)
    : context_(shared_context(options.context)), options_(options) {}

GlIsoRenderer::~GlIsoRenderer() {
  if (context_) context_->make_current();  // the GL objects below are deleted in this context
}

void GlIsoRenderer::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  require_support(scene, name(), {.clip = true});
  if (scene.mode != Mode::kIso)
    throw InputError(scene.file + ": mode: gl-iso renders iso-surfaces (mode \"iso\"), not \"" +
                     std::string(to_string(scene.mode)) + "\"");
  context_->make_current();
  scene_ = &scene;
  bricks_.clear();
  texture_bytes_ = 0;
  gradient_by_value_.clear();
  clip_.reset();
  if (scene.clip) {
    clip_.emplace();
    clip_->prepare(*scene.clip);
  }
  const Volume& volume = *scene.volume;
  empty_domain_ = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  // Each variant builds only its own texture: RGBA for gradient shading, one channel otherwise.
  gradient_texture_ = scene.shading.enabled && options_.shading == GlIsoShading::kGradient;
  forward_difference_ = scene.shading.enabled && options_.shading == GlIsoShading::kGradientless;
  if (empty_domain_) return;
  const glm::ivec3 d = volume.dims();
  const int bits = options_.bits > 0 ? options_.bits : volume.type() == ScalarType::kUint8 ? 8 : 16;
  // Integer data of the texture's width goes up raw and the shader normalises it, as slice3d does;
  // anything else is normalised (and sanitised) on the CPU and quantised to `bits`.
  const bool raw = (bits == 8 && volume.type() == ScalarType::kUint8) ||
                   (bits == 16 && volume.type() == ScalarType::kUint16);
  const bool auto_gain = forward_difference_ && options_.gain <= 0.0;
  std::vector<float> normalised;
  if (!raw || gradient_texture_ || auto_gain) normalised = normalised_samples(volume, scene.window);
  std::vector<glm::vec3> gradients;
  if (gradient_texture_ || auto_gain) gradients = central_difference_gradients(normalised, d, volume.spacing());
  if (auto_gain) {
    // Mean |grad s| per value bin: the forward difference measures |grad s| d (N.L), and a new
    // iso-value only looks its bin up.
    std::vector<double> sum(kGainBins, 0.0);
    std::vector<std::size_t> count(kGainBins, 0);
    for (std::size_t i = 0; i < normalised.size(); ++i) {
      const int bin = std::min(kGainBins - 1, static_cast<int>(normalised[i] * kGainBins));
      sum[static_cast<std::size_t>(bin)] += glm::length(gradients[i]);
      ++count[static_cast<std::size_t>(bin)];
    }
    gradient_by_value_.assign(kGainBins, -1.0f);  // -1: no voxel in the bin
    for (std::size_t b = 0; b < sum.size(); ++b)
      if (count[b] > 0) gradient_by_value_[b] = static_cast<float>(sum[b] / static_cast<double>(count[b]));
    if (!gradient_texture_) gradients = {};
  }
  if (raw) {
    const ValueMapping mapping = value_mapping(volume, scene.window);
    value_scale_ = mapping.scale;
    value_offset_ = mapping.offset;
  } else {
    value_scale_ = 1.0f;
    value_offset_ = 0.0f;
  }
  const int driver_limit = context_->info().max_3d_texture_size;
  const int limit = options_.max_texture_size > 0 ? std::min(options_.max_texture_size, driver_limit) : driver_limit;
  grid_ = make_brick_grid(d, limit, scene.volume_name);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glActiveTexture(GL_TEXTURE0);
  bricks_.reserve(grid_.extents.size());
  const std::size_t channel_bytes = bits / 8;
  for (const BrickExtent& extent : grid_.extents) {
    Brick brick;
    brick.extent = extent;
    const glm::ivec3 n = extent.hi - extent.lo + 1;
    glBindTexture(GL_TEXTURE_3D, brick.texture.id());
    const bool rgba = gradient_texture_;
    if (bits == 8) upload_texels(brick_texels<std::uint8_t>(volume, extent, normalised, gradients, raw, rgba), n, rgba);
    else upload_texels(brick_texels<std::uint16_t>(volume, extent, normalised, gradients, raw, rgba), n, rgba);
    set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
    check("gl-iso: upload brick " + std::to_string(bricks_.size() + 1) + "/" + std::to_string(grid_.extents.size()));
    texture_bytes_ += static_cast<std::size_t>(n.x) * n.y * n.z * channel_bytes * (gradient_texture_ ? 4 : 1);
    bricks_.push_back(std::move(brick));
  }
}

std::vector<std::pair<std::string, double>> GlIsoRenderer::prepare_stats() const {
  return {{"texture bytes", static_cast<double>(texture_bytes_)}, {"bricks", static_cast<double>(bricks_.size())}};
}

void GlIsoRenderer::draw_bricks(GLuint p, const Buffer& vertices,
                                const std::vector<std::pair<GLint, GLsizei>>& ranges) const {
  const Volume& volume = *scene_->volume;
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices.id());
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  glActiveTexture(GL_TEXTURE0);
  glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
  for (std::size_t index = 0; index < bricks_.size(); ++index) {
    const auto [first, count] = ranges[index];
    if (count == 0) continue;
    const Brick& brick = bricks_[index];
    set_brick_uniforms(p, volume, brick.extent);
    // World -> this brick's texture coordinates: voxel centres on texel centres.
    const BrickBoxes boxes = brick_boxes(volume, brick.extent);
    const glm::dvec3 n(brick.extent.hi - brick.extent.lo + 1);
    uniform3(p, "u_texture_from_world_scale", 1.0 / (volume.spacing() * n));
    uniform3(p, "u_texture_from_world_offset", (-boxes.lo / volume.spacing() + 0.5) / n);
    glBindTexture(GL_TEXTURE_3D, brick.texture.id());
    glDrawArrays(GL_TRIANGLES, first, count);
  }
}

void GlIsoRenderer::draw_clipped(GLuint exterior, GLuint interior, bool mark, const View& view) {
  const Volume& volume = *scene_->volume;
  const StencilTest kept = clip_->kept_test();
  // The side's bit (when marked) and the clip's "kept", in one test.
  auto test = [&](GLint side_ref, bool with_clip) {
    glEnable(GL_STENCIL_TEST);
    const GLuint mask = (mark ? kInsideBit : 0u) | (with_clip ? kept.mask : 0u);
    glStencilFunc(mask == 0 ? GL_ALWAYS : GL_EQUAL, (mark ? side_ref : 0) | (with_clip ? kept.ref : 0),
                  mask == 0 ? 0xFFu : mask);
    glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
    glStencilMask(0);
  };
  auto draw = [&](GLint first, GLsizei count, bool with_clip) {
    if (exterior != 0) {
      glUseProgram(exterior);
      test(0, with_clip);
      glDrawArrays(GL_TRIANGLES, first, count);
    }
    if (interior != 0) {
      glUseProgram(interior);
      test(static_cast<GLint>(kInsideBit), with_clip);
      glDrawArrays(GL_TRIANGLES, first, count);
    }
  };
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, slice_vertices_.id());
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  glActiveTexture(GL_TEXTURE0);
  for (std::size_t index = 0; index < bricks_.size(); ++index) {
    const std::vector<SliceRange>& ranges = slice_ranges_[index];
    if (ranges.empty()) continue;
    const Brick& brick = bricks_[index];
    const BrickBoxes boxes = brick_boxes(volume, brick.extent);
    const glm::dvec3 n(brick.extent.hi - brick.extent.lo + 1);
    for (const GLuint p : {exterior, interior}) {
      if (p == 0) continue;
      glUseProgram(p);
      glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
      set_brick_uniforms(p, volume, brick.extent);
      uniform3(p, "u_texture_from_world_scale", 1.0 / (volume.spacing() * n));
      uniform3(p, "u_texture_from_world_offset", (-boxes.lo / volume.spacing() + 0.5) / n);
    }
    glBindTexture(GL_TEXTURE_3D, brick.texture.id());
    clip_->draw_slices(view.forward, ranges, slice_vertex_data_.data(), draw);
  }
}

void GlIsoRenderer::upload_box(const glm::dvec3& lo, const glm::dvec3& hi) const {
  const std::vector<float> box = box_triangles(lo, hi);
  glBindBuffer(GL_ARRAY_BUFFER, box_vertices_.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(box.size() * sizeof(float)), box.data(), GL_STREAM_DRAW);
}

void GlIsoRenderer::draw_screen_pass() const {
  glBindVertexArray(screen_vertex_array_.id());  // no attributes: the vertex shader uses gl_VertexID
  glDrawArrays(GL_TRIANGLES, 0, 3);
}

Image GlIsoRenderer::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  context_->make_current();
  const Scene& scene = *scene_;
  last_view_ = view;
  if (empty_domain_) {
    targets_.reset();
    return Image(view.width, view.height, scene.background);
  }
  Phases phases{stats.phases_ms};
  const Volume& volume = *scene.volume;
  // Pass 1 needs the box's front faces where a ray enters: with the eye inside the box, or the near
  // plane cutting it, a ray starts without one and passes 2-4 would see the wrong start state.
  {
    const glm::dvec3 box_lo = volume.world_min(), box_hi = volume.world_max();
    double nearest = std::numeric_limits<double>::infinity();
    for (int c = 0; c < 8; ++c) {
      const glm::dvec3 q((c & 1) ? box_hi.x : box_lo.x, (c & 2) ? box_hi.y : box_lo.y, (c & 4) ? box_hi.z : box_lo.z);
      nearest = std::min(nearest, glm::dot(q - view.eye, view.forward));
    }
    if (!(nearest > view.near))
      throw InputError(scene.file + ": camera: gl-iso needs the volume's box in front of the near plane, and the eye "
                       "is inside the box or too close to it (raycast renders such views)");
  }
  StateScope state;
  if (!targets_ || targets_->width != view.width || targets_->height != view.height)
    targets_ = std::make_unique<Targets>(view.width, view.height);
  const Targets& t = *targets_;

  // Slices front to back on the lattice, each brick's in one range of one buffer.
  const glm::dvec3 lo = volume.world_min(), hi = volume.world_max();
  const double step =
      options_.slices > 0 ? glm::length(hi - lo) / options_.slices : options_.step * scene.reference_length;
  std::vector<float>& vertices = slice_vertex_data_;
  vertices.clear();
  brick_ranges_.assign(bricks_.size(), {0, 0});
  slice_ranges_.assign(bricks_.size(), {});
  std::uint64_t slice_count = 0;
  for (std::size_t index = 0; index < bricks_.size(); ++index) {
    const BrickBoxes boxes = brick_boxes(volume, bricks_[index].extent);
    const std::vector<double> offsets = view_slice_offsets(boxes.cut_lo, boxes.cut_hi, view, step);
    const std::size_t first = vertices.size() / 3;
    for (auto it = offsets.rbegin(); it != offsets.rend(); ++it) {
      const std::size_t before = vertices.size() / 3;
      append_plane_polygon(boxes.cut_lo, boxes.cut_hi, view.forward, *it, view.right, view.up, vertices);
      if (vertices.size() / 3 > before)
        slice_ranges_[index].push_back(
            {*it, static_cast<GLint>(before), static_cast<GLsizei>(vertices.size() / 3 - before)});
    }
    slice_count += offsets.size();
    brick_ranges_[index] = {static_cast<GLint>(first), static_cast<GLsizei>(vertices.size() / 3 - first)};
  }
  glBindBuffer(GL_ARRAY_BUFFER, slice_vertices_.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(),
               GL_STREAM_DRAW);

  const bool shaded = gradient_texture_ || forward_difference_;
  const bool mark = options_.side != GlIsoSide::kExterior;
  const glm::mat4 clip_from_world(view.clip_from_view * view.view_from_world);
  const glm::dvec3 volume_scale = 1.0 / (volume.spacing() * glm::dvec3(volume.dims()));
  const glm::dvec3 volume_offset = (-lo / volume.spacing() + 0.5) / glm::dvec3(volume.dims());
  auto slice_program = [&](bool reversed) {
    const GLuint p = slice_programs_
                         .get({{"HVR_REVERSED", reversed}, {"HVR_GRADIENT", gradient_texture_},
                               {"HVR_COORDS", forward_difference_}})
                         .id();
    glUseProgram(p);
    glUniformMatrix4fv(glGetUniformLocation(p, "u_clip_from_world"), 1, GL_FALSE, &clip_from_world[0][0]);
    glUniform1f(glGetUniformLocation(p, "u_value_scale"), value_scale_);
    glUniform1f(glGetUniformLocation(p, "u_value_offset"), value_offset_);
    glUniform1f(glGetUniformLocation(p, "u_iso"), scene.iso_value);
    glUniform3f(glGetUniformLocation(p, "u_iso_color"), scene.iso_color.r, scene.iso_color.g, scene.iso_color.b);
    uniform3(p, "u_volume_from_world_scale", volume_scale);
    uniform3(p, "u_volume_from_world_offset", volume_offset);
    uniform3(p, "u_eye", view.eye);
    uniform3(p, "u_forward", view.forward);
    glUniform1i(glGetUniformLocation(p, "u_perspective"), view.projection == Projection::kPerspective);
    return p;
  };

  // The surface passes draw into the payload when a shading pass follows, else into the output.
  glBindFramebuffer(GL_FRAMEBUFFER, t.output_fbo.id());
  glViewport(0, 0, t.width, t.height);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthMask(GL_TRUE);
  glStencilMask(0xFF);
  glClearColor(scene.background.r, scene.background.g, scene.background.b, scene.background.a);
  glClearDepth(1.0);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT);
  if (shaded) {
    glBindFramebuffer(GL_FRAMEBUFFER, t.payload_fbo.id());
    glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
    glClear(GL_COLOR_BUFFER_BIT);
  }
  glDisable(GL_BLEND);
  glDisable(GL_CULL_FACE);
  glEnable(GL_DEPTH_TEST);
  Query fragments;
  glBeginQuery(GL_SAMPLES_PASSED, fragments.id());
  if (mark) {
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    const std::vector<std::pair<GLint, GLsizei>> whole_box(bricks_.size(), {0, 36});
    if (options_.boundary == GlIsoBoundary::kSlices) {
      // Pass 1: the depth right behind the first intersection with the box.
      glDisable(GL_STENCIL_TEST);
      glDepthFunc(GL_LESS);
      const GLuint p = boundary_program_.get({}).id();
      glUseProgram(p);
      glUniformMatrix4fv(glGetUniformLocation(p, "u_clip_from_world"), 1, GL_FALSE, &clip_from_world[0][0]);
      const glm::mat4 clip_from_view(view.clip_from_view);
      glUniformMatrix4fv(glGetUniformLocation(p, "u_clip_from_view"), 1, GL_FALSE, &clip_from_view[0][0]);
      uniform3(p, "u_eye", view.eye);
      uniform3(p, "u_forward", view.forward);
      glUniform1f(glGetUniformLocation(p, "u_behind"), static_cast<float>(step));
      upload_box(lo, hi);
      glBindVertexArray(vertex_array_.id());
      glEnableVertexAttribArray(0);
      glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
      glDrawArrays(GL_TRIANGLES, 0, 36);
      // Pass 2: structures at the boundary pass the depth test there and set the stencil bit.
      glDepthMask(GL_FALSE);
      glEnable(GL_STENCIL_TEST);
      glStencilFunc(GL_ALWAYS, static_cast<GLint>(kInsideBit), kInsideBit);
      glStencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
      glStencilMask(kInsideBit);
      draw_bricks(slice_program(false), slice_vertices_, brick_ranges_);
      glDepthMask(GL_TRUE);
      glClear(GL_DEPTH_BUFFER_BIT);
    } else {
      // Passes 1 + 2 at zero thickness: the box's front faces, textured, with the alpha test set
      // the bit where the ray enters inside. The box is shrunk by 1e-3 voxel so that the bricks'
      // position test sees every face fragment inside the domain.
      glDisable(GL_DEPTH_TEST);
      glEnable(GL_CULL_FACE);
      glCullFace(GL_BACK);
      glEnable(GL_STENCIL_TEST);
      glStencilFunc(GL_ALWAYS, static_cast<GLint>(kInsideBit), kInsideBit);
      glStencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
      glStencilMask(kInsideBit);
      const glm::dvec3 inset = 1e-3 * volume.spacing();
      upload_box(lo + inset, hi - inset);
      draw_bricks(slice_program(false), box_vertices_, whole_box);
      glDisable(GL_CULL_FACE);
      glEnable(GL_DEPTH_TEST);
    }
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  }
  phases.book("boundary");  // with the frame's set-up: slice polygons, clears
  glStencilMask(0);
  glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
  glDepthFunc(GL_LESS);
  glDepthMask(GL_TRUE);
  if (clip_) {
    // Clipped (004 §2.1): per slice plane, the clip geometry's cross-section goes into its stencil
    // bit, then passes 3 and 4 draw that slice where it is kept. The boundary mark above is not
    // clipped: the search starts from the state at the ray's entry into the domain, clipped or not
    // (docs/stencil-clip.md), and a kept sample past a clipped one with the other state is the cap.
    clip_->begin_frame(clip_from_world);
    const GLuint exterior = options_.side != GlIsoSide::kInterior ? slice_program(false) : 0;
    const GLuint interior = mark ? slice_program(true) : 0;
    draw_clipped(exterior, interior, mark, view);
    clip_->end();
    phases.book("clipped surfaces");
  } else {
    if (options_.side != GlIsoSide::kInterior) {
      // Pass 3: the alpha test where the ray starts outside (everywhere for the single pass).
      if (mark) glStencilFunc(GL_EQUAL, 0, kInsideBit);
      else glDisable(GL_STENCIL_TEST);
      draw_bricks(slice_program(false), slice_vertices_, brick_ranges_);
      phases.book("exterior");
    }
    if (mark) {
      // Pass 4: the reversed alpha test where the ray starts inside.
      glEnable(GL_STENCIL_TEST);
      glStencilFunc(GL_EQUAL, static_cast<GLint>(kInsideBit), kInsideBit);
      draw_bricks(slice_program(true), slice_vertices_, brick_ranges_);
      phases.book("interior");
    }
  }
  glEndQuery(GL_SAMPLES_PASSED);

  // Pass 5: shading, over the pixels holding a surface point (the far-plane triangle with
  // GL_GREATER). Lighting is two-sided (docs/optical-model.md): the normal faces the viewer.
  glDepthFunc(GL_GREATER);
  glDepthMask(GL_FALSE);
  glDisable(GL_STENCIL_TEST);
  const Shading& phong = scene.shading;
  const glm::vec3 color = scene.iso_color;
  if (gradient_texture_) {
    glBindFramebuffer(GL_FRAMEBUFFER, t.output_fbo.id());
    const GLuint p = color_matrix_program_.get({}).id();
    glUseProgram(p);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, t.payload.id());
    glUniform1i(glGetUniformLocation(p, "u_framebuffer"), 0);
    // The colour matrix of 004 §3, right to left: decode 0.5 n + 0.5 to n (the surface pass has
    // turned n toward the viewer), the model rotation world -> view, and the light direction in
    // each colour row.
    glm::mat4 decode(2.0f);
    decode[3] = glm::vec4(-1.0f, -1.0f, -1.0f, 1.0f);
    const glm::mat4 rotation(glm::mat3(glm::mat4(view.view_from_world)));
    const glm::vec3 l = -glm::normalize(phong.light_direction_view);  // toward the light, view space
    glm::mat4 light(0.0f);
    for (int row = 0; row < 3; ++row)
      for (int col = 0; col < 3; ++col) light[col][row] = l[col];
    light[3][3] = 1.0f;
    const glm::mat4 color_matrix = light * rotation * decode;
    glUniformMatrix4fv(glGetUniformLocation(p, "u_color_matrix"), 1, GL_FALSE, &color_matrix[0][0]);
    glUniform4f(glGetUniformLocation(p, "u_scale"), color.r * phong.diffuse, color.g * phong.diffuse,
                color.b * phong.diffuse, 0.0f);
    glUniform4f(glGetUniformLocation(p, "u_bias"), color.r * phong.ambient, color.g * phong.ambient,
                color.b * phong.ambient, 1.0f);
    draw_screen_pass();
  }
  if (forward_difference_) {
    const double delta = options_.difference_step * scene.reference_length;  // world units
    const glm::vec3 to_light = light_to_world(view, phong);
    glBindFramebuffer(GL_FRAMEBUFFER, t.difference_fbo.id());
    glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    const GLuint p = pixel_texture_program_.get({}).id();
    glUseProgram(p);
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_2D, t.payload.id());
    glUniform1i(glGetUniformLocation(p, "u_coordinates"), 1);
    glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
    glUniform1f(glGetUniformLocation(p, "u_value_scale"), value_scale_);
    glUniform1f(glGetUniformLocation(p, "u_value_offset"), value_offset_);
    uniform3(p, "u_dims", glm::dvec3(volume.dims()));
    uniform3(p, "u_world_from_index_scale", volume.spacing());
    uniform3(p, "u_world_from_index_offset", volume.origin());
    uniform3(p, "u_eye", view.eye);
    uniform3(p, "u_forward", view.forward);
    glUniform1i(glGetUniformLocation(p, "u_perspective"), view.projection == Projection::kPerspective);
    glEnable(GL_BLEND);
    glBlendFunc(GL_ONE, GL_ONE);
    glActiveTexture(GL_TEXTURE0);
    const glm::ivec3 last = volume.dims() - 1;
    // R = X(p0 + d L) - X(p0): |grad s| d (grad.L / |grad s|); G = X(p0 + d V) - X(p0), whose sign
    // is grad.V's, the two-sided rule's: the normal is grad s turned toward the viewer.
    struct Draw {
      GLenum equation;
      bool red, green;
      glm::dvec3 light_shift;
      double viewer_shift;
    };
    const Draw draws[] = {{GL_FUNC_REVERSE_SUBTRACT, true, true, glm::dvec3(0.0), 0.0},
                          {GL_FUNC_ADD, true, false, delta * glm::dvec3(to_light), 0.0},
                          {GL_FUNC_ADD, false, true, glm::dvec3(0.0), delta}};
    for (const Draw& d : draws) {
      glBlendEquation(d.equation);
      glColorMask(d.red, d.green, GL_FALSE, GL_FALSE);
      uniform3(p, "u_shift", d.light_shift * volume_scale);  // world -> texture
      glUniform1f(glGetUniformLocation(p, "u_viewer_shift"), static_cast<float>(d.viewer_shift));
      for (const Brick& brick : bricks_) {
        uniform3(p, "u_brick_lo", glm::dvec3(brick.extent.lo));
        uniform3(p, "u_brick_hi", glm::dvec3(brick.extent.hi));
        uniform3(p, "u_brick_closed", glm::dvec3(glm::equal(brick.extent.hi, last)));
        glBindTexture(GL_TEXTURE_3D, brick.texture.id());
        draw_screen_pass();
      }
    }
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glDisable(GL_BLEND);
    glBlendEquation(GL_FUNC_ADD);
    float gain = static_cast<float>(options_.gain);
    if (gain <= 0.0f) {
      // The mean gradient magnitude of the iso-value's bin, or of the nearest bin holding voxels.
      const int bin = std::clamp(static_cast<int>(scene.iso_value * kGainBins), 0, kGainBins - 1);
      float g = -1.0f;
      for (int r = 0; r < kGainBins && g < 0.0f; ++r)
        for (const int b : {bin - r, bin + r})
          if (b >= 0 && b < kGainBins && gradient_by_value_[static_cast<std::size_t>(b)] >= 0.0f && g < 0.0f)
            g = gradient_by_value_[static_cast<std::size_t>(b)];
      gain = g > 1e-12f ? static_cast<float>(1.0 / (delta * g)) : 0.0f;
    }
    glBindFramebuffer(GL_FRAMEBUFFER, t.output_fbo.id());
    const GLuint q = difference_program_.get({}).id();
    glUseProgram(q);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, t.difference.id());
    glUniform1i(glGetUniformLocation(q, "u_difference"), 0);
    glUniform1f(glGetUniformLocation(q, "u_gain"), gain);
    glUniform3f(glGetUniformLocation(q, "u_scale"), color.r * phong.diffuse, color.g * phong.diffuse,
                color.b * phong.diffuse);
    glUniform3f(glGetUniformLocation(q, "u_bias"), color.r * phong.ambient, color.g * phong.ambient,
                color.b * phong.ambient);
    draw_screen_pass();
  }
  check("gl-iso: draw " + std::to_string(slice_count) + " slices in " + std::to_string(bricks_.size()) + " bricks");
  phases.book("shading");
  glBindFramebuffer(GL_FRAMEBUFFER, t.output_fbo.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> rgba(static_cast<std::size_t>(t.width) * t.height * 4);
  glReadPixels(0, 0, t.width, t.height, GL_RGBA, GL_FLOAT, rgba.data());
  check("gl-iso: read back " + std::to_string(t.width) + "x" + std::to_string(t.height));
  Image image(t.width, t.height);
  for (int y = 0; y < t.height; ++y)
    for (int x = 0; x < t.width; ++x) {
      const float* px = &rgba[(static_cast<std::size_t>(t.height - 1 - y) * t.width + x) * 4];
      image.at(x, y) = glm::vec4(px[0], px[1], px[2], px[3]);
    }
  GLuint64 fragment_count = 0;
  glGetQueryObjectui64v(fragments.id(), GL_QUERY_RESULT, &fragment_count);
  stats.fragments += fragment_count;
  stats.slices += slice_count;
  phases.book("readback");
  return image;
}

std::vector<float> GlIsoRenderer::hit_distances() const {
  const View& view = last_view_;
  const float none = std::numeric_limits<float>::infinity();
  std::vector<float> out(static_cast<std::size_t>(view.width) * view.height, none);
  if (!targets_) return out;
  context_->make_current();
  const Targets& t = *targets_;
  glBindFramebuffer(GL_FRAMEBUFFER, t.output_fbo.id());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> depth(out.size());
  glReadPixels(0, 0, t.width, t.height, GL_DEPTH_COMPONENT, GL_FLOAT, depth.data());
  check("gl-iso: read back depth");
  const glm::dmat4 world_from_clip = glm::inverse(view.clip_from_view * view.view_from_world);
  for (int y = 0; y < t.height; ++y)
    for (int x = 0; x < t.width; ++x) {
      const int gl_row = t.height - 1 - y;
      const double d = depth[static_cast<std::size_t>(gl_row) * t.width + x];
      if (!(d < 1.0)) continue;
      const glm::dvec4 ndc((x + 0.5) / t.width * 2.0 - 1.0, (gl_row + 0.5) / t.height * 2.0 - 1.0, 2.0 * d - 1.0, 1.0);
      const glm::dvec4 w = world_from_clip * ndc;
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      out[static_cast<std::size_t>(y) * t.width + x] =
          static_cast<float>(glm::dot(glm::dvec3(w) / w.w - ray.origin, ray.direction));
    }
  return out;
}

void register_gl_iso_method() {
  register_method(
      "gl-iso",
      "Iso-surfaces by 3D-texture slicing with the alpha test (OpenGL, 004 §3): the first slice sample\n"
      "at or above iso.value per pixel, kept by the depth test, shaded in image space. mode iso;\n"
      "shading and iso.color as for every method (specular is dropped: diffuse + ambient only).\n"
      "  shading          gradient (default: RGBA texture of unit gradients and values, one 4x4\n"
      "                   colour-matrix pass) or gradientless (one-channel texture: forward difference\n"
      "                   of the material toward the light); used when the scene is shaded\n"
      "  side             both (default: the multi-pass method; rays that start inside the surface show\n"
      "                   where they leave it), exterior (the single alpha-test pass: caps where the\n"
      "                   surface is cut by the box) or interior (only the rays that start inside)\n"
      "  boundary         how rays that start inside are found: slices (default, the paper's: the first\n"
      "                   slice behind the box's entry point, found with the depth buffer set one slice\n"
      "                   spacing behind it) or faces (the value at the entry point itself, from the\n"
      "                   box's front faces: the reference's rule, no rim where the surface meets the box)\n"
      "  step             slice spacing in reference lengths (default 0.5)\n"
      "  slices           number of slices across the bounding sphere (overrides step)\n"
      "  difference_step  gradientless: the shift toward the light in reference lengths (default 1)\n"
      "  gain             gradientless: diffuse = gain * difference (default: 1 / (difference_step\n"
      "                   * the mean gradient magnitude of the voxels at the iso-value))\n"
      "  bits             8 or 16 bits per texture channel (default: 8 for uint8 volumes, else 16)\n"
      "  max_texture_size brick the volume above this many voxels per axis (default: the driver's limit)\n",
      [](const MethodOptions& o) { return std::make_unique<GlIsoRenderer>(parse_gl_iso_options(o)); });
}

}  // namespace hvr::gl
