// MIP voxel elimination (000 §4.1.1). docs/mip-elimination.md has the ray model and the proofs
// that each test keeps every MIP image of its views (or changes it by at most the tolerance).
#include "voxellist/mip_elimination.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>

#include <omp.h>

#include "core/errors.h"
#include "voxellist/render_list.h"

namespace hvr::voxellist {

int view_set(const glm::dvec3& forward) {
  if (!std::isfinite(forward.x) || !std::isfinite(forward.y) || !std::isfinite(forward.z) ||
      (forward.x == 0.0 && forward.y == 0.0 && forward.z == 0.0))
    throw InputError("view_set: the viewing direction must be finite and not zero");
  // Exactly the renderer's arithmetic (shear_warp.cpp, render()): normalising may turn a near
  // tie into a tie, and the first axis wins a tie.
  const glm::dvec3 d = glm::normalize(forward);
  int w = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(d[a]) > std::abs(d[w])) w = a;
  const std::array<int, 3> axes = copy_axes(w);
  const double su = -d[axes[0]] / d[w], sv = -d[axes[1]] / d[w];
  return 8 * w + (d[w] > 0.0 ? 0 : 4) + (su < 0.0 ? 2 : 0) + (sv < 0.0 ? 1 : 0);
}

namespace {

using Clock = std::chrono::steady_clock;

// How rays of view-set s walk the grid: one slice along w per step, in the direction `sigma`,
// and in the slice by 0 or `du` along u and 0 or `dv` along v (the staircase; docs, "ray model").
struct Walk {
  int w = 2, u = 0, v = 1;
  int sigma = 1, du = 1, dv = 1;
};

Walk walk_of(int set) {
  Walk k;
  k.w = set / 8;
  const std::array<int, 3> axes = copy_axes(k.w);
  k.u = axes[0];
  k.v = axes[1];
  k.sigma = (set & 4) ? -1 : 1;
  // u_{w+sigma} - u_w = -(round(s_u (w + sigma) + t_u) - round(s_u w + t_u)), in {0, -sigma sign(s_u)}.
  k.du = (set & 2) ? k.sigma : -k.sigma;
  k.dv = (set & 1) ? k.sigma : -k.sigma;
  return k;
}

struct Grid3 {
  glm::ivec3 dims;
  std::array<std::ptrdiff_t, 3> stride;
  explicit Grid3(glm::ivec3 d)
      : dims(d), stride{1, static_cast<std::ptrdiff_t>(d.x), static_cast<std::ptrdiff_t>(d.x) * d.y} {}
  std::size_t count() const { return static_cast<std::size_t>(dims.x) * dims.y * dims.z; }
};

// The strict total order the direction-independent test compares voxels by: value, then a rank
// from the position, then the index, so that on every ray exactly one voxel is the largest (docs,
// "ties"). Any such order is sound; the rank decides how much of a plateau of equal values can go.
// It is the largest b-adic valuation of the coordinates (how often b divides them, capped):
// every ray advances one slice a step, so within b^k steps it meets a slice coordinate divisible
// by b^k, a voxel ranked at least k, and only the sparse high ranks are some ray's largest
// (base 2 for the full test, whose bundles run 10 voxels; base 3 for the fast test's one step,
// measured best on Shepp-Logan: docs).
std::uint8_t valuation(int c, int base, int cap) {
  if (c == 0) return static_cast<std::uint8_t>(cap);
  int k = 0;
  while (k < cap && c % base == 0) c /= base, ++k;
  return static_cast<std::uint8_t>(k);
}

inline std::uint64_t key_of(std::uint16_t value, std::uint8_t rank, std::size_t index) {
  return (static_cast<std::uint64_t>(value) << 48) | (static_cast<std::uint64_t>(rank) << 32) |
         static_cast<std::uint64_t>(index);
}

// The direction-independent test (fast: depth 1, full: depth `distance`), bucket by bucket in
// increasing value. A voxel is removed when, for each of the 12 ray families (a view-set and its
// reverse), every ray of the family through it meets a blocker within `depth` voxels on one side:
// a voxel of higher key (with the replacement, the key of what hid it, when it was removed in an
// earlier bucket), or, with a tolerance, a voxel kept in an earlier bucket whose value is at most
// `tolerance` lower.
class IndependentTest {
 public:
  IndependentTest(const std::vector<std::uint16_t>& values, const Grid3& grid, std::uint16_t floor, int depth,
                  std::uint16_t tolerance, bool replace, std::vector<std::uint8_t>& kept)
      : values_(values), g_(grid), floor_(floor), depth_(depth), tolerance_(tolerance), replace_(replace), kept_(kept) {
    for (int s = 0; s < 24; ++s) walks_[static_cast<std::size_t>(s)] = walk_of(s);
  }

