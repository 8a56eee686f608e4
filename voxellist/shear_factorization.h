// The shear/warp factorisation of a parallel view (000 §3.3, docs/shearwarp.md), shared by every
// shearwarp path so that they splat onto the same base plane and warp it the same way: the
// principal axis w of the view direction, the per-slice shear (s_u, s_v), the translation that
// keeps the base plane non-negative, and the nearest-neighbour splat offsets of each slice.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/image.h"
#include "voxellist/extract.h"
#include "voxellist/render_list.h"

namespace hvr::voxellist {

struct ShearFactorization {
  int w_axis = 2, u_axis = 0, v_axis = 1;
  int nu = 0, nv = 0, nw = 0;
  double su = 0.0, sv = 0.0, tu = 0.0, tv = 0.0;
  int width = 0, height = 0;  // the base plane, W x H pixels
  bool forward_w = true;      // the ray meets slice 0 first

  // The direction cluster: 4 * (ray travels -w) + 2 * (s_u < 0) + (s_v < 0).
  int cluster() const { return (forward_w ? 0 : 4) + (su < 0.0 ? 2 : 0) + (sv < 0.0 ? 1 : 0); }
  // The base-plane pixel of voxel (u, v) of slice w is (u + offset_u(w), v + offset_v(w)).
  int offset_u(int w) const { return static_cast<int>(std::floor(su * w + tu + 0.5)); }
  int offset_v(int w) const { return static_cast<int>(std::floor(sv * w + tv + 0.5)); }
  // The buffers carry a one-pixel border of zeros (the warp reads past the edges without tests):
  // pixel (u, v) is at (v + 1) * stride() + u + 1.
  std::size_t stride() const { return static_cast<std::size_t>(width) + 2; }
  std::size_t pixels() const { return stride() * static_cast<std::size_t>(height + 2); }
  std::size_t padded(int u, int v) const {
    return static_cast<std::size_t>(v + 1) * stride() + static_cast<std::size_t>(u + 1);
  }
  // The position of slice w along the ray, 0 for the slice it meets first.
  int rank(int w) const { return forward_w ? w : nw - 1 - w; }
};

// `forward`: the view direction in grid coordinates (the world axes; the grid is isotropic).
// Ties between equal |d| components go to the lower axis.
inline ShearFactorization factorize(const glm::dvec3& forward, const glm::ivec3& dims) {
  ShearFactorization f;
  const glm::dvec3 d = glm::normalize(forward);
  f.w_axis = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(d[a]) > std::abs(d[f.w_axis])) f.w_axis = a;
  const std::array<int, 3> axes = copy_axes(f.w_axis);
  f.u_axis = axes[0];
  f.v_axis = axes[1];
  f.nu = dims[f.u_axis];
  f.nv = dims[f.v_axis];
  f.nw = dims[f.w_axis];
  f.su = -d[f.u_axis] / d[f.w_axis];
  f.sv = -d[f.v_axis] / d[f.w_axis];
  f.tu = f.su < 0.0 ? -f.su * (f.nw - 1) : 0.0;
  f.tv = f.sv < 0.0 ? -f.sv * (f.nw - 1) : 0.0;
  f.width = f.nu + static_cast<int>(std::ceil(std::abs(f.su) * (f.nw - 1))) + 1;
  f.height = f.nv + static_cast<int>(std::ceil(std::abs(f.sv) * (f.nw - 1))) + 1;
  f.forward_w = d[f.w_axis] > 0.0;
  return f;
}

// The base-plane rectangle (inclusive, unpadded) that voxels can have reached; empty when u1 < u0.
struct BaseBox {
  int u0 = 0, u1 = -1, v0 = 0, v1 = -1;
};

// The warp: each pixel's ray meets the base plane (w = 0) at an affine function of the pixel;
// bilinear between base-plane pixel centres, zero outside, composited over `background`. Only
// the image pixels within a pixel of `box` are written (the rest keep what `image` holds, which
// must be the background). `base` is the padded associated-RGBA base plane. Defined in
// shear_warp.cpp.
void warp_base_plane(const View& view, const Grid& grid, const ShearFactorization& f, const glm::vec4* base,
                     const BaseBox& box, const glm::vec4& background, Image& image, int threads);

}  // namespace hvr::voxellist
