// The tetrahedral mesh core and the mesh phantoms: exact affine interpolation, conforming splits of
// mixed cells, cleaning, face adjacency and the BVH, against brute force and closed forms.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/phantoms/tet_phantoms.h"
#include "core/tet_mesh.h"
#include "tests/support/expect.h"

namespace hvr {
namespace {

using ::testing::HasSubstr;

double total_volume(const TetMesh& mesh) {
  double v = 0.0;
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) v += signed_volume(mesh, c);
  return v;
}

double min_volume(const TetMesh& mesh) {
  double v = std::numeric_limits<double>::infinity();
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) v = std::min(v, signed_volume(mesh, c));
  return v;
}

glm::dvec3 random_point(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  return {u(rng), u(rng), u(rng)};
}

// A random tetrahedron with 6V / l^3 >= 0.1 (a regular one has 0.707) near `centre`, positively
// oriented.
TetMesh random_cell(std::mt19937_64& rng, const glm::dvec3& centre, double size) {
  TetMesh m;
  for (;;) {
    m.points.clear();
    for (int i = 0; i < 4; ++i) m.points.push_back(centre + random_point(rng, -size, size));
    m.tets = {{0, 1, 2, 3}};
    double longest = 0.0;
    for (int i = 0; i < 4; ++i)
      for (int j = i + 1; j < 4; ++j) longest = std::max(longest, glm::length(m.points[i] - m.points[j]));
    const double six_v = 6.0 * signed_volume(m, 0);
    if (std::abs(six_v) < 0.1 * longest * longest * longest) continue;
    if (six_v < 0.0) std::swap(m.tets[0][2], m.tets[0][3]);
    return m;
  }
}

// ---------------------------------------------------------------------------------------------
// Interpolation

TEST(TetMesh, CellLinearIsExactForLinearFields) {
  std::mt19937_64 rng(7);
  double worst_gradient = 0.0, worst_value = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    // Cells of size 0.01 to 10, up to 100 away from the origin.
    const double size = std::pow(10.0, std::uniform_real_distribution<double>(-2.0, 1.0)(rng));
    TetMesh m = random_cell(rng, random_point(rng, -100.0, 100.0), size);
    const glm::dvec3 g = random_point(rng, -5.0, 5.0);
    const double c = std::uniform_real_distribution<double>(-10.0, 10.0)(rng);
    for (const auto& p : m.points) m.values.push_back(c + glm::dot(g, p));
    const CellLinear l = cell_linear(m, 0);
    worst_gradient = std::max(worst_gradient, glm::length(l.gradient - g) / glm::length(g));
    for (int s = 0; s < 4; ++s) {
      // Points inside the cell: a random convex combination of its vertices.
      glm::dvec4 w(std::uniform_real_distribution<double>(0.0, 1.0)(rng), std::uniform_real_distribution<double>(0.0, 1.0)(rng),
                   std::uniform_real_distribution<double>(0.0, 1.0)(rng), std::uniform_real_distribution<double>(0.0, 1.0)(rng));
      w /= w.x + w.y + w.z + w.w;
      const glm::dvec3 x = w.x * m.points[0] + w.y * m.points[1] + w.z * m.points[2] + w.w * m.points[3];
      const double truth = c + glm::dot(g, x);
      // Relative to the largest term of the sum, the scale at which rounding happens.
      const double scale = std::abs(c) + glm::length(g) * glm::length(x);
      worst_value = std::max(worst_value, std::abs(l.at(x) - truth) / scale);
    }
  }
  // Relative error of the gradient, |g' - g| / |g|. The vertex values c + g.p already carry a
  // rounding of ~eps |g| |p| (|p| up to 170), and differencing them over edges down to 0.01 long
  // amplifies it by |p| / edge ~ 1e4: the data's conditioning, not the solve's. Measured 4.1e-12.
  EXPECT_LE(worst_gradient, 1e-11);
  // Relative error of the interpolated value, |f' - f| / (|c| + |g||x|); measured 3.6e-16.
  EXPECT_LE(worst_value, 1e-14);
}

TEST(TetMesh, CellLinearIsExactForWellShapedCellsNearTheOrigin) {
  std::mt19937_64 rng(8);
  double worst = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    TetMesh m = random_cell(rng, random_point(rng, -1.0, 1.0), 0.5);
    const glm::dvec3 g = random_point(rng, -5.0, 5.0);
    for (const auto& p : m.points) m.values.push_back(1.0 + glm::dot(g, p));
    worst = std::max(worst, glm::length(cell_linear(m, 0).gradient - g) / glm::length(g));
  }
  // Relative gradient error on unit-scale cells of 6V / l^3 >= 0.1: a few ulps; measured 3.5e-15.
  EXPECT_LE(worst, 1e-13);
}

