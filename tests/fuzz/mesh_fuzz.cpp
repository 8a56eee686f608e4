// Fuzz target for the mesh readers and what a clip mesh goes through next: the input is the
// whole file, read as .stl when its first byte is 's', 'S' or not text (binary), else as .obj;
// a mesh that reads is checked for closedness and, if closed, queried by an InsideTest.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <vector>

#include "core/io/mesh_io.h"
#include "core/triangle_mesh.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

// The same crossing parity and tie rule as InsideTest (core/triangle_mesh.h), over every
// triangle: no box, no bins, no shortcuts. The oracle for InsideTest's acceleration.
bool brute_force_inside(const hvr::TriangleMesh& mesh, const glm::dvec3& p) {
  const glm::dvec2 q(p.y, p.z);
  auto side = [&](const glm::dvec2& u, const glm::dvec2& v) {
    const int s = hvr::orientation_2d(u, v, q);
    if (s != 0) return s;
    if (u[1] != v[1]) return u[1] > v[1] ? 1 : -1;
    return v[0] > u[0] ? 1 : (v[0] < u[0] ? -1 : 0);
  };
  bool in = false;
  for (const glm::ivec3& tri : mesh.triangles) {
    const glm::dvec3 a = mesh.vertices[static_cast<std::size_t>(tri[0])], b = mesh.vertices[static_cast<std::size_t>(tri[1])],
                     c = mesh.vertices[static_cast<std::size_t>(tri[2])];
    const glm::dvec2 a2(a.y, a.z), b2(b.y, b.z), c2(c.y, c.z);
    const int s = hvr::orientation_2d(a2, b2, c2);
    if (s == 0 || side(a2, b2) != s || side(b2, c2) != s || side(c2, a2) != s) continue;
    const int o = hvr::orientation_3d(a, b, c, p);
    if (o == 0 || o == s) in = !in;
  }
  return in;
}

// Points where ties are likely (vertices, edge midpoints, rays through vertices, the box's
// corners and center): InsideTest must agree with the brute force.
void query(const hvr::TriangleMesh& mesh) {
  const hvr::InsideTest test(mesh);
  const glm::dvec3 lo = test.lo(), hi = test.hi();
  HVR_CHECK(!test.inside(glm::dvec3(std::nan(""), 0.0, 0.0)));
  const glm::dvec3 center = lo * 0.5 + hi * 0.5;
  std::vector<glm::dvec3> points = {lo, hi, center, {lo.x, center.y, center.z}, {hi.x, center.y, center.z}};
  const std::size_t n = std::min<std::size_t>(mesh.triangles.size(), 16);
  for (std::size_t t = 0; t < n; ++t) {
    const glm::ivec3 tri = mesh.triangles[t];
    const glm::dvec3 a = mesh.vertices[static_cast<std::size_t>(tri[0])], b = mesh.vertices[static_cast<std::size_t>(tri[1])];
    points.insert(points.end(), {a, a * 0.5 + b * 0.5, {center.x, a.y, a.z}, {lo.x, a.y, b.z}});
  }
  for (const glm::dvec3& p : points) HVR_CHECK_EQ(test.inside(p), brute_force_inside(mesh, p));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hvr::fuzz::limit_memory();
  const int first = size == 0 ? 0 : data[0];
  const bool stl = first == 's' || first == 'S' || (size > 0 && !std::isprint(first) && !std::isspace(first));
  const auto path = hvr::fuzz::write(stl ? "input.stl" : "input.obj", data, size);
  return hvr::fuzz::expect_input_errors_only([&] {
    const hvr::TriangleMesh mesh = hvr::io::read_mesh(path);
    hvr::check_closed(mesh, path.string());
    query(mesh);
  });
}
