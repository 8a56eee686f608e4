// sweep against the reference ray caster at the same step: DVR images, iso-surface positions and
// shading, the three normal variants, CPU and GPU resampling, and 002 §5's perspective caveat.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/metrics.h"
#include "raycast/structured_raycaster.h"
#include "sweep/sweep_renderer.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;
using test::split_error;
using test::Split;

struct SweepRun {
  Image image;
  std::vector<double> hits;
  FrameStats stats;
};

SweepRun sweep(const Scene& scene, const nlohmann::json& options, int threads = 0) {
  MethodOptions mo;
  mo.json = options;
  mo.threads = threads;
  sweep::SweepRenderer r(sweep::parse_sweep_options(mo));
  r.prepare(scene);
  SweepRun run;
  run.image = r.render(scene.view(), run.stats);
  run.hits = r.last_hits();
  return run;
}

bool gpu_options(const nlohmann::json& options) { return !options.contains("resampling") || options["resampling"] == "gpu"; }

Scene scene_for(const char* phantom, int size, const nlohmann::json& camera, bool shaded, bool iso, float iso_value = 0.5f) {
  nlohmann::json extra = {{"camera", camera}};
  if (shaded) extra["shading"] = {{"model", "phong"}};
  if (iso) {
    extra["mode"] = "iso";
    extra["iso"] = {{"value", iso_value}};
  }
  return test::phantom_scene(phantom, size, 96, extra);
}

const nlohmann::json kOblique = {{"azimuth", 45}, {"elevation", 20}};
const nlohmann::json kPerspective = {{"azimuth", 30}, {"elevation", 20}, {"projection", "perspective"}, {"fov_y", 40}};

class SweepDvr : public ::testing::TestWithParam<std::tuple<int, bool, const char*>> {};

TEST_P(SweepDvr, MatchesTheReferenceAtTheSameStep) {
  const auto [view, shaded, resampling] = GetParam();
  const nlohmann::json options = {{"step", 0.25}, {"resampling", resampling}};
  if (gpu_options(options)) {
    if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  }
  const nlohmann::json cameras[] = {{{"azimuth", 0}, {"elevation", 0}}, kOblique, kPerspective};
  const Scene scene = scene_for("marschner-lobb", 41, cameras[view], shaded, false);
  const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
  const SweepRun r = sweep(scene, options);
  EXPECT_EQ(r.image.non_finite_count(), 0u);
  const Split e = split_error(r.image, reference);
  const std::string where = "view " + std::to_string(view) + (shaded ? " shaded " : " ") + resampling;
  if (view < 2) {
    // Orthographic: the buffer rows are the reference's own lattice with its weights (and a chord
    // shorter than a step takes the reference's one midpoint sample), so only the resampler's float
    // rounding differs, far below an LSB. Measured RMSE < 0.001, max < 0.01 LSB. Gates: RMSE 0.1,
    // interior max 0.5.
    EXPECT_LE(e.interior_max_lsb, 0.5) << where;
    EXPECT_LE(e.rmse_lsb, 0.1) << where;
  } else {
    // Perspective: rows uniform in NDC depth (the paper's turned projection), at most one step
    // apart and denser near the eye, against the reference's uniform t: two Riemann sums of the
    // same integral. Measured RMSE 0.035 LSB and max 0.75 unshaded; max 4.1 shaded, where the
    // specular term changes fastest between the two sets of sample positions. Gates: RMSE 0.2,
    // interior max 8 LSB.
    EXPECT_LE(e.rmse_lsb, 0.2) << where;
    EXPECT_LE(e.interior_max_lsb, 8.0) << where;
  }
}

INSTANTIATE_TEST_SUITE_P(Views, SweepDvr,
                         ::testing::Combine(::testing::Values(0, 1, 2), ::testing::Bool(), ::testing::Values("gpu", "cpu")));

