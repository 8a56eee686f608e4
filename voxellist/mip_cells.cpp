// mipcells (000 §4.2): sorted-cell MIP with exact trilinear maxima, per-cluster cell elimination,
// footprint templates and progressive refinement. Index space throughout (voxel centres at
// integers); the ray parameter t is in world units, as in the reference ray caster.
#include "voxellist/mip_cells.h"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>

#include <omp.h>

#include "core/errors.h"
#include "core/json_reader.h"
#include "core/memory_budget.h"

namespace hvr::voxellist {
namespace {

using Clock = std::chrono::steady_clock;
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr int kClusters = 12;
// Cells are widened by this much (index units) when a pixel's ray is tested against them, so that
// rays along cell faces and edges (axis-aligned views) are never lost to rounding; the trilinear
// polynomial evaluated that far outside its cell is off by at most 3e-9 of the corner range.
constexpr double kCellSlack = 1e-9;
constexpr int kTile = 32;   // image tiles, one thread each: every pixel sees cells in one order
constexpr int kChunks = 32; // with a time budget, the clock is read between these parts of the list

// The largest s such that the transfer function is transparent on [0, s]; -inf when it is not
// transparent even at 0. max_alpha(0, s) is monotone in s, so bisection over the float bit
// patterns of [0, 1] finds the exact float boundary.
float transparent_floor(const TransferFunction& tf) {
  if (tf.max_alpha(0.0f, 0.0f) > 0.0f) return -kInf;
  if (tf.max_alpha(0.0f, 1.0f) <= 0.0f) return 1.0f;
  std::uint32_t lo = std::bit_cast<std::uint32_t>(0.0f), hi = std::bit_cast<std::uint32_t>(1.0f);
  while (hi - lo > 1) {
    const std::uint32_t mid = lo + (hi - lo) / 2;
    if (tf.max_alpha(0.0f, std::bit_cast<float>(mid)) <= 0.0f) lo = mid; else hi = mid;
  }
  return std::bit_cast<float>(lo);
}

// ---- cell order (000 §4.2.2) ----

struct Sortable {
  float cmax, cmin;
  std::uint16_t i, j, k;
};

// Float bits mapped so that unsigned order is numeric order.
std::uint32_t ordered_bits(float f) {
  const std::uint32_t u = std::bit_cast<std::uint32_t>(f);
  return (u & 0x80000000u) ? ~u : u | 0x80000000u;
}

// Descending maximum, then descending minimum, equal cells in their input order (the scan's, so
// the order is total and the same on every run): an LSD radix sort on 16-bit digits of the
// 64-bit key, the histogram sort of 000 §4.2.2 at full float precision.
std::vector<std::uint32_t> sort_descending(const std::vector<Sortable>& cells) {
  const std::size_t n = cells.size();
  std::vector<std::uint64_t> key(n);
  for (std::size_t i = 0; i < n; ++i)
    key[i] = ~((static_cast<std::uint64_t>(ordered_bits(cells[i].cmax)) << 32) | ordered_bits(cells[i].cmin));
  std::vector<std::uint32_t> order(n), next(n);
  std::iota(order.begin(), order.end(), 0u);
  std::vector<std::size_t> start(65537);
  for (int shift = 0; shift < 64; shift += 16) {
    std::fill(start.begin(), start.end(), std::size_t{0});
    for (std::size_t i = 0; i < n; ++i) ++start[((key[i] >> shift) & 0xFFFFu) + 1];
    if (std::any_of(start.begin(), start.end(), [&](std::size_t c) { return c == n; })) continue;  // one digit value
    for (std::size_t d = 0; d < 65536; ++d) start[d + 1] += start[d];
    for (std::size_t i = 0; i < n; ++i) next[start[(key[order[i]] >> shift) & 0xFFFFu]++] = order[i];
    order.swap(next);
  }
  return order;
}

// ---- cell elimination (000 §4.2.1) ----
//
// One sweep runs in a canonical frame where every ray direction d of the cluster has d >= 0 and
// d_w >= d_u, d_v (w the cluster's principal axis): the grid's axes are mirrored by `flips`.
// Cells are visited in ascending (z, y, x), so every cell's upstream neighbours come first.
// lb(F) bounds from below, for every ray crossing face F, the maximum the ray has collected from
// kept cells upstream of F. A cell is removed when, for each entry face F, its corner maximum is
// at most lb(F) + tolerance, or the upstream neighbour across F is in the sweep's input and the
// cell is either no higher than F's minimum or never rises along any cluster direction (then the
// segment's maximum is the entry value, which that neighbour holds or gave up for something at
// most `tolerance` lower). The proof is in docs/mipcells.md.
struct SweepGrid {
  const std::vector<float>* samples;
  glm::ivec3 dims;   // voxels
  glm::ivec3 cells;  // dims - 1
};

void sweep(const SweepGrid& g, int w, int flips, const std::uint8_t* input, std::vector<std::uint8_t>& output,
           float tolerance) {
  const glm::ivec3 nc = g.cells;
  const std::size_t nx = static_cast<std::size_t>(g.dims.x), nxy = nx * static_cast<std::size_t>(g.dims.y);
  const std::vector<float>& s = *g.samples;
  std::array<std::size_t, 8> corner_offset{};
  for (int n = 0; n < 8; ++n) {
    const int m = n ^ flips;  // canonical corner n is the grid's corner m
    corner_offset[static_cast<std::size_t>(n)] = static_cast<std::size_t>(m & 1) + ((m & 2) ? nx : 0) + ((m & 4) ? nxy : 0);
  }
  const std::size_t row = static_cast<std::size_t>(nc.x);
  std::vector<float> lb_z(row * static_cast<std::size_t>(nc.y), -kInf), lb_y(row);
  std::vector<std::uint8_t> in_z(row * static_cast<std::size_t>(nc.y), 0), in_y(row);
  const int u = (w + 1) % 3, v = (w + 2) % 3;
  for (int ck = 0; ck < nc.z; ++ck) {
    const int k = (flips & 4) ? nc.z - 1 - ck : ck;
    std::fill(lb_y.begin(), lb_y.end(), -kInf);
    std::fill(in_y.begin(), in_y.end(), std::uint8_t{0});
    for (int cj = 0; cj < nc.y; ++cj) {
      const int j = (flips & 2) ? nc.y - 1 - cj : cj;
      float lb_x = -kInf;
      std::uint8_t in_x = 0;
      for (int ci = 0; ci < nc.x; ++ci) {
        const int i = (flips & 1) ? nc.x - 1 - ci : ci;
        const std::size_t cell = (static_cast<std::size_t>(k) * static_cast<std::size_t>(nc.y) + static_cast<std::size_t>(j)) * row +
                                 static_cast<std::size_t>(i);
        const std::size_t base = static_cast<std::size_t>(k) * nxy + static_cast<std::size_t>(j) * nx + static_cast<std::size_t>(i);
        float c[8];
        for (int n = 0; n < 8; ++n) c[n] = s[base + corner_offset[static_cast<std::size_t>(n)]];
        float cmax = c[0];
        for (int n = 1; n < 8; ++n) cmax = std::max(cmax, c[n]);
        // Face minima: face a0 holds the corners with bit a clear, face a1 those with it set.
        std::array<float, 3> min0{kInf, kInf, kInf}, min1{kInf, kInf, kInf};
        for (int n = 0; n < 8; ++n)
          for (int a = 0; a < 3; ++a) {
            float& f = (n >> a) & 1 ? min1[static_cast<std::size_t>(a)] : min0[static_cast<std::size_t>(a)];
            f = std::min(f, c[n]);
          }
        const std::size_t slot = static_cast<std::size_t>(cj) * row + static_cast<std::size_t>(ci);
        const std::array<float, 3> lb_in{lb_x, lb_y[static_cast<std::size_t>(ci)], lb_z[slot]};
        const std::array<std::uint8_t, 3> upstream_in{in_x, in_y[static_cast<std::size_t>(ci)], in_z[slot]};
        const bool in = input == nullptr || input[cell] != 0;
        bool kept = in;
        if (in) {
          int monotone = -1;  // unknown
          bool removable = true;
          for (std::size_t a = 0; a < 3 && removable; ++a) {
            if (cmax <= lb_in[a] + tolerance) continue;
            if (upstream_in[a] == 0) { removable = false; break; }
            // The ray's value where it enters is already in hand (the neighbour across F holds it,
            // or gave it up to something at most `tolerance` lower): a cell no higher than its entry
            // face's minimum adds nothing.
            if (cmax <= min0[a]) continue;
            if (monotone < 0) {
              // The directional derivative along d is multilinear in the position and linear in d,
              // so it is <= 0 over the cell and the cone iff it is at the 8 corners for the cone's
              // generators e_w, e_w + e_u, e_w + e_v, e_w + e_u + e_v (edge differences, exact in double).
              monotone = 1;
              for (int n = 0; n < 8 && monotone; ++n) {
                auto diff = [&](int a2) {
                  return static_cast<double>(c[n | (1 << a2)]) - static_cast<double>(c[n & ~(1 << a2)]);
                };
                if (diff(w) + std::max(0.0, diff(u)) + std::max(0.0, diff(v)) > 0.0) monotone = 0;
              }
            }
            if (monotone == 0) removable = false;
          }
          kept = !removable;
        }
        output[cell] = kept ? 1 : 0;
        // What rays crossing each face have collected at least. At an entry face: the bound from
        // upstream, and the face's minimum when this cell is kept (it holds the entry point) or the
        // upstream neighbour is in the sweep (it holds it, or gave it up to at most `tolerance`
        // more). At an exit face: the same for the face's minimum, as this cell holds the exit
        // point or was removed because its segment is at most `tolerance` above what was collected.
        // A ray entering through face a0 (a != w) cannot leave through a1 (that would need
        // d_a > d_w), so a1 takes the lowest bound of the other entries; w1 that of all three.
        std::array<float, 3> entry{};
        for (std::size_t a = 0; a < 3; ++a) {
          const float face = kept ? min0[a] : upstream_in[a] ? min0[a] - tolerance : -kInf;
          entry[a] = std::max(lb_in[a], face);
        }
        std::array<float, 3> exit{};
        for (int a = 0; a < 3; ++a) {
          float m = kInf;
          for (int b = 0; b < 3; ++b)
            if (b != a || a == w) m = std::min(m, entry[static_cast<std::size_t>(b)]);
          const float face = kept ? min1[static_cast<std::size_t>(a)] : in ? min1[static_cast<std::size_t>(a)] - tolerance : -kInf;
          exit[static_cast<std::size_t>(a)] = std::max(m, face);
        }
        lb_x = exit[0];
        lb_y[static_cast<std::size_t>(ci)] = exit[1];
        lb_z[slot] = exit[2];
        in_x = in ? 1 : 0;
        in_y[static_cast<std::size_t>(ci)] = in_x;
        in_z[slot] = in_x;
      }
    }
  }
}

// The cluster's canonical mirroring: the axes whose direction sign is negative (after turning the
// direction so that d_w > 0).
void cluster_axes(int cluster, int& w, int& flips) {
  w = cluster / 4;
  const int u = (w + 1) % 3 < (w + 2) % 3 ? (w + 1) % 3 : (w + 2) % 3;
  const int v = 3 - w - u;
  flips = ((cluster & 2) ? 1 << u : 0) | ((cluster & 1) ? 1 << v : 0);
}

// ---- footprint templates (000 §4.2.3) ----

struct Point2 {
  double x, y;
};
double cross(const Point2& o, const Point2& a, const Point2& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}
// Convex hull, counter-clockwise, collinear points dropped (Andrew's monotone chain).
std::vector<Point2> convex_hull(std::vector<Point2> p) {
  std::sort(p.begin(), p.end(), [](const Point2& a, const Point2& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  std::vector<Point2> h(2 * p.size());
  std::size_t n = 0;
  for (const Point2& q : p) {
    while (n >= 2 && cross(h[n - 2], h[n - 1], q) <= 0.0) --n;
    h[n++] = q;
  }
  for (std::size_t i = p.size() - 1, lower = n + 1; i-- > 0;) {
    while (n >= lower && cross(h[n - 2], h[n - 1], p[i]) <= 0.0) --n;
    h[n++] = p[i];
  }
  h.resize(n > 1 ? n - 1 : n);
  return h;
}

struct TemplateElement {
  int dx, dy;           // pixel offset from the pixel holding the projection of the cell's corner 0
  glm::dvec3 offset;    // the same offset as a move of the ray origin, index space
};
struct Template {
  std::vector<TemplateElement> elements;
  int dx0 = 0, dx1 = -1, dy0 = 0, dy1 = -1;  // bounding box of the offsets
};

}  // namespace

// ---- options, registration ----

MipCellsOptions parse_mip_cells_options(const MethodOptions& options) {
  MipCellsOptions o;
  JsonReader r(options.json, options.file, "method");
  o.elimination = r.boolean("elimination", o.elimination);
  o.tolerance = r.number("tolerance", o.tolerance, 0.0, 0.5);
  if (o.tolerance > 0.0 && !o.elimination) r.fail("tolerance", "applies to elimination, which is off");
  o.budget_ms = r.number("budget_ms", o.budget_ms, 0.0, 1e9);
  o.cells = r.integer("cells", 0, 0, std::numeric_limits<int>::max());
  o.bound = r.boolean("bound", o.bound);
  o.subpixels = r.integer("subpixels", o.subpixels, 1, 16);
  r.finish();
  o.threads = options.threads;
  return o;
}

void register_mipcells() {
  register_method(
      "mipcells",
      "High-quality MIP on trilinear cells (000 §4.2): cells sorted by maximum, exact per-cell ray maxima,\n"
      "per-view-cluster cell elimination, footprint templates, progressive refinement. Scene mode mip,\n"
      "parallel projection; equals raycast's MIP.\n"
      "  elimination  remove cells that cannot be a ray's maximum, per cluster of view directions\n"
      "               (default true; exact)\n"
      "  tolerance    elimination also removes cells at most this much above the bound (normalised\n"
      "               units, default 0, 0..0.5); the ray maxima are then off by at most twice this\n"
      "  budget_ms    stop once this many milliseconds have passed: the best image so far (default 0: no\n"
      "               limit; the first 1/32 of the cells is always projected)\n"
      "  cells        project only the first N cells of the sorted list (default 0: all)\n"
      "  bound        test a Bernstein bound of each ray/cell segment before its exact maximum\n"
      "               (default true; the image is the same either way)\n"
      "  subpixels    footprint templates per pixel and axis (default 4, 1..16)\n",
      [](const MethodOptions& o) { return std::make_unique<MipCellsRenderer>(parse_mip_cells_options(o)); });
}

int view_cluster(const glm::dvec3& d) {
  int w = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(d[a]) > std::abs(d[w])) w = a;
  const double sign = d[w] < 0.0 ? -1.0 : 1.0;
  const int u = std::min((w + 1) % 3, (w + 2) % 3), v = 3 - w - u;
  return 4 * w + (sign * d[u] < 0.0 ? 2 : 0) + (sign * d[v] < 0.0 ? 1 : 0);
}

// ---- prepare ----

MipCellsRenderer::MipCellsRenderer(const MipCellsOptions& options) : options_(options) {}

void MipCellsRenderer::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  if (scene.mode != Mode::kMip)
    throw InputError(scene.file + ": mode: mipcells renders mip (the scene's mode is \"" +
                     std::string(to_string(scene.mode)) + "\")");
  scene_ = &scene;
  const Volume& volume = *scene.volume;
  dims_ = volume.dims();
  cells_.clear();
  kept_.clear();
  lists_.assign(kClusters, {});
  list_built_.assign(kClusters, false);
  all_.clear();
  sort_ms_ = elimination_s_ = 0.0;
  // Documented rule (as raycast): an extent of 1 on any axis spans no cells, so nothing is drawn.
  empty_domain_ = glm::any(glm::lessThan(dims_, glm::ivec3(2)));
  grid_cells_ = 0;
  if (empty_domain_) {
    samples_.clear();
    return;
  }
  const glm::ivec3 nc = dims_ - 1;
  grid_cells_ = static_cast<std::uint64_t>(nc.x) * static_cast<std::uint64_t>(nc.y) * static_cast<std::uint64_t>(nc.z);
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  const std::uint64_t sweep_bytes =
      options_.elimination ? static_cast<std::uint64_t>(std::min(threads, kClusters)) * 2 * grid_cells_ : 0;
  check_memory(volume.voxel_count() * sizeof(float) + grid_cells_ * (sizeof(Cell) + 32) + sweep_bytes,
               "mipcells: the normalised volume, the sorted cells and the elimination sweeps");
  samples_ = normalised_samples(volume, scene.window);

