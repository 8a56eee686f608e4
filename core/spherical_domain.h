// A volume on a spherical shell (004 §2, "pixel textures for spherical domains"; e.g. atmospheric
// data on longitude, latitude, radius): the volume's x axis runs over longitude, y over latitude,
// z over radius; world position p = center + r (cos(lat) cos(lon), cos(lat) sin(lon), sin(lat)).
#pragma once

#include <optional>

#include <glm/glm.hpp>

namespace hvr {

struct SphericalDomain {
  glm::dvec2 longitude{-180.0, 180.0};  // degrees, voxel x = 0 .. nx - 1 (see docs/spherical.md)
  glm::dvec2 latitude{-90.0, 90.0};     // degrees, voxel y
  glm::dvec2 radius{0.5, 1.0};          // world units, voxel z
  glm::dvec3 center{0.0};
};

}  // namespace hvr
