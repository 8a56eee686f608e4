// An unstructured grid of linear tetrahedra with one scalar per vertex, in world coordinates, and
// what every tetrahedral method needs from it: per-cell affine interpolation, cell and vertex
// gradients, face adjacency and a bounding-volume hierarchy (paper 004 section 4).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "core/volume.h"

namespace hvr {

// Linear cells other than tetrahedra, as readers meet them; VTK's vertex order (VTK_HEXAHEDRON
// 12, VTK_WEDGE 13, VTK_PYRAMID 14), which Gmsh and TetGen files are converted to by their reader.
enum class CellShape { kTetrahedron, kHexahedron, kWedge, kPyramid };

// What cleaning a mesh found and did; `hvr info` prints it.
struct TetMeshReport {
  std::size_t cells_read = 0;          // tetrahedra after splitting, before cleaning
  std::size_t degenerate_removed = 0;  // zero or near-zero volume (see kDegenerateVolume), dropped
  std::size_t inverted_reoriented = 0; // negative volume, two vertices swapped
  std::size_t unused_points = 0;       // points no cell uses (kept; they do not render)
};

// |6 V| / (longest edge)^3 below this is degenerate: a sliver whose affine solve has lost all
// significant digits of a double. A regular tetrahedron has 6V / l^3 = 0.707.
inline constexpr double kDegenerateVolume = 1e-12;
// Coordinates beyond this are refused by clean(): GL methods draw in float, and cubes of edge
// lengths (cell volumes) must stay finite in double.
inline constexpr double kMaxMeshCoordinate = 1e30;

struct TetMesh {
  std::string name;                               // file or phantom name, for messages
  std::vector<glm::dvec3> points;                 // world coordinates
  std::vector<double> values;                     // one scalar per point (finite after cleaning)
  std::vector<std::array<std::uint32_t, 4>> tets; // point indices; positive orientation after clean()

  std::size_t memory_bytes() const;
};

// Appends a linear cell of `shape` (VTK vertex order) as tetrahedra. Hexahedra, wedges and
// pyramids are split along face diagonals chosen from the global point indices (each quad face
// is cut through its smallest-index vertex), so two cells that share a face split it the same way
// and the result is conforming. InputError naming `what` for a wrong vertex count.
void append_cell(TetMesh& mesh, CellShape shape, std::span<const std::uint32_t> vertices, std::string_view what);

// Validates and cleans a mesh as read: InputError naming `what` (and the point or cell) for an
// index out of range, a count mismatch between points and values, a non-finite coordinate, or a
// mesh with no cell left; a non-finite value is an InputError too (meshes have no NaN policy).
// Degenerate cells are removed, inverted ones reoriented; both are counted in the report.
TetMeshReport clean(TetMesh& mesh, std::string_view what);

// Finite value range of the vertex scalars (ValueRange from core/volume.h).
ValueRange value_range(const TetMesh& mesh);
// Axis-aligned bounds of the points used by cells.
void bounds(const TetMesh& mesh, glm::dvec3& lo, glm::dvec3& hi);

// The affine function a cell interpolates: value(x) = value0 + dot(gradient, x - origin), with
// origin the cell's first vertex. Solved in cell-local coordinates in double precision.
struct CellLinear {
  glm::dvec3 origin{0.0};
  double value0 = 0.0;
  glm::dvec3 gradient{0.0};
  double at(const glm::dvec3& x) const { return value0 + glm::dot(gradient, x - origin); }
};
CellLinear cell_linear(const TetMesh& mesh, std::size_t cell);
// Barycentric weights of x in `cell` (sum 1; all >= 0 inside).
glm::dvec4 barycentric(const TetMesh& mesh, std::size_t cell, const glm::dvec3& x);
// Signed volume (positive for the orientation clean() establishes).
double signed_volume(const TetMesh& mesh, std::size_t cell);

// Per-vertex gradients: the volume-weighted mean of the constant gradients of the cells around
// each vertex (zero for an unused point).
std::vector<glm::dvec3> vertex_gradients(const TetMesh& mesh);

// Face adjacency: neighbour[c][i] is the cell across the face opposite vertex i of cell c, or -1
// on the boundary. A face shared by more than two cells is an InputError naming both cells.
struct TetTopology {
  std::vector<std::array<std::int32_t, 4>> neighbour;
  std::size_t boundary_faces = 0;
};
TetTopology build_topology(const TetMesh& mesh, std::string_view what);

// The vertices of the face opposite vertex `i` of a cell, ordered so the face normal (right-hand
// rule) points out of the cell for a positively oriented cell.
std::array<std::uint32_t, 3> face_vertices(const std::array<std::uint32_t, 4>& tet, int i);

// A bounding-volume hierarchy over the cells' boxes (binned SAH, leaves of up to 4 cells).
class TetBvh {
 public:
  TetBvh() = default;
  explicit TetBvh(const TetMesh& mesh);

  // The cell containing x (barycentric weights all >= -tolerance), or -1.
  std::int64_t locate(const TetMesh& mesh, const glm::dvec3& x, double tolerance = 1e-12) const;
  // Calls f(cell), once each, for at least every cell whose box the ray origin + t * direction,
  // t in [t0, t1], meets (whole leaves pass: a few neighbours may come too; test the cell itself);
  // in no particular order.
  template <class F>
  void for_each_cell_on_ray(const glm::dvec3& origin, const glm::dvec3& direction, double t0, double t1,
                            F&& f) const;
  // Calls f(cell), once each, for at least every cell whose box meets the box [lo, hi] (whole
  // leaves pass, as above).
  template <class F>
  void for_each_cell_in_box(const glm::dvec3& lo, const glm::dvec3& hi, F&& f) const;

  std::size_t memory_bytes() const;
  std::size_t node_count() const { return nodes_.size(); }

 private:
  struct Node {
    glm::dvec3 lo{0.0}, hi{0.0};
    std::uint32_t first = 0;  // leaf: first index into cells_; inner: index of the right child
    std::uint32_t count = 0;  // leaf: number of cells (> 0); inner: 0, left child is this + 1
  };
  std::vector<Node> nodes_;
  std::vector<std::uint32_t> cells_;
};

}  // namespace hvr

#include "core/tet_bvh_inl.h"
