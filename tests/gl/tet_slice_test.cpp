// tet-slice against the closed-form integral of a homogeneous cube and against the exact
// reference tet-raycast on the mesh phantoms; its cell lists against the naive path (bit for
// bit), thread counts, precisions, MIP, statistics and refusals.
#include <algorithm>
#include <array>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/metrics.h"
#include "gl/tet_slice_renderer.h"
#include "tests/support/expect.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;
using test::split_error;
using test::Split;

// A (n-1)^3 grid of cubes on [-1, 1]^3, each split into 6 tetrahedra around its main diagonal
// (the same diagonal in every cube, so faces conform), values field(x).
template <class Field>
TetMesh grid_mesh(int n, Field field) {
  TetMesh m;
  m.name = "grid";
  const double h = 2.0 / (n - 1);
  auto id = [n](int i, int j, int k) { return static_cast<std::uint32_t>((k * n + j) * n + i); };
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const glm::dvec3 p(-1.0 + i * h, -1.0 + j * h, -1.0 + k * h);
        m.points.push_back(p);
        m.values.push_back(field(p));
      }
  const int axes[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k + 1 < n; ++k)
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i)
        for (const auto& order : axes) {
          glm::ivec3 c(i, j, k);
          std::array<std::uint32_t, 4> t{};
          t[0] = id(c.x, c.y, c.z);
          for (int s = 0; s < 3; ++s) {
            c[order[s]] += 1;
            t[s + 1] = id(c.x, c.y, c.z);
          }
          m.tets.push_back(t);
        }
  clean(m, "grid");
  return m;
}

// A scene around an in-memory mesh: window [lo, hi], the reference length of core/scene.cpp (a
// cube of six mean cells: the grid spacing here).
Scene own_mesh_scene(TetMesh mesh, double lo, double hi, int image, const TransferFunction& tf) {
  Scene s;
  s.file = "<test>";
  s.window = ValueWindow{lo, hi};
  double total = 0.0;
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) total += std::abs(signed_volume(mesh, c));
  s.reference_length = std::cbrt(6.0 * total / static_cast<double>(mesh.tets.size()));
  s.mesh = std::make_shared<TetMesh>(std::move(mesh));
  s.volume_name = "grid";
  s.width = image;
  s.height = image;
  s.transfer_function = tf;
  return s;
}

// A mesh phantom with the demo transfer function (transparent below s = 0.3, opacity up to 0.5
// per reference length).
Scene phantom_mesh_scene(const nlohmann::json& mesh, int image, double azimuth, double elevation, bool perspective,
                         const nlohmann::json& extra = nlohmann::json::object()) {
  nlohmann::json doc = default_scene_json();
  doc.erase("volume");
  doc["mesh"] = mesh;
  doc["image"] = {{"width", image}, {"height", image}};
  doc["camera"] = {{"azimuth", azimuth}, {"elevation", elevation}, {"projection", perspective ? "perspective" : "orthographic"}};
  for (auto it = extra.begin(); it != extra.end(); ++it) doc[it.key()] = it.value();
  return parse_scene(doc, "<test>", ".");
}

Image render_slices(const Scene& scene, const nlohmann::json& options, FrameStats* stats_out = nullptr, int threads = 0) {
  gl::register_methods();
  MethodOptions mo;
  mo.json = options;
  mo.threads = threads;
  auto r = make_renderer("tet-slice", mo);
  r->prepare(scene);
  FrameStats stats;
  Image image = r->render(scene.view(), stats);
  if (stats_out) *stats_out = stats;
  return image;
}