  // Candidates: cells whose maximum the transfer function does not make transparent. A pixel
  // whose ray maximum lies in a dropped cell has a transparent class whatever else it meets, so it
  // is the background either way.
  const auto t0 = Clock::now();
  const float floor_value = transparent_floor(scene.transfer_function);
  const std::size_t nx = static_cast<std::size_t>(dims_.x), nxy = nx * static_cast<std::size_t>(dims_.y);
  // Two passes over the z slabs (count, then fill at the slab's offset), so the list is written
  // once, in scan order, whatever the thread count.
  std::vector<std::size_t> slab_start(static_cast<std::size_t>(nc.z) + 1, 0);
  auto scan_slab = [&](int k, Sortable* out) {
    std::size_t n = 0;
    for (int j = 0; j < nc.y; ++j)
      for (int i = 0; i < nc.x; ++i) {
        const std::size_t b = static_cast<std::size_t>(k) * nxy + static_cast<std::size_t>(j) * nx + static_cast<std::size_t>(i);
        const float c[8] = {samples_[b], samples_[b + 1], samples_[b + nx], samples_[b + nx + 1],
                            samples_[b + nxy], samples_[b + nxy + 1], samples_[b + nxy + nx], samples_[b + nxy + nx + 1]};
        float hi = c[0], lo = c[0];
        for (int m = 1; m < 8; ++m) {
          hi = std::max(hi, c[m]);
          lo = std::min(lo, c[m]);
        }
        if (!(hi > floor_value)) continue;
        if (out) out[n] = {hi, lo, static_cast<std::uint16_t>(i), static_cast<std::uint16_t>(j), static_cast<std::uint16_t>(k)};
        ++n;
      }
    return n;
  };
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int k = 0; k < nc.z; ++k) slab_start[static_cast<std::size_t>(k) + 1] = scan_slab(k, nullptr);
  for (std::size_t k = 0; k < static_cast<std::size_t>(nc.z); ++k) slab_start[k + 1] += slab_start[k];
  std::vector<Sortable> scanned(slab_start.back());
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
  for (int k = 0; k < nc.z; ++k) scan_slab(k, scanned.data() + slab_start[static_cast<std::size_t>(k)]);
  HVR_CHECK(scanned.size() < std::numeric_limits<std::uint32_t>::max());
  const std::vector<std::uint32_t> order = sort_descending(scanned);
  cells_.resize(scanned.size());
  for (std::size_t p = 0; p < order.size(); ++p) {
    const Sortable& c = scanned[order[p]];
    cells_[p] = {c.cmax, c.i, c.j, c.k};
  }
  sort_ms_ = ms_between(t0, Clock::now());

