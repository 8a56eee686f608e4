// The interval bit-streams of paper 004 §4.3: the normalised value range [0, 1] split into K equal
// intervals, one bit per cell per interval (set where the cell's value range meets the interval),
// each stream run-length encoded. Values are normalised scalars (the shader's s), cells index them.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace hvr::gl {

using TetCells = std::span<const std::array<std::uint32_t, 4>>;

// The cells an iso-surface at `iso` passes through: some vertex inside (clamp(s, 0, 1) >= iso, the
// optical model's inside) and some outside. The one exact test both the index and the naive scan
// apply, so that they return the same cells.
inline bool cell_crosses(float clamped_min, float clamped_max, float iso) {
  return clamped_min < iso && iso <= clamped_max;
}

// Every cell tested: the baseline the index is measured against. Ascending cell indices.
// `threads` 0: all hardware threads; the result does not depend on it.
std::vector<std::uint32_t> crossing_cells_naive(std::span<const float> s, TetCells cells, float iso, int threads = 0);

class TetIntervalIndex {
 public:
  TetIntervalIndex() = default;
  // `s`: normalised value per point; `cells`: point indices per cell (each < s.size()); `intervals`
  // K in [1, 65536]. InvariantError for an index out of range (the mesh was validated before).
  TetIntervalIndex(std::span<const float> s, TetCells cells, int intervals);

  // The interval an iso-value falls in: floor(clamp(iso) * K), the last one for iso = 1.
  int interval_of(float iso) const;

  struct Query {
    std::vector<std::uint32_t> cells;   // ascending: the decoded cells that pass cell_crosses
    std::size_t candidates = 0;         // cells whose bit was set in the interval (tested exactly)
    std::size_t runs = 0;               // runs of set bits decoded
  };
  // The same cells as crossing_cells_naive(s, cells, iso); `s` and `cells` must be the ones built from.
  Query query(std::span<const float> s, TetCells cells, float iso) const;
  // The set bits of one interval, decoded (for tests and the docs' statistics).
  std::vector<std::uint32_t> decode(int interval) const;

  int intervals() const { return static_cast<int>(offsets_.empty() ? 0 : offsets_.size() - 1); }
  std::size_t cell_count() const { return cell_count_; }
  std::size_t encoded_bytes() const;  // the run-length streams and their offsets
  std::size_t raw_bytes() const;      // the paper's K * ceil(N / 8) bytes before encoding
  std::size_t set_bits() const { return set_bits_; }  // over all intervals

 private:
  std::size_t cell_count_ = 0, set_bits_ = 0;
  // Stream k is bytes_[offsets_[k] .. offsets_[k + 1]): alternating run lengths, zeros first, as
  // LEB128 varints (a zero-length first run when the stream starts with a set bit); trailing zeros
  // are not stored.
  std::vector<std::uint8_t> bytes_;
  std::vector<std::size_t> offsets_;
};

}  // namespace hvr::gl