// The exact integral through a homogeneous cube [-1, 1]^3: opacity 1 - (1 - a)^(L / ref) over
// each pixel ray's chord L, colour rgb times it.
Image homogeneous_cube(const Scene& scene, const glm::vec4& straight) {
  const View view = scene.view();
  Image out(view.width, view.height, scene.background);
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      double t0 = -1e300, t1 = 1e300;
      for (int a = 0; a < 3; ++a) {
        if (std::abs(ray.direction[a]) < 1e-15) {
          if (std::abs(ray.origin[a]) > 1.0) t1 = -1e300;
          continue;
        }
        double u = (-1.0 - ray.origin[a]) / ray.direction[a], v = (1.0 - ray.origin[a]) / ray.direction[a];
        if (u > v) std::swap(u, v);
        t0 = std::max(t0, u);
        t1 = std::min(t1, v);
      }
      if (t1 <= t0) continue;
      const double alpha = 1.0 - std::pow(1.0 - straight.a, (t1 - t0) / scene.reference_length);
      const glm::vec4 c(glm::vec3(straight) * float(alpha), float(alpha));
      out.at(x, y) = c + (1.0f - c.a) * scene.background;
    }
  return out;
}

struct ViewCase {
  double azimuth, elevation;
  bool perspective;
};
constexpr ViewCase kViews[] = {{0.0, 0.0, false}, {30.0, 20.0, false}, {30.0, 20.0, true}};

std::string describe(const std::string& what, const ViewCase& v) {
  return what + " at " + std::to_string(int(v.azimuth)) + "/" + std::to_string(int(v.elevation)) +
         (v.perspective ? " perspective" : " orthographic");
}

void set_view(Scene& scene, const ViewCase& v) {
  scene.camera.azimuth_deg = v.azimuth;
  scene.camera.elevation_deg = v.elevation;
  scene.camera.projection = v.perspective ? Projection::kPerspective : Projection::kOrthographic;
}

// ---- exactness on a homogeneous medium ----

// Constant colour and opacity: each chord's samples stand for lengths that add up to the chord
// exactly (the lattice rule at both ends, one sample for chords too short for a slice), so the
// image is the closed form up to float rounding, silhouette included. Measured, step 0.25,
// 96^2: interior max 0.00015 / 0.00024 / 0.0048 LSB (axis, oblique, perspective: its per-pixel
// 1/cos in float), RMSE <= 0.00012 LSB. Gates: interior max 0.05 LSB, RMSE 0.01 LSB. With
// chord_ends "slices" (every sample one step, as slice3d) the oblique view is off by up to a
// slice's opacity where a chord ends between slices: measured interior max 6.3 LSB; gate > 3 LSB
// (so the test sees what the chord ends buy).
TEST(TetSlice, HomogeneousCubeIsIntegratedExactly) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const TransferFunction tf({{0.0, {0.2, 0.6, 1.0, 0.1}}, {1.0, {0.2, 0.6, 1.0, 0.1}}});
  Scene scene = own_mesh_scene(grid_mesh(9, [](glm::dvec3) { return 0.5; }), 0.0, 1.0, 96, tf);
  for (const ViewCase& v : kViews) {
    set_view(scene, v);
    const Image expected = homogeneous_cube(scene, {0.2f, 0.6f, 1.0f, 0.1f});
    const Image actual = render_slices(scene, {{"step", 0.25}});
    EXPECT_EQ(actual.non_finite_count(), 0u);
    const Split e = split_error(actual, expected);
    EXPECT_LE(e.interior_max_lsb, 0.05) << describe("homogeneous", v);
    EXPECT_LE(e.rmse_lsb, 0.01) << describe("homogeneous", v);
    if (v.azimuth != 0.0 && !v.perspective) {
      const Image plain = render_slices(scene, {{"step", 0.25}, {"chord_ends", "slices"}});
      EXPECT_GT(split_error(plain, expected).interior_max_lsb, 3.0) << describe("homogeneous, chord_ends slices", v);
    }
  }
}

// ---- against tet-raycast on the phantoms ----

struct MeshCase {
  const char* label;
  nlohmann::json mesh;
  // Gates at steps 0.5 and 0.25: RMSE and interior max, LSB.
  double rmse_half, max_half, rmse_quarter, max_quarter;
};

