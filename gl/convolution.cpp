// Clip-plane convolution (002 §4). The paper draws the plane polygon, textured with the 3D volume,
// orthogonally into the framebuffer, then reads the framebuffer back through the imaging
// pipeline's convolution (glConvolutionFilter2D / glSeparableFilter2D on glCopyPixels). Here the
// framebuffer is an R32F texture and each convolution is one render-to-texture pass whose fragment
// shader applies the kernel with clamped texelFetch: a separable kernel is two passes (rows, then
// columns), as SGI's separable filter was. World space on the CPU, index space in pass 1.
#include "gl/convolution.h"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>

#include "core/errors.h"
#include "core/memory_budget.h"
#include "core/triangle_mesh.h"
#include "gl/compositing.h"
#include "gl/errors.h"

namespace hvr::gl {

namespace {

std::string format_vector(const glm::dvec3& v) {
  char text[96];
  std::snprintf(text, sizeof text, "(%g, %g, %g)", v.x, v.y, v.z);
  return text;
}

bool parse_number(std::string_view s, double& out) {
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && end == s.data() + s.size() && std::isfinite(out);
}

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// The eight corners of the box [lo, hi]: bit 0 picks x, bit 1 y, bit 2 z.
glm::dvec3 corner(const glm::dvec3& lo, const glm::dvec3& hi, int i) {
  return {i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z};
}
// Its faces as corner loops, counter-clockwise seen from outside.
constexpr int kBoxFaces[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};

}  // namespace

SlicePlane make_plane(const glm::dvec3& point, const glm::dvec3& normal) {
  HVR_CHECK(glm::length(normal) > 0.0);
  SlicePlane p;
  p.point = point;
  p.normal = glm::normalize(normal);
  glm::dvec3 up = glm::dvec3(0.0, 1.0, 0.0) - p.normal.y * p.normal;
  // Looking down on (or up at) the plane: up is world -z (or +z), as for a camera at elevation +-90.
  if (glm::length(up) < 1e-6) {
    const glm::dvec3 z(0.0, 0.0, p.normal.y > 0.0 ? -1.0 : 1.0);
    up = z - glm::dot(z, p.normal) * p.normal;
  }
  p.up = glm::normalize(up);
  p.right = glm::normalize(glm::cross(p.up, p.normal));
  return p;
}

SlicePlane parse_plane(std::string_view text, const glm::dvec3& lo, const glm::dvec3& hi, std::string_view what) {
  const std::string where = std::string(what) + " \"" + std::string(text) + "\"";
  if (text.size() >= 2 && text[1] == '=' && (text[0] == 'x' || text[0] == 'y' || text[0] == 'z')) {
    const int axis = text[0] - 'x';
    double f = 0.0;
    if (!parse_number(text.substr(2), f))
      throw InputError(where + ": \"" + std::string(text.substr(2)) + "\" is not a finite number");
    if (f < 0.0 || f > 1.0)
      throw InputError(where + ": " + std::string(text.substr(2)) +
                       " is outside [0, 1] (the fraction of the domain box along " + std::string(1, text[0]) + ")");
    glm::dvec3 point = 0.5 * (lo + hi), normal(0.0);
    point[axis] = lo[axis] + f * (hi[axis] - lo[axis]);
    normal[axis] = 1.0;
    return make_plane(point, normal);
  }
  std::vector<std::string_view> items;
  for (std::size_t start = 0;;) {
    const std::size_t comma = text.find(',', start);
    items.push_back(text.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  if (items.size() != 6)
    throw InputError(where +
                     ": expected x=F, y=F or z=F (F in [0, 1] across the domain box) or px,py,pz,nx,ny,nz (world)");
  double v[6];
  for (int i = 0; i < 6; ++i)
    if (!parse_number(items[static_cast<std::size_t>(i)], v[i]))
      throw InputError(where + ": item " + std::to_string(i + 1) + " \"" +
                       std::string(items[static_cast<std::size_t>(i)]) + "\" is not a finite number");
  const glm::dvec3 point(v[0], v[1], v[2]), normal(v[3], v[4], v[5]);
  if (!(glm::length(normal) > 0.0) || !std::isfinite(glm::length(normal)))
    throw InputError(where + ": the normal " + format_vector(normal) + " has no direction");
  return make_plane(point, normal);
}

glm::dvec2 PlaneGrid::pixel(const glm::dvec3& p) const {
  const glm::dvec3 d = p - first;
  return {glm::dot(d, plane.right) / pixel_size, -glm::dot(d, plane.up) / pixel_size};
}

PlaneGrid make_plane_grid(const SlicePlane& plane, const Volume& volume, std::optional<glm::ivec2> size,
                          std::string_view what) {
  const glm::dvec3 lo = volume.world_min(), hi = volume.world_max();
  const double tolerance = 1e-9 * std::max(glm::length(hi - lo), volume.min_spacing());
  // plane ∩ box: the corners on the plane and the crossings of the edges whose ends it separates,
  // in the plane's frame.
  double d[8];
  for (int i = 0; i < 8; ++i) d[i] = glm::dot(corner(lo, hi, i) - plane.point, plane.normal);
  std::vector<glm::dvec2> points;
  const auto frame = [&](const glm::dvec3& p) {
    return glm::dvec2(glm::dot(p - plane.point, plane.right), glm::dot(p - plane.point, plane.up));
  };
  for (int i = 0; i < 8; ++i)
    if (std::abs(d[i]) <= tolerance) points.push_back(frame(corner(lo, hi, i)));
  for (int a = 0; a < 8; ++a)
    for (const int bit : {1, 2, 4}) {
      if (a & bit) continue;
      const int b = a | bit;
      if (!((d[a] < -tolerance && d[b] > tolerance) || (d[a] > tolerance && d[b] < -tolerance))) continue;
      const double t = d[a] / (d[a] - d[b]);
      points.push_back(frame(corner(lo, hi, a) + t * (corner(lo, hi, b) - corner(lo, hi, a))));
    }
  if (points.empty())
    throw InputError(std::string(what) + ": the plane through " + format_vector(plane.point) + " with normal " +
                     format_vector(plane.normal) + " misses the volume's domain box " + format_vector(lo) + " - " +
                     format_vector(hi));
  glm::dvec2 min = points[0], max = points[0];
  for (const auto& p : points) {
    min = glm::min(min, p);
    max = glm::max(max, p);
  }
  const glm::dvec2 extent = max - min;
  PlaneGrid grid;
  grid.plane = plane;
  if (!size) {
    grid.pixel_size = volume.min_spacing();
    const auto count = [&](double e) { return std::floor(e / grid.pixel_size + 1e-9) + 1.0; };
    const double w = count(extent.x), h = count(extent.y);
    if (w > kMaxPlaneImageSide || h > kMaxPlaneImageSide)
      throw InputError(std::string(what) + ": the plane's image would be " + std::to_string(std::lround(w)) + "x" +
                       std::to_string(std::lround(h)) + " pixels (one per smallest voxel spacing), over " +
                       std::to_string(kMaxPlaneImageSide) + " a side; give --size");
    grid.width = static_cast<int>(w);
    grid.height = static_cast<int>(h);
  } else {
    grid.width = size->x;
    grid.height = size->y;
    if (grid.width < 1 || grid.height < 1 || grid.width > kMaxPlaneImageSide || grid.height > kMaxPlaneImageSide)
      throw InputError(std::string(what) + ": size " + std::to_string(grid.width) + "x" + std::to_string(grid.height) +
                       " is outside 1.." + std::to_string(kMaxPlaneImageSide) + " a side");
    double s = 0.0;
    if (grid.width > 1) s = std::max(s, extent.x / (grid.width - 1));
    if (grid.height > 1) s = std::max(s, extent.y / (grid.height - 1));
    grid.pixel_size = s > 0.0 ? s : volume.min_spacing();
  }
  // The images a grid makes: two R32F targets, the read-back response, its mask and the RGBA
  // display copy, about 32 bytes a pixel.
  check_memory(
      std::uint64_t{32} * static_cast<std::uint64_t>(grid.width) * static_cast<std::uint64_t>(grid.height),
      std::string(what) + ": a " + std::to_string(grid.width) + "x" + std::to_string(grid.height) + " plane image");
  // Centred: the lattice spans the rectangle exactly along one axis (both for a derived size of an
  // axis plane) and overhangs it equally on both sides along the other.
  const glm::dvec2 centre = 0.5 * (min + max);
  const double left = centre.x - 0.5 * (grid.width - 1) * grid.pixel_size;
  const double top = centre.y + 0.5 * (grid.height - 1) * grid.pixel_size;
  grid.first = plane.point + left * plane.right + top * plane.up;
  return grid;
}

bool inside_domain(const Volume& volume, const glm::dvec3& p) {
  const glm::dvec3 q = (p - volume.origin()) / volume.spacing();
  const double eps = 1e-6;
  return glm::all(glm::greaterThanEqual(q, glm::dvec3(-eps))) &&
         glm::all(glm::lessThanEqual(q, glm::dvec3(volume.dims() - 1) + eps));
}

std::vector<std::uint8_t> plane_mask(const PlaneGrid& grid, const Volume& volume) {
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(grid.width) * static_cast<std::size_t>(grid.height));
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x)
      mask[static_cast<std::size_t>(y) * static_cast<std::size_t>(grid.width) + static_cast<std::size_t>(x)] =
          inside_domain(volume, grid.world(x, y)) ? 1 : 0;
  return mask;
}

// ---------------------------------------------------------------------------------------------
// The GL passes.

struct PlaneConvolver::Target {
  Texture texture;
  Framebuffer framebuffer;
  int width = 0, height = 0;
};

PlaneConvolver::PlaneConvolver(ContextKind kind) : context_(shared_context(kind)) {}
PlaneConvolver::~PlaneConvolver() { context_->make_current(); }

void PlaneConvolver::prepare(const Scene& scene) {
  if (!scene.volume)
    throw InputError(scene.file + ": slice samples volumes, and the scene has a mesh (give \"volume\")");
  if (scene.spherical)
    throw InputError(scene.file + ": volume.spherical: slice samples regular grids in their box, not spherical shells");
  context_->make_current();
  const Volume& volume = *scene.volume;
  dims_ = volume.dims();
  const int limit = context_->info().max_3d_texture_size;
  if (glm::any(glm::greaterThan(dims_, glm::ivec3(limit))))
    throw GlError("slice: volume " + std::to_string(dims_.x) + "x" + std::to_string(dims_.y) + "x" +
                  std::to_string(dims_.z) + " exceeds the driver's 3D texture limit of " + std::to_string(limit) +
                  " a side (slice does not brick)");
  // Normalised (and NaN/Inf-sanitised) on the CPU, as the reference ray caster's field is, so that
  // interpolation sees the very same values (clamped to the window before interpolating).
  const std::vector<float> normalised = normalised_samples(volume, scene.window);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, volume_.id());
  glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, dims_.x, dims_.y, dims_.z, 0, GL_RED, GL_FLOAT, normalised.data());
  set_texture_parameters(GL_TEXTURE_3D, GL_NEAREST);  // pass 1 interpolates itself, from texelFetch
  check("slice: upload volume");
  volume_ptr_ = &volume;
}