TEST(TetMesh, BarycentricWeightsSumToOneAndReproduceThePoint) {
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 500; ++trial) {
    TetMesh m = random_cell(rng, random_point(rng, -1.0, 1.0), 1.0);
    m.values.assign(4, 0.0);
    const auto& t = m.tets[0];
    for (int v = 0; v < 4; ++v) {
      const glm::dvec4 w = barycentric(m, 0, m.points[t[v]]);
      // At a vertex the weights are a unit vector to a few ulps at unit scale; measured 8.9e-16.
      for (int i = 0; i < 4; ++i) EXPECT_NEAR(w[i], i == v ? 1.0 : 0.0, 1e-13);
    }
    const glm::dvec3 x = random_point(rng, -2.0, 2.0);
    const glm::dvec4 w = barycentric(m, 0, x);
    // Sum and reconstruction at unit scale, rounding only: measured 8.9e-16 and 3.5e-15 (world units).
    EXPECT_NEAR(w.x + w.y + w.z + w.w, 1.0, 1e-14);
    const glm::dvec3 back = w.x * m.points[t[0]] + w.y * m.points[t[1]] + w.z * m.points[t[2]] + w.w * m.points[t[3]];
    EXPECT_LE(glm::length(back - x), 1e-12);
  }
}

TEST(TetMesh, VertexGradientsAreExactForALinearField) {
  phantoms::TetPhantomParams params;
  params.field = "linear";
  params.points = 3000;
  for (const char* name : {"structured", "delaunay-ball"}) {
    const auto ph = phantoms::make_tet_phantom(name, params);
    const auto g = vertex_gradients(ph.mesh);
    ASSERT_EQ(g.size(), ph.mesh.points.size());
    double worst = 0.0;
    for (const auto& v : g) worst = std::max(worst, glm::length(v - glm::dvec3(1.0, 2.0, 3.0)));
    // Absolute error against the gradient (1, 2, 3), |g| = 3.7: each cell's gradient is exact to
    // rounding and a weighted mean keeps that; measured 3.4e-14 (delaunay-ball), 1.3e-15 (structured).
    EXPECT_LE(worst, 1e-12) << name;
  }
}

TEST(TetMesh, VertexGradientIsZeroAtAnUnusedPoint) {
  TetMesh m;
  m.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {5, 5, 5}};
  m.values = {0, 1, 2, 3, 9};
  m.tets = {{0, 1, 2, 3}};
  const auto g = vertex_gradients(m);
  EXPECT_EQ(g[4], glm::dvec3(0.0));
  EXPECT_EQ(g[0], glm::dvec3(1.0, 2.0, 3.0));
}

