// hybrid (003 §3): the texture pass finds, per pixel, the nearest and the farthest material; the
// ray caster samples only between them. docs/hybrid.md has the conservative-culling argument, the
// unprojection and the measured savings.
#include "gl/hybrid_renderer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <glm/gtc/matrix_transform.hpp>
#include <omp.h>

#include "core/errors.h"
#include "core/json_reader.h"
#include "gl/bricks.h"
#include "gl/compositing.h"
#include "gl/errors.h"

namespace hvr::gl {

namespace {

using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

// Conservative culling needs every point of a ray within one sample spacing of a slice sample to
// lie in the 3x3x3 cells around that sample's cell: at most this many voxels of travel per axis
// between consecutive samples (below 1, with room for the rasteriser's interpolation error).
constexpr double kMaxTravel = 0.9;
constexpr std::size_t kMaxSlices = 16384;
// Window-depth margins for the unprojection, toward the eye for the start and away for the end:
// four quanta of 24-bit depth; for reversed float depth, relative (its precision follows the value).
double depth_margin(DepthFormat format, double z) {
  return format == DepthFormat::kDepth24 ? 1.0 / (1 << 22) : z * (1.0 / (1 << 20)) + 1e-30;
}

// Per cell of the trilinear grid, the value range over the voxels of the 3x3x3 cells around it
// (voxels c-1 .. c+2 per axis, clamped), quantised outward to 8 bits: (lo, hi) pairs. Separable: one
// pass per axis turns that axis from voxels into cells.
std::vector<std::uint8_t> dilated_cell_ranges(const std::vector<float>& s, glm::ivec3 dims) {
  std::vector<std::uint8_t> lo(s.size()), hi(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    lo[i] = static_cast<std::uint8_t>(std::clamp(std::floor(s[i] * 255.0 - 1e-3), 0.0, 255.0));
    hi[i] = static_cast<std::uint8_t>(std::clamp(std::ceil(s[i] * 255.0 + 1e-3), 0.0, 255.0));
  }
  glm::ivec3 n = dims;
  for (int axis = 0; axis < 3; ++axis) {
    glm::ivec3 m = n;
    m[axis] = n[axis] - 1;
    std::vector<std::uint8_t> lo2(static_cast<std::size_t>(m.x) * m.y * m.z), hi2(lo2.size());
    const std::size_t stride_in = axis == 0 ? 1 : axis == 1 ? static_cast<std::size_t>(n.x) : static_cast<std::size_t>(n.x) * n.y;
    for (int z = 0; z < m.z; ++z)
      for (int y = 0; y < m.y; ++y)
        for (int x = 0; x < m.x; ++x) {
          const glm::ivec3 c(x, y, z);
          glm::ivec3 base = c;
          const int first = std::max(0, c[axis] - 1), last = std::min(n[axis] - 1, c[axis] + 2);
          base[axis] = first;
          std::size_t at = (static_cast<std::size_t>(base.z) * n.y + base.y) * n.x + base.x;
          std::uint8_t l = 255, h = 0;
          for (int i = first; i <= last; ++i, at += stride_in) {
            l = std::min(l, lo[at]);
            h = std::max(h, hi[at]);
          }
          const std::size_t out = (static_cast<std::size_t>(z) * m.y + y) * m.x + x;
          lo2[out] = l;
          hi2[out] = h;
        }
    lo.swap(lo2);
    hi.swap(hi2);
    n = m;
  }
  std::vector<std::uint8_t> pairs(2 * lo.size());
  for (std::size_t i = 0; i < lo.size(); ++i) {
    pairs[2 * i] = lo[i];
    pairs[2 * i + 1] = hi[i];
  }
  return pairs;
}

// The four image-corner rays bound every pixel ray's direction (orthographic: all equal).
std::vector<glm::dvec3> corner_directions(const View& view) {
  std::vector<glm::dvec3> d;
  for (const auto& [px, py] : {std::pair{0.0, 0.0}, {1.0 * view.width, 0.0}, {0.0, 1.0 * view.height},
                               {1.0 * view.width, 1.0 * view.height}})
    d.push_back(view.pixel_ray(px, py).direction);
  return d;
}

void upload_r8_table(const Texture& texture, int width, int height, const std::vector<std::uint8_t>& data) {
  glBindTexture(GL_TEXTURE_2D, texture.id());
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, width, height, 0, GL_RED, GL_UNSIGNED_BYTE, data.data());
  set_texture_parameters(GL_TEXTURE_2D, GL_NEAREST);
}

}  // namespace

