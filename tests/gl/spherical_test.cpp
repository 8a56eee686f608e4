// Spherical domains (004 §2, docs/spherical.md): the world <-> index mapping, the atmosphere
// phantom, raycast's grid against the analytic function, slice3d's pixel-texture slicer against
// raycast, and the refusals.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/metrics.h"
#include "core/spherical_domain.h"
#include "gl/context.h"
#include "gl/slice3d_renderer.h"
#include "raycast/spherical_field.h"
#include "tests/support/expect.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;
using test::input_error;

constexpr double kDeg = std::numbers::pi / 180.0;

// Low opacity per reference length (one radial voxel), so that rays see through the shell and
// the storms behind it count too.
const nlohmann::json kTransferFunction = {{"points",
                                           {{0.0, 0.0, 0.0, 0.0, 0.0},
                                            {0.1, 0.2, 0.4, 1.0, 0.01},
                                            {0.4, 1.0, 0.8, 0.3, 0.04},
                                            {1.0, 1.0, 1.0, 1.0, 0.15}}}};

// The atmosphere phantom (2 * size x size x size voxels), zoomed so the shell fills the image.
Scene atmosphere(int size, int image, double azimuth, double elevation, const nlohmann::json& volume_extra = {},
                 const std::string& mode = "dvr") {
  nlohmann::json doc = {{"volume", {{"phantom", "atmosphere"}, {"size", size}}},
                        {"transfer_function", kTransferFunction},
                        {"mode", mode},
                        {"camera", {{"azimuth", azimuth}, {"elevation", elevation}, {"zoom", 1.6}}},
                        {"image", {{"width", image}, {"height", image}}}};
  if (volume_extra.is_object())
    for (auto it = volume_extra.begin(); it != volume_extra.end(); ++it) doc["volume"][it.key()] = it.value();
  return parse_scene(doc, "<test>", ".");
}

// The worst pixel, for failure messages; writes actual, expected and diff PNGs into the build tree.
std::string describe_failure(const Image& actual, const Image& expected, const std::string& name) {
  io::write_image(actual, "spherical_" + name + "_actual.png");
  io::write_image(expected, "spherical_" + name + "_expected.png");
  io::write_image(difference_image(actual, expected), "spherical_" + name + "_diff.png");
  double worst = -1.0;
  int wx = 0, wy = 0;
  for (int y = 0; y < expected.height(); ++y)
    for (int x = 0; x < expected.width(); ++x)
      for (int c = 0; c < 4; ++c) {
        const double d = std::abs(actual.at(x, y)[c] - expected.at(x, y)[c]);
        if (d > worst) { worst = d; wx = x; wy = y; }
      }
  const glm::vec4 a = actual.at(wx, wy), e = expected.at(wx, wy);
  return name + ": worst pixel (" + std::to_string(wx) + ", " + std::to_string(wy) + ") expected (" +
         std::to_string(e.r) + ", " + std::to_string(e.g) + ", " + std::to_string(e.b) + ", " + std::to_string(e.a) +
         ") observed (" + std::to_string(a.r) + ", " + std::to_string(a.g) + ", " + std::to_string(a.b) + ", " +
         std::to_string(a.a) + ")";
}

// ---- the mapping ----

TEST(SphericalMapping, WorldAndIndexRoundTrip) {
  SphericalDomain d;
  d.center = {0.3, -0.2, 0.1};
  for (const bool full : {true, false}) {
    d.longitude = full ? glm::dvec2(-180.0, 180.0) : glm::dvec2(-40.0, 75.0);
    d.latitude = full ? glm::dvec2(-90.0, 90.0) : glm::dvec2(-20.0, 60.0);
    const SphericalMapping m = make_spherical_mapping(d, {24, 12, 8});
    // Off the shell's faces: a point on a face may come back a rounding error outside.
    for (double i : {1e-6, 0.25, 7.5, 22.9})
      for (double j : {0.5, 5.0, 10.75})
        for (double k : {1e-6, 3.3, 7.0 - 1e-6}) {
          const glm::dvec3 index(i, j, k);
          const auto back = index_from_world(m, world_from_index(m, index));
          ASSERT_TRUE(back.has_value()) << i << " " << j << " " << k;
          EXPECT_NEAR(glm::length(*back - index), 0.0, 1e-9) << i << " " << j << " " << k;
        }
    // Voxel centres at the range ends for latitude and radius (and a partial longitude range).
    EXPECT_NEAR(spherical_from_index(m, {0, 0, 0}).y, d.latitude.x * kDeg, 1e-15);
    EXPECT_NEAR(spherical_from_index(m, {0, 11, 7}).y, d.latitude.y * kDeg, 1e-15);
    EXPECT_NEAR(spherical_from_index(m, {0, 11, 7}).z, d.radius.y, 1e-15);
    const double last_lon = full ? 180.0 - 360.0 / 24 : d.longitude.y;
    EXPECT_NEAR(spherical_from_index(m, {23, 0, 0}).x, last_lon * kDeg, 1e-14);
  }
}

