// Tests for core/triangle_mesh and core/io/mesh_io: OBJ and STL round trips, every bad-input
// case, the closedness check, the exact predicates and the inside test against analytic answers.
#include "core/clip_geometry.h"
#include "core/io/mesh_io.h"
#include "core/memory_budget.h"
#include "core/triangle_mesh.h"

#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <numbers>
#include <random>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "tests/support/expect.h"
#include "tests/support/files.h"

namespace hvr {
namespace {

namespace fs = std::filesystem;
using testing::HasSubstr;
using testing::StartsWith;

fs::path test_dir() { return test::fresh_test_dir("mesh"); }
using test::write_file;

using test::input_error;
using test::ScopedBudget;

std::string text_of(double v) {
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  return std::string(buffer, end);
}

// ------------------------------------------------------------------------------------------
// Meshes

// The box [lo, hi] with each face an n x n grid of quads, each split in two along alternating
// diagonals; vertices are shared. n = 1 is the 8-vertex, 12-triangle box.
TriangleMesh grid_box(glm::dvec3 lo, glm::dvec3 hi, int n) {
  TriangleMesh mesh;
  std::map<std::tuple<int, int, int>, int> index;
  auto vertex = [&](glm::ivec3 g) {
    const auto key = std::make_tuple(g.x, g.y, g.z);
    const auto it = index.find(key);
    if (it != index.end()) return it->second;
    const glm::dvec3 t = glm::dvec3(g) / static_cast<double>(n);
    mesh.vertices.push_back(lo + (hi - lo) * t);
    const int i = static_cast<int>(mesh.vertices.size()) - 1;
    index.emplace(key, i);
    return i;
  };
  for (int axis = 0; axis < 3; ++axis) {
    const int u = (axis + 1) % 3, v = (axis + 2) % 3;
    for (int side = 0; side <= n; side += n) {
      for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
          auto corner = [&](int du, int dv) {
            glm::ivec3 g(0);
            g[axis] = side;
            g[u] = i + du;
            g[v] = j + dv;
            return vertex(g);
          };
          const int p00 = corner(0, 0), p10 = corner(1, 0), p11 = corner(1, 1), p01 = corner(0, 1);
          if ((i + j) % 2 == 0) {
            mesh.triangles.emplace_back(p00, p10, p11);
            mesh.triangles.emplace_back(p00, p11, p01);
          } else {
            mesh.triangles.emplace_back(p00, p10, p01);
            mesh.triangles.emplace_back(p10, p11, p01);
          }
        }
      }
    }
  }
  return mesh;
}

