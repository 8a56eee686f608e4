// Camera description (what the scene file says) and View (what a renderer needs for one frame).
// World space is right-handed; at azimuth 0, elevation 0 the camera sits on +z of the target
// looking toward -z with +y up (the OpenGL convention), so image x is world +x.
#pragma once

#include <optional>

#include <glm/glm.hpp>

namespace hvr {

enum class Projection { kOrthographic, kPerspective };

struct CameraSpec {
  Projection projection = Projection::kOrthographic;
  double azimuth_deg = 0.0;    // about world +y, counter-clockwise seen from above
  double elevation_deg = 0.0;  // toward +y
  double roll_deg = 0.0;       // about the view direction
  double zoom = 1.0;           // > 1 magnifies
  double fov_y_deg = 30.0;     // perspective only
  // Explicit placement; when eye is set, target and up default to the domain centre and +y.
  std::optional<glm::dvec3> eye, target, up;
};

struct Ray {
  glm::dvec3 origin;     // world; for orthographic views on the eye plane
  glm::dvec3 direction;  // unit length
};

// One frame's camera: image size, matrices (OpenGL conventions, depth in [-1, 1] clip space) and
// pixel rays through pixel centres. Row 0 of the image is the top.
struct View {
  int width = 0, height = 0;
  Projection projection = Projection::kOrthographic;
  glm::dvec3 eye{0.0}, forward{0.0, 0.0, -1.0}, right{1.0, 0.0, 0.0}, up{0.0, 1.0, 0.0};
  double half_height = 1.0;       // orthographic: half the view height in world units
  double tan_half_fov_y = 0.0;    // perspective
  double near = 0.1, far = 10.0;  // clip planes bracketing the domain
  glm::dmat4 view_from_world{1.0};
  glm::dmat4 clip_from_view{1.0};

  double aspect() const { return static_cast<double>(width) / height; }
  Ray pixel_ray(double px, double py) const;  // px, py in pixels; centre of pixel (x, y) is x+0.5
};

// Places the camera for a domain box [lo, hi]: looks at the box centre (or the explicit target),
// orthographic window or perspective distance chosen so the bounding sphere fills the image at
// zoom 1. Throws InputError for a zero image size or a degenerate explicit placement.
View make_view(const CameraSpec& spec, glm::dvec3 lo, glm::dvec3 hi, int width, int height);

}  // namespace hvr