// A full circle is periodic: nx columns 360/nx apart, and the seam cell between column nx - 1 and
// column 0 interpolates them (no duplicated seam column).
TEST(SphericalMapping, FullCircleWrapsAtTheSeam) {
  const glm::ivec3 dims(8, 3, 3);
  Volume v(dims, ScalarType::kFloat32);
  for (int k = 0; k < 3; ++k)
    for (int j = 0; j < 3; ++j) v.set_value(v.index(0, j, k), 1.0);  // column 0, at lon -180
  const SphericalDomain d;
  const raycast::SphericalGridField field(v, {0.0, 1.0}, d);
  const SphericalMapping& m = field.mapping();
  auto at_lon = [&](double lon_deg) { return field.sample(world_from_spherical(m, {lon_deg * kDeg, 0.1, 0.75})); };
  // Column nx - 1 sits at 180 - 45 = 135; halfway to the seam's column 0 (at +-180) the value is 0.5.
  EXPECT_NEAR(at_lon(135.0), 0.0f, 1e-6);
  EXPECT_NEAR(at_lon(157.5), 0.5f, 1e-6);
  EXPECT_NEAR(at_lon(-180.0 + 1e-9), 1.0f, 1e-6);
  EXPECT_NEAR(at_lon(180.0 - 1e-9), 1.0f, 1e-6);
  EXPECT_NEAR(at_lon(-157.5), 0.5f, 1e-6);
  // Just either side of the seam: the wrapped index lies in [0, nx).
  const glm::dvec3 below = index_from_spherical(m, {std::nextafter(-std::numbers::pi, 0.0), 0.0, 0.75});
  const glm::dvec3 above = index_from_spherical(m, {std::numbers::pi, 0.0, 0.75});
  EXPECT_GE(below.x, 0.0);
  EXPECT_LT(above.x, 8.0);
  EXPECT_NEAR(above.x, 0.0, 1e-12);
}

TEST(SphericalMapping, PolesCentreAndOutside) {
  SphericalDomain d;
  d.radius = {0.0, 1.0};
  const SphericalMapping m = make_spherical_mapping(d, {8, 5, 4});
  // On the polar axis longitude is 0 by convention; latitude is +-90, the first and last row.
  const glm::dvec3 north = spherical_from_world(m, {0.0, 0.0, 0.6});
  EXPECT_EQ(north.x, 0.0);
  EXPECT_NEAR(north.y, 90.0 * kDeg, 1e-15);
  EXPECT_NEAR(index_from_spherical(m, north).y, 4.0, 1e-12);
  EXPECT_NEAR(index_from_spherical(m, spherical_from_world(m, {0.0, 0.0, -0.6})).y, 0.0, 1e-12);
  // The centre (inner radius 0) is inside, at latitude 0.
  const auto centre = index_from_world(m, {0.0, 0.0, 0.0});
  ASSERT_TRUE(centre.has_value());
  EXPECT_TRUE(std::isfinite(centre->x) && std::isfinite(centre->y));
  EXPECT_NEAR(centre->z, 0.0, 1e-15);
  EXPECT_FALSE(index_from_world(m, {0.0, 1.01, 0.0}).has_value());  // beyond the outer radius

  // A partial shell: outside its longitude or latitude range is outside the shell.
  d.radius = {0.5, 1.0};
  d.longitude = {-30.0, 60.0};
  d.latitude = {-20.0, 40.0};
  const SphericalMapping p = make_spherical_mapping(d, {10, 7, 4});
  EXPECT_TRUE(index_from_world(p, world_from_spherical(p, {59.9 * kDeg, 0.0, 0.7})).has_value());
  EXPECT_FALSE(index_from_world(p, world_from_spherical(p, {60.1 * kDeg, 0.0, 0.7})).has_value());
  EXPECT_FALSE(index_from_world(p, world_from_spherical(p, {0.0, 40.1 * kDeg, 0.7})).has_value());
  EXPECT_FALSE(index_from_world(p, world_from_spherical(p, {0.0, 0.0, 0.49})).has_value());
  EXPECT_NEAR(index_from_spherical(p, {60.0 * kDeg, 40.0 * kDeg, 1.0}).x, 9.0, 1e-12);
}

