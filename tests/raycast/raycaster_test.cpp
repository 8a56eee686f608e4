// Reference ray caster: closed-form scenes, grid vs continuous agreement, convergence with grid
// size, determinism across thread counts, exact empty-space skipping, iso-surface edge cases.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "core/metrics.h"
#include "raycast/ray_march.h"
#include "tests/support/scenes.h"

namespace hvr {
namespace {

using test::render;
using test::scene_for;

// Chord length of a world ray through the box [lo, hi] (independent slab test, double).
double chord(const Ray& r, glm::dvec3 lo, glm::dvec3 hi) {
  double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (r.direction[a] == 0.0) {
      if (r.origin[a] < lo[a] || r.origin[a] > hi[a]) return 0.0;
      continue;
    }
    double u = (lo[a] - r.origin[a]) / r.direction[a], v = (hi[a] - r.origin[a]) / r.direction[a];
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
  }
  return std::max(0.0, t1 - t0);
}

Volume constant_volume(int n, float value) {
  Volume v(glm::ivec3(n), ScalarType::kFloat32);
  for (auto& x : v.values<float>()) x = value;
  return v;
}

class HomogeneousCube : public ::testing::TestWithParam<std::pair<double, double>> {};

// Homogeneous medium: I = C (1 - (1 - a)^(L / ref)) for the exact chord L, at every angle
// (HARD-CASES #2). The partial first and last segments make the chord exact, so the only error is
// float compositing over ~L/step samples: well under 1e-5 (0.003 LSB).
TEST_P(HomogeneousCube, MatchesChordFormulaAtEveryAngle) {
  const auto [azimuth, elevation] = GetParam();
  Scene scene = scene_for(constant_volume(9, 1.0f), 48, 48);
  scene.transfer_function = TransferFunction({{0.0, {0.8, 0.6, 0.4, 0.3}}});
  scene.camera.azimuth_deg = azimuth;
  scene.camera.elevation_deg = elevation;
  for (double step : {1.0, 0.37, 0.25}) {
    const Image image = render(scene, "raycast", {{"step", step}});
    const View view = scene.view();
    double worst = 0.0;
    for (int y = 0; y < image.height(); ++y)
      for (int x = 0; x < image.width(); ++x) {
        const double l = chord(view.pixel_ray(x + 0.5, y + 0.5), glm::dvec3(0.0), glm::dvec3(8.0));
        const double alpha = 1.0 - std::pow(1.0 - 0.3, l);
        const glm::dvec4 expected(0.8 * alpha, 0.6 * alpha, 0.4 * alpha, alpha);
        for (int c = 0; c < 4; ++c) worst = std::max(worst, std::abs(image.at(x, y)[c] - expected[c]));
      }
    EXPECT_LE(worst, 1e-5) << "azimuth " << azimuth << " elevation " << elevation << " step " << step;
  }
}

INSTANTIATE_TEST_SUITE_P(Views, HomogeneousCube,
                         ::testing::Values(std::pair{0.0, 0.0}, std::pair{30.0, 0.0}, std::pair{45.0, 0.0},
                                           std::pair{45.0, 35.26438968}, std::pair{90.0, 0.0},
                                           std::pair{45.0 + 1e-6, 0.0}, std::pair{10.0, 89.9}));

// Trilinear interpolation reproduces a linear field exactly, so on the ramp the grid and the
// continuous function give the same samples up to float rounding (~1e-7 per sample, ~1e-5 over a
// ray): 0.05 LSB.
TEST(Raycast, GridMatchesAnalyticOnLinearRamp) {
  Scene scene = test::phantom_scene("ramp", 17, 64, {{"camera", {{"azimuth", 30}, {"elevation", 20}}}});
  const Image grid = render(scene, "raycast", {{"step", 0.25}});
  const Image analytic = render(scene, "raycast-analytic", {{"step", 0.25}});
  const ImageError e = compare_images(grid, analytic);
  EXPECT_LE(e.max_abs_lsb, 0.05);
  EXPECT_GT(grid.at(32, 32).a, 0.05f) << "the ramp scene must not be empty";
}

// The reconstruction error of the trilinear grid against the continuous Marschner–Lobb signal
// falls as the grid is refined (same world step and reference length for every size, so only the
// grid changes).
TEST(Raycast, MarschnerLobbErrorFallsAsGridGrows) {
  double previous = std::numeric_limits<double>::infinity();
  for (int size : {21, 41, 81}) {
    Scene scene = test::phantom_scene("marschner-lobb", size, 96);
    scene.reference_length = 0.05;
    const Image grid = render(scene, "raycast", {{"step", 0.25}});
    const Image analytic = render(scene, "raycast-analytic", {{"step", 0.25}});
    const double rmse = compare_images(grid, analytic).rmse_lsb;
    EXPECT_LT(rmse, previous) << "size " << size;
    previous = rmse;
  }
}

// Same scene, 1 and 2 threads: bit-identical in every mode (each pixel is one thread's work).
TEST(Raycast, DeterministicAcrossThreadCounts) {
  for (const char* mode : {"dvr", "mip", "iso"}) {
    Scene scene = test::phantom_scene("marschner-lobb", 41, 80, {{"mode", mode}, {"shading", {{"model", "phong"}}}});
    const Image one = render(scene, "raycast", {{"step", 0.3}}, 1);
    const Image two = render(scene, "raycast", {{"step", 0.3}}, 2);
    EXPECT_TRUE(test::bit_identical(one, two)) << mode;
  }
}

// Skipped blocks have zero opacity everywhere inside, so skipping changes no pixel, while doing
// less work.
TEST(Raycast, EmptySpaceSkippingIsExact) {
  Scene scene = test::phantom_scene("blob", 64, 64);
  scene.transfer_function = TransferFunction({{0.0, {0, 0, 0, 0}}, {0.3, {1, 0.5, 0.2, 0}}, {1.0, {1, 1, 1, 0.6}}});
  FrameStats plain, skipped;
  const Image a = render(scene, "raycast", {{"step", 0.25}}, 0, &plain);
  const Image b = render(scene, "raycast", {{"step", 0.25}, {"empty_space_skipping", true}}, 0, &skipped);
  EXPECT_TRUE(test::bit_identical(a, b));
  EXPECT_LT(skipped.samples, plain.samples / 2) << "most of the blob volume is transparent";
}

// Early termination at A_t leaves at most (1 - A_t) of the light behind: 0.51 LSB at 0.998
// (HARD-CASES §2.2).
TEST(Raycast, EarlyTerminationErrorIsBounded) {
  Scene scene = test::phantom_scene("marschner-lobb", 41, 64);
  scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0.2}}, {1.0, {1, 0.5, 0.5, 0.9}}});
  const Image full = render(scene, "raycast", {{"step", 0.25}});
  const Image ert = render(scene, "raycast", {{"step", 0.25}, {"early_termination", 0.998}});
  EXPECT_LE(compare_images(ert, full).max_abs_lsb, (1.0 - 0.998) * 255.0 + 1e-3);
}

