// Spherical shells: placement of a grid on (lon, lat, r) and the world <-> index mapping, in
// radians and world units (docs/spherical.md).
#include "core/spherical_domain.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "core/errors.h"

namespace hvr {

namespace {
constexpr double kRadiansPerDegree = std::numbers::pi / 180.0;
}  // namespace

bool full_longitude(const SphericalDomain& d) { return d.longitude.y - d.longitude.x == 360.0; }

void check_spherical_grid(const SphericalDomain& d, glm::ivec3 dims, const std::string& where) {
  const char* axes[3] = {"longitude (x)", "latitude (y)", "radius (z)"};
  for (int a = 0; a < 3; ++a) {
    if (a == 0 && full_longitude(d)) continue;  // periodic: every column has its own longitude
    if (dims[a] < 2)
      throw InputError(where + ": the volume has " + std::to_string(dims[a]) + " voxel along " + axes[a] +
                       "; a spherical grid needs at least 2, one at each end of the range");
  }
}

SphericalMapping make_spherical_mapping(const SphericalDomain& d, glm::ivec3 dims) {
  SphericalMapping m;
  m.center = d.center;
  m.dims = dims;
  m.periodic = full_longitude(d);
  m.lo = glm::dvec3(d.longitude.x * kRadiansPerDegree, d.latitude.x * kRadiansPerDegree, d.radius.x);
  m.hi = glm::dvec3(d.longitude.y * kRadiansPerDegree, d.latitude.y * kRadiansPerDegree, d.radius.y);
  const glm::dvec3 span = m.hi - m.lo;
  // Periodic: nx columns over the whole circle (no duplicated seam column); otherwise nx - 1 cells
  // between the two end columns.
  m.scale.x = m.periodic ? dims.x / span.x : (dims.x - 1) / span.x;
  m.scale.y = (dims.y - 1) / span.y;
  m.scale.z = (dims.z - 1) / span.z;
  return m;
}

double spherical_reference_length(const SphericalDomain& d, glm::ivec3 dims) {
  const SphericalMapping m = make_spherical_mapping(d, dims);
  const double r_mid = 0.5 * (d.radius.x + d.radius.y);
  return std::min({1.0 / m.scale.z, r_mid / m.scale.y, r_mid / m.scale.x});
}

glm::dvec3 spherical_from_world(const SphericalMapping& m, const glm::dvec3& world) {
  const glm::dvec3 p = world - m.center;
  // sqrt, not hypot: coordinates are far from overflow, and hypot's care costs a third of a sample.
  const double rxy = std::sqrt(p.x * p.x + p.y * p.y);
  const double r = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
  const double lon = rxy > 0.0 ? std::atan2(p.y, p.x) : 0.0;
  const double lat = r > 0.0 ? std::atan2(p.z, rxy) : 0.0;
  return {lon, lat, r};
}

glm::dvec3 world_from_spherical(const SphericalMapping& m, const glm::dvec3& s) {
  const double c = std::cos(s.y);
  return m.center + s.z * glm::dvec3(c * std::cos(s.x), c * std::sin(s.x), std::sin(s.y));
}

bool inside_shell(const SphericalMapping& m, const glm::dvec3& s) {
  if (s.z < m.lo.z || s.z > m.hi.z || s.y < m.lo.y || s.y > m.hi.y) return false;
  return m.periodic || (s.x >= m.lo.x && s.x <= m.hi.x);
}

glm::dvec3 index_from_spherical(const SphericalMapping& m, const glm::dvec3& s) {
  glm::dvec3 index = (s - m.lo) * m.scale;
  if (m.periodic) {
    const double nx = m.dims.x;
    index.x = index.x - nx * std::floor(index.x / nx);
    if (index.x >= nx) index.x = 0.0;  // -tiny wraps to nx in floating point: the seam column
  }
  return index;
}

glm::dvec3 spherical_from_index(const SphericalMapping& m, const glm::dvec3& index) {
  return m.lo + index / m.scale;
}

std::optional<glm::dvec3> index_from_world(const SphericalMapping& m, const glm::dvec3& world) {
  // The radius first: a sample in the inner sphere needs no atan2 to be rejected.
  const glm::dvec3 p = world - m.center;
  const double r = std::sqrt(p.x * p.x + p.y * p.y + p.z * p.z);
  if (r < m.lo.z || r > m.hi.z) return std::nullopt;
  const glm::dvec3 s = spherical_from_world(m, world);
  if (!inside_shell(m, s)) return std::nullopt;
  return index_from_spherical(m, s);
}

glm::dvec3 world_from_index(const SphericalMapping& m, const glm::dvec3& index) {
  return world_from_spherical(m, spherical_from_index(m, index));
}

}  // namespace hvr
