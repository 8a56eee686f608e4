// slice2d against the reference ray caster: interpolated intermediate slices hold the error at
// every angle, the plain variant does not, and the stack switch at 45 degrees is a bounded jump.
#include <gtest/gtest.h>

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