  if (!options_.elimination) return;
  // Every cell takes part in the sweeps (those below the floor too: they still carry ray values),
  // then each cluster keeps the candidates that survived both sweeps.
  const auto t1 = Clock::now();
  const SweepGrid grid{&samples_, dims_, nc};
  const std::size_t words = (cells_.size() + 63) / 64;
  kept_.assign(kClusters, std::vector<std::uint64_t>(words, 0));
  const float tolerance = static_cast<float>(options_.tolerance);
  const std::size_t row = static_cast<std::size_t>(nc.x), slab = row * static_cast<std::size_t>(nc.y);
#pragma omp parallel num_threads(std::min(threads, kClusters))
  {
  // Per thread, not per cluster: first-touching fresh pages is a large part of the cost.
  std::vector<std::uint8_t> first(grid_cells_), second(grid_cells_);
#pragma omp for schedule(dynamic, 1)
  for (int c = 0; c < kClusters; ++c) {
    int w = 0, flips = 0;
    cluster_axes(c, w, flips);
    sweep(grid, w, flips, nullptr, first, tolerance);
    // The second sweep runs against the rays (000 §4.2.1): it removes cells before a ray's
    // maximum; cells the first sweep removed neither contribute nor vouch for their neighbours.
    sweep(grid, w, flips ^ 7, first.data(), second, tolerance);
    std::vector<std::uint64_t>& bits = kept_[static_cast<std::size_t>(c)];
    for (std::size_t p = 0; p < cells_.size(); ++p) {
      const Cell& cell = cells_[p];
      if (second[static_cast<std::size_t>(cell.k) * slab + static_cast<std::size_t>(cell.j) * row + cell.i])
        bits[p / 64] |= std::uint64_t{1} << (p % 64);
    }
  }
  }
  elimination_s_ = std::chrono::duration<double>(Clock::now() - t1).count();
}