HybridOptions parse_hybrid_options(const MethodOptions& options) {
  HybridOptions o;
  JsonReader r(options.json, options.file, "method");
  o.slicing = r.choice("slicing", "2d", {"2d", "3d"}) == "3d" ? HybridSlicing::k3d : HybridSlicing::k2d;
  o.slices_per_voxel = r.integer("slices_per_voxel", o.slices_per_voxel, 1, 64);
  o.culling_step = r.number("culling_step", o.culling_step, 1e-3, 16.0);
  o.culling = r.choice("culling", "conservative", {"conservative", "transfer_function"}) == "conservative"
                  ? HybridCulling::kConservative
                  : HybridCulling::kTransferFunction;
  o.alpha_threshold = static_cast<float>(r.number("alpha_threshold", 0.0, 0.0, 1.0));
  if (r.has("culling_transfer_function")) {
    if (o.culling != HybridCulling::kTransferFunction)
      r.fail("culling_transfer_function", "is used only with culling = \"transfer_function\"");
    JsonReader tf = r.object("culling_transfer_function");
    o.culling_transfer_function = read_transfer_function(tf);
    tf.finish();
  }
  o.depth = r.choice("depth", "float", {"float", "24"}) == "24" ? DepthFormat::kDepth24 : DepthFormat::kDepth32f;
  o.far_pass = r.boolean("far_pass", o.far_pass);
  o.preview = r.boolean("preview", o.preview);
  o.far_over_near = r.number("far_over_near", 0.0, 0.0, 1e7);
  if (o.far_over_near > 0.0 && o.far_over_near <= 1.0)
    r.fail("far_over_near", "must be 0 (the view's own planes) or greater than 1");
  o.raycast.step = r.number("step", o.raycast.step, 1e-3, 16.0);
  o.raycast.early_termination = r.number("early_termination", o.raycast.early_termination, 0.5, 1.0);
  r.finish();
  o.raycast.threads = options.threads;
  o.context = parse_context_kind(options.gl, "--gl");
  return o;
}

HybridRenderer::HybridRenderer(const HybridOptions& options)
    : context_(shared_context(options.context)), options_(options) {}

void HybridRenderer::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  require_support(scene, name(), {});
  context_->make_current();
  scene_ = &scene;
  const Volume& volume = *scene.volume;
  if (scene.mode == Mode::kMip)
    throw InputError(scene.file + ": mode: hybrid renders dvr and iso (a ray's maximum is not confined to its "
                     "first and last material)");
  empty_domain_ = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  grid_.reset();
  texture_bytes_ = 0;
  if (empty_domain_) return;
  const glm::ivec3 d = volume.dims();
  const int limit = context_->info().max_3d_texture_size;
  if (d.x > limit || d.y > limit || d.z > limit)
    throw InputError(scene.volume_name + ": " + std::to_string(d.x) + "x" + std::to_string(d.y) + "x" +
                     std::to_string(d.z) + " exceeds the driver's 3D texture limit " + std::to_string(limit) +
                     " (the hybrid method does not brick)");
  // The ray caster's grid is the reference's own: same normalisation, gradients only if shaded.
  grid_.emplace(volume, scene.window, scene.shading.enabled);
  settings_ = raycast::make_march_settings(scene, options_.raycast.step, options_.raycast.early_termination);
  const std::vector<float>& s = grid_->samples();
  glActiveTexture(GL_TEXTURE0);
  if (options_.culling == HybridCulling::kTransferFunction || options_.preview) {
    // The paper's 8-bit texture: the normalised scalar quantised once.
    std::vector<std::uint8_t> q(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) q[i] = static_cast<std::uint8_t>(std::lround(s[i] * 255.0f));
    glBindTexture(GL_TEXTURE_3D, volume_.id());
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R8, d.x, d.y, d.z, 0, GL_RED, GL_UNSIGNED_BYTE, q.data());
    set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
    check("hybrid: upload the 8-bit volume");
    texture_bytes_ += s.size();
  }
  if (options_.culling == HybridCulling::kConservative) {
    const std::vector<std::uint8_t> ranges = dilated_cell_ranges(s, d);
    glBindTexture(GL_TEXTURE_3D, range_.id());
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_RG8, d.x - 1, d.y - 1, d.z - 1, 0, GL_RG, GL_UNSIGNED_BYTE, ranges.data());
    set_texture_parameters(GL_TEXTURE_3D, GL_NEAREST);
    check("hybrid: upload the range texture");
    texture_bytes_ += ranges.size();  // RG8: the (lo, hi) pair of each cell
  }
  // update_tables()' tables, one frame's: 256 x 256 or 256 R8 texels, and the preview's RGBA32F table.
  texture_bytes_ += options_.culling == HybridCulling::kConservative ? 256 * 256 : 256;
  if (options_.preview && scene.mode != Mode::kIso) texture_bytes_ += 4096 * sizeof(glm::vec4);
}

