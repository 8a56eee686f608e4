// gl-iso against the reference ray caster's exact iso-surface (first crossing per trilinear cell):
// image error, and the first hit's depth read back from gl-iso's depth buffer against the exact t.
#include <algorithm>
#include <cmath>
#include <limits>
#include <ostream>
#include <tuple>

#include <gtest/gtest.h>

#include "core/metrics.h"
#include "gl/gl_iso_renderer.h"
#include "raycast/structured_raycaster.h"
#include "tests/support/expect.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;

// The reference's first hit per pixel (t along the ray, +inf for none), by the rule of raycast's
// iso mode: the first change of inside-ness from the state at the ray's entry into the domain.
// Also whether each ray enters inside.
struct ReferenceHits {
  std::vector<float> t, t_in;
  std::vector<bool> starts_inside;
};
ReferenceHits reference_hits(const Scene& scene, const View& view) {
  const Volume& volume = *scene.volume;
  const raycast::GridField field(volume, scene.window, false);
  const std::size_t n = static_cast<std::size_t>(view.width) * view.height;
  ReferenceHits r;
  r.t.assign(n, std::numeric_limits<float>::infinity());
  r.t_in = r.t;
  r.starts_inside.assign(n, false);
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * view.width + x;
      const raycast::IndexRay ray =
          raycast::index_ray(view.pixel_ray(x + 0.5, y + 0.5), volume.origin(), volume.spacing());
      const raycast::Span span = raycast::clip_to_box(ray, field.upper(), 0.0);
      if (span.empty()) continue;
      r.t_in[i] = static_cast<float>(span.t_in);
      std::uint64_t cells = 0;
      r.starts_inside[i] = raycast::inside_iso(field.sample(ray.origin + span.t_in * ray.direction), scene.iso_value);
      if (auto t = raycast::first_hit_grid(field, ray, span, scene.iso_value, cells, r.starts_inside[i]))
        r.t[i] = static_cast<float>(*t);
    }
  return r;
}

struct Frame {
  Image image;
  std::vector<float> hits;
  std::size_t texture_bytes = 0;
};

Frame render_iso(const Scene& scene, const nlohmann::json& options) {
  MethodOptions mo;
  mo.json = options.is_null() ? nlohmann::json::object() : options;  // {} is null in nlohmann
  gl::GlIsoRenderer renderer(gl::parse_gl_iso_options(mo));
  renderer.prepare(scene);
  FrameStats stats;
  Frame f;
  f.image = renderer.render(scene.view(), stats);
  f.hits = renderer.hit_distances();
  f.texture_bytes = renderer.texture_bytes();
  return f;
}

// Depth error over the pixels both hit, in slice steps along the pixel's ray (planes are `step`
// apart along the view axis, so 1/cos theta apart along an oblique perspective ray).
struct DepthError {
  double coverage_mismatch = 0.0;  // fraction of all pixels hit by one of the two only
  double beyond_one_step = 0.0;    // fraction of the common pixels with t_gl - t_ref outside [0, 1] steps
  double mean = 0.0, max_abs = 0.0;
};
DepthError depth_error(const std::vector<float>& gl, const std::vector<float>& ref, const View& view, double step) {
  DepthError e;
  std::size_t both = 0, mismatch = 0, beyond = 0;
  double sum = 0.0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * view.width + x;
      const bool a = std::isfinite(gl[i]), b = std::isfinite(ref[i]);
      if (a != b) ++mismatch;
      if (!a || !b) continue;
      ++both;
      const double step_ray = step / glm::dot(view.pixel_ray(x + 0.5, y + 0.5).direction, view.forward);
      const double d = (gl[i] - ref[i]) / step_ray;
      sum += d;
      e.max_abs = std::max(e.max_abs, std::abs(d));
      // 1% of a step: the float depth buffer's round-off at these distances is far below it.
      if (d < -0.01 || d > 1.01) ++beyond;
    }
  e.coverage_mismatch = static_cast<double>(mismatch) / static_cast<double>(gl.size());
  e.beyond_one_step = both ? static_cast<double>(beyond) / static_cast<double>(both) : 0.0;
  e.mean = both ? sum / static_cast<double>(both) : 0.0;
  return e;
}

