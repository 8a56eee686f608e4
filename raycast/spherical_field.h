// Volumes on a spherical shell for the ray casters (004 §2, docs/spherical.md): the grid and the
// phantom's continuous function sampled at world positions, and the frame loop that marches each
// pixel's ray over the shell on the lattice t = k * step. World space throughout.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <glm/glm.hpp>

#include "core/image.h"
#include "core/phantoms/phantoms.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "core/spherical_domain.h"
#include "raycast/ray_march.h"

namespace hvr::raycast {

// The value sample() returns outside the shell: the field is empty there (docs/spherical.md), so
// it is no scalar at all (normalised scalars lie in [0, 1]).
inline constexpr float kOutsideShell = -1.0f;

// The normalised grid on the shell: trilinear in index space (lon, lat, r), periodic along
// longitude when the range is the full circle (the seam cell interpolates column nx - 1 with 0).
class SphericalGridField {
 public:
  SphericalGridField(const Volume& volume, const ValueWindow& window, const SphericalDomain& domain);
  float sample(const glm::dvec3& world) const;  // kOutsideShell outside
  // Trilinear at a continuous index inside the grid (x wrapped into [0, nx) when periodic).
  float at_index(const glm::dvec3& index) const;
  const SphericalMapping& mapping() const { return mapping_; }

 private:
  SphericalMapping mapping_;
  std::vector<float> s_;
};

// The phantom's continuous function at world positions, normalised and clamped to [0, 1] like
// AnalyticFieldSampler; kOutsideShell outside the shell.
class SphericalAnalyticField {
 public:
  SphericalAnalyticField(std::shared_ptr<const phantoms::AnalyticField> field, const ValueWindow& window,
                         const SphericalDomain& domain, glm::ivec3 dims);
  float sample(const glm::dvec3& world) const;

 private:
  std::shared_ptr<const phantoms::AnalyticField> field_;
  ValueWindow window_;
  SphericalMapping mapping_;
};

// One frame of a spherical scene, for raycast (grid) and raycast-analytic (the function): DVR and
// MIP on the lattice t = k * step (the planar ray caster's and slice3d's), over the chord of the
// outer sphere. Each sample inside the shell stands for one full step; samples outside add nothing,
// so the shell's surfaces are resolved to the lattice, as slicing resolves them.
class SphericalRaycaster {
 public:
  // InputError for what it does not draw: iso, lmip and dmip, shading, clip, and raycast-analytic
  // on a volume without an analytic function. `scene` outlives the renderer's use of it.
  SphericalRaycaster(const Scene& scene, bool analytic, double step, double early_termination, int threads);
  Image render(const View& view, FrameStats& stats) const;

 private:
  template <class Field>
  glm::vec4 trace(const Field& field, const Ray& ray, std::uint64_t& samples, std::uint64_t& rays) const;

  const Scene& scene_;
  MarchSettings settings_;
  int threads_;
  double outer_radius_;
  std::optional<SphericalGridField> grid_;
  std::optional<SphericalAnalyticField> analytic_;
};

}  // namespace hvr::raycast