// The tables that depend on the transfer function or the iso-value, rebuilt every frame (well
// under a millisecond), so changing either needs no prepare.
void HybridRenderer::update_tables() {
  const Scene& scene = *scene_;
  const TransferFunction& tf = scene.transfer_function;
  const bool iso = scene.mode == Mode::kIso;
  if (options_.culling == HybridCulling::kConservative) {
    // Texel (lo, hi): does [lo/255, hi/255] hold a visible value (or the iso-value)?
    std::vector<std::uint8_t> table(256 * 256, 0);
    auto value = [](int q) { return static_cast<float>(q) / 255.0f; };
    std::vector<float> bin(255);  // the largest opacity between consecutive 8-bit values
    for (int i = 0; i < 255; ++i) bin[static_cast<std::size_t>(i)] = tf.max_alpha(value(i), value(i + 1));
    for (int lo = 0; lo < 256; ++lo) {
      float running = tf.evaluate(value(lo)).a;
      for (int hi = lo; hi < 256; ++hi) {
        if (hi > lo) running = std::max(running, bin[static_cast<std::size_t>(hi - 1)]);
        const bool keep = iso ? (value(lo) <= scene.iso_value && scene.iso_value <= value(hi))
                              : running > options_.alpha_threshold;
        table[static_cast<std::size_t>(hi) * 256 + lo] = keep ? 255 : 0;
      }
    }
    upload_r8_table(range_table_, 256, 256, table);
  } else {
    // The culling transfer function's opacity at the 256 values of the 8-bit texture.
    const TransferFunction& culling = options_.culling_transfer_function ? *options_.culling_transfer_function : tf;
    std::vector<std::uint8_t> table(256);
    for (int q = 0; q < 256; ++q) {
      const float sq = static_cast<float>(q) / 255.0f;
      const float a = iso ? (sq >= scene.iso_value ? 1.0f : 0.0f) : culling.evaluate(sq).a;
      table[static_cast<std::size_t>(q)] = static_cast<std::uint8_t>(std::lround(a * 255.0f));
    }
    upload_r8_table(culling_table_, 256, 1, table);
  }
  if (options_.preview && !iso) upload_transfer_function(transfer_function_, tf, 4096);
  check("hybrid: upload the culling tables");
}