  void run(int threads) {
    const std::size_t n = g_.count();
    {
      const int base = depth_ == 1 ? 3 : 2, cap = depth_ == 1 ? 4 : 5;
      std::array<std::vector<std::uint8_t>, 3> along;
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < g_.dims[a]; ++c) along[static_cast<std::size_t>(a)].push_back(valuation(c, base, cap));
      rank_.resize(n);
      std::size_t i = 0;
      for (int z = 0; z < g_.dims.z; ++z)
        for (int y = 0; y < g_.dims.y; ++y)
          for (int x = 0; x < g_.dims.x; ++x, ++i)
            rank_[i] = std::max(along[0][static_cast<std::size_t>(x)],
                                std::max(along[1][static_cast<std::size_t>(y)], along[2][static_cast<std::size_t>(z)]));
    }
    std::uint16_t top = floor_;
    std::size_t candidates = 0;
    for (std::size_t i = 0; i < n; ++i)
      if (values_[i] >= floor_) top = std::max(top, values_[i]), ++candidates;
    // Buckets: the replacement and the tolerance only see voxels of earlier buckets (that is what
    // keeps a pass parallel and its result independent of the thread count). Narrow buckets let
    // more of the tolerance window and more replaced keys take part; 256 over the range, and at
    // most a quarter of the tolerance wide.
    const int range = top - floor_ + 1;
    width_ = std::max(1, (range + 255) / 256);
    if (tolerance_ > 0) width_ = std::min(width_, std::max(1, tolerance_ / 4));
    if (!replace_ && tolerance_ == 0) width_ = range;  // nothing crosses buckets: one parallel pass
    const int buckets = (range + width_ - 1) / width_;
    std::vector<std::size_t> start(static_cast<std::size_t>(buckets) + 1, 0);
    for (std::size_t i = 0; i < n; ++i)
      if (values_[i] >= floor_) ++start[static_cast<std::size_t>(bucket(values_[i])) + 1];
    for (int b = 0; b < buckets; ++b) start[static_cast<std::size_t>(b) + 1] += start[static_cast<std::size_t>(b)];
    std::vector<std::uint32_t> order(candidates);
    {
      std::vector<std::size_t> fill(start.begin(), start.end() - 1);
      for (std::size_t i = 0; i < n; ++i)
        if (values_[i] >= floor_)
          order[fill[static_cast<std::size_t>(bucket(values_[i]))]++] = static_cast<std::uint32_t>(i);
    }
    if (replace_) {
      shown_.resize(n);
      for (std::size_t i = 0; i < n; ++i) shown_[i] = static_cast<std::uint32_t>(i);
    }
    for (int b = 0; b < buckets; ++b) {
      const std::ptrdiff_t lo = static_cast<std::ptrdiff_t>(start[static_cast<std::size_t>(b)]);
      const std::ptrdiff_t hi = static_cast<std::ptrdiff_t>(start[static_cast<std::size_t>(b) + 1]);
      if (lo == hi) continue;
      // Small buckets in one thread: a fork and join costs more than they do (and waits long on a
      // busy machine). Either way each voxel's decision is the same.
#pragma omp parallel for schedule(dynamic, 64) num_threads(threads) if (hi - lo > 1024)
      for (std::ptrdiff_t at = lo; at < hi; ++at) decide(order[static_cast<std::size_t>(at)], b);
    }
  }

 private:
  int bucket(std::uint16_t v) const { return v < floor_ ? -1 : (v - floor_) / width_; }

  struct Lowest {
    std::uint64_t key = std::numeric_limits<std::uint64_t>::max();
    std::uint32_t voxel = 0;
  };

