// Tests for core/io/tet_mesh_io: the legacy VTK writer's exact round trip, each reader on small
// handwritten (or, for the binary encodings, generated) files, and every bad-input refusal with
// the file and the line or cell it names.
#include "core/io/tet_mesh_io.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include "core/errors.h"
#include "core/tet_mesh.h"
#include "tests/support/expect.h"
#include "tests/support/files.h"

namespace hvr {
namespace {

namespace fs = std::filesystem;
using test::input_error;
using test::ScopedBudget;
using test::write_file;
using testing::HasSubstr;
using testing::StartsWith;

// This test's folder, emptied when the test first asks for it.
fs::path test_dir() {
  static std::string test;
  static fs::path dir;
  const auto* info = testing::UnitTest::GetInstance()->current_test_info();
  const std::string current = std::string(info->test_suite_name()) + "." + info->name();
  if (current != test) {
    test = current;
    dir = test::fresh_test_dir("tet_io");
  }
  return dir;
}

fs::path put(const std::string& name, const std::string& bytes) {
  const fs::path path = test_dir() / name;
  write_file(path, bytes);
  return path;
}

double total_volume(const TetMesh& mesh) {
  double v = 0.0;
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) v += signed_volume(mesh, c);
  return v;
}

// Every cell interpolates the linear field x + 2y + 3z its vertices sample: the values stayed with
// their points through reading, splitting and reorienting.
void expect_linear_field(const TetMesh& mesh) {
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) {
    const CellLinear f = cell_linear(mesh, c);
    // Affine solve in double on cells of size ~1: rounding only, 1e-12 relative.
    EXPECT_NEAR(f.gradient.x, 1.0, 1e-12) << "cell " << c;
    EXPECT_NEAR(f.gradient.y, 2.0, 1e-12) << "cell " << c;
    EXPECT_NEAR(f.gradient.z, 3.0, 1e-12) << "cell " << c;
  }
}

double linear(const glm::dvec3& p) { return p.x + 2 * p.y + 3 * p.z; }

// ---------------------------------------------------------------------------------------------
// Binary encodings the tests generate

template <class T>
void put_bytes(std::string& out, T value, bool big_endian) {
  std::array<unsigned char, sizeof(T)> b;
  std::memcpy(b.data(), &value, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) std::reverse(b.begin(), b.end());
  out.append(reinterpret_cast<const char*>(b.data()), b.size());
}

std::string base64(const std::string& bytes) {
  static constexpr char kDigits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 3; ++k) v = v << 8 | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    for (std::size_t k = 0; k < 4; ++k) out.push_back(k <= n ? kDigits[(v >> (18 - 6 * k)) & 63] : '=');
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Test meshes

// Two tetrahedra sharing the face 1-2-3, values x + 2y + 3z.
TetMesh two_tets() {
  TetMesh m;
  m.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 1, 1}};
  for (const auto& p : m.points) m.values.push_back(linear(p));
  m.tets = {{0, 1, 2, 3}, {1, 2, 3, 4}};
  return m;
}

// A hexahedron [0,2]x[0,3]x[0,4] (volume 24), a wedge (1) and a pyramid (4), in VTK order, as
// legacy VTK ASCII text: values x + 2y + 3z.
const std::vector<glm::dvec3> kMixedPoints = {
    {0, 0, 0}, {2, 0, 0}, {2, 3, 0}, {0, 3, 0}, {0, 0, 4}, {2, 0, 4}, {2, 3, 4}, {0, 3, 4},  // hex 0-7
    {3, 0, 0}, {3, 1, 0}, {4, 0, 0}, {3, 0, 2}, {3, 1, 2}, {4, 0, 2},                        // wedge 8-13
    {5, 0, 0}, {7, 0, 0}, {7, 2, 0}, {5, 2, 0}, {6, 1, 3}};                                  // pyramid 14-18
constexpr double kMixedVolume = 24.0 + 1.0 + 4.0;

std::string mixed_points_text() {
  std::string s = "POINTS " + std::to_string(kMixedPoints.size()) + " double\n";
  for (const auto& p : kMixedPoints) s += std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + "\n";
  return s;
}

std::string mixed_values_text() {
  std::string s = "POINT_DATA " + std::to_string(kMixedPoints.size()) + "\nSCALARS f double\nLOOKUP_TABLE default\n";
  for (const auto& p : kMixedPoints) s += std::to_string(linear(p)) + "\n";
  return s;
}

std::string mixed_ascii_vtk() {
  return "# vtk DataFile Version 3.0\nmixed cells\nASCII\nDATASET UNSTRUCTURED_GRID\n" + mixed_points_text() +
         "CELLS 3 22\n8 0 1 2 3 4 5 6 7\n6 8 9 10 11 12 13\n5 14 15 16 17 18\n"
         "CELL_TYPES 3\n12\n13\n14\n" + mixed_values_text();
}

// ---------------------------------------------------------------------------------------------
// Writer and round trip

TEST(TetMeshIo, RoundTripThroughTheWriterIsExact) {
  TetMesh mesh = two_tets();
  // Values no short decimal holds, so that any text step on the way would show.
  mesh.points[4] = {1.0 / 3.0, std::numbers::pi, -1e-300};
  mesh.values[2] = std::numbers::e;
  mesh.values[4] = -0.1;
  mesh.name = "two\ntets";  // a newline must not break the title line
  clean(mesh, "test");
  const fs::path path = test_dir() / "round.vtk";
  io::write_tet_mesh_vtk(mesh, path);
  EXPECT_TRUE(io::is_tet_mesh_file(path));
  TetMeshReport report;
  const TetMesh back = io::read_tet_mesh(path, &report);
  ASSERT_EQ(back.points.size(), mesh.points.size());
  for (std::size_t i = 0; i < mesh.points.size(); ++i) {
    EXPECT_EQ(back.points[i], mesh.points[i]) << i;
    EXPECT_EQ(back.values[i], mesh.values[i]) << i;
  }
  EXPECT_EQ(back.tets, mesh.tets);
  EXPECT_EQ(report.cells_read, 2u);
  EXPECT_EQ(report.inverted_reoriented, 0u);
  EXPECT_EQ(report.degenerate_removed, 0u);
  // Written through a temporary name: nothing else is left in the folder.
  EXPECT_EQ(std::distance(fs::directory_iterator(path.parent_path()), fs::directory_iterator()), 1);
}

