// slice2d: three axis-aligned stacks of 2D textures, the stack picked by the dominant view axis,
// with intermediate slices interpolated from their two stored neighbours (003 §2).
#pragma once

#include <memory>
#include <vector>

#include "core/renderer.h"
#include "gl/bricks.h"
#include "gl/context.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"
#include "gl/shaders.h"

namespace hvr::gl {

struct Slice2dOptions {
  double step = 0.5;                     // sampling distance along the rays, reference lengths
  bool interpolate = true;               // false: one slice per stored slice (the plain variant)
  Precision accumulation = Precision::kRgba16f;
  int tf_size = 4096;
  int max_texture_size = 0;              // > 0: brick volumes larger than this per axis
  float alpha_test = 0.0f;                 // discard fragments with opacity <= this
  ContextKind context = ContextKind::kAuto;
};

Slice2dOptions parse_slice2d_options(const MethodOptions& options);

class Slice2dRenderer final : public Renderer {
 public:
  explicit Slice2dRenderer(const Slice2dOptions& options);
  std::string_view name() const override { return "slice2d"; }
  void prepare(const Scene& scene) override;  // three stacks; gradient stacks only if shaded
  Image render(const View& view, FrameStats& stats) override;
  std::uint64_t memory_bytes() const override { return memory_bytes_; }  // stacks and the table

 private:
  std::shared_ptr<Context> context_;          // first member: created first, destroyed last
  Slice2dOptions options_;
  const Scene* scene_ = nullptr;
  // One brick's three stacks (and gradient stacks when shaded).
  struct Brick {
    Texture stacks[3], gradient_stacks[3];
  };
  ShaderVariants programs_{"slice3d.vert", "slice2d.frag"};
  Texture corrected_transfer_function_;  // rgb, 1 - (1 - a)^k for corrected_k_
  float corrected_k_ = -1.0f;
  BrickGrid grid_;
  std::vector<Brick> bricks_;
  Texture transfer_function_;
  TargetCache targets_;
  VertexArray vertex_array_;
  Buffer vertices_;
  float value_scale_ = 1.0f, value_offset_ = 0.0f;
  bool empty_domain_ = false;
  std::uint64_t memory_bytes_ = 0;           // texture bytes prepare() uploaded
};

void register_methods_2d();

}  // namespace hvr::gl
