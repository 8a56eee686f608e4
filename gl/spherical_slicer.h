// slice3d on a spherical shell (004 §2, "pixel textures for spherical domains"): view-aligned
// slices across the shell's outer sphere on slice3d's lattice; the fragment shader computes each
// pixel's (lon, lat, r) from its world position and samples the 3D texture there, with slice3d's
// transfer function, opacity correction and compositing (docs/spherical.md). World space on the CPU.
#pragma once

#include "core/renderer.h"
#include "core/spherical_domain.h"
#include "gl/context.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "gl/slice3d_renderer.h"

namespace hvr::gl {

class SphericalSlicer {
 public:
  // `context` outlives the slicer.
  SphericalSlicer(Context& context, const Slice3dOptions& options);
  ~SphericalSlicer();  // makes the context current, so that the GL objects are freed in it
  SphericalSlicer(const SphericalSlicer&) = delete;
  SphericalSlicer& operator=(const SphericalSlicer&) = delete;

  // The volume texture (normalised R32F, periodic along longitude on a full circle). InputError
  // for what it does not draw: iso, shading, clip, pre-classification, a volume over the texture
  // limit (spherical volumes are not bricked).
  void prepare(const Scene& scene);
  Image render(const View& view, FrameStats& stats);

 private:
  Context& context_;
  Slice3dOptions options_;
  const Scene* scene_ = nullptr;
  SphericalMapping mapping_;
  ShaderVariants programs_{"spherical.vert", "spherical.frag"};
  Texture volume_;
  Texture transfer_function_;
  Texture corrected_transfer_function_;   // rgb, 1 - (1 - a)^k for corrected_k_
  float corrected_k_ = -1.0f;
  TargetCache targets_;
  VertexArray vertex_array_;
  Buffer vertices_;
};

}  // namespace hvr::gl