TEST(TetMeshIo, WriterRefusesAFolderItCannotWriteWithoutLeavingAFile) {
  const fs::path path = test_dir() / "missing" / "out.vtk";
  EXPECT_THROW(io::write_tet_mesh_vtk(two_tets(), path), RuntimeError);
  EXPECT_FALSE(fs::exists(path));
}

// ---------------------------------------------------------------------------------------------
// Legacy VTK

TEST(TetMeshIo, AsciiVtkSplitsHexWedgeAndPyramidPreservingVolume) {
  const fs::path path = put("mixed.vtk", mixed_ascii_vtk());
  EXPECT_TRUE(io::is_tet_mesh_file(path));
  TetMeshReport report;
  const TetMesh mesh = io::read_tet_mesh(path, &report);
  EXPECT_EQ(mesh.points.size(), kMixedPoints.size());
  // Split volumes are sums of exact-ish determinants of small integers: rounding only.
  EXPECT_NEAR(total_volume(mesh), kMixedVolume, 1e-12);
  // A hexahedron becomes 5 or 6 tetrahedra, a wedge 3, a pyramid 2.
  EXPECT_GE(report.cells_read, 10u);
  EXPECT_LE(report.cells_read, 11u);
  EXPECT_EQ(report.degenerate_removed, 0u);
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) EXPECT_GT(signed_volume(mesh, c), 0.0) << c;
  expect_linear_field(mesh);
}

TEST(TetMeshIo, VtkCellsInTheVtk51OffsetsLayout) {
  const std::string text = "# vtk DataFile Version 5.1\nvtk output\nASCII\nDATASET UNSTRUCTURED_GRID\n" +
                           mixed_points_text() +
                           "METADATA\nINFORMATION 0\n\n"
                           "CELLS 4 19\nOFFSETS vtktypeint64\n0 8 14 19\nCONNECTIVITY vtktypeint64\n"
                           "0 1 2 3 4 5 6 7\n8 9 10 11 12 13\n14 15 16 17 18\n"
                           "CELL_TYPES 3\n12 13 14\n\nCELL_DATA 3\nSCALARS id int 1\nLOOKUP_TABLE default\n0 1 2\n" +
                           mixed_values_text();
  const TetMesh mesh = io::read_tet_mesh(put("offsets.vtk", text));
  EXPECT_NEAR(total_volume(mesh), kMixedVolume, 1e-12);
  expect_linear_field(mesh);
}

// The legacy binary layout: big-endian, each block right after its header line.
struct BinaryVtk {
  bool offsets_layout = false;
  bool float_points = true;
  bool with_other_arrays = true;
};

std::string binary_vtk(const TetMesh& m, const BinaryVtk& o) {
  std::string s = "# vtk DataFile Version 3.0\nbinary\nBINARY\nDATASET UNSTRUCTURED_GRID\n";
  s += "FIELD FieldData 1\nTIME 1 1 double\n";
  put_bytes(s, 0.5, true);
  s += "\nPOINTS " + std::to_string(m.points.size()) + (o.float_points ? " float\n" : " double\n");
  for (const auto& p : m.points)
    for (int a = 0; a < 3; ++a) o.float_points ? put_bytes(s, static_cast<float>(p[a]), true) : put_bytes(s, p[a], true);
  if (o.offsets_layout) {
    s += "\nCELLS " + std::to_string(m.tets.size() + 1) + " " + std::to_string(4 * m.tets.size()) + "\nOFFSETS vtktypeint64\n";
    for (std::size_t c = 0; c <= m.tets.size(); ++c) put_bytes(s, static_cast<std::int64_t>(4 * c), true);
    s += "\nCONNECTIVITY vtktypeint64\n";
    for (const auto& t : m.tets)
      for (auto v : t) put_bytes(s, static_cast<std::int64_t>(v), true);
  } else {
    s += "\nCELLS " + std::to_string(m.tets.size()) + " " + std::to_string(5 * m.tets.size()) + "\n";
    for (const auto& t : m.tets) {
      put_bytes(s, std::int32_t{4}, true);
      for (auto v : t) put_bytes(s, static_cast<std::int32_t>(v), true);
    }
  }
  s += "\nCELL_TYPES " + std::to_string(m.tets.size()) + "\n";
  for (std::size_t c = 0; c < m.tets.size(); ++c) put_bytes(s, std::int32_t{10}, true);
  s += "\nPOINT_DATA " + std::to_string(m.points.size()) + "\n";
  if (o.with_other_arrays) {
    // Arrays before the scalar, each of which must be skipped by its exact size.
    s += "VECTORS velocity float\n";
    for (std::size_t i = 0; i < 3 * m.points.size(); ++i) put_bytes(s, 1.0f, true);
    s += "\nSCALARS rgb unsigned_char 3\nLOOKUP_TABLE default\n" + std::string(3 * m.points.size(), '\n');
    s += "\nFIELD extra 1\nlabel 2 " + std::to_string(m.points.size()) + " short\n";
    for (std::size_t i = 0; i < 2 * m.points.size(); ++i) put_bytes(s, std::int16_t{7}, true);
    s += "\n";
  }
  s += "SCALARS value double 1\nLOOKUP_TABLE default\n";
  for (const double v : m.values) put_bytes(s, v, true);
  return s + "\n";
}

TEST(TetMeshIo, BinaryVtkReadsBothCellLayoutsAndSkipsOtherArrays) {
  const TetMesh expected = two_tets();
  for (const bool offsets_layout : {false, true}) {
    SCOPED_TRACE(offsets_layout ? "OFFSETS/CONNECTIVITY" : "CELLS n size");
    const TetMesh mesh = io::read_tet_mesh(put("binary.vtk", binary_vtk(expected, {offsets_layout, true, true})));
    ASSERT_EQ(mesh.points.size(), expected.points.size());
    for (std::size_t i = 0; i < expected.points.size(); ++i) {
      EXPECT_EQ(mesh.points[i], expected.points[i]);  // small integers: exact in float
      EXPECT_EQ(mesh.values[i], expected.values[i]);
    }
    EXPECT_EQ(mesh.tets, expected.tets);
  }
}