PlaneConvolver::Target& PlaneConvolver::target(int index, int width, int height) {
  const int limit = context_->info().max_texture_size;
  if (width > limit || height > limit)
    throw GlError("slice: image " + std::to_string(width) + "x" + std::to_string(height) +
                  " exceeds the driver's texture limit of " + std::to_string(limit) + " a side");
  while (static_cast<int>(targets_.size()) <= index) targets_.push_back(nullptr);
  auto& t = targets_[static_cast<std::size_t>(index)];
  if (!t || t->width != width || t->height != height) {
    t = std::make_unique<Target>();
    t->width = width;
    t->height = height;
    glBindTexture(GL_TEXTURE_2D, t->texture.id());
    glTexImage2D(GL_TEXTURE_2D, 0, GL_R32F, width, height, 0, GL_RED, GL_FLOAT, nullptr);
    set_texture_parameters(GL_TEXTURE_2D, GL_NEAREST);
    glBindFramebuffer(GL_FRAMEBUFFER, t->framebuffer.id());
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, t->texture.id(), 0);
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    check("slice: create r32f target " + std::to_string(width) + "x" + std::to_string(height));
    if (status != GL_FRAMEBUFFER_COMPLETE)
      throw GlError("slice: r32f framebuffer is incomplete (status 0x" + std::to_string(status) + ")");
  }
  return *t;
}