// The reference length is the shortest voxel edge at the mid radius on the equator.
TEST(SphericalMapping, ReferenceLengthIsTheShortestVoxelEdge) {
  const SphericalDomain d;  // radius 0.5 .. 1, full sphere
  EXPECT_NEAR(spherical_reference_length(d, {32, 16, 16}), 0.5 / 15, 1e-15);  // radial
  // 4 radial shells: Δr = 1/6 > the longitude arc 0.75 * 2 pi / 32 = 0.147.
  EXPECT_NEAR(spherical_reference_length(d, {32, 8, 4}), 0.75 * 2 * std::numbers::pi / 32, 1e-12);
}

// ---- the phantom ----

TEST(SphericalPhantom, GridSamplesTheFunctionAtVoxelCentres) {
  const Scene s = atmosphere(6, 16, 0, 0);
  ASSERT_TRUE(s.spherical.has_value());
  ASSERT_TRUE(s.analytic);
  EXPECT_EQ(s.volume->dims(), glm::ivec3(12, 6, 6));
  const SphericalMapping m = make_spherical_mapping(*s.spherical, s.volume->dims());
  for (int k : {0, 2, 5})
    for (int j : {0, 3, 5})
      for (int i : {0, 7, 11}) {
        const glm::dvec3 w = world_from_index(m, glm::dvec3(i, j, k));
        EXPECT_FLOAT_EQ(static_cast<float>(s.volume->value(i, j, k)), static_cast<float>(s.analytic->value(w)));
      }
  // Empty outside the shell, and the storm on the seam (lon 180, lat 10, mid shell) is there.
  EXPECT_EQ(s.analytic->value({0.0, 0.0, 0.3}), 0.0);
  EXPECT_EQ(s.analytic->value({0.0, 0.0, 1.2}), 0.0);
  EXPECT_GT(s.analytic->value(world_from_spherical(m, {std::numbers::pi, 10.0 * kDeg, 0.75})), 0.8);
  // The domain is the shell's bounding box, and the reference length the radial spacing.
  glm::dvec3 lo, hi;
  s.domain(lo, hi);
  EXPECT_EQ(lo, glm::dvec3(-1.0));
  EXPECT_EQ(hi, glm::dvec3(1.0));
  EXPECT_NEAR(s.reference_length, 0.5 / 5, 1e-15);
}

// ---- raycast: grid against the continuous function ----

