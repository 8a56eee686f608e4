// No NaN out of the mesh methods: random jittered meshes with injected slivers, zero-volume and
// inverted cells and repeated vertices (HARD-CASES 14), random transfer functions, modes and
// cameras, through tet-raycast, tet-slice and tet-iso. Each either renders an image whose every
// channel is finite and in [0, 1], or refuses the scene with an InputError. Nothing else may happen.
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "core/tet_mesh.h"
#include "gl/errors.h"
#include "gl/slice3d_renderer.h"
#include "raycast/structured_raycaster.h"
#include "sweep/sweep_renderer.h"
#include "voxellist/shear_warp.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

// A jittered n^3 lattice on [-1, 1]^3, each cube split into tetrahedra, values from a smooth
// field, plus cells no mesher should emit: a sliver, a flat cell (volume exactly 0), a cell with a
// repeated vertex, and cells with inverted orientation.
TetMesh random_mesh(std::mt19937& rng, TetMeshReport& report) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const int n = 2 + static_cast<int>(rng() % 5u);
  const double h = 2.0 / (n - 1), jitter = 0.3 * h * unit(rng);
  TetMesh mesh;
  mesh.name = "random";
  auto at = [&](int i, int j, int k) { return static_cast<std::uint32_t>((k * n + j) * n + i); };
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        glm::dvec3 p(-1.0 + i * h, -1.0 + j * h, -1.0 + k * h);
        // Interior points move; the boundary stays on the box so the hull remains convex.
        for (int a = 0; a < 3; ++a) {
          const int idx = a == 0 ? i : a == 1 ? j : k;
          if (idx > 0 && idx < n - 1) p[a] += jitter * (unit(rng) - 0.5);
        }
        mesh.points.push_back(p);
        mesh.values.push_back(std::sin(3.0 * p.x) * std::cos(2.0 * p.y) + p.z);
      }
  for (int k = 0; k + 1 < n; ++k)
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i) {
        const std::uint32_t v[8] = {at(i, j, k),         at(i + 1, j, k),         at(i + 1, j + 1, k),
                                    at(i, j + 1, k),     at(i, j, k + 1),         at(i + 1, j, k + 1),
                                    at(i + 1, j + 1, k + 1), at(i, j + 1, k + 1)};
        append_cell(mesh, CellShape::kHexahedron, v, "random");
      }
  const std::size_t good = mesh.tets.size();
  // Inverted: swap two vertices of a few cells.
  for (std::size_t c = 0; c < good; c += 1 + rng() % 7u) std::swap(mesh.tets[c][2], mesh.tets[c][3]);
  // Two cells are each split into four around a point on one face lifted by eps into the cell: a
  // sliver of volume ~1e-9 h^3 (kept: a valid, ill-conditioned cell) and, with eps = 0, a flat
  // cell (removed) beside three cells that meet the old neighbour's face in a T; plus a cell with
  // a repeated vertex (removed). The other cells of each split still fill the original exactly.
  for (double eps : {1e-9 * h, 0.0}) {
    const std::size_t c = rng() % good;
    const auto t = mesh.tets[c];
    const glm::dvec3 a = mesh.points[t[0]], b = mesh.points[t[1]], cc = mesh.points[t[2]], d = mesh.points[t[3]];
    const glm::dvec3 centre = (a + b + cc) / 3.0;
    mesh.points.push_back(centre + eps * glm::normalize(d - centre));
    mesh.values.push_back((mesh.values[t[0]] + mesh.values[t[1]] + mesh.values[t[2]]) / 3.0);
    const auto q = static_cast<std::uint32_t>(mesh.points.size() - 1);
    mesh.tets[c] = {t[0], t[1], t[2], q};
    mesh.tets.push_back({t[0], t[1], q, t[3]});
    mesh.tets.push_back({t[1], t[2], q, t[3]});
    mesh.tets.push_back({t[2], t[0], q, t[3]});
  }
  mesh.tets.push_back({mesh.tets[0][0], mesh.tets[0][0], mesh.tets[0][1], mesh.tets[0][2]});
  report = clean(mesh, "random");
  return mesh;
}

nlohmann::json random_view(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto pick = [&](int n) { return static_cast<int>(rng() % static_cast<unsigned>(n)); };
  nlohmann::json camera = {{"projection", pick(2) == 0 ? "orthographic" : "perspective"},
                           {"azimuth", pick(4) == 0 ? 90.0 * pick(4) : unit(rng) * 720.0 - 360.0},
                           {"elevation", pick(5) == 0 ? (pick(2) == 0 ? 90.0 : -90.0) : unit(rng) * 180.0 - 90.0},
                           {"roll", unit(rng) * 360.0},
                           {"zoom", std::exp(unit(rng) * 3.0 - 1.5)},
                           {"fov_y", 1.0 + unit(rng) * 120.0}};
  if (pick(6) == 0) camera["eye"] = {0.1, -0.2, 0.3};  // inside the mesh
  return camera;
}

