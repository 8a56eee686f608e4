// hybrid against the full reference ray cast at the same step: the space leaping must not change
// the image, for DVR and iso-surfaces, 2D and 3D culling slices, orthographic and perspective.
#include <cmath>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/metrics.h"
#include "gl/hybrid_renderer.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;

double max_channel_lsb(const Image& a, const Image& b) {
  double worst = 0.0;
  for (int y = 0; y < a.height(); ++y)
    for (int x = 0; x < a.width(); ++x)
      for (int c = 0; c < 4; ++c) worst = std::max(worst, 255.0 * std::abs(a.at(x, y)[c] - b.at(x, y)[c]));
  return worst;
}

std::unique_ptr<Renderer> make_hybrid(const nlohmann::json& options, int threads = 0) {
  gl::register_methods();
  MethodOptions mo;
  mo.json = options;
  mo.threads = threads;
  return make_renderer("hybrid", mo);
}

Image render_with(Renderer& r, const Scene& scene, FrameStats* stats_out = nullptr) {
  FrameStats stats;
  Image image = r.render(scene.view(), stats);
  if (stats_out) *stats_out = stats;
  return image;
}

// phantom, mode ("dvr", "shaded", "iso"), camera (azimuth, elevation, perspective), slicing.
using Case = std::tuple<const char*, const char*, int, const char*>;
class HybridEqualsReference : public ::testing::TestWithParam<Case> {};

Scene case_scene(const char* phantom, const std::string& mode, int view, float iso_value) {
  const nlohmann::json cameras[] = {
      {{"azimuth", 0}, {"elevation", 0}},
      {{"azimuth", 45}, {"elevation", 20}},
      {{"azimuth", 30}, {"elevation", 35}, {"projection", "perspective"}, {"fov_y", 40}},
  };
  nlohmann::json extra = {{"camera", cameras[view]}};
  if (mode == "shaded") extra["shading"] = {{"model", "phong"}};
  if (mode == "iso") {
    extra["mode"] = "iso";
    extra["iso"] = {{"value", iso_value}};
    extra["shading"] = {{"model", "phong"}};
  }
  const bool ml = std::string(phantom) == "marschner-lobb";
  return test::phantom_scene(phantom, ml ? 41 : 48, 80, extra);
}

TEST_P(HybridEqualsReference, WithinOneLsbOfTheFullRayCast) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto [phantom, mode, view, slicing] = GetParam();
  // Two iso-values: 0.3 touches Marschner–Lobb's box faces (rays start inside the surface).
  for (const float iso : mode == std::string("iso") ? std::vector<float>{0.3f, 0.6f} : std::vector<float>{0.5f}) {
    const Scene scene = case_scene(phantom, mode, view, iso);
    const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
    auto hybrid = make_hybrid({{"step", 0.25}, {"slicing", slicing}});
    hybrid->prepare(scene);
    FrameStats stats;
    const Image image = render_with(*hybrid, scene, &stats);
    // Conservative culling skips only samples it has proved transparent (or, for iso-surfaces,
    // cells that hold no crossing), and the rest sit on the full ray's lattice with its weights,
    // so the images agree exactly up to the iso root found from another start in its cell
    // (~1e-12 in t). The gate is the 1/255 per channel, over every pixel.
    const std::string where = std::string(phantom) + " " + mode + " view " + std::to_string(view) + " " + slicing +
                              " iso " + std::to_string(iso);
    EXPECT_LE(max_channel_lsb(image, reference), 1.0) << where;
    EXPECT_EQ(image.non_finite_count(), 0u) << where;
    EXPECT_GT(stats.rays, 0u) << where;
  }
}

INSTANTIATE_TEST_SUITE_P(Cases, HybridEqualsReference,
                         ::testing::Combine(::testing::Values("shepp-logan", "marschner-lobb"),
                                            ::testing::Values("dvr", "shaded", "iso"), ::testing::Values(0, 1, 2),
                                            ::testing::Values("2d", "3d")));

// The hard depth case: 24-bit depth with the near plane pulled in to far/1000 (perspective), where
// one depth quantum spans the most distance. The margins keep the start early: still exact.
TEST(Hybrid, TwentyFourBitDepthAtFarOverNear1000StaysConservative) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = case_scene("shepp-logan", "dvr", 2, 0.5f);
  const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
  for (const double ratio : {10.0, 1000.0}) {
    auto hybrid = make_hybrid({{"step", 0.25}, {"depth", "24"}, {"far_over_near", ratio}});
    hybrid->prepare(scene);
    // Same 1/255 gate and reason as above: nothing visible may be skipped.
    EXPECT_LE(max_channel_lsb(render_with(*hybrid, scene), reference), 1.0) << "far/near " << ratio;
  }
}

// Early ray termination is the ray caster's: the hybrid stops where the full ray stops.
TEST(Hybrid, EarlyTerminationMatchesTheRayCaster) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = case_scene("marschner-lobb", "shaded", 1, 0.5f);
  const nlohmann::json options = {{"step", 0.25}, {"early_termination", 0.95}};
  const Image reference = test::render(scene, "raycast", options);
  auto hybrid = make_hybrid(options);
  hybrid->prepare(scene);
  EXPECT_LE(max_channel_lsb(render_with(*hybrid, scene), reference), 1.0);  // same gate and reason as above
}

