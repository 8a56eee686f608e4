// Brick grids, visibility order and the ownership uniforms.
#include "gl/bricks.h"

#include <algorithm>
#include <cmath>

#include "core/errors.h"

namespace hvr::gl {

BrickGrid make_brick_grid(glm::ivec3 d, int max_voxels, std::string_view what) {
  BrickGrid g;
  g.cells = std::max(max_voxels - 1, 1);
  g.counts = glm::max((d - 1 + g.cells - 1) / g.cells, glm::ivec3(1));
  const std::size_t total = static_cast<std::size_t>(g.counts.x) * g.counts.y * g.counts.z;
  if (total > 4096)
    throw InputError(std::string(what) + ": " + std::to_string(d.x) + "x" + std::to_string(d.y) + "x" +
                     std::to_string(d.z) + " needs " + std::to_string(total) + " bricks of " +
                     std::to_string(max_voxels) + "^3, more than the 4096 allowed");
  for (int bz = 0; bz < g.counts.z; ++bz)
    for (int by = 0; by < g.counts.y; ++by)
      for (int bx = 0; bx < g.counts.x; ++bx) {
        const glm::ivec3 lo = glm::ivec3(bx, by, bz) * g.cells;
        g.extents.push_back({lo, glm::min(lo + g.cells, d - 1)});
      }
  return g;
}

std::vector<std::size_t> visibility_order(const BrickGrid& g, const View& view, const Volume& volume) {
  auto order = [&](int axis) {
    std::vector<int> idx;
    const int n = g.counts[axis];
    if (view.projection == Projection::kOrthographic) {
      for (int i = 0; i < n; ++i) idx.push_back(view.forward[axis] > 0 ? n - 1 - i : i);
      return idx;
    }
    const double e = (view.eye[axis] - volume.origin()[axis]) / volume.spacing()[axis];  // index space
    std::vector<std::pair<double, int>> by_distance;
    for (int i = 0; i < n; ++i) {
      const double c = 0.5 * (i * g.cells + std::min((i + 1) * g.cells, volume.dims()[axis] - 1));
      by_distance.push_back({-std::abs(c - e), i});  // farthest first
    }
    std::sort(by_distance.begin(), by_distance.end());
    for (const auto& [dist, i] : by_distance) idx.push_back(i);
    return idx;
  };
  const auto ox = order(0), oy = order(1), oz = order(2);
  std::vector<std::size_t> out;
  for (int bz : oz)
    for (int by : oy)
      for (int bx : ox) out.push_back(g.index(bx, by, bz));
  return out;
}

BrickBoxes brick_boxes(const Volume& volume, const BrickExtent& b) {
  BrickBoxes boxes;
  boxes.lo = volume.origin() + glm::dvec3(b.lo) * volume.spacing();
  boxes.hi = volume.origin() + glm::dvec3(b.hi) * volume.spacing();
  const glm::dvec3 margin = 0.25 * volume.spacing();
  boxes.cut_lo = boxes.lo - margin;
  boxes.cut_hi = boxes.hi + margin;
  return boxes;
}

void set_brick_uniforms(GLuint p, const Volume& volume, const BrickExtent& b) {
  const BrickBoxes boxes = brick_boxes(volume, b);
  const glm::ivec3 last = volume.dims() - 1;
  glUniform3f(glGetUniformLocation(p, "u_brick_lo"), float(boxes.lo.x), float(boxes.lo.y), float(boxes.lo.z));
  glUniform3f(glGetUniformLocation(p, "u_brick_hi"), float(boxes.hi.x), float(boxes.hi.y), float(boxes.hi.z));
  glUniform3f(glGetUniformLocation(p, "u_brick_closed"), b.hi.x == last.x, b.hi.y == last.y, b.hi.z == last.z);
}

}  // namespace hvr::gl