TEST(TetMesh, FaceVerticesPointOutward) {
  std::mt19937_64 rng(10);
  for (int trial = 0; trial < 200; ++trial) {
    const TetMesh m = random_cell(rng, random_point(rng, -1.0, 1.0), 1.0);
    const auto& t = m.tets[0];
    ASSERT_GT(signed_volume(m, 0), 0.0);
    for (int i = 0; i < 4; ++i) {
      const auto f = face_vertices(t, i);
      std::set<std::uint32_t> face(f.begin(), f.end());
      EXPECT_EQ(face.size(), 3u);
      EXPECT_EQ(face.count(t[i]), 0u) << "face " << i << " holds the vertex it is opposite";
      const glm::dvec3 a = m.points[f[0]], b = m.points[f[1]], c = m.points[f[2]];
      const glm::dvec3 normal = glm::cross(b - a, c - a);
      EXPECT_GT(glm::dot(normal, a - m.points[t[i]]), 0.0) << "face " << i << " points inward";
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Mixed cells

// The cube faces in VTK hexahedron numbering, each in cyclic order.
constexpr int kCubeFaces[6][4] = {{0, 1, 2, 3}, {4, 5, 6, 7}, {0, 1, 5, 4}, {3, 2, 6, 7}, {0, 3, 7, 4}, {1, 2, 6, 5}};
const glm::dvec3 kCubeCorners[8] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};

// Every boundary triangle on a quad face of the unit cube contains that face's smallest index: the
// face was cut along the diagonal through it.
void expect_quads_cut_through_smallest(const TetMesh& m, const TetTopology& topo,
                                       const std::vector<std::array<std::uint32_t, 4>>& quads) {
  std::size_t checked = 0;
  for (std::size_t c = 0; c < m.tets.size(); ++c)
    for (int i = 0; i < 4; ++i) {
      if (topo.neighbour[c][i] >= 0) continue;
      const auto f = face_vertices(m.tets[c], i);
      for (const auto& q : quads) {
        const auto on = [&](std::uint32_t v) { return std::find(q.begin(), q.end(), v) != q.end(); };
        if (!on(f[0]) || !on(f[1]) || !on(f[2])) continue;
        const std::uint32_t smallest = *std::min_element(q.begin(), q.end());
        EXPECT_TRUE(f[0] == smallest || f[1] == smallest || f[2] == smallest)
            << "quad (" << q[0] << ", " << q[1] << ", " << q[2] << ", " << q[3] << ") cut away from " << smallest;
        ++checked;
      }
    }
  EXPECT_EQ(checked, 2 * quads.size());
}

TEST(TetMesh, HexahedronSplitsForEveryVertexNumbering) {
  // All 8! assignments of the indices 0..7 to the corners: each splits into 5 or 6 positive
  // tetrahedra filling the cube, every face cut through its smallest index.
  std::array<std::uint32_t, 8> label{0, 1, 2, 3, 4, 5, 6, 7};
  std::size_t five = 0, six = 0;
  do {
    TetMesh m;
    m.points.resize(8);
    for (int i = 0; i < 8; ++i) m.points[label[i]] = kCubeCorners[i];
    m.values.assign(8, 0.0);
    append_cell(m, CellShape::kHexahedron, label, "hex");
    (m.tets.size() == 5 ? five : six) += 1;
    const TetMeshReport r = clean(m, "hex");
    ASSERT_EQ(r.degenerate_removed, 0u);
    // A correctly ordered hexahedron gives no inverted piece, whatever the relabelling in the split.
    ASSERT_EQ(r.inverted_reoriented, 0u);
    // Unit cube: the sum of six or fewer exact-ish volumes, rounding only.
    ASSERT_NEAR(total_volume(m), 1.0, 1e-14);
    const TetTopology topo = build_topology(m, "hex");
    ASSERT_EQ(topo.boundary_faces, 12u);
    std::vector<std::array<std::uint32_t, 4>> quads;
    for (const auto& f : kCubeFaces) quads.push_back({label[f[0]], label[f[1]], label[f[2]], label[f[3]]});
    expect_quads_cut_through_smallest(m, topo, quads);
    if (::testing::Test::HasFailure()) return;
  } while (std::next_permutation(label.begin(), label.end()));
  EXPECT_GT(five, 0u);
  EXPECT_GT(six, 0u);
}

TEST(TetMesh, WedgeAndPyramidSplitForEveryVertexNumbering) {
  // Wedge: triangles 0-1-2 at z = 0 and 3-4-5 at z = 1; volume 1/2. Its first triangle's normal
  // points toward the second: VTK's wedge is the other way round, so every piece is inverted.
  const glm::dvec3 wedge[6] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  constexpr int kWedgeQuads[3][4] = {{0, 1, 4, 3}, {1, 2, 5, 4}, {2, 0, 3, 5}};
  std::array<std::uint32_t, 6> wl{0, 1, 2, 3, 4, 5};
  do {
    TetMesh m;
    m.points.resize(6);
    for (int i = 0; i < 6; ++i) m.points[wl[i]] = wedge[i];
    m.values.assign(6, 0.0);
    append_cell(m, CellShape::kWedge, wl, "wedge");
    ASSERT_EQ(m.tets.size(), 3u);
    const TetMeshReport wr = clean(m, "wedge");
    ASSERT_EQ(wr.degenerate_removed, 0u);
    ASSERT_EQ(wr.inverted_reoriented, 3u);
    ASSERT_NEAR(total_volume(m), 0.5, 1e-15);
    const TetTopology topo = build_topology(m, "wedge");
    ASSERT_EQ(topo.boundary_faces, 8u);
    std::vector<std::array<std::uint32_t, 4>> quads;
    for (const auto& f : kWedgeQuads) quads.push_back({wl[f[0]], wl[f[1]], wl[f[2]], wl[f[3]]});
    expect_quads_cut_through_smallest(m, topo, quads);
    if (::testing::Test::HasFailure()) return;
  } while (std::next_permutation(wl.begin(), wl.end()));

  // Pyramid: unit square base, apex at height 1; volume 1/3.
  const glm::dvec3 pyramid[5] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0.5, 0.5, 1}};
  std::array<std::uint32_t, 5> pl{0, 1, 2, 3, 4};
  do {
    TetMesh m;
    m.points.resize(5);
    for (int i = 0; i < 5; ++i) m.points[pl[i]] = pyramid[i];
    m.values.assign(5, 0.0);
    append_cell(m, CellShape::kPyramid, pl, "pyramid");
    ASSERT_EQ(m.tets.size(), 2u);
    const TetMeshReport pr = clean(m, "pyramid");
    ASSERT_EQ(pr.degenerate_removed, 0u);
    ASSERT_EQ(pr.inverted_reoriented, 0u);  // base normal toward the apex: VTK's order
    ASSERT_NEAR(total_volume(m), 1.0 / 3.0, 1e-15);
    const TetTopology topo = build_topology(m, "pyramid");
    ASSERT_EQ(topo.boundary_faces, 6u);
    expect_quads_cut_through_smallest(m, topo, {{pl[0], pl[1], pl[2], pl[3]}});
    if (::testing::Test::HasFailure()) return;
  } while (std::next_permutation(pl.begin(), pl.end()));
}

