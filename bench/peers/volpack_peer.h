// bench/peers/volpack_peer.h — a peer for the benchmark: Lacroute's VolPack shear-warp renderer
// (Debian libvolpack1-dev, <volpack.h>, -lvolpack), run on its fastest path: a pre-classified,
// run-length-encoded volume (vpClassifyScalars) rendered with vpRenderClassifiedVolume.
//
// Standalone: depends on VolPack and GLM only, not on any hvr module, and it is not part of the
// CMake build. Build by hand, e.g.
//   g++ -std=c++20 -O2 -Wall -Wextra bench/peers/volpack_peer.cpp bench/peers/volpack_smoke.cpp
//       -lvolpack -o volpack_smoke
//
// Conventions (measured by volpack_smoke, see the notes in volpack_peer.cpp):
//
// Object space. Voxel (i, j, k) of an nx × ny × nz volume (x fastest, isotropic unit spacing) sits at
//     p = ((i, j, k) − (n − 1) / 2) / (max(nx, ny, nz) − 1),
// i.e. the box spanned by the voxel centres (hvr's domain) is centred at the origin and its longest
// side is 1. (VolPack's own object space is (idx − n/2) / max(n), voxel i at idx = i; the adapter
// converts.)
//
// View space and image. view_from_object maps object space to an OpenGL-style view space
// (right-handed, looking down −z, +y up). It must be a similarity: rotation, uniform scale and
// translation; anything else (shear, anisotropic scale, reflection) throws std::invalid_argument.
// The projection is
// parallel along −z, and the image of width × height pixels covers view-space
//     y in [−0.5, 0.5] (bottom to top),   x in [−0.5·w/h, 0.5·w/h] (left to right),
// with square pixels, pixel (x, y) centred at (((x + 0.5)/w − 0.5)·w/h, 0.5 − (y + 0.5)/h).
// To zoom, scale view_from_object. Depth translation does not matter (no clipping).
// Row 0 of the returned image is the top row (VolPack's own row 0 is the bottom; the adapter flips).
//
// Colours. The result is RGBA8, **associated (premultiplied)** colour over transparent black:
// rgb = Σ colour·α·transparency, a = accumulated opacity (VolPack's VP_RGBA image). Over black,
// rgb is the final colour.
//
// Optical model (what differs from hvr's docs/optical-model.md):
// - pre-classification: opacity and colour are looked up at the voxels, then VolPack resamples
//   the classified slices bilinearly (hvr classifies after interpolation);
// - opacity[s] is the opacity of one voxel spacing (hvr's default reference length); VolPack
//   corrects it for the slice-to-slice path length, 1 − (1 − a)^sqrt(1 + shear_i² + shear_j²),
//   and stores it quantised to 8 bits per voxel;
// - one sample per slice of the principal axis, no sub-slice sampling, and the intermediate image
//   has the resolution of a slice: a larger output image only magnifies it (the 2D warp is
//   bilinear), so edges show voxel-sized steps;
// - shading (shaded = true): VolPack's normal-table Phong, per voxel before resampling, with
//   central-difference gradients of the 8-bit scalars quantised to 13-bit normal codes
//   (vpNormalIndex, VP_NORM_MAX); two-sided the way hvr is (the normal is flipped to face the
//   viewer); a voxel on the volume's faces, or with a zero gradient, gets ambient light only.
//     colour = rgb·(ambient + diffuse·max(0, n·l)) + specular·max(0, n·h)^shininess
//   With a constant transfer-function colour (one material) VolPack clamps that sum to 1 per voxel,
//   as hvr does; otherwise (one material per channel plus one for specular) it clamps each
//   material's term, and the sum only when the pixel is written to 8 bits;
// - 8-bit scalars only; dimensions up to VP_MAX_VOLUME_DIM = 1024; single-threaded.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace hvr::peers {

struct VolpackScene {
  // 8-bit scalar volume, x fastest, dims nx, ny, nz (each 2..1024), isotropic unit spacing.
  const std::uint8_t* voxels = nullptr;
  int nx = 0, ny = 0, nz = 0;
  // Transfer function over the 256 scalar values, straight (not premultiplied), in [0, 1].
  // opacity[s] is per voxel spacing (see above).
  std::array<float, 256> opacity{};
  std::array<std::array<float, 3>, 256> rgb{};
  // Phong shading with VolPack's normal-indexed shading tables and one directional light.
  bool shaded = false;
  // Material coefficients (hvr's defaults); ambient, diffuse and specular each in [0, 1].
  float ambient = 0.25f, diffuse = 0.75f, specular = 0.25f, shininess = 20.0f;
  glm::vec3 light_dir_view{0.0f, 0.0f, -1.0f};  // direction the light travels, view space (hvr's convention)
  // Classification skipping: voxels below this opacity are dropped from the run-length encoding
  // (VP_MIN_VOXEL_OPACITY).
  float min_opacity = 0.002f;
  // Early ray termination: a pixel stops accumulating at this opacity (VP_MAX_RAY_OPACITY).
  float max_ray_opacity = 0.95f;
  glm::mat4 view_from_object{1.0f};  // see "View space and image" above
  int width = 0, height = 0;
};

struct VolpackTimings {
  double classify_s = 0.0;  // vpClassifyScalars: normals, classification, the three RLE copies
  // Median over the timed frames of vpShadeTable (shaded only) + vpRenderClassifiedVolume.
  double frame_ms = 0.0;
};

struct VolpackResult {
  std::vector<std::uint8_t> rgba;  // width × height × 4, row 0 at the top, associated (premultiplied)
  VolpackTimings timings;
};

// Builds the classified volume, renders one untimed warm-up frame and then `frames` (>= 1) timed
// frames of the same view, and returns the last image. Single-threaded (VolPack has no threads).
// Throws std::invalid_argument for a bad scene and std::runtime_error (with vpGetErrorString) for a
// VolPack failure.
VolpackResult render_volpack(const VolpackScene& scene, int frames);

}  // namespace hvr::peers