TEST(RandomMeshes, EveryMeshMethodGivesFinitePixelsInRangeOrAnInputError) {
  raycast::register_methods();
  const bool gl_available = test::context_missing("auto").empty();
  if (gl_available) gl::register_methods();
  std::mt19937 rng(20261215);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int rendered = 0, refused = 0;
  std::size_t degenerate = 0, inverted = 0;
  for (int i = 0; i < 24; ++i) {
    TetMeshReport report;
    TetMesh mesh = random_mesh(rng, report);
    degenerate += report.degenerate_removed;
    inverted += report.inverted_reoriented;
    const char* modes[] = {"dvr", "mip", "iso"};
    nlohmann::json points = nlohmann::json::array();
    const int n = 2 + static_cast<int>(rng() % 4u);
    for (int p = 0; p < n; ++p) {
      const int kind = static_cast<int>(rng() % 4u);
      points.push_back({static_cast<double>(p) / (n - 1), unit(rng), unit(rng), unit(rng),
                        kind == 0 ? 0.0 : kind == 1 ? 1.0 : unit(rng)});
    }
    nlohmann::json doc = {{"mesh", {{"phantom", "structured"}, {"size", 2}}},
                          {"mode", modes[rng() % 3u]},
                          {"iso", {{"value", rng() % 4u == 0 ? 0.0 : unit(rng)}}},
                          {"transfer_function", {{"points", points}}},
                          {"camera", random_view(rng)},
                          {"image", {{"width", 1 + static_cast<int>(rng() % 24u)}, {"height", 1 + static_cast<int>(rng() % 24u)}}}};
    if (rng() % 2u == 0) doc["shading"] = {{"model", "phong"}};
    Scene scene;
    try {
      scene = parse_scene(doc, "<random>", ".");
    } catch (const InputError&) {
      continue;  // a camera that cannot be placed (eye on the target, say): refused at parse time
    }
    // The random mesh replaces the 2^3 placeholder phantom; its window is its own value range.
    const ValueRange range = value_range(mesh);
    scene.window = ValueWindow{range.min, range.max};
    scene.mesh = std::make_shared<TetMesh>(std::move(mesh));
    scene.analytic = nullptr;
    for (const char* method : {"tet-raycast", "tet-slice", "tet-iso"}) {
      if (std::string(method) != "tet-raycast" && !gl_available) continue;
      const std::string where = std::string(method) + " on mesh " + std::to_string(i) + ": " + doc.dump();
      try {
        auto r = make_renderer(method, MethodOptions{});
        r->prepare(scene);
        FrameStats stats;
        const Image image = r->render(scene.view(), stats);
        ASSERT_EQ(image.width(), scene.width) << where;
        bool ok = true;
        for (const glm::vec4& p : image.pixels())
          for (int c = 0; c < 4; ++c) ok = ok && std::isfinite(p[c]) && p[c] >= 0.0f && p[c] <= 1.0f + 1e-5f;
        EXPECT_TRUE(ok) << where;
        ++rendered;
      } catch (const InputError&) {
        ++refused;
      }
    }
  }
  // Every mesh carried a flat cell and a repeated-vertex one, and some inverted ones.
  EXPECT_GE(degenerate, 24u * 2u);
  EXPECT_GT(inverted, 24u);
  // Not vacuous: tet-slice refuses iso and tet-iso refuses dvr and mip, so about half the pairs
  // with GL render; without GL only tet-raycast runs and renders everything.
  EXPECT_GE(rendered, refused) << rendered << " rendered, " << refused << " refused";
}

// Called directly (not through the app, which checks first), every volume method refuses a mesh
// scene in prepare with the InputError, and no mesh method takes a volume scene.
TEST(RandomMeshes, EachKindOfMethodRefusesTheOtherKindOfScene) {
  raycast::register_methods();
  voxellist::register_methods();
  const bool gl_available = test::context_missing("auto").empty();
  if (gl_available) {
    gl::register_methods();
    sweep::register_methods();
  }
  const Scene mesh = parse_scene(nlohmann::json::parse(R"({"mesh": {"phantom": "structured", "size": 3}})"), "m.json", ".");
  const Scene volume = parse_scene(nlohmann::json::parse(R"({"volume": {"phantom": "blob", "size": 9}})"), "v.json", ".");
  int checked = 0;
  for (const std::string& method : registered_methods()) {
    std::unique_ptr<Renderer> r;
    try {
      r = make_renderer(method, MethodOptions{});
    } catch (const gl::GlError&) {
      if (!gl_available) continue;  // registered by another test of this binary; no context here
      throw;
    }
    const bool meshes = method_renders_meshes(method);
    try {
      r->prepare(meshes ? volume : mesh);
      ADD_FAILURE() << method << " accepted the wrong kind of scene";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(meshes ? "renders tetrahedral meshes" : "renders volumes"), std::string::npos)
          << method << ": " << e.what();
    }
    ++checked;
  }
  EXPECT_GE(checked, gl_available ? 10 : 3);
}

}  // namespace
}  // namespace hvr
