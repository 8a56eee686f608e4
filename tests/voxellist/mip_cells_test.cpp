// mipcells: the image against raycast's MIP (exact per trilinear cell), cell elimination against no
// elimination, progressive refinement, thread-count independence, and the refusals.
#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/metrics.h"
#include "tests/support/expect.h"
#include "tests/support/scenes.h"
#include "voxellist/mip_cells.h"
#include "voxellist/shear_warp.h"

namespace hvr {
namespace {

using voxellist::MipCellsOptions;
using voxellist::MipCellsRenderer;

MipCellsOptions options_from(const nlohmann::json& json, int threads = 0) {
  MethodOptions mo;
  mo.json = json;
  mo.threads = threads;
  return voxellist::parse_mip_cells_options(mo);
}

struct Frame {
  Image image;
  FrameStats stats;
  voxellist::MipCellsFrame frame;
  std::vector<double> maxima;
};

Frame mipcells(const Scene& scene, const nlohmann::json& json = nlohmann::json::object(), int threads = 0) {
  MipCellsRenderer r(options_from(json, threads));
  r.prepare(scene);
  Frame f;
  f.image = r.render(scene.view(), f.stats);
  f.frame = r.last_frame();
  f.maxima = r.maxima();
  return f;
}

// Marschner-Lobb's default scene (its transfer function is transparent below 0.3, so the floor
// drops cells) and Shepp-Logan with a ramp that is not.
Scene phantom(const char* name, int size, int image, double azimuth, double elevation, double roll = 0.0) {
  nlohmann::json extra = {{"mode", "mip"}, {"camera", {{"azimuth", azimuth}, {"elevation", elevation}, {"roll", roll}}}};
  if (std::string(name) == "shepp-logan")
    extra["transfer_function"] = {{"points", {{0, 0.1, 0.1, 0.2, 0.05}, {0.4, 0.9, 0.6, 0.3, 0.6}, {1, 1, 1, 1, 1}}}};
  return test::phantom_scene(name, size, image, extra);
}

std::string describe(const Scene& s) {
  return s.volume_name + " az " + std::to_string(s.camera.azimuth_deg) + " el " + std::to_string(s.camera.elevation_deg);
}

// raycast's grid MIP is not sampled: max_intensity_grid takes each crossed cell's exact cubic
// maximum, so its step does not enter the MIP. Measured: the images at step 0.05 and 0.025 are
// bit-identical (asserted below), so the reference's own sampling error is 0; what is left between
// the two methods is double rounding in the cubic (~1e-15) and the 1e-9 widening of cells
// (<= 3e-9 of a value), i.e. well under 1e-5 LSB before classification.
Image reference(const Scene& scene) { return test::render(scene, "raycast", {{"step", 0.05}}); }

struct ViewCase {
  const char* phantom;
  int size, image;
  double azimuth, elevation, roll;
};

class MipCellsMatchesRaycast : public ::testing::TestWithParam<ViewCase> {};

// Gate 0.01 LSB: measured max 7.6e-5 LSB over these cases, with and without elimination (the float
// classification of maxima that agree to ~1e-9); a wrong or missed cell costs whole LSBs.
TEST_P(MipCellsMatchesRaycast, WithinOneHundredthLsb) {
  const ViewCase& c = GetParam();
  const Scene scene = phantom(c.phantom, c.size, c.image, c.azimuth, c.elevation, c.roll);
  const Image ref = reference(scene);
  for (const bool elimination : {true, false}) {
    const Frame f = mipcells(scene, {{"elimination", elimination}});
    const ImageError e = compare_images(f.image, ref);
    EXPECT_LE(e.max_abs_lsb, 0.01) << describe(scene) << " elimination " << elimination;
    EXPECT_EQ(e.non_finite, 0u);
    EXPECT_TRUE(f.frame.complete);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Views, MipCellsMatchesRaycast,
    ::testing::Values(ViewCase{"marschner-lobb", 33, 80, 0, 0, 0},      // exactly along -z, rays on cell faces
                      ViewCase{"marschner-lobb", 33, 80, 90, 0, 0},     // along x
                      ViewCase{"marschner-lobb", 33, 80, 0, 90, 0},     // along y
                      ViewCase{"marschner-lobb", 33, 80, 45, 0, 0},     // 45 degrees: a cluster boundary
                      ViewCase{"marschner-lobb", 33, 80, 45, 35.2643896828, 0},  // the cube diagonal
                      ViewCase{"marschner-lobb", 33, 80, 30, 20, 15},
                      ViewCase{"marschner-lobb", 24, 64, -120, -50, 0},
                      ViewCase{"shepp-logan", 32, 96, 0, 0, 0},
                      ViewCase{"shepp-logan", 32, 96, 45, 0, 0},
                      ViewCase{"shepp-logan", 32, 96, 200, 30, 40},
                      ViewCase{"shepp-logan", 24, 64, 135, -45, 0}));

TEST(MipCells, ReferenceStepDoesNotChangeRaycastMip) {
  const Scene scene = phantom("marschner-lobb", 24, 64, 30, 20);
  EXPECT_TRUE(test::bit_identical(test::render(scene, "raycast", {{"step", 0.05}}),
                                  test::render(scene, "raycast", {{"step", 0.025}})));
}

// Anisotropic spacing, unequal extents, a zoomed view that cuts cells off at the image border, and
// an explicit eye inside the volume (orthographic rays start on the eye plane, as raycast clips).
TEST(MipCells, MatchesRaycastOnAnisotropicGridsAndClippedViews) {
  Volume v(glm::ivec3(20, 14, 9), ScalarType::kFloat32, glm::dvec3(0.5, 0.8, 1.3));
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (std::size_t i = 0; i < v.voxel_count(); ++i) v.set_value(i, u(rng));
  Scene scene = test::scene_for(std::move(v), 72, 56);
  scene.mode = Mode::kMip;
  scene.transfer_function = TransferFunction({{0.0, {0, 0, 0, 0}}, {0.5, {0.2, 0.5, 1, 0.2}}, {1.0, {1, 1, 1, 1}}});
  scene.background = glm::vec4(0.1f, 0.1f, 0.2f, 1.0f);
  struct Cam {
    double az, el, zoom;
    bool inside;
  };
  for (const Cam& cam : {Cam{17, 23, 1.0, false}, Cam{60, -10, 2.5, false}, Cam{-30, 40, 1.0, true}}) {
    scene.camera.azimuth_deg = cam.az;
    scene.camera.elevation_deg = cam.el;
    scene.camera.zoom = cam.zoom;
    if (cam.inside) scene.camera.eye = glm::dvec3(5.0, 5.0, 6.0);
    const Frame f = mipcells(scene);
    EXPECT_EQ(f.frame.elimination, !cam.inside);
    const ImageError e = compare_images(f.image, reference(scene));
    // Measured max 6.1e-5 LSB; gate as above.
    EXPECT_LE(e.max_abs_lsb, 0.01) << cam.az << " " << cam.el << " zoom " << cam.zoom;
  }
}

// Elimination is exact: on random smooth-plus-noise volumes (the hard case: many local maxima) and
// random views in most clusters, the ray maxima with and without it agree (measured max 3.8e-10:
// a pixel's maximum found in a neighbouring, widened cell; gate 3e-9, the widening's bound), while
// it removes cells in every view.
TEST(MipCells, EliminationKeepsEveryRayMaximum) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  int clusters_seen = 0;
  std::vector<bool> seen(12, false);
  for (int trial = 0; trial < 4; ++trial) {
    Volume v(glm::ivec3(12, 11, 10), ScalarType::kFloat32);
    const double fx = 0.3 + u(rng), fy = 0.3 + u(rng), noise = trial % 2 == 0 ? 0.05 : 0.5;
    for (int k = 0; k < 10; ++k)
      for (int j = 0; j < 11; ++j)
        for (int i = 0; i < 12; ++i)
          v.set_value(v.index(i, j, k), std::sin(fx * i) * std::cos(fy * j) + 0.1 * k + noise * u(rng));
    Scene scene = test::scene_for(std::move(v), 48, 48);
    scene.mode = Mode::kMip;
    scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0.1}}, {1.0, {1, 1, 1, 1}}});
    MipCellsRenderer with(options_from({{"elimination", true}}));
    MipCellsRenderer without(options_from({{"elimination", false}}));
    with.prepare(scene);
    without.prepare(scene);
    for (int view = 0; view < 7; ++view) {
      scene.camera.azimuth_deg = 360.0 * u(rng);
      scene.camera.elevation_deg = 180.0 * u(rng) - 90.0;
      scene.camera.roll_deg = 360.0 * u(rng);
      FrameStats stats;
      with.render(scene.view(), stats);
      without.render(scene.view(), stats);
      if (!seen[static_cast<std::size_t>(with.last_frame().cluster)]) ++clusters_seen;
      seen[static_cast<std::size_t>(with.last_frame().cluster)] = true;
      EXPECT_LT(with.last_frame().list_cells, without.last_frame().list_cells);
      for (std::size_t i = 0; i < with.maxima().size(); ++i) worst = std::max(worst, std::abs(with.maxima()[i] - without.maxima()[i]));
    }
  }
  EXPECT_LE(worst, 3e-9);
  EXPECT_GE(clusters_seen, 8);  // measured: 11 of 12
}