// The grid is trilinear in (lon, lat, r), the function smooth in world space: the error is the
// interpolation error, second order in the voxel size. Same lattice and step for both, so the
// lattice and the shell boundary do not contribute.
TEST(SphericalRaycast, GridConvergesToTheAnalyticFunction) {
  double rmse[2];
  for (int n = 0; n < 2; ++n) {
    const int size = n == 0 ? 16 : 32;
    Scene s = atmosphere(size, 64, -60, 20);
    s.reference_length = 0.5 / 15;  // the same step in world units at both sizes
    const Image grid = test::render(s, "raycast", {{"step", 0.5}});
    const Image exact = test::render(s, "raycast-analytic", {{"step", 0.5}});
    const ImageError e = compare_images(grid, exact);
    rmse[n] = e.rmse_lsb;
    if (std::getenv("HVR_MEASURE")) std::printf("size %d: rmse %.3f max %.3f\n", size, e.rmse_lsb, e.max_abs_lsb);
    // The storms (sigma 0.10-0.16) are the curved part: at size 16 a longitude step at mid radius
    // is 0.15, about one sigma, so h^2 f''/8 is some 10% of a storm's peak. Measured: size 16
    // RMSE 3.51, max 30.6 LSB; size 32 RMSE 0.95, max 10.4 LSB. Gates: about 1.25x.
    const double rmse_gate = n == 0 ? 4.5 : 1.25, max_gate = n == 0 ? 38.0 : 13.0;
    EXPECT_LE(e.rmse_lsb, rmse_gate) << describe_failure(grid, exact, "analytic" + std::to_string(size));
    EXPECT_LE(e.max_abs_lsb, max_gate) << describe_failure(grid, exact, "analytic" + std::to_string(size));
  }
  // Second order: halving the voxels divides the error by about 4 (measured 3.69); at least 3.
  EXPECT_GE(rmse[0] / rmse[1], 3.0);
}

TEST(SphericalRaycast, SameImageForAnyThreadCount) {
  const Scene s = atmosphere(8, 48, 30, 20);
  raycast::register_methods();
  const Image one = test::render(s, "raycast", {{"step", 0.5}}, 1);
  const Image two = test::render(s, "raycast", {{"step", 0.5}}, 2);
  EXPECT_TRUE(test::bit_identical(one, two));
}

// ---- slice3d: the pixel-texture slicer against raycast ----

class SphericalSlice3dViews : public ::testing::TestWithParam<std::tuple<const char*, double, double>> {};

// Views: down onto the north pole (azimuth 0: the camera on +z), face-on to the seam at lon 180
// (the camera on -x), and oblique.
TEST_P(SphericalSlice3dViews, MatchesRaycastOnTheSameLattice) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto [mode, azimuth, elevation] = GetParam();
  const Scene s = atmosphere(16, 64, azimuth, elevation, {}, mode);
  const Image reference = test::render(s, "raycast", {{"step", 0.5}});
  const Image slices = test::render_gl(s, {{"step", 0.5}, {"precision", "rgba32f"}});
  EXPECT_EQ(slices.non_finite_count(), 0u);
  const ImageError e = compare_images(slices, reference);
  if (std::getenv("HVR_MEASURE"))
    std::printf("%s %g/%g: rmse %.4f max %.4f\n", mode, azimuth, elevation, e.rmse_lsb, e.max_abs_lsb);
  // Both sample the same points (planes at t = k * step from the eye plane, each sample one full
  // step inside the shell). They differ by float against double coordinates and atan (a sample on
  // the shell's surface may fall on either side), by the 4096-entry table (< 0.1 LSB) and by
  // llvmpipe's filtering. Measured on llvmpipe: max 0.0010-0.0019 LSB (DVR), 0.0002-0.0003 (MIP),
  // RMSE <= 0.0001. Gates: max 0.02 LSB, RMSE 0.002.
  const std::string where = std::string(mode) + " at " + std::to_string(azimuth) + "/" + std::to_string(elevation);
  EXPECT_LE(e.max_abs_lsb, 0.02) << describe_failure(slices, reference, std::string(mode) + "_view");
  EXPECT_LE(e.rmse_lsb, 0.002) << where;
}

INSTANTIATE_TEST_SUITE_P(Views, SphericalSlice3dViews,
                         ::testing::Combine(::testing::Values("dvr", "mip"), ::testing::Values(0.0, -90.0, 30.0),
                                            ::testing::Values(0.0, 20.0)));