// Measured (96^2, the demo transfer function, views axis / oblique / oblique perspective, worst
// of the three), step 0.5 -> 0.25:
//   structured split 6   RMSE 0.31 -> 0.086, interior max 5.1 -> 1.5
//   structured split 5   RMSE 0.37 -> 0.10,  interior max 6.2 -> 1.6
//   delaunay-ball        RMSE 0.44 -> 0.13,  interior max 12.6 -> 2.5
//   irregular            RMSE 4.04 -> 1.38,  interior max 33.7 -> 7.7
// What remains is the sampling of the scalar along the ray between slices (the reference
// integrates each cell's linear stretch exactly), falling as the step shrinks. The irregular
// phantom's field rises from 0 to 1 over half a cube (its reference length is 0.79 cube sides),
// so a step of 0.5 undersamples its peaks; on the axis view every column samples them at the same
// phase, so its error does not fall with the step there (1.26 -> 1.38 RMSE). Gates: the measured
// values with about 30% margin for driver rounding.
std::vector<MeshCase> mesh_cases() {
  return {{"structured split 6", {{"phantom", "structured"}, {"size", 9}, {"split", 6}}, 0.4, 6.5, 0.12, 2.0},
          {"structured split 5", {{"phantom", "structured"}, {"size", 9}, {"split", 5}}, 0.5, 8.0, 0.13, 2.1},
          {"delaunay-ball", {{"phantom", "delaunay-ball"}, {"points", 2000}}, 0.6, 16.0, 0.17, 3.3},
          {"irregular", {{"phantom", "irregular"}, {"size", 5}}, 5.2, 44.0, 1.8, 10.0}};
}

TEST(TetSlice, MatchesTetRaycastOnThePhantoms) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const MeshCase& m : mesh_cases())
    for (const ViewCase& v : kViews) {
      const Scene scene = phantom_mesh_scene(m.mesh, 96, v.azimuth, v.elevation, v.perspective);
      const Image reference = test::render(scene, "tet-raycast");
      float most = 0.0f;
      for (const auto& px : reference.pixels()) most = std::max(most, px.a);
      ASSERT_GT(most, 0.1f) << describe(m.label, v) << ": the scene must not be empty";
      for (const double step : {0.5, 0.25}) {
        const Image actual = render_slices(scene, {{"step", step}});
        EXPECT_EQ(actual.non_finite_count(), 0u);
        const Split e = split_error(actual, reference);
        const std::string where = describe(m.label, v) + " step " + std::to_string(step);
        EXPECT_LE(e.rmse_lsb, step == 0.5 ? m.rmse_half : m.rmse_quarter) << where;
        EXPECT_LE(e.interior_max_lsb, step == 0.5 ? m.max_half : m.max_quarter) << where;
      }
    }
}

// The structured Marschner–Lobb mesh seen obliquely: RMSE against tet-raycast falls with the
// step. Measured RMSE 1.15, 0.30, 0.086, 0.022 LSB for steps 1, 1/2, 1/4, 1/8 (about 1/step^2 to
// 1/step^1.8: the chord ends are exact, what is left is the midpoint rule on a smooth integrand).
// Gate: each at most 0.6 of the one before.
TEST(TetSlice, ErrorFallsAsTheStepShrinks) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = phantom_mesh_scene({{"phantom", "structured"}, {"size", 9}}, 96, 30.0, 20.0, false);
  const Image reference = test::render(scene, "tet-raycast");
  double previous = 0.0;
  for (const double step : {1.0, 0.5, 0.25, 0.125}) {
    const double rmse = split_error(render_slices(scene, {{"step", step}}), reference).rmse_lsb;
    if (step < 1.0) {
      EXPECT_LE(rmse, 0.6 * previous) << "step " << step;
    }
    previous = rmse;
  }
}