// Specular 0 unless asked: gl-iso shades ambient + diffuse (the paper's), so the reference must too
// (the cost of the missing highlight is measured on its own, DroppedSpecularCostsTheHighlight).
Scene iso_scene(const std::string& phantom, int size, int image, double iso, bool shaded, bool perspective,
                double specular = 0.0) {
  nlohmann::json extra = {{"mode", "iso"}, {"iso", {{"value", iso}}}};
  if (shaded) extra["shading"] = {{"model", "phong"}, {"specular", specular}};
  if (perspective) extra["camera"] = {{"azimuth", 30}, {"elevation", 20}, {"projection", "perspective"}};
  return test::phantom_scene(phantom, size, image, extra);
}

// One case of the comparison, with its gates. Measured on the 2-core dev VM (Mesa 22.3.6
// llvmpipe), 128^2, step 0.5, both projections; each gate is the worse projection's value plus a
// margin. Error sources, largest first:
// - the hit is the first slice sample past the crossing, so t_gl - t_ref lies in [0, 1) steps
//   (mean 1/2) where both find the same crossing; a crossing pair closer than a step (a thin
//   shell, a grazing ray) is missed by the lattice and the next surface is found instead
//   ("beyond one step"; coverage at silhouettes);
// - the shading is evaluated there, up to a step behind the exact point;
// - gradient: the texture holds unit normals per voxel (the paper's 0.5 n + 0.5), interpolated and
//   not renormalised (a 4x4 matrix cannot), where the reference interpolates the raw central
//   differences and then normalises: equal on the sphere and the blob (smooth, constant |grad s|),
//   19 LSB RMSE of the 26 on Marschner-Lobb, whose |grad s| varies between neighbours (measured
//   by evaluating both rules at gl-iso's own hit points);
// - gradient-less: the forward difference measures |grad s| d (N.L), divided by the mean |grad s|
//   of the iso-value's voxels: exact for the sphere's distance field, not for Marschner-Lobb;
//   1 voxel of forward difference against the reference's central difference;
// - 16-bit textures (the phantoms are float): values to 1.5e-5 of the range, on the sphere's
//   field (0.037 per voxel) 4e-4 voxel of surface position.
struct Case {
  const char* name;
  const char* phantom;
  int size;
  double iso;
  const char* boundary;
  double rmse_lsb, above_4lsb, coverage, beyond, mean_lo, mean_hi;
};
// Marschner-Lobb 41^3 at iso 0.5 and 0.3 touches the box (z = -1 and the side faces): measured
// RMSE 22.9-28.3 LSB (gradient 25.5-28.3, gradient-less 22.9-26.1), 23-27% of pixels above 4 LSB,
// coverage mismatch 0.53-0.69%, beyond one step 2.1-3.9% (the ripples' crossing pairs closer than
// half a voxel), mean 0.63-0.75 steps (the beyond pixels pull it up).
// Sphere 32^3 at r = 0.6 (iso 0.3464): inside means outside the ball, so every ray enters inside
// and shows where it leaves (the multi-pass method's interior surface only): RMSE 0.77-1.45,
// 1.6-2.8% above 4 LSB (silhouette), coverage 0.01%, beyond 0, mean 0.48-0.54.
// Sphere at r = 1.2 (iso 0.6928): the region inside is the box's corners, some rays start in it,
// some outside; where the surface meets the box within one step of the entry, the paper's
// one-slice-deep boundary test decides from the first slice, the reference from the entry point:
// RMSE 16.5-18.8, 1.1-3.6% above 4 LSB, coverage 0.71-0.87%, beyond 1.4-1.5%, mean 1.3-1.33.
// With boundary "faces" (the entry point's own value): RMSE 10.6-14.4, coverage 0.32-0.43%,
// beyond 0-0.02%, mean 0.50-0.51: what remains is the rim's grazing rays.
// Blob 32^3 at 0.5: a closed surface inside the box (no boundary contact): RMSE 1.33-2.08,
// 1.1-1.8% above 4 LSB, coverage 0.01-0.02%, beyond 0, mean 0.51-0.53.
const Case kCases[] = {
    {"MarschnerLobb05", "marschner-lobb", 41, 0.5, "slices", 32.0, 0.30, 0.009, 0.032, 0.55, 0.72},
    {"MarschnerLobb03", "marschner-lobb", 41, 0.3, "slices", 33.0, 0.31, 0.009, 0.045, 0.65, 0.82},
    {"SphereInterior", "sphere", 32, 0.3464, "slices", 2.2, 0.04, 0.001, 0.001, 0.44, 0.58},
    {"SphereCorners", "sphere", 32, 0.6928, "slices", 22.0, 0.045, 0.011, 0.02, 1.2, 1.45},
    {"SphereCornersFaces", "sphere", 32, 0.6928, "faces", 17.0, 0.045, 0.0055, 0.001, 0.45, 0.56},
    {"Blob", "blob", 32, 0.5, "slices", 2.8, 0.025, 0.001, 0.001, 0.47, 0.57},
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class GlIsoReference : public ::testing::TestWithParam<std::tuple<Case, const char*, bool>> {};

TEST_P(GlIsoReference, MatchesTheExactIsoSurface) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto& [c, shading, perspective] = GetParam();
  const Scene scene = iso_scene(c.phantom, c.size, 128, c.iso, true, perspective);
  const Image reference = test::render(scene, "raycast");
  const Frame f = render_iso(scene, {{"shading", shading}, {"boundary", c.boundary}});
  EXPECT_EQ(f.image.non_finite_count(), 0u);
  const ImageError e = compare_images(f.image, reference);
  EXPECT_LE(e.rmse_lsb, c.rmse_lsb);
  EXPECT_LE(e.fraction_above_4lsb, c.above_4lsb);
  const View view = scene.view();
  const DepthError d = depth_error(f.hits, reference_hits(scene, view).t, view, 0.5 * scene.reference_length);
  EXPECT_LE(d.coverage_mismatch, c.coverage);
  EXPECT_LE(d.beyond_one_step, c.beyond);
  EXPECT_GE(d.mean, c.mean_lo);
  EXPECT_LE(d.mean, c.mean_hi);
}

