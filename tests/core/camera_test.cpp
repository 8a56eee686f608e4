// Camera placement conventions and pixel rays.
#include <cmath>

#include <gtest/gtest.h>

#include "core/camera.h"

namespace hvr {
namespace {

TEST(Camera, DefaultLooksDownMinusZWithYUp) {
  const View v = make_view({}, glm::dvec3(-1), glm::dvec3(1), 64, 32);
  EXPECT_NEAR(v.forward.z, -1.0, 1e-12);
  EXPECT_NEAR(v.up.y, 1.0, 1e-12);
  EXPECT_NEAR(v.right.x, 1.0, 1e-12);
  // Orthographic rays are parallel; the centre ray goes through the centre of the domain.
  const Ray centre = v.pixel_ray(32.0, 16.0);
  EXPECT_NEAR(centre.origin.x, 0.0, 1e-12);
  EXPECT_NEAR(centre.origin.y, 0.0, 1e-12);
  // Row 0 is the top: smaller y pixel, larger world y.
  EXPECT_GT(v.pixel_ray(32, 1).origin.y, v.pixel_ray(32, 31).origin.y);
  // The bounding sphere fits the image height.
  EXPECT_NEAR(v.half_height, std::sqrt(3.0), 1e-12);
}

TEST(Camera, AzimuthAndElevationPlaceTheEye) {
  CameraSpec spec;
  spec.azimuth_deg = 90.0;
  View v = make_view(spec, glm::dvec3(-1), glm::dvec3(1), 16, 16);
  EXPECT_NEAR(v.forward.x, -1.0, 1e-12);  // eye on +x
  spec.azimuth_deg = 0.0;
  spec.elevation_deg = 90.0;  // straight down: up stays well defined
  v = make_view(spec, glm::dvec3(-1), glm::dvec3(1), 16, 16);
  EXPECT_NEAR(v.forward.y, -1.0, 1e-12);
  EXPECT_TRUE(std::isfinite(v.up.x) && std::isfinite(v.right.z));
  EXPECT_NEAR(glm::length(v.up), 1.0, 1e-12);
}

TEST(Camera, PerspectiveRaysStartAtTheEyeAndFitTheSphere) {
  CameraSpec spec;
  spec.projection = Projection::kPerspective;
  spec.fov_y_deg = 40.0;
  const View v = make_view(spec, glm::dvec3(-1), glm::dvec3(1), 32, 32);
  const Ray top = v.pixel_ray(16.0, 0.0);
  EXPECT_EQ(top.origin, v.eye);
  // The top edge ray is tangent to the bounding sphere of radius sqrt(3).
  const double distance_to_centre = glm::length(glm::cross(-v.eye, top.direction));
  EXPECT_NEAR(distance_to_centre, std::sqrt(3.0), 1e-9);
  EXPECT_LT(v.near, glm::length(v.eye) - std::sqrt(3.0));
  EXPECT_GT(v.far, glm::length(v.eye) + std::sqrt(3.0));
}

}  // namespace
}  // namespace hvr
