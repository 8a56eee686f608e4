// The tetrahedral mesh core (paper 004 section 4): conforming splits of mixed cells, cleaning,
// per-cell affine interpolation, vertex gradients, face adjacency and the BVH. World coordinates.
#include "core/tet_mesh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <utility>

#include "core/errors.h"
#include "core/memory_budget.h"

namespace hvr {

std::size_t TetMesh::memory_bytes() const {
  return points.size() * sizeof(glm::dvec3) + values.size() * sizeof(double) + tets.size() * sizeof(tets[0]);
}

// ---------------------------------------------------------------------------------------------
// append_cell: Dompierre, Labbé, Vallet & Camarero (1999), "How to subdivide pyramids, prisms and
// hexahedra into tetrahedra". Every quadrilateral face is cut along the diagonal through its
// smallest vertex, a rule that only looks at the face's own indices, so the two cells sharing the
// face cut it alike. With that rule no cell needs an extra (Steiner) point: the smallest vertex of
// a prism lies on two of its quads, both cut through it; the smallest vertex of a hexahedron lies
// on three, all cut through it, which leaves only configurations that split into two prisms or
// into five tetrahedra (checked below). No centroid is ever added.

namespace {

// A cell vertex with its order key: the global index, ties (a cell repeating an index, which
// clean() drops as degenerate) broken by the local position, so the order is strict and the
// case analysis below stays valid for any input.
struct CellVertex {
  std::uint32_t index;
  std::uint64_t key;
};

void emit(TetMesh& mesh, const CellVertex& a, const CellVertex& b, const CellVertex& c, const CellVertex& d) {
  mesh.tets.push_back({a.index, b.index, c.index, d.index});
}

// True when the quad a-b-c-d (cyclic order) is cut along a-c, i.e. a-c holds its smallest vertex.
bool cut_ac(const CellVertex& a, const CellVertex& b, const CellVertex& c, const CellVertex& d) {
  return std::min(a.key, c.key) < std::min(b.key, d.key);
}

// Pyramid, VTK order: base quad 0-1-2-3, apex 4.
void split_pyramid(TetMesh& mesh, const std::array<CellVertex, 5>& p) {
  if (cut_ac(p[0], p[1], p[2], p[3])) {
    emit(mesh, p[0], p[1], p[2], p[4]);
    emit(mesh, p[0], p[2], p[3], p[4]);
  } else {
    emit(mesh, p[1], p[2], p[3], p[4]);
    emit(mesh, p[1], p[3], p[0], p[4]);
  }
}

// Wedge, VTK order: triangles 0-1-2 and 3-4-5, lateral edges 0-3, 1-4, 2-5.
void split_wedge(TetMesh& mesh, const std::array<CellVertex, 6>& w) {
  // Relabel so the smallest vertex is at 0: a rotation of the triangles, with the two triangles
  // swapped when it is on the second (a reflection; orientation is fixed by clean()).
  int smallest = 0;
  for (int i = 1; i < 6; ++i)
    if (w[i].key < w[smallest].key) smallest = i;
  const int k = smallest % 3, top = smallest < 3 ? 0 : 3, bottom = 3 - top;
  std::array<CellVertex, 6> r;
  for (int i = 0; i < 3; ++i) {
    r[i] = w[top + (k + i) % 3];
    r[3 + i] = w[bottom + (k + i) % 3];
  }
  // Quads 0-1-4-3 and 2-0-3-5 are cut through 0 (diagonals 0-4, 0-5); the tetrahedron 0-3-4-5
  // takes the far triangle, leaving the pyramid 1-2-5-4 with apex 0, cut as its quad says.
  emit(mesh, r[0], r[4], r[5], r[3]);
  if (cut_ac(r[1], r[2], r[5], r[4])) {
    emit(mesh, r[0], r[1], r[2], r[5]);
    emit(mesh, r[0], r[1], r[5], r[4]);
  } else {
    emit(mesh, r[0], r[1], r[2], r[4]);
    emit(mesh, r[0], r[4], r[2], r[5]);
  }
}

// Hexahedron, VTK order: 0-1-2-3 bottom, 4-7 above them.
void split_hexahedron(TetMesh& mesh, const std::array<CellVertex, 8>& h) {
  auto prisms = [&](std::array<int, 6> a, std::array<int, 6> b) {
    std::array<CellVertex, 6> wa, wb;
    for (int i = 0; i < 6; ++i) {
      wa[i] = h[a[i]];
      wb[i] = h[b[i]];
    }
    split_wedge(mesh, wa);
    split_wedge(mesh, wb);
  };
  // Faces listed so that "cut along the first and third vertex" on two opposite faces means the two
  // diagonals are parallel: then they span a diagonal plane cutting the hexahedron into two prisms.
  const bool bottom = cut_ac(h[0], h[1], h[2], h[3]), top = cut_ac(h[4], h[5], h[6], h[7]);
  const bool front = cut_ac(h[0], h[1], h[5], h[4]), back = cut_ac(h[3], h[2], h[6], h[7]);
  const bool left = cut_ac(h[0], h[3], h[7], h[4]), right = cut_ac(h[1], h[2], h[6], h[5]);
  if (bottom == top) {
    if (bottom) prisms({0, 1, 2, 4, 5, 6}, {0, 2, 3, 4, 6, 7});  // plane 0-2-6-4
    else prisms({1, 2, 3, 5, 6, 7}, {1, 3, 0, 5, 7, 4});         // plane 1-3-7-5
  } else if (front == back) {
    if (front) prisms({0, 1, 5, 3, 2, 6}, {0, 5, 4, 3, 6, 7});   // plane 0-5-6-3
    else prisms({0, 1, 4, 3, 2, 7}, {1, 5, 4, 2, 6, 7});         // plane 1-4-7-2
  } else if (left == right) {
    if (left) prisms({0, 3, 7, 1, 2, 6}, {0, 7, 4, 1, 6, 5});    // plane 0-7-6-1
    else prisms({0, 3, 4, 1, 2, 5}, {3, 7, 4, 2, 6, 5});         // plane 3-4-5-2
  } else if (bottom && front && left) {
    // Diagonals 0-2, 0-5, 0-7, 2-5, 2-7, 5-7: the central tetrahedron 0-2-5-7 and four corners.
    emit(mesh, h[0], h[2], h[5], h[7]);
    emit(mesh, h[1], h[0], h[2], h[5]);
    emit(mesh, h[3], h[0], h[2], h[7]);
    emit(mesh, h[4], h[0], h[5], h[7]);
    emit(mesh, h[6], h[2], h[5], h[7]);
  } else if (!bottom && !front && !left) {
    // The other alternating tetrad, 1-3-4-6.
    emit(mesh, h[1], h[3], h[4], h[6]);
    emit(mesh, h[0], h[1], h[3], h[4]);
    emit(mesh, h[2], h[1], h[3], h[6]);
    emit(mesh, h[5], h[1], h[4], h[6]);
    emit(mesh, h[7], h[3], h[4], h[6]);
  } else {
    // The six configurations that need a Steiner point have no vertex on three diagonals; the
    // smallest vertex always is on three.
    throw InvariantError("append_cell: hexahedron face diagonals admit no split without a centre point");
  }
}

template <std::size_t N>
std::array<CellVertex, N> cell_vertices(std::span<const std::uint32_t> vertices) {
  std::array<CellVertex, N> v;
  for (std::size_t i = 0; i < N; ++i) v[i] = {vertices[i], (std::uint64_t{vertices[i]} << 3) | i};
  return v;
}

}  // namespace

void append_cell(TetMesh& mesh, CellShape shape, std::span<const std::uint32_t> vertices, std::string_view what) {
  std::size_t expected = 4;
  const char* shape_name = "tetrahedron";
  switch (shape) {
    case CellShape::kTetrahedron: break;
    case CellShape::kHexahedron: expected = 8; shape_name = "hexahedron"; break;
    case CellShape::kWedge: expected = 6; shape_name = "wedge"; break;
    case CellShape::kPyramid: expected = 5; shape_name = "pyramid"; break;
  }
  if (vertices.size() != expected)
    throw InputError(std::string(what) + ": a " + shape_name + " has " + std::to_string(expected) +
                     " vertices, the cell gives " + std::to_string(vertices.size()));
  const std::size_t first = mesh.tets.size();
  switch (shape) {
    case CellShape::kTetrahedron: mesh.tets.push_back({vertices[0], vertices[1], vertices[2], vertices[3]}); return;
    case CellShape::kHexahedron: split_hexahedron(mesh, cell_vertices<8>(vertices)); break;
    case CellShape::kWedge: split_wedge(mesh, cell_vertices<6>(vertices)); break;
    case CellShape::kPyramid: split_pyramid(mesh, cell_vertices<5>(vertices)); break;
  }
  // The splits relabel vertices (a wedge's triangles swap when its smallest index is on the far
  // one), which can reflect a tetrahedron. Give every piece the orientation of the parent cell, so
  // that clean() counts as inverted exactly the cells the file has inverted. The parent's
  // orientation is that of one corner (VTK's conventions: a hexahedron's and a pyramid's base
  // normal points to the opposite face or apex, a wedge's first triangle's away from the second).
  // Indices not yet checked (clean() does that) leave the pieces as they are.
  for (auto v : vertices)
    if (v >= mesh.points.size()) return;
  auto det = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
    const glm::dvec3 p = mesh.points[a];
    return glm::dot(mesh.points[b] - p, glm::cross(mesh.points[c] - p, mesh.points[d] - p));
  };
  double parent = 0.0;
  switch (shape) {
    case CellShape::kHexahedron: parent = det(vertices[0], vertices[1], vertices[3], vertices[4]); break;
    case CellShape::kWedge: parent = -det(vertices[0], vertices[1], vertices[2], vertices[3]); break;
    case CellShape::kPyramid: parent = det(vertices[0], vertices[1], vertices[2], vertices[4]); break;
    case CellShape::kTetrahedron: break;
  }
  if (!(parent != 0.0) || !std::isfinite(parent)) return;
  for (std::size_t c = first; c < mesh.tets.size(); ++c) {
    auto& t = mesh.tets[c];
    const double own = det(t[0], t[1], t[2], t[3]);
    if ((own < 0.0 && parent > 0.0) || (own > 0.0 && parent < 0.0)) std::swap(t[2], t[3]);
  }
}