INSTANTIATE_TEST_SUITE_P(Cases, GlIsoReference,
                         ::testing::Combine(::testing::ValuesIn(kCases), ::testing::Values("gradient", "gradientless"),
                                            ::testing::Bool()),
                         [](const auto& param_info) {
                           const auto& p = param_info.param;
                           return std::string(std::get<0>(p).name) + "_" + std::get<1>(p) +
                                  (std::get<2>(p) ? "_perspective" : "_orthographic");
                         });

// A light from the side (view direction (1, -1, -1)): the colour matrix's rotation and light rows,
// and the forward difference's shift, in another direction than the eye's. Measured at 128^2,
// both projections: blob RMSE 1.9-2.7 (gradient) / 2.2-2.4 (gradient-less); sphere at r = 0.6
// 0.4-1.3 / 1.3-1.8; Marschner-Lobb 21.7-22.4 / 31.1-31.8 (its varying |grad s| scales the
// forward difference, more so where N.L is far from 1). Gates: measured + 25%.
TEST(GlIso, MatchesTheReferenceUnderASideLight) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  struct Light {
    const char* phantom;
    int size;
    double iso, gradient_rmse, gradientless_rmse;
  };
  for (const Light& c : {Light{"blob", 32, 0.5, 3.4, 3.0}, Light{"sphere", 32, 0.3464, 1.7, 2.3},
                         Light{"marschner-lobb", 41, 0.5, 28.0, 40.0}})
    for (const char* shading : {"gradient", "gradientless"})
      for (bool perspective : {false, true}) {
        Scene scene = iso_scene(c.phantom, c.size, 128, c.iso, true, perspective);
        scene.shading.light_direction_view = glm::normalize(glm::vec3(1.0f, -1.0f, -1.0f));
        const Image reference = test::render(scene, "raycast");
        const Frame f = render_iso(scene, {{"shading", shading}});
        EXPECT_LE(compare_images(f.image, reference).rmse_lsb,
                  std::string(shading) == "gradient" ? c.gradient_rmse : c.gradientless_rmse)
            << c.phantom << " " << shading << (perspective ? " perspective" : " orthographic");
      }
}

