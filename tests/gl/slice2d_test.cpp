// slice2d against the reference ray caster: interpolated intermediate slices hold the error at
// every angle, the plain variant does not, and the stack switch at 45 degrees is a bounded jump.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/metrics.h"
#include "gl/slice2d_renderer.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;
using test::render_gl;
using test::split_error;

class Slice2dViews : public ::testing::TestWithParam<std::tuple<const char*, double, double>> {};

// Interpolated slices sample every ray `step` apart, as the ray caster does, but on axis planes
// rather than on the ray caster's lattice (so the samples are other points of the same trilinear
// field), and each chord's ends are whole slices. Measured against raycast at the same step
// (RGBA32F, 96^2) over these 24 cases: RMSE 0.004-1.66 LSB (DVR, shaded) and up to 3.09 (MIP, whose
// ray caster also samples the chord's end points on the box faces); interior max <= 13.1 LSB.
// Gates: RMSE 2 LSB, HARD-CASES' "Approx" class (4 for MIP); interior max 16 LSB.
TEST_P(Slice2dViews, InterpolatedSlicesMatchTheReference) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto [mode, azimuth, elevation] = GetParam();
  nlohmann::json extra = {{"camera", {{"azimuth", azimuth}, {"elevation", elevation}}}};
  const std::string m = mode;
  if (m == "shaded") extra["shading"] = {{"model", "phong"}};
  else extra["mode"] = m;
  const Scene scene = test::phantom_scene("marschner-lobb", 41, 96, extra);
  const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
  const Image slices = render_gl(scene, {{"step", 0.25}, {"precision", "rgba32f"}}, "auto", "slice2d");
  EXPECT_EQ(slices.non_finite_count(), 0u);
  const auto e = split_error(slices, reference);
  const std::string where = m + " at " + std::to_string(azimuth) + "/" + std::to_string(elevation);
  EXPECT_LE(e.interior_max_lsb, 16.0) << where;
  EXPECT_LE(e.rmse_lsb, m == "mip" ? 4.0 : 2.0) << where;
}

INSTANTIATE_TEST_SUITE_P(Views, Slice2dViews,
                         ::testing::Combine(::testing::Values("dvr", "mip", "shaded"),
                                            ::testing::Values(0.0, 30.0, 45.0, 90.0), ::testing::Values(0.0, 20.0)));

// 003 §2: without intermediate slices the rays sample spacing / cos(theta) apart, so the error grows
// with the angle; with them it stays put. At 45 degrees: measured RMSE 4.9 LSB plain, 0.71
// interpolated. The test asserts the plain variant is at least 3x worse there, and the
// interpolated error at 45 degrees is within 1.5x of its error at 30 degrees.
TEST(Slice2d, InterpolationHoldsTheErrorAt45Degrees) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  auto rmse = [](double azimuth, bool interpolate) {
    const Scene scene = test::phantom_scene("marschner-lobb", 41, 96, {{"camera", {{"azimuth", azimuth}}}});
    const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
    const Image image = render_gl(scene, {{"step", 0.25}, {"precision", "rgba32f"}, {"interpolate", interpolate}},
                                  "auto", "slice2d");
    return compare_images(image, reference).rmse_lsb;
  };
  const double plain45 = rmse(45.0, false), interpolated45 = rmse(45.0, true), interpolated30 = rmse(30.0, true);
  EXPECT_GT(plain45, 3.0 * interpolated45);
  EXPECT_LE(interpolated45, 1.5 * interpolated30);
}

// HARD-CASES #7: the stack switches between 45 - 1e-6 and 45 + 1e-6 degrees (the tie itself goes to
// the lower axis, deterministically). The jump must stay within 3 LSB RMSE.
TEST(Slice2d, StackSwitchAt45DegreesIsABoundedJump) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  auto frame = [](double azimuth) {
    const Scene scene = test::phantom_scene("marschner-lobb", 41, 96, {{"camera", {{"azimuth", azimuth}}}});
    return render_gl(scene, {{"step", 0.25}, {"precision", "rgba32f"}}, "auto", "slice2d");
  };
  const Image before = frame(45.0 - 1e-6), at = frame(45.0), after = frame(45.0 + 1e-6);
  EXPECT_LE(compare_images(before, after).rmse_lsb, 3.0);
  EXPECT_TRUE(test::bit_identical(at, frame(45.0))) << "the tie must break the same way every time";
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// Bricked stacks render as unbricked ones (HARD-CASES #9, as for slice3d): bricks share boundary
// planes, planes come from one global lattice, bricks go back to front, and the shader's position
// test gives each fragment to one brick. Only texture coordinates come from another origin.
// Gate, float accumulation, whole image: max 1 LSB for DVR, 2 LSB shaded, both projections, on a
// 100x90x70 volume at 32 voxels per axis, at an angle where the stack axis is x and at one where
// it is z.
TEST(Slice2d, BrickedMatchesUnbricked) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Volume v = test::marschner_lobb_grid(glm::ivec3(100, 90, 70));
  for (double azimuth : {25.0, 70.0})
    for (bool shaded : {false, true})
      for (Projection projection : {Projection::kOrthographic, Projection::kPerspective}) {
        Scene scene = test::scene_for(Volume(v), 96, 96);
        scene.window = ValueWindow{0.0, 1.0};
        scene.transfer_function = test::phantom_scene("marschner-lobb", 9, 8).transfer_function;
        scene.shading.enabled = shaded;
        scene.camera.projection = projection;
        scene.camera.azimuth_deg = azimuth;
        scene.camera.elevation_deg = 15.0;
        const nlohmann::json base = {{"step", 0.5}, {"precision", "rgba32f"}};
        nlohmann::json small = base;
        small["max_texture_size"] = 32;
        const Image whole = render_gl(scene, base, "auto", "slice2d");
        const Image bricked = render_gl(scene, small, "auto", "slice2d");
        const std::string where = std::to_string(azimuth) + (shaded ? " shaded" : " dvr") +
                                  (projection == Projection::kPerspective ? " perspective" : " ortho");
        EXPECT_LE(compare_images(bricked, whole).max_abs_lsb, shaded ? 2.0 : 1.0) << where;
        EXPECT_GT(whole.at(48, 48).a, 0.1f) << where;
      }
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// A volume beyond every limit is one clear InputError naming the volume, never a crash:
// 41^3 at 2 voxels per brick would need 40^3 bricks.
TEST(Slicers, RefuseVolumesBeyondTheBrickLimit) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = test::phantom_scene("marschner-lobb", 41, 16);
  for (const char* method : {"slice3d", "slice2d"}) {
    try {
      render_gl(scene, {{"max_texture_size", 2}}, "auto", method);
      ADD_FAILURE() << method << " accepted 64000 bricks";
    } catch (const InputError& e) {
      EXPECT_THAT(e.what(), ::testing::HasSubstr("marschner-lobb: 41x41x41 needs 64000 bricks")) << method;
    }
  }
}

}  // namespace
}  // namespace hvr