// ---------------------------------------------------------------------------------------------
// clean

namespace {

std::string format_point(const glm::dvec3& p) {
  std::ostringstream out;
  out << "(" << p.x << ", " << p.y << ", " << p.z << ")";
  return out.str();
}

}  // namespace

TetMeshReport clean(TetMesh& mesh, std::string_view what) {
  const std::string where(what);
  TetMeshReport report;
  report.cells_read = mesh.tets.size();
  if (mesh.points.size() != mesh.values.size())
    throw InputError(where + ": " + std::to_string(mesh.points.size()) + " points and " +
                     std::to_string(mesh.values.size()) + " values (one value per point)");
  if (mesh.points.size() > std::numeric_limits<std::uint32_t>::max())
    throw InputError(where + ": " + std::to_string(mesh.points.size()) + " points, more than 2^32 - 1");
  for (std::size_t i = 0; i < mesh.points.size(); ++i) {
    const glm::dvec3& p = mesh.points[i];
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
      throw InputError(where + ": point " + std::to_string(i) + " has a non-finite coordinate " + format_point(p));
    // The GL methods draw in float, and beyond float's range cell volumes (l^3) and gradients (0 *
    // inf) stop being numbers in double too: refused rather than rendered as nothing.
    if (std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)}) > kMaxMeshCoordinate)
      throw InputError(where + ": point " + std::to_string(i) + " " + format_point(p) +
                       " is beyond the coordinate range 1e30 the mesh methods compute in");
    if (!std::isfinite(mesh.values[i])) {
      std::ostringstream out;
      out << where << ": point " << i << ": value " << mesh.values[i] << " is not finite";
      throw InputError(out.str());
    }
  }
  const std::size_t n_points = mesh.points.size();
  std::vector<std::uint8_t> used(n_points, 0);
  std::size_t kept = 0;
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) {
    auto t = mesh.tets[c];
    for (int i = 0; i < 4; ++i)
      if (t[i] >= n_points)
        throw InputError(where + ": cell " + std::to_string(c) + " uses point " + std::to_string(t[i]) +
                         ", and there are " + std::to_string(n_points) + " points");
    bool repeated = false;
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) repeated = repeated || t[i] == t[j];
    if (repeated) {
      ++report.degenerate_removed;
      continue;
    }
    const glm::dvec3 p0 = mesh.points[t[0]], e1 = mesh.points[t[1]] - p0, e2 = mesh.points[t[2]] - p0,
                     e3 = mesh.points[t[3]] - p0;
    double longest2 = std::max({glm::dot(e1, e1), glm::dot(e2, e2), glm::dot(e3, e3)});
    longest2 = std::max({longest2, glm::dot(e2 - e1, e2 - e1), glm::dot(e3 - e1, e3 - e1), glm::dot(e3 - e2, e3 - e2)});
    const double longest = std::sqrt(longest2);
    // Scale-free: |6V| / l^3 is 0.707 for a regular cell whatever its size; below 1e-12 the affine
    // solve has lost its digits. Computed on edges scaled by 1/l, so that tiny coordinates cannot
    // underflow both sides to 0 (fuzzing found a cell at 1e-320 kept that way); a cell whose l^3
    // is not a normal double (l below 3e-103) cannot give cell_linear a finite 1/(6V) and is
    // degenerate too. The negated test also drops the NaN of overflowing products.
    const double inv = 1.0 / longest;
    const double six_v = glm::dot(e1 * inv, glm::cross(e2 * inv, e3 * inv));
    if (!(std::abs(six_v) >= kDegenerateVolume) || !std::isfinite(six_v) ||
        !(longest * longest * longest >= std::numeric_limits<double>::min())) {
      ++report.degenerate_removed;
      continue;
    }
    if (six_v < 0.0) {
      std::swap(t[2], t[3]);
      ++report.inverted_reoriented;
    }
    for (int i = 0; i < 4; ++i) used[t[i]] = 1;
    mesh.tets[kept++] = t;
  }
  mesh.tets.resize(kept);
  if (kept == 0) {
    if (report.cells_read == 0) throw InputError(where + ": the mesh has no cells");
    throw InputError(where + ": no cells left: all " + std::to_string(report.cells_read) +
                     " are degenerate (zero volume or a repeated vertex)");
  }
  for (auto u : used) report.unused_points += u == 0 ? 1 : 0;
  return report;
}