double kept_fraction(const Scene& scene, const nlohmann::json& options = nlohmann::json::object()) {
  MipCellsRenderer r(options_from(options));
  r.prepare(scene);
  for (const auto& [key, value] : r.prepare_stats())
    if (key == "kept fraction (mean over clusters)") return value;
  ADD_FAILURE() << "no kept fraction in prepare_stats";
  return 1.0;
}

// What elimination keeps, as a share of the cells above the floor, mean over the 12 clusters.
// Shepp-Logan (every cell above the floor): everything inside the skull is below it on every ray,
// measured 0.135 at 48^3; gate 0.2. Marschner-Lobb is the hard case, its rings seen over a 45-degree
// cone of directions give most rays their maximum late: measured 0.834 at 33^3; gate 0.9.
TEST(MipCells, EliminationRemovesCellsHiddenByHigherOnes) {
  EXPECT_LT(kept_fraction(phantom("shepp-logan", 48, 64, 30, 20)), 0.2);
  const Scene ml = phantom("marschner-lobb", 33, 64, 30, 20);
  MipCellsRenderer r(options_from(nlohmann::json::object()));
  r.prepare(ml);
  double grid = 0.0, above = 0.0;
  for (const auto& [key, value] : r.prepare_stats()) {
    if (key == "grid cells") grid = value;
    if (key == "cells above the floor") above = value;
  }
  EXPECT_EQ(grid, 32.0 * 32 * 32);
  EXPECT_LT(above, grid);  // its transfer function is transparent below 0.3
  // What it reports building holds at least the float samples and one record per listed cell.
  EXPECT_GE(static_cast<double>(r.memory_bytes()), 33.0 * 33 * 33 * sizeof(float) + above * sizeof(MipCellsRenderer::Cell));
  EXPECT_LT(kept_fraction(ml), 0.9);
}