// The box's 6 faces as quads (outward, counter-clockwise), and the mesh of their fans.
const glm::dvec3 kCubeLo(0.0), kCubeHi(1.0);
const std::vector<glm::dvec3> kCubeVertices = {
    {0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
const std::vector<std::array<int, 4>> kCubeQuads = {
    {0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};

TriangleMesh unit_cube(int skip_face = -1) {
  TriangleMesh mesh{kCubeVertices, {}};
  for (int f = 0; f < 6; ++f) {
    if (f == skip_face) continue;
    const auto& q = kCubeQuads[static_cast<std::size_t>(f)];
    mesh.triangles.emplace_back(q[0], q[1], q[2]);
    mesh.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return mesh;
}

// An icosahedron subdivided `levels` times, its vertices projected onto the unit sphere.
TriangleMesh icosphere(int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  TriangleMesh mesh;
  for (const glm::dvec3& v : {glm::dvec3(-1, t, 0), glm::dvec3(1, t, 0), glm::dvec3(-1, -t, 0), glm::dvec3(1, -t, 0),
                              glm::dvec3(0, -1, t), glm::dvec3(0, 1, t), glm::dvec3(0, -1, -t), glm::dvec3(0, 1, -t),
                              glm::dvec3(t, 0, -1), glm::dvec3(t, 0, 1), glm::dvec3(-t, 0, -1), glm::dvec3(-t, 0, 1)}) {
    mesh.vertices.push_back(glm::normalize(v));
  }
  mesh.triangles = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                    {3, 8, 9},  {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int level = 0; level < levels; ++level) {
    std::map<std::pair<int, int>, int> midpoints;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      const auto it = midpoints.find(key);
      if (it != midpoints.end()) return it->second;
      mesh.vertices.push_back(glm::normalize(mesh.vertices[static_cast<std::size_t>(a)] + mesh.vertices[static_cast<std::size_t>(b)]));
      const int i = static_cast<int>(mesh.vertices.size()) - 1;
      midpoints.emplace(key, i);
      return i;
    };
    std::vector<glm::ivec3> finer;
    for (const glm::ivec3& tri : mesh.triangles) {
      const int ab = midpoint(tri[0], tri[1]), bc = midpoint(tri[1], tri[2]), ca = midpoint(tri[2], tri[0]);
      finer.insert(finer.end(), {{tri[0], ab, ca}, {tri[1], bc, ab}, {tri[2], ca, bc}, {ab, bc, ca}});
    }
    mesh.triangles = finer;
  }
  return mesh;
}

TriangleMesh rounded_to_float(TriangleMesh mesh) {
  for (glm::dvec3& v : mesh.vertices) {
    for (int a = 0; a < 3; ++a) {
      // Through a volatile float: GCC 12.2's SLP vectorizer folds a pair of double -> float ->
      // double conversions into nothing at -O2 (the rounding is lost).
      volatile float rounded = static_cast<float>(v[a]);
      v[a] = rounded;
    }
  }
  return mesh;
}

// The same triangles with the same corner positions in the same order (indices may differ).
void expect_same_triangles(const TriangleMesh& actual, const TriangleMesh& expected) {
  ASSERT_EQ(actual.triangles.size(), expected.triangles.size());
  for (std::size_t t = 0; t < actual.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 a = actual.vertices.at(static_cast<std::size_t>(actual.triangles[t][k]));
      const glm::dvec3 e = expected.vertices.at(static_cast<std::size_t>(expected.triangles[t][k]));
      ASSERT_TRUE(a == e) << "triangle " << t << " corner " << k << ": (" << text_of(a.x) << ", " << text_of(a.y) << ", "
                          << text_of(a.z) << ") instead of (" << text_of(e.x) << ", " << text_of(e.y) << ", "
                          << text_of(e.z) << ")";
    }
  }
}

// ------------------------------------------------------------------------------------------
// Writers

// OBJ with every reference form (i, i/t, i//n, i/t/n, negative), cycling per face, and the
// statements the reader ignores.
std::string obj_text(const TriangleMesh& mesh) {
  std::string out = "# mesh_test\nmtllib scene.mtl\no thing\n";
  for (const glm::dvec3& v : mesh.vertices) {
    out += "v " + text_of(v.x) + " " + text_of(v.y) + " " + text_of(v.z) + "\n";
  }
  out += "vt 0 0\nvt 1 0 0\nvn 0 0 1\ng part\ns 1\nusemtl red\n";
  const auto n = static_cast<long long>(mesh.vertices.size());
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    out += t % 2 == 0 ? "f" : "f\t";
    for (int k = 0; k < 3; ++k) {
      const long long i = mesh.triangles[t][k] + 1;
      switch (t % 5) {
        case 0: out += " " + std::to_string(i); break;
        case 1: out += " " + std::to_string(i) + "/2"; break;
        case 2: out += " " + std::to_string(i) + "//1"; break;
        case 3: out += " " + std::to_string(i) + "/1/1"; break;
        case 4: out += " " + std::to_string(i - n - 1) + "/-1/-1"; break;
      }
    }
    out += t % 3 == 0 ? "  # a comment\r\n" : "\n";
  }
  return out;
}

void put_u32(std::string& out, std::uint32_t v) {
  for (int b = 0; b < 4; ++b) out.push_back(static_cast<char>((v >> (8 * b)) & 0xffu));
}

void put_f32(std::string& out, float v) { put_u32(out, std::bit_cast<std::uint32_t>(v)); }

std::string binary_stl(const TriangleMesh& mesh, std::string header = "hvr mesh_test") {
  header.resize(80, ' ');
  std::string out = header;
  put_u32(out, static_cast<std::uint32_t>(mesh.triangles.size()));
  for (const glm::ivec3& tri : mesh.triangles) {
    for (int a = 0; a < 3; ++a) put_f32(out, 0.0f);  // normal (ignored)
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 v = mesh.vertices[static_cast<std::size_t>(tri[k])];
      for (int a = 0; a < 3; ++a) put_f32(out, static_cast<float>(v[a]));
    }
    out += std::string(2, '\0');
  }
  return out;
}

std::string ascii_stl(const TriangleMesh& mesh) {
  std::string out = "solid test mesh\n";
  for (const glm::ivec3& tri : mesh.triangles) {
    out += "  facet normal 0 0 1\n    outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3 v = mesh.vertices[static_cast<std::size_t>(tri[k])];
      out += "      vertex " + text_of(v.x) + " " + text_of(v.y) + " " + text_of(v.z) + "\n";
    }
    out += "    endloop\n  endfacet\n";
  }
  return out + "endsolid test mesh\n";
}

// ------------------------------------------------------------------------------------------
// Reading

TEST(MeshIo, ObjQuadsAreFanTriangulated) {
  std::string text = "# cube as quads\n";
  for (const glm::dvec3& v : kCubeVertices) text += "v " + text_of(v.x) + " " + text_of(v.y) + " " + text_of(v.z) + " 1\n";
  const char* forms[] = {"%", "%/1", "%//1", "%/1/1", "-", "-//1"};
  for (std::size_t f = 0; f < kCubeQuads.size(); ++f) {
    text += "f";
    for (int i : kCubeQuads[f]) {
      std::string ref = forms[f];
      const std::string index = ref[0] == '-' ? std::to_string(i - 8) : std::to_string(i + 1);
      ref.replace(0, 1, index);
      text += " " + ref;
    }
    text += f == 2 ? " \\\n\n" : "\n";  // a continued line (then an empty one) must not split the face
  }
  const fs::path path = test_dir() / "cube.OBJ";
  write_file(path, text);
  const TriangleMesh mesh = io::read_mesh(path);
  EXPECT_EQ(mesh.vertices, kCubeVertices);
  EXPECT_EQ(mesh.triangles, unit_cube().triangles);
  EXPECT_NO_THROW(check_closed(mesh, path.string()));
}

TEST(MeshIo, ObjRoundTripsExactly) {
  const fs::path dir = test_dir();
  for (const TriangleMesh& expected : {unit_cube(), icosphere(2)}) {
    const fs::path path = dir / "mesh.obj";
    write_file(path, obj_text(expected));
    const TriangleMesh mesh = io::read_mesh(path);
    EXPECT_EQ(mesh.vertices, expected.vertices);
    EXPECT_EQ(mesh.triangles, expected.triangles);
  }
}