// MIP takes the largest scalar at the slices' samples and at the chord's two ends (the boundary
// faces' scalars); the reference takes each cell's exact maximum along the ray, which lies on a
// face, usually between slices. Measured (the three views, steps 0.5 / 0.25): structured split 6
// RMSE <= 0.15 / 0.077 LSB, interior max <= 3.1 / 1.5 LSB; delaunay-ball RMSE <= 0.76 / 0.46,
// interior max <= 17.6 / 16.7: single pixels whose ray passes by a vertex where the field peaks
// inside a thin cell, so that the samples half a step away read a steep slope low. Gates: about
// 30% above the measured values.
TEST(TetSlice, MipMatchesTetRaycast) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  struct Case {
    nlohmann::json mesh;
    double rmse_half, max_half, rmse_quarter, max_quarter;
  };
  for (const Case& c : {Case{{{"phantom", "structured"}, {"size", 9}}, 0.2, 4.0, 0.1, 2.0},
                        Case{{{"phantom", "delaunay-ball"}, {"points", 2000}}, 1.0, 23.0, 0.6, 22.0}})
    for (const ViewCase& v : kViews) {
      const Scene scene = phantom_mesh_scene(c.mesh, 96, v.azimuth, v.elevation, v.perspective, {{"mode", "mip"}});
      const Image reference = test::render(scene, "tet-raycast");
      for (const double step : {0.5, 0.25}) {
        const Image actual = render_slices(scene, {{"step", step}});
        EXPECT_EQ(actual.non_finite_count(), 0u);
        const Split e = split_error(actual, reference);
        const std::string where = describe(c.mesh["phantom"], v) + " mip step " + std::to_string(step);
        EXPECT_LE(e.rmse_lsb, step == 0.5 ? c.rmse_half : c.rmse_quarter) << where;
        EXPECT_LE(e.interior_max_lsb, step == 0.5 ? c.max_half : c.max_quarter) << where;
      }
    }
}

// ---- the cell lists, threads and transparent cells change nothing ----

// The lists alone (no GL): random cells with vertex depths in [0, 10) (some exactly on lattice
// depths, some flat), step 0.37; at every slice the active list holds exactly the cells cuts()
// finds, each once, and every cell is cut from its first slice through its last.
TEST(TetSlice, ActiveListHoldsExactlyTheCellsEachSliceCuts) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> depth(0.0f, 10.0f);
  const double step = 0.37;
  std::vector<std::array<float, 4>> cells(3000);
  for (std::size_t c = 0; c < cells.size(); ++c)
    for (float& d : cells[c])
      d = c % 7 == 0 ? static_cast<float>(std::round(depth(rng) / step) * step) : (c % 11 == 0 ? 4.0f : depth(rng));
  const gl::SliceLattice lattice = gl::make_slice_lattice(step, 0.0f, 10.0f, 1);
  ASSERT_GT(lattice.count, 20);
  std::vector<gl::CellSlices> ranges(cells.size());
  for (std::size_t c = 0; c < cells.size(); ++c)
    ranges[c] = gl::cell_slices(lattice, *std::min_element(cells[c].begin(), cells[c].end()),
                                *std::max_element(cells[c].begin(), cells[c].end()));
  gl::SliceCellLists lists;
  lists.build(ranges, lattice.count);
  gl::ActiveCellList active;
  for (int j = 0; j < lattice.count; ++j) {
    active.advance(j, lists, ranges);
    std::vector<std::uint32_t> expected;
    for (std::size_t c = 0; c < cells.size(); ++c)
      if (gl::cuts(cells[c], lattice.depth(j))) expected.push_back(static_cast<std::uint32_t>(c));
    std::vector<std::uint32_t> got(active.cells().begin(), active.cells().end());
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, expected) << "slice " << j;
  }
}