ValueRange value_range(const TetMesh& mesh) {
  ValueRange r;
  bool any = false;
  for (double v : mesh.values) {
    if (std::isnan(v)) ++r.nan_count;
    else if (v == std::numeric_limits<double>::infinity()) ++r.pos_inf_count;
    else if (v == -std::numeric_limits<double>::infinity()) ++r.neg_inf_count;
    else if (!any) { r.min = r.max = v; any = true; }
    else { r.min = std::min(r.min, v); r.max = std::max(r.max, v); }
  }
  return r;
}

double signed_volume(const TetMesh& mesh, std::size_t cell) {
  const auto& t = mesh.tets[cell];
  const glm::dvec3 p0 = mesh.points[t[0]];
  return glm::dot(mesh.points[t[1]] - p0, glm::cross(mesh.points[t[2]] - p0, mesh.points[t[3]] - p0)) / 6.0;
}

void bounds(const TetMesh& mesh, glm::dvec3& lo, glm::dvec3& hi) {
  lo = glm::dvec3(0.0);
  hi = glm::dvec3(0.0);
  bool first = true;
  for (const auto& t : mesh.tets)
    for (auto v : t) {
      const glm::dvec3& p = mesh.points[v];
      lo = first ? p : glm::min(lo, p);
      hi = first ? p : glm::max(hi, p);
      first = false;
    }
}