TEST(MeshIo, ObjPolygonAndForwardReferences) {
  // A pentagon (3 triangles) whose face comes before its vertices (positive indices may look
  // ahead), after a UTF-8 byte order mark.
  const fs::path path = test_dir() / "penta.obj";
  write_file(path, "\xEF\xBB\xBF" "f 1 2 3 4 5\nv 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\n");
  const TriangleMesh mesh = io::read_mesh(path);
  EXPECT_EQ(mesh.vertices.size(), 5u);
  const std::vector<glm::ivec3> fan = {{0, 1, 2}, {0, 2, 3}, {0, 3, 4}};
  EXPECT_EQ(mesh.triangles, fan);
}

TEST(MeshIo, BinaryStlRoundTripsAndWelds) {
  const fs::path dir = test_dir();
  for (const TriangleMesh& expected : {unit_cube(), rounded_to_float(icosphere(2))}) {
    // The second header starts with "solid", as some exporters write it: the size decides.
    for (const char* header : {"binary", "solid but binary"}) {
      SCOPED_TRACE(header);
      const fs::path path = dir / "mesh.stl";
      write_file(path, binary_stl(expected, header));
      const TriangleMesh mesh = io::read_mesh(path);
      expect_same_triangles(mesh, expected);
      EXPECT_EQ(mesh.vertices.size(), expected.vertices.size());  // welded back
      EXPECT_NO_THROW(check_closed(mesh, path.string()));
    }
  }
}

TEST(MeshIo, AsciiStlRoundTripsAndWelds) {
  const fs::path dir = test_dir();
  for (const TriangleMesh& expected : {unit_cube(), icosphere(2)}) {
    const fs::path path = dir / "mesh.STL";
    write_file(path, ascii_stl(expected));
    const TriangleMesh mesh = io::read_mesh(path);
    expect_same_triangles(mesh, expected);
    EXPECT_EQ(mesh.vertices.size(), expected.vertices.size());  // welded back
    EXPECT_NO_THROW(check_closed(mesh, path.string()));
  }
}

TEST(MeshIo, AsciiStlKeywordsIgnoreCaseAndSolidsMayRepeat) {
  const TriangleMesh cube = unit_cube();
  std::string text = ascii_stl(cube);
  // Split into two solids, upper-case the first, and write -0 for one 0: it must still weld.
  const std::size_t half = text.find("  facet", text.size() / 2);
  text = "SOLID first\n" + text.substr(text.find('\n') + 1, half - text.find('\n') - 1) + "ENDSOLID first\n" +
         "solid\n" + text.substr(half);
  text.replace(text.find("vertex 0 0 0"), 12, "VERTEX -0 0 0");
  const fs::path path = test_dir() / "two.stl";
  write_file(path, "\xEF\xBB\xBF" + text);  // a UTF-8 byte order mark is skipped
  const TriangleMesh mesh = io::read_mesh(path);
  expect_same_triangles(mesh, cube);
  EXPECT_EQ(mesh.vertices.size(), 8u);
}

