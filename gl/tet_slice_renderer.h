// tet-slice: direct volume rendering of tetrahedral meshes by slicing (paper 004 §4.2): each slice
// is the planar iso-surface of the vertices' view depth, cut from every cell it crosses on the
// CPU, the scalar interpolated per pixel, classified and blended back to front.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string_view>
#include <utility>
#include <vector>

#include "core/renderer.h"
#include "gl/context.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "gl/tet_slice_lists.h"

namespace hvr::gl {

enum class CellLists { kActive, kNaive };

struct TetSliceOptions {
  double step = 0.5;                        // slice spacing in reference lengths
  int slices = 0;                           // > 0: this many slices across the bounds' diagonal instead
  Precision accumulation = Precision::kRgba32f;
  CellLists lists = CellLists::kActive;     // active cell list, or every cell tested every slice
  int tf_size = 4096;                       // transfer-function table entries
  bool skip_transparent = true;             // dvr: leave out cells that classify as transparent
  bool exact_chord_ends = true;             // dvr: weigh chord ends by the boundary crossings
  int threads = 0;                          // polygon cutting; 0: all hardware threads
  ContextKind context = ContextKind::kAuto;
};

// Strict: an unknown key or a value out of range is an InputError naming it.
TetSliceOptions parse_tet_slice_options(const MethodOptions& options);

class TetSliceRenderer final : public Renderer {
 public:
  explicit TetSliceRenderer(const TetSliceOptions& options);
  std::string_view name() const override { return "tet-slice"; }
  // InputError for a volume scene, iso mode or shading; builds the normalised vertex scalars.
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  std::vector<std::pair<std::string, double>> prepare_stats() const override;
  // What prepare() built, and the last frame's per-slice and active cell lists.
  std::uint64_t memory_bytes() const override {
    return prepared_bytes_ + lists_.memory_bytes() + active_.memory_bytes();
  }

 private:
  // One mesh vertex in view space for this frame: x, y along the view's right and up, depth
  // along the view axis from the eye plane (world units), and its normalised scalar (unclamped:
  // clamping follows interpolation, as for every method).
  struct ViewVertex {
    float x, y, depth, s;
  };
  std::shared_ptr<Context> context_;        // first member: created first, destroyed last
  TetSliceOptions options_;
  const Scene* scene_ = nullptr;
  std::vector<float> values_;               // normalised scalar per point
  // Whether every fragment with a scalar in [lo, hi] reads an opacity of 0 from the table.
  bool transparent(float lo, float hi) const;
  bool skip_ = false;                       // skip transparent cells and sections (dvr)
  std::vector<std::uint32_t> opaque_before_;  // table entries with alpha > 0 among the first i
  std::vector<std::uint32_t> candidates_;   // the cells that can contribute, ascending
  std::vector<std::uint8_t> used_;          // 1 where a candidate cell uses the point
  double diagonal_ = 0.0;                   // of the mesh bounds, world units
  // Per frame, kept to avoid reallocating.
  std::vector<ViewVertex> vertices_;
  std::vector<CellSlices> cell_slices_;
  SliceCellLists lists_;
  ActiveCellList active_;
  std::vector<std::uint32_t> cut_;           // the naive path's cells cut by one slice
  // One chunk of cell sections, drawn with one upload: each cell, the slice that cuts it, its
  // first output triangle, and the triangles (x, y in NDC, s per vertex).
  std::vector<std::uint32_t> chunk_cells_, chunk_slices_, chunk_first_;
  std::vector<std::uint8_t> chunk_masks_;
  std::vector<float> triangles_;
  // Per slice: its depth (the lattice's float) and the NDC scale of its view-space x and y.
  struct SliceParams {
    float depth, sx, sy;
  };
  std::vector<SliceParams> slice_params_;
  // Draws the boundary faces into ends_texture_: per pixel the nearest entry and the farthest
  // exit (relative depth, scalar).
  void draw_chord_ends(const View& view, float depth_origin);
  // Reads the chord ends back and keeps, per kTile^2 pixels, the deepest entry and the nearest
  // exit (relative depths), which tell the sections far from every chord end.
  void read_chord_end_tiles(const View& view, float eye_depth);
  std::vector<float> ends_pixels_;
  std::vector<float> tile_entry_max_, tile_exit_min_;
  int tiles_x_ = 0, tiles_y_ = 0;
  // Blends one sample for each chord too short to hold a slice sample (into the bound target).
  // `eye_depth`: the eye plane's depth relative to the frame's depth origin.
  void draw_short_chords(const View& view, const Scene& scene, double step, float eye_depth);
  std::vector<std::array<std::uint32_t, 3>> boundary_faces_;  // outward; empty unless chord ends
  std::vector<float> face_corners_;         // per frame: x, y, depth of each boundary corner
  Texture ends_texture_;
  Renderbuffer ends_depth_;
  Framebuffer ends_framebuffer_;
  int ends_width_ = 0, ends_height_ = 0;
  ShaderVariants ends_program_{"tet_slice_ends.vert", "tet_slice_ends.frag"};
  ShaderVariants programs_{"tet_slice.vert", "tet_slice.frag"};
  Texture transfer_function_, corrected_transfer_function_;
  float corrected_k_ = -1.0f;
  TargetCache targets_;
  VertexArray vertex_array_, empty_vertex_array_;
  Buffer vertex_buffer_;
  std::size_t prepared_bytes_ = 0;
};

// Registers "tet-slice"; called by gl::register_methods().
void register_tet_slice_method();

}  // namespace hvr::gl