// Zero gradient (a constant volume): the documented fallback normal is the view direction, so a
// headlight gives colour * (ambient + diffuse) + specular.
TEST(Raycast, ZeroGradientUsesViewDirectionNormal) {
  Scene scene = scene_for(constant_volume(5, 2.0f), 16, 16);
  scene.transfer_function = TransferFunction({{0.0, {0.5, 0.4, 0.3, 0.5}}});
  scene.shading.enabled = true;
  const Image image = render(scene, "raycast", {{"step", 0.25}});
  const Ray r = scene.view().pixel_ray(8.5, 8.5);
  const double l = chord(r, glm::dvec3(0.0), glm::dvec3(4.0));
  const double alpha = 1.0 - std::pow(0.5, l);
  const auto& sh = scene.shading;
  const double k = sh.ambient + sh.diffuse;
  EXPECT_NEAR(image.at(8, 8).r, (0.5 * k + sh.specular) * alpha, 1e-5);
  EXPECT_NEAR(image.at(8, 8).b, (0.3 * k + sh.specular) * alpha, 1e-5);
  EXPECT_NEAR(image.at(8, 8).a, alpha, 1e-6);
}

// A thin shell crossed between two samples: the ridge s >= 0.99 is 0.02 voxels wide, so samples
// every 0.25 voxels miss it, but the exact cell intersection hits every ray, at x = 2.01.
TEST(RaycastIso, FindsThinShellBetweenSamples) {
  Volume v(glm::ivec3(5, 3, 3), ScalarType::kFloat32);
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j) v.set_value(v.index(2, j, k), 1.0);
  Scene scene = scene_for(std::move(v), 32, 32);
  scene.mode = Mode::kIso;
  scene.iso_value = 0.99f;
  scene.camera.azimuth_deg = 90.0;  // eye on +x, rays along -x
  const Image image = render(scene, "raycast");
  const View view = scene.view();
  int inside_domain = 0, covered = 0;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const Ray r = view.pixel_ray(x + 0.5, y + 0.5);
      if (chord(r, glm::dvec3(0.0), glm::dvec3(4.0, 2.0, 2.0)) <= 0.0) {
        EXPECT_EQ(image.at(x, y).a, 0.0f) << "outside the domain";
        continue;
      }
      ++inside_domain;
      covered += image.at(x, y).a == 1.0f;
      raycast::GridField field(*scene.volume, scene.window, false);
      raycast::IndexRay ray{r.origin, r.direction, r.direction};
      const auto span = raycast::clip_to_box(ray, field.upper(), 0.0);
      std::uint64_t cells = 0;
      const auto t = raycast::first_hit_grid(field, ray, span, 0.99f, cells);
      ASSERT_TRUE(t.has_value());
      EXPECT_NEAR((r.origin + *t * r.direction).x, 2.01, 1e-6);
    }
  EXPECT_GT(inside_domain, 100);
  EXPECT_EQ(covered, inside_domain);
}