// ---------------------------------------------------------------------------------------------
// Per-cell affine interpolation. With edges e_i = p_i - p0 and differences d_i = f_i - f0, the
// gradient solves e_i . g = d_i; its closed form is the cross-product (adjugate) expression
// g = (d1 e2 x e3 + d2 e3 x e1 + d3 e1 x e2) / (6V), 6V = e1 . (e2 x e3): no pivoting, exact to
// rounding for a linear field, and finite whenever 6V is not ~0 (clean() guarantees
// |6V| >= 1e-12 l^3). The 4x4 system of paper 004 section 4 reduces to this 3x3 one in
// coordinates relative to vertex 0, which also keeps large world offsets out of the products.

namespace {

struct CellFrame {
  glm::dvec3 p0, c1, c2, c3;  // p0 and the scaled face normals e2 x e3, e3 x e1, e1 x e2
  double six_v;
};

CellFrame cell_frame(const TetMesh& mesh, const std::array<std::uint32_t, 4>& t) {
  CellFrame f;
  f.p0 = mesh.points[t[0]];
  const glm::dvec3 e1 = mesh.points[t[1]] - f.p0, e2 = mesh.points[t[2]] - f.p0, e3 = mesh.points[t[3]] - f.p0;
  f.c1 = glm::cross(e2, e3);
  f.c2 = glm::cross(e3, e1);
  f.c3 = glm::cross(e1, e2);
  f.six_v = glm::dot(e1, f.c1);
  return f;
}

}  // namespace

