// sweep: textured sweep-planes (002 §2, §3, §5). For each scanline the plane through its rays is
// cut out of the 3D texture and drawn in an adjusted projection whose framebuffer rows are the
// samples along the rays; the buffer is read back and composited in software (DVR), or searched
// for the first iso crossing and shaded (iso). The GPU only resamples.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "core/renderer.h"
#include "gl/context.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "raycast/ray_march.h"

namespace hvr::sweep {

enum class Resampling { kGpu, kCpu };             // texture unit, or the same samples on the CPU
enum class Normals { kSmooth, kBuffer, kGradientTexture };
// Iso mode with semi-transparent material in front of the surface (002 §6): none; the paper's
// optimised path (the surface's depth, then an ordinary back-to-front 3D-texture pass with the
// depth test); or the same composited in software along the sweep buffers.
enum class Transparent { kNone, kZbuffer, kSoftware };

struct SweepOptions {
  double step = 0.25;                   // sample spacing along the rays, reference lengths
  double early_termination = 1.0;       // DVR: stop a ray at this opacity (1: off)
  Resampling resampling = Resampling::kGpu;
  Normals normals = Normals::kSmooth;   // iso: grid-gradient interpolation, buffer differences, or a gradient texture
  int batch = 16;                       // scanlines per framebuffer read
  bool perspective_correction = true;   // false: linear screen-space interpolation (002 §5's caveat)
  Transparent transparent = Transparent::kNone;
  double slice_step = 0.25;             // the z-buffer pass's slice spacing, reference lengths
  int threads = 0;
  gl::ContextKind context = gl::ContextKind::kAuto;
};

SweepOptions parse_sweep_options(const MethodOptions& options);

class SweepRenderer final : public Renderer {
 public:
  explicit SweepRenderer(const SweepOptions& options);
  std::string_view name() const override { return "sweep"; }
  // The 3D texture (GPU resampling: the normalised scalar, or gradient and scalar for the
  // gradient-texture normals); the CPU grid for CPU resampling and shaded DVR. No gradient volume
  // for smooth or buffer normals: grid gradients are made per scanline, where a hit needs them.
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  // The CPU grid, the 3D textures and the last frame's sweep-plane buffer.
  std::uint64_t memory_bytes() const override {
    return (grid_ ? grid_->memory_bytes() : 0) + texture_bytes_ + target_bytes_;
  }

  // Iso mode: the last frame's hit per pixel, as t along the pixel ray (NaN: none). For tests.
  const std::vector<double>& last_hits() const { return hit_t_; }

 private:
  struct Frame;  // one frame's sweep geometry (sweep_renderer.cpp)
  void resample_gpu(const Frame& f, int first, int count, std::vector<float>& out);
  void resample_cpu(const Frame& f, int first, int count, std::vector<float>& out) const;
  Image zbuffer_pass(const Frame& f, const Image& surface);

  std::shared_ptr<gl::Context> context_;  // GPU resampling only; first member: created first, destroyed last
  SweepOptions options_;
  const Scene* scene_ = nullptr;
  std::optional<raycast::GridField> grid_;  // samples (CPU resampling, smooth normals), gradients if shaded DVR
  std::optional<gl::ShaderVariants> programs_;
  std::optional<gl::Texture> volume_, target_;
  std::optional<gl::ShaderVariants> slice_programs_;           // the z-buffer pass (slice3d's shaders)
  std::optional<gl::Texture> scalar_, transfer_function_, pass_color_, pass_depth_;
  std::optional<gl::Framebuffer> pass_framebuffer_;
  std::optional<gl::Framebuffer> framebuffer_;
  std::optional<gl::VertexArray> vertex_array_;
  std::optional<gl::Buffer> vertices_;
  int target_width_ = 0, target_height_ = 0;
  std::uint64_t texture_bytes_ = 0, target_bytes_ = 0;
  std::vector<double> hit_t_;
  bool empty_domain_ = false;
};

void register_methods();

}  // namespace hvr::sweep
