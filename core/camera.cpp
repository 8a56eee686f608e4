// Camera placement and pixel rays (world space).
#include "core/camera.h"

#include <cmath>
#include <numbers>

#include <glm/gtc/matrix_transform.hpp>

#include "core/errors.h"

namespace hvr {

namespace {
double rad(double deg) { return deg * std::numbers::pi / 180.0; }
}  // namespace

Ray View::pixel_ray(double px, double py) const {
  const double ndc_x = 2.0 * px / width - 1.0;
  const double ndc_y = 1.0 - 2.0 * py / height;
  if (projection == Projection::kOrthographic) {
    const glm::dvec3 origin = eye + right * (ndc_x * half_height * aspect()) + up * (ndc_y * half_height);
    return {origin, forward};
  }
  const glm::dvec3 d = forward + right * (ndc_x * tan_half_fov_y * aspect()) + up * (ndc_y * tan_half_fov_y);
  return {eye, glm::normalize(d)};
}

View make_view(const CameraSpec& spec, glm::dvec3 lo, glm::dvec3 hi, int width, int height) {
  if (width < 1 || height < 1 || width > 16384 || height > 16384)
    throw InputError("image: size " + std::to_string(width) + "x" + std::to_string(height) +
                     " is outside 1..16384");
  if (!(spec.zoom > 0.0) || !std::isfinite(spec.zoom)) throw InputError("camera.zoom: must be positive");
  if (!(spec.fov_y_deg > 0.0 && spec.fov_y_deg < 180.0))
    throw InputError("camera.fov_y: must be in (0, 180) degrees");
  View v;
  v.width = width;
  v.height = height;
  v.projection = spec.projection;
  const glm::dvec3 centre = 0.5 * (lo + hi);
  const double radius = std::max(0.5 * glm::length(hi - lo), 1e-6);
  const glm::dvec3 target = spec.target.value_or(centre);
  glm::dvec3 up_hint = spec.up.value_or(glm::dvec3(0.0, 1.0, 0.0));
  glm::dvec3 back;  // from target toward the eye, unit
  double distance;
  const double half_fov = rad(spec.fov_y_deg) / 2.0;
  if (spec.eye) {
    back = *spec.eye - target;
    distance = glm::length(back);
    if (!(distance > 0.0)) throw InputError("camera.eye: coincides with camera.target");
    back /= distance;
  } else {
    const double az = rad(spec.azimuth_deg), el = rad(spec.elevation_deg);
    back = glm::dvec3(std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az));
    distance = spec.projection == Projection::kPerspective ? radius / std::sin(half_fov) : 2.0 * radius;
    // Looking straight down or up: keep the up vector well defined, continuous with elevation < 90.
    if (std::abs(glm::dot(back, up_hint)) > 1.0 - 1e-12)
      up_hint = glm::dvec3(-std::sin(az), 0.0, -std::cos(az)) * (el > 0 ? 1.0 : -1.0);
  }
  v.forward = -back;
  glm::dvec3 right = glm::cross(v.forward, up_hint);
  if (glm::length(right) < 1e-12) throw InputError("camera.up: parallel to the view direction");
  right = glm::normalize(right);
  glm::dvec3 up = glm::cross(right, v.forward);
  const double roll = rad(spec.roll_deg);
  v.right = std::cos(roll) * right + std::sin(roll) * up;
  v.up = -std::sin(roll) * right + std::cos(roll) * up;
  v.eye = target + back * distance;
  if (spec.projection == Projection::kOrthographic) {
    v.half_height = radius / spec.zoom;
  } else {
    v.tan_half_fov_y = std::tan(half_fov) / spec.zoom;
  }
  // Clip planes bracketing the bounding sphere (as seen from the eye), kept positive.
  const double d_centre = glm::dot(centre - v.eye, v.forward);
  v.far = d_centre + radius * 1.01 + 1e-6;
  v.near = std::max(d_centre - radius * 1.01, v.far * 1e-4);
  v.view_from_world = glm::lookAt(v.eye, v.eye + v.forward, v.up);
  if (spec.projection == Projection::kOrthographic) {
    const double hw = v.half_height * v.aspect();
    v.clip_from_view = glm::ortho(-hw, hw, -v.half_height, v.half_height, v.near, v.far);
  } else {
    v.clip_from_view = glm::perspective(2.0 * std::atan(v.tan_half_fov_y), v.aspect(), v.near, v.far);
  }
  return v;
}

}  // namespace hvr