CellLinear cell_linear(const TetMesh& mesh, std::size_t cell) {
  const auto& t = mesh.tets[cell];
  const CellFrame f = cell_frame(mesh, t);
  CellLinear l;
  l.origin = f.p0;
  l.value0 = mesh.values[t[0]];
  // A zero-volume cell (only in a mesh clean() has not seen) interpolates a constant, never NaN.
  if (f.six_v == 0.0 || !std::isfinite(f.six_v)) return l;
  const double d1 = mesh.values[t[1]] - l.value0, d2 = mesh.values[t[2]] - l.value0, d3 = mesh.values[t[3]] - l.value0;
  l.gradient = (d1 * f.c1 + d2 * f.c2 + d3 * f.c3) / f.six_v;
  return l;
}

glm::dvec4 barycentric(const TetMesh& mesh, std::size_t cell, const glm::dvec3& x) {
  const CellFrame f = cell_frame(mesh, mesh.tets[cell]);
  if (f.six_v == 0.0 || !std::isfinite(f.six_v)) return glm::dvec4(-1.0);  // inside no zero-volume cell
  const glm::dvec3 r = x - f.p0;
  const double inv = 1.0 / f.six_v;
  const double l1 = glm::dot(r, f.c1) * inv, l2 = glm::dot(r, f.c2) * inv, l3 = glm::dot(r, f.c3) * inv;
  return {1.0 - l1 - l2 - l3, l1, l2, l3};
}

namespace {
std::string label(const TetMesh& mesh) { return mesh.name.empty() ? "mesh" : mesh.name; }
}  // namespace

std::vector<glm::dvec3> vertex_gradients(const TetMesh& mesh) {
  check_memory(mesh.points.size() * (sizeof(glm::dvec3) + sizeof(double)), label(mesh) + ": vertex gradients");
  std::vector<glm::dvec3> sum(mesh.points.size(), glm::dvec3(0.0));
  std::vector<double> weight(mesh.points.size(), 0.0);
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) {
    const double v = std::abs(signed_volume(mesh, c));
    const glm::dvec3 g = cell_linear(mesh, c).gradient * v;
    for (auto p : mesh.tets[c]) {
      sum[p] += g;
      weight[p] += v;
    }
  }
  for (std::size_t p = 0; p < sum.size(); ++p)
    if (weight[p] > 0.0) sum[p] /= weight[p];
  return sum;
}

// ---------------------------------------------------------------------------------------------
// Face adjacency: faces keyed by their sorted vertex triple (a, b, c), hashed on a alone, which is
// a perfect hash into one bucket per point (a counting sort, linear time); each bucket is then
// sorted by (b, c), so equal faces sit next to each other. Point indices of a mesh are spatially
// coherent, so unlike a hash table on the whole triple this touches memory mostly in order.

