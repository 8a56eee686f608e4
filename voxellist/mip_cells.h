// mipcells: high-quality MIP on trilinear cells (000 §4.2). Cells are sorted by their maximum
// (then minimum) and projected in that order through per-view footprint templates; at each
// covered pixel a cell is skipped when its maximum cannot beat the pixel, else a Bernstein bound
// and then the exact maximum of the cubic along the ray/cell segment are taken. Per view cluster
// (12 of the 24 quarter-faces of the direction cube) cells that cannot be any ray's maximum are
// removed beforehand. Geometry is in the volume's index space (voxel centres at integers, cell
// (i, j, k) = [i, i+1] x [j, j+1] x [k, k+1]); docs/mipcells.md has the derivations.
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

#include "core/renderer.h"

namespace hvr::voxellist {

struct MipCellsOptions {
  bool elimination = true;  // per-view-cluster cell elimination (000 §4.2.1)
  double tolerance = 0.0;   // elimination removes cells up to this much above the bound (normalised
                            // units); the ray maximum is then off by at most 2 * tolerance
  double budget_ms = 0.0;   // stop the frame once this much time has passed (0: no limit)
  std::int64_t cells = 0;   // project only the first `cells` cells of the sorted list (0: all)
  bool bound = true;        // the per-pixel Bernstein bound before the exact maximum
  int subpixels = 4;        // footprint templates per pixel and axis (000 §4.2.3 uses 4)
  int threads = 0;          // 0: all hardware threads
};

// Reads the "method" options of mipcells; unknown keys are an InputError.
MipCellsOptions parse_mip_cells_options(const MethodOptions& options);

// The view cluster (0..11) of an index-space viewing direction: 4 * w + 2 * (s_u < 0) + (s_v < 0)
// with w the axis of the largest |d| (ties: the lower axis), (u, v) the other two axes in order,
// and s the direction turned so that d_w > 0 (d and -d see the same MIP).
int view_cluster(const glm::dvec3& index_direction);

// What the last frame did.
struct MipCellsFrame {
  int cluster = 0;
  bool elimination = false;           // the cluster's list was used (off, or the eye plane cuts the box)
  std::uint64_t list_cells = 0;       // cells of the cluster's list above the transfer function's floor
  std::uint64_t budget_cells = 0;     // cells the budget let the frame reach (list_cells when unlimited)
  std::uint64_t cells_reached = 0;    // list position after which no tile looked at any cell
  std::uint64_t cell_visits = 0;      // (cell, tile) pairs projected
  std::uint64_t pixel_tests = 0;      // (cell, pixel) pairs tested against the cell maximum
  std::uint64_t bound_rejections = 0; // segments the Bernstein bound ruled out
  std::uint64_t exact_evaluations = 0;// segments whose exact maximum was taken
  std::uint64_t pixel_updates = 0;    // of those, the ones that raised the pixel
  std::uint64_t tiles_stopped = 0;    // image tiles whose pixels all beat the next cell before the end
  bool complete = true;               // every cell of the list had its chance (no budget stop)
};

class MipCellsRenderer final : public Renderer {
 public:
  explicit MipCellsRenderer(const MipCellsOptions& options);
  std::string_view name() const override { return "mipcells"; }
  // Normalised samples, the sorted cell list above the floor, and the 12 clusters' kept sets.
  void prepare(const Scene& scene) override;
  Image render(const View& view, FrameStats& stats) override;
  std::vector<std::pair<std::string, double>> prepare_stats() const override;
  // The samples, the sorted cells, the kept sets and the cluster lists built so far.
  std::uint64_t memory_bytes() const override;

  const MipCellsFrame& last_frame() const { return frame_; }
  // The last frame's ray maxima (normalised scalar, row 0 at the top; -1: no cell reached the
  // pixel). Progressive frames only raise these.
  const std::vector<double>& maxima() const { return maxima_; }

  // Per candidate cell (sorted order): its corner maximum and the cell's lower corner.
  struct Cell {
    float cmax;
    std::uint16_t i, j, k;
  };

 private:
  const std::vector<std::uint32_t>& cluster_list(int cluster);
  const std::vector<std::uint32_t>& all_cells();

  MipCellsOptions options_;
  const Scene* scene_ = nullptr;  // outlives the renderer's use of it (prepare .. render)
  bool empty_domain_ = false;
  glm::ivec3 dims_{0};
  std::vector<float> samples_;    // normalised, x fastest
  std::vector<Cell> cells_;       // above the floor, by descending maximum, then minimum
  // With elimination: per cluster, bit p set when candidate p is kept (bitsets over cells_).
  std::vector<std::vector<std::uint64_t>> kept_;
  std::vector<std::vector<std::uint32_t>> lists_;  // per cluster, built on first use
  std::vector<bool> list_built_;
  std::vector<std::uint32_t> all_;                 // 0 .. cells_.size() - 1, built on first use
  std::uint64_t grid_cells_ = 0;
  double sort_ms_ = 0.0, elimination_s_ = 0.0;
  MipCellsFrame frame_;
  std::vector<double> maxima_;
  std::vector<std::size_t> tile_offset_;   // per-frame scratch, kept for its capacity
  struct TileEntry {
    Cell cell;
    std::uint32_t position;  // in the frame's list
  };
  std::vector<TileEntry> tile_cells_;
  std::vector<std::uint8_t> in_box_;
};

// Registers mipcells with make_renderer.
void register_mipcells();

}  // namespace hvr::voxellist
