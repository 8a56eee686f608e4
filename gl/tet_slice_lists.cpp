// Per-slice cell lists and the active cell list (004 §4.3). View depths in world units; slice
// indices in drawing order (0 = farthest).
#include "gl/tet_slice_lists.h"

#include <algorithm>
#include <cmath>

#include "core/errors.h"

namespace hvr::gl {

namespace {

// Lattice depth k * step, rounded to float as SliceLattice::depth rounds it.
float lattice_depth(std::int64_t k, double step) { return static_cast<float>(static_cast<double>(k) * step); }

// The largest k with depth(k) < d, and the smallest k with depth(k) >= d. Float rounding keeps
// depth(k) non-decreasing in k, so the estimate from a division is corrected by stepping.
std::int64_t last_below(float d, double step) {
  auto k = static_cast<std::int64_t>(std::ceil(static_cast<double>(d) / step)) - 1;
  while (lattice_depth(k + 1, step) < d) ++k;
  while (lattice_depth(k, step) >= d) --k;
  return k;
}
std::int64_t first_at_or_above(float d, double step) { return last_below(d, step) + 1; }

}  // namespace

SliceLattice make_slice_lattice(double step, float near_depth, float far_depth, std::int64_t k_min) {
  HVR_CHECK(step > 0.0);
  SliceLattice lattice;
  lattice.step = step;
  const std::int64_t k_near = std::max(k_min, first_at_or_above(near_depth, step));
  const std::int64_t k_far = last_below(far_depth, step);
  lattice.k_far = k_far;
  lattice.count = k_far >= k_near ? static_cast<int>(k_far - k_near + 1) : 0;
  return lattice;
}

CellSlices cell_slices(const SliceLattice& lattice, float min_depth, float max_depth) {
  // Cut by slice j iff min_depth <= depth(j) < max_depth (the test of cuts()).
  const std::int64_t k_hi = last_below(max_depth, lattice.step);
  const std::int64_t k_lo = first_at_or_above(min_depth, lattice.step);
  CellSlices s;
  const std::int64_t first = std::max<std::int64_t>(0, lattice.k_far - k_hi);
  const std::int64_t last = std::min<std::int64_t>(lattice.count - 1, lattice.k_far - k_lo);
  if (first > last) return s;
  s.first = static_cast<std::int32_t>(first);
  s.last = static_cast<std::int32_t>(last);
  return s;
}

void SliceCellLists::build(std::span<const CellSlices> cells, int slice_count) {
  offsets_.assign(static_cast<std::size_t>(slice_count) + 1, 0);
  for (const CellSlices& s : cells) {
    if (s.empty()) continue;
    HVR_CHECK(s.first >= 0 && s.last < slice_count);
    ++offsets_[static_cast<std::size_t>(s.first) + 1];
  }
  for (std::size_t j = 1; j < offsets_.size(); ++j) offsets_[j] += offsets_[j - 1];
  cells_.resize(offsets_.back());
  std::vector<std::uint32_t> next(offsets_.begin(), offsets_.end() - 1);
  for (std::size_t c = 0; c < cells.size(); ++c)
    if (!cells[c].empty()) cells_[next[static_cast<std::size_t>(cells[c].first)]++] = static_cast<std::uint32_t>(c);
}

void ActiveCellList::advance(int slice, const SliceCellLists& lists, std::span<const CellSlices> cells) {
  // Drop the cells whose last slice came before this one, keeping the others in order.
  std::erase_if(active_, [&](std::uint32_t c) { return cells[c].last < slice; });
  const auto starting = lists.starting(slice);
  active_.insert(active_.end(), starting.begin(), starting.end());
}

}  // namespace hvr::gl
