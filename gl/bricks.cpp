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

void append_plane_polygon(const glm::dvec3& lo, const glm::dvec3& hi, const glm::dvec3& n, double c, const glm::dvec3& u,
                  const glm::dvec3& v, std::vector<float>& out) {
  glm::dvec3 points[12];
  int count = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    for (int e = 0; e < 4; ++e) {
      glm::dvec3 p0, p1;
      p0[a1] = p1[a1] = (e & 1) ? hi[a1] : lo[a1];
      p0[a2] = p1[a2] = (e & 2) ? hi[a2] : lo[a2];
      p0[axis] = lo[axis];
      p1[axis] = hi[axis];
      const double d0 = glm::dot(p0, n) - c, d1 = glm::dot(p1, n) - c;
      if ((d0 < 0) == (d1 < 0) || d0 == d1) continue;
      points[count++] = p0 + (p1 - p0) * (d0 / (d0 - d1));
    }
  }
  if (count < 3) return;
  glm::dvec3 centre(0.0);
  for (int i = 0; i < count; ++i) centre += points[i];
  centre /= count;
  // Order the (at most 6) corners by angle about the centre: insertion sort.
  double angle[12];
  for (int i = 0; i < count; ++i) angle[i] = std::atan2(glm::dot(points[i] - centre, v), glm::dot(points[i] - centre, u));
  for (int i = 1; i < count; ++i)
    for (int j = i; j > 0 && angle[j] < angle[j - 1]; --j) {
      std::swap(angle[j], angle[j - 1]);
      std::swap(points[j], points[j - 1]);
    }
  for (int i = 1; i + 1 < count; ++i)
    for (const glm::dvec3& p : {points[0], points[i], points[i + 1]})
      out.insert(out.end(), {static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z)});
}


std::vector<double> view_slice_offsets(const glm::dvec3& lo, const glm::dvec3& hi, const View& view, double step) {
  double near = 1e300, far = -1e300;
  for (int c = 0; c < 8; ++c) {
    const glm::dvec3 q((c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z);
    near = std::min(near, glm::dot(q - view.eye, view.forward));
    far = std::max(far, glm::dot(q - view.eye, view.forward));
  }
  const double e0 = glm::dot(view.eye, view.forward);
  std::vector<double> offsets;
  for (double k = std::floor(far / step); k * step >= near; k -= 1.0) offsets.push_back(e0 + k * step);
  return offsets;
}

}  // namespace hvr::gl
