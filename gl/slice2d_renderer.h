// slice2d: three axis-aligned stacks of 2D textures, the stack picked by the dominant view axis,
// with intermediate slices interpolated from their two stored neighbours (003 §2).
#pragma once

#include <memory>

#include "core/renderer.h"
#include "gl/context.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"

namespace hvr::gl {

struct Slice2dOptions {
  double step = 0.5;                     // sampling distance along the rays, reference lengths
  bool interpolate = true;               // false: one slice per stored slice (the plain variant)
  Precision accumulation = Precision::kRgba16f;
  int tf_size = 4096;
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

 private:
  std::shared_ptr<Context> context_;          // first member: created first, destroyed last
  Slice2dOptions options_;
  const Scene* scene_ = nullptr;
  Program program_;
  Texture stacks_[3], gradient_stacks_[3], transfer_function_;
  VertexArray vertex_array_;
  Buffer vertices_;
  float value_scale_ = 1.0f, value_offset_ = 0.0f;
  bool empty_domain_ = false;
};

void register_methods_2d();

}  // namespace hvr::gl
