// Clip-plane convolution (002 §4): a plane through the volume drawn orthogonally into an offscreen
// float target (the 3D texture sampled on the plane), filtered by the toolbox of
// core/image_filters.h in further passes, read back; and the filtered plane embedded in the 3D view
// of the volume cut away in front of it. World space on the CPU; pass 1 maps pixels to the
// volume's index space (voxel centres at integers). docs/convolution.md has the passes and rules.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/clip_geometry.h"
#include "core/image.h"
#include "core/image_filters.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "gl/context.h"
#include "gl/objects.h"
#include "gl/shaders.h"

namespace hvr::gl {

// A plane and the frame its image is drawn in: seen from the side `normal` points to, image +x
// along `right`, image up along `up` (world +y projected into the plane; for a normal along
// +-y, world -+z, as the camera at elevation +-90 sees it). All unit, world space.
struct SlicePlane {
  glm::dvec3 point{0.0}, normal{0.0, 0.0, 1.0};
  glm::dvec3 right{1.0, 0.0, 0.0}, up{0.0, 1.0, 0.0};
};

// The plane through `point` with normal `normal` (any length > 0) and its frame.
SlicePlane make_plane(const glm::dvec3& point, const glm::dvec3& normal);

// "x=F" | "y=F" | "z=F": the plane across the domain box [lo, hi] at fraction F in [0, 1] of that
// axis (normal +axis); or "px,py,pz,nx,ny,nz": a world point and normal. InputError naming `what`.
SlicePlane parse_plane(std::string_view text, const glm::dvec3& lo, const glm::dvec3& hi, std::string_view what);

// The image's pixel lattice on the plane: square pixels `pixel_size` world units apart, centred on
// the bounding rectangle of plane ∩ domain box (in the plane's frame). Pixel centres sit at
// integer pixel coordinates: pixel (x, y) lies at first + pixel_size (x right - y up).
struct PlaneGrid {
  SlicePlane plane;
  int width = 0, height = 0;
  double pixel_size = 1.0;
  glm::dvec3 first{0.0};  // world centre of pixel (0, 0), the top left

  glm::dvec3 world(double x, double y) const { return first + pixel_size * (x * plane.right - y * plane.up); }
  // Pixel coordinates of the projection of world point p onto the plane.
  glm::dvec2 pixel(const glm::dvec3& p) const;
};

// Without `size`: pixel_size = the smallest voxel spacing and as many pixels as fit the
// rectangle's extent (so an axis plane of an isotropic volume puts its pixels on voxel centres).
// With `size` (W, H): pixel_size the smallest that spans the extent with W x H centres.
// InputError (naming `what`) when the plane misses the domain box or the image exceeds
// kMaxPlaneImageSide per side.
inline constexpr int kMaxPlaneImageSide = 16384;
PlaneGrid make_plane_grid(const SlicePlane& plane, const Volume& volume, std::optional<glm::ivec2> size,
                          std::string_view what);

// Whether a world point lies in the domain box (voxel-centre box), allowing 1e-6 voxel for the
// rounding of points meant to lie on its faces.
bool inside_domain(const Volume& volume, const glm::dvec3& p);
// inside_domain for each pixel centre, row 0 at the top: the plane polygon.
std::vector<std::uint8_t> plane_mask(const PlaneGrid& grid, const Volume& volume);

// The GL passes. One object per context; prepare() uploads the volume once.
class PlaneConvolver {
 public:
  explicit PlaneConvolver(ContextKind kind);
  ~PlaneConvolver();
  // The normalised volume (normalised_samples) as an R32F 3D texture; pass 1 interpolates it.
  void prepare(const Scene& scene);
  // Pass 1, then the filter's passes, one read-back. Phases: "plane pass", "filter passes",
  // "readback".
  GreyImage sample_and_filter(const PlaneGrid& grid, const FilterSpec& spec, FrameStats& stats);
  // The filter's passes on an uploaded image (no volume needed).
  GreyImage filter(const GreyImage& image, const FilterSpec& spec, FrameStats& stats);

 private:
  struct Target;  // an R32F texture with its framebuffer
  Target& target(int index, int width, int height);
  void run_filter_passes(int& current, const FilterSpec& spec, FrameStats& stats);
  GreyImage read(int index);
  // The filter passes from target 0 and the readback, each timed into stats.phases_ms.
  GreyImage filter_and_read(const FilterSpec& spec, FrameStats& stats);
  void draw_into(int index, GLuint program, int input);

  std::shared_ptr<Context> context_;  // first member: created first, destroyed last
  Texture volume_;
  glm::ivec3 dims_{0};
  const Volume* volume_ptr_ = nullptr;
  std::vector<std::unique_ptr<Target>> targets_;  // two, ping-pong
  VertexArray vertex_array_;
  ShaderVariants plane_{"convolution.vert", "convolution_plane.frag"};
  ShaderVariants separable_{"convolution.vert", "convolution_separable.frag"};
  ShaderVariants sobel_{"convolution.vert", "convolution_sobel.frag"};
  ShaderVariants laplacian_{"convolution.vert", "convolution_laplacian.frag"};
  ShaderVariants median_{"convolution.vert", "convolution_median.frag"};
  ShaderVariants zero_crossings_{"convolution.vert", "convolution_zero_crossings.frag"};
};

// Filter response -> grey: (v - lo) / (hi - lo), clamped to [0, 1] for display.
struct GreyRange {
  float lo = 0.0f, hi = 1.0f;
};
// The automatic range over the pixels inside the plane polygon: none, median, blur, box and zero
// crossings [0, 1] (normalised scalars and marks); sobel [0, max]; laplacian and log [-m, m] with
// m = max |response| (0 maps to mid grey). A flat response (max 0) keeps [0, 1] or [-1, 1].
GreyRange auto_range(const GreyImage& response, const std::vector<std::uint8_t>& mask, const FilterSpec& spec);
float to_grey(float response, GreyRange range);
// Opaque grey inside the polygon, transparent (0, 0, 0, 0) outside.
Image to_display(const GreyImage& response, const std::vector<std::uint8_t>& mask, GreyRange range);

// The closed mesh cut away for the embedded view: the part of the domain box, grown by a margin
// of 1% of its diagonal plus a voxel, on the viewer's side of the plane (the side the view's rays
// come from: the eye's side in perspective, -forward's in orthographic). InputError when the
// view looks along the plane (no side faces the viewer).
ClipGeometry front_cut(const SlicePlane& plane, const View& view, const Volume& volume);
// The filtered plane composited onto `clipped` (the 3D view rendered with front_cut as its clip):
// each pixel whose ray meets the plane inside the domain box takes the grey of the response
// bilinearly interpolated (clamped to edge) at that point, opaque; every other pixel is
// `clipped`'s. Exact because nothing remains in front of the plane (docs/convolution.md).
Image embed_plane(const Image& clipped, const View& view, const PlaneGrid& grid, const Volume& volume,
                  const GreyImage& response, GreyRange range);
// Whether pixel (x, y) of the view shows the plane, and the plane point it shows.
bool view_pixel_on_plane(const View& view, const PlaneGrid& grid, const Volume& volume, int x, int y, glm::dvec3& hit);

}  // namespace hvr::gl