HybridRenderer::Geometry HybridRenderer::slice_geometry(const View& view) const {
  const Volume& volume = *scene_->volume;
  const glm::dvec3 spacing = volume.spacing();
  // Slices are cut from the box grown by a voxel: then every point of every chord has a slice
  // sample within one sample spacing before it (outside the box, a sample reads the boundary
  // cell's range, which still covers it), so grazing chords need no special case and a pixel with
  // no kept fragment provably needs no ray.
  const glm::dvec3 lo = volume.world_min() - spacing, hi = volume.world_max() + spacing;
  const bool conservative = options_.culling == HybridCulling::kConservative;
  const std::vector<glm::dvec3> corners = corner_directions(view);
  Geometry g;
  std::vector<double> planes;  // plane offsets dot(x, normal), back to front
  glm::dvec3 u, v;
  if (options_.slicing == HybridSlicing::k2d) {
    // The stack whose axis is most parallel to the view direction (index space), as in 003 §2.1.
    const glm::dvec3 f = glm::abs(view.forward / spacing);
    const int a = f.x >= f.y && f.x >= f.z ? 0 : f.y >= f.z ? 1 : 2;
    double s = 1.0 / options_.slices_per_voxel;  // plane spacing, voxels along the axis
    if (conservative) {
      double travel = 1.0;  // voxels crossed per axis per voxel along the stack axis, worst ray
      for (const glm::dvec3& d : corners) {
        const glm::dvec3 di = glm::abs(d / spacing);
        travel = std::max(travel, std::max({di.x, di.y, di.z}) / std::max(di[a], 1e-300));
      }
      s = std::min(s, kMaxTravel / travel);
    }
    const int last = volume.dims()[a] - 1;
    const double count = std::floor(last / s) + 1.0;
    if (!(count <= static_cast<double>(kMaxSlices)))
      throw InputError(scene_->file + ": method.slicing: the 2D stacks would need more than " +
                       std::to_string(kMaxSlices) + " slices for this view (rays nearly parallel to the slices); "
                       "use \"3d\"");
    g.normal = glm::dvec3(0.0);
    g.normal[a] = 1.0;
    g.spacing = s * spacing[a];
    g.offset = volume.origin()[a];
    u = glm::dvec3(0.0);
    v = glm::dvec3(0.0);
    u[(a + 1) % 3] = 1.0;
    v[(a + 2) % 3] = 1.0;
    for (int k = 0; k < static_cast<int>(count); ++k) planes.push_back(volume.origin()[a] + k * s * spacing[a]);
    // Back to front: farthest from the eye along the axis first (orthographic: along the view).
    const double eye = view.eye[a], toward = view.forward[a];
    auto distance = [&](double c) {
      return view.projection == Projection::kOrthographic ? c * toward : std::abs(c - eye);
    };
    std::sort(planes.begin(), planes.end(), [&](double x, double y) { return distance(x) > distance(y); });
  } else {
    double step = options_.culling_step * scene_->reference_length;
    if (conservative) {
      double cos_min = 1.0;
      for (const glm::dvec3& d : corners) cos_min = std::min(cos_min, glm::dot(d, view.forward));
      const double smallest = std::min({spacing.x, spacing.y, spacing.z});
      step = std::min(step, kMaxTravel * cos_min * smallest);
    }
    g.normal = view.forward;
    g.spacing = step;
    u = view.right;
    v = view.up;
    const double diameter = glm::length(hi - lo);
    if (!(diameter / step <= static_cast<double>(kMaxSlices)))
      throw InputError(scene_->file + ": method.culling_step: more than " + std::to_string(kMaxSlices) +
                       " slices for this view");
    g.offset = glm::dot(view.eye, view.forward);
    planes = view_slice_offsets(lo, hi, view, step);
  }
  // Both orders in one buffer: back to front for the nearest hit, front to back for the farthest.
  std::vector<std::vector<float>> polygons;
  for (const double c : planes) {
    std::vector<float> p;
    append_plane_polygon(lo, hi, g.normal, c, u, v, p);
    if (!p.empty()) polygons.push_back(std::move(p));
  }
  g.slices = polygons.size();
  for (const auto& p : polygons) g.triangles.insert(g.triangles.end(), p.begin(), p.end());
  for (auto it = polygons.rbegin(); it != polygons.rend(); ++it)
    g.triangles.insert(g.triangles.end(), it->begin(), it->end());
  return g;
}

void HybridRenderer::draw(const Geometry& g, bool front_to_back) const {
  const GLsizei half = static_cast<GLsizei>(g.triangles.size() / 6);  // vertices per order
  glDrawArrays(GL_TRIANGLES, front_to_back ? half : 0, half);
}