TEST(TetMeshIo, VtkScalarIsPickedByName) {
  std::string text = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n"
                     "0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\nPOINT_DATA 4\n"
                     "SCALARS first float\nLOOKUP_TABLE default\n1 1 1 1\n"
                     "SCALARS second int 1\n2 2 2 2\n"
                     "FIELD more 1\nthird 1 4 double\n3 3 3 3\n";
  const fs::path path = put("named.vtk", text);
  EXPECT_EQ(io::read_tet_mesh(path).values, std::vector<double>(4, 1.0));
  EXPECT_EQ(io::read_tet_mesh(path, nullptr, "second").values, std::vector<double>(4, 2.0));
  EXPECT_EQ(io::read_tet_mesh(path, nullptr, "third").values, std::vector<double>(4, 3.0));
  EXPECT_EQ(input_error([&] { io::read_tet_mesh(path, nullptr, "fourth"); }),
            path.string() + ": no point array named \"fourth\" (the file has \"first\", \"second\", \"third\")");
}

// ---------------------------------------------------------------------------------------------
// TetGen

// The two tetrahedra as .node/.ele, numbered from `base`, with an extra attribute and markers.
void write_tetgen(const fs::path& stem, int base, int nodes_per_tet = 4) {
  const TetMesh m = two_tets();
  std::string node = "# two tetrahedra\n5 3 2 1\n";
  for (std::size_t i = 0; i < m.points.size(); ++i) {
    const auto& p = m.points[i];
    node += std::to_string(i + base) + "  " + std::to_string(p.x) + " " + std::to_string(p.y) + " " +
            std::to_string(p.z) + "  " + std::to_string(m.values[i]) + " 9.5  0  # point\n";
  }
  std::string ele = std::to_string(m.tets.size()) + " " + std::to_string(nodes_per_tet) + " 1\n";
  for (std::size_t c = 0; c < m.tets.size(); ++c) {
    ele += std::to_string(c + base);
    for (auto v : m.tets[c]) ele.append(" ").append(std::to_string(v + base));
    for (int k = 4; k < nodes_per_tet; ++k) ele.append(" ").append(std::to_string(base));  // midpoints: unused
    ele += " 1\n";
  }
  write_file(fs::path(stem).replace_extension(".node"), node);
  write_file(fs::path(stem).replace_extension(".ele"), "\n# elements\n" + ele);
}

TEST(TetMeshIo, TetGenNumberedFromZeroOrOne) {
  const TetMesh expected = two_tets();
  for (const int base : {0, 1}) {
    SCOPED_TRACE(base);
    const fs::path stem = test_dir() / "mesh.1";
    write_tetgen(stem, base);
    for (const char* ext : {".node", ".ele"}) {
      const TetMesh mesh = io::read_tet_mesh(fs::path(stem).replace_extension(ext));
      EXPECT_EQ(mesh.points, expected.points);
      EXPECT_EQ(mesh.values, expected.values);
      EXPECT_EQ(mesh.tets, expected.tets);
    }
    EXPECT_EQ(io::read_tet_mesh(fs::path(stem).replace_extension(".node"), nullptr, "2").values,
              std::vector<double>(5, 9.5));
  }
}

TEST(TetMeshIo, TetGenTenNodeTetrahedraUseTheirCorners) {
  const fs::path stem = test_dir() / "quadratic";
  write_tetgen(stem, 1, 10);
  EXPECT_EQ(io::read_tet_mesh(fs::path(stem).replace_extension(".ele")).tets, two_tets().tets);
}

// ---------------------------------------------------------------------------------------------
// Gmsh

// The mixed cells in Gmsh's node order (its prism winds the other way from VTK's wedge), with
// node tags 10 * (i + 1) + 3: sparse, and not in order.
std::string gmsh_tag(std::size_t i) { return std::to_string(10 * (i + 1) + 3); }

std::string gmsh22() {
  std::string s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"the volume\"\n$EndPhysicalNames\n";
  s += "$Nodes\n" + std::to_string(kMixedPoints.size()) + "\n";
  for (std::size_t j = kMixedPoints.size(); j-- > 0;) {  // listed backwards
    const auto& p = kMixedPoints[j];
    s += gmsh_tag(j) + " " + std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + "\n";
  }
  s += "$EndNodes\n$Elements\n5\n";
  s += "1 15 2 0 1 " + gmsh_tag(0) + "\n";                          // a point: skipped
  s += "2 2 2 0 1 " + gmsh_tag(0) + " " + gmsh_tag(1) + " " + gmsh_tag(2) + "\n";  // a triangle: skipped
  s += "7 5 2 1 1";
  for (int k = 0; k < 8; ++k) s += " " + gmsh_tag(k);
  // Gmsh prism: 0-1-2 counter-clockwise seen from 3-4-5; VTK's wedge 8-9-10 is clockwise.
  s += "\n8 6 2 1 1 " + gmsh_tag(8) + " " + gmsh_tag(10) + " " + gmsh_tag(9) + " " + gmsh_tag(11) + " " + gmsh_tag(13) +
       " " + gmsh_tag(12) + "\n";
  s += "9 7 2 1 1";
  for (int k = 14; k < 19; ++k) s += " " + gmsh_tag(k);
  s += "\n$EndElements\n$NodeData\n1\n\"velocity\"\n1\n0.0\n3\n0\n3\n1\n" + gmsh_tag(0) + " 1 2 3\n$EndNodeData\n";
  s += "$NodeData\n1\n\"f\"\n1\n0.0\n3\n0\n1\n" + std::to_string(kMixedPoints.size()) + "\n";
  for (std::size_t j = 0; j < kMixedPoints.size(); ++j) s += gmsh_tag(j) + " " + std::to_string(linear(kMixedPoints[j])) + "\n";
  return s + "$EndNodeData\n";
}