// The scene's clip (004 §2.1) through the stencil, slice by slice, against the ray caster's rule
// (docs/stencil-clip.md): the search starts from the state at the ray's entry into the domain,
// clipped or not, and the first kept sample whose state differs is the hit, a cap where it lies
// on the clip geometry. gl-iso's cap is that first kept lattice sample, up to one step behind the
// geometry; the stencil's sphere is a 64-segment tessellation (within 0.12% of the radius).
// Measured at 128^2, both variants and projections (RMSE, pixels above 4 LSB; against the
// unclipped reference for scale): blob, a box cutting a quarter wedge: 2.5-3.0, 2.0-2.6%
// (8.9-10.0); blob inside a sphere (keep inside): 3.5-3.9, 0.4-0.6% (20-21.6); Marschner-Lobb
// with a ball cut away: 23.3-26.4, 23-26%; the sphere at r = 1.2 with the box's top cut off:
// 16.1-17.1, 2.3-4.3% (53-59). Gates: measured + 20%; against the unclipped reference at least
// 70% of its measured value, so that a frame that ignored the clip fails.
TEST(GlIso, ClipsLikeTheReference) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  struct Clip {
    const char* phantom;
    int size;
    double iso;
    nlohmann::json clip;
    double rmse, above_4lsb, unclipped_at_least;
    bool perspective_too;  // each view costs ~0.2 s a variant on llvmpipe (a stencil mark per slice)
  };
  const Clip clips[] = {
      {"blob", 32, 0.5, {{"box", {{"min", {0.0, -1.5, 0.0}}, {"max", {1.5, 1.5, 1.5}}}}}, 3.6, 0.032, 6.2, true},
      {"blob", 32, 0.5, {{"sphere", {{"center", {0.2, 0.1, 0.3}}, {"radius", 0.3}}}, {"keep", "inside"}},
       4.7, 0.008, 14.0, false},
      {"marschner-lobb", 41, 0.5, {{"sphere", {{"center", {0.0, 0.0, 0.2}}, {"radius", 0.5}}}}, 32.0, 0.31, 0.0, false},
      {"sphere", 32, 0.6928, {{"box", {{"min", {-2.0, 0.3, -2.0}}, {"max", {2.0, 2.0, 2.0}}}}},
       20.5, 0.052, 37.0, true},
  };
  for (const Clip& c : clips)
    for (bool perspective : {false, true}) {
      if (perspective && !c.perspective_too) continue;
      nlohmann::json extra = {{"mode", "iso"}, {"iso", {{"value", c.iso}}}, {"clip", c.clip},
                              {"shading", {{"model", "phong"}, {"specular", 0.0}}}};
      if (perspective) extra["camera"] = {{"azimuth", 30}, {"elevation", 20}, {"projection", "perspective"}};
      const Scene scene = test::phantom_scene(c.phantom, c.size, 128, extra);
      Scene unclipped = scene;
      unclipped.clip.reset();
      const Image reference = test::render(scene, "raycast");
      const Image reference_unclipped = test::render(unclipped, "raycast");
      for (const char* shading : {"gradient", "gradientless"}) {
        const Frame f = render_iso(scene, {{"shading", shading}});
        const ImageError e = compare_images(f.image, reference);
        const std::string where =
            std::string(c.phantom) + " " + shading + (perspective ? " perspective" : " orthographic");
        EXPECT_LE(e.rmse_lsb, c.rmse) << where;
        EXPECT_LE(e.fraction_above_4lsb, c.above_4lsb) << where;
        EXPECT_GE(compare_images(f.image, reference_unclipped).rmse_lsb, c.unclipped_at_least) << where;
      }
    }
}

// Without shading the pixel is the iso colour: only coverage can differ. Blob and sphere at 96^2:
// measured RMSE 0.00 LSB (the same pixels covered); gate 0.5 LSB, a few silhouette pixels. The
// unshaded variant uploads one channel, like gradient-less.
TEST(GlIso, UnshadedIsTheIsoColour) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const auto& [phantom, iso] : {std::pair{"blob", 0.5}, std::pair{"sphere", 0.3464}}) {
    const Scene scene = iso_scene(phantom, 32, 96, iso, false, false);
    const Image reference = test::render(scene, "raycast");
    const Frame f = render_iso(scene, {});
    EXPECT_LE(compare_images(f.image, reference).rmse_lsb, 0.5) << phantom;
    EXPECT_EQ(f.texture_bytes, 32u * 32 * 32 * 2) << phantom;
  }
}