  // Whether y hides x (of key kx and value vx, in bucket b) from the rays through both; the lowest
  // such blocker is noted (the replacement needs it).
  bool blocks(std::size_t y, std::uint64_t kx, std::uint16_t vx, int b, Lowest& lowest) const {
    const std::uint16_t vy = values_[y];
    if (vy < floor_) return false;  // lower than any candidate
    const int by = bucket(vy);
    std::uint64_t ky;
    std::uint32_t shown = static_cast<std::uint32_t>(y);
    if (replace_ && by < b) {
      shown = shown_[y];
      ky = key_of(values_[shown], rank_[shown], shown);
    } else {
      ky = key_of(vy, rank_[y], y);
    }
    bool hides = ky > kx;
    // Kept in an earlier bucket: final, so the ray keeps a value at most `tolerance` below x's.
    if (!hides && tolerance_ > 0 && by < b && kept_[y] && static_cast<int>(vy) + tolerance_ >= vx) hides = true;
    if (hides && ky < lowest.key) lowest = {ky, shown};
    return hides;
  }

  // Whether some ray of view-set `set` leaves voxel p (index x) without meeting a blocker within
  // `depth_` voxels: it reaches depth_ or steps out of the volume. Depth first over the bundle of
  // such rays (a voxel at depth k is an offset (i, j) <= k along (du, dv)), each voxel looked at
  // once: an escaping ray is usually found in about depth_ steps, and a blocked bundle is explored
  // whole, so the blockers noted are the same in any order.
  bool escapes(const glm::ivec3& p, std::size_t x, int set, std::uint64_t kx, std::uint16_t vx, int b,
               Lowest& lowest) const {
    const Walk& k = walks_[static_cast<std::size_t>(set)];
    const int nu = g_.dims[k.u], nv = g_.dims[k.v], nw = g_.dims[k.w];
    const std::ptrdiff_t su = k.du * g_.stride[static_cast<std::size_t>(k.u)];
    const std::ptrdiff_t sv = k.dv * g_.stride[static_cast<std::size_t>(k.v)];
    const std::ptrdiff_t sw = k.sigma * g_.stride[static_cast<std::size_t>(k.w)];
    // The slices a ray can reach before leaving through the far face.
    const int room = k.sigma > 0 ? nw - 1 - p[k.w] : p[k.w];
    if (room == 0) return true;
    const int depth = std::min(depth_, room);
    // Within depth_ slices a ray stays inside along u and v for this many steps of du, dv.
    const int room_u = k.du > 0 ? nu - 1 - p[k.u] : p[k.u];
    const int room_v = k.dv > 0 ? nv - 1 - p[k.v] : p[k.v];
    std::array<std::array<std::uint32_t, 32>, 32> seen;
    for (int d = 1; d <= depth; ++d) std::fill_n(seen[static_cast<std::size_t>(d)].begin(), d + 1, 0u);
    struct Node {
      std::int8_t d, i, j, next;
    };
    std::array<Node, 32> stack;
    int top = 0;
    stack[0] = {0, 0, 0, 0};
    while (top >= 0) {
      Node& n = stack[static_cast<std::size_t>(top)];
      if (n.next == 4) {
        --top;
        continue;
      }
      const int i = n.i + (n.next & 1), j = n.j + (n.next >> 1), d = n.d + 1;
      ++n.next;
      std::uint32_t& row = seen[static_cast<std::size_t>(d)][static_cast<std::size_t>(j)];
      if (row & (1u << i)) continue;
      row |= 1u << i;
      if (i > room_u || j > room_v) return true;  // the ray steps out through a side face
      if (blocks(static_cast<std::size_t>(static_cast<std::ptrdiff_t>(x) + d * sw + j * sv + i * su), kx, vx, b,
                 lowest))
        continue;
      if (d == depth) return true;  // depth_ voxels without a blocker, or the far face next
      stack[static_cast<std::size_t>(++top)] = {static_cast<std::int8_t>(d), static_cast<std::int8_t>(i),
                                                static_cast<std::int8_t>(j), 0};
    }
    return false;
  }