// A 2x2x2 block of unit cubes on [-1, 1]^3 with shuffled global indices; each cube a hexahedron,
// two wedges (whole columns, sharing their triangles at z = 0) or six pyramids around a centre.
TetMesh mixed_block(std::mt19937_64& rng, int hex_wedge_pyramid_mask) {
  std::vector<std::uint32_t> label(27 + 8);
  std::iota(label.begin(), label.end(), 0u);
  std::shuffle(label.begin(), label.end(), rng);
  TetMesh m;
  m.points.resize(label.size(), glm::dvec3(0.0));
  m.values.assign(label.size(), 0.0);
  auto grid = [&](int i, int j, int k) {
    const std::uint32_t id = label[static_cast<std::size_t>(i + 3 * (j + 3 * k))];
    m.points[id] = glm::dvec3(i - 1, j - 1, k - 1);
    return id;
  };
  std::vector<int> kinds;  // per cube: 0 hexahedron, 1 wedges, 2 pyramids
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 2; ++i) {
        std::vector<int> allowed;
        for (int kind = 0; kind < 3; ++kind)
          if (hex_wedge_pyramid_mask & (1 << kind)) allowed.push_back(kind);
        int kind = allowed[std::uniform_int_distribution<std::size_t>(0, allowed.size() - 1)(rng)];
        if (k == 1) {
          // Wedge columns: both cubes or neither, so the triangles at z = 0 match.
          const int below = kinds[static_cast<std::size_t>(i + 2 * j)];
          if (below == 1) kind = 1;
          else if (kind == 1) kind = below;
        }
        kinds.push_back(kind);
        std::array<std::uint32_t, 8> c;
        for (int v = 0; v < 8; ++v) {
          const glm::ivec3 o(kCubeCorners[v]);
          c[v] = grid(i + o.x, j + o.y, k + o.z);
        }
        if (kind == 0) {
          append_cell(m, CellShape::kHexahedron, c, "block");
        } else if (kind == 1) {
          append_cell(m, CellShape::kWedge, std::array<std::uint32_t, 6>{c[0], c[1], c[2], c[4], c[5], c[6]}, "block");
          append_cell(m, CellShape::kWedge, std::array<std::uint32_t, 6>{c[0], c[2], c[3], c[4], c[6], c[7]}, "block");
        } else {
          const std::uint32_t centre = label[static_cast<std::size_t>(27 + i + 2 * (j + 2 * k))];
          m.points[centre] = glm::dvec3(i - 0.5, j - 0.5, k - 0.5);
          for (const auto& f : kCubeFaces)
            append_cell(m, CellShape::kPyramid, std::array<std::uint32_t, 5>{c[f[0]], c[f[1]], c[f[2]], c[f[3]], centre},
                        "block");
        }
      }
  return m;
}

TEST(TetMesh, MixedCellBlocksConform) {
  std::mt19937_64 rng(11);
  // Hexahedra only, then each mixture; 100 random numberings and choices each.
  for (int mask : {1, 2, 4, 3, 5, 6, 7}) {
    for (int trial = 0; trial < 100; ++trial) {
      TetMesh m = mixed_block(rng, mask);
      const TetMeshReport r = clean(m, "block");
      ASSERT_EQ(r.degenerate_removed, 0u);
      // A conforming mesh of [-1, 1]^3: volume 8 (rounding only), and only the outer faces, two
      // triangles on each of the 24 outer unit squares, are on the boundary; a mismatched cut of a
      // shared quad would add four boundary triangles inside.
      ASSERT_NEAR(total_volume(m), 8.0, 1e-13) << "mask " << mask << " trial " << trial;
      ASSERT_GT(min_volume(m), 0.0);
      const TetTopology topo = build_topology(m, "block");
      ASSERT_EQ(topo.boundary_faces, 48u) << "mask " << mask << " trial " << trial;
    }
  }
}

TEST(TetMesh, AppendCellRejectsAWrongVertexCount) {
  TetMesh m;
  const std::array<std::uint32_t, 7> seven{0, 1, 2, 3, 4, 5, 6};
  const std::string message = test::input_error([&] { append_cell(m, CellShape::kHexahedron, seven, "cells.vtk: cell 12"); });
  EXPECT_THAT(message, HasSubstr("cells.vtk: cell 12"));
  EXPECT_THAT(message, HasSubstr("hexahedron has 8 vertices, the cell gives 7"));
}

// ---------------------------------------------------------------------------------------------
// clean()

TetMesh two_cells() {
  TetMesh m;
  m.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  m.values = {0, 1, 2, 3, 4};
  m.tets = {{0, 1, 2, 3}, {1, 2, 3, 4}};
  return m;
}

TEST(TetMesh, CleanCountsAndRepairs) {
  TetMesh m = two_cells();
  m.points.push_back({2, 2, 2});  // 5: unused
  m.points.push_back({0.5, 0.5, 0.0});  // 6: in the plane z = 0
  m.values.push_back(0);
  m.values.push_back(0);
  m.tets.push_back({0, 1, 6, 2});  // flat: zero volume
  m.tets.push_back({0, 1, 1, 3});  // repeated vertex
  m.tets.push_back({0, 2, 1, 3});  // inverted
  const TetMeshReport r = clean(m, "mesh");
  EXPECT_EQ(r.cells_read, 5u);
  EXPECT_EQ(r.degenerate_removed, 2u);
  EXPECT_EQ(r.inverted_reoriented, 1u);
  EXPECT_EQ(r.unused_points, 2u);        // 5 and 6 (6 was used by a removed cell only)
  ASSERT_EQ(m.tets.size(), 3u);
  for (std::size_t c = 0; c < m.tets.size(); ++c) EXPECT_GT(signed_volume(m, c), 0.0);
}