// The iso-value is a uniform read per frame: a frame after changing it, without prepare(), is the
// same image as a fresh renderer's (bit for bit: the same textures, the same passes).
TEST(GlIso, IsoValueChangesNeedNoPrepare) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const char* shading : {"gradient", "gradientless"}) {
    Scene scene = iso_scene("marschner-lobb", 41, 96, 0.5, true, false);
    MethodOptions mo;
    mo.json = {{"shading", shading}};
    gl::GlIsoRenderer renderer(gl::parse_gl_iso_options(mo));
    renderer.prepare(scene);
    FrameStats stats;
    const Image at_05 = renderer.render(scene.view(), stats);
    scene.iso_value = 0.3f;
    const Image at_03 = renderer.render(scene.view(), stats);
    const Frame fresh = render_iso(scene, {{"shading", shading}});
    EXPECT_TRUE(test::bit_identical(at_03, fresh.image)) << shading;
    EXPECT_GT(compare_images(at_03, at_05).rmse_lsb, 10.0) << shading << ": the iso change must show";  // 55-65
  }
}

// The multi-pass method (004 §3, Figure 7) on the sphere at r = 0.6, where every ray enters inside
// the surface (s >= iso outside the ball): "both" shows the ball (MatchesTheExactIsoSurface);
// "interior" is the same passes without the exterior one, so the same image; the single pass
// ("exterior") stops at the first sample, the box's cut face: a cap over the whole box, its depth
// within one step of the entry point.
TEST(GlIso, InteriorAndExteriorOfASurfaceTouchingTheBoundary) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const char* shading : {"gradient", "gradientless"}) {
    const Scene scene = iso_scene("sphere", 32, 96, 0.3464, true, false);
    const View view = scene.view();
    const ReferenceHits ref = reference_hits(scene, view);
    const Frame both = render_iso(scene, {{"shading", shading}});
    const Frame interior = render_iso(scene, {{"shading", shading}, {"side", "interior"}});
    const Frame exterior = render_iso(scene, {{"shading", shading}, {"side", "exterior"}});
    EXPECT_TRUE(test::bit_identical(both.image, interior.image)) << shading;
    const double step = 0.5 * scene.reference_length;
    std::size_t entering = 0, capped = 0;
    for (std::size_t i = 0; i < ref.t_in.size(); ++i) {
      if (!std::isfinite(ref.t_in[i])) continue;
      ++entering;
      const double along = exterior.hits[i] - ref.t_in[i];
      if (along >= 0.0 && along <= step) ++capped;  // orthographic: the planes are `step` apart on the ray
    }
    // Measured: 4981 of 5012 entering rays capped; the others graze the box's silhouette, where
    // no slice sample lies within one step of the entry. The caps' RMSE against "both": 98-102.
    EXPECT_GE(static_cast<double>(capped), 0.98 * static_cast<double>(entering)) << shading;
    EXPECT_GT(compare_images(exterior.image, both.image).rmse_lsb, 20.0) << shading << ": the caps must show";
  }
  // The sphere at r = 1.2 has both kinds of ray: inside is the box's corners. The interior pass
  // alone covers the rays that start inside and leave the surface before the box, with the pixels
  // of "both" there, and leaves the others background. Which rays start inside: the first slice
  // sample decides ("slices", the paper's), or the entry point ("faces", the reference's rule).
  // Measured at 96^2 (1702 such rays): "faces" 0 differ; "slices" 65 (3.8%), where the surface
  // crosses the first slice spacing behind the box.
  const Scene scene = iso_scene("sphere", 32, 96, 0.6928, true, false);
  const ReferenceHits ref = reference_hits(scene, scene.view());
  for (const char* boundary : {"slices", "faces"}) {
    const Frame both = render_iso(scene, {{"boundary", boundary}});
    const Frame interior = render_iso(scene, {{"side", "interior"}, {"boundary", boundary}});
    std::size_t expected = 0, covered = 0, agree = 0, differ = 0;
    for (std::size_t i = 0; i < ref.t.size(); ++i) {
      const bool hit = std::isfinite(interior.hits[i]), leaves = ref.starts_inside[i] && std::isfinite(ref.t[i]);
      expected += leaves;
      covered += hit;
      if (hit) agree += interior.image.pixels()[i] == both.image.pixels()[i];
      differ += hit != leaves;
    }
    EXPECT_GT(expected, 1000u) << "the scene must have rays that leave the surface";
    EXPECT_EQ(agree, covered) << boundary;
    const double allowed = std::string(boundary) == "faces" ? 0.002 : 0.05;
    EXPECT_LE(static_cast<double>(differ), allowed * static_cast<double>(expected)) << boundary;
  }
}