// Iso-value equal to the voxel values of a plateau (HARD-CASES #5): inside means s >= iso, so the
// plateau's boundary is the surface; rays over the plateau hit its top face exactly, and the
// coverage is the plateau's projection (pixel centres in [2, 5]^2), for iso 128 and 127.5.
TEST(RaycastIso, IsoEqualToPlateauValue) {
  Volume v(glm::ivec3(8), ScalarType::kUint8);
  for (int k = 2; k <= 5; ++k)
    for (int j = 2; j <= 5; ++j)
      for (int i = 2; i <= 5; ++i) v.set_value(v.index(i, j, k), 128);
  for (double iso_raw : {128.0, 127.5}) {
    Scene scene = scene_for(Volume(v), 56, 56);
    scene.window = ValueWindow{0.0, 255.0};
    scene.mode = Mode::kIso;
    scene.iso_value = static_cast<float>(iso_raw / 255.0);
    const Image image = render(scene, "raycast");
    EXPECT_EQ(image.non_finite_count(), 0u);
    const View view = scene.view();
    raycast::GridField field(*scene.volume, scene.window, false);
    // Where the iso level crosses the ramp between voxels 1 and 2 (and 5 and 6).
    const double edge = 1.0 + iso_raw / 128.0, far_edge = 6.0 - iso_raw / 128.0;
    for (int y = 0; y < 56; ++y)
      for (int x = 0; x < 56; ++x) {
        const Ray r = view.pixel_ray(x + 0.5, y + 0.5);
        const bool expect = r.origin.x >= edge && r.origin.x <= far_edge && r.origin.y >= edge && r.origin.y <= far_edge;
        EXPECT_EQ(image.at(x, y).a == 1.0f, expect) << "pixel " << x << "," << y << " iso " << iso_raw;
        if (expect) {
          raycast::IndexRay ray{r.origin, r.direction, r.direction};
          std::uint64_t cells = 0;
          const auto t = raycast::first_hit_grid(field, ray, raycast::clip_to_box(ray, field.upper(), 0.0),
                                                 scene.iso_value, cells);
          ASSERT_TRUE(t.has_value());
          // s rises from 0 at z = 6 to 128 at z = 5: the level iso is reached at z = 6 - iso/128.
          EXPECT_NEAR((r.origin + *t * r.direction).z, 6.0 - iso_raw / 128.0, 1e-5);
        }
      }
  }
}