const std::vector<std::uint32_t>& MipCellsRenderer::all_cells() {
  if (all_.size() != cells_.size()) {
    all_.resize(cells_.size());
    std::iota(all_.begin(), all_.end(), 0u);
  }
  return all_;
}

const std::vector<std::uint32_t>& MipCellsRenderer::cluster_list(int cluster) {
  const std::size_t c = static_cast<std::size_t>(cluster);
  if (!list_built_[c]) {
    std::vector<std::uint32_t>& list = lists_[c];
    const std::vector<std::uint64_t>& bits = kept_[c];
    for (std::size_t word = 0; word < bits.size(); ++word)
      for (std::uint64_t b = bits[word]; b != 0; b &= b - 1)
        list.push_back(static_cast<std::uint32_t>(word * 64 + static_cast<std::size_t>(std::countr_zero(b))));
    list_built_[c] = true;
  }
  return lists_[c];
}

std::vector<std::pair<std::string, double>> MipCellsRenderer::prepare_stats() const {
  std::vector<std::pair<std::string, double>> out = {
      {"grid cells", static_cast<double>(grid_cells_)},
      {"cells above the floor", static_cast<double>(cells_.size())},
      {"sort ms", sort_ms_},
  };
  if (options_.elimination && !kept_.empty()) {
    out.emplace_back("elimination s", elimination_s_);
    double sum = 0.0;
    for (int c = 0; c < kClusters; ++c) {
      std::size_t n = 0;
      for (std::uint64_t word : kept_[static_cast<std::size_t>(c)]) n += static_cast<std::size_t>(std::popcount(word));
      out.emplace_back("kept cells, cluster " + std::to_string(c), static_cast<double>(n));
      sum += static_cast<double>(n);
    }
    out.emplace_back("kept fraction (mean over clusters)",
                     cells_.empty() ? 0.0 : sum / kClusters / static_cast<double>(cells_.size()));
  }
  return out;
}

// ---- render ----