// Bricks (max_texture_size, HARD-CASES #9) share their boundary voxel planes and each fragment or
// pixel-texture lookup is owned by one brick, so a bricked frame takes the same samples. Measured
// (27 bricks of 16^3 for 41^3): max 0.002 LSB orthographic, 0.005 perspective, both variants
// (texture coordinates computed per brick round differently); gate 0.1 LSB.
TEST(GlIso, BricksMatchOneTexture) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const char* shading : {"gradient", "gradientless"})
    for (bool perspective : {false, true}) {
      const Scene scene = iso_scene("marschner-lobb", 41, 96, 0.5, true, perspective);
      const Frame whole = render_iso(scene, {{"shading", shading}});
      const Frame bricked = render_iso(scene, {{"shading", shading}, {"max_texture_size", 16}});
      EXPECT_LE(compare_images(bricked.image, whole.image).max_abs_lsb, 0.1) << shading << perspective;
      EXPECT_EQ(bricked.texture_bytes > whole.texture_bytes, true) << "bricks repeat their boundary planes";
    }
}

// The two variants' textures: RGBA (encoded unit gradient + value) against one channel, the
// quarter the paper promises, in the volume's own width for integer data.
TEST(GlIso, GradientlessUsesAQuarterOfTheMemory) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = iso_scene("blob", 32, 48, 0.5, true, false);
  const Frame gradient = render_iso(scene, {{"shading", "gradient"}});
  const Frame gradientless = render_iso(scene, {{"shading", "gradientless"}});
  EXPECT_EQ(gradient.texture_bytes, 32u * 32 * 32 * 4 * 2);  // float phantom: 16 bits per channel
  EXPECT_EQ(gradientless.texture_bytes, 32u * 32 * 32 * 2);
  EXPECT_EQ(render_iso(scene, {{"shading", "gradient"}, {"bits", 8}}).texture_bytes, 32u * 32 * 32 * 4);
}

// Integer volumes go up raw in their own width (R8/RGBA8, R16/RGBA16) and are normalised in the
// shader with the scene's window. 8-bit Marschner-Lobb: the values themselves are quantised, so
// the reference sees the same data; gates as MarschnerLobb05 (measured RMSE 26.3 / 24.3 uint8
// gradient / gradient-less, 26.4 / 23.6 uint16; coverage 0.58%, 0.59%).
TEST(GlIso, IntegerVolumesMatchTheReference) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene base = iso_scene("marschner-lobb", 41, 128, 0.5, true, false);
  for (ScalarType type : {ScalarType::kUint8, ScalarType::kUint16}) {
    const double top = type == ScalarType::kUint8 ? 255.0 : 65535.0;
    Volume v(base.volume->dims(), type, base.volume->spacing(), base.volume->origin());
    for (std::size_t i = 0; i < v.voxel_count(); ++i) v.set_value(i, base.volume->value(i) * top * 0.8 + 7);
    Scene scene = base;
    scene.volume = std::make_shared<Volume>(std::move(v));
    scene.window = ValueWindow{7.0, 7.0 + 0.8 * top};
    const Image reference = test::render(scene, "raycast");
    for (const char* shading : {"gradient", "gradientless"}) {
      const Frame f = render_iso(scene, {{"shading", shading}});
      const ImageError e = compare_images(f.image, reference);
      EXPECT_LE(e.rmse_lsb, 32.0) << to_string(type) << " " << shading;
      const DepthError d =
          depth_error(f.hits, reference_hits(scene, scene.view()).t, scene.view(), 0.5 * scene.reference_length);
      EXPECT_LE(d.coverage_mismatch, 0.009) << to_string(type) << " " << shading;
      const std::size_t channel = type == ScalarType::kUint8 ? 1 : 2;
      EXPECT_EQ(f.texture_bytes, 41u * 41 * 41 * channel * (std::string(shading) == "gradient" ? 4 : 1));
    }
  }
}