// 002 §5: inclining the sweep planes for perspective needs perspective-correct texture
// interpolation. Without it (noperspective) the samples slide along the planes.
TEST(Sweep, PerspectiveNeedsPerspectiveCorrectInterpolation) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = scene_for("marschner-lobb", 41, kPerspective, false, false);
  const Image reference = test::render(scene, "raycast", {{"step", 0.25}});
  const double good = compare_images(sweep(scene, {{"step", 0.25}}).image, reference).rmse_lsb;
  const double bad = compare_images(sweep(scene, {{"step", 0.25}, {"perspective_correction", false}}).image, reference).rmse_lsb;
  // Measured 0.035 against 11.8 LSB RMSE.
  EXPECT_GT(bad, 10.0 * good);
  EXPECT_GT(bad, 2.0);
}

// The iso-surface of the sphere phantom (|p| = 0.606 at iso 0.35): hit positions against the
// reference's exact per-cell crossing, and shading with each normal variant.
class SweepIso : public ::testing::TestWithParam<std::tuple<int, const char*>> {};

TEST_P(SweepIso, SurfacePositionAndShading) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto [view, resampling] = GetParam();
  const nlohmann::json cameras[] = {kOblique, kPerspective};
  const Scene scene = scene_for("sphere", 48, cameras[view], true, true, 0.35f);
  const Image reference = test::render(scene, "raycast");
  const SweepRun r = sweep(scene, {{"step", 0.25}, {"resampling", resampling}});
  // Reference hits: the ray caster's exact crossing on the same pixel rays.
  const raycast::GridField grid(*scene.volume, scene.window, false);
  const View v = scene.view();
  std::vector<double> errors;
  int both = 0, only_one = 0;
  for (int y = 0; y < v.height; ++y)
    for (int x = 0; x < v.width; ++x) {
      const Ray ray = v.pixel_ray(x + 0.5, y + 0.5);
      const raycast::IndexRay ir = raycast::index_ray(ray, scene.volume->origin(), scene.volume->spacing());
      std::uint64_t cells = 0;
      const auto t = raycast::first_hit_grid(grid, ir, raycast::clip_to_box(ir, grid.upper(), 0.0), scene.iso_value, cells);
      const double h = r.hits[static_cast<std::size_t>(y) * v.width + x];
      if (t && !std::isnan(h)) {
        ++both;
        errors.push_back(std::abs(*t - h) / scene.volume->min_spacing());
      } else if (t.has_value() != !std::isnan(h)) {
        ++only_one;
      }
    }
  // Linear placement between samples at most a quarter voxel apart: the error is the field's
  // curvature over the step divided by its slope along the ray, so it grows at grazing incidence
  // near the silhouette (a crossing nearly tangent to the ray is ill-conditioned). Measured: 99th
  // percentile 0.005 and 0.002 voxel, worst 0.008 (orthographic) and 0.048 (perspective: one grazing pixel).
  // Gates: 99th percentile 0.02 voxel, worst 0.1. Pixels hit by one method only (grazing rays at the
  // silhouette): at most 1 % of the hits; measured none.
  std::sort(errors.begin(), errors.end());
  const double p99 = errors.empty() ? 0.0 : errors[errors.size() * 99 / 100], worst = errors.empty() ? 0.0 : errors.back();
  EXPECT_GT(both, 500);
  EXPECT_LE(p99, 0.02);
  EXPECT_LE(worst, 0.1);
  EXPECT_LE(only_one, both / 100);
  // Smooth normals are the reference's own (grid gradients, trilinear): measured RMSE 0.005 LSB,
  // max 0.36. Gate RMSE 0.1.
  EXPECT_LE(compare_images(r.image, reference).rmse_lsb, 0.1);
}

INSTANTIATE_TEST_SUITE_P(Views, SweepIso, ::testing::Combine(::testing::Values(0, 1), ::testing::Values("gpu", "cpu")));

// 002 §3: buffer differences give blocky normals; interpolated grid gradients are smooth. The
// gradient texture (002 §6) interpolates the same gradients, so it matches the smooth variant.
TEST(Sweep, SmoothNormalsShadeBetterThanBufferDifferences) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = scene_for("sphere", 48, kOblique, true, true, 0.35f);
  const Image reference = test::render(scene, "raycast");
  const double smooth = compare_images(sweep(scene, {{"normals", "smooth"}}).image, reference).rmse_lsb;
  const double buffer = compare_images(sweep(scene, {{"normals", "buffer"}}).image, reference).rmse_lsb;
  const double texture = compare_images(sweep(scene, {{"normals", "gradient_texture"}}).image, reference).rmse_lsb;
  // Measured 0.005, 0.393 and 0.006 LSB.
  EXPECT_LT(smooth, buffer / 5.0);
  EXPECT_LT(texture, buffer / 5.0);
}