// read_mesh(path) must fail with one line that starts with `prefix` and holds `phrase`.
void expect_rejected(const fs::path& path, const std::string& prefix, const std::string& phrase) {
  SCOPED_TRACE(path.string());
  const std::string message = input_error([&] { io::read_mesh(path); });
  EXPECT_THAT(message, StartsWith(prefix));
  EXPECT_THAT(message, HasSubstr(phrase));
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

struct BadText {
  std::string name, text;
  int line;  // 0: no line number
  std::string phrase;
};

TEST(MeshIo, MalformedTextNamesTheLine) {
  const std::string tri = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  const std::string facet = "facet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\n";
  const std::vector<BadText> cases = {
      {"a.obj", "v 1 2\n", 1, "has 2 values"},
      {"a.obj", "v 0 0 0\nv 1 nan 0\n", 2, "coordinate \"nan\" is not finite"},
      {"a.obj", "v 0 0 0\nv 1 -inf 0\n", 2, "is not finite"},
      {"a.obj", "v 0 0 0\n\nv 1 x 0\n", 3, "coordinate \"x\" is not a number"},
      {"a.obj", "v 0 0 0 1 1\n", 1, "has 5 values"},
      {"a.obj", "v 1e999 0 0\n", 1, "outside the range of a double"},
      {"a.obj", "v 1.5e 0 0\n", 1, "is not a number"},
      {"a.obj", "v 0 0 0 nan\n", 1, "weight \"nan\" is not finite"},
      {"a.obj", tri + "f 1 2 0\n", 4, "vertex index 0"},
      {"a.obj", tri + "f 1 2 3\nf 1 2 4\n", 5, "vertex index 4 is out of range (the file defines 3 vertices)"},
      {"a.obj", tri + "f 1 2 99999999999999999999\n", 4, "vertex index 99999999999999999999 is out of range"},
      {"a.obj", tri + "f 1 2 -99999999999999999999\n", 4, "vertex index -99999999999999999999 reaches before"},
      {"a.obj", tri + "f -1 -2 -4\n", 4, "vertex index -4 reaches before the first vertex (3 are defined so far)"},
      {"a.obj", tri + "f 1 2\n", 4, "a face needs at least 3 vertices, this one has 2"},
      {"a.obj", tri + "f\n", 4, "this one has 0"},
      {"a.obj", tri + "f 1/1/1/1 2 3\n", 4, "\"1/1/1/1\" is not i, i/t, i//n or i/t/n"},
      {"a.obj", tri + "f 1/x 2 3\n", 4, "\"1/x\" is not i"},
      {"a.obj", tri + "f 1/0 2 3\n", 4, "\"1/0\" is not i"},
      {"a.obj", tri + "f 1/ 2 3\n", 4, "\"1/\" is not i"},
      {"a.obj", tri + "f 1// 2 3\n", 4, "\"1//\" is not i"},
      {"a.obj", tri + "f /1 2 3\n", 4, "\"/1\" is not i"},
      {"a.obj", tri + "f 1.5 2 3\n", 4, "\"1.5\" is not i"},
      {"a.obj", tri + "xyz 1 2 3\n", 4, "unknown statement \"xyz\""},
      {"a.obj", tri + "V 1 2 3\n", 4, "unknown statement \"V\""},
      {"a.obj", tri + "cstype bspline\nsurf 0 1 0 1 1 2 3\n", 4, "free-form geometry (\"cstype\") is not supported"},
      {"a.obj", tri + "# only vertices\n", 0, "no triangles"},
      {"a.obj", "", 0, "no triangles"},
      {"a.stl", "solid x\n" + facet.substr(0, facet.find("vertex 0 1 0")) + "endloop\n", 6,
       "expected \"vertex\", got \"endloop\""},
      {"a.stl", "solid x\n" + facet + "facet normal 0 0 1\nouter loop\nvertex 0 nan 0\n", 11,
       "vertex coordinate \"nan\" is not finite"},
      {"a.stl", "solid x\nfacet normal 0 0\nouter loop\n", 3, "normal component \"outer\" is not a number"},
      {"a.stl", "solid x\n" + facet.substr(0, facet.find("endloop")) + "vertex 1 1 0\nendloop\n", 7,
       "a facet has exactly 3 vertices, this one has more"},
      {"a.stl", "solid x\n" + facet, 8, "the file ends inside a solid (no \"endsolid\")"},
      {"a.stl", "solid x\n" + facet.substr(0, facet.find("endfacet")), 7, "the file ends where \"endfacet\" should follow"},
      {"a.stl", "solid x\n" + facet + "endsolid x\ngarbage\n", 10, "expected \"solid\" or the end of the file"},
      {"a.stl", "solid x\n" + facet + "facet normal 0 0 1\nouter lop\n", 10, "expected \"loop\", got \"lop\""},
      {"a.stl", "solid x\n" + facet + "face\n", 9, "expected \"facet\" or \"endsolid\", got \"face\""},
      {"a.stl", "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 1e400\n", 4, "outside the range of a double"},
      {"a.stl", "solid\nendsolid\n", 0, "no triangles"},
  };
  const fs::path dir = test_dir();
  for (const BadText& c : cases) {
    SCOPED_TRACE(c.text);
    const fs::path path = dir / c.name;
    write_file(path, c.text);
    expect_rejected(path, c.line == 0 ? path.string() + ": " : path.string() + ":" + std::to_string(c.line) + ": ",
                    c.phrase);
  }
}

TEST(MeshIo, MalformedBinaryStlNamesTheFile) {
  const fs::path dir = test_dir();
  const std::string good = binary_stl(icosphere(0));  // 20 triangles: 84 + 1000 bytes
  const fs::path path = dir / "bad.stl";
  const std::string prefix = path.string() + ": ";

  write_file(path, good.substr(0, good.size() - 10));
  expect_rejected(path, prefix, "header says 20 triangles = 1084 bytes, the file holds 1074");
  write_file(path, binary_stl(icosphere(0), "solid truncated").substr(0, 1000));
  expect_rejected(path, prefix, "starts with \"solid\" but holds bytes that are not text");
  write_file(path, std::string(40, '\x01'));
  expect_rejected(path, prefix, "40 bytes are fewer than a binary STL header (84)");
  write_file(path, good.substr(0, 84 - 4) + std::string(4, '\0'));
  expect_rejected(path, prefix, "binary STL with no triangles");
  std::string nan = good;
  const float bad = std::numeric_limits<float>::quiet_NaN();
  std::memcpy(&nan[84 + 50 * 3 + 12 + 12 + 4], &bad, 4);  // triangle 4, vertex 2, y
  write_file(path, nan);
  expect_rejected(path, prefix, "triangle 4 of 20 (byte 262): vertex 2 has the non-finite coordinate");
}

TEST(MeshIo, OtherErrors) {
  const fs::path dir = test_dir();
  write_file(dir / "mesh.ply", "ply\n");
  expect_rejected(dir / "mesh.ply", (dir / "mesh.ply").string() + ": ", "unknown mesh file extension \".ply\"");
  write_file(dir / "mesh", "v 0 0 0\n");
  expect_rejected(dir / "mesh", (dir / "mesh").string() + ": ", "no file extension");
  expect_rejected(dir / "missing.obj", (dir / "missing.obj").string() + ": ", "not found");
  fs::create_directories(dir / "folder.stl");
  expect_rejected(dir / "folder.stl", (dir / "folder.stl").string() + ": ", "not a regular file");
}

TEST(MeshIo, SizesAreCheckedAgainstTheMemoryBudget) {
  const fs::path dir = test_dir();
  const TriangleMesh sphere = icosphere(2);  // 320 triangles
  write_file(dir / "a.stl", binary_stl(sphere));
  write_file(dir / "a.obj", obj_text(sphere));
  {
    const ScopedBudget budget(1000);
    expect_rejected(dir / "a.stl", (dir / "a.stl").string() + ": ", "memory budget");
    expect_rejected(dir / "a.obj", (dir / "a.obj").string() + ": ", "memory budget");
  }
  {
    // Room for the file but not for the welded corners.
    const ScopedBudget budget(20000);
    expect_rejected(dir / "a.stl", (dir / "a.stl").string() + ": ", "memory budget");
  }
  EXPECT_NO_THROW(io::read_mesh(dir / "a.stl"));
}

// ------------------------------------------------------------------------------------------
// check_closed

std::string closed_error(const TriangleMesh& mesh) {
  return input_error([&] { check_closed(mesh, "m.obj"); });
}

TEST(CheckClosed, AcceptsClosedMeshes) {
  EXPECT_NO_THROW(check_closed(unit_cube(), "cube"));
  EXPECT_NO_THROW(check_closed(icosphere(3), "sphere"));
  EXPECT_NO_THROW(check_closed(grid_box({-1, -0.5, 0.25}, {2, 1.5, 3.25}, 4), "box"));
}

TEST(CheckClosed, RejectsAnOpenMesh) {
  const std::string message = closed_error(unit_cube(1));  // no top face
  EXPECT_THAT(message, StartsWith("m.obj: the edge between vertices 4 and 5 (counting from 0; (0, 0, 1) and (1, 0, 1))"));
  EXPECT_THAT(message, HasSubstr("is used by 1 triangle, not 2"));
  EXPECT_THAT(message, HasSubstr("(4 edges are not used by exactly 2)"));
}

TEST(CheckClosed, RejectsANonManifoldEdge) {
  // Two tetrahedra sharing the edge 0-1: closed surfaces each, but 4 triangles meet at that edge.
  TriangleMesh mesh{{{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, -1, 0}, {0, 0, -1}},
                    {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}, {0, 4, 1}, {0, 1, 5}, {1, 4, 5}, {0, 5, 4}}};
  EXPECT_THAT(closed_error(mesh), HasSubstr("the edge between vertices 0 and 1 (counting from 0; (0, 0, 0) and (1, 0, 0)) "
                                            "is used by 4 triangles, not 2"));
}

