// A scene's clipping geometry (004 §2, "arbitrary clipping geometry"): a box, a sphere or a
// closed triangle mesh in world coordinates, and which side of it stays visible. The reference
// ray caster clips analytically (box, sphere) or by the exact point-in-mesh test (meshes); the
// GL methods clip with the stencil buffer, drawing `triangles()`.
#pragma once

#include <memory>
#include <string>

#include <glm/glm.hpp>

#include "core/triangle_mesh.h"

namespace hvr {

struct ClipGeometry {
  enum class Shape { kBox, kSphere, kMesh };
  Shape shape = Shape::kBox;
  glm::dvec3 lo{0.0}, hi{0.0};         // kBox
  glm::dvec3 center{0.0};              // kSphere
  double radius = 0.0;                 // kSphere
  int segments = 64;                   // kSphere: tessellation for the stencil pass (longitude steps)
  std::string file;                    // kMesh, as resolved
  bool keep_inside = false;            // false: the part inside the geometry is cut away
  std::shared_ptr<const TriangleMesh> mesh;    // kMesh: closed (check_closed passed)
  std::shared_ptr<const InsideTest> inside_test;  // kMesh

  // Whether world point p is inside the geometry: exact for the box (lo <= p <= hi) and the sphere
  // (|p - c| <= r), the parity test for meshes.
  bool inside(const glm::dvec3& p) const;
  // Whether a sample at p is visible (kept) under this clip.
  bool keeps(const glm::dvec3& p) const { return inside(p) == keep_inside; }
  // The closed, consistently outward-wound triangles a stencil pass draws: the mesh's own, the
  // box's 12, or the sphere tessellated with `segments` steps of longitude and segments / 2 of
  // latitude, its vertices on the sphere (so the polygon lies inside it, by at most
  // r (1 - cos(pi / segments))).
  TriangleMesh triangles() const;
};

}  // namespace hvr