// The active list hands the cutter exactly the cells the naive test finds for each slice (the
// same comparisons of the same floats), only in another order; within a slice the sections do
// not overlap, so the order cannot matter: bit-identical images. Likewise skipping the cells that
// classify as transparent (against the table the shader reads) and the thread count.
TEST(TetSlice, ListsThreadsAndSkippingGiveTheSameImageBitForBit) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const nlohmann::json& mesh : {nlohmann::json{{"phantom", "structured"}, {"size", 9}, {"split", 5}},
                                     nlohmann::json{{"phantom", "delaunay-ball"}, {"points", 2000}},
                                     nlohmann::json{{"phantom", "irregular"}, {"size", 5}}})
    for (const char* mode : {"dvr", "mip"})
      for (const ViewCase& v : {kViews[1], kViews[2]}) {
        const Scene scene = phantom_mesh_scene(mesh, 96, v.azimuth, v.elevation, v.perspective, {{"mode", mode}});
        const std::string where = describe(std::string(mesh["phantom"]) + " " + mode, v);
        FrameStats active_stats, naive_stats;
        const Image active = render_slices(scene, {{"lists", "active"}}, &active_stats);
        const Image naive = render_slices(scene, {{"lists", "naive"}}, &naive_stats);
        EXPECT_TRUE(test::bit_identical(active, naive)) << where;
        EXPECT_EQ(active_stats.voxels, naive_stats.voxels) << where << ": the same sections";
        EXPECT_LT(active_stats.samples, naive_stats.samples) << where << ": the lists visit fewer cells";
        EXPECT_EQ(active_stats.samples, active_stats.voxels) << where << ": every active cell is cut";
        EXPECT_TRUE(test::bit_identical(active, render_slices(scene, {{"skip_transparent", false}}))) << where;
        EXPECT_TRUE(test::bit_identical(active, render_slices(scene, nlohmann::json::object(), nullptr, 1))) << where << ": 1 thread";
        EXPECT_TRUE(test::bit_identical(active, render_slices(scene, nlohmann::json::object(), nullptr, 3))) << where << ": 3 threads";
      }
}

// ---- precision ----

// Accumulation precision against tet-raycast (structured split 6, oblique, step 0.25, 42
// slices): RGBA8 rounds every blend to 1/255, RGBA16F to 11 significant bits. Measured RMSE 0.086
// (rgba32f), 0.357 (rgba16f), 0.716 (rgba8) LSB. Gates: rgba8 at least 3x rgba32f's RMSE, and
// rgba16f between the two.
TEST(TetSlice, Rgba8AccumulatesVisiblyWorseThanFloat) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = phantom_mesh_scene({{"phantom", "structured"}, {"size", 9}}, 96, 30.0, 20.0, false);
  const Image reference = test::render(scene, "tet-raycast");
  auto rmse = [&](const char* precision) {
    return split_error(render_slices(scene, {{"step", 0.25}, {"precision", precision}}), reference).rmse_lsb;
  };
  const double f32 = rmse("rgba32f"), f16 = rmse("rgba16f"), u8 = rmse("rgba8");
  EXPECT_GE(u8, 3.0 * f32) << "rgba8 " << u8 << " rgba32f " << f32;
  EXPECT_GT(f16, f32) << "rgba16f " << f16 << " rgba32f " << f32;
  EXPECT_LT(f16, u8) << "rgba16f " << f16 << " rgba8 " << u8;
}

// ---- statistics, degenerate scenes, refusals ----

TEST(TetSlice, ReportsItsPhasesAndWork) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = phantom_mesh_scene({{"phantom", "structured"}, {"size", 9}}, 64, 30.0, 20.0, false);
  gl::register_methods();
  auto r = make_renderer("tet-slice", MethodOptions{});
  r->prepare(scene);
  FrameStats stats;
  r->render(scene.view(), stats);
  std::vector<std::string> names;
  for (const auto& [name, ms] : stats.phases_ms) {
    names.push_back(name);
    EXPECT_GE(ms, 0.0) << name;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"lists", "chord ends", "polygons", "draw", "readback"}));
  EXPECT_GT(stats.slices, 10u);
  EXPECT_GT(stats.fragments, 0u);
  EXPECT_GT(stats.voxels, scene.mesh->tets.size() / 4) << "sections";
  const auto built = r->prepare_stats();
  ASSERT_EQ(built.size(), 1u);
  EXPECT_EQ(built[0].first, "prepared bytes");
  EXPECT_GT(built[0].second, 0.0);
}

