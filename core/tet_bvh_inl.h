// TetBvh's traversal templates (included by core/tet_mesh.h). World coordinates.
// Both visit whole leaves (up to 4 cells) whose box the query meets, so the cells passed to f are
// a superset of those whose own box it meets; each cell at most once. Callers test the cell.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace hvr {

template <class F>
void TetBvh::for_each_cell_on_ray(const glm::dvec3& origin, const glm::dvec3& direction, double t0, double t1,
                                  F&& f) const {
  if (nodes_.empty() || !(t1 >= t0)) return;
  // Slab test with IEEE infinities for zero direction components; a NaN from 0 * inf (origin on a
  // slab plane of a zero component) is resolved by treating that axis as unbounded only when the
  // origin lies inside the slab.
  glm::dvec3 inv;
  for (int a = 0; a < 3; ++a) inv[a] = 1.0 / direction[a];
  auto hits = [&](const Node& n) {
    double lo = t0, hi = t1;
    for (int a = 0; a < 3; ++a) {
      if (direction[a] == 0.0) {
        if (origin[a] < n.lo[a] || origin[a] > n.hi[a]) return false;
        continue;
      }
      double ta = (n.lo[a] - origin[a]) * inv[a], tb = (n.hi[a] - origin[a]) * inv[a];
      if (ta > tb) std::swap(ta, tb);
      lo = std::max(lo, ta);
      hi = std::min(hi, tb);
      if (lo > hi) return false;
    }
    return true;
  };
  std::uint32_t stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (!hits(n)) continue;
    if (n.count > 0) {
      for (std::uint32_t i = 0; i < n.count; ++i) f(cells_[n.first + i]);
    } else {
      const auto self = static_cast<std::uint32_t>(&n - nodes_.data());
      stack[top++] = n.first;
      stack[top++] = self + 1;
    }
  }
}

template <class F>
void TetBvh::for_each_cell_in_box(const glm::dvec3& lo, const glm::dvec3& hi, F&& f) const {
  if (nodes_.empty()) return;
  std::uint32_t stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (n.lo.x > hi.x || n.hi.x < lo.x || n.lo.y > hi.y || n.hi.y < lo.y || n.lo.z > hi.z || n.hi.z < lo.z) continue;
    if (n.count > 0) {
      for (std::uint32_t i = 0; i < n.count; ++i) f(cells_[n.first + i]);
    } else {
      const auto self = static_cast<std::uint32_t>(&n - nodes_.data());
      stack[top++] = n.first;
      stack[top++] = self + 1;
    }
  }
}

}  // namespace hvr
