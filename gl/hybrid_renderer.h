// hybrid: texture slicing with alpha-test culling writes the depth of the nearest (and, with the
// depth test reversed, the farthest) material per pixel; the depths are unprojected and the
// software ray caster samples only between them, on the full ray's lattice (003 §3).
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "core/renderer.h"
#include "gl/context.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "raycast/structured_raycaster.h"

namespace hvr::gl {

enum class HybridSlicing { k2d, k3d };
enum class HybridCulling {
  kConservative,     // range of the field near the fragment against the shading transfer function
  kTransferFunction  // the paper's: the culling transfer function's alpha at the fragment's value
};

struct HybridOptions {
  HybridSlicing slicing = HybridSlicing::k2d;
  int slices_per_voxel = 1;           // 2D stacks: slices per voxel along the stack axis (more: interpolated)
  double culling_step = 0.5;          // 3D slicing: plane spacing in reference lengths
  HybridCulling culling = HybridCulling::kConservative;
  float alpha_threshold = 0.0f;       // cull opacity at or below this
  std::optional<TransferFunction> culling_transfer_function;  // default: the shading one, 8-bit
  DepthFormat depth = DepthFormat::kDepth32f;  // float depth is written reversed (near 1, far 0)
  bool far_pass = true;               // second pass for the last hit
  bool preview = false;               // return the texture pass's image, cast no ray
  double far_over_near = 0.0;         // > 1: near plane at far / this (depth-precision studies)
  raycast::RaycastOptions raycast;    // step, early termination, threads
  ContextKind context = ContextKind::kAuto;
};

HybridOptions parse_hybrid_options(const MethodOptions& options);

// Per-pixel ray limits found by the texture pass, in world units along the pixel ray.
struct RayLimits {
  std::vector<float> near_depth, far_depth;  // window depth, row 0 on top (far: empty without it)
  std::vector<double> t_hit;                 // the nearest kept sample, unprojected as read (NaN: none)
  std::vector<double> t_first, t_last;       // what the ray sampled: t_hit less the margins, and the
                                             // far end (+inf without the far pass); NaN: no ray
  // The culling planes: dot(x, normal) = offset + k * spacing (world), to find exact hits.
  glm::dvec3 plane_normal{0.0};
  double plane_offset = 0.0, plane_spacing = 0.0;
};

class HybridRenderer final : public Renderer {
 public:
  explicit HybridRenderer(const HybridOptions& options);
  std::string_view name() const override { return "hybrid"; }
  // The 8-bit texture (preview or paper culling), the range texture (conservative culling) and
  // the ray caster's grid (gradients only if shaded). Nothing here depends on the transfer
  // function or the iso-value: changing them needs no prepare.
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  // The textures and tables, and the ray caster's grid.
  std::uint64_t memory_bytes() const override { return texture_bytes_ + (grid_ ? grid_->memory_bytes() : 0); }

  // The limits of the last frame (tests, depth-precision measurements).
  const RayLimits& last_limits() const { return limits_; }

 private:
  struct Geometry {
    std::vector<float> triangles;  // world xyz: the slices back to front, then front to back
    std::size_t slices = 0;
    glm::dvec3 normal{0.0};            // plane normal, world
    double offset = 0.0;               // planes: dot(x, normal) = offset + k * spacing
    double spacing = 0.0;              // plane spacing along the normal, world
  };
  Geometry slice_geometry(const View& view) const;
  void update_tables();
  void draw(const Geometry& geometry, bool front_to_back) const;

  std::shared_ptr<Context> context_;  // first member: created first, destroyed last
  HybridOptions options_;
  const Scene* scene_ = nullptr;
  ShaderVariants programs_{"slice3d.vert", "cull.frag"};
  Texture volume_, range_, range_table_, culling_table_, transfer_function_;
  TargetCache targets_;
  VertexArray vertex_array_;
  Buffer vertices_;
  std::optional<raycast::GridField> grid_;
  raycast::MarchSettings settings_;
  RayLimits limits_;
  bool empty_domain_ = false;
  std::uint64_t texture_bytes_ = 0;  // the textures prepare() uploads and the tables the frames do
};

void register_hybrid_method();

}  // namespace hvr::gl
