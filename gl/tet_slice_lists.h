// Per-slice cell lists and the active cell list of tet-slice (paper 004 §4.3). Slices are planes
// at view depth t_k = k * step (world units along the view axis from the eye plane); everything
// here works on per-vertex view depths and slice indices in drawing order.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace hvr::gl {

// The slices of one frame, farthest first (drawing order, back to front): slice j lies at depth
// (k_far - j) * step. Depths here are measured from a lattice point near the mesh (the renderer
// subtracts it in double precision), so floats resolve the slices however far the eye is. The
// depth of a slice is computed here and nowhere else, so the lists and the polygon cutter compare
// vertex depths against the same float.
struct SliceLattice {
  double step = 1.0;          // world units, > 0
  std::int64_t k_far = 0;     // lattice index of slice 0
  int count = 0;              // slices j = 0 .. count - 1
  float depth(int j) const { return static_cast<float>(static_cast<double>(k_far - j) * step); }
};

// The lattice covering depths [near, far): indices k >= k_min with depth(k) in that range (the
// renderer's k_min keeps slices off and behind the eye plane). Empty when there is none.
SliceLattice make_slice_lattice(double step, float near_depth, float far_depth, std::int64_t k_min);

// A cell's slices in drawing order: it is cut by slices first .. last (first <= last), or by none
// (first > last). A vertex lies "beyond" slice j when its depth is > depth(j); the cell is cut
// when some but not all of its vertices lie beyond, i.e. min depth <= depth(j) < max depth. The
// plane's own vertices count as in front, so a face lying in a slice is drawn by exactly one of
// its two cells (the one behind it) and the mesh's far boundary not at all.
struct CellSlices {
  std::int32_t first = 0, last = -1;
  bool empty() const { return first > last; }
};

// Whether slice depth t cuts a cell with these vertex depths (the test above; the naive path's).
inline bool cuts(const std::array<float, 4>& depth, float t) {
  const int beyond = (depth[0] > t) + (depth[1] > t) + (depth[2] > t) + (depth[3] > t);
  return beyond > 0 && beyond < 4;
}

// The slices cutting a cell whose vertex depths span [min_depth, max_depth], exactly by cuts().
CellSlices cell_slices(const SliceLattice& lattice, float min_depth, float max_depth);

// Each cell in the list of its first slice, with its last slice kept beside it (004 §4.3 keeps a
// cell in the lists of both its first and its last slice; knowing the last one per cell is the
// same information without the second list). Built by a counting sort, stable in cell order.
class SliceCellLists {
 public:
  // `cells[c]` are cell c's slices; every non-empty range must lie in [0, slice_count).
  void build(std::span<const CellSlices> cells, int slice_count);
  // The cells whose first slice is `slice`, in ascending cell order.
  std::span<const std::uint32_t> starting(int slice) const {
    return {cells_.data() + offsets_[slice], cells_.data() + offsets_[slice + 1]};
  }
  int slice_count() const { return static_cast<int>(offsets_.size()) - 1; }
  std::size_t listed() const { return cells_.size(); }
  std::size_t memory_bytes() const { return (offsets_.capacity() + cells_.capacity()) * sizeof(std::uint32_t); }

 private:
  std::vector<std::uint32_t> offsets_{0};  // slice j's cells are cells_[offsets_[j] .. offsets_[j + 1])
  std::vector<std::uint32_t> cells_;
};

// The cells contributing to the slice being drawn, updated incrementally: moving to the next
// slice drops the cells that ended before it and appends the cells starting at it (004 §4.3).
class ActiveCellList {
 public:
  void clear() { active_.clear(); }
  // Moves to `slice`, which must follow the previous one by 1 (or be 0 after clear()).
  // `cells` are the ranges the lists were built from.
  void advance(int slice, const SliceCellLists& lists, std::span<const CellSlices> cells);
  std::span<const std::uint32_t> cells() const { return active_; }
  std::size_t memory_bytes() const { return active_.capacity() * sizeof(std::uint32_t); }

 private:
  std::vector<std::uint32_t> active_;
};

}  // namespace hvr::gl
