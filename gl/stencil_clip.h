// Arbitrary clipping geometry with the stencil buffer (004 §2.1): for one slice plane at a time,
// the cross-section of a closed triangle mesh with the plane is written into one stencil bit, and
// the slice is then drawn only where that bit says "kept". World space; the plane and the mesh are
// given in world coordinates, the matrix maps world to clip space.
//
// The passes (docs/stencil-clip.md has the derivation): with gl_ClipDistance cutting away every
// part of the mesh in front of the slice plane, (1) the back faces behind the plane toggle the bit,
// (2) the front faces behind the plane toggle it again, fixing the pixels where a back face was
// hit from outside the mesh. The bit is then the parity of the surface crossings behind the slice
// point on the pixel's ray: 1 exactly where the slice point lies inside the mesh, for any closed
// mesh, any winding, the eye inside or outside it. Depth clamping keeps the far plane from cutting
// the mesh; the slice-plane cut leaves nothing near the eye, so the near plane never cuts it
// either. No depth buffer is read or written.
#pragma once

#include <cstddef>
#include <functional>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "core/clip_geometry.h"
#include "gl/objects.h"

namespace hvr::gl {

// A stencil test: passes where (stencil & mask) == ref.
struct StencilTest {
  GLint ref = 0;
  GLuint mask = 0;
};

// Owns the clip geometry's GL buffers and program. Requirements on the bound draw framebuffer: a
// stencil attachment with at least 8 bits (OffscreenTarget's depth24/stencil8 or depth32f/stencil8).
// The class owns one stencil bit, `bit()` (default 0x80); other stencil users in the same pass
// must keep it out of their write mask (glStencilMask) and may combine their own test with
// kept_test() (func GL_EQUAL, ref | kept.ref, mask | kept.mask). Every call below needs the context
// current and leaves all GL state it does not document as it found it.
class StencilClip {
 public:
  // Creates no GL object (so it may be constructed before a context exists).
  explicit StencilClip(GLuint bit = 0x80) : bit_(bit) {}

  // Uploads geometry.triangles() and builds the program (needs the current context). May be
  // called again with another geometry; nothing of `geometry` is referenced afterwards.
  void prepare(const ClipGeometry& geometry);
  bool prepared() const { return triangle_count_ > 0; }
  bool keep_inside() const { return keep_inside_; }
  GLuint bit() const { return bit_; }
  std::size_t triangle_count() const { return triangle_count_; }

  // Once per frame, with the target bound and its viewport set: remembers the view and the window
  // rectangle the geometry can cover, and clears bit() over the whole viewport (other bits are
  // untouched). `clip_from_world` is the matrix the slices are drawn with.
  void begin_frame(const glm::mat4& clip_from_world);

  // Writes bit() = "the slice point lies inside the geometry" for every pixel in `region`
  // (x, y, width, height in window pixels; the default: the viewport). The slice plane is
  // dot(plane.xyz, x) + plane.w = 0 in world space, oriented so that the eye (orthographic: the
  // side the view comes from) lies on the negative side: the positive side is "behind the slice".
  // Outside `region` the bit keeps whatever it had. Restores every piece of state it changes
  // (program, vertex array, array buffer binding, colour/depth/stencil masks, stencil func/op, cull
  // face, scissor, depth test, depth clamp, clip distance 0, the stencil test's enable).
  // A plane that misses the geometry's bounding box has an empty cross-section; then mark() only
  // clears what earlier marks left in `region` and draws nothing.
  void mark(const glm::dvec4& slice_plane_world, const glm::ivec4& region);
  void mark(const glm::dvec4& slice_plane_world);
  // Whether the plane cuts the geometry's bounding box (strictly: a plane through a face or
  // corner of the box counts as missing it). When it does not, every slice point is outside and
  // a caller may skip the stencil for that slice altogether.
  bool crosses(const glm::dvec4& slice_plane_world) const;

  // The test that passes only where the slice is kept: keep_inside (default: the geometry's
  // "keep") true passes where the slice point is inside the geometry, false where it is outside.
  StencilTest kept_test() const { return kept_test(keep_inside_); }
  StencilTest kept_test(bool keep_inside) const;
  // Enables the stencil test with kept_test(...), stencil ops GL_KEEP and a write mask without
  // bit(): subsequent draws touch only the kept pixels of the last mark()'s slice. Changes the
  // stencil state and leaves it so; call end() (or restore it yourself) when the slices are done.
  void restrict_to_kept() const { restrict_to_kept(keep_inside_); }
  void restrict_to_kept(bool keep_inside) const;
  // Disables the stencil test and resets func (GL_ALWAYS, 0, all bits), ops (GL_KEEP) and the
  // write mask (all bits): GL's defaults.
  void end() const;

  // The window rectangle (x, y, width, height) the geometry can cover in this frame, clamped to
  // the viewport: the projected corners of its bounding box, or the whole viewport when a corner
  // lies at or behind the eye plane. Set by begin_frame().
  glm::ivec4 footprint() const { return footprint_; }
  // The window rectangle that holds the given world points (xyz floats, e.g. a slice polygon) in
  // this frame, one pixel of margin, clamped to the viewport; the whole viewport when a point lies
  // at or behind the eye plane. For mark()'s region.
  glm::ivec4 window_bounds(const float* world_xyz, std::size_t points) const;

  // One slice polygon's triangles, vertices [first, first + count) of the bound array buffer,
  // lying in the plane dot(forward, x) = offset.
  struct Slice {
    double offset;
    GLint first;
    GLsizei count;
  };
  // Draws `slices` (front to back, consecutive in the buffer; `vertices` their xyz floats on the
  // CPU) through the clip: a slice that crosses the geometry's bounding box gets mark() over its
  // polygon's footprint, then draw(first, count, true), which must restrict itself to the kept
  // pixels (restrict_to_kept or kept_test); a run of slices that miss the box is all outside, so
  // it is one draw(first, count, false) when the outside is kept and none when the inside is.
  using DrawSlices = std::function<void(GLint first, GLsizei count, bool clipped)>;
  void draw_slices(const glm::dvec3& forward, const std::vector<Slice>& slices, const float* vertices,
                   const DrawSlices& draw);

 private:
  GLuint bit_;
  bool keep_inside_ = false;
  std::size_t triangle_count_ = 0;
  glm::dvec3 lo_{0.0}, hi_{0.0};  // the geometry's bounding box
  glm::mat4 clip_from_world_{1.0f};
  glm::ivec4 viewport_{0}, footprint_{0};
  glm::ivec4 dirty_{0};  // holds every pixel where the bit may be 1 (x, y, width, height)
  // The triangles' corners as uploaded, sorted by their farthest corner along sorted_normal_
  // (sorted_keys_: that largest dot product per triangle, descending); see mark().
  std::vector<glm::vec3> corners_;
  glm::dvec3 sorted_normal_{0.0};
  std::vector<double> sorted_keys_;
  void sort_for(const glm::dvec3& normal);
  struct Objects {  // created by prepare(), with the context current
    Program program;
    VertexArray vertex_array;
    Buffer vertices;
    GLint u_clip_from_world = -1, u_slice_plane = -1;
  };
  std::optional<Objects> gl_;
};

}  // namespace hvr::gl