std::string gmsh41() {
  std::string s = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Entities\n0 0 0 1\n1 0 0 0 7 4 4 0 0\n$EndEntities\n";
  // Two node blocks: the hexahedron's nodes on a volume entity, parametric; the rest plain.
  s += "$Nodes\n2 " + std::to_string(kMixedPoints.size()) + " 13 193\n3 1 1 8\n";
  for (std::size_t j = 0; j < 8; ++j) s += gmsh_tag(j) + "\n";
  for (std::size_t j = 0; j < 8; ++j) {
    const auto& p = kMixedPoints[j];
    s += std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + " 0.1 0.2 0.3\n";
  }
  s += "3 1 0 " + std::to_string(kMixedPoints.size() - 8) + "\n";
  for (std::size_t j = 8; j < kMixedPoints.size(); ++j) s += gmsh_tag(j) + "\n";
  for (std::size_t j = 8; j < kMixedPoints.size(); ++j) {
    const auto& p = kMixedPoints[j];
    s += std::to_string(p.x) + " " + std::to_string(p.y) + " " + std::to_string(p.z) + "\n";
  }
  s += "$EndNodes\n$Elements\n4 4 1 40\n";
  s += "2 1 3 1\n1 " + gmsh_tag(0) + " " + gmsh_tag(1) + " " + gmsh_tag(2) + " " + gmsh_tag(3) + "\n";  // a quad
  s += "3 1 5 1\n20";
  for (int k = 0; k < 8; ++k) s += " " + gmsh_tag(k);
  s += "\n3 1 6 1\n30 " + gmsh_tag(8) + " " + gmsh_tag(10) + " " + gmsh_tag(9) + " " + gmsh_tag(11) + " " + gmsh_tag(13) +
       " " + gmsh_tag(12) + "\n";
  s += "3 1 7 1\n40";
  for (int k = 14; k < 19; ++k) s += " " + gmsh_tag(k);
  s += "\n$EndElements\n$NodeData\n1\n\"f\"\n1\n0.0\n3\n0\n1\n" + std::to_string(kMixedPoints.size()) + "\n";
  for (std::size_t j = kMixedPoints.size(); j-- > 0;) s += gmsh_tag(j) + " " + std::to_string(linear(kMixedPoints[j])) + "\n";
  return s + "$EndNodeData\n";
}

TEST(TetMeshIo, Gmsh22WithSparseTagsAndLowerDimensionalElements) {
  TetMeshReport report;
  const TetMesh mesh = io::read_tet_mesh(put("mixed.msh", gmsh22()), &report, "f");
  EXPECT_NEAR(total_volume(mesh), kMixedVolume, 1e-12);
  EXPECT_GE(report.cells_read, 10u);  // the point and the triangle gave no cells
  EXPECT_LE(report.cells_read, 11u);
  expect_linear_field(mesh);
  // The first view, "velocity", covers one node only: "f" is named.
  EXPECT_EQ(input_error([&] { io::read_tet_mesh(test_dir() / "none.msh"); }),
            (test_dir() / "none.msh").string() + ": file not found");
}

TEST(TetMeshIo, Gmsh41WithEntityBlocksAndParametricNodes) {
  const TetMesh mesh = io::read_tet_mesh(put("mixed41.msh", gmsh41()));
  EXPECT_NEAR(total_volume(mesh), kMixedVolume, 1e-12);
  expect_linear_field(mesh);
}

TEST(TetMeshIo, GmshPrismBecomesAPositiveVtkWedge) {
  // One prism alone in Gmsh order, read as the same solid as the VTK wedge of the mixed file.
  const std::string msh = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n6\n1 3 0 0\n2 4 0 0\n3 3 1 0\n4 3 0 2\n"
                          "5 4 0 2\n6 3 1 2\n$EndNodes\n$Elements\n1\n1 6 0 1 2 3 4 5 6\n$EndElements\n"
                          "$NodeData\n1\n\"f\"\n0\n3\n0\n1\n6\n1 0\n2 1\n3 2\n4 3\n5 4\n6 5\n$EndNodeData\n";
  TetMeshReport report;
  const TetMesh mesh = io::read_tet_mesh(put("prism.msh", msh), &report);
  EXPECT_NEAR(total_volume(mesh), 1.0, 1e-12);
  EXPECT_EQ(mesh.tets.size(), 3u);
  // Gmsh's prism winds its first triangle the other way from VTK's wedge: without the remapping
  // every piece would be counted as inverted (append_cell orients pieces like their parent).
  EXPECT_EQ(report.inverted_reoriented, 0u);
}

// ---------------------------------------------------------------------------------------------
// VTK XML

struct VtuStyle {
  std::string format = "ascii";  // ascii, binary, appended
  bool zlib = false;
  bool header64 = false;
  bool big_endian = false;
  bool base64_appended = false;   // appended: base64 rather than raw
  bool separate_header = true;    // binary, uncompressed: header and data as two base64 runs
  std::size_t block_bytes = 40;   // zlib block size: small, so arrays take several blocks
  bool scalars_attribute = true;  // PointData Scalars="f"; otherwise "f" is the first 1-component array
};

class VtuWriter {
 public:
  explicit VtuWriter(const VtuStyle& s) : s_(s) {}

  template <class T>
  std::string array(const std::string& type, const std::string& name, int components, const std::vector<T>& v) {
    std::string head = "<DataArray type=\"" + type + "\" Name=\"" + name + "\" NumberOfComponents=\"" +
                       std::to_string(components) + "\" format=\"" + s_.format + "\"";
    if (s_.format == "ascii") {
      std::string body;
      for (const T& x : v) body += std::to_string(x) + " ";
      return head + ">\n" + body + "\n</DataArray>\n";
    }
    std::string data;
    for (const T& x : v) put_bytes(data, x, s_.big_endian);
    const auto [header, payload] = encode(data);
    if (s_.format == "binary") {
      const std::string text = s_.zlib || s_.separate_header ? base64(header) + base64(payload) : base64(header + payload);
      return head + ">\n" + text + "\n</DataArray>\n";
    }
    head += " offset=\"" + std::to_string(appended_.size()) + "\"/>\n";
    appended_ += s_.base64_appended ? base64(header) + base64(payload) : header + payload;
    return head;
  }