namespace {

std::array<std::uint32_t, 3> sorted_face(const std::array<std::uint32_t, 4>& t, int i) {
  std::array<std::uint32_t, 3> f;
  int n = 0;
  for (int j = 0; j < 4; ++j)
    if (j != i) f[n++] = t[j];
  if (f[0] > f[1]) std::swap(f[0], f[1]);
  if (f[1] > f[2]) std::swap(f[1], f[2]);
  if (f[0] > f[1]) std::swap(f[0], f[1]);
  return f;
}

struct FaceEntry {
  std::uint64_t rest;  // b << 32 | c
  std::uint32_t face;  // 4 * cell + local face
  bool operator<(const FaceEntry& o) const { return rest < o.rest || (rest == o.rest && face < o.face); }
};

}  // namespace

TetTopology build_topology(const TetMesh& mesh, std::string_view what) {
  const std::size_t n = mesh.tets.size(), n_points = mesh.points.size();
  if (n >= (std::size_t{1} << 30))
    throw InputError(std::string(what) + ": " + std::to_string(n) + " cells, more than face adjacency can index (2^30)");
  check_memory(4 * n * sizeof(FaceEntry) + (n_points + 1) * sizeof(std::uint32_t) + n * sizeof(std::array<std::int32_t, 4>),
               std::string(what) + ": face adjacency");
  std::vector<std::uint32_t> start(n_points + 1, 0);
  for (const auto& t : mesh.tets) {
    const std::uint32_t lowest = std::min({t[0], t[1], t[2], t[3]});
    // Three of the four faces hold the lowest vertex; the fourth's lowest is the second lowest.
    std::uint32_t second = std::numeric_limits<std::uint32_t>::max();
    for (auto v : t)
      if (v != lowest) second = std::min(second, v);
    start[lowest + 1] += 3;
    start[second + 1] += 1;
  }
  for (std::size_t p = 0; p < n_points; ++p) start[p + 1] += start[p];
  std::vector<FaceEntry> entries(4 * n);
  {
    std::vector<std::uint32_t> next(start.begin(), start.end() - 1);
    for (std::size_t c = 0; c < n; ++c)
      for (int i = 0; i < 4; ++i) {
        const auto f = sorted_face(mesh.tets[c], i);
        entries[next[f[0]]++] = {std::uint64_t{f[1]} << 32 | f[2], static_cast<std::uint32_t>(4 * c + static_cast<std::size_t>(i))};
      }
  }
  TetTopology topo;
  topo.neighbour.assign(n, {-1, -1, -1, -1});
  for (std::size_t p = 0; p < n_points; ++p) {
    const auto first = entries.begin() + start[p], last = entries.begin() + start[p + 1];
    std::sort(first, last);
    for (auto e = first; e != last;) {
      auto same = e + 1;
      while (same != last && same->rest == e->rest) ++same;
      if (same - e > 2) {
        std::ostringstream out;
        out << what << ": face (" << p << ", " << (e->rest >> 32) << ", " << (e->rest & 0xFFFFFFFFu)
            << ") is shared by cells " << e[0].face / 4 << ", " << e[1].face / 4 << " and " << e[2].face / 4
            << " (a face belongs to at most two)";
        throw InputError(out.str());
      }
      if (same - e == 2) {
        const std::uint32_t a = e[0].face, b = e[1].face;
        topo.neighbour[a / 4][a % 4] = static_cast<std::int32_t>(b / 4);
        topo.neighbour[b / 4][b % 4] = static_cast<std::int32_t>(a / 4);
      } else {
        ++topo.boundary_faces;
      }
      e = same;
    }
  }
  return topo;
}

std::array<std::uint32_t, 3> face_vertices(const std::array<std::uint32_t, 4>& tet, int i) {
  // For positive e1 . (e2 x e3) the faces (1,2,3), (0,3,2), (0,1,3), (0,2,1) wind counter-clockwise
  // seen from outside (checked by TetMesh.FaceVerticesPointOutward).
  static constexpr int kFaces[4][3] = {{1, 2, 3}, {0, 3, 2}, {0, 1, 3}, {0, 2, 1}};
  return {tet[kFaces[i][0]], tet[kFaces[i][1]], tet[kFaces[i][2]]};
}