// Perspective: the ray caster samples each ray at t = k * step from the eye, slice3d on planes
// perpendicular to the view axis (with the per-fragment correction 1 - (1 - a)^(k / cos theta)), so
// the samples differ off the view axis; both converge to the same integral.
TEST(SphericalSlice3d, PerspectiveAgreesWithRaycast) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  Scene s = atmosphere(16, 64, 30, 20);
  s.camera.projection = Projection::kPerspective;
  const Image reference = test::render(s, "raycast", {{"step", 0.25}});
  const Image slices = test::render_gl(s, {{"step", 0.25}, {"precision", "rgba32f"}});
  const ImageError e = compare_images(slices, reference);
  if (std::getenv("HVR_MEASURE")) std::printf("perspective: rmse %.4f max %.4f\n", e.rmse_lsb, e.max_abs_lsb);
  // The difference is first order in the step, from where each ray's first and last samples fall
  // in the shell. Measured at steps 0.5 / 0.25 / 0.125: RMSE 0.37 / 0.17 / 0.09 LSB, max 3.0 / 1.6 /
  // 0.85 LSB. Gates at step 0.25: RMSE 0.25, max 2.2.
  EXPECT_LE(e.max_abs_lsb, 2.2) << describe_failure(slices, reference, "perspective");
  EXPECT_LE(e.rmse_lsb, 0.25);
}

// A partial shell (a longitude and latitude sector): slice3d against raycast, and drawn exactly where
// the sector is.
TEST(SphericalSlice3d, PartialShellMatchesRaycast) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const nlohmann::json sector = {
      {"spherical", {{"longitude", {-90.0, 60.0}}, {"latitude", {-30.0, 50.0}}, {"radius", {0.6, 1.0}}}}};
  const Scene s = atmosphere(16, 64, -30, 20, sector);
  ASSERT_FALSE(full_longitude(*s.spherical));
  const Image reference = test::render(s, "raycast", {{"step", 0.5}});
  const Image slices = test::render_gl(s, {{"step", 0.5}, {"precision", "rgba32f"}});
  const ImageError e = compare_images(slices, reference);
  if (std::getenv("HVR_MEASURE")) std::printf("sector: rmse %.4f max %.4f\n", e.rmse_lsb, e.max_abs_lsb);
  // Same budget as the full shell (MatchesRaycastOnTheSameLattice); the sector adds longitude
  // and latitude faces, where a sample may fall on either side. Measured: max 0.0008 LSB, RMSE
  // < 0.0001.
  EXPECT_LE(e.max_abs_lsb, 0.02) << describe_failure(slices, reference, "sector");
  EXPECT_LE(e.rmse_lsb, 0.002);
  // Coverage against an independent sector test (asin for latitude, degrees): a pixel is drawn
  // exactly when a lattice sample of its ray, t = k * step from the eye plane, lies in the sector
  // (every sample inside has positive opacity: the transfer function's alpha is > 0 above s = 0).
  const View view = s.view();
  const double step = 0.5 * s.reference_length;
  int mismatches = 0, covered = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      bool hit = false;
      const double t_centre = glm::dot(-ray.origin, ray.direction);  // the shell is centred at 0
      for (double k = std::ceil((t_centre - 1.0) / step); k * step <= t_centre + 1.0 && !hit; k += 1.0) {
        const glm::dvec3 p = ray.origin + k * step * ray.direction;
        const double r = glm::length(p);
        if (r < 0.6 || r > 1.0) continue;
        const double lat = std::asin(p.z / r) / kDeg, lon = std::atan2(p.y, p.x) / kDeg;
        hit = lat >= -30.0 && lat <= 50.0 && lon >= -90.0 && lon <= 60.0;
      }
      covered += hit;
      mismatches += hit != (reference.at(x, y).a > 0.0f);
    }
  if (std::getenv("HVR_MEASURE")) std::printf("covered %d mismatches %d\n", covered, mismatches);
  // Measured: 0 of 4096 pixels differ; 1227 are covered, of the 2748 the whole shell covers.
  EXPECT_EQ(mismatches, 0);
  EXPECT_GT(covered, 1000);
}

// ---- scene values and refusals ----