void PlaneConvolver::draw_into(int index, GLuint program, int input) {
  const Target& out = *targets_[static_cast<std::size_t>(index)];
  glBindFramebuffer(GL_FRAMEBUFFER, out.framebuffer.id());
  const GLenum buffers[] = {GL_COLOR_ATTACHMENT0};
  glDrawBuffers(1, buffers);
  glViewport(0, 0, out.width, out.height);
  // Whatever another method left enabled would change a filter's values, so it is all turned off.
  glDisable(GL_BLEND);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_STENCIL_TEST);
  glDisable(GL_CULL_FACE);
  glDisable(GL_SCISSOR_TEST);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glUseProgram(program);
  if (input >= 0) {
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, targets_[static_cast<std::size_t>(input)]->texture.id());
    glUniform1i(glGetUniformLocation(program, "u_image"), 0);
  }
  glBindVertexArray(vertex_array_.id());
  glDrawArrays(GL_TRIANGLES, 0, 3);
}

void PlaneConvolver::run_filter_passes(int& current, const FilterSpec& spec, FrameStats& stats) {
  const Target& in = *targets_[static_cast<std::size_t>(current)];
  target(1 - current, in.width, in.height);
  std::uint64_t passes = 0;
  const auto pass = [&](GLuint program) {
    draw_into(1 - current, program, current);
    current = 1 - current;
    ++passes;
  };
  const auto separable = [&](const std::vector<float>& weights) {
    for (const bool columns : {false, true}) {
      const GLuint p = separable_.get({{"HVR_COLUMNS", columns}}).id();
      glUseProgram(p);
      glUniform1fv(glGetUniformLocation(p, "u_weights"), static_cast<GLsizei>(weights.size()), weights.data());
      glUniform1i(glGetUniformLocation(p, "u_radius"), static_cast<GLint>(weights.size() / 2));
      pass(p);
    }
  };
  switch (spec.kind) {
    case FilterKind::kNone: break;
    case FilterKind::kSobel: pass(sobel_.get({}).id()); break;
    case FilterKind::kMedian: pass(median_.get({{"HVR_MEDIAN5", spec.radius == 2}}).id()); break;
    case FilterKind::kLaplacian: pass(laplacian_.get({}).id()); break;
    case FilterKind::kLog:
      separable(gaussian_weights(spec.sigma));
      pass(laplacian_.get({}).id());
      break;
    case FilterKind::kBlur: separable(gaussian_weights(spec.sigma)); break;
    case FilterKind::kBox: separable(box_weights(spec.radius)); break;
  }
  if (spec.zero_crossings) {
    const GLuint p = zero_crossings_.get({}).id();
    glUseProgram(p);
    glUniform1f(glGetUniformLocation(p, "u_threshold"), spec.threshold);
    pass(p);
  }
  stats.slices += passes;
  check("slice: " + std::string(to_string(spec.kind)) + " passes");
}

