// slice3d against the reference ray caster, and OSMesa against EGL.
#include <cmath>

#include <gtest/gtest.h>

#include "core/metrics.h"
#include "gl/context.h"
#include "gl/errors.h"
#include "gl/slice3d_renderer.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;
using test::render_gl;
using test::split_error;
using test::Split;

class Slice3dViews : public ::testing::TestWithParam<std::tuple<const char*, double, double>> {};

TEST_P(Slice3dViews, MatchesTheReferenceRayCaster) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto [mode, azimuth, elevation] = GetParam();
  nlohmann::json extra = {{"camera", {{"azimuth", azimuth}, {"elevation", elevation}}}};
  std::string m = mode;
  if (m == "shaded") extra["shading"] = {{"model", "phong"}};
  else extra["mode"] = m;
  const Scene scene = test::phantom_scene("marschner-lobb", 41, 96, extra);
  const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
  const Image slices = render_gl(scene, {{"step", 0.25}, {"precision", "rgba32f"}});
  EXPECT_EQ(slices.non_finite_count(), 0u);
  const Split e = split_error(slices, reference);
  // Slices sit on the ray caster's own lattice (t = k * step from the eye plane), so the two take
  // the same samples; they differ at each chord's two ends, which the ray caster weights by their
  // partial length and slicing by a whole slice (up to half a slice's opacity per end, largest on
  // short chords near the box's edges and where Marschner–Lobb is dense, at the z = -1 face), and
  // by the 4096-entry transfer-function table (< 0.1 LSB). Measured: interior max 0.03-10.1 LSB,
  // RMSE <= 1.04 (DVR, shaded) and <= 6.4 (MIP, whose ray caster also samples the chord's end
  // points on the box faces, where slices have none). Gates: interior max 12 LSB; RMSE 1.5 (DVR)
  // and 8 (MIP).
  const std::string where = std::string(mode) + " at " + std::to_string(azimuth) + "/" + std::to_string(elevation);
  EXPECT_LE(e.interior_max_lsb, 12.0) << where;
  EXPECT_LE(e.rmse_lsb, m == "mip" ? 8.0 : 1.5) << where;
  if (azimuth == 0.0 && elevation == 0.0) {
    // Exact axis view: every chord has the same length and its ends fall on the lattice.
    EXPECT_LE(e.rmse_lsb, 0.05) << where;
  }
}

INSTANTIATE_TEST_SUITE_P(Views, Slice3dViews,
                         ::testing::Combine(::testing::Values("dvr", "mip", "shaded"),
                                            ::testing::Values(0.0, 30.0, 45.0, 90.0), ::testing::Values(0.0, 20.0)));