// Fuzzing found a cell at 1e-320 kept: its |6V| and l^3 both underflowed to 0, so 0 >= 0 passed.
TEST(TetMesh, CleanDropsCellsTooSmallForDoubles) {
  TetMesh m;
  m.points = {{0, 0, 0}, {1e-320, 0, 0}, {0, 1e-320, 0}, {0, 0, 1e-320}, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.values.assign(8, 0.0);
  m.tets = {{0, 1, 2, 3}, {4, 5, 6, 7}};
  const TetMeshReport r = clean(m, "tiny");
  EXPECT_EQ(r.degenerate_removed, 1u);
  ASSERT_EQ(m.tets.size(), 1u);
  EXPECT_GT(signed_volume(m, 0), 0.0);
}

// Beyond 1e30 the GL methods' floats and the cells' l^3 stop being numbers: refused, naming the point.
TEST(TetMesh, CleanRejectsCoordinatesBeyondTheComputableRange) {
  TetMesh m;
  m.points = {{0, 0, 0}, {1e31, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  m.values.assign(4, 0.0);
  m.tets = {{0, 1, 2, 3}};
  EXPECT_NE(test::input_error([&] { clean(m, "big.vtk"); }).find("big.vtk: point 1 (1e+31, 0, 0) is beyond the coordinate range"),
            std::string::npos);
}

TEST(TetMesh, CleanDropsSliversBelowTheDegenerateBound) {
  TetMesh m = two_cells();
  // Apex 1e-13 above the base plane: 6V / l^3 ~ 1e-13 < kDegenerateVolume; 1e-11 above: kept.
  m.points.push_back({0.2, 0.2, 1e-13});
  m.points.push_back({0.2, 0.2, 1e-11});
  m.values.push_back(0);
  m.values.push_back(0);
  m.tets.push_back({0, 1, 2, 5});
  m.tets.push_back({0, 1, 2, 6});
  const TetMeshReport r = clean(m, "mesh");
  EXPECT_EQ(r.degenerate_removed, 1u);
  EXPECT_EQ(m.tets.size(), 3u);
  // The kept sliver still interpolates finitely.
  const CellLinear l = cell_linear(m, 2);
  EXPECT_TRUE(std::isfinite(l.gradient.x) && std::isfinite(l.gradient.y) && std::isfinite(l.gradient.z));
}

TEST(TetMesh, CleanRejectsBadInputNamingThePlace) {
  {
    TetMesh m = two_cells();
    m.tets[1][2] = 7;
    const std::string e = test::input_error([&] { clean(m, "a.vtk"); });
    EXPECT_THAT(e, HasSubstr("a.vtk: cell 1 uses point 7, and there are 5 points"));
  }
  {
    TetMesh m = two_cells();
    m.values.pop_back();
    EXPECT_THAT(test::input_error([&] { clean(m, "b.msh"); }), HasSubstr("b.msh: 5 points and 4 values"));
  }
  {
    TetMesh m = two_cells();
    m.points[3].y = std::numeric_limits<double>::quiet_NaN();
    EXPECT_THAT(test::input_error([&] { clean(m, "c.node"); }), HasSubstr("c.node: point 3 has a non-finite coordinate"));
  }
  {
    TetMesh m = two_cells();
    m.points[2].z = std::numeric_limits<double>::infinity();
    EXPECT_THAT(test::input_error([&] { clean(m, "c.node"); }), HasSubstr("c.node: point 2 has a non-finite coordinate"));
  }
  {
    TetMesh m = two_cells();
    m.values[1] = -std::numeric_limits<double>::infinity();
    EXPECT_THAT(test::input_error([&] { clean(m, "d.vtk"); }), HasSubstr("d.vtk: point 1: value -inf is not finite"));
  }
  {
    TetMesh m = two_cells();
    m.tets = {{0, 1, 1, 2}, {0, 0, 0, 0}};
    EXPECT_THAT(test::input_error([&] { clean(m, "e.vtk"); }), HasSubstr("e.vtk: no cells left: all 2 are degenerate"));
  }
  {
    TetMesh m = two_cells();
    m.tets.clear();
    EXPECT_THAT(test::input_error([&] { clean(m, "f.vtk"); }), HasSubstr("f.vtk: the mesh has no cells"));
  }
}

TEST(TetMesh, ValueRangeOverVertexValues) {
  TetMesh m = two_cells();
  m.values = {3, -2, 7.5, 0, 1};
  const ValueRange r = value_range(m);
  EXPECT_EQ(r.min, -2.0);
  EXPECT_EQ(r.max, 7.5);
  EXPECT_EQ(r.nan_count + r.pos_inf_count + r.neg_inf_count, 0u);
  m.values[0] = std::numeric_limits<double>::quiet_NaN();
  m.values[2] = std::numeric_limits<double>::infinity();
  const ValueRange s = value_range(m);
  EXPECT_EQ(s.min, -2.0);
  EXPECT_EQ(s.max, 1.0);
  EXPECT_EQ(s.nan_count, 1u);
  EXPECT_EQ(s.pos_inf_count, 1u);
}

// ---------------------------------------------------------------------------------------------
// Topology

TEST(TetMesh, TopologyNeighboursAreMutualAcrossTheSameFace) {
  phantoms::TetPhantomParams params;
  params.size = 5;
  params.split = 5;
  const auto ph = phantoms::make_tet_phantom("structured", params);
  const TetTopology topo = build_topology(ph.mesh, "structured");
  for (std::size_t c = 0; c < ph.mesh.tets.size(); ++c)
    for (int i = 0; i < 4; ++i) {
      const std::int32_t d = topo.neighbour[c][i];
      if (d < 0) continue;
      const auto f = face_vertices(ph.mesh.tets[c], i);
      const std::set<std::uint32_t> face(f.begin(), f.end());
      int back = -1;
      for (int j = 0; j < 4; ++j) {
        const auto g = face_vertices(ph.mesh.tets[static_cast<std::size_t>(d)], j);
        if (std::set<std::uint32_t>(g.begin(), g.end()) == face) back = j;
      }
      ASSERT_GE(back, 0) << "cell " << d << " does not hold the face of cell " << c;
      EXPECT_EQ(topo.neighbour[static_cast<std::size_t>(d)][back], static_cast<std::int32_t>(c));
    }
}

TEST(TetMesh, TopologyRejectsAFaceOfThreeCells) {
  TetMesh m = two_cells();
  m.points.push_back({0.1, 0.1, -1});
  m.points.push_back({0.1, 0.1, -2});
  m.values.push_back(0);
  m.values.push_back(0);
  m.tets.push_back({0, 1, 2, 5});
  m.tets.push_back({0, 2, 1, 6});
  const std::string e = test::input_error([&] { build_topology(m, "g.vtk"); });
  EXPECT_THAT(e, HasSubstr("g.vtk: face (0, 1, 2) is shared by cells 0, 2 and 3"));
}

// ---------------------------------------------------------------------------------------------
// BVH

phantoms::TetPhantom ball(int points, std::uint64_t seed = 1) {
  phantoms::TetPhantomParams params;
  params.points = points;
  params.seed = seed;
  return phantoms::make_tet_phantom("delaunay-ball", params);
}

bool contains(const TetMesh& m, std::size_t c, const glm::dvec3& x, double tolerance) {
  const glm::dvec4 w = barycentric(m, c, x);
  return std::min({w.x, w.y, w.z, w.w}) >= -tolerance;
}

TEST(TetMesh, BvhLocateMatchesBruteForce) {
  const auto ph = ball(2000);
  const TetMesh& m = ph.mesh;
  const TetBvh bvh(m);
  std::mt19937_64 rng(12);
  int inside = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    // A third of the points at mesh vertices, on faces and edges, where cells touch.
    glm::dvec3 x = random_point(rng, -1.1, 1.1);
    if (trial % 3 == 1) x = m.points[rng() % m.points.size()];
    if (trial % 3 == 2) {
      const auto& t = m.tets[rng() % m.tets.size()];
      x = (m.points[t[0]] + m.points[t[1]] + m.points[t[2]]) / 3.0;
    }
    bool any = false;
    for (std::size_t c = 0; c < m.tets.size() && !any; ++c) any = contains(m, c, x, 1e-12);
    const std::int64_t found = bvh.locate(m, x);
    if (any) {
      ASSERT_GE(found, 0) << "x = " << x.x << ", " << x.y << ", " << x.z;
      EXPECT_TRUE(contains(m, static_cast<std::size_t>(found), x, 1e-12));
      ++inside;
    } else {
      EXPECT_EQ(found, -1);
    }
  }
  EXPECT_GT(inside, 1500);
}

// The parameter interval where origin + t d lies inside cell c (empty when lo >= hi).
std::pair<double, double> clip(const TetMesh& m, std::size_t c, const glm::dvec3& o, const glm::dvec3& d, double t0,
                               double t1) {
  double lo = t0, hi = t1;
  for (int i = 0; i < 4; ++i) {
    const auto f = face_vertices(m.tets[c], i);
    const glm::dvec3 a = m.points[f[0]];
    const glm::dvec3 n = glm::cross(m.points[f[1]] - a, m.points[f[2]] - a);  // outward
    const double num = -glm::dot(n, o - a), den = glm::dot(n, d);  // inside: den t <= num
    if (den == 0.0) {
      if (num < 0.0) return {1.0, 0.0};
    } else if (den > 0.0) {
      hi = std::min(hi, num / den);
    } else {
      lo = std::max(lo, num / den);
    }
  }
  return {lo, hi};
}

TEST(TetMesh, BvhRayVisitsEveryCellTheRayCrosses) {
  const auto ph = ball(3000);
  const TetMesh& m = ph.mesh;
  const TetBvh bvh(m);
  std::mt19937_64 rng(13);
  for (int trial = 0; trial < 200; ++trial) {
    const glm::dvec3 o = random_point(rng, -2.0, 2.0);
    glm::dvec3 d = glm::normalize(random_point(rng, -1.0, 1.0) - 0.3 * o);
    if (trial % 10 == 0) d = glm::dvec3(0.0, 0.0, 1.0);  // axis-aligned rays: zero direction components
    const double t0 = trial % 4 == 0 ? 0.5 : 0.0, t1 = trial % 4 == 1 ? 2.0 : 10.0;
    std::set<std::uint32_t> visited;
    bvh.for_each_cell_on_ray(o, d, t0, t1, [&](std::uint32_t c) { visited.insert(c); });
    std::size_t crossed = 0;
    for (std::size_t c = 0; c < m.tets.size(); ++c) {
      const auto [lo, hi] = clip(m, c, o, d, t0, t1);
      // Crossings of positive length only; a grazing touch is the tolerance's business.
      if (hi - lo <= 1e-9) continue;
      ++crossed;
      EXPECT_EQ(visited.count(static_cast<std::uint32_t>(c)), 1u) << "trial " << trial << " missed cell " << c;
    }
    EXPECT_LE(crossed, visited.size());
  }
}

TEST(TetMesh, BvhBoxQueryMatchesBruteForce) {
  const auto ph = ball(2000);
  const TetMesh& m = ph.mesh;
  const TetBvh bvh(m);
  EXPECT_GT(bvh.memory_bytes(), bvh.node_count() * 48);
  std::mt19937_64 rng(14);
  for (int trial = 0; trial < 100; ++trial) {
    const glm::dvec3 a = random_point(rng, -1.2, 1.2), b = a + random_point(rng, 0.0, 0.3);
    std::set<std::uint32_t> visited, truth;
    std::size_t calls = 0;
    bvh.for_each_cell_in_box(a, b, [&](std::uint32_t c) {
      visited.insert(c);
      ++calls;
    });
    EXPECT_EQ(calls, visited.size()) << "a cell was visited twice";
    for (std::size_t c = 0; c < m.tets.size(); ++c) {
      glm::dvec3 lo = m.points[m.tets[c][0]], hi = lo;
      for (auto v : m.tets[c]) {
        lo = glm::min(lo, m.points[v]);
        hi = glm::max(hi, m.points[v]);
      }
      if (glm::all(glm::lessThanEqual(lo, b)) && glm::all(glm::lessThanEqual(a, hi))) truth.insert(static_cast<std::uint32_t>(c));
    }
    // The query visits whole leaves, so it may name a leaf-mate whose own box misses: the visited
    // set holds the truth, and (leaves of 4) is at most a few times larger: measured 3.0 times.
    for (auto c : truth) EXPECT_EQ(visited.count(c), 1u) << "trial " << trial << " missed cell " << c;
    EXPECT_LE(visited.size(), 4 * truth.size() + 4);
  }
}

TEST(TetMesh, BvhStaysShallowOnDegenerateLayouts) {
  // Cells whose centroids coincide (SAH cannot separate them) and cells at exponentially shrinking
  // scales (SAH would peel a few off per level): the build must stay within the 64-entry traversal
  // stack (it checks depth < 63 itself) and locate must still find every cell's centroid.
  TetMesh same;
  same.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  same.values.assign(4, 0.0);
  same.tets.assign(5000, {0, 1, 2, 3});
  const TetBvh a(same);
  const std::int64_t hit = a.locate(same, {0.1, 0.1, 0.1});
  EXPECT_GE(hit, 0);
  EXPECT_LT(hit, 5000);
  EXPECT_EQ(a.locate(same, {0.5, 0.5, 0.5}), -1);

  TetMesh skewed;
  for (int i = 0; i < 3000; ++i) {
    const double s = std::pow(0.99, i);
    const auto base = static_cast<std::uint32_t>(skewed.points.size());
    skewed.points.push_back({s, 0, 0});
    skewed.points.push_back({s * 1.001, 0, 0});
    skewed.points.push_back({s, s * 0.001, 0});
    skewed.points.push_back({s, 0, s * 0.001});
    skewed.tets.push_back({base, base + 1, base + 2, base + 3});
  }
  skewed.values.assign(skewed.points.size(), 0.0);
  const TetBvh b(skewed);
  for (std::size_t c = 0; c < skewed.tets.size(); c += 7) {
    glm::dvec3 x(0.0);
    for (auto v : skewed.tets[c]) x += skewed.points[v] / 4.0;
    const std::int64_t found = b.locate(skewed, x);
    ASSERT_GE(found, 0);
    EXPECT_TRUE(contains(skewed, static_cast<std::size_t>(found), x, 1e-12));
  }
}

// ---------------------------------------------------------------------------------------------
// Phantoms

TEST(TetPhantoms, StructuredFillsTheCubeWithConformingCells) {
  for (int split : {5, 6})
    for (int size : {2, 3, 6, 9}) {
      phantoms::TetPhantomParams params;
      params.size = size;
      params.split = split;
      const auto ph = phantoms::make_tet_phantom("structured", params);
      const std::size_t cubes = static_cast<std::size_t>((size - 1) * (size - 1) * (size - 1));
      ASSERT_EQ(ph.mesh.tets.size(), static_cast<std::size_t>(split) * cubes);
      ASSERT_EQ(ph.mesh.points.size(), static_cast<std::size_t>(size * size * size));
      // Volume 8 up to the rounding of a sum of n cell volumes, n eps 8 in the worst case (5.5e-12
      // for split 6, size 9); measured 3.6e-13 there.
      const double sum_rounding = static_cast<double>(ph.mesh.tets.size()) * 8.0 * std::numeric_limits<double>::epsilon();
      EXPECT_NEAR(total_volume(ph.mesh), 8.0, sum_rounding) << "split " << split << " size " << size;
      EXPECT_GT(min_volume(ph.mesh), 0.0);
      const TetTopology topo = build_topology(ph.mesh, "structured");
      EXPECT_EQ(topo.boundary_faces, static_cast<std::size_t>(6 * 2 * (size - 1) * (size - 1)))
          << "split " << split << " size " << size;
      EXPECT_EQ(ph.mesh.values[0], phantoms::marschner_lobb({-1, -1, -1}));
      EXPECT_EQ(ph.window.lo, 0.0);
      EXPECT_EQ(ph.window.hi, 1.0);
      ASSERT_TRUE(ph.field);
    }
}

TEST(TetPhantoms, StructuredSamplesTheField) {
  phantoms::TetPhantomParams params;
  params.size = 4;
  params.field = "linear";
  const auto lin = phantoms::make_tet_phantom("structured", params);
  EXPECT_EQ(lin.window.lo, -6.0);
  EXPECT_EQ(lin.window.hi, 6.0);
  ASSERT_TRUE(lin.field);
  EXPECT_EQ(lin.field->name(), "linear");
  for (std::size_t i = 0; i < lin.mesh.points.size(); ++i) {
    const glm::dvec3 p = lin.mesh.points[i];
    EXPECT_EQ(lin.mesh.values[i], p.x + 2 * p.y + 3 * p.z);
  }
  params.field = "sphere";
  const auto sphere = phantoms::make_tet_phantom("structured", params);
  EXPECT_EQ(sphere.window.hi, std::sqrt(3.0));
  EXPECT_EQ(sphere.mesh.values.back(), std::sqrt(3.0));
}

TEST(TetPhantoms, IrregularHasTwelveCellsPerCube) {
  for (int size : {2, 4, 7}) {
    phantoms::TetPhantomParams params;
    params.size = size;
    const auto ph = phantoms::make_tet_phantom("irregular", params);
    const auto cubes = static_cast<std::size_t>((size - 1) * (size - 1) * (size - 1));
    ASSERT_EQ(ph.mesh.tets.size(), 12 * cubes);
    ASSERT_EQ(ph.mesh.points.size(), static_cast<std::size_t>(size * size * size) + cubes);
    // As for the structured phantom: n eps 8.
    EXPECT_NEAR(total_volume(ph.mesh), 8.0, static_cast<double>(ph.mesh.tets.size()) * 8.0 * std::numeric_limits<double>::epsilon());
    EXPECT_GT(min_volume(ph.mesh), 0.0);
    const TetTopology topo = build_topology(ph.mesh, "irregular");
    EXPECT_EQ(topo.boundary_faces, static_cast<std::size_t>(6 * 2 * (size - 1) * (size - 1)));
    EXPECT_FALSE(ph.field);
    EXPECT_EQ(ph.window.lo, 0.0);
    EXPECT_EQ(ph.window.hi, 1.0);
    // Every cell has one centre (value 1) and three grid points (value 0).
    for (const auto& t : ph.mesh.tets) {
      double sum = 0.0;
      for (auto v : t) sum += ph.mesh.values[v];
      ASSERT_EQ(sum, 1.0);
    }
  }
}

TEST(TetPhantoms, DelaunayBallApproximatesTheBall) {
  const auto ph = ball(2000);
  const double ball_volume = 4.0 / 3.0 * std::numbers::pi;
  const double v = total_volume(ph.mesh);
  // The mesh fills the convex hull of points in the closed unit ball: at most the ball's volume,
  // and at least the hull of the 768 surface points, whose flat facets (spacing ~0.13) cut off
  // about 1%; measured 4.1573 of 4.1888 (-0.75%).
  EXPECT_LE(v, ball_volume);
  EXPECT_GE(v, 0.99 * ball_volume);
  EXPECT_GT(min_volume(ph.mesh), 0.0);
  for (const auto& p : ph.mesh.points) ASSERT_LE(glm::length(p), 1.0 + 1e-15);
  EXPECT_GE(ph.mesh.points.size(), 2200u);
  EXPECT_NO_THROW(build_topology(ph.mesh, "ball"));
  ASSERT_TRUE(ph.field);
  for (std::size_t i = 0; i < ph.mesh.points.size(); i += 97)
    EXPECT_EQ(ph.mesh.values[i], phantoms::marschner_lobb(ph.mesh.points[i]));
}

TEST(TetPhantoms, DelaunayBallIsTheSameForTheSameSeed) {
  const auto a = ball(1500, 5), b = ball(1500, 5), c = ball(1500, 6);
  EXPECT_EQ(a.mesh.points, b.mesh.points);
  EXPECT_EQ(a.mesh.tets, b.mesh.tets);
  EXPECT_EQ(a.mesh.values, b.mesh.values);
  EXPECT_NE(a.mesh.points, c.mesh.points);
}

TEST(TetPhantoms, RejectsParametersOutOfRange) {
  phantoms::TetPhantomParams p;
  p.size = 1;
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("structured", p, "s.json: mesh.phantom"); }),
              HasSubstr("s.json: mesh.phantom: size 1 is outside [2, 257]"));
  p.size = 258;
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("irregular", p, "s.json: mesh.phantom"); }),
              HasSubstr("s.json: mesh.phantom: size 258 is outside [2, 257]"));
  p = {};
  p.split = 4;
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("structured", p, "m"); }), HasSubstr("m: split 4 is not 5 or 6"));
  p = {};
  p.points = 3;
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("delaunay-ball", p, "m"); }),
              HasSubstr("m: points 3 is outside [4, 10000000]"));
  p = {};
  p.field = "nope";
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("structured", p, "m"); }),
              HasSubstr("m: field \"nope\" is unknown (known: linear, marschner-lobb"));
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("cube", {}, "m"); }),
              HasSubstr("m: unknown mesh phantom \"cube\" (known: structured, delaunay-ball, irregular)"));
}

TEST(TetPhantoms, ChecksTheMemoryBudget) {
  const test::ScopedBudget budget(64 << 20);
  phantoms::TetPhantomParams p;
  p.size = 257;
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("structured", p, "m"); }), HasSubstr("memory budget"));
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("irregular", p, "m"); }), HasSubstr("memory budget"));
  p.points = 10'000'000;
  EXPECT_THAT(test::input_error([&] { phantoms::make_tet_phantom("delaunay-ball", p, "m"); }), HasSubstr("memory budget"));
}

}  // namespace
}  // namespace hvr