  std::string file(const std::string& piece) const {
    std::string s = "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"" +
                    std::string(s_.big_endian ? "BigEndian" : "LittleEndian") + "\" header_type=\"" +
                    (s_.header64 ? "UInt64" : "UInt32") + "\"" + (s_.zlib ? " compressor=\"vtkZLibDataCompressor\"" : "") +
                    ">\n<UnstructuredGrid>\n" + piece + "</UnstructuredGrid>\n";
    if (s_.format == "appended") {
      s += "<AppendedData encoding=\"" + std::string(s_.base64_appended ? "base64" : "raw") + "\">\n _" + appended_ +
           "\n</AppendedData>\n";
    }
    return s + "</VTKFile>\n";
  }

 private:
  void word(std::string& out, std::uint64_t v) const {
    if (s_.header64) put_bytes(out, v, s_.big_endian);
    else put_bytes(out, static_cast<std::uint32_t>(v), s_.big_endian);
  }
  std::pair<std::string, std::string> encode(const std::string& data) const {
    std::string header;
    if (!s_.zlib) {
      word(header, data.size());
      return {header, data};
    }
    std::string payload;
    std::vector<std::uint64_t> sizes;
    for (std::size_t at = 0; at < data.size(); at += s_.block_bytes) {
      const std::size_t n = std::min(s_.block_bytes, data.size() - at);
      uLongf size = compressBound(static_cast<uLong>(n));
      std::string block(size, '\0');
      EXPECT_EQ(compress2(reinterpret_cast<Bytef*>(block.data()), &size, reinterpret_cast<const Bytef*>(data.data() + at),
                          static_cast<uLong>(n), 6),
                Z_OK);
      block.resize(size);
      sizes.push_back(size);
      payload += block;
    }
    word(header, sizes.size());
    word(header, s_.block_bytes);
    word(header, data.size() % s_.block_bytes);
    for (const auto size : sizes) word(header, size);
    return {header, payload};
  }

  VtuStyle s_;
  std::string appended_;
};

// The mixed cells (hexahedron, wedge, pyramid) as a .vtu of the given style, with a 3-component
// point array before the scalar "f".
std::string mixed_vtu(const VtuStyle& style) {
  VtuWriter w(style);
  std::vector<double> xyz;
  std::vector<float> velocity;
  std::vector<double> f;
  for (const auto& p : kMixedPoints) {
    xyz.insert(xyz.end(), {p.x, p.y, p.z});
    velocity.insert(velocity.end(), {1.0f, 2.0f, 3.0f});
    f.push_back(linear(p));
  }
  std::vector<std::int64_t> connectivity(kMixedPoints.size());
  for (std::size_t i = 0; i < connectivity.size(); ++i) connectivity[i] = static_cast<std::int64_t>(i);
  const std::vector<std::int32_t> offsets = {8, 14, 19};
  const std::vector<std::uint8_t> types = {12, 13, 14};
  std::string piece = "<Piece NumberOfPoints=\"" + std::to_string(kMixedPoints.size()) + "\" NumberOfCells=\"3\">\n";
  piece += std::string("<PointData") + (style.scalars_attribute ? " Scalars=\"f\"" : "") + ">\n";
  piece += w.array("Float32", "velocity", 3, velocity);
  if (style.scalars_attribute) piece += w.array("Float64", "g", 1, std::vector<double>(kMixedPoints.size(), 7.0));
  piece += w.array("Float64", "f", 1, f);
  piece += "</PointData>\n<CellData>\n</CellData>\n<Points>\n" + w.array("Float64", "Points", 3, xyz) + "</Points>\n";
  piece += "<Cells>\n" + w.array("Int64", "connectivity", 1, connectivity) + w.array("Int32", "offsets", 1, offsets);
  // UInt8 types as numbers in ASCII (to_string of a char would print the character).
  if (style.format == "ascii") piece += "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">12 13 14</DataArray>\n";
  else piece += w.array("UInt8", "types", 1, types);
  piece += "</Cells>\n</Piece>\n";
  return w.file(piece);
}

void expect_mixed(const TetMesh& mesh) {
  ASSERT_EQ(mesh.points.size(), kMixedPoints.size());
  EXPECT_EQ(mesh.points, kMixedPoints);
  for (std::size_t i = 0; i < kMixedPoints.size(); ++i) EXPECT_EQ(mesh.values[i], linear(kMixedPoints[i])) << i;
  EXPECT_NEAR(total_volume(mesh), kMixedVolume, 1e-12);
  expect_linear_field(mesh);
}

TEST(TetMeshIo, VtuAscii) {
  expect_mixed(io::read_tet_mesh(put("ascii.vtu", mixed_vtu({}))));
  VtuStyle first_array;
  first_array.scalars_attribute = false;
  expect_mixed(io::read_tet_mesh(put("first.vtu", mixed_vtu(first_array))));
}

TEST(TetMeshIo, VtuBinaryEncodings) {
  for (const bool zlib : {false, true})
    for (const bool header64 : {false, true})
      for (const bool big_endian : {false, true})
        for (const bool separate_header : {false, true}) {
          VtuStyle s;
          s.format = "binary";
          s.zlib = zlib;
          s.header64 = header64;
          s.big_endian = big_endian;
          s.separate_header = separate_header;
          SCOPED_TRACE(testing::Message() << "zlib " << zlib << " header64 " << header64 << " big_endian " << big_endian
                                          << " separate_header " << separate_header);
          expect_mixed(io::read_tet_mesh(put("binary.vtu", mixed_vtu(s))));
        }
}

TEST(TetMeshIo, VtuAppendedRawAndBase64) {
  for (const bool base64_appended : {false, true})
    for (const bool zlib : {false, true}) {
      VtuStyle s;
      s.format = "appended";
      s.base64_appended = base64_appended;
      s.zlib = zlib;
      SCOPED_TRACE(testing::Message() << "base64 " << base64_appended << " zlib " << zlib);
      expect_mixed(io::read_tet_mesh(put("appended.vtu", mixed_vtu(s))));
    }
}

TEST(TetMeshIo, VtuScalarIsPickedByName) {
  const fs::path path = put("named.vtu", mixed_vtu({}));
  EXPECT_EQ(io::read_tet_mesh(path, nullptr, "g").values, std::vector<double>(kMixedPoints.size(), 7.0));
  EXPECT_EQ(input_error([&] { io::read_tet_mesh(path, nullptr, "h"); }),
            path.string() + ":5: Piece 0: no PointData array named \"h\" (the piece has \"velocity\", \"g\", \"f\")");
}