// Marschner-Lobb's iso sheet has folds thinner than a quarter voxel: a sampled search misses
// crossings the exact per-cell solution finds (and the reverse where two crossings share a step).
// Measured 1.1 % of pixels over 4 LSB; gate 3 %.
TEST(Sweep, MarschnerLobbIsoDiffersOnlyAtSubStepFolds) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = scene_for("marschner-lobb", 41, kOblique, true, true, 0.5f);
  const ImageError e = compare_images(sweep(scene, {{"step", 0.25}}).image, test::render(scene, "raycast"));
  EXPECT_LE(e.fraction_above_4lsb, 0.03);
}

TEST(Sweep, ImageDoesNotDependOnTheThreadCount) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = scene_for("marschner-lobb", 41, kOblique, true, false);
  EXPECT_EQ(compare_images(sweep(scene, {{"batch", 16}}, 2).image, sweep(scene, {{"batch", 16}}, 1).image).max_abs_lsb, 0.0);
}

// Batching puts each scanline's band higher in the framebuffer; the rasteriser's window
// coordinates then round at a larger magnitude (float ulp 6e-5 pixel at y = 1000), which moves
// samples by far less than a thousandth of a voxel. Measured max 0.014 LSB; gate 0.1.
TEST(Sweep, BatchingChangesOnlyRasterRounding) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = scene_for("marschner-lobb", 41, kOblique, true, false);
  const Image one = sweep(scene, {{"batch", 1}}).image;
  for (const int batch : {7, 16, 64})
    EXPECT_LE(compare_images(sweep(scene, {{"batch", batch}}).image, one).max_abs_lsb, 0.1) << "batch " << batch;
}

// 002 §6's optimised path: the surface's depth, then an ordinary back-to-front slicing pass for the
// semi-transparent material in front of it, against the same material composited in software
// along the sweep buffers (front to back, the last segment ending at the surface).
TEST(Sweep, ZbufferHandOffMatchesSoftwareTransparency) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = scene_for("marschner-lobb", 41, kOblique, true, true, 0.6f);
  const SweepRun soft = sweep(scene, {{"transparent", "software"}});
  const SweepRun slices = sweep(scene, {{"transparent", "zbuffer"}, {"slice_step", 0.25}});
  const SweepRun opaque = sweep(scene, nlohmann::json::object());
  // Both sample the lattice t = k * step; they differ where software truncates the last segment at
  // the surface and slicing gives that slice a whole step (and at the chord's entry, as slice3d
  // does): up to one step's opacity of the material just in front of the surface. Measured RMSE
  // 0.79 LSB, interior max 6.1; gates RMSE 1.5 and interior max 16 (slice3d's own gates plus a
  // step at the surface). And the material must show: the opaque surface alone differs.
  const Split e = split_error(slices.image, soft.image);
  EXPECT_LE(e.rmse_lsb, 1.5);
  EXPECT_LE(e.interior_max_lsb, 16.0);
  EXPECT_GT(compare_images(opaque.image, soft.image).rmse_lsb, 5.0 * e.rmse_lsb);
}

TEST(Sweep, BadModesAreInputErrors) {
  Scene scene = scene_for("marschner-lobb", 41, kPerspective, false, true);
  EXPECT_THROW(sweep(scene, {{"normals", "buffer"}, {"resampling", "cpu"}}), InputError);
  scene.mode = Mode::kMip;
  EXPECT_THROW(sweep(scene, {{"resampling", "cpu"}}), InputError);
  scene.mode = Mode::kDvr;
  EXPECT_THROW(sweep(scene, {{"resampling", "cpu"}, {"transparent", "software"}}), InputError);
  MethodOptions mo;
  mo.json = {{"normals", "sobel"}};
  EXPECT_THROW(sweep::parse_sweep_options(mo), InputError);
}

}  // namespace
}  // namespace hvr