GreyImage PlaneConvolver::read(int index) {
  const Target& t = *targets_[static_cast<std::size_t>(index)];
  glBindFramebuffer(GL_FRAMEBUFFER, t.framebuffer.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  // Pass 1 writes image row y to GL row y, so the rows come back in image order.
  GreyImage image(t.width, t.height);
  glReadPixels(0, 0, t.width, t.height, GL_RED, GL_FLOAT, image.values.data());
  check("slice: read back " + std::to_string(t.width) + "x" + std::to_string(t.height));
  return image;
}

GreyImage PlaneConvolver::sample_and_filter(const PlaneGrid& grid, const FilterSpec& spec, FrameStats& stats) {
  HVR_CHECK(volume_ptr_ != nullptr);
  validate(spec, "filter");
  context_->make_current();
  const Volume& volume = *volume_ptr_;
  auto t0 = Clock::now();
  target(0, grid.width, grid.height);
  const GLuint p = plane_.get({}).id();
  glUseProgram(p);
  // Index space: voxel centres at integers; pixel (x, y) at first + x step_x + y step_y.
  const auto index = [&](const glm::dvec3& world) { return (world - volume.origin()) / volume.spacing(); };
  const glm::dvec3 first = index(grid.world(0.0, 0.0));
  const glm::dvec3 step_x = grid.pixel_size * grid.plane.right / volume.spacing();
  const glm::dvec3 step_y = -grid.pixel_size * grid.plane.up / volume.spacing();
  glUniform3f(glGetUniformLocation(p, "u_index_first"), float(first.x), float(first.y), float(first.z));
  glUniform3f(glGetUniformLocation(p, "u_index_step_x"), float(step_x.x), float(step_x.y), float(step_x.z));
  glUniform3f(glGetUniformLocation(p, "u_index_step_y"), float(step_y.x), float(step_y.y), float(step_y.z));
  glUniform3f(glGetUniformLocation(p, "u_dims"), float(dims_.x), float(dims_.y), float(dims_.z));
  glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, volume_.id());
  draw_into(0, p, -1);
  glFinish();
  check("slice: plane pass");
  stats.samples += static_cast<std::uint64_t>(grid.width) * static_cast<std::uint64_t>(grid.height);
  stats.phases_ms.emplace_back("plane pass", ms_since(t0));
  return filter_and_read(spec, stats);
}