// ---------------------------------------------------------------------------------------------
// Recognising mesh files

TEST(TetMeshIo, RecognisesMeshFilesByExtensionAndVtkDataset) {
  EXPECT_TRUE(io::is_tet_mesh_file("a.node"));
  EXPECT_TRUE(io::is_tet_mesh_file("a.ele"));
  EXPECT_TRUE(io::is_tet_mesh_file("A.MSH"));
  EXPECT_TRUE(io::is_tet_mesh_file("a.vtu"));
  EXPECT_FALSE(io::is_tet_mesh_file("a.nrrd"));
  EXPECT_FALSE(io::is_tet_mesh_file(test_dir() / "missing.vtk"));
  const fs::path volume = put("volume.vtk",
                              "# vtk DataFile Version 3.0\nDATASET UNSTRUCTURED_GRID in the title\nASCII\n"
                              "DATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\n");
  EXPECT_FALSE(io::is_tet_mesh_file(volume));
  EXPECT_TRUE(io::is_tet_mesh_file(put("mesh.vtk", mixed_ascii_vtk())));
  EXPECT_EQ(input_error([&] { io::read_tet_mesh(volume); }),
            volume.string() + ":4: dataset type \"STRUCTURED_POINTS\" is not read as a mesh (only UNSTRUCTURED_GRID; "
                              "STRUCTURED_POINTS files are volumes)");
  EXPECT_THAT(input_error([&] { io::read_tet_mesh("mesh.stl"); }), HasSubstr("unknown mesh file extension \".stl\""));
}

// ---------------------------------------------------------------------------------------------
// Bad input: one line naming the file and the line (text) or the section and element (binary)

std::string vtk_tet(const std::string& points, const std::string& cells, const std::string& types = "10",
                    const std::string& values = "0 1 2 3") {
  return "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n" + points +
         "\nCELLS 1 5\n" + cells + "\nCELL_TYPES 1\n" + types + "\nPOINT_DATA 4\nSCALARS v double\nLOOKUP_TABLE default\n" +
         values + "\n";
}
const std::string kPoints = "0 0 0\n1 0 0\n0 1 0\n0 0 1";