  void decide(std::uint32_t x, int b) {
    const std::size_t sx = x;
    const glm::ivec3 p(static_cast<int>(sx % static_cast<std::size_t>(g_.dims.x)),
                       static_cast<int>(sx / static_cast<std::size_t>(g_.dims.x) % static_cast<std::size_t>(g_.dims.y)),
                       static_cast<int>(sx / (static_cast<std::size_t>(g_.dims.x) * g_.dims.y)));
    const std::uint16_t vx = values_[sx];
    const std::uint64_t kx = key_of(vx, rank_[sx], sx);
    Lowest hid;  // over the families, the lowest key of the side that was blocked
    for (int w = 0; w < 3; ++w)
      for (int q = 0; q < 4; ++q) {
        const int set = 8 * w + q;
        Lowest ahead;
        if (!escapes(p, sx, set, kx, vx, b, ahead)) {
          if (ahead.key < hid.key) hid = ahead;
          continue;
        }
        Lowest behind;
        if (!escapes(p, sx, set ^ 4, kx, vx, b, behind)) {
          if (behind.key < hid.key) hid = behind;
          continue;
        }
        kept_[sx] = 1;  // a ray of this family may have x as its largest value
        return;
      }
    kept_[sx] = 0;
    if (replace_ && hid.key > kx) shown_[sx] = hid.voxel;
  }

  const std::vector<std::uint16_t>& values_;
  Grid3 g_;
  std::uint16_t floor_;
  int depth_;
  int tolerance_;
  bool replace_;
  std::vector<std::uint8_t>& kept_;
  std::vector<std::uint32_t> shown_;  // with the replacement: whose key a removed voxel blocks with
  std::vector<std::uint8_t> rank_;    // the tie-break rank of each voxel
  std::array<Walk, 24> walks_;
  int width_ = 1;
};

constexpr std::int32_t kOpen = -1;  // no bound: a ray may start (or end) at this voxel

// One sweep of view-set `set` through the voxels whose bit `bit` is set: the front carries, per
// voxel, the smallest maximum any ray can have collected over the voxels still marked before
// reaching it, and a voxel no higher than that (plus the tolerance) loses its bit. The
// shadowed-voxel sweep runs along the rays, the leading-voxel sweep against them (set ^ 4).
// Sweeps of different sets run in parallel on the same words, each on its own bit: atomic bit
// operations, which commute, so the result does not depend on the interleaving.
void sweep(const std::vector<std::uint16_t>& values, const Grid3& g, int set, std::uint32_t bit, int tolerance,
           std::vector<std::uint32_t>& marks) {
  const Walk k = walk_of(set);
  const int nu = g.dims[k.u], nv = g.dims[k.v], nw = g.dims[k.w];
  const std::ptrdiff_t su = g.stride[static_cast<std::size_t>(k.u)], sv = g.stride[static_cast<std::size_t>(k.v)];
  const std::ptrdiff_t sw = g.stride[static_cast<std::size_t>(k.w)];
  const std::size_t plane = static_cast<std::size_t>(nu) * nv;
  // front[v * nu + u]: for the slice just processed, max(bound, value if still marked): what a
  // ray leaving that voxel has at least met.
  std::vector<std::int32_t> front(plane, kOpen), fresh(plane, kOpen);
  // A predecessor of (u, v) in the previous slice is (u - i du, v - j dv), i, j in {0, 1}.
  for (int step = 0; step < nw; ++step) {
    const int w = k.sigma > 0 ? step : nw - 1 - step;
    for (int v = 0; v < nv; ++v) {
      const int pv = v - k.dv;
      for (int u = 0; u < nu; ++u) {
        const int pu = u - k.du;
        std::int32_t bound = kOpen;
        if (step > 0 && pu >= 0 && pu < nu && pv >= 0 && pv < nv) {
          const std::size_t r0 = static_cast<std::size_t>(v) * nu, r1 = static_cast<std::size_t>(pv) * nu;
          bound = std::min(std::min(front[r0 + static_cast<std::size_t>(u)], front[r0 + static_cast<std::size_t>(pu)]),
                           std::min(front[r1 + static_cast<std::size_t>(u)], front[r1 + static_cast<std::size_t>(pu)]));
        }
        const std::size_t x = static_cast<std::size_t>(w * sw + v * sv + u * su);
        std::int32_t out = bound;
        std::atomic_ref<std::uint32_t> mark(marks[x]);
        if (mark.load(std::memory_order_relaxed) & bit) {
          const std::int32_t value = values[x];
          if (bound != kOpen && value <= bound + tolerance)
            mark.fetch_and(~bit, std::memory_order_relaxed);
          else
            out = std::max(out, value);
        }
        fresh[static_cast<std::size_t>(v) * nu + static_cast<std::size_t>(u)] = out;
      }
    }
    std::swap(front, fresh);
  }
}

}  // namespace