GreyImage PlaneConvolver::filter_and_read(const FilterSpec& spec, FrameStats& stats) {
  auto t0 = Clock::now();
  int current = 0;
  run_filter_passes(current, spec, stats);
  glFinish();
  stats.phases_ms.emplace_back("filter passes", ms_since(t0));
  t0 = Clock::now();
  GreyImage out = read(current);
  stats.phases_ms.emplace_back("readback", ms_since(t0));
  return out;
}

GreyImage PlaneConvolver::filter(const GreyImage& image, const FilterSpec& spec, FrameStats& stats) {
  validate(spec, "filter");
  HVR_CHECK(image.width > 0 && image.height > 0);
  context_->make_current();
  auto t0 = Clock::now();
  const Target& t = target(0, image.width, image.height);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glBindTexture(GL_TEXTURE_2D, t.texture.id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R32F, image.width, image.height, 0, GL_RED, GL_FLOAT, image.values.data());
  check("slice: upload image");
  stats.phases_ms.emplace_back("upload", ms_since(t0));
  return filter_and_read(spec, stats);
}

// ---------------------------------------------------------------------------------------------
// Display and embedding.

GreyRange auto_range(const GreyImage& response, const std::vector<std::uint8_t>& mask, const FilterSpec& spec) {
  const bool signed_response =
      (spec.kind == FilterKind::kLaplacian || spec.kind == FilterKind::kLog) && !spec.zero_crossings;
  if (spec.kind != FilterKind::kSobel && !signed_response) return {0.0f, 1.0f};
  float m = 0.0f;
  for (std::size_t i = 0; i < response.values.size(); ++i)
    if (mask[i] != 0) m = std::max(m, std::abs(response.values[i]));
  if (!(m > 0.0f)) m = 1.0f;
  return signed_response ? GreyRange{-m, m} : GreyRange{0.0f, m};
}

float to_grey(float response, GreyRange range) {
  return std::clamp((response - range.lo) / (range.hi - range.lo), 0.0f, 1.0f);
}

Image to_display(const GreyImage& response, const std::vector<std::uint8_t>& mask, GreyRange range) {
  Image image(response.width, response.height);
  for (int y = 0; y < response.height; ++y)
    for (int x = 0; x < response.width; ++x)
      if (mask[response.index(x, y)] != 0)
        image.at(x, y) = glm::vec4(glm::vec3(to_grey(response.at(x, y), range)), 1.0f);
  return image;
}

