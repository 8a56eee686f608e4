// Built-in phantoms: gridded volumes on the domain [-1, 1]^3 (voxel centres at -1 and +1) with,
// where one exists, the continuous function they sample (the ground truth for raycast-analytic).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "core/spherical_domain.h"
#include "core/volume.h"

namespace hvr::phantoms {

// A scalar function of world position, in the same raw units as the gridded volume.
class AnalyticField {
 public:
  virtual ~AnalyticField() = default;
  virtual double value(const glm::dvec3& world) const = 0;
  virtual std::string_view name() const = 0;
};

struct Phantom {
  Volume volume;
  std::optional<Volume> labels;                  // one label per object (Shepp–Logan: per ellipsoid)
  std::shared_ptr<const AnalyticField> field;    // the continuous function the grid samples
  ValueWindow window;                            // the nominal range (the function's, not the samples')
  std::optional<SphericalDomain> spherical;      // set for a grid on a spherical shell (its x, y, z
                                                 // are longitude, latitude, radius; docs/spherical.md)
};

// Names accepted by make_phantom, in the order `hvr info` lists them.
const std::vector<std::string_view>& phantom_names();

// The phantoms on a spherical shell, which make_phantom accepts too ("atmosphere": a radial
// profile and Gaussian storms, one of them across the longitude seam and one near the north pole).
const std::vector<std::string_view>& spherical_phantom_names();

// `size` voxels per axis (2..1024); a spherical phantom has 2 * size along longitude. Throws
// InputError naming `what` for an unknown name or size. `shell` places a spherical phantom on that
// shell instead of its own; Cartesian phantoms do not use it.
Phantom make_phantom(std::string_view name, int size, std::string_view what = "volume.phantom",
                     const std::optional<SphericalDomain>& shell = std::nullopt);

// Marschner & Lobb (Vis '94): f_M = 6, alpha = 0.25; range [0, 1] on [-1, 1]^3.
double marschner_lobb(const glm::dvec3& p, double f_m = 6.0, double alpha = 0.25);

}  // namespace hvr::phantoms
