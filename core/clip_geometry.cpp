#include "core/clip_geometry.h"

#include <cmath>
#include <numbers>

namespace hvr {

bool ClipGeometry::inside(const glm::dvec3& p) const {
  switch (shape) {
    case Shape::kBox: return glm::all(glm::greaterThanEqual(p, lo)) && glm::all(glm::lessThanEqual(p, hi));
    case Shape::kSphere: {
      const glm::dvec3 d = p - center;
      return glm::dot(d, d) <= radius * radius;
    }
    case Shape::kMesh: return inside_test->inside(p);
  }
  return false;
}

TriangleMesh ClipGeometry::triangles() const {
  TriangleMesh m;
  if (shape == Shape::kMesh) return *mesh;
  if (shape == Shape::kBox) {
    for (int i = 0; i < 8; ++i) m.vertices.push_back({i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z});
    // Counter-clockwise seen from outside.
    const int faces[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    for (const auto& f : faces) {
      m.triangles.push_back({f[0], f[1], f[2]});
      m.triangles.push_back({f[0], f[2], f[3]});
    }
    return m;
  }
  // A UV sphere: poles plus (segments / 2 - 1) rings of `segments` vertices.
  const int n_lon = segments, n_lat = segments / 2;
  const double pi = std::numbers::pi;
  m.vertices.push_back(center + glm::dvec3(0.0, 0.0, -radius));
  for (int j = 1; j < n_lat; ++j) {
    const double lat = -pi / 2 + pi * j / n_lat;
    for (int i = 0; i < n_lon; ++i) {
      const double lon = 2 * pi * i / n_lon;
      m.vertices.push_back(center + radius * glm::dvec3(std::cos(lat) * std::cos(lon), std::cos(lat) * std::sin(lon), std::sin(lat)));
    }
  }
  m.vertices.push_back(center + glm::dvec3(0.0, 0.0, radius));
  const int top = static_cast<int>(m.vertices.size()) - 1;
  auto ring = [&](int j, int i) { return 1 + (j - 1) * n_lon + (i % n_lon); };
  for (int i = 0; i < n_lon; ++i) m.triangles.push_back({0, ring(1, i + 1), ring(1, i)});
  for (int j = 1; j + 1 < n_lat; ++j)
    for (int i = 0; i < n_lon; ++i) {
      m.triangles.push_back({ring(j, i), ring(j, i + 1), ring(j + 1, i + 1)});
      m.triangles.push_back({ring(j, i), ring(j + 1, i + 1), ring(j + 1, i)});
    }
  for (int i = 0; i < n_lon; ++i) m.triangles.push_back({top, ring(n_lat - 1, i), ring(n_lat - 1, i + 1)});
  return m;
}

}  // namespace hvr