// With a tolerance the ray maxima may drop, by at most twice the tolerance (one per sweep);
// measured 0.020 at tolerance 0.05 on Marschner-Lobb, with 18743 cells kept instead of 21105.
TEST(MipCells, ToleranceBoundsTheMaximumError) {
  const Scene scene = phantom("marschner-lobb", 33, 64, 30, 20);
  const Frame exact = mipcells(scene, {{"elimination", false}});
  const double tolerance = 0.05;
  const Frame loose = mipcells(scene, {{"tolerance", tolerance}});
  const Frame strict = mipcells(scene);
  double worst = 0.0;
  for (std::size_t i = 0; i < exact.maxima.size(); ++i) {
    EXPECT_LE(loose.maxima[i], exact.maxima[i] + 1e-9);
    worst = std::max(worst, exact.maxima[i] - loose.maxima[i]);
  }
  EXPECT_LE(worst, 2 * tolerance + 1e-9);
  EXPECT_LT(loose.frame.list_cells, strict.frame.list_cells);
}

// Progressive refinement: after part of the list every ray maximum is at most the full one (the
// maximum only grows), with a rising grey ramp over black so is every channel; all of the list is
// the full image.
TEST(MipCells, PartialBudgetsNeverExceedTheFullImage) {
  Scene scene = phantom("marschner-lobb", 33, 80, 30, 20);
  scene.transfer_function = TransferFunction({{0.0, {0, 0, 0, 0}}, {1.0, {1, 1, 1, 1}}});
  const Frame full = mipcells(scene);
  ASSERT_GT(full.frame.list_cells, 1000u);
  // Over a ramp that is visible almost everywhere, whole tiles become final before the list ends
  // and stop; the image is still raycast's (gate as in MipCellsMatchesRaycast).
  EXPECT_GT(full.frame.tiles_stopped, 0u);
  EXPECT_LE(compare_images(full.image, reference(scene)).max_abs_lsb, 0.01);
  std::uint64_t last_reached = 0;
  for (const int cells : {50, 500, 5000}) {
    const Frame part = mipcells(scene, {{"cells", cells}});
    EXPECT_FALSE(part.frame.complete);
    EXPECT_EQ(part.frame.budget_cells, static_cast<std::uint64_t>(cells));
    EXPECT_LE(part.frame.cells_reached, static_cast<std::uint64_t>(cells));
    EXPECT_GE(part.frame.cells_reached, last_reached);
    last_reached = part.frame.cells_reached;
    int lower = 0;
    for (std::size_t i = 0; i < full.maxima.size(); ++i) {
      EXPECT_LE(part.maxima[i], full.maxima[i]);
      if (part.maxima[i] < full.maxima[i]) ++lower;
      for (int ch = 0; ch < 4; ++ch) EXPECT_LE(part.image.pixels()[i][ch], full.image.pixels()[i][ch]);
    }
    EXPECT_GT(lower, 0) << cells;  // the budget did cut something
  }
  const Frame all = mipcells(scene, {{"cells", static_cast<int>(full.frame.list_cells)}});
  EXPECT_TRUE(all.frame.complete);
  EXPECT_TRUE(test::bit_identical(all.image, full.image));
  const Frame unlimited = mipcells(scene, {{"budget_ms", 1e6}});
  EXPECT_TRUE(unlimited.frame.complete);
  EXPECT_TRUE(test::bit_identical(unlimited.image, full.image));
}

