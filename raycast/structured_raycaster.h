// The reference ray caster for structured volumes (003 §3.2; DESIGN.md "reference image") and
// its analytic variant, which samples the phantom's continuous function instead of the grid.
#pragma once

#include <memory>
#include <optional>

#include "core/renderer.h"
#include "raycast/ray_march.h"
#include "raycast/spherical_field.h"

namespace hvr::raycast {

struct RaycastOptions {
  double step = 0.25;               // sample spacing in reference lengths
  double early_termination = 1.0;   // opacity at which a ray stops; 1 = off (the reference)
  bool empty_space_skipping = false;
  int threads = 0;                  // 0: all hardware threads
};

// Reads the "method" options of raycast / raycast-analytic; unknown keys are an InputError.
RaycastOptions parse_raycast_options(const MethodOptions& options);

// The optical settings of a scene for a step and an early-termination opacity (the light is set
// per frame: light_to_world).
MarchSettings make_march_settings(const Scene& scene, double step, double early_termination);

// What one pixel's ray needs besides the field: the scene, the frame's optical settings, and the
// volume's placement (world = origin + index * spacing).
struct TraceSetup {
  const Scene* scene = nullptr;
  const MarchSettings* settings = nullptr;
  glm::dvec3 origin{0.0}, spacing{1.0};
};

IndexRay index_ray(const Ray& world, const glm::dvec3& origin, const glm::dvec3& spacing);

// One ray through the volume box in the scene's mode, composited over the background. DVR takes
// only the lattice samples inside `active`, and the iso-surface search starts at active.t_in from
// the state at the ray's entry: when everything outside `active` is transparent (or holds no
// crossing), the result is the full ray's (the hybrid method, 003 §3.2). MIP ignores `active`. `rays` counts
// the rays that entered the box.
template <class Field>
glm::vec4 trace_ray(const Field& field, const TraceSetup& setup, const Ray& world, std::uint64_t& work,
                    std::uint64_t& rays, Span active = Span::everything());

class StructuredRaycaster final : public Renderer {
 public:
  StructuredRaycaster(const RaycastOptions& options, bool analytic);
  std::string_view name() const override { return analytic_ ? "raycast-analytic" : "raycast"; }
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  // The grid copy (and its gradients and block map); the analytic variant holds none.
  std::uint64_t memory_bytes() const override { return grid_ ? grid_->memory_bytes() : 0; }

 private:
  RaycastOptions options_;
  bool analytic_;
  const Scene* scene_ = nullptr;    // outlives the renderer's use of it (prepare .. render)
  MarchSettings settings_;
  std::optional<GridField> grid_;
  std::optional<AnalyticFieldSampler> continuous_;
  glm::dvec3 origin_{0.0}, spacing_{1.0};
  bool empty_domain_ = false;
  std::unique_ptr<SphericalRaycaster> spherical_;  // set for a volume on a spherical shell
};

// Registers raycast and raycast-analytic with make_renderer.
void register_methods();

}  // namespace hvr::raycast