namespace {

// The cell's trilinear interpolant in monomial form: f = k0 + kx x + ky y + kz z + kxy xy + kxz xz
// + kyz yz + kxyz xyz on the local cube [0, 1]^3.
struct Monomials {
  double k0, kx, ky, kz, kxy, kxz, kyz, kxyz;
};
Monomials monomials(const float* s, std::size_t b, std::size_t nx, std::size_t nxy) {
  const double v000 = s[b], v100 = s[b + 1], v010 = s[b + nx], v110 = s[b + nx + 1];
  const double v001 = s[b + nxy], v101 = s[b + nxy + 1], v011 = s[b + nxy + nx], v111 = s[b + nxy + nx + 1];
  Monomials m;
  m.k0 = v000;
  m.kx = v100 - v000;
  m.ky = v010 - v000;
  m.kz = v001 - v000;
  m.kxy = v110 - v100 - v010 + v000;
  m.kxz = v101 - v100 - v001 + v000;
  m.kyz = v011 - v010 - v001 + v000;
  m.kxyz = v111 - v110 - v101 - v011 + v100 + v010 + v001 - v000;
  return m;
}

// The per-frame constants of the projection.
struct Projector {
  glm::dvec3 o00, ox, oy;   // index-space ray origin of pixel (0, 0); its change per pixel in x and y
  glm::dvec3 d;             // index-space ray direction per world unit of t
  glm::dvec3 row_a, row_b;  // index point p lies on the ray of pixel (a, b) = (row_a, row_b) . (p - o00)
  double a0 = 0.0, b0 = 0.0;
  std::array<bool, 3> zero{};        // d_a == 0: the ray never crosses that axis' faces
  glm::dvec3 inv{0.0}, lo_off{0.0}, hi_off{0.0};  // slab test against [-slack, 1 + slack] per axis
};

// The t range of the ray o + t d (o relative to the cell's corner 0) inside the widened cell and in
// front of the eye plane (t >= 0, as raycast clips); false when it misses.
[[gnu::always_inline]] inline bool segment(const Projector& pr, const glm::dvec3& o, double& t_in, double& t_out) {
  t_in = 0.0;
  t_out = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (pr.zero[static_cast<std::size_t>(a)]) {
      if (o[a] < -kCellSlack || o[a] > 1.0 + kCellSlack) return false;
      continue;
    }
    const double q = -o[a] * pr.inv[a];
    t_in = std::max(t_in, q + pr.lo_off[a]);
    t_out = std::min(t_out, q + pr.hi_off[a]);
  }
  return t_out >= t_in;
}

// The largest value of c0 + c1 t + c2 t^2 + c3 t^3 on [0, len] (the cubic's derivative's roots
// inside the interval, docs/mipcells.md), given its end values.
inline double cubic_max(double c0, double c1, double c2, double c3, double len, double g_end) {
  double m = std::max(c0, g_end);
  auto at = [&](double t) {
    if (t > 0.0 && t < len) m = std::max(m, ((c3 * t + c2) * t + c1) * t + c0);
  };
  const double qa = 3.0 * c3, qb = 2.0 * c2, qc = c1;
  if (qa == 0.0) {
    if (qb != 0.0) at(-qc / qb);
    return m;
  }
  const double disc = qb * qb - 4.0 * qa * qc;
  if (disc < 0.0) return m;
  // The root pair without cancellation: q = -(b + sign(b) sqrt(disc)) / 2, roots q / a and c / q.
  const double q = -0.5 * (qb + std::copysign(std::sqrt(disc), qb));
  at(q / qa);
  if (q != 0.0) at(qc / q);
  return m;
}

struct TileCounters {
  std::uint64_t visits = 0, tests = 0, rejections = 0, exact = 0, updates = 0;
  std::size_t cursor = 0;       // next entry of the tile's list
  std::uint64_t reached = 0;    // list position after the last cell this tile projected
  bool stopped = false;         // every pixel of the tile already beats every cell still to come
  double floor = -1.0;          // lowest maximum among the tile's pixels inside the volume (stale is lower)
};

}  // namespace