TEST(SphericalScene, BadValuesAreOneLineInputErrors) {
  auto parse = [](const nlohmann::json& spherical, const std::string& phantom = "atmosphere") {
    return [=] {
      parse_scene({{"volume", {{"phantom", phantom}, {"size", 4}, {"spherical", spherical}}}}, "s.json", ".");
    };
  };
  const std::pair<nlohmann::json, std::string> cases[] = {
      {{{"radius", {1.0, 0.5}}}, "s.json: volume.spherical.radius: needs inner < outer"},
      {{{"radius", {0.5, 0.5}}}, "s.json: volume.spherical.radius: needs inner < outer"},
      {{{"radius", {-0.5, 0.5}}}, "s.json: volume.spherical.radius: element 0 = -0.5 is outside [0, 1e+12]"},
      {{{"latitude", {10.0, 10.0}}}, "s.json: volume.spherical.latitude: needs low < high"},
      {{{"latitude", {-95.0, 10.0}}}, "s.json: volume.spherical.latitude: element 0 = -95 is outside [-90, 90]"},
      {{{"longitude", {-200.0, 0.0}}}, "s.json: volume.spherical.longitude: element 0 = -200 is outside [-180, 180]"},
      {{{"longitude", {0.0}}}, "s.json: volume.spherical.longitude: expected an array of 2 numbers"},
      {{{"centre", {0.0, 0.0, 0.0}}}, "s.json: volume.spherical: unknown key \"centre\""},
  };
  for (const auto& [spherical, expected] : cases) {
    const std::string message = input_error(parse(spherical));
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_EQ(message.rfind(expected, 0), 0u) << "got: " << message << "\nexpected: " << expected;
  }
  // A Cartesian phantom on a shell is data there, like a file: no analytic function to compare with.
  const nlohmann::json blob_doc = {
      {"volume", {{"phantom", "blob"}, {"size", 4}, {"spherical", {{"radius", {0.5, 1.0}}}}}}};
  const Scene blob = parse_scene(blob_doc, "s.json", ".");
  ASSERT_TRUE(blob.spherical.has_value());
  EXPECT_FALSE(blob.analytic);
  EXPECT_EQ(input_error([&] { test::render(blob, "raycast-analytic"); }),
            "s.json: method.name: raycast-analytic needs an analytic function, and volume \"blob\" on a spherical "
            "shell has none (spherical phantoms have one)");
  // Too few voxels to put one at each end of a range.
  SphericalDomain d;
  EXPECT_EQ(input_error([&] { check_spherical_grid(d, {8, 1, 4}, "v.nrrd"); }),
            "v.nrrd: the volume has 1 voxel along latitude (y); a spherical grid needs at least 2, one at each end "
            "of the range");
  check_spherical_grid(d, {1, 2, 2}, "v.nrrd");  // a full circle needs one column only
  d.longitude = {0.0, 90.0};
  EXPECT_NE(input_error([&] { check_spherical_grid(d, {1, 2, 2}, "v.nrrd"); }).find("longitude (x)"),
            std::string::npos);
}

// Methods without a spherical path refuse the scene by name, and raycast and slice3d refuse what
// they do not draw on a shell.
TEST(SphericalScene, MethodsRefuseWhatTheyDoNotDraw) {
  const Scene s = atmosphere(4, 16, 0, 0);
  raycast::register_methods();
  const bool gl = context_missing("auto").empty();
  if (gl) {
    for (const char* method : {"slice2d", "hybrid"}) {
      const std::string message = input_error([&] { test::render_gl(s, nlohmann::json::object(), "auto", method); });
      EXPECT_EQ(message, std::string("<test>: volume.spherical: method ") + method +
                             " does not render spherical domains (raycast and slice3d do)");
    }
  }
  Scene iso = atmosphere(4, 16, 0, 0, {}, "iso");
  EXPECT_EQ(input_error([&] { test::render(iso, "raycast"); }),
            "<test>: mode: iso is not drawn on a spherical domain (raycast renders dvr and mip there)");
  Scene shaded = atmosphere(4, 16, 0, 0);
  shaded.shading.enabled = true;
  EXPECT_EQ(input_error([&] { test::render(shaded, "raycast-analytic"); }),
            "<test>: shading: shading is not drawn on a spherical domain (raycast-analytic renders dvr and mip "
            "there)");
  if (gl) {
    EXPECT_EQ(input_error([&] { test::render_gl(shaded, nlohmann::json::object()); }),
              "<test>: shading: shading is not drawn on a spherical domain (slice3d renders dvr and mip there)");
    EXPECT_NE(input_error([&] { test::render_gl(s, {{"classification", "pre"}}); }).find("method.classification"),
              std::string::npos);
    EXPECT_NE(input_error([&] { test::render_gl(s, {{"max_texture_size", 4}}); }).find("3D texture limit of 4"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace hvr