Image HybridRenderer::render(const View& frame_view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  context_->make_current();
  const Scene& scene = *scene_;
  Image image(frame_view.width, frame_view.height, scene.background);
  if (empty_domain_) return image;
  const auto start = Clock::now();
  const Volume& volume = *scene.volume;
  // The culling slices reach a voxel beyond the box (slice_geometry): the clip planes must enclose
  // that too. far_over_near > 1 pulls the near plane in, for the depth-precision study.
  View view = frame_view;
  const glm::dvec3 centre = 0.5 * (volume.world_min() + volume.world_max());
  const double radius = 1.01 * glm::length(0.5 * (volume.world_max() - volume.world_min()) + volume.spacing());
  const double d_centre = glm::dot(centre - view.eye, view.forward);
  view.far = d_centre + radius;
  view.near = options_.far_over_near > 1.0 ? view.far / options_.far_over_near
                                           : std::max(d_centre - radius, view.far * 1e-4);
  if (view.projection == Projection::kOrthographic && options_.far_over_near <= 1.0) view.near = d_centre - radius;
  if (options_.far_over_near > 1.0 && view.near > d_centre - radius)
    throw InputError(scene.file + ": method.far_over_near: " + std::to_string(options_.far_over_near) +
                     " puts the near plane inside the volume for this view (at least " +
                     std::to_string(view.far / (d_centre - radius)) + " needed)");
  view.clip_from_view =
      view.projection == Projection::kPerspective
          ? glm::perspective(2.0 * std::atan(view.tan_half_fov_y), view.aspect(), view.near, view.far)
          : glm::ortho(-view.half_height * view.aspect(), view.half_height * view.aspect(), -view.half_height,
                       view.half_height, view.near, view.far);
  update_tables();
  const Geometry g = slice_geometry(view);
  const auto tables_done = Clock::now();

  const bool iso = scene.mode == Mode::kIso;
  const bool conservative = options_.culling == HybridCulling::kConservative;
  OffscreenTarget& target = targets_.get(view.width, view.height,
                                         options_.preview ? Precision::kRgba16f : Precision::kRgba8, options_.depth);
  target.bind();
  const GLuint p = programs_
                       .get({{"HVR_RANGE", conservative}, {"HVR_PREVIEW", options_.preview}, {"HVR_ISO", iso}})
                       .id();
  glUseProgram(p);
  set_common_uniforms(p, view, scene, ValueMapping{}, 4096, options_.alpha_threshold);
  // Float depth is written reversed: window z = (1 - z_ndc) / 2 with glClipControl's [0, 1] depth,
  // near 1 and far 0, so the float's exponent resolves the far range where standard depth has only
  // the 24 bits of its mantissa. The flip goes into the matrix, computed in double.
  const bool reversed = options_.depth == DepthFormat::kDepth32f;
  glm::dmat4 flip(1.0);
  if (reversed) {
    flip[2][2] = -0.5;
    flip[3][2] = 0.5;
  }
  const glm::mat4 clip_from_world(flip * view.clip_from_view * view.view_from_world);
  glUniformMatrix4fv(glGetUniformLocation(p, "u_clip_from_world"), 1, GL_FALSE, &clip_from_world[0][0]);
  if (reversed) glClipControl(GL_LOWER_LEFT, GL_ZERO_TO_ONE);
  const glm::dvec3 scale = 1.0 / volume.spacing(), offset = -volume.origin() / volume.spacing();
  glUniform3f(glGetUniformLocation(p, "u_index_from_world_scale"), float(scale.x), float(scale.y), float(scale.z));
  glUniform3f(glGetUniformLocation(p, "u_index_from_world_offset"), float(offset.x), float(offset.y), float(offset.z));
  const glm::vec3 dims(volume.dims());
  glUniform3f(glGetUniformLocation(p, "u_dims"), dims.x, dims.y, dims.z);
  glUniform1f(glGetUniformLocation(p, "u_alpha_threshold"), options_.alpha_threshold);
  glUniform3f(glGetUniformLocation(p, "u_slice_normal"), float(g.normal.x), float(g.normal.y), float(g.normal.z));
  glUniform1f(glGetUniformLocation(p, "u_spacing_over_reference"), float(g.spacing / scene.reference_length));
  glUniform3f(glGetUniformLocation(p, "u_iso_color"), scene.iso_color.r, scene.iso_color.g, scene.iso_color.b);
  const std::pair<const char*, const Texture*> samplers[] = {{"u_volume", &volume_},
                                                             {"u_range", &range_},
                                                             {"u_range_table", &range_table_},
                                                             {"u_culling_table", &culling_table_},
                                                             {"u_transfer_function", &transfer_function_}};
  for (int unit = 0; unit < 5; ++unit) {
    glUniform1i(glGetUniformLocation(p, samplers[unit].first), unit);
    glActiveTexture(static_cast<GLenum>(GL_TEXTURE0 + unit));
    glBindTexture(unit < 2 ? GL_TEXTURE_3D : GL_TEXTURE_2D, samplers[unit].second->id());
  }
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(g.triangles.size() * sizeof(float)),
               g.triangles.data(), GL_STREAM_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);

  // Pass 1: the nearest kept fragment per pixel (GL_LESS from a cleared 1; reversed: GL_GREATER from 0).
  const double cleared_near = reversed ? 0.0 : 1.0;
  glClearColor(scene.background.r, scene.background.g, scene.background.b, scene.background.a);
  glClearDepth(cleared_near);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthMask(GL_TRUE);
  glDepthFunc(reversed ? GL_GREATER : GL_LESS);
  if (options_.preview) {
    glEnable(GL_BLEND);
    glBlendEquation(GL_FUNC_ADD);
    glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);  // "over", back to front: later slices are nearer
  } else {
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
  }
  Query fragments;
  glBeginQuery(GL_SAMPLES_PASSED, fragments.id());
  // The preview needs back to front; depth alone does not, and front to back lets the depth test
  // reject everything behind the first material early (the same for the far pass reversed).
  draw(g, !options_.preview);
  glEndQuery(GL_SAMPLES_PASSED);
  glFinish();
  auto drawn = Clock::now();
  double texture_ms = ms_between(tables_done, drawn);
  limits_.near_depth = target.read_depth();
  std::optional<Image> preview;
  if (options_.preview) preview = target.read();
  auto read = Clock::now();
  double readback_ms = ms_between(drawn, read);
  GLuint64 fragment_count = 0;
  glGetQueryObjectui64v(fragments.id(), GL_QUERY_RESULT, &fragment_count);
  stats.fragments += fragment_count;
  glDisable(GL_BLEND);

  // Pass 2: the farthest kept fragment (the depth test reversed, from the other clear value).
  const bool far_pass = options_.far_pass && !options_.preview;
  limits_.far_depth.clear();
  if (far_pass) {
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    glClearDepth(1.0 - cleared_near);
    glClear(GL_DEPTH_BUFFER_BIT);
    glDepthFunc(reversed ? GL_LESS : GL_GREATER);
    draw(g, false);
    glFinish();
    const auto far_drawn = Clock::now();
    texture_ms += ms_between(read, far_drawn);
    limits_.far_depth = target.read_depth();
    read = Clock::now();
    readback_ms += ms_between(far_drawn, read);
  }
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthFunc(GL_LESS);
  glClearDepth(1.0);
  glDisable(GL_DEPTH_TEST);
  if (reversed) glClipControl(GL_LOWER_LEFT, GL_NEGATIVE_ONE_TO_ONE);
  check("hybrid: " + std::to_string(g.slices) + " culling slices, " + (far_pass ? "two passes" : "one pass"));
  stats.slices += g.slices;
  limits_.plane_normal = g.normal;
  limits_.plane_offset = g.offset;
  limits_.plane_spacing = g.spacing;
  stats.phases_ms.emplace_back("tables", ms_between(start, tables_done));
  stats.phases_ms.emplace_back("texture", texture_ms);
  stats.phases_ms.emplace_back("readback", readback_ms);
  if (preview) return *preview;

  // Pass 3: rays between the unprojected depths. Window -> NDC by the viewport's inverse, then the
  // inverse of projection * view in double; world -> index space in trace_ray.
  if (scene.shading.enabled && !grid_->has_gradients())
    throw InputError(scene.file + ": shading: turned on after prepare (the gradients are made there)");
  // The mode, transfer function and iso-value may change between frames: settings are per frame.
  settings_ = raycast::make_march_settings(scene, options_.raycast.step, options_.raycast.early_termination);
  settings_.light_to_world = light_to_world(view, scene.shading);
  const glm::dmat4 world_from_clip = glm::inverse(view.clip_from_view * view.view_from_world);
  const int w = view.width, h = view.height;
  auto t_at = [&](const Ray& ray, int x, int y, double z) {
    const glm::dvec4 ndc(2.0 * (x + 0.5) / w - 1.0, 1.0 - 2.0 * (y + 0.5) / h, reversed ? 1.0 - 2.0 * z : 2.0 * z - 1.0,
                         1.0);
    const glm::dvec4 q = world_from_clip * ndc;
    return glm::dot(glm::dvec3(q) / q.w - ray.origin, ray.direction);
  };
  const std::size_t pixels = static_cast<std::size_t>(w) * h;
  limits_.t_hit.assign(pixels, std::numeric_limits<double>::quiet_NaN());
  limits_.t_first.assign(pixels, std::numeric_limits<double>::quiet_NaN());
  limits_.t_last.assign(pixels, std::numeric_limits<double>::quiet_NaN());
  const raycast::TraceSetup setup{&scene, &settings_, volume.origin(), volume.spacing()};
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::uint64_t work = 0, rays = 0;
  const int threads = options_.raycast.threads > 0 ? options_.raycast.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads) reduction(+ : work, rays)
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      // Distance along this ray between consecutive slice samples, with a relative safety margin.
      const double spacing = g.spacing / std::max(std::abs(glm::dot(ray.direction, g.normal)), 1e-300) * (1.0 + 1e-6);
      raycast::Span active = raycast::Span::everything();
      const double near = limits_.near_depth[i];
      if (near == cleared_near) continue;  // no kept fragment: no material on this ray
      // One spacing in front of the nearest sample and behind the farthest (docs/hybrid.md); the
      // depth margins only ever move the start toward the eye and the end away from it.
      const double toward_eye = reversed ? 1.0 : -1.0;
      limits_.t_hit[i] = t_at(ray, x, y, near);
      active.t_in = t_at(ray, x, y, std::clamp(near + toward_eye * depth_margin(options_.depth, near), 0.0, 1.0)) - spacing;
      const double far = far_pass ? limits_.far_depth[i] : 1.0 - cleared_near;
      if (far != 1.0 - cleared_near)
        active.t_out = t_at(ray, x, y, std::clamp(far - toward_eye * depth_margin(options_.depth, far), 0.0, 1.0)) + spacing;
      else
        active.t_out = kInf;
      limits_.t_first[i] = active.t_in;
      limits_.t_last[i] = active.t_out;
      image.at(x, y) = raycast::trace_ray(*grid_, setup, ray, work, rays, active);
    }
  if (iso) stats.voxels += work; else stats.samples += work;
  stats.rays += rays;
  stats.phases_ms.emplace_back("rays", ms_between(read, Clock::now()));
  return image;
}

