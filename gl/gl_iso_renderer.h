// gl-iso: shaded iso-surfaces by 3D-texture slicing with the alpha test (paper 004 §3): the first
// slice sample at or above the iso-value per pixel, kept by the depth test, then shaded in image
// space by a colour-matrix pass over the framebuffer of gradients, or without gradients by forward
// differences of the material toward the light. The multi-pass interior/exterior method handles
// surfaces that touch the volume's boundary. docs/gl-iso.md has the passes and the derivations.
#pragma once

#include <cstddef>
#include <memory>
#include <optional>
#include <string_view>
#include <utility>
#include <vector>

#include "core/renderer.h"
#include "gl/bricks.h"
#include "gl/context.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "gl/stencil_clip.h"

namespace hvr::gl {

// 004 §3: the gradient texture and a 4x4 colour-matrix pass, or the gradient-less forward
// difference toward the light (a quarter of the texture memory).
enum class GlIsoShading { kGradient, kGradientless };
// Which first hits are kept. kBoth: the paper's multi-pass method (Figure 7 right): rays whose first
// sample lies inside the surface (s >= iso) show where they leave it, the others where they enter
// it (the optical model's rule). kExterior: the single alpha-test pass (Figure 7 left): the first
// sample at or above the iso-value, so the solid's cut faces on the box show as caps. kInterior:
// only the rays that start inside, the reversed alpha-test pass alone.
enum class GlIsoSide { kBoth, kExterior, kInterior };
// How the multi-pass method marks the rays that start inside. kSlices (the paper's): the depth
// buffer set one slice spacing behind the box's entry point, so the first slice sample behind it
// decides. kFaces: the box's front faces, textured, decide from the value at the entry point
// itself, the ray caster's rule (no rim where the surface crosses the first slice spacing).
enum class GlIsoBoundary { kSlices, kFaces };

struct GlIsoOptions {
  GlIsoShading shading = GlIsoShading::kGradient;
  GlIsoSide side = GlIsoSide::kBoth;
  GlIsoBoundary boundary = GlIsoBoundary::kSlices;
  double step = 0.5;             // slice spacing in reference lengths
  int slices = 0;                // > 0: this many slices across the bounding sphere instead
  double difference_step = 1.0;  // gradient-less: the shift toward the light, reference lengths
  double gain = 0.0;             // gradient-less: diffuse = gain * difference; 0: from the data
  int bits = 0;                  // 8 or 16 bits per texture channel; 0: 8 for uint8 volumes, else 16
  int max_texture_size = 0;      // > 0: brick volumes larger than this per axis
  ContextKind context = ContextKind::kAuto;
};

// Strict: an unknown key, a value out of range or an option of the other variant is an InputError.
GlIsoOptions parse_gl_iso_options(const MethodOptions& options);

class GlIsoRenderer final : public Renderer {
 public:
  explicit GlIsoRenderer(const GlIsoOptions& options);
  ~GlIsoRenderer() override;
  std::string_view name() const override { return "gl-iso"; }
  // InputError for a mesh scene or a mode other than iso. Uploads one texture per brick: RGBA
  // (encoded unit gradient, value) for gradient shading, one channel otherwise. The iso-value is
  // read per frame, so changing it needs no new prepare().
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  std::vector<std::pair<std::string, double>> prepare_stats() const override;

  // Bytes of the volume textures prepare() uploaded (all bricks).
  std::size_t texture_bytes() const { return texture_bytes_; }
  std::uint64_t memory_bytes() const override { return texture_bytes_; }
  // The last frame's first hit per pixel as the distance t along the pixel's ray (world units, the
  // ray caster's t: from the eye, or from the eye plane for orthographic views), row 0 at the top;
  // +infinity where no surface was hit. Read back from the depth buffer on each call.
  std::vector<float> hit_distances() const;

 private:
  struct Targets;  // the frame's textures and framebuffers
  struct Brick {
    BrickExtent extent;
    Texture texture;  // RGBA: 0.5 n + 0.5 and the value (gradient); R: the value (otherwise)
  };
  // Draws each brick's range of `vertices` (world xyz) with its texture and ownership uniforms.
  void draw_bricks(GLuint program, const Buffer& vertices, const std::vector<std::pair<GLint, GLsizei>>& ranges) const;
  // Passes 3 and 4 under the scene's clip, slice by slice (either program may be 0: skipped).
  void draw_clipped(GLuint exterior, GLuint interior, bool mark, const View& view);
  void draw_screen_pass() const;
  void upload_box(const glm::dvec3& lo, const glm::dvec3& hi) const;  // into box_vertices_

  std::shared_ptr<Context> context_;  // first member: created first, destroyed last
  GlIsoOptions options_;
  const Scene* scene_ = nullptr;
  bool empty_domain_ = false;
  bool gradient_texture_ = false;      // the scene is shaded with the gradient variant
  bool forward_difference_ = false;    // the scene is shaded with the gradient-less variant
  float value_scale_ = 1.0f, value_offset_ = 0.0f;  // s = texel * scale + offset
  BrickGrid grid_;
  std::vector<Brick> bricks_;
  std::size_t texture_bytes_ = 0;
  // Gradient-less gain from the data: mean |grad s| (normalised units per world length) of the
  // voxels in each of 256 value bins, so that a new iso-value needs no preprocessing.
  std::vector<float> gradient_by_value_;
  ShaderVariants slice_programs_{"gl_iso.vert", "gl_iso_slice.frag"};
  ShaderVariants boundary_program_{"gl_iso.vert", "gl_iso_boundary.frag"};
  ShaderVariants color_matrix_program_{"gl_iso_screen.vert", "gl_iso_color_matrix.frag"};
  ShaderVariants pixel_texture_program_{"gl_iso_screen.vert", "gl_iso_pixel_texture.frag"};
  ShaderVariants difference_program_{"gl_iso_screen.vert", "gl_iso_difference.frag"};
  VertexArray vertex_array_, screen_vertex_array_;
  Buffer slice_vertices_, box_vertices_;
  // Per frame: each brick's range of slice vertices in slice_vertices_, and per slice (for
  // clipping) its plane offset and range; the vertices on the CPU (the clip's window bounds).
  using SliceRange = StencilClip::Slice;
  std::vector<std::pair<GLint, GLsizei>> brick_ranges_;
  std::vector<std::vector<SliceRange>> slice_ranges_;
  std::vector<float> slice_vertex_data_;
  std::optional<StencilClip> clip_;  // the scene's clip geometry, when it has one
  std::unique_ptr<Targets> targets_;
  View last_view_;
};

// Registers "gl-iso"; called by gl::register_methods().
void register_gl_iso_method();

}  // namespace hvr::gl