// ---------------------------------------------------------------------------------------------
// TetBvh: binned SAH (16 bins per axis over the centroid bounds) with leaves of up to 4 cells.
// Traversal keeps a 64-entry stack, which holds depth + 1 entries at most, so the build switches
// to object-median splits (which halve the count) below depth kSahDepth: depth <= 24 + 32 < 63.

namespace {

constexpr int kBins = 16;
constexpr std::uint32_t kLeafCells = 4;
constexpr int kSahDepth = 24;

struct Box {
  glm::dvec3 lo{std::numeric_limits<double>::infinity()}, hi{-std::numeric_limits<double>::infinity()};
  void grow(const Box& b) {
    lo = glm::min(lo, b.lo);
    hi = glm::max(hi, b.hi);
  }
  double half_area() const {
    const glm::dvec3 d = hi - lo;
    return d.x * d.y + d.y * d.z + d.z * d.x;
  }
};

// A cell's box, carried through the build in place of its index so that binning and partitioning
// stream through memory instead of gathering boxes by index.
struct Ref {
  Box box;
  std::uint32_t cell;
  glm::dvec3 centroid() const { return 0.5 * (box.lo + box.hi); }
};

template <class Node>
struct Builder {
  std::uint32_t build(std::uint32_t begin, std::uint32_t end, int depth);

  std::vector<Node>& nodes;
  std::vector<Ref>& refs;
  int max_depth = 0;
};

template <class Node>
std::uint32_t Builder<Node>::build(std::uint32_t begin, std::uint32_t end, int depth) {
  max_depth = std::max(max_depth, depth);
  const auto self = static_cast<std::uint32_t>(nodes.size());
  nodes.emplace_back();
  Box box, cbox;
  for (std::uint32_t i = begin; i < end; ++i) {
    box.grow(refs[i].box);
    const glm::dvec3 c = refs[i].centroid();
    cbox.grow({c, c});
  }
  nodes[self].lo = box.lo;
  nodes[self].hi = box.hi;
  const std::uint32_t count = end - begin;
  if (count <= kLeafCells) {
    nodes[self].first = begin;
    nodes[self].count = count;
    return self;
  }
  const glm::dvec3 extent = cbox.hi - cbox.lo;
  std::uint32_t mid = begin;
  if (depth < kSahDepth && std::max({extent.x, extent.y, extent.z}) > 0.0) {
    // Bin along all three axes in one pass, then sweep each axis for the cheapest plane.
    struct Bin {
      Box box;
      std::uint32_t count = 0;
    };
    Bin bins[3][kBins];
    glm::dvec3 scale;
    for (int a = 0; a < 3; ++a) scale[a] = extent[a] > 0.0 ? kBins / extent[a] : 0.0;
    auto bin_of = [&](const glm::dvec3& c, int a) {
      return std::min(kBins - 1, static_cast<int>((c[a] - cbox.lo[a]) * scale[a]));
    };
    for (std::uint32_t i = begin; i < end; ++i) {
      const glm::dvec3 c = refs[i].centroid();
      for (int a = 0; a < 3; ++a) {
        Bin& b = bins[a][bin_of(c, a)];
        b.box.grow(refs[i].box);
        ++b.count;
      }
    }
    double best_cost = std::numeric_limits<double>::infinity();
    int best_axis = -1, best_split = 0;
    for (int a = 0; a < 3; ++a) {
      if (extent[a] <= 0.0) continue;
      double right_cost[kBins];
      Box acc;
      std::uint32_t n = 0;
      for (int s = kBins - 1; s > 0; --s) {
        acc.grow(bins[a][s].box);
        n += bins[a][s].count;
        right_cost[s] = n > 0 ? acc.half_area() * n : 0.0;
      }
      acc = Box();
      n = 0;
      for (int s = 1; s < kBins; ++s) {  // split between bins s-1 and s
        acc.grow(bins[a][s - 1].box);
        n += bins[a][s - 1].count;
        if (n == 0 || n == count) continue;
        const double cost = acc.half_area() * n + right_cost[s];
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = a;
          best_split = s;
        }
      }
    }
    if (best_axis >= 0) {
      const auto it = std::partition(refs.begin() + begin, refs.begin() + end,
                                     [&](const Ref& r) { return bin_of(r.centroid(), best_axis) < best_split; });
      mid = static_cast<std::uint32_t>(it - refs.begin());
    }
  }
  if (mid == begin || mid == end) {
    // SAH did not separate (coincident centroids), or the node is below kSahDepth: split at the
    // object median of the widest centroid axis, which always halves the count.
    int axis = 0;
    if (extent.y > extent[axis]) axis = 1;
    if (extent.z > extent[axis]) axis = 2;
    mid = begin + count / 2;
    std::nth_element(refs.begin() + begin, refs.begin() + mid, refs.begin() + end, [&](const Ref& a, const Ref& b) {
      const double ca = a.box.lo[axis] + a.box.hi[axis], cb = b.box.lo[axis] + b.box.hi[axis];
      return ca < cb || (ca == cb && a.cell < b.cell);
    });
  }
  build(begin, mid, depth + 1);  // the left child is self + 1
  const std::uint32_t right = build(mid, end, depth + 1);
  nodes[self].first = right;
  nodes[self].count = 0;
  return self;
}

}  // namespace

