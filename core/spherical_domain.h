// A volume on a spherical shell (004 §2, "pixel textures for spherical domains"; e.g. atmospheric
// data on longitude, latitude, radius): the volume's x axis runs over longitude, y over latitude,
// z over radius; world position p = center + r (cos(lat) cos(lon), cos(lat) sin(lon), sin(lat)).
// The sampling convention (docs/spherical.md): voxel centres at the range ends for latitude and
// radius, and for a partial longitude range; a full 360-degree longitude range is periodic, nx
// columns 360/nx apart from lon_lo, interpolated across the seam. The field is empty outside the
// shell.
#pragma once

#include <optional>
#include <string>

#include <glm/glm.hpp>

namespace hvr {

struct SphericalDomain {
  glm::dvec2 longitude{-180.0, 180.0};  // degrees, voxel x = 0 .. nx - 1 (see docs/spherical.md)
  glm::dvec2 latitude{-90.0, 90.0};     // degrees, voxel y
  glm::dvec2 radius{0.5, 1.0};          // world units, voxel z
  glm::dvec3 center{0.0};
};

// Whether the longitude range is the whole circle, so that voxel x is periodic.
bool full_longitude(const SphericalDomain& domain);

// InputError "<where>: ..." unless the grid can be placed on the shell: latitude and radius (and a
// partial longitude range) need at least 2 voxels, so that both range ends have a voxel centre.
void check_spherical_grid(const SphericalDomain& domain, glm::ivec3 dims, const std::string& where);

// The default reference length of a spherical volume (world units): the shortest of the voxel's
// three edges at the shell's mid radius on the equator: the radial spacing, one latitude step and
// one longitude step of arc.
double spherical_reference_length(const SphericalDomain& domain, glm::ivec3 dims);

// The grid's placement on the shell, precomputed for sampling: index = (s - lo) * scale per axis,
// s = (lon, lat, r) in radians and world units. The GL shader gets the same numbers as uniforms.
struct SphericalMapping {
  glm::dvec3 center{0.0};
  glm::dvec3 lo{0.0}, hi{0.0};  // (lon, lat, r) at the range ends
  glm::dvec3 scale{1.0};        // index units per radian (x, y) and per world unit (z)
  glm::ivec3 dims{2};
  bool periodic = false;        // full longitude: index x lives on [0, nx) and wraps
};
// Requires check_spherical_grid to have passed.
SphericalMapping make_spherical_mapping(const SphericalDomain& domain, glm::ivec3 dims);

// (lon, lat, r) of a world point: lon = atan2(y, x) in [-pi, pi], lat = atan2(z, hypot(x, y)) in
// [-pi/2, pi/2] (relative to the centre); on the polar axis lon = 0, and at the centre lat = 0.
glm::dvec3 spherical_from_world(const SphericalMapping& m, const glm::dvec3& world);
glm::dvec3 world_from_spherical(const SphericalMapping& m, const glm::dvec3& s);

// Whether (lon, lat, r) lies in the shell: r in [inner, outer], lat in its range and, unless the
// longitude is periodic, lon in its range (all closed).
bool inside_shell(const SphericalMapping& m, const glm::dvec3& s);

// Continuous index coordinates of (lon, lat, r) inside the shell: voxel centres at integers; x in
// [0, nx) when periodic (wrapped), else in [0, nx - 1].
glm::dvec3 index_from_spherical(const SphericalMapping& m, const glm::dvec3& s);
glm::dvec3 spherical_from_index(const SphericalMapping& m, const glm::dvec3& index);

// World -> index in one step; nullopt outside the shell.
std::optional<glm::dvec3> index_from_world(const SphericalMapping& m, const glm::dvec3& world);
// The world position of the voxel centre (i, j, k) (or of any continuous index).
glm::dvec3 world_from_index(const SphericalMapping& m, const glm::dvec3& index);

}  // namespace hvr