TEST(CheckClosed, RejectsBadTriangles) {
  TriangleMesh mesh = unit_cube();
  mesh.triangles[3] = {2, 2, 5};
  EXPECT_THAT(closed_error(mesh), HasSubstr("m.obj: triangle 3 (vertices 2, 2, 5) repeats a vertex"));
  mesh = unit_cube();
  mesh.triangles[5] = {0, 8, 1};
  EXPECT_THAT(closed_error(mesh), HasSubstr("m.obj: triangle 5 refers to vertex 8, which does not exist"));
  mesh.triangles[5] = {0, -1, 1};
  EXPECT_THAT(closed_error(mesh), HasSubstr("refers to vertex -1"));
  // Collinear corners a, 4a, 2a (doubling is exact) whose differences round: the area test is exact.
  mesh = unit_cube();
  mesh.vertices.push_back({0.1, 0.2, 0.3});
  mesh.vertices.push_back({0.4, 0.8, 1.2});
  mesh.vertices.push_back({0.2, 0.4, 0.6});
  ASSERT_EQ(mesh.vertices[9], 4.0 * mesh.vertices[8]);
  ASSERT_EQ(mesh.vertices[10], 2.0 * mesh.vertices[8]);
  mesh.triangles.push_back({8, 9, 10});
  EXPECT_THAT(closed_error(mesh), HasSubstr("m.obj: triangle 12 (vertices 8, 9, 10: (0.1, 0.2, 0.3), "));
  EXPECT_THAT(closed_error(mesh), HasSubstr(") has zero area"));
  // Nearly collinear is not zero area (the edge check then rejects this mesh instead).
  mesh.vertices[10].x = std::nextafter(mesh.vertices[10].x, 1.0);
  EXPECT_THAT(closed_error(mesh), HasSubstr("not closed"));
  mesh = unit_cube();
  mesh.vertices[6].y = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(closed_error(mesh), HasSubstr("m.obj: vertex 6 (1, nan, 1) is not finite"));
  mesh = unit_cube();
  mesh.triangles.resize(3);
  EXPECT_EQ(closed_error(mesh), "m.obj: a closed mesh needs at least 4 triangles, this one has 3");
}

// ------------------------------------------------------------------------------------------
// Exact predicates

long long det2(glm::i64vec3 a, glm::i64vec3 b, glm::i64vec3 c) {
  return (a.x - c.x) * (b.y - c.y) - (a.y - c.y) * (b.x - c.x);
}

long long det3(glm::i64vec3 a, glm::i64vec3 b, glm::i64vec3 c, glm::i64vec3 d) {
  const glm::i64vec3 p = a - d, q = b - d, r = c - d;
  return p.x * (q.y * r.z - q.z * r.y) - p.y * (q.x * r.z - q.z * r.x) + p.z * (q.x * r.y - q.y * r.x);
}

int sign(long long v) { return v > 0 ? 1 : (v < 0 ? -1 : 0); }