ClipGeometry front_cut(const SlicePlane& plane, const View& view, const Volume& volume) {
  const glm::dvec3 lo = volume.world_min(), hi = volume.world_max();
  const double diagonal = glm::length(hi - lo);
  const double scale = std::max(diagonal, volume.min_spacing());
  const double side = view.projection == Projection::kPerspective
                          ? glm::dot(view.eye - plane.point, plane.normal) / scale
                          : -glm::dot(view.forward, plane.normal);
  if (std::abs(side) < 1e-9)
    throw InputError("--embed: the view looks along the plane, so neither side of it faces the viewer");
  const glm::dvec3 toward_viewer = side > 0.0 ? plane.normal : -plane.normal;
  // The grown box must have no corner on the plane (a zero-area triangle); a corner that close is
  // moved off by growing the margin.
  double margin = 0.01 * diagonal + std::max({volume.spacing().x, volume.spacing().y, volume.spacing().z});
  double d[8];
  for (int attempt = 0;; ++attempt) {
    bool clear = true;
    for (int i = 0; i < 8; ++i) {
      d[i] = glm::dot(corner(lo - margin, hi + margin, i) - plane.point, toward_viewer);
      clear = clear && std::abs(d[i]) > 1e-6 * scale;
    }
    if (clear) break;
    HVR_CHECK(attempt < 8);
    margin *= 1.25;
  }
  const glm::dvec3 blo = lo - margin, bhi = hi + margin;
  TriangleMesh mesh;
  std::map<std::pair<int, int>, int> crossing;  // box edge -> its vertex on the plane
  int corner_vertex[8];
  int kept = 0;
  for (int i = 0; i < 8; ++i) {
    corner_vertex[i] = -1;
    if (d[i] > 0.0) {
      corner_vertex[i] = static_cast<int>(mesh.vertices.size());
      mesh.vertices.push_back(corner(blo, bhi, i));
      ++kept;
    }
  }
  HVR_CHECK(kept > 0 && kept < 8);
  const auto crossing_vertex = [&](int a, int b) {
    const std::pair<int, int> key = a < b ? std::pair{a, b} : std::pair{b, a};
    const auto it = crossing.find(key);
    if (it != crossing.end()) return it->second;
    const double t = d[a] / (d[a] - d[b]);
    const int id = static_cast<int>(mesh.vertices.size());
    mesh.vertices.push_back(corner(blo, bhi, a) + t * (corner(blo, bhi, b) - corner(blo, bhi, a)));
    crossing.emplace(key, id);
    return id;
  };
  const auto fan = [&](const std::vector<int>& polygon) {
    for (std::size_t i = 1; i + 1 < polygon.size(); ++i)
      mesh.triangles.push_back({polygon[0], polygon[i], polygon[i + 1]});
  };
  // Each face clipped to the kept side (Sutherland–Hodgman), keeping its outward winding.
  for (const auto& face : kBoxFaces) {
    std::vector<int> polygon;
    for (int k = 0; k < 4; ++k) {
      const int a = face[k], b = face[(k + 1) % 4];
      if (d[a] > 0.0) polygon.push_back(corner_vertex[a]);
      if ((d[a] > 0.0) != (d[b] > 0.0)) polygon.push_back(crossing_vertex(a, b));
    }
    if (polygon.size() >= 3) fan(polygon);
  }
  // The cap on the plane: the crossings in angular order, wound to face away from the viewer
  // (outward from the kept part).
  std::vector<int> cap;
  glm::dvec3 centre(0.0);
  for (const auto& [edge, id] : crossing) {
    cap.push_back(id);
    centre += mesh.vertices[static_cast<std::size_t>(id)];
  }
  centre /= static_cast<double>(cap.size());
  const auto angle = [&](int id) {
    const glm::dvec3 r = mesh.vertices[static_cast<std::size_t>(id)] - centre;
    return std::atan2(glm::dot(r, plane.up), glm::dot(r, plane.right));
  };
  std::sort(cap.begin(), cap.end(), [&](int a, int b) { return angle(a) < angle(b); });
  // Counter-clockwise about plane.normal; outward is -toward_viewer.
  if (glm::dot(plane.normal, -toward_viewer) < 0.0) std::reverse(cap.begin(), cap.end());
  fan(cap);
  check_closed(mesh, "slice --embed: the cut-away box");
  ClipGeometry g;
  g.shape = ClipGeometry::Shape::kMesh;
  g.file = "<slice plane>";
  g.keep_inside = false;
  auto shared = std::make_shared<const TriangleMesh>(std::move(mesh));
  g.inside_test = std::make_shared<const InsideTest>(*shared);
  g.mesh = std::move(shared);
  return g;
}

bool view_pixel_on_plane(const View& view, const PlaneGrid& grid, const Volume& volume, int x, int y, glm::dvec3& hit) {
  const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
  const double denominator = glm::dot(ray.direction, grid.plane.normal);
  if (std::abs(denominator) < 1e-12) return false;
  const double t = glm::dot(grid.plane.point - ray.origin, grid.plane.normal) / denominator;
  if (!(t >= 0.0)) return false;
  hit = ray.origin + t * ray.direction;
  return inside_domain(volume, hit);
}

Image embed_plane(const Image& clipped, const View& view, const PlaneGrid& grid, const Volume& volume,
                  const GreyImage& response, GreyRange range) {
  HVR_CHECK(clipped.width() == view.width && clipped.height() == view.height);
  Image out = clipped;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      glm::dvec3 hit;
      if (!view_pixel_on_plane(view, grid, volume, x, y, hit)) continue;
      const glm::dvec2 p = grid.pixel(hit);
      const double fx = std::floor(p.x), fy = std::floor(p.y);
      const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
      const float tx = static_cast<float>(p.x - fx), ty = static_cast<float>(p.y - fy);
      const float top = (1.0f - tx) * response.clamped(x0, y0) + tx * response.clamped(x0 + 1, y0);
      const float bottom = (1.0f - tx) * response.clamped(x0, y0 + 1) + tx * response.clamped(x0 + 1, y0 + 1);
      out.at(x, y) = glm::vec4(glm::vec3(to_grey((1.0f - ty) * top + ty * bottom, range)), 1.0f);
    }
  return out;
}

}  // namespace hvr::gl