void register_hybrid_method() {
  register_method(
      "hybrid",
      "Texture-pass depth drives the software ray caster: rays sample only between the nearest and\n"
      "farthest material the alpha-tested slices find (003 §3). dvr and iso.\n"
      "  slicing           2d (default: axis-aligned stacks, interpolated slices) or 3d (view-aligned)\n"
      "  slices_per_voxel  2d: slices per voxel along the stack axis (default 1; conservative culling\n"
      "                    adds interpolated slices until a ray crosses at most 0.9 voxel between two)\n"
      "  culling_step      3d: slice spacing in reference lengths (default 0.5)\n"
      "  culling           conservative (default: never culls what the ray caster would show) or\n"
      "                    transfer_function (the paper's: 8-bit culling opacity at the sample)\n"
      "  culling_transfer_function  {points: ...} for culling = transfer_function (default: the scene's)\n"
      "  alpha_threshold   cull opacity at or below this (default 0)\n"
      "  depth             float (default) or 24 (bit depth buffer)\n"
      "  far_pass          reversed depth test for the last hit (default true)\n"
      "  preview           return the texture pass's image instead of casting rays (default false)\n"
      "  far_over_near     > 1: near plane at far / this, to study depth precision (default 0: the view's)\n"
      "  step              ray sample spacing in reference lengths (default 0.25)\n"
      "  early_termination stop a ray at this opacity (default 1 = off)\n",
      [](const MethodOptions& o) { return std::make_unique<HybridRenderer>(parse_hybrid_options(o)); });
}

}  // namespace hvr::gl