// Interactive classification: a new transfer function or iso-value takes effect at the next frame
// without prepare (the culling tables are rebuilt per frame; nothing prepared depends on them).
TEST(Hybrid, TransferFunctionAndIsoChangesNeedNoPrepare) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  Scene scene = case_scene("shepp-logan", "dvr", 1, 0.5f);
  auto hybrid = make_hybrid({{"step", 0.25}});
  hybrid->prepare(scene);  // the only prepare
  const Image before = render_with(*hybrid, scene);
  scene.transfer_function = TransferFunction({{0.0, {0, 0, 0, 0}}, {0.6, {0, 0, 0, 0}}, {0.8, {1, 1, 1, 0.8}}, {1.0, {1, 1, 1, 0.8}}});
  const Image after = render_with(*hybrid, scene);
  EXPECT_GT(max_channel_lsb(before, after), 10.0) << "the new transfer function must show";
  EXPECT_LE(max_channel_lsb(after, test::render(scene, "raycast", {{"step", 0.25}})), 1.0);  // gate as above
  scene.mode = Mode::kIso;
  scene.iso_value = 0.7f;
  EXPECT_LE(max_channel_lsb(render_with(*hybrid, scene), test::render(scene, "raycast", {{"step", 0.25}})), 1.0);
}

// Space leaping on a mostly empty volume: far fewer samples, and pixels with no material cast no
// ray at all (a transparent transfer function: no rays, the background).
TEST(Hybrid, SkipsEmptySpaceAndLaunchesNoRayWithoutMaterial) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  Scene scene = case_scene("blob", "dvr", 1, 0.5f);
  FrameStats full, leaped;
  test::render(scene, "raycast", {{"step", 0.25}}, 0, &full);
  auto hybrid = make_hybrid({{"step", 0.25}});
  hybrid->prepare(scene);
  render_with(*hybrid, scene, &leaped);
  EXPECT_LT(leaped.samples, full.samples / 2) << "the blob fills little of its box";
  EXPECT_LT(leaped.rays, full.rays);
  scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0}}, {1.0, {1, 1, 1, 0}}});
  FrameStats none;
  const Image empty = render_with(*hybrid, scene, &none);
  EXPECT_EQ(none.rays, 0u);
  EXPECT_EQ(max_channel_lsb(empty, Image(empty.width(), empty.height(), scene.background)), 0.0);
}

TEST(Hybrid, ImageDoesNotDependOnTheThreadCount) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = case_scene("marschner-lobb", "shaded", 2, 0.5f);
  auto one = make_hybrid({{"step", 0.25}}, 1), two = make_hybrid({{"step", 0.25}}, 2);
  one->prepare(scene);
  two->prepare(scene);
  EXPECT_EQ(max_channel_lsb(render_with(*one, scene), render_with(*two, scene)), 0.0);
}

// The preview is the texture pass alone: no ray, and it covers what the ray caster shows.
TEST(Hybrid, PreviewCastsNoRayAndCoversTheMaterial) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = case_scene("marschner-lobb", "dvr", 1, 0.5f);
  auto preview = make_hybrid({{"preview", true}});
  preview->prepare(scene);
  FrameStats stats;
  const Image image = render_with(*preview, scene, &stats);
  EXPECT_EQ(stats.rays, 0u);
  EXPECT_EQ(stats.samples, 0u);
  const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
  // DVR from 8-bit slices 0.9 voxel apart along the stack axis (1.3 voxels along these 45-degree
  // rays) against the ray caster at 0.25 voxel: the same material, a coarser Riemann sum of
  // Marschner-Lobb's steep opacity, plus 8-bit values. Measured RMSE 7.2 LSB (hvr compare, same
  // scene); gate 10. That is the preview's error; the final image is held to 1 LSB above.
  EXPECT_LE(compare_images(image, reference).rmse_lsb, 10.0);
}

// The paper's own culling (8-bit culling opacity at the fragment) is not conservative, but close.
TEST(Hybrid, PaperCullingIsCloseToTheReference) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = case_scene("marschner-lobb", "shaded", 1, 0.5f);
  auto paper = make_hybrid({{"step", 0.25}, {"culling", "transfer_function"}, {"slices_per_voxel", 2}});
  paper->prepare(scene);
  const ImageError e = compare_images(render_with(*paper, scene), test::render(scene, "raycast", {{"step", 0.25}}));
  // It misses only material that no slice sample (half a voxel apart) shows above 0.5/255 opacity
  // and that lies more than one slice before the first sample that does. Measured RMSE 0.034 LSB,
  // max 1.5 (at one slice per voxel: 0.18 and 6.5); gate 1 LSB RMSE.
  EXPECT_LE(e.rmse_lsb, 1.0);
}

TEST(Hybrid, BadOptionsAndModesAreInputErrors) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  EXPECT_THROW(make_hybrid({{"culling_transfer_function", {{"points", {{0, 1, 1, 1, 1}}}}}}), InputError);
  EXPECT_THROW(make_hybrid({{"far_over_near", 0.5}}), InputError);
  EXPECT_THROW(make_hybrid({{"slicing", "4d"}}), InputError);
  Scene scene = case_scene("marschner-lobb", "dvr", 1, 0.5f);
  scene.mode = Mode::kMip;
  auto hybrid = make_hybrid(nlohmann::json::object());
  EXPECT_THROW(hybrid->prepare(scene), InputError);
}

}  // namespace
}  // namespace hvr