// A budget already spent after the set-up stops after the first 1/32 of the list: a preview.
TEST(MipCells, SpentTimeBudgetGivesThePreview) {
  const Scene scene = phantom("marschner-lobb", 33, 80, 30, 20);
  const Frame full = mipcells(scene);
  const Frame preview = mipcells(scene, {{"budget_ms", 1e-6}});
  EXPECT_FALSE(preview.frame.complete);
  EXPECT_EQ(preview.frame.budget_cells, full.frame.list_cells / 32);
  for (std::size_t i = 0; i < full.maxima.size(); ++i) EXPECT_LE(preview.maxima[i], full.maxima[i]);
}

TEST(MipCells, ImageDoesNotDependOnThreadCount) {
  const Scene scene = phantom("shepp-logan", 32, 96, 30, 20);
  for (const nlohmann::json& o : {nlohmann::json::object(), nlohmann::json{{"cells", 3000}},
                                  nlohmann::json{{"elimination", false}, {"bound", false}}}) {
    const Frame one = mipcells(scene, o, 1);
    const Frame three = mipcells(scene, o, 3);
    EXPECT_TRUE(test::bit_identical(one.image, three.image)) << o.dump();
    EXPECT_EQ(one.frame.exact_evaluations, three.frame.exact_evaluations);
  }
}