TEST(ExactPredicates, SignsAreExactOverTheWholeDoubleRange) {
  // Small integers (so that ties are frequent), offset by 2^40 and scaled per axis by powers of
  // two from subnormal to near overflow: both keep every coordinate exact, and the sign of the
  // determinant is that of the small-integer one.
  std::mt19937_64 rng(1);
  std::uniform_int_distribution<int> small(-3, 3);
  const std::array<int, 10> exponents = {-1070, -1000, -700, -300, -40, 0, 40, 300, 700, 960};
  std::uniform_int_distribution<std::size_t> pick(0, exponents.size() - 1);
  int ties = 0;
  for (int iteration = 0; iteration < 20000; ++iteration) {
    std::array<glm::i64vec3, 4> p;
    for (auto& v : p) v = glm::i64vec3(small(rng), small(rng), small(rng));
    const glm::ivec3 e(exponents[pick(rng)], exponents[pick(rng)], exponents[pick(rng)]);
    const bool offset = iteration % 2 == 1;
    std::array<glm::dvec3, 4> q;
    for (int i = 0; i < 4; ++i) {
      for (int a = 0; a < 3; ++a) {
        const double value = static_cast<double>(p[static_cast<std::size_t>(i)][a]) + (offset ? 0x1p40 : 0.0);
        q[static_cast<std::size_t>(i)][a] = std::ldexp(value, e[a]);
      }
    }
    const int s2 = sign(det2(p[0], p[1], p[2])), s3 = sign(det3(p[0], p[1], p[2], p[3]));
    ties += s3 == 0;
    ASSERT_EQ(orientation_2d(glm::dvec2(q[0]), glm::dvec2(q[1]), glm::dvec2(q[2])), s2) << "iteration " << iteration;
    ASSERT_EQ(orientation_3d(q[0], q[1], q[2], q[3]), s3) << "iteration " << iteration;
  }
  EXPECT_GT(ties, 1000);  // the exact path was exercised
}

TEST(ExactPredicates, NearlyCollinearPointsGetTheExactSign) {
  // (0,0), (3,1), (x, fl(x/3)): the determinant is exactly 3 fl(x/3) - x, whose sign fma gives.
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> uniform(-1e3, 1e3);
  int zeros = 0;
  for (int i = 0; i < 20000; ++i) {
    double x = i % 3 == 0 ? 3.0 * std::round(uniform(rng)) : uniform(rng);  // x / 3 exact: collinear
    if (i % 2 == 0) x = std::ldexp(x, -900);                                  // the exact path
    const double y = x / 3;
    const double exact = std::fma(3.0, y, -x);
    const int expected = exact > 0 ? 1 : (exact < 0 ? -1 : 0);
    zeros += expected == 0;
    ASSERT_EQ(orientation_2d({0, 0}, {3, 1}, {x, y}), expected) << x;
    // Lifted into 3D: the plane through (0,0,0), (3,1,0), (0,0,1) holds (x, y, z) iff the 2D points are collinear.
    ASSERT_EQ(orientation_3d({0, 0, 0}, {3, 1, 0}, {0, 0, 1}, {x, y, 0.7}), expected) << x;
  }
  EXPECT_GT(zeros, 100);
}

// ------------------------------------------------------------------------------------------
// InsideTest

// Inside the box as the perturbation rule defines it on the boundary (triangle_mesh.h).
bool in_box(const glm::dvec3& p, const glm::dvec3& lo, const glm::dvec3& hi) {
  return lo.x < p.x && p.x <= hi.x && lo.y <= p.y && p.y < hi.y && lo.z <= p.z && p.z < hi.z;
}

TEST(InsideTest, CubeCenterWhoseRayMeetsAFaceDiagonal) {
  // The +x face is split along its diagonal through (y, z) = (0.5, 0.5): the ray from the center
  // passes exactly through that edge, shared by two triangles, and must count once.
  const InsideTest test(unit_cube());
  EXPECT_TRUE(test.inside({0.5, 0.5, 0.5}));
  EXPECT_TRUE(test.inside({0.5, 0.25, 0.25}));
  EXPECT_TRUE(test.inside({0.5, 0.75, 0.75}));
  EXPECT_FALSE(test.inside({1.5, 0.5, 0.5}));
  EXPECT_FALSE(test.inside({-0.5, 0.5, 0.5}));
  EXPECT_EQ(test.lo(), kCubeLo);
  EXPECT_EQ(test.hi(), kCubeHi);
}

// Points whose coordinates are each a grid value, a midpoint between grid values, just off the
// box, or random: rays through vertices, along edges and in face planes.
std::vector<glm::dvec3> probe_points(glm::dvec3 lo, glm::dvec3 hi, int n, std::size_t count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> kind(0, 4), step(-1, n + 1);
  std::uniform_real_distribution<double> unit(-0.25, 1.25);
  std::vector<glm::dvec3> points;
  for (std::size_t i = 0; i < count; ++i) {
    glm::dvec3 p;
    for (int a = 0; a < 3; ++a) {
      const double size = hi[a] - lo[a];
      switch (kind(rng)) {
        case 0: case 1: p[a] = lo[a] + size * step(rng) / n; break;             // on a grid plane
        case 2: p[a] = lo[a] + size * (step(rng) + 0.5) / n; break;             // between planes
        case 3: p[a] = std::nextafter(lo[a] + size * step(rng) / n, 0.0); break;  // a hair off one
        default: p[a] = lo[a] + size * unit(rng);
      }
    }
    points.push_back(p);
  }
  return points;
}

TEST(InsideTest, BoxesMatchTheAnalyticAnswerOnTiesToo) {
  struct Case {
    glm::dvec3 lo, hi;
    int n;
  };
  for (const Case& c : {Case{{0, 0, 0}, {1, 1, 1}, 1}, Case{{-1, -0.5, 0.25}, {2, 1.5, 3.25}, 4},
                        Case{{-3, 10, -0.125}, {-2.5, 12, 0.125}, 7}, Case{{0.1, 0.2, 0.3}, {0.7, 0.9, 1.3}, 3}}) {
    const TriangleMesh mesh = grid_box(c.lo, c.hi, c.n);
    ASSERT_NO_THROW(check_closed(mesh, "box"));
    const InsideTest test(mesh);
    // The grid values of the n = 3 box are not all representable: the truth uses the mesh's own.
    const glm::dvec3 lo = test.lo(), hi = test.hi();
    int inside = 0;
    for (const glm::dvec3& p : probe_points(c.lo, c.hi, c.n, 20000, 3)) {
      const bool expected = in_box(p, lo, hi);
      inside += expected;
      ASSERT_EQ(test.inside(p), expected) << "box " << c.n << ": (" << text_of(p.x) << ", " << text_of(p.y) << ", "
                                          << text_of(p.z) << ")";
    }
    EXPECT_GT(inside, 500);
  }
}