TEST(TetMeshIo, VtkBadInputNamesFileAndLine) {
  struct Case {
    std::string text, message;
  };
  const std::vector<Case> cases = {
      {vtk_tet(kPoints, "4 0 1 2 4"), ":11: CELLS: cell 0: point index 4 is out of range (the file has 4 points)"},
      {vtk_tet(kPoints, "4 0 1 -1 3"), ":11: CELLS: cell 0: point index -1 is out of range (the file has 4 points)"},
      {vtk_tet(kPoints, "4 0 1 2 3", "5"),
       ":13: CELL_TYPES: cell 0 has type 5 (triangle); only 10 (tetra), 12 (hexahedron), 13 (wedge), 14 (pyramid) are read"},
      {vtk_tet(kPoints, "4 0 1 2 3", "12"), ":13: CELL_TYPES: cell 0 is a hexahedron (8 points) but CELLS gives it 4"},
      {vtk_tet("0 0 0\n1 nan 0\n0 1 0\n0 0 1", "4 0 1 2 3"), ":7: POINTS: point 1: coordinate nan is not finite"},
      {vtk_tet("0 0 0\n1 0 0\n0 1 inf\n0 0 1", "4 0 1 2 3"), ":8: POINTS: point 2: coordinate inf is not finite"},
      {vtk_tet(kPoints, "4 0 1 2 3", "10", "0 1 nan 3"), ":17: SCALARS v: value 2 is nan (mesh values must be finite)"},
      {vtk_tet("0 0 0\n1 0 0\n0 1 0", "4 0 1 2 3"), ":9: POINTS: point 3: \"CELLS\" is not a number"},
      {vtk_tet(kPoints, "3 0 1 2 3"), ":11: CELLS 1 5: the size holds more than 1 cells (or the count is wrong)"},
      {vtk_tet(kPoints, "4 0 1 2 3", "10", "0 1 2"), ":18: SCALARS v: the file ends after 3 of 4 values"},
      {vtk_tet(kPoints, "4 0 1 2 3", "10", "0 1 2 3 4"), ":17: unexpected keyword \"4\" (an unstructured grid has POINTS, "
                                                          "CELLS, CELL_TYPES, POINT_DATA, CELL_DATA)"},
      {"# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n" + kPoints +
           "\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n",
       ": no POINT_DATA SCALARS array of one component: the mesh has no scalar"},
      {"# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n" + kPoints +
           "\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\nPOINT_DATA 5\n",
       ":14: POINT_DATA 5 does not match the 4 POINTS"},
      {"# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 quad\n",
       ":5: POINTS: data type \"quad\" is not a VTK type (unsigned_char, char, unsigned_short, short, unsigned_int, int, "
       "unsigned_long, long, vtktypeint64, vtktypeuint64, float, double)"},
      {"# vtk DataFile Version 3.0\nt\nTEXT\n", ":3: the third line must be ASCII or BINARY, not \"TEXT\""},
      {"solid cube\n", ":1: not a legacy VTK file (the first line is not \"# vtk DataFile Version x.y\")"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const fs::path path = put("bad" + std::to_string(i) + ".vtk", cases[i].text);
    EXPECT_EQ(input_error([&] { io::read_tet_mesh(path); }), path.string() + cases[i].message) << "case " << i;
  }
}

TEST(TetMeshIo, BinaryVtkBadInputNamesSectionAndElement) {
  TetMesh m = two_tets();
  {
    m.points[3].y = std::numeric_limits<double>::infinity();
    const fs::path path = put("inf.vtk", binary_vtk(m, {false, false, false}));
    EXPECT_EQ(input_error([&] { io::read_tet_mesh(path); }), path.string() + ": POINTS: point 3: coordinate inf is not finite");
    m = two_tets();
  }
  {
    m.tets[1][2] = 7;
    const fs::path path = put("index.vtk", binary_vtk(m, {true, true, false}));
    EXPECT_EQ(input_error([&] { io::read_tet_mesh(path); }),
              path.string() + ": CELLS: cell 1: point index 7 is out of range (the file has 5 points)");
    m = two_tets();
  }
  {
    std::string text = binary_vtk(m, {false, true, false});
    text.resize(text.find("CELLS") + 20);  // inside the cell block
    const fs::path path = put("truncated.vtk", text);
    EXPECT_EQ(input_error([&] { io::read_tet_mesh(path); }),
              path.string() + ": CELLS: the file ends inside the binary data (10 values of 4 bytes need more than the 9 "
                              "bytes left)");
  }
}

TEST(TetMeshIo, OversizedCountsAreRefusedByTheMemoryBudget) {
  const ScopedBudget budget(std::uint64_t{1} << 20);
  const fs::path vtk = put("huge.vtk", "# vtk DataFile Version 3.0\nt\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 100000000 double\n");
  EXPECT_THAT(input_error([&] { io::read_tet_mesh(vtk); }),
              StartsWith(vtk.string() + ": POINTS 100000000: needs 3200000000 bytes, more than the memory budget"));
  const fs::path cells = put("cells.vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nCELLS 10000000 50000000\n");
  EXPECT_THAT(input_error([&] { io::read_tet_mesh(cells); }),
              StartsWith(cells.string() + ": CELLS 10000000 50000000: needs"));
  const fs::path msh = put("huge.msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n900000000\n1 0 0 0\n");
  EXPECT_THAT(input_error([&] { io::read_tet_mesh(msh); }), StartsWith(msh.string() + ": $Nodes: 900000000 nodes: needs"));
  const fs::path stem = test_dir() / "huge";
  write_file(fs::path(stem).replace_extension(".node"), "90000000 3 1 0\n0 0 0 0 1\n");
  write_file(fs::path(stem).replace_extension(".ele"), "0 4 0\n");
  EXPECT_THAT(input_error([&] { io::read_tet_mesh(fs::path(stem).replace_extension(".node")); }),
              StartsWith(fs::path(stem).replace_extension(".node").string() + ": 90000000 points: needs"));
  const fs::path vtu = put("huge.vtu", "<VTKFile type=\"UnstructuredGrid\"><UnstructuredGrid><Piece NumberOfPoints=\"90000000\" "
                                       "NumberOfCells=\"0\"><Points><DataArray type=\"Float32\" NumberOfComponents=\"3\" "
                                       "format=\"ascii\">0 0 0</DataArray></Points></Piece></UnstructuredGrid></VTKFile>");
  EXPECT_THAT(input_error([&] { io::read_tet_mesh(vtu); }), StartsWith(vtu.string() + ": Piece 0: Points: needs"));
}

TEST(TetMeshIo, TetGenBadInputNamesFileAndLine) {
  const fs::path stem = test_dir() / "t";
  const fs::path node = fs::path(stem).replace_extension(".node"), ele = fs::path(stem).replace_extension(".ele");
  const std::string good_node = "4 3 1 0\n0 0 0 0 5\n1 1 0 0 5\n2 0 1 0 5\n3 0 0 1 5\n";
  const std::string good_ele = "1 4 0\n0 0 1 2 3\n";
  struct Case {
    std::string node, ele;
    fs::path named;
    std::string message;
  };
  const std::vector<Case> cases = {
      {good_node, "1 4 0\n0 0 1 2 4\n", ele, ":2: tetrahedron 0: node \"4\" is out of range (the points are numbered 0 to 3)"},
      {good_node, "# c\n1 4 0\n\n1 0 1 2 -1\n", ele, ":4: tetrahedron 1: node \"-1\" is out of range (the points are numbered 0 to 3)"},
      {"4 3 0 0\n0 0 0 0\n1 1 0 0\n2 0 1 0\n3 0 0 1\n", good_ele, node, ": the points have no attributes: the mesh has no scalar"},
      {"4 3 1 0\n0 0 0 0 5\n1 1 0 0 5\n2 0 1 0 5\n", good_ele, node, ": the file ends after 3 of 4 points"},
      {"4 3 1 0\n0 0 0 0 5\n1 1 0 0 5\n3 0 1 0 5\n3 0 0 1 5\n", good_ele, node, ":4: point number 3 is out of sequence (expected 2)"},
      {"4 3 1 0\n0 0 0 0 5\n1 nan 0 0 5\n2 0 1 0 5\n3 0 0 1 5\n", good_ele, node, ":3: coordinate \"nan\" is not finite"},
      {"4 3 1 0\n0 0 0 0 5\n1 1 0 0\n2 0 1 0 5\n3 0 0 1 5\n", good_ele, node,
       ":3: a point line is \"<index> <x> <y> <z>\" with 1 attributes and 0 boundary markers: 5 values; this one has 4"},
      {"4 2 1 0\n", good_ele, node, ":1: dimension 2: only 3D meshes are read"},
      {good_node, "1 6 0\n0 0 1 2 3 0 0\n", ele, ":1: 6 nodes per tetrahedron: TetGen writes 4 or 10"},
      {good_node, "2 4 0\n0 0 1 2 3\n", ele, ": the file ends after 1 of 2 tetrahedra"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    write_file(node, cases[i].node);
    write_file(ele, cases[i].ele);
    EXPECT_EQ(input_error([&] { io::read_tet_mesh(node); }), cases[i].named.string() + cases[i].message) << "case " << i;
  }
  fs::remove(ele);
  EXPECT_EQ(input_error([&] { io::read_tet_mesh(node); }), node.string() + ": element file \"" + ele.string() + "\" not found");
}

std::string msh(const std::string& nodes, const std::string& elements, const std::string& data) {
  return "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n" + nodes + "$EndNodes\n$Elements\n" + elements +
         "$EndElements\n" + data;
}
const std::string kMshNodes = "4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n5 0 0 1\n";
const std::string kMshData = "$NodeData\n1\n\"f\"\n0\n3\n0\n1\n4\n1 0\n2 1\n3 2\n5 3\n$EndNodeData\n";

TEST(TetMeshIo, GmshBadInputNamesFileAndLine) {
  struct Case {
    std::string text, message;
  };
  const std::vector<Case> cases = {
      {"$MeshFormat\n4.1 1 8\n\x01\0\0\0\n$EndMeshFormat\n",
       ":2: a binary .msh file (file type \"1\"); only ASCII .msh files are read (save with Mesh.Binary = 0)"},
      {"$MeshFormat\n4.0 0 8\n$EndMeshFormat\n", ":2: format version \"4.0\" is not read (2.2 and 4.1 are; Gmsh writes 4.1 by default)"},
      {msh(kMshNodes, "1\n1 4 0 1 2 3 4\n", kMshData), ":13: element 1: node 4 is not in $Nodes"},
      {msh(kMshNodes, "1\n1 11 0 1 2 3 5 1 1 1 1 1 1\n", kMshData),
       ":13: element 1 is a 10-node tetrahedron (type 11); only linear 3D elements are read: 4 (tetrahedron), 5 "
       "(hexahedron), 6 (prism), 7 (pyramid)"},
      {msh(kMshNodes, "1\n1 4 0 1 2 3 5\n", ""), ": no $NodeData section: the mesh has no scalar"},
      {msh("3\n1 0 0 0\n2 1 0 0\n3 0 1 0\n5 0 0 1\n", "1\n1 4 0 1 2 3 5\n", kMshData),
       ":9: expected $EndNodes, got \"5\" (a count in the section does not match what follows)"},
      {msh("4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n5 0 0 -inf\n", "1\n1 4 0 1 2 3 5\n", kMshData),
       ":9: a coordinate \"-inf\" is not finite"},
      {msh("4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n1 0 0 1\n", "1\n1 4 0 1 2 3 5\n", kMshData), ": $Nodes: node tag 1 appears twice"},
      {msh(kMshNodes, "1\n1 99 0 1 2 3 5\n", kMshData), ":13: element 1: type 99 is not a Gmsh element type"},
      {msh(kMshNodes, "1\n1 4 0 1 2 3 5\n", "$NodeData\n1\n\"f\"\n0\n3\n0\n1\n3\n1 0\n2 1\n3 2\n$EndNodeData\n"),
       ": $NodeData \"f\": node 5 has no value (3 of 4 nodes have one)"},
      {msh(kMshNodes, "1\n1 4 0 1 2 3 5\n", "$NodeData\n1\n\"f\"\n0\n3\n0\n1\n4\n1 0\n2 1\n3 nan\n5 3\n$EndNodeData\n"),
       ":25: a value \"nan\" is not finite"},
      {"$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Comments\nno end\n", ":4: section \"$Comments\" has no \"$EndComments\""},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const fs::path path = put("bad" + std::to_string(i) + ".msh", cases[i].text);
    EXPECT_EQ(input_error([&] { io::read_tet_mesh(path); }), path.string() + cases[i].message) << "case " << i;
  }
}

TEST(TetMeshIo, VtuBadInputNamesSectionAndCell) {
  const std::string good = mixed_vtu({});
  auto edit = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const std::size_t at = s.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return s.replace(at, from.size(), to);
  };
  struct Case {
    std::string text, message;
  };
  const std::vector<Case> cases = {
      {edit("12 13 14</DataArray>", "12 5 14</DataArray>"),
       ":30: Piece 0: Cells: cell 1 has type 5 (triangle); only 10 (tetra), 12 (hexahedron), 13 (wedge), 14 (pyramid) are read"},
      {edit(">\n0 1 2 3 4 5 6 7 8 ", ">\n0 1 2 3 4 5 6 7 19 "), ":24: Piece 0: Cells: cell 1: point index 19 is "
                                                                 "out of range (the piece has 19 points)"},
      {edit("8 14 19", "8 15 19"), ":27: Piece 0: Cells: cell 1 is a wedge (6 points) but its offsets give it 7"},
      {edit(">\n0.000000 0.000000 0.000000 2.000000", ">\n0.000000 0.000000 nan 2.000000"),
       ":19: Piece 0: Points: point 0 has a non-finite coordinate (0 0 nan)"},
      {edit("<Cells>", "<Cells"), ":23: not well-formed XML: Error parsing start element tag"},
      {edit("format=\"ascii\">12 13 14", "format=\"text\">12 13 14"), ":30: Piece 0: Cells: types: format \"text\" is not ascii, "
                                                                      "binary or appended"},
      {edit("type=\"UnstructuredGrid\"", "type=\"PolyData\""), ":2: VTKFile type \"PolyData\" is not UnstructuredGrid"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const fs::path path = put("bad" + std::to_string(i) + ".vtu", cases[i].text);
    EXPECT_EQ(input_error([&] { io::read_tet_mesh(path); }), path.string() + cases[i].message) << "case " << i;
  }
}

TEST(TetMeshIo, VtuCorruptBinaryDataIsRefused) {
  VtuStyle s;
  s.format = "binary";
  s.zlib = true;
  const std::string good = mixed_vtu(s);
  // The Points array's base64 text, cut short inside its compressed blocks.
  const std::size_t points = good.find("Name=\"Points\"");
  const std::size_t text = good.find('>', points) + 2;
  const std::size_t end = good.find('\n', text);
  std::string cut = good;
  cut.erase(text + (end - text) / 2, end - text - (end - text) / 2);
  const fs::path path = put("cut.vtu", cut);
  EXPECT_THAT(input_error([&] { io::read_tet_mesh(path); }),
              StartsWith(path.string() + ":19: Piece 0: Points: the data ends inside compressed block"));
  // A byte count that does not match the array: the low byte of f's little-endian UInt32 header.
  VtuStyle raw;
  raw.format = "appended";
  std::string wrong = mixed_vtu(raw);
  const std::size_t f = wrong.find("Name=\"f\"");
  const std::size_t offset_at = wrong.find("offset=\"", f) + 8;
  const std::size_t offset = std::stoul(wrong.substr(offset_at, wrong.find('"', offset_at) - offset_at));
  const std::size_t data = wrong.find("\n _") + 3;
  ASSERT_EQ(static_cast<unsigned char>(wrong[data + offset]), 8u * 19u);  // 19 doubles
  wrong[data + offset] = static_cast<char>(8 * 19 + 1);
  const fs::path count = put("count.vtu", wrong);
  EXPECT_EQ(input_error([&] { io::read_tet_mesh(count); }),
            count.string() + ":8: Piece 0: PointData \"f\": the header says 153 bytes, the array needs 152");
}

}  // namespace
}  // namespace hvr
