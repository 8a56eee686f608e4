// The stencil passes of 004 §2.1 (gl/stencil_clip.h, docs/stencil-clip.md): the clip mesh in
// world space, cut by the slice plane through gl_ClipDistance, toggles one stencil bit per face.
#include "gl/stencil_clip.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/errors.h"
#include "gl/errors.h"
#include "gl/state_scope.h"
#include "gl/shaders.h"

namespace hvr::gl {

namespace {


bool empty(const glm::ivec4& r) { return r.z <= 0 || r.w <= 0; }

glm::ivec4 intersect(const glm::ivec4& a, const glm::ivec4& b) {
  const int x0 = std::max(a.x, b.x), y0 = std::max(a.y, b.y);
  const int x1 = std::min(a.x + a.z, b.x + b.z), y1 = std::min(a.y + a.w, b.y + b.w);
  return {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

// The smallest rectangle holding both.
glm::ivec4 unite(const glm::ivec4& a, const glm::ivec4& b) {
  if (empty(a)) return b;
  if (empty(b)) return a;
  const int x0 = std::min(a.x, b.x), y0 = std::min(a.y, b.y);
  const int x1 = std::max(a.x + a.z, b.x + b.z), y1 = std::max(a.y + a.w, b.y + b.w);
  return {x0, y0, x1 - x0, y1 - y0};
}

// Clears bit in the rectangle (scissored; other bits untouched). The caller's scope restores.
void clear_bit(GLuint bit, const glm::ivec4& r) {
  glEnable(GL_SCISSOR_TEST);
  glScissor(r.x, r.y, r.z, r.w);
  glStencilMask(bit);
  const GLint zero = 0;
  glClearBufferiv(GL_STENCIL, 0, &zero);
}

// The stencil bits of the bound draw framebuffer; GlError when it has no stencil attachment.
GLint stencil_bits() {
  GLint framebuffer = 0;
  glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &framebuffer);
  const GLenum attachment = framebuffer == 0 ? GL_STENCIL : GL_STENCIL_ATTACHMENT;
  GLint type = GL_NONE;
  glGetFramebufferAttachmentParameteriv(GL_DRAW_FRAMEBUFFER, attachment, GL_FRAMEBUFFER_ATTACHMENT_OBJECT_TYPE, &type);
  if (type == GL_NONE) return 0;
  GLint bits = 0;
  glGetFramebufferAttachmentParameteriv(GL_DRAW_FRAMEBUFFER, attachment, GL_FRAMEBUFFER_ATTACHMENT_STENCIL_SIZE, &bits);
  return bits;
}

}  // namespace

void StencilClip::prepare(const ClipGeometry& geometry) {
  if (bit_ == 0 || (bit_ & (bit_ - 1)) != 0 || bit_ > 0x80)
    throw InvariantError("stencil clip: bit 0x" + std::to_string(bit_) + " is not one of the 8 stencil bits");
  const TriangleMesh mesh = geometry.triangles();
  corners_.clear();
  corners_.reserve(mesh.triangles.size() * 3);
  lo_ = glm::dvec3(std::numeric_limits<double>::infinity());
  hi_ = -lo_;
  for (const glm::ivec3& t : mesh.triangles)
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3& v = mesh.vertices[static_cast<std::size_t>(t[k])];
      lo_ = glm::min(lo_, v);
      hi_ = glm::max(hi_, v);
      corners_.emplace_back(v);
    }
  HVR_CHECK(!mesh.triangles.empty());
  sorted_normal_ = glm::dvec3(0.0);
  sorted_keys_.assign(mesh.triangles.size(), std::numeric_limits<double>::infinity());  // unsorted: draw all
  if (!gl_) gl_.emplace(Objects{build_program("stencil_clip.vert", "stencil_clip.frag"), VertexArray(), Buffer()});
  gl_->u_clip_from_world = glGetUniformLocation(gl_->program.id(), "u_clip_from_world");
  gl_->u_slice_plane = glGetUniformLocation(gl_->program.id(), "u_slice_plane");
  GLint array_buffer = 0, vertex_array = 0;
  glGetIntegerv(GL_ARRAY_BUFFER_BINDING, &array_buffer);
  glGetIntegerv(GL_VERTEX_ARRAY_BINDING, &vertex_array);
  glBindVertexArray(gl_->vertex_array.id());
  glBindBuffer(GL_ARRAY_BUFFER, gl_->vertices.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(corners_.size() * sizeof(glm::vec3)), corners_.data(),
               GL_DYNAMIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  glBindVertexArray(static_cast<GLuint>(vertex_array));
  glBindBuffer(GL_ARRAY_BUFFER, static_cast<GLuint>(array_buffer));
  check("stencil clip: upload " + std::to_string(mesh.triangles.size()) + " triangles");
  triangle_count_ = mesh.triangles.size();
  keep_inside_ = geometry.keep_inside;
}

void StencilClip::begin_frame(const glm::mat4& clip_from_world) {
  HVR_CHECK(prepared());
  if (const GLint bits = stencil_bits(); bits < 8)
    throw GlError("stencil clip: the bound framebuffer has " + std::to_string(bits) + " stencil bits (8 needed)");
  clip_from_world_ = clip_from_world;
  glGetIntegerv(GL_VIEWPORT, &viewport_[0]);
  std::vector<float> corners;
  for (int c = 0; c < 8; ++c)
    corners.insert(corners.end(), {static_cast<float>(c & 1 ? hi_.x : lo_.x), static_cast<float>(c & 2 ? hi_.y : lo_.y),
                                   static_cast<float>(c & 4 ? hi_.z : lo_.z)});
  footprint_ = window_bounds(corners.data(), 8);
  // Outside the footprint no face is ever drawn, so the bit stays as cleared here all frame long,
  // and mark() need not clear or draw there.
  StateScope scope;
  clear_bit(bit_, viewport_);
  dirty_ = glm::ivec4(0);
}

void StencilClip::sort_for(const glm::dvec3& normal) {
  const std::size_t n = corners_.size() / 3;
  std::vector<std::pair<double, std::size_t>> order(n);
  for (std::size_t t = 0; t < n; ++t) {
    double key = -std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < 3; ++k) key = std::max(key, glm::dot(normal, glm::dvec3(corners_[3 * t + k])));
    order[t] = {key, t};
  }
  // Descending, ties by index: the same order for the same input on every run.
  std::sort(order.begin(), order.end(), [](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : a.second < b.second;
  });
  std::vector<glm::vec3> sorted(corners_.size());
  for (std::size_t t = 0; t < n; ++t) {
    sorted_keys_[t] = order[t].first;
    for (std::size_t k = 0; k < 3; ++k) sorted[3 * t + k] = corners_[3 * order[t].second + k];
  }
  corners_ = std::move(sorted);
  glBindBuffer(GL_ARRAY_BUFFER, gl_->vertices.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(corners_.size() * sizeof(glm::vec3)), corners_.data(),
               GL_DYNAMIC_DRAW);
  sorted_normal_ = normal;
}

bool StencilClip::crosses(const glm::dvec4& plane) const {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 q(c & 1 ? hi_.x : lo_.x, c & 2 ? hi_.y : lo_.y, c & 4 ? hi_.z : lo_.z);
    const double d = glm::dot(glm::dvec3(plane), q) + plane.w;
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  return lo < 0.0 && hi > 0.0;
}

glm::ivec4 StencilClip::window_bounds(const float* world_xyz, std::size_t points) const {
  const glm::ivec4 viewport = viewport_;
  float x0 = std::numeric_limits<float>::infinity(), y0 = x0, x1 = -x0, y1 = -x0;
  for (std::size_t i = 0; i < points; ++i) {
    const float* w = world_xyz + 3 * i;
    const glm::vec4 c = clip_from_world_ * glm::vec4(w[0], w[1], w[2], 1.0f);
    if (!(c.w > 0.0f)) return viewport;
    x0 = std::min(x0, c.x / c.w);
    x1 = std::max(x1, c.x / c.w);
    y0 = std::min(y0, c.y / c.w);
    y1 = std::max(y1, c.y / c.w);
  }
  if (points == 0) return {viewport.x, viewport.y, 0, 0};
  // NDC -> window, one pixel of margin for rounding; the intersection clamps to the viewport.
  auto to_window = [](float ndc, int origin, int size) { return origin + 0.5 * (double(ndc) + 1.0) * size; };
  const double wx0 = std::floor(to_window(x0, viewport.x, viewport.z)) - 1.0;
  const double wx1 = std::ceil(to_window(x1, viewport.x, viewport.z)) + 1.0;
  const double wy0 = std::floor(to_window(y0, viewport.y, viewport.w)) - 1.0;
  const double wy1 = std::ceil(to_window(y1, viewport.y, viewport.w)) + 1.0;
  const double big = 1 << 30;
  auto clamp = [&](double v) { return static_cast<int>(std::clamp(v, -big, big)); };
  const glm::ivec4 rect{clamp(wx0), clamp(wy0), clamp(wx1) - clamp(wx0), clamp(wy1) - clamp(wy0)};
  return intersect(rect, viewport);
}

void StencilClip::mark(const glm::dvec4& slice_plane_world) { mark(slice_plane_world, viewport_); }

void StencilClip::mark(const glm::dvec4& slice_plane_world, const glm::ivec4& region) {
  HVR_CHECK(prepared());
  const glm::ivec4 r = intersect(region, footprint_);
  if (empty(r)) return;  // the bit is 0 ("outside") there since begin_frame
  StateScope scope;
  if (!crosses(slice_plane_world)) {
    // All of the geometry on one side: every line crosses it an even number of times behind the
    // slice (or not at all), so the cross-section is empty: only what earlier marks set is cleared.
    const glm::ivec4 stale = intersect(dirty_, r);
    if (!empty(stale)) {
      clear_bit(bit_, stale);
      if (stale == dirty_) dirty_ = glm::ivec4(0);
    }
    return;
  }
  clear_bit(bit_, r);  // "the stencil buffer has to be cleared in order to process the next slice"
  dirty_ = unite(dirty_, r);

  glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
  glDepthMask(GL_FALSE);
  glDisable(GL_DEPTH_TEST);
  glEnable(GL_STENCIL_TEST);
  glStencilFunc(GL_ALWAYS, 0, 0xff);
  glStencilOp(GL_KEEP, GL_KEEP, GL_INVERT);  // with bit_ as the write mask: toggle bit_
  // The paper's "additional clipping plane with the orientation and position of the slice":
  // everything in front of the slice is cut away. Depth clamping switches off the near and far
  // planes, so no face behind the slice is lost beyond the far plane.
  glEnable(GL_CLIP_DISTANCE0);
  glEnable(GL_DEPTH_CLAMP);
  glUseProgram(gl_->program.id());
  glUniformMatrix4fv(gl_->u_clip_from_world, 1, GL_FALSE, &clip_from_world_[0][0]);
  glUniform4f(gl_->u_slice_plane, static_cast<float>(slice_plane_world.x), static_cast<float>(slice_plane_world.y),
              static_cast<float>(slice_plane_world.z), static_cast<float>(slice_plane_world.w));
  glBindVertexArray(gl_->vertex_array.id());
  glEnable(GL_CULL_FACE);
  // Only triangles with a corner behind the plane can toggle anything: with the triangles sorted
  // by their farthest corner along the plane's normal (once per normal, i.e. once per frame for
  // view-aligned slices), they are a prefix. The margin covers float clip distances against the
  // double keys; extra triangles are cut away by the clip distance anyway.
  const glm::dvec3 normal(slice_plane_world);
  if (normal != sorted_normal_) sort_for(normal);
  const double margin = 1e-5 * (glm::length(hi_ - lo_) + std::abs(slice_plane_world.w));
  const auto behind = std::partition_point(sorted_keys_.begin(), sorted_keys_.end(),
                                           [&](double key) { return key + slice_plane_world.w > -margin; });
  const GLsizei count = static_cast<GLsizei>(3 * (behind - sorted_keys_.begin()));
  // Pass 1: the back faces behind the slice ("wherever a pixel would have been drawn the stencil
  // buffer is set"). Pass 2: the front faces behind it, which lie in front of every back face
  // that was set erroneously, toggle those pixels back. Toggling makes the two passes' order
  // and the mesh's winding irrelevant: the bit is the parity of the crossings (docs).
  glCullFace(GL_FRONT);
  glDrawArrays(GL_TRIANGLES, 0, count);
  glCullFace(GL_BACK);
  glDrawArrays(GL_TRIANGLES, 0, count);
}

StencilTest StencilClip::kept_test(bool keep_inside) const {
  return {keep_inside ? static_cast<GLint>(bit_) : 0, bit_};
}

void StencilClip::restrict_to_kept(bool keep_inside) const {
  const StencilTest t = kept_test(keep_inside);
  glEnable(GL_STENCIL_TEST);
  glStencilFunc(GL_EQUAL, t.ref, t.mask);
  glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
  glStencilMask(~bit_);
}

void StencilClip::end() const {
  glDisable(GL_STENCIL_TEST);
  glStencilFunc(GL_ALWAYS, 0, ~0u);
  glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
  glStencilMask(~0u);
}

void StencilClip::draw_slices(const glm::dvec3& forward, const std::vector<Slice>& slices, const float* vertices,
                              const DrawSlices& draw) {
  // The slice plane dot(forward, x) = c, positive behind it (away from the eye).
  auto plane = [&](const Slice& r) { return glm::dvec4(forward, -r.offset); };
  for (std::size_t i = 0; i < slices.size();) {
    const bool cuts = crosses(plane(slices[i]));
    std::size_t j = i + 1;
    while (!cuts && j < slices.size() && !crosses(plane(slices[j]))) ++j;
    const GLint first = slices[i].first;
    const GLsizei count = slices[j - 1].first + slices[j - 1].count - first;
    if (cuts) {
      const float* polygon = vertices + 3 * static_cast<std::size_t>(first);
      mark(plane(slices[i]), window_bounds(polygon, static_cast<std::size_t>(count)));
      draw(first, count, true);
    } else if (!keep_inside_) {
      draw(first, count, false);
    }
    i = j;
  }
}

}  // namespace hvr::gl