// Every voxel at or above an iso-value that some of them equal: the whole domain is inside, so no
// ray crosses the surface and nothing shows. Between the 128 plateau and a brighter block the ray's
// cubic, expanded, rounds the exact 0 at the 128 faces to just below it; the old code saw crossings
// there (hvr stress case 5: 0.32% of the pixels); a cell whose corners all lie on one side is now
// taken as wholly on it.
TEST(RaycastIso, NoCrossingsInsideAPlateauAtTheIsoValue) {
  Volume v(glm::ivec3(12), ScalarType::kUint8);
  for (int k = 0; k < 12; ++k)
    for (int j = 0; j < 12; ++j)
      for (int i = 0; i < 12; ++i) {
        const bool block = i >= 3 && i <= 7 && j >= 2 && j <= 8 && k >= 4;
        v.set_value(v.index(i, j, k), block ? 255 : (i + j) % 5 == 0 ? 200 : 128);
      }
  int shown = 0;
  for (const double azimuth : {30.0, 55.0, 120.0}) {
    Scene scene = scene_for(Volume(v), 64, 64);
    scene.window = ValueWindow{0.0, 255.0};
    scene.mode = Mode::kIso;
    scene.iso_value = static_cast<float>(128.0 / 255.0);
    scene.camera.azimuth_deg = azimuth;
    scene.camera.elevation_deg = 20.0;
    const Image image = render(scene, "raycast");
    for (const auto& p : image.pixels()) shown += p.a != 0.0f;
  }
  EXPECT_EQ(shown, 0);
}

// Empty and tiny volumes (HARD-CASES #17): no cell, or nothing opaque, gives exactly the background.
TEST(Raycast, TinyAndEmptyVolumesGiveTheBackground) {
  const glm::vec4 background(0.1f, 0.2f, 0.05f, 0.5f);
  for (glm::ivec3 dims : {glm::ivec3(1), glm::ivec3(1, 16, 16), glm::ivec3(16)}) {
    for (const Mode mode : {Mode::kDvr, Mode::kMip, Mode::kIso}) {
      Scene scene = scene_for(Volume(dims, ScalarType::kUint8), 24, 24);
      scene.background = background;
      scene.mode = mode;
      scene.iso_value = 0.5f;
      scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0}}, {1.0, {1, 1, 1, 1}}});
      const Image image = render(scene, "raycast");
      for (const auto& p : image.pixels()) ASSERT_EQ(p, background) << "dims " << dims.x << "x" << dims.y << "x" << dims.z;
    }
  }
}

// NaN and Inf voxels (HARD-CASES #16) never reach the image: the render equals that of the volume
// sanitised by hand under the documented policy (NaN, -Inf -> low end; +Inf -> high end).
TEST(Raycast, NonFiniteVoxelsFollowTheSanitisingPolicy) {
  auto ph = phantoms::make_phantom("marschner-lobb", 33);
  Volume dirty = ph.volume, clean = ph.volume;
  for (std::size_t i = 0; i < dirty.voxel_count(); i += 97) {
    const double bad = (i / 97) % 3 == 0 ? std::nan("") : (i / 97) % 3 == 1 ? INFINITY : -INFINITY;
    dirty.set_value(i, bad);
    clean.set_value(i, std::isnan(bad) || bad < 0 ? 0.0 : 1.0);
  }
  for (const Mode mode : {Mode::kDvr, Mode::kMip, Mode::kIso}) {
    Scene a = scene_for(std::move(Volume(dirty)), 48, 48), b = scene_for(Volume(clean), 48, 48);
    a.window = b.window = ValueWindow{0.0, 1.0};
    a.mode = b.mode = mode;
    a.shading.enabled = b.shading.enabled = true;
    const Image ia = render(a, "raycast"), ib = render(b, "raycast");
    EXPECT_EQ(ia.non_finite_count(), 0u);
    EXPECT_TRUE(test::bit_identical(ia, ib)) << to_string(mode);
  }
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// MIP on the grid is exact per trilinear cell: a ridge s = 1 on the plane x = 2 (0 one voxel
// away), seen obliquely, gives every ray crossing the plane inside the domain exactly the class
// of s = 1, where samples every 0.25 voxels would land beside the peak.
TEST(Raycast, MipIsExactPerCell) {
  Volume v(glm::ivec3(5, 5, 5), ScalarType::kFloat32);
  for (int k = 0; k < 5; ++k)
    for (int j = 0; j < 5; ++j) v.set_value(v.index(2, j, k), 1.0);
  Scene scene = scene_for(std::move(v), 40, 40);
  scene.mode = Mode::kMip;
  scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0}}, {1.0, {1, 1, 1, 1}}});
  scene.camera.azimuth_deg = 60.0;
  scene.camera.elevation_deg = 10.0;
  const Image image = render(scene, "raycast");
  const View view = scene.view();
  int crossing = 0;
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) {
      const Ray r = view.pixel_ray(x + 0.5, y + 0.5);
      if (r.direction.x == 0.0) continue;
      const glm::dvec3 p = r.origin + ((2.0 - r.origin.x) / r.direction.x) * r.direction;  // on x = 2
      if (p.y < 0.05 || p.y > 3.95 || p.z < 0.05 || p.z > 3.95) continue;
      ++crossing;
      EXPECT_NEAR(image.at(x, y).a, 1.0f, 1e-6f) << x << "," << y;
    }
  EXPECT_GT(crossing, 200);
}