// The surface of a random union of cells of a 4x4x4 grid whose planes are at non-dyadic,
// unevenly spaced coordinates, each square split along a random diagonal. Its edges are used by 2
// or 4 triangles, which the parity argument allows. The truth for any point, on the surface or
// not, is the cell holding p + (-h, h^2, h^4): along x the last plane below x, along y and z the
// last plane at or below.
TEST(InsideTest, PolycubesMatchTheirCellsOnEveryTie) {
  constexpr int n = 4;
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int inside = 0, checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    std::array<std::array<double, n + 1>, 3> planes;
    for (auto& axis : planes) {
      const double origin = unit(rng) * 10 - 5, step = 0.1 + unit(rng) / 3;
      for (int k = 0; k <= n; ++k) axis[static_cast<std::size_t>(k)] = origin + k * step + (k % 2) * step / 7;
    }
    std::array<bool, n * n * n> cells;
    for (bool& c : cells) c = unit(rng) < 0.5;
    auto occupied = [&](glm::ivec3 c) {
      return glm::all(glm::greaterThanEqual(c, glm::ivec3(0))) && glm::all(glm::lessThan(c, glm::ivec3(n))) &&
             cells[static_cast<std::size_t>((c.z * n + c.y) * n + c.x)];
    };
    TriangleMesh mesh;
    std::map<std::tuple<int, int, int>, int> index;
    auto vertex = [&](glm::ivec3 g) {
      const auto [it, added] = index.emplace(std::make_tuple(g.x, g.y, g.z), static_cast<int>(mesh.vertices.size()));
      if (added) {
        mesh.vertices.emplace_back(planes[0][static_cast<std::size_t>(g.x)], planes[1][static_cast<std::size_t>(g.y)],
                                   planes[2][static_cast<std::size_t>(g.z)]);
      }
      return it->second;
    };
    for (int a = 0; a < 3; ++a) {
      const int u = (a + 1) % 3, v = (a + 2) % 3;
      for (int c = -1; c < n; ++c) {  // the face between cells c and c + 1 along a
        for (int i = 0; i < n; ++i) {
          for (int j = 0; j < n; ++j) {
            glm::ivec3 below(0);
            below[a] = c;
            below[u] = i;
            below[v] = j;
            glm::ivec3 above = below;
            above[a] = c + 1;
            if (occupied(below) == occupied(above)) continue;
            auto corner = [&](int du, int dv) {
              glm::ivec3 g = above;
              g[u] += du;
              g[v] += dv;
              return vertex(g);
            };
            const int p00 = corner(0, 0), p10 = corner(1, 0), p11 = corner(1, 1), p01 = corner(0, 1);
            if (unit(rng) < 0.5) {
              mesh.triangles.emplace_back(p00, p10, p11);
              mesh.triangles.emplace_back(p00, p11, p01);
            } else {
              mesh.triangles.emplace_back(p00, p10, p01);
              mesh.triangles.emplace_back(p10, p11, p01);
            }
          }
        }
      }
    }
    if (mesh.triangles.empty()) continue;
    const InsideTest test(mesh);
    std::uniform_int_distribution<int> kind(0, 3), plane(0, n);
    for (int q = 0; q < 5000; ++q) {
      glm::dvec3 p;
      for (int a = 0; a < 3; ++a) {
        const auto& axis = planes[static_cast<std::size_t>(a)];
        const double at = axis[static_cast<std::size_t>(plane(rng))];
        switch (kind(rng)) {
          case 0: case 1: p[a] = at; break;
          case 2: p[a] = std::nextafter(at, unit(rng) < 0.5 ? -1e9 : 1e9); break;
          default: p[a] = axis[0] + (axis[n] - axis[0]) * (unit(rng) * 1.2 - 0.1);
        }
      }
      glm::ivec3 cell(-1);
      for (std::size_t k = 0; k <= n; ++k) {
        cell.x += planes[0][k] < p.x;
        cell.y += planes[1][k] <= p.y;
        cell.z += planes[2][k] <= p.z;
      }
      const bool expected = occupied(cell);
      inside += expected;
      ++checked;
      ASSERT_EQ(test.inside(p), expected) << "trial " << trial << ": (" << text_of(p.x) << ", " << text_of(p.y) << ", "
                                          << text_of(p.z) << ")";
    }
  }
  EXPECT_GT(inside, checked / 10);
}