Image MipCellsRenderer::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  const Scene& scene = *scene_;
  const auto t_start = Clock::now();
  if (view.projection != Projection::kOrthographic)
    throw InputError(scene.file + ": camera.projection: mipcells renders parallel projections "
                     "(its footprint templates are one per view, 000 §4.2.3)");
  const int width = view.width, height = view.height;
  Image image(width, height, scene.background);
  frame_ = {};
  const std::size_t pixels = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  maxima_.assign(pixels, -1.0);
  const auto t_image = Clock::now();
  if (empty_domain_) {
    stats.phases_ms.emplace_back("image", ms_between(t_start, t_image));
    return image;
  }
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  const Volume& volume = *scene.volume;

  // Index-space rays of pixel centres: origin o00 + x ox + y oy, direction d (View::pixel_ray).
  Projector pr;
  auto index_origin = [&](double px, double py) {
    return (view.pixel_ray(px, py).origin - volume.origin()) / volume.spacing();
  };
  pr.o00 = index_origin(0.5, 0.5);
  pr.ox = index_origin(1.5, 0.5) - pr.o00;
  pr.oy = index_origin(0.5, 1.5) - pr.o00;
  pr.d = view.pixel_ray(0.5, 0.5).direction / volume.spacing();
  const glm::dmat3 inverse = glm::inverse(glm::dmat3(pr.ox, pr.oy, pr.d));
  pr.row_a = glm::dvec3(inverse[0][0], inverse[1][0], inverse[2][0]);
  pr.row_b = glm::dvec3(inverse[0][1], inverse[1][1], inverse[2][1]);
  pr.a0 = -glm::dot(pr.row_a, pr.o00);
  pr.b0 = -glm::dot(pr.row_b, pr.o00);
  for (int a = 0; a < 3; ++a) {
    pr.zero[static_cast<std::size_t>(a)] = pr.d[a] == 0.0;
    if (pr.d[a] == 0.0) continue;
    pr.inv[a] = 1.0 / pr.d[a];
    // Axis a's slab [-slack, 1 + slack] in t, relative to -o_a / d_a.
    const double t_lo = -kCellSlack * pr.inv[a], t_hi = (1.0 + kCellSlack) * pr.inv[a];
    pr.lo_off[a] = std::min(t_lo, t_hi);
    pr.hi_off[a] = std::max(t_lo, t_hi);
  }
  const int cluster = view_cluster(pr.d);
  frame_.cluster = cluster;
  // Elimination reasons about whole lines through the box. When the eye plane cuts the box, rays
  // start inside it (t >= 0, as raycast clips), and a cell removed in favour of a value behind the
  // eye would be missed: such frames project every cell above the floor.
  const glm::dvec3 row_t(inverse[0][2], inverse[1][2], inverse[2][2]);
  double t_nearest = std::numeric_limits<double>::infinity();
  for (int n = 0; n < 8; ++n) {
    const glm::dvec3 corner = glm::dvec3(n & 1, (n >> 1) & 1, (n >> 2) & 1) * glm::dvec3(dims_ - 1);
    t_nearest = std::min(t_nearest, glm::dot(row_t, corner - pr.o00));
  }
  frame_.elimination = options_.elimination && t_nearest > 0.0;
  const std::vector<std::uint32_t>& list = frame_.elimination ? cluster_list(cluster) : all_cells();

  // Templates: pixel (X0 + dx, Y0 + dy) can see a cell whose corner 0 projects to (X0 + fa, Y0 + fb)
  // iff (dx, dy) lies in the cube's projected hull shifted by (fa, fb). One template per
  // subpixel bin of (fa, fb) holds the offsets for the whole bin (the hull swept over it), so it
  // may hold a few pixels the ray test then rejects, never too few.
  const int sub = options_.subpixels;
  std::vector<Template> templates(static_cast<std::size_t>(sub * sub));
  {
    std::array<Point2, 8> corner{};
    for (int n = 0; n < 8; ++n) {
      const glm::dvec3 q(n & 1, (n >> 1) & 1, (n >> 2) & 1);
      corner[static_cast<std::size_t>(n)] = {glm::dot(pr.row_a, q), glm::dot(pr.row_b, q)};
    }
    // The widened cell and rounding: a margin far above either, far below a pixel.
    const double margin =
        1e-6 + 4.0 * kCellSlack * (glm::dot(glm::abs(pr.row_a), glm::dvec3(1.0)) + glm::dot(glm::abs(pr.row_b), glm::dvec3(1.0)));
    for (int bj = 0; bj < sub; ++bj)
      for (int bi = 0; bi < sub; ++bi) {
        std::vector<Point2> pts;
        for (const Point2& c : corner)
          for (int e = 0; e < 4; ++e)
            pts.push_back({c.x + (bi + (e & 1)) / static_cast<double>(sub), c.y + (bj + (e >> 1)) / static_cast<double>(sub)});
        const std::vector<Point2> hull = convex_hull(pts);
        double x_lo = hull[0].x, x_hi = hull[0].x, y_lo = hull[0].y, y_hi = hull[0].y;
        for (const Point2& h : hull) {
          x_lo = std::min(x_lo, h.x); x_hi = std::max(x_hi, h.x);
          y_lo = std::min(y_lo, h.y); y_hi = std::max(y_hi, h.y);
        }
        Template& t = templates[static_cast<std::size_t>(bj * sub + bi)];
        for (int dy = static_cast<int>(std::floor(y_lo - margin)); dy <= static_cast<int>(std::ceil(y_hi + margin)); ++dy)
          for (int dx = static_cast<int>(std::floor(x_lo - margin)); dx <= static_cast<int>(std::ceil(x_hi + margin)); ++dx) {
            const Point2 q{static_cast<double>(dx), static_cast<double>(dy)};
            bool inside = true;
            for (std::size_t e = 0; e < hull.size() && inside; ++e) {
              const Point2& a = hull[e];
              const Point2& b = hull[(e + 1) % hull.size()];
              inside = cross(a, b, q) >= -margin * std::hypot(b.x - a.x, b.y - a.y);
            }
            if (!inside) continue;
            if (t.elements.empty()) { t.dx0 = t.dx1 = dx; t.dy0 = t.dy1 = dy; }
            t.dx0 = std::min(t.dx0, dx); t.dx1 = std::max(t.dx1, dx);
            t.dy0 = std::min(t.dy0, dy); t.dy1 = std::max(t.dy1, dy);
            t.elements.push_back({dx, dy, static_cast<double>(dx) * pr.ox + static_cast<double>(dy) * pr.oy});
          }
      }
  }

  // Where each cell's corner 0 falls: its reference pixel and template.
  const double subd = static_cast<double>(sub);
  struct Placed {
    int x0 = 0, y0 = 0;
    const Template* t = nullptr;
  };
  auto place = [&](const Cell& c, Placed& p) {
    const glm::dvec3 q(c.i, c.j, c.k);
    const double a = pr.a0 + glm::dot(pr.row_a, q), b = pr.b0 + glm::dot(pr.row_b, q);
    if (!(std::abs(a) < 1e9 && std::abs(b) < 1e9)) return false;  // far off the image
    // floor() by truncation (|a| < 1e9): the library call was a third of the binning.
    int xa = static_cast<int>(a), yb = static_cast<int>(b);
    xa -= a < xa ? 1 : 0;
    yb -= b < yb ? 1 : 0;
    const int bi = std::min(sub - 1, static_cast<int>((a - xa) * subd)), bj = std::min(sub - 1, static_cast<int>((b - yb) * subd));
    p = {xa, yb, &templates[static_cast<std::size_t>(bj * sub + bi)]};
    return !p.t->elements.empty();
  };

  // The budget in cells, then the cells binned to image tiles in list order.
  std::size_t end = list.size();
  if (options_.cells > 0) end = std::min(end, static_cast<std::size_t>(options_.cells));
  frame_.list_cells = list.size();
  frame_.budget_cells = end;
  const int tiles_x = (width + kTile - 1) / kTile, tiles_y = (height + kTile - 1) / kTile;
  const std::size_t tiles = static_cast<std::size_t>(tiles_x) * static_cast<std::size_t>(tiles_y);
  // Scratch kept between frames: first-touching fresh pages costs more here than the binning.
  std::vector<std::size_t>& tile_offset = tile_offset_;
  std::vector<TileEntry>& tile_cells = tile_cells_;
  tile_offset.assign(tiles + 1, 0);
  {
    auto for_each_tile = [&](std::size_t p, auto&& f) {
      Placed pl;
      if (!place(cells_[list[p]], pl)) return;
      const int x_lo = std::max(0, pl.x0 + pl.t->dx0), x_hi = std::min(width - 1, pl.x0 + pl.t->dx1);
      const int y_lo = std::max(0, pl.y0 + pl.t->dy0), y_hi = std::min(height - 1, pl.y0 + pl.t->dy1);
      if (x_lo > x_hi || y_lo > y_hi) return;
      for (int ty = y_lo / kTile; ty <= y_hi / kTile; ++ty)
        for (int tx = x_lo / kTile; tx <= x_hi / kTile; ++tx)
          f(static_cast<std::size_t>(ty) * static_cast<std::size_t>(tiles_x) + static_cast<std::size_t>(tx));
    };
    // Count per (chunk of the list, tile), then fill: in parallel, and in list order within each
    // tile whatever the thread count.
    const std::size_t chunks = std::min<std::size_t>(64, std::max<std::size_t>(1, end / 4096));
    std::vector<std::size_t> at(chunks * tiles, 0);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (std::size_t ch = 0; ch < chunks; ++ch)
      for (std::size_t p = end * ch / chunks; p < end * (ch + 1) / chunks; ++p)
        for_each_tile(p, [&](std::size_t t) { ++at[ch * tiles + t]; });
    std::size_t total = 0;
    for (std::size_t t = 0; t < tiles; ++t) {
      tile_offset[t] = total;
      for (std::size_t ch = 0; ch < chunks; ++ch) {
        const std::size_t n = at[ch * tiles + t];
        at[ch * tiles + t] = total;
        total += n;
      }
    }
    tile_offset[tiles] = total;
    check_memory(total * sizeof(TileEntry), "mipcells: the cells binned to image tiles");
    tile_cells.resize(total);
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (std::size_t ch = 0; ch < chunks; ++ch)
      for (std::size_t p = end * ch / chunks; p < end * (ch + 1) / chunks; ++p)
        for_each_tile(p, [&](std::size_t t) { tile_cells[at[ch * tiles + t]++] = {cells_[list[p]], static_cast<std::uint32_t>(p)}; });
  }
  // Pixels whose ray meets the (widened) volume box: the only ones that can stop a tile early.
  std::vector<std::uint8_t>& in_box = in_box_;
  in_box.assign(pixels, 0);
  {
    const glm::dvec3 hi = glm::dvec3(dims_ - 1);
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int y = 0; y < height; ++y)
      for (int x = 0; x < width; ++x) {
        const glm::dvec3 o = pr.o00 + static_cast<double>(x) * pr.ox + static_cast<double>(y) * pr.oy;
        double t_in = 0.0, t_out = std::numeric_limits<double>::infinity();
        bool hit = true;
        for (int a = 0; a < 3 && hit; ++a) {
          if (pr.d[a] == 0.0) {
            hit = o[a] >= -1e-6 && o[a] <= hi[a] + 1e-6;
            continue;
          }
          double t0 = (-1e-6 - o[a]) * pr.inv[a], t1 = (hi[a] + 1e-6 - o[a]) * pr.inv[a];
          if (t0 > t1) std::swap(t0, t1);
          t_in = std::max(t_in, t0);
          t_out = std::min(t_out, t1);
        }
        in_box[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)] = hit && t_out >= t_in;
      }
  }
  const auto t_setup = Clock::now();

  // Projection, tile by tile, each in list order (so the image does not depend on the threads).
  std::vector<TileCounters> tile_state(tiles);
  const float* s = samples_.data();
  const std::size_t nx = static_cast<std::size_t>(dims_.x), nxy = nx * static_cast<std::size_t>(dims_.y);
  const double dprod = pr.d.x * pr.d.y * pr.d.z;
  const bool use_bound = options_.bound;
  double* maxima = maxima_.data();
  auto process_tile = [&](std::size_t tile, std::size_t limit) {
    TileCounters& st = tile_state[tile];
    if (st.stopped) return;
    const int x_lo = static_cast<int>(tile % static_cast<std::size_t>(tiles_x)) * kTile;
    const int y_lo = static_cast<int>(tile / static_cast<std::size_t>(tiles_x)) * kTile;
    const int x_hi = std::min(x_lo + kTile, width), y_hi = std::min(y_lo + kTile, height);
    // Each bin holds copies of its cells, so a tile streams through its own memory.
    const TileEntry* entries = tile_cells.data() + tile_offset[tile];
    const std::size_t count = tile_offset[tile + 1] - tile_offset[tile];
    auto tile_floor = [&] {
      double m = std::numeric_limits<double>::infinity();
      for (int y = y_lo; y < y_hi; ++y)
        for (int x = x_lo; x < x_hi; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
          if (in_box[i]) m = std::min(m, maxima[i]);
        }
      return m;
    };
    for (; st.cursor < count; ++st.cursor) {
      const std::uint32_t p = entries[st.cursor].position;
      if (p >= limit) return;
      const Cell& c = entries[st.cursor].cell;
      // Cells come by descending maximum: once every pixel holds at least this one's, no later
      // cell can change the tile (000 §4.2.2's stop at the first black cell, per tile).
      if (st.visits % 256 == 0) st.floor = tile_floor();
      if (static_cast<double>(c.cmax) <= st.floor) {
        st.stopped = true;
        return;
      }
      ++st.visits;
      st.reached = p + 1;
      Placed pl;
      place(c, pl);
      const double cmax = c.cmax;
      const glm::dvec3 base = pr.o00 + static_cast<double>(pl.x0) * pr.ox + static_cast<double>(pl.y0) * pr.oy -
                              glm::dvec3(c.i, c.j, c.k);
      bool loaded = false;
      Monomials m{};
      double c3 = 0.0;
      for (const TemplateElement& e : pl.t->elements) {
        const int x = pl.x0 + e.dx, y = pl.y0 + e.dy;
        if (x < x_lo || x >= x_hi || y < y_lo || y >= y_hi) continue;
        double& value = maxima[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)];
        ++st.tests;
        if (!(value < cmax)) continue;
        double t_in, t_out;
        const glm::dvec3 o = base + e.offset;
        if (!segment(pr, o, t_in, t_out)) continue;
        if (!loaded) {
          m = monomials(s, (static_cast<std::size_t>(c.k) * nxy + static_cast<std::size_t>(c.j) * nx + c.i), nx, nxy);
          c3 = m.kxyz * dprod;
          loaded = true;
        }
        // The cubic g(t) = f(P + t d) on [0, len], P the entry point (docs/mipcells.md).
        const glm::dvec3 pt = o + t_in * pr.d;
        const double len = t_out - t_in;
        const double fxy = m.kxy + m.kxyz * pt.z, fxz = m.kxz + m.kxyz * pt.y, fyz = m.kyz + m.kxyz * pt.x;
        const double c0 = m.k0 + m.kx * pt.x + m.ky * pt.y + m.kz * pt.z + fxy * pt.x * pt.y + m.kxz * pt.x * pt.z +
                          m.kyz * pt.y * pt.z;
        const double gx = m.kx + m.kxy * pt.y + m.kxz * pt.z + m.kxyz * pt.y * pt.z;
        const double gy = m.ky + m.kxy * pt.x + m.kyz * pt.z + m.kxyz * pt.x * pt.z;
        const double gz = m.kz + m.kxz * pt.x + m.kyz * pt.y + m.kxyz * pt.x * pt.y;
        const double c1 = gx * pr.d.x + gy * pr.d.y + gz * pr.d.z;
        const double c2 = pr.d.x * pr.d.y * fxy + pr.d.x * pr.d.z * fxz + pr.d.y * pr.d.z * fyz;
        const double g_end = ((c3 * len + c2) * len + c1) * len + c0;
        double best;
        if (use_bound) {
          // Bernstein coefficients of the cubic on [0, len]: it lies in their convex hull, so their
          // maximum bounds it; when the inner two are below the ends, the ends are the maximum.
          const double slope_end = (3.0 * c3 * len + 2.0 * c2) * len + c1;
          const double b1 = c0 + c1 * len / 3.0, b2 = g_end - slope_end * len / 3.0;
          const double ends = std::max(c0, g_end), inner = std::max(b1, b2);
          if (std::max(ends, inner) <= value) {
            ++st.rejections;
            continue;
          }
          ++st.exact;
          best = inner > ends ? cubic_max(c0, c1, c2, c3, len, g_end) : ends;
        } else {
          ++st.exact;
          best = cubic_max(c0, c1, c2, c3, len, g_end);
        }
        if (best > value) {
          value = best;
          ++st.updates;
        }
      }
    }
  };

  const std::size_t chunks = options_.budget_ms > 0.0 ? kChunks : 1;
  bool complete = true;
  for (std::size_t chunk = 0; chunk < chunks; ++chunk) {
    if (chunk > 0 && ms_between(t_start, Clock::now()) >= options_.budget_ms) {
      complete = false;
      frame_.budget_cells = end * chunk / chunks;
      break;
    }
    const std::size_t limit = end * (chunk + 1) / chunks;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
    for (std::size_t tile = 0; tile < tiles; ++tile) process_tile(tile, limit);
  }
  frame_.complete = complete && end == list.size();
  for (const TileCounters& st : tile_state) {
    frame_.cell_visits += st.visits;
    frame_.pixel_tests += st.tests;
    frame_.bound_rejections += st.rejections;
    frame_.exact_evaluations += st.exact;
    frame_.pixel_updates += st.updates;
    frame_.cells_reached = std::max(frame_.cells_reached, st.reached);
    frame_.tiles_stopped += st.stopped ? 1 : 0;
  }
  const auto t_cells = Clock::now();

  // Classification exactly as raycast's MIP: the class of the maximum, associated, over the background.
  const TransferFunction& tf = scene.transfer_function;
  const glm::vec4 background = scene.background;
