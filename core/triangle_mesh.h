// Closed triangle meshes for clipping, in world coordinates: the closedness check, a point-in-mesh
// test by the parity of ray crossings, and the exact orientation predicates it rests on.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

namespace hvr {

struct TriangleMesh {
  std::vector<glm::dvec3> vertices;
  std::vector<glm::ivec3> triangles;  // indices into `vertices`, any winding
};

// InputError "<what>: ..." unless the mesh bounds a volume: at least 4 triangles, every vertex
// finite, every index in range, no triangle with a repeated index or zero area (tested exactly),
// and every undirected edge used by exactly two triangles. Orientation is not required.
void check_closed(const TriangleMesh& mesh, std::string_view what);

// Whether points lie inside a closed mesh (one that passed check_closed; the index range is
// checked again, closedness is not): the parity of the crossings of the ray from p along +x.
// The parity argument needs only that every edge is used by an even number of triangles.
//
// Ties are broken by symbolic perturbation: p is classified as the point
// p + (-h, h^2, h^4) for an infinitesimal h > 0, a point that lies on no face plane (of a face
// the ray can cross) and whose ray meets no edge or vertex. Every predicate is evaluated exactly,
// so the answer is always that of one well-defined point: for p off the surface it is the
// true answer, for p on the surface it is that of p moved a hair along -x (then +y, then +z).
// An axis-aligned box [lo, hi] hence holds exactly the p with lo.x < x <= hi.x,
// lo.y <= y < hi.y, lo.z <= z < hi.z.
//
// The triangles are binned over (y, z) in a uniform grid of about sqrt(n) x sqrt(n) bins.
// inside() is const and touches no shared mutable state, so any number of threads may call it.
class InsideTest {
 public:
  // InputError if the bins would exceed the memory budget.
  explicit InsideTest(const TriangleMesh& closed_mesh);
  // False for NaN coordinates and for any point outside [lo(), hi()].
  bool inside(const glm::dvec3& p) const;
  // The bounding box of the triangles' vertices.
  glm::dvec3 lo() const { return lo_; }
  glm::dvec3 hi() const { return hi_; }

 private:
  struct Triangle {
    glm::dvec3 a, b, c;
    double x_min, x_max, y_min, y_max, z_min, z_max;
    int orientation;  // sign of the (y, z) projection's signed area, +1 or -1
  };
  int bin_y(double y) const;
  int bin_z(double z) const;

  glm::dvec3 lo_{0.0}, hi_{0.0};
  std::vector<Triangle> triangles_;  // only those whose (y, z) projection has non-zero area
  int bins_y_ = 1, bins_z_ = 1;
  double bins_per_y_ = 0.0, bins_per_z_ = 0.0;  // bins per unit length
  std::vector<std::size_t> bin_start_;          // bins_y_ * bins_z_ + 1 offsets into bin_triangles_
  std::vector<std::uint32_t> bin_triangles_;    // indices into triangles_, bin after bin
};

// Exact signs (-1, 0, +1) for any finite doubles: a floating-point filter, then exact integer
// arithmetic when the filter cannot decide. orientation_2d is the sign of det[a - c; b - c]
// (+1 when a, b, c turn counter-clockwise); orientation_3d is the sign of
// det[a - d; b - d; c - d].
int orientation_2d(const glm::dvec2& a, const glm::dvec2& b, const glm::dvec2& c);
int orientation_3d(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, const glm::dvec3& d);

}  // namespace hvr