TEST(InsideTest, IcosphereMatchesTheAnalyticAnswer) {
  const TriangleMesh sphere = icosphere(3);  // 1280 triangles
  ASSERT_NO_THROW(check_closed(sphere, "sphere"));
  // Inscribed radius: the smallest distance from the center to a face plane.
  double inscribed = 1.0, circumscribed = 0.0;
  for (const glm::ivec3& t : sphere.triangles) {
    const glm::dvec3 a = sphere.vertices[static_cast<std::size_t>(t[0])], b = sphere.vertices[static_cast<std::size_t>(t[1])],
                     c = sphere.vertices[static_cast<std::size_t>(t[2])];
    inscribed = std::min(inscribed, std::abs(glm::dot(glm::normalize(glm::cross(b - a, c - a)), a)));
  }
  for (const glm::dvec3& v : sphere.vertices) circumscribed = std::max(circumscribed, glm::length(v));
  ASSERT_GT(inscribed, 0.98);
  // 1e-9: far above the rounding of the radii computed here (~1e-15), far below the gap.
  const double r_in = inscribed - 1e-9, r_out = circumscribed + 1e-9;
  const InsideTest test(sphere);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> coordinate(-1.2, 1.2);
  std::uniform_int_distribution<std::size_t> vertex(0, sphere.vertices.size() - 1);
  int checked = 0;
  for (int i = 0; i < 100000; ++i) {
    glm::dvec3 p(coordinate(rng), coordinate(rng), coordinate(rng));
    if (i % 2 == 1) {
      // A ray exactly through a vertex (y, z equal to the vertex's), or along a coordinate plane.
      const glm::dvec3 v = sphere.vertices[vertex(rng)];
      if (i % 4 == 1) p = glm::dvec3(p.x, v.y, v.z);
      else p = glm::dvec3(p.x, i % 8 == 3 ? 0.0 : p.y, 0.0);
    }
    const double r = glm::length(p);
    if (r < r_in) {
      ASSERT_TRUE(test.inside(p)) << text_of(p.x) << " " << text_of(p.y) << " " << text_of(p.z);
    } else if (r > r_out) {
      ASSERT_FALSE(test.inside(p)) << text_of(p.x) << " " << text_of(p.y) << " " << text_of(p.z);
    } else {
      continue;
    }
    ++checked;
  }
  EXPECT_GT(checked, 90000);
}

TEST(InsideTest, WindingVertexOrderAndThreadsDoNotMatter) {
  const TriangleMesh sphere = icosphere(2);
  TriangleMesh flipped = sphere;
  for (glm::ivec3& t : flipped.triangles) t = glm::ivec3(t[0], t[2], t[1]);
  const InsideTest test(sphere), test_flipped(flipped);
  const std::vector<glm::dvec3> points = probe_points({-1, -1, -1}, {1, 1, 1}, 8, 40000, 5);
  std::vector<char> serial(points.size()), threaded(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    serial[i] = test.inside(points[i]);
    ASSERT_EQ(test_flipped.inside(points[i]), serial[i] != 0);
  }
  std::vector<std::thread> threads;
  for (std::size_t k = 0; k < 4; ++k) {
    threads.emplace_back([&, k] {
      for (std::size_t i = k; i < points.size(); i += 4) threaded[i] = test.inside(points[i]);
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(threaded, serial);
}

TEST(InsideTest, FalseForNaNAndFarPoints) {
  const InsideTest test(icosphere(1));
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(test.inside({nan, 0, 0}));
  EXPECT_FALSE(test.inside({0, nan, 0}));
  EXPECT_FALSE(test.inside({0, 0, nan}));
  EXPECT_FALSE(test.inside({inf, 0, 0}));
  EXPECT_FALSE(test.inside({-inf, 0, 0}));
  EXPECT_FALSE(test.inside({1e300, 0, 0}));
  EXPECT_TRUE(test.inside({0, 0, 0}));
  EXPECT_TRUE(test.inside({1e-300, -1e-310, 0}));
}

TEST(InsideTest, BinsAreCheckedAgainstTheMemoryBudget) {
  const TriangleMesh sphere = icosphere(3);
  const ScopedBudget budget(10000);
  EXPECT_THAT(input_error([&] { InsideTest test(sphere); }), HasSubstr("inside test"));
}

// The stencil pass counts front and back faces, so the box and sphere tessellations must be closed
// and wound outward: their signed volume (divergence theorem) is positive and, for the sphere,
// below the true volume by the chord error only (vertices lie on the sphere).
TEST(ClipGeometry, TessellationsAreClosedAndOutward) {
  auto signed_volume = [](const TriangleMesh& m) {
    double v = 0.0;
    for (const glm::ivec3& t : m.triangles)
      v += glm::dot(m.vertices[t.x], glm::cross(m.vertices[t.y], m.vertices[t.z])) / 6.0;
    return v;
  };
  ClipGeometry box;
  box.lo = {-1.0, -2.0, 0.5};
  box.hi = {1.0, 0.0, 1.5};
  const TriangleMesh b = box.triangles();
  EXPECT_NO_THROW(check_closed(b, "box"));
  EXPECT_NEAR(signed_volume(b), 4.0, 1e-12);
  ClipGeometry sphere;
  sphere.shape = ClipGeometry::Shape::kSphere;
  sphere.center = {0.5, -0.25, 2.0};
  sphere.radius = 0.75;
  sphere.segments = 64;
  const TriangleMesh s = sphere.triangles();
  EXPECT_NO_THROW(check_closed(s, "sphere"));
  const double exact = 4.0 / 3.0 * std::numbers::pi * std::pow(sphere.radius, 3.0);
  // A 64 x 32 UV sphere holds 99.6 % of the ball (measured 0.99599); 99 % still catches a wrong
  // winding (negative) or a missing band of triangles.
  EXPECT_GT(signed_volume(s), 0.99 * exact);
  EXPECT_LT(signed_volume(s), exact);
  EXPECT_TRUE(sphere.inside(sphere.center + glm::dvec3(0.0, 0.0, 0.75)));
  EXPECT_FALSE(sphere.inside(sphere.center + glm::dvec3(0.0, 0.0, 0.7501)));
  EXPECT_TRUE(box.inside({1.0, 0.0, 1.5}));
  EXPECT_FALSE(box.inside({1.0, 0.0, 1.5000001}));
}

}  // namespace
}  // namespace hvr
