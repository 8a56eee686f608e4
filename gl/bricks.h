// Bricking shared by the slicers: a grid of voxel blocks that share their boundary planes, their
// back-to-front visibility order, and the shader's position test that gives every fragment to
// exactly one brick.
#pragma once

#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/volume.h"
#include "gl/loader.h"

namespace hvr::gl {

struct BrickExtent {
  glm::ivec3 lo, hi;  // voxel indices, inclusive
};

struct BrickGrid {
  glm::ivec3 counts{1};
  int cells = 1;                     // cells per brick along each axis
  std::vector<BrickExtent> extents;  // x fastest, then y, then z
  std::size_t index(int bx, int by, int bz) const {
    return (static_cast<std::size_t>(bz) * counts.y + by) * counts.x + bx;
  }
};

// Bricks of at most `max_voxels` per axis (>= 2). InputError naming `what` beyond 4096 bricks.
BrickGrid make_brick_grid(glm::ivec3 dims, int max_voxels, std::string_view what);

// Brick indices back to front for the view: along each axis from the far side toward the eye
// (perspective: from both ends toward the eye's slab), valid for a grid of boxes.
std::vector<std::size_t> visibility_order(const BrickGrid& grid, const View& view, const Volume& volume);

// One brick's voxels (x fastest) copied out of a whole-volume array.
template <class T>
std::vector<T> extract_block(const T* all, glm::ivec3 dims, const BrickExtent& b) {
  const glm::ivec3 n = b.hi - b.lo + 1;
  std::vector<T> out(static_cast<std::size_t>(n.x) * n.y * n.z);
  std::size_t i = 0;
  for (int k = b.lo.z; k <= b.hi.z; ++k)
    for (int j = b.lo.y; j <= b.hi.y; ++j)
      for (int x = b.lo.x; x <= b.hi.x; ++x) out[i++] = all[(static_cast<std::size_t>(k) * dims.y + j) * dims.x + x];
  return out;
}

// World box of a brick and the box its polygons are cut from: a quarter voxel larger, so that the
// shader's position test (u_brick_lo/hi/closed), not rasterised edges, decides coverage.
struct BrickBoxes {
  glm::dvec3 lo, hi, cut_lo, cut_hi;
};
// The polygon where the plane dot(x, n) = c cuts the box [lo, hi], as a triangle fan (world xyz
// floats) appended to `out`; nothing when the plane misses the box or only touches it. u and v
// span the plane (they order the corners).
void append_plane_polygon(const glm::dvec3& lo, const glm::dvec3& hi, const glm::dvec3& n, double c,
                          const glm::dvec3& u, const glm::dvec3& v, std::vector<float>& out);

// The planes perpendicular to the view axis on the ray caster's lattice (distance t = k * step
// from the eye plane) that cut the box [lo, hi], back to front, as offsets c of dot(x, forward) = c.
std::vector<double> view_slice_offsets(const glm::dvec3& lo, const glm::dvec3& hi, const View& view, double step);

BrickBoxes brick_boxes(const Volume& volume, const BrickExtent& b);
void set_brick_uniforms(GLuint program, const Volume& volume, const BrickExtent& b);

}  // namespace hvr::gl