EliminationResult eliminate(const std::vector<std::uint16_t>& values, glm::ivec3 dims, std::uint16_t floor,
                            const EliminationOptions& options) {
  if (dims.x < 1 || dims.y < 1 || dims.z < 1)
    throw InputError("elimination: the grid " + std::to_string(dims.x) + " x " + std::to_string(dims.y) + " x " +
                     std::to_string(dims.z) + " is empty");
  const Grid3 g(dims);
  if (values.size() != g.count())
    throw InputError("elimination: " + std::to_string(values.size()) + " values for a grid of " +
                     std::to_string(g.count()) + " voxels");
  if (g.count() >= (std::size_t{1} << 32))
    throw InputError("elimination: grids of 2^32 voxels or more are not supported");
  if (options.test == EliminationOptions::Test::kFull && (options.distance < 1 || options.distance > 30))
    throw InputError("elimination: distance " + std::to_string(options.distance) + " is outside [1, 30]");
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();

  EliminationResult r;
  r.dims = dims;
  const std::size_t n = g.count();
  r.kept.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i)
    if (values[i] >= floor) r.kept[i] = 1, ++r.candidates;

  const auto t0 = Clock::now();
  if (options.test != EliminationOptions::Test::kNone) {
    const int depth = options.test == EliminationOptions::Test::kFast ? 1 : options.distance;
    IndependentTest test(values, g, floor, depth, options.tolerance, options.replace_removed, r.kept);
    test.run(threads);
  }
  for (std::size_t i = 0; i < n; ++i) r.kept_independent += r.kept[i];
  const auto t1 = Clock::now();
  r.independent_seconds = std::chrono::duration<double>(t1 - t0).count();
  if (!options.view_sets) return r;

  // The sweeps start from the direction-independent set. The tolerance is spent once: by that
  // test when it ran, else by the shadowed-voxel sweep (docs, "tolerance").
  const int sweep_tolerance = options.test == EliminationOptions::Test::kNone ? options.tolerance : 0;
  r.kept_for_set.assign(n, 0);
  constexpr std::uint32_t kAll = 0xFFFFFFu;
  for (std::size_t i = 0; i < n; ++i)
    if (r.kept[i]) r.kept_for_set[i] = kAll;
  // Set s ^ 4 sees the rays of s backwards (the same voxels on each base-plane pixel): the same
  // MIP, so 12 sets are computed and copied.
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::min(threads, 12)) if (n > 4096)
  for (int c = 0; c < 12; ++c) {
    const int s = 8 * (c / 4) + c % 4;
    const std::uint32_t bit = 1u << s;
    sweep(values, g, s, bit, sweep_tolerance, r.kept_for_set);  // shadowed voxels
    sweep(values, g, s ^ 4, bit, 0, r.kept_for_set);            // leading voxels
  }
#pragma omp parallel for schedule(static) num_threads(threads) if (n > 65536)
  for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(n); ++i) {
    std::uint32_t m = r.kept_for_set[static_cast<std::size_t>(i)];
    for (int w = 0; w < 3; ++w) {
      const std::uint32_t computed = (m >> (8 * w)) & 0xFu;
      m = (m & ~(0xFFu << (8 * w))) | ((computed | (computed << 4)) << (8 * w));
    }
    r.kept_for_set[static_cast<std::size_t>(i)] = m;
  }
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t m = r.kept_for_set[i]; m != 0; m &= m - 1)
      ++r.kept_per_set[static_cast<std::size_t>(std::countr_zero(m))];
  r.view_set_seconds = std::chrono::duration<double>(Clock::now() - t1).count();
  return r;
}

}  // namespace hvr::voxellist