// gl-iso drops Phong's specular term (the paper's shading is ambient + diffuse). Against the
// full-Phong reference (specular 0.25, shininess 32, the defaults; a headlight, so the highlight
// sits where the surface faces the eye) the missing highlight costs, measured at 128^2:
// Marschner-Lobb 26.4 -> 28.5 LSB RMSE (gradient), 23.6 -> 24.6 (gradient-less); blob 1.5 -> 2.0,
// 1.3 -> 1.9. Gates: the specular-free error as MatchesTheExactIsoSurface, the highlight's cost
// at least 0.3 LSB (it is missing) and at most its measured value + 1.5.
TEST(GlIso, DroppedSpecularCostsTheHighlight) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const auto& [phantom, size, without_gate, cost] :
       {std::tuple{"marschner-lobb", 41, 32.0, 2.1}, std::tuple{"blob", 32, 2.8, 0.6}}) {
    const Scene scene = iso_scene(phantom, size, 128, 0.5, true, false, 0.25);
    Scene diffuse_only = scene;
    diffuse_only.shading.specular = 0.0f;
    const Frame f = render_iso(scene, {});
    const double with_highlight = compare_images(f.image, test::render(scene, "raycast")).rmse_lsb;
    const double without = compare_images(f.image, test::render(diffuse_only, "raycast")).rmse_lsb;
    EXPECT_LE(without, without_gate) << phantom;
    EXPECT_GE(with_highlight - without, 0.3) << phantom;
    EXPECT_LE(with_highlight - without, cost + 1.5) << phantom;
  }
}

// Volumes with an extent of 1 span no cells (docs/optical-model.md): the background, no GL pass.
TEST(GlIso, EmptyDomainIsTheBackground) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  Scene scene = test::scene_for(Volume(glm::ivec3(1, 16, 16), ScalarType::kFloat32), 32, 32);
  scene.mode = Mode::kIso;
  scene.background = glm::vec4(0.1f, 0.2f, 0.3f, 1.0f);
  const Frame f = render_iso(scene, {});
  for (const auto& px : f.image.pixels()) ASSERT_EQ(px, scene.background);
  for (float t : f.hits) ASSERT_TRUE(std::isinf(t));
}

TEST(GlIso, RejectsBadInput) {
  auto options = [](const nlohmann::json& j) {
    MethodOptions mo;
    mo.json = j.is_null() ? nlohmann::json::object() : j;
    mo.file = "s.json";
    return gl::parse_gl_iso_options(mo);
  };
  using test::input_error;
  EXPECT_EQ(input_error([&] { options({{"shadng", "gradient"}}); }).find("s.json: method: unknown key \"shadng\""), 0u);
  EXPECT_NE(input_error([&] { options({{"shading", "phong"}}); }).find("method.shading"), std::string::npos);
  EXPECT_NE(input_error([&] { options({{"side", "inside"}}); }).find("method.side"), std::string::npos);
  EXPECT_NE(input_error([&] { options({{"bits", 12}}); }).find("method.bits: must be 8 or 16"), std::string::npos);
  EXPECT_NE(input_error([&] { options({{"step", 0}}); }).find("method.step"), std::string::npos);
  EXPECT_NE(input_error([&] { options({{"difference_step", 0.5}}); }).find("method.difference_step: is used only"),
            std::string::npos);
  EXPECT_NE(input_error([&] { options({{"shading", "gradientless"}, {"gain", -1}}); }).find("method.gain"),
            std::string::npos);
  EXPECT_NE(input_error([&] { options({{"side", "exterior"}, {"boundary", "faces"}}); }).find("method.boundary"),
            std::string::npos);
  EXPECT_NO_THROW(options({{"shading", "gradientless"}, {"difference_step", 0.5}, {"gain", 2}, {"bits", 8}}));
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  gl::GlIsoRenderer renderer(options({}));
  Scene dvr = iso_scene("blob", 16, 16, 0.5, false, false);
  dvr.mode = Mode::kDvr;
  EXPECT_EQ(input_error([&] { renderer.prepare(dvr); }),
            "<test>: mode: gl-iso renders iso-surfaces (mode \"iso\"), not \"dvr\"");
  // Pass 1 needs the box's front faces: an eye inside the box is refused, not rendered wrong.
  Scene inside = iso_scene("blob", 16, 16, 0.5, false, true);
  inside.camera.eye = glm::dvec3(0.0, 0.0, 0.5);
  renderer.prepare(inside);
  FrameStats stats;
  EXPECT_NE(input_error([&] { renderer.render(inside.view(), stats); }).find("camera: gl-iso needs the volume's box in front"),
            std::string::npos);
  const Scene mesh = parse_scene(
      nlohmann::json::parse(R"({"mesh": {"phantom": "structured", "size": 5}, "mode": "iso"})"), "<test>", ".");
  EXPECT_NE(input_error([&] { renderer.prepare(mesh); }).find("gl-iso renders volumes"), std::string::npos);
}

}  // namespace
}  // namespace hvr