// The Bernstein bound only saves work: the same image, fewer exact maxima.
TEST(MipCells, BoundSkipsSegmentsWithoutChangingTheImage) {
  const Scene scene = phantom("marschner-lobb", 33, 80, 30, 20);
  const Frame with = mipcells(scene);
  const Frame without = mipcells(scene, {{"bound", false}});
  EXPECT_TRUE(test::bit_identical(with.image, without.image));
  EXPECT_GT(with.frame.bound_rejections, 0u);
  EXPECT_LT(with.frame.exact_evaluations, without.frame.exact_evaluations);
  // The frame's counters reach FrameStats.
  EXPECT_EQ(with.stats.samples, with.frame.exact_evaluations);
  EXPECT_EQ(with.stats.voxels, with.frame.cell_visits);
  EXPECT_EQ(with.stats.fragments, with.frame.pixel_tests);
  ASSERT_EQ(with.stats.phases_ms.size(), 4u);
  EXPECT_EQ(with.stats.phases_ms[2].first, "cells");
}

TEST(MipCells, ClustersCoverDirectionsAndTheirOpposites) {
  using voxellist::view_cluster;
  EXPECT_EQ(view_cluster({0, 0, -1}), view_cluster({0, 0, 1}));
  EXPECT_EQ(view_cluster({0.3, -0.2, 1}), view_cluster({-0.3, 0.2, -1}));
  EXPECT_EQ(view_cluster({1, 0.5, 0.2}), 0);
  EXPECT_EQ(view_cluster({1, -0.5, 0.2}), 2);
  EXPECT_EQ(view_cluster({0.1, 1, -0.2}), 5);
  EXPECT_EQ(view_cluster({-0.1, -0.2, 1}), 11);
}

TEST(MipCells, OneVoxelThickVolumeIsBackground) {
  Volume v(glm::ivec3(6, 6, 1), ScalarType::kFloat32);
  v.set_value(0, 1.0);
  Scene scene = test::scene_for(std::move(v), 16, 16);
  scene.mode = Mode::kMip;
  scene.background = glm::vec4(0.2f, 0.3f, 0.4f, 1.0f);
  const Frame f = mipcells(scene);
  EXPECT_TRUE(test::bit_identical(f.image, reference(scene)));
}

TEST(MipCells, RejectsBadOptionsWrongModeAndPerspective) {
  EXPECT_NE(test::input_error([] { options_from({{"celss", 10}}); }).find("celss"), std::string::npos);
  EXPECT_NE(test::input_error([] { options_from({{"tolerance", 0.1}, {"elimination", false}}); }).find("method.tolerance"),
            std::string::npos);
  EXPECT_NE(test::input_error([] { options_from({{"subpixels", 0}}); }).find("method.subpixels"), std::string::npos);
  EXPECT_NE(test::input_error([] { options_from({{"cells", -1}}); }).find("method.cells"), std::string::npos);
  EXPECT_NE(test::input_error([] { options_from({{"budget_ms", "fast"}}); }).find("method.budget_ms"), std::string::npos);
  EXPECT_NE(test::input_error([] { options_from({{"tolerance", 0.9}}); }).find("method.tolerance"), std::string::npos);

  Scene dvr = phantom("marschner-lobb", 16, 32, 30, 20);
  dvr.mode = Mode::kDvr;
  MipCellsRenderer r(options_from(nlohmann::json::object()));
  EXPECT_NE(test::input_error([&] { r.prepare(dvr); }).find("mode: mipcells renders mip"), std::string::npos);

  Scene persp = phantom("marschner-lobb", 16, 32, 30, 20);
  persp.camera.projection = Projection::kPerspective;
  r.prepare(persp);
  FrameStats stats;
  EXPECT_NE(test::input_error([&] { r.render(persp.view(), stats); }).find("camera.projection"), std::string::npos);

  // Registered under its name, with its options in the help.
  voxellist::register_methods();
  EXPECT_NE(method_help("mipcells").find("budget_ms"), std::string::npos);
  MethodOptions mo;
  mo.json = {{"slices", 3}};
  EXPECT_NE(test::input_error([&] { make_renderer("mipcells", mo); }).find("slices"), std::string::npos);
}

}  // namespace
}  // namespace hvr
