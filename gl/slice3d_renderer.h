// slice3d: view-aligned 3D-texture slicing (004 §2), back to front, associated colours.
#pragma once

#include <map>
#include <memory>
#include <optional>

#include "core/renderer.h"
#include "gl/bricks.h"
#include "gl/context.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "gl/stencil_clip.h"

namespace hvr::gl {

class SphericalSlicer;  // gl/spherical_slicer.h

struct Slice3dOptions {
  double step = 0.5;                       // slice spacing in reference lengths
  int slices = 0;                          // > 0: this many slices across the bounding sphere instead
  Precision accumulation = Precision::kRgba16f;
  int tf_size = 4096;                      // transfer-function table entries
  float alpha_test = 0.0f;                 // discard fragments with opacity <= this
  bool preclassified = false;              // classify voxels, interpolate associated colour
  int max_texture_size = 0;                // > 0: brick volumes larger than this per axis
  ContextKind context = ContextKind::kAuto;
};

Slice3dOptions parse_slice3d_options(const MethodOptions& options);

class Slice3dRenderer final : public Renderer {
 public:
  explicit Slice3dRenderer(const Slice3dOptions& options);
  ~Slice3dRenderer() override;
  std::string_view name() const override { return "slice3d"; }
  void prepare(const Scene& scene) override;   // volume texture; gradient texture only if shaded
  Image render(const View& view, FrameStats& stats) override;
  // The bricks' textures and the transfer-function table (0 for a spherical volume's slicer).
  std::uint64_t memory_bytes() const override { return memory_bytes_; }

 private:
  std::shared_ptr<Context> context_;           // first member: created first, destroyed last
  Slice3dOptions options_;
  const Scene* scene_ = nullptr;
  // A block of voxels [lo, hi] (inclusive) in its own texture. Neighbours share their boundary
  // voxel plane (one voxel of overlap), so trilinear interpolation never needs a neighbour's data;
  // gradients come from the whole volume, so they need no more overlap than that.
  struct Brick {
    glm::ivec3 lo, hi;
    Texture volume, gradient, classified;
  };
  ShaderVariants programs_{"slice3d.vert", "slice3d.frag"};
  Texture corrected_transfer_function_;    // rgb, 1 - (1 - a)^k for corrected_k_
  float corrected_k_ = -1.0f;
  std::vector<Brick> bricks_;
  BrickGrid grid_;
  Texture transfer_function_;
  TargetCache targets_;
  VertexArray vertex_array_;
  Buffer vertices_;
  float value_scale_ = 1.0f, value_offset_ = 0.0f;
  bool empty_domain_ = false;
  std::uint64_t memory_bytes_ = 0;            // texture bytes prepare() uploaded
  // The scene's clip geometry in the stencil buffer (docs/stencil-clip.md); only when it has one.
  std::optional<StencilClip> clip_;
  // A volume on a spherical shell is drawn by its own slicer (docs/spherical.md); only then.
  std::unique_ptr<SphericalSlicer> spherical_;
};

void register_methods();

}  // namespace hvr::gl