// The same scene through OSMesa and EGL: the same driver behind both here, so within 1/255.
TEST(GlContexts, OsmesaAndEglAgree) {
  const std::string egl = context_missing("egl"), osmesa = context_missing("osmesa");
  if (!egl.empty()) GTEST_SKIP() << "egl: " << egl;
  if (!osmesa.empty()) GTEST_SKIP() << "osmesa: " << osmesa;
  const Scene scene = test::phantom_scene("marschner-lobb", 41, 64, {{"shading", {{"model", "phong"}}}});
  const Image a = render_gl(scene, {{"step", 0.5}}, "egl");
  const Image b = render_gl(scene, {{"step", 0.5}}, "osmesa");
  EXPECT_LE(compare_images(a, b).max_abs_lsb, 1.0);
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// A driver that lacks one function gives a GlError naming it, not a crash at first use.
TEST(GlLoader, NamesTheMissingFunction) {
  auto lacking = +[](const char* name) -> void* {
    static int dummy;  // a non-null address; nothing is called through it
    return std::string(name) == "glTexImage3D" ? nullptr : static_cast<void*>(&dummy);
  };
  try {
    gl::load_functions(lacking, "test driver");
    FAIL() << "accepted a driver without glTexImage3D";
  } catch (const gl::GlError& e) {
    EXPECT_STREQ(e.what(), "test driver: the driver lacks glTexImage3D");
  }
  gl::forget_loaded_functions();  // the next make_current loads the real entry points again
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// Integer volumes stay R8 / R16 on the GPU and are normalised in the shader with the scene's
// window; perspective views correct opacity for the longer spacing of off-axis rays. Both must
// still match the ray caster: same tolerances as above (interior max 12 LSB, RMSE 1.5 LSB).
TEST(Slice3d, IntegerVolumesAndPerspectiveMatchTheReference) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto ph = phantoms::make_phantom("marschner-lobb", 41);
  for (ScalarType type : {ScalarType::kUint8, ScalarType::kUint16, ScalarType::kFloat32}) {
    Volume v(ph.volume.dims(), type, ph.volume.spacing(), ph.volume.origin());
    const double top = type == ScalarType::kUint8 ? 255.0 : type == ScalarType::kUint16 ? 65535.0 : 1.0;
    for (std::size_t i = 0; i < v.voxel_count(); ++i) {
      const double scaled = ph.volume.value(i) * top * 0.8;  // integer types: rounded by set_value
      v.set_value(i, scaled + (top > 1 ? 7 : 0));
    }
    for (Projection projection : {Projection::kOrthographic, Projection::kPerspective}) {
      Scene scene = test::scene_for(Volume(v), 96, 96);
      scene.window = ValueWindow{top > 1 ? 7.0 : 0.0, (top > 1 ? 7.0 : 0.0) + 0.8 * top};
      scene.transfer_function = test::phantom_scene("marschner-lobb", 9, 8).transfer_function;
      scene.camera.projection = projection;
      scene.camera.azimuth_deg = 30.0;
      scene.camera.elevation_deg = 20.0;
      const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
      const Image slices = render_gl(scene, {{"step", 0.25}, {"precision", "rgba32f"}});
      const Split e = split_error(slices, reference);
      const std::string where = std::string(to_string(type)) + (projection == Projection::kPerspective ? " perspective" : " ortho");
      EXPECT_LE(e.interior_max_lsb, 12.0) << where;
      EXPECT_LE(e.rmse_lsb, 1.5) << where;
      EXPECT_GT(reference.at(48, 48).a, 0.1f) << where << ": the scene must not be empty";
    }
  }
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// HARD-CASES #9: a 100x90x70 volume bricked at 32 voxels per axis (4x3x3 bricks) renders as the
// unbricked one. Bricks share their boundary voxel planes, gradients come from the whole volume,
// every brick's slices lie on the same lattice, bricks are drawn in visibility order, and which
// brick (if any) owns a fragment is decided by its position, not by rasterised polygon edges, so
// each pixel receives the same fragments in the same order; only texture coordinates are computed
// from another origin (~1e-6 voxel). Gate, float accumulation, whole image: max 1 LSB for DVR,
// 2 LSB shaded, both projections.
TEST(Slice3d, BrickedMatchesUnbricked) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Volume v = test::marschner_lobb_grid(glm::ivec3(100, 90, 70));
  for (bool shaded : {false, true})
    for (Projection projection : {Projection::kOrthographic, Projection::kPerspective}) {
      Scene scene = test::scene_for(Volume(v), 96, 96);
      scene.window = ValueWindow{0.0, 1.0};
      scene.transfer_function = test::phantom_scene("marschner-lobb", 9, 8).transfer_function;
      scene.shading.enabled = shaded;
      scene.camera.projection = projection;
      scene.camera.azimuth_deg = 35.0;
      scene.camera.elevation_deg = 25.0;
      const std::string where = std::string(shaded ? "shaded" : "dvr") + (projection == Projection::kPerspective ? " perspective" : " ortho");
      const nlohmann::json base = {{"step", 0.5}, {"precision", "rgba32f"}};
      nlohmann::json small = base;
      small["max_texture_size"] = 32;
      const Image whole = render_gl(scene, base), bricked = render_gl(scene, small);
      const ImageError e = compare_images(bricked, whole);
      EXPECT_LE(e.max_abs_lsb, shaded ? 2.0 : 1.0) << where;
      EXPECT_GT(whole.at(48, 48).a, 0.1f) << where;
    }
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// Pre-classification interpolates classified (associated) colours instead of scalars: the error
// DESIGN.md says must be measured, not hidden. Measured at 30 degrees, 96^2, step 0.25, RGBA32F:
// post 0.9 LSB RMSE, pre about 3x more. The test asserts pre is the worse of the two (so the
// option is really different) and stays within 5 LSB RMSE.
TEST(Slice3d, PreClassificationCostsAccuracy) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = test::phantom_scene("marschner-lobb", 41, 96, {{"camera", {{"azimuth", 30}}}});
  const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
  const nlohmann::json post = {{"step", 0.25}, {"precision", "rgba32f"}};
  nlohmann::json pre = post;
  pre["classification"] = "pre";
  const double e_post = compare_images(render_gl(scene, post), reference).rmse_lsb;
  const double e_pre = compare_images(render_gl(scene, pre), reference).rmse_lsb;
  EXPECT_GT(e_pre, e_post);
  EXPECT_LE(e_pre, 5.0);
}

// Alpha-test culling discards fragments whose opacity is at or below the threshold: at 1 every
// fragment of this transfer function (opacity <= 0.5) goes, leaving exactly the background.
TEST(Slice3d, AlphaTestCullsFragments) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  Scene scene = test::phantom_scene("marschner-lobb", 41, 48);
  scene.background = glm::vec4(0.1f, 0.2f, 0.3f, 0.5f);
  const Image culled = render_gl(scene, {{"alpha_test", 1.0}, {"precision", "rgba32f"}});
  for (const auto& p : culled.pixels()) ASSERT_EQ(p, scene.background);
  const Image kept = render_gl(scene, {{"alpha_test", 0.0}, {"precision", "rgba32f"}});
  EXPECT_NE(kept.at(24, 24), scene.background);
}

// A table longer than the driver's 2D texture limit is the option's fault, said as an input
// error naming it, not a GL error from the upload (llvmpipe holds 16384 texels in a row).
TEST(Slice3d, TransferFunctionLongerThanTheDriverAllowsIsAnInputError) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = test::phantom_scene("marschner-lobb", 9, 16);
  EXPECT_NO_THROW(render_gl(scene, {{"tf_size", 2}}));
  try {
    render_gl(scene, {{"tf_size", 65536}});
    FAIL() << "65536 entries uploaded";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("method.tf_size: 65536 entries exceed"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace hvr