// No NaN when the eye sits inside the mesh (perspective: slices only in front of it), for a
// constant field (zero-width value window), and at full opacity.
TEST(TetSlice, NoNanInAwkwardScenes) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  {
    Scene scene = phantom_mesh_scene({{"phantom", "structured"}, {"size", 9}}, 64, 0.0, 0.0, true);
    scene.camera.eye = glm::dvec3(0.1, 0.2, 0.3);
    scene.camera.target = glm::dvec3(0.0, 0.0, -1.0);
    const Image image = render_slices(scene, nlohmann::json::object());
    EXPECT_EQ(image.non_finite_count(), 0u) << "eye inside";
    EXPECT_GT(image.at(32, 32).a, 0.0f) << "eye inside: the mesh in front of the eye is drawn";
  }
  {
    const TransferFunction opaque({{0.0, {1, 1, 1, 1}}, {1.0, {1, 1, 1, 1}}});
    Scene scene = own_mesh_scene(grid_mesh(5, [](glm::dvec3) { return 2.0; }), 2.0, 2.0, 64, opaque);
    for (const ViewCase& v : kViews) {
      set_view(scene, v);
      const Image image = render_slices(scene, nlohmann::json::object());
      EXPECT_EQ(image.non_finite_count(), 0u) << describe("opaque constant", v);
      EXPECT_NEAR(image.at(32, 32).a, 1.0f, 1e-6f) << describe("opaque constant", v);
    }
  }
}

TEST(TetSlice, RefusesWhatItCannotRender) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  gl::register_methods();
  EXPECT_TRUE(method_renders_meshes("tet-slice"));
  auto r = make_renderer("tet-slice", MethodOptions{});
  const Scene volume_scene = test::phantom_scene("marschner-lobb", 9, 16);
  EXPECT_NE(test::input_error([&] { r->prepare(volume_scene); }).find("tet-slice"), std::string::npos);
  const Scene iso = phantom_mesh_scene({{"phantom", "structured"}, {"size", 5}}, 16, 0, 0, false, {{"mode", "iso"}});
  EXPECT_NE(test::input_error([&] { r->prepare(iso); }).find("tet-iso"), std::string::npos);
  const Scene shaded =
      phantom_mesh_scene({{"phantom", "structured"}, {"size", 5}}, 16, 0, 0, false, {{"shading", {{"model", "phong"}}}});
  EXPECT_NE(test::input_error([&] { r->prepare(shaded); }).find("shading"), std::string::npos);
  for (const auto& [options, key] : {std::pair{nlohmann::json{{"slises", 10}}, "slises"},
                                     std::pair{nlohmann::json{{"precision", "rgba4"}}, "precision"},
                                     std::pair{nlohmann::json{{"lists", "sorted"}}, "lists"},
                                     std::pair{nlohmann::json{{"chord_ends", "none"}}, "chord_ends"},
                                     std::pair{nlohmann::json{{"step", 0.0}}, "step"}}) {
    MethodOptions mo;
    mo.json = options;
    EXPECT_NE(test::input_error([&] { make_renderer("tet-slice", mo); }).find(key), std::string::npos) << options.dump();
  }
  for (const char* option : {"step", "slices", "precision", "lists", "tf_size", "skip_transparent", "chord_ends"})
    EXPECT_NE(method_help("tet-slice").find(option), std::string::npos) << option;
}

}  // namespace
}  // namespace hvr