// LMIP and DMIP on a ray along -z through a column whose profile is known: values at the voxel
// centres, linear in between (trilinear on a field constant in x and y).
TEST(Raycast, LocalAndDepthShadedMipFollowTheirDefinitions) {
  const float front_to_back[7] = {0.2f, 0.6f, 0.4f, 0.9f, 0.5f, 0.3f, 0.1f};  // z = 6, 5, ..., 0
  Volume v(glm::ivec3(3, 3, 7), ScalarType::kFloat32);
  for (int k = 0; k < 7; ++k)
    for (int j = 0; j < 3; ++j)
      for (int i = 0; i < 3; ++i) v.set_value(v.index(i, j, k), front_to_back[6 - k]);
  Scene scene = scene_for(std::move(v), 8, 8);
  scene.window = ValueWindow{0.0, 1.0};
  scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0}}, {1.0, {1, 1, 1, 1}}});  // alpha = value
  scene.camera.eye = glm::dvec3(1.0, 1.0, 20.0);
  scene.camera.target = glm::dvec3(1.0, 1.0, 3.0);
  scene.camera.zoom = 4.0;  // every pixel's ray crosses the column
  auto profile = [&](double z) {  // the field along the ray
    const double k = std::clamp(z, 0.0, 6.0);
    const int k0 = std::min(static_cast<int>(k), 5);
    const double f = k - k0;
    return (1.0 - f) * front_to_back[6 - k0] + f * front_to_back[5 - k0];
  };
  // Samples 0.01 apart miss a peak by at most slope * step = 0.5 * 0.01 in value.
  const nlohmann::json fine = {{"step", 0.01}};
  const float tolerance = 0.006f;
  scene.mode = Mode::kLmip;
  for (const auto& [threshold, expected] : {std::pair{0.5f, 0.6f}, {0.7f, 0.9f}, {0.95f, 0.9f}, {0.1f, 0.6f}}) {
    scene.lmip.threshold = threshold;
    const Image image = render(scene, "raycast", fine);
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) ASSERT_NEAR(image.at(x, y).a, expected, tolerance) << "threshold " << threshold;
  }
  scene.mode = Mode::kDmip;
  scene.dmip = {1.0f, 0.2f};
  // Depth: t from the eye, the weight from 1 at the bounding sphere's near side to 0.2 at its far side.
  const double radius = 0.5 * std::sqrt(2.0 * 2.0 + 2.0 * 2.0 + 6.0 * 6.0), t_front = 17.0 - radius;
  double expected = 0.0;
  for (double z = 0.0; z <= 6.0; z += 1e-4) {
    const double w = 1.0 + (0.2 - 1.0) * ((20.0 - z) - t_front) / (2.0 * radius);
    expected = std::max(expected, profile(z) * w);
  }
  const Image dmip = render(scene, "raycast", fine);
  EXPECT_NEAR(dmip.at(4, 4).a, expected, tolerance);
  // The weighted maximum is the 0.9 peak at weight 0.6 (0.54), not the plain 0.9, and it beats the
  // nearer 0.6 peak at weight 0.84 (0.505).
  EXPECT_NEAR(expected, 0.54, 1e-3);
}

}  // namespace
}  // namespace hvr
