// The interval bit-streams (004 §4.3), built in one pass over the cells with an open run per
// interval, and the naive scan they are measured against. Normalised scalar units throughout.
#include "gl/tet_interval_index.h"

#include <omp.h>

#include <algorithm>
#include <cmath>

#include "core/errors.h"

namespace hvr::gl {

namespace {

struct Range {
  float lo, hi;
};

// The cell's value range after the optical model's clamp (inside-ness is decided on clamped s).
inline Range cell_range(std::span<const float> s, const std::array<std::uint32_t, 4>& t) {
  float lo = std::clamp(s[t[0]], 0.0f, 1.0f), hi = lo;
  for (int i = 1; i < 4; ++i) {
    const float v = std::clamp(s[t[i]], 0.0f, 1.0f);
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  return {lo, hi};
}

// floor(v * K) for v in [0, 1], K - 1 for v = 1. Monotone in v, which is all correctness needs:
// for any iso with lo < iso <= hi, bin(lo) <= bin(iso) <= bin(hi), so a cell that crosses iso has
// its bit set in iso's interval whatever the rounding of v * K.
inline int bin(float v, int k) {
  return std::min(k - 1, static_cast<int>(std::floor(static_cast<double>(v) * k)));
}

void put_varint(std::vector<std::uint8_t>& out, std::size_t v) {
  while (v >= 0x80) {
    out.push_back(static_cast<std::uint8_t>(v | 0x80));
    v >>= 7;
  }
  out.push_back(static_cast<std::uint8_t>(v));
}

std::size_t get_varint(const std::uint8_t*& p) {
  std::size_t v = 0;
  int shift = 0;
  while (*p & 0x80) {
    v |= static_cast<std::size_t>(*p++ & 0x7f) << shift;
    shift += 7;
  }
  v |= static_cast<std::size_t>(*p++) << shift;
  return v;
}

// Calls f(first, count) for each run of set bits of one stream, in order.
template <class F>
void for_each_run(const std::uint8_t* p, const std::uint8_t* end, F&& f) {
  std::size_t at = 0;
  while (p < end) {
    at += get_varint(p);
    const std::size_t ones = get_varint(p);
    f(at, ones);
    at += ones;
  }
}

}  // namespace

std::vector<std::uint32_t> crossing_cells_naive(std::span<const float> s, TetCells cells, float iso, int threads) {
  const int n_threads = threads > 0 ? threads : omp_get_max_threads();
  // Contiguous chunks in thread order, concatenated: ascending whatever the thread count.
  std::vector<std::vector<std::uint32_t>> parts(static_cast<std::size_t>(n_threads));
  const std::size_t n = cells.size();
#pragma omp parallel num_threads(n_threads)
  {
    const std::size_t t = static_cast<std::size_t>(omp_get_thread_num()), nt = static_cast<std::size_t>(omp_get_num_threads());
    const std::size_t begin = n * t / nt, end = n * (t + 1) / nt;
    auto& out = parts[t];
    for (std::size_t c = begin; c < end; ++c) {
      const Range r = cell_range(s, cells[c]);
      if (cell_crosses(r.lo, r.hi, iso)) out.push_back(static_cast<std::uint32_t>(c));
    }
  }
  std::vector<std::uint32_t> result;
  std::size_t total = 0;
  for (const auto& p : parts) total += p.size();
  result.reserve(total);
  for (const auto& p : parts) result.insert(result.end(), p.begin(), p.end());
  return result;
}

TetIntervalIndex::TetIntervalIndex(std::span<const float> s, TetCells cells, int intervals) : cell_count_(cells.size()) {
  HVR_CHECK(intervals >= 1 && intervals <= 65536);
  HVR_CHECK(cells.size() < (std::size_t{1} << 32));
  const std::size_t k = static_cast<std::size_t>(intervals);
  // One open run of set bits per interval, [start, end); a cell extends the run when it follows
  // it directly, else the run is written (zeros before it, then its length) and a new one opens.
  std::vector<std::size_t> start(k, 0), end(k, 0), written(k, 0);
  std::vector<std::vector<std::uint8_t>> streams(k);
  auto flush = [&](std::size_t i) {
    if (end[i] == start[i]) return;
    put_varint(streams[i], start[i] - written[i]);
    put_varint(streams[i], end[i] - start[i]);
    written[i] = end[i];
  };
  for (std::size_t c = 0; c < cells.size(); ++c) {
    for (const std::uint32_t v : cells[c]) HVR_CHECK(v < s.size());
    const Range r = cell_range(s, cells[c]);
    const int a = bin(r.lo, intervals), b = bin(r.hi, intervals);
    set_bits_ += static_cast<std::size_t>(b - a + 1);
    for (int j = a; j <= b; ++j) {
      const std::size_t i = static_cast<std::size_t>(j);
      if (end[i] != c || end[i] == start[i]) {
        flush(i);
        start[i] = c;
      }
      end[i] = c + 1;
    }
  }
  offsets_.assign(k + 1, 0);
  for (std::size_t i = 0; i < k; ++i) {
    flush(i);
    offsets_[i + 1] = offsets_[i] + streams[i].size();
  }
  bytes_.reserve(offsets_[k]);
  for (const auto& stream : streams) bytes_.insert(bytes_.end(), stream.begin(), stream.end());
}

int TetIntervalIndex::interval_of(float iso) const {
  return bin(std::clamp(iso, 0.0f, 1.0f), intervals());
}

TetIntervalIndex::Query TetIntervalIndex::query(std::span<const float> s, TetCells cells, float iso) const {
  HVR_CHECK_EQ(cells.size(), cell_count_);
  Query q;
  if (intervals() == 0) return q;
  const std::size_t k = static_cast<std::size_t>(interval_of(iso));
  for_each_run(bytes_.data() + offsets_[k], bytes_.data() + offsets_[k + 1], [&](std::size_t first, std::size_t count) {
    ++q.runs;
    q.candidates += count;
    for (std::size_t c = first; c < first + count; ++c) {
      const Range r = cell_range(s, cells[c]);
      if (cell_crosses(r.lo, r.hi, iso)) q.cells.push_back(static_cast<std::uint32_t>(c));
    }
  });
  return q;
}

std::vector<std::uint32_t> TetIntervalIndex::decode(int interval) const {
  HVR_CHECK(interval >= 0 && interval < intervals());
  const std::size_t k = static_cast<std::size_t>(interval);
  std::vector<std::uint32_t> out;
  for_each_run(bytes_.data() + offsets_[k], bytes_.data() + offsets_[k + 1], [&](std::size_t first, std::size_t count) {
    for (std::size_t c = first; c < first + count; ++c) out.push_back(static_cast<std::uint32_t>(c));
  });
  return out;
}

std::size_t TetIntervalIndex::encoded_bytes() const { return bytes_.size() + offsets_.size() * sizeof(std::size_t); }

std::size_t TetIntervalIndex::raw_bytes() const {
  return static_cast<std::size_t>(intervals()) * ((cell_count_ + 7) / 8);
}

}  // namespace hvr::gl