TetBvh::TetBvh(const TetMesh& mesh) {
  const std::size_t n = mesh.tets.size();
  if (n == 0) return;
  if (n >= (std::size_t{1} << 31)) throw InputError(label(mesh) + ": " + std::to_string(n) + " cells, more than the BVH indexes");
  // The build's cell boxes, the index array, and about n nodes (measured 0.7 to 0.85 n).
  check_memory(n * (sizeof(Ref) + sizeof(std::uint32_t) + sizeof(Node)), label(mesh) + ": bounding-volume hierarchy");
  std::vector<Ref> refs(n);
  for (std::size_t c = 0; c < n; ++c) {
    Box box;
    for (auto v : mesh.tets[c]) box.grow({mesh.points[v], mesh.points[v]});
    refs[c] = {box, static_cast<std::uint32_t>(c)};
  }
  nodes_.reserve(n);
  Builder<Node> b{nodes_, refs, 0};
  b.build(0, static_cast<std::uint32_t>(n), 0);
  nodes_.shrink_to_fit();
  HVR_CHECK(b.max_depth < 63);
  cells_.resize(n);
  for (std::size_t i = 0; i < n; ++i) cells_[i] = refs[i].cell;
}

std::int64_t TetBvh::locate(const TetMesh& mesh, const glm::dvec3& x, double tolerance) const {
  if (nodes_.empty()) return -1;
  // Boxes are padded by the tolerance at the mesh's scale, so a point the barycentric test accepts
  // just outside a cell is not lost at the box test.
  const glm::dvec3 root = nodes_[0].hi - nodes_[0].lo;
  const double pad = std::max(tolerance, 0.0) * std::max({root.x, root.y, root.z});
  std::int64_t best = -1;
  double best_weight = -std::numeric_limits<double>::infinity();
  std::uint32_t stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = nodes_[stack[--top]];
    if (x.x < n.lo.x - pad || x.x > n.hi.x + pad || x.y < n.lo.y - pad || x.y > n.hi.y + pad ||
        x.z < n.lo.z - pad || x.z > n.hi.z + pad)
      continue;
    if (n.count > 0) {
      for (std::uint32_t i = 0; i < n.count; ++i) {
        const std::uint32_t c = cells_[n.first + i];
        const glm::dvec4 w = barycentric(mesh, c, x);
        const double lowest = std::min({w.x, w.y, w.z, w.w});
        if (lowest >= 0.0) return c;  // inside or on a face: no other cell holds it better
        if (lowest >= -tolerance && lowest > best_weight) {
          best = c;
          best_weight = lowest;
        }
      }
    } else {
      const auto self = static_cast<std::uint32_t>(&n - nodes_.data());
      stack[top++] = n.first;
      stack[top++] = self + 1;
    }
  }
  return best;
}

std::size_t TetBvh::memory_bytes() const {
  return nodes_.capacity() * sizeof(Node) + cells_.capacity() * sizeof(std::uint32_t);
}

}  // namespace hvr