#pragma omp parallel for schedule(static) num_threads(threads)
  for (std::size_t i = 0; i < pixels; ++i) {
    if (!(maxima[i] > -0.5)) continue;
    const glm::vec4 c = tf.evaluate(static_cast<float>(maxima[i]));
    image.pixels()[i] = glm::vec4(glm::vec3(c) * c.a, c.a) + (1.0f - c.a) * background;
  }
  const auto t_end = Clock::now();
  stats.phases_ms.emplace_back("image", ms_between(t_start, t_image));
  stats.phases_ms.emplace_back("setup", ms_between(t_image, t_setup));
  stats.phases_ms.emplace_back("cells", ms_between(t_setup, t_cells));
  stats.phases_ms.emplace_back("classify", ms_between(t_cells, t_end));
  stats.voxels += frame_.cell_visits;
  stats.samples += frame_.exact_evaluations;
  stats.fragments += frame_.pixel_tests;
  return image;
}

std::uint64_t MipCellsRenderer::memory_bytes() const {
  std::uint64_t bytes = samples_.capacity() * sizeof(float) + cells_.capacity() * sizeof(Cell) +
                        all_.capacity() * sizeof(std::uint32_t) + maxima_.capacity() * sizeof(double) +
                        tile_offset_.capacity() * sizeof(std::size_t) + tile_cells_.capacity() * sizeof(TileEntry);
  for (const auto& k : kept_) bytes += k.capacity() * sizeof(std::uint64_t);
  for (const auto& l : lists_) bytes += l.capacity() * sizeof(std::uint32_t);
  return bytes;
}

}  // namespace hvr::voxellist
