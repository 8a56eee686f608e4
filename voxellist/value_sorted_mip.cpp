// The value-sorted MIP family. docs/mip.md has the derivations (the comparison-free order, the
// exact LMIP rules and why an entry's equal values need no order, the depth templates, the
// contour skipping) and the measured figures.
#include "voxellist/value_sorted_mip.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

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

constexpr unsigned kLevels = 4096;   // 12-bit values
constexpr unsigned kNothing = kLevels;  // a floor no value reaches
// The least voxels per thread's chunk: below it, a base-plane buffer per chunk costs more than
// the splats it shares out.
constexpr std::size_t kChunk = 16384;
constexpr std::size_t kPixelGrain = 32768;  // pixels per thread of the per-pixel passes

// The smallest 12-bit value the transfer function shows (alpha > 0): the composite path's floor.
unsigned first_visible(const TransferFunction& tf) {
  for (unsigned q = 0; q < kLevels; ++q)
    if (tf.evaluate(value12(q)).a > 0.0f) return q;
  return kNothing;
}

// The smallest 12-bit value at or above an LMIP threshold, compared as the ray caster compares.
unsigned threshold12(float threshold) {
  for (unsigned q = 0; q < kLevels; ++q)
    if (value12(q) >= threshold) return q;
  return kNothing;
}

// An extraction range floor that keeps every voxel whose 12-bit value is at least q: the 16-bit
// value v (lround(s * 65535)) maps to q12 = (4095 v + 32767) / 65535, so q12 >= q exactly when
// v >= V = ceil((65535 q - 32767) / 4095), and lround(s * 65535) >= V when s >= (V - 1/2) / 65535.
// The margin below that admits a few voxels of value q - 1, which the frame skips.
float extraction_floor(unsigned q) {
  if (q == 0) return -1.0f;
  const std::int64_t num = 65535 * static_cast<std::int64_t>(q) - 32767;
  const std::int64_t v = num <= 0 ? 0 : (num + 4094) / 4095;
  return static_cast<float>((static_cast<double>(v) - 0.5) / 65535.0 - 1e-6);
}

// The window as a transfer function: white, alpha rising linearly from 0 at center - width / 2
// to 1 at center + width / 2 (associated colour: the grey ramp of a windowed MIP).
TransferFunction window_function(float center, float width) {
  const double lo = center - 0.5 * width, hi = center + 0.5 * width;
  const auto alpha = [&](double s) { return std::clamp((s - lo) / (hi - lo), 0.0, 1.0); };
  std::vector<double> at = {0.0, std::clamp(lo, 0.0, 1.0), std::clamp(hi, 0.0, 1.0), 1.0};
  at.erase(std::unique(at.begin(), at.end()), at.end());
  std::vector<TfPoint> points;
  for (const double s : at) points.push_back({s, glm::dvec4(1.0, 1.0, 1.0, alpha(s))});
  return TransferFunction(points, "method.window");
}

// The compact index (0..11) of a view set (mip_elimination.h): sets s and s ^ 4 see the same rays.
int distinct_set(int s) { return (s >> 3) * 4 + (s & 3); }
int set_of_distinct(int c) { return 8 * (c / 4) + (c % 4); }

// The pixel (padded base-plane index) of a packed position: three per-axis look-ups (000 §4.1.3:
// the slice's offset on the base plane plus u plus v times the width).
struct PixelTemplates {
  std::array<std::vector<std::int32_t>, 3> at;
  std::array<std::vector<std::uint16_t>, 3> rank;  // LMIP: the slice's position along the ray
  PixelTemplates(const ShearFactorization& f, const glm::ivec3& dims) {
    for (int a = 0; a < 3; ++a) {
      at[static_cast<std::size_t>(a)].assign(static_cast<std::size_t>(dims[a]), 0);
      rank[static_cast<std::size_t>(a)].assign(static_cast<std::size_t>(dims[a]), 0);
    }
    for (int k = 0; k < dims[f.w_axis]; ++k) {
      at[static_cast<std::size_t>(f.w_axis)][static_cast<std::size_t>(k)] =
          static_cast<std::int32_t>(f.padded(f.offset_u(k), f.offset_v(k)));
      rank[static_cast<std::size_t>(f.w_axis)][static_cast<std::size_t>(k)] = static_cast<std::uint16_t>(f.rank(k));
    }
    for (int k = 0; k < dims[f.u_axis]; ++k) at[static_cast<std::size_t>(f.u_axis)][static_cast<std::size_t>(k)] = k;
    for (int k = 0; k < dims[f.v_axis]; ++k)
      at[static_cast<std::size_t>(f.v_axis)][static_cast<std::size_t>(k)] = static_cast<std::int32_t>(k * f.stride());
  }
  std::int32_t pixel(std::uint32_t p) const {
    return at[0][VoxelPosition::x(p)] + at[1][VoxelPosition::y(p)] + at[2][VoxelPosition::z(p)];
  }
  unsigned ray_rank(std::uint32_t p) const {
    return static_cast<unsigned>(rank[0][VoxelPosition::x(p)] + rank[1][VoxelPosition::y(p)] + rank[2][VoxelPosition::z(p)]);
  }
};

// The first entry whose voxels reach position `i`.
std::vector<ValueEntry>::const_iterator entry_at(const ValueSortedList& list, std::size_t i) {
  return std::upper_bound(list.entries.begin(), list.entries.end(), i,
                          [](std::size_t x, const ValueEntry& e) { return x < e.last; });
}
// The first position whose value is at least q.
std::size_t position_of_value(const ValueSortedList& list, unsigned q) {
  const auto at = std::lower_bound(list.entries.begin(), list.entries.end(), q,
                                   [](const ValueEntry& e, unsigned v) { return e.value < v; });
  return at == list.entries.end() ? list.positions.size() : at->first;
}

// How many threads `work` items are worth, `grain` at least each: a small frame runs on one, so
// that it does not wait for a team (on a loaded machine a barrier costs a time slice).
int team(std::size_t work, std::size_t grain, int threads) {
  return static_cast<int>(std::clamp<std::size_t>(work / grain, 1, static_cast<std::size_t>(threads)));
}

// Splits [begin, end) into `n` contiguous chunks; chunk c is [cut(c), cut(c + 1)).
std::size_t cut(std::size_t begin, std::size_t end, int n, int c) {
  return begin + (end - begin) * static_cast<std::size_t>(c) / static_cast<std::size_t>(n);
}

}  // namespace

void read_value_sorted_options(JsonReader& r, ValueSortedOptions& o) {
  const std::string path = r.choice("mip", "auto", {"auto", "value_sorted", "composite", "contours"});
  o.path = path == "auto" ? MipPath::kAuto : path == "value_sorted" ? MipPath::kValueSorted
         : path == "composite" ? MipPath::kComposite : MipPath::kContours;
  const bool composite = o.path == MipPath::kComposite;
  if (r.has("window")) {
    if (composite) r.fail("window", "is an option of the value-sorted path (mip: value_sorted), not of mip: composite");
    JsonReader w = r.object("window");
    o.has_window = true;
    o.window_center = static_cast<float>(w.number("center", 0.5, -1.0, 2.0));
    o.window_width = static_cast<float>(w.number("width", 1.0, 1e-4, 4.0));
    w.finish();
  }
  const std::string test = r.choice("elimination", "none", {"none", "fast", "full", "view_sets"});
  o.elimination.test = test == "full" ? EliminationOptions::Test::kFull
                     : test == "fast" || test == "view_sets" ? EliminationOptions::Test::kFast
                                                             : EliminationOptions::Test::kNone;
  o.elimination.view_sets = test == "view_sets";
  if (composite && test != "none") r.fail("elimination", "is an option of the value-sorted path, not of mip: composite");
  o.elimination.distance = r.integer("elimination_distance", o.elimination.distance, 1, 64);
  o.elimination_tolerance = static_cast<float>(r.number("elimination_tolerance", 0.0, 0.0, 1.0));
  if (test == "none" && (r.has("elimination_distance") || r.has("elimination_tolerance")))
    r.fail(r.has("elimination_distance") ? "elimination_distance" : "elimination_tolerance",
           "needs an elimination test (elimination: fast | full | view_sets)");
  if (test != "full" && r.has("elimination_distance"))
    r.fail("elimination_distance", "is the recursive test's reach: it needs elimination: full");
  const double voxels = r.number("preview_voxels", 0.0, 0.0, 1e15);
  if (voxels != std::floor(voxels)) r.fail("preview_voxels", "must be a whole number of voxels");
  o.preview_voxels = static_cast<std::int64_t>(voxels);
  o.preview_ms = r.number("preview_ms", 0.0, 0.0, 1e6);
  if (composite && (o.preview_voxels > 0 || o.preview_ms > 0.0))
    r.fail(o.preview_voxels > 0 ? "preview_voxels" : "preview_ms", "is an option of the value-sorted path, not of mip: composite");
  o.lmip_rule = r.choice("lmip_rule", "exact", {"exact", "two_buffer"}) == "exact" ? LmipRule::kExact : LmipRule::kTwoBuffer;
  if (r.has("contours")) {
    if (o.path != MipPath::kContours) r.fail("contours", "sets the MIP of contours: it needs \"mip\": \"contours\"");
    JsonReader c = r.object("contours");
    o.contours.exponent = static_cast<float>(c.number("exponent", o.contours.exponent, 0.5, 64.0));
    o.contours.threshold = static_cast<float>(c.number("threshold", o.contours.threshold, 0.0, 1.0));
    const nlohmann::json& m = c.raw("magnitude");
    if (!m.is_null()) {
      if (!m.is_array() || m.size() != 2 || !m[0].is_number() || !m[1].is_number())
        c.fail("magnitude", "must be [lo, hi], gradient magnitudes relative to the largest, 0 <= lo < hi <= 1");
      const double lo = m[0].get<double>(), hi = m[1].get<double>();
      if (!(lo >= 0.0 && hi <= 1.0 && lo < hi)) c.fail("magnitude", "must be [lo, hi] with 0 <= lo < hi <= 1");
      o.contours.magnitude_lo = static_cast<float>(lo);
      o.contours.magnitude_hi = static_cast<float>(hi);
    }
    c.finish();
  }
  if (o.path == MipPath::kContours) {
    if (o.has_window) r.fail("window", "does not apply to mip: contours (its intensities have their own threshold)");
    if (test != "none") r.fail("elimination", "is exact for the MIP of values only, not for mip: contours");
    if (o.preview_voxels > 0 || o.preview_ms > 0.0)
      r.fail(o.preview_voxels > 0 ? "preview_voxels" : "preview_ms", "previews the value-sorted MIP, not mip: contours");
  }
}

DepthTemplates::DepthTemplates(const Grid& grid, const glm::dvec3& forward, const glm::dvec3& domain_lo,
                               const glm::dvec3& domain_hi, const DepthShadedMip& dmip)
    : front(dmip.front), back(dmip.back) {
  // The ray caster's weight: (t - t_front) / (t_back - t_front) with t_front, t_back the bounding
  // sphere's near and far sides along the ray, i.e. dot(p - centre, d) / (2 r) + 1/2 at p.
  const glm::dvec3 d = glm::normalize(forward);
  const glm::dvec3 centre = 0.5 * (domain_lo + domain_hi);
  const double extent = std::max(glm::length(domain_hi - domain_lo), 1e-300);
  for (int a = 0; a < 3; ++a) {
    std::vector<float>& t = fraction[static_cast<std::size_t>(a)];
    t.resize(static_cast<std::size_t>(grid.dims[a]));
    for (int k = 0; k < grid.dims[a]; ++k) {
      const double p = grid.origin[a] + k * grid.spacing - centre[a];
      t[static_cast<std::size_t>(k)] = static_cast<float>(p * d[a] / extent + (a == 0 ? 0.5 : 0.0));
    }
  }
}

std::vector<float> contour_table(const GradientCodec& codec, const glm::vec3& to_viewer, float exponent) {
  std::vector<float> c(static_cast<std::size_t>(codec.size()), 0.0f);
  for (int code = 1; code < codec.size(); ++code)
    c[static_cast<std::size_t>(code)] = std::pow(
        std::max(0.0f, 1.0f - std::abs(glm::dot(codec.direction(static_cast<std::uint16_t>(code)), to_viewer))), exponent);
  return c;
}

// ---------------------------------------------------------------------------------------------

struct ValueSortedMip::State {
  const Scene* scene = nullptr;
  bool empty = false;
  Grid grid;
  GradientCodec codec{12};
  TransferFunction tf;
  float lmip_threshold = 0.5f;
  DepthShadedMip dmip;
  ContourOptions contours;
  std::int64_t preview_voxels = 0;
  double preview_ms = 0.0;
  unsigned stored_floor = kNothing;  // every voxel whose 12-bit value is at least this is listed
  bool needs_extraction = false;
  ValueSortedList list;              // values: the voxels kept by the direction-independent test
  std::vector<std::uint16_t> set_mask;  // view sets: per voxel of `list`, bit c kept for distinct set c
  std::array<ValueSortedList, 12> set_lists;
  ValueSortedList contour_list;      // contours: grouped by gradient code, magnitude descending
  const ValueSortedList* last = nullptr;
  double voxels_per_ms = 0.0;        // measured, for preview_ms
  // Per-frame buffers (padded base-plane pixels).
  std::vector<std::int16_t> q;       // chunks x pixels: 12-bit values, -1 none
  std::vector<float> m;              // chunks x pixels: DMIP values, contour intensities, -1 none
  std::vector<std::uint64_t> bits;   // LMIP: per pixel zb, the value, z or the projected ranks
  std::vector<glm::vec4> global;
};

ValueSortedMip::ValueSortedMip(const ValueSortedOptions& options) : state_(std::make_unique<State>()), options_(options) {}
ValueSortedMip::~ValueSortedMip() = default;

const ValueSortedList& ValueSortedMip::list() const {
  return state_->last ? *state_->last : state_->list;
}

std::uint64_t ValueSortedMip::memory_bytes() const {
  const State& st = *state_;
  auto list_bytes = [](const ValueSortedList& l) {
    return l.entries.capacity() * sizeof(ValueEntry) + l.positions.capacity() * sizeof(std::uint32_t) +
           l.magnitude.capacity() * sizeof(std::uint16_t);
  };
  std::uint64_t bytes = list_bytes(st.list) + list_bytes(st.contour_list) + st.set_mask.capacity() * sizeof(std::uint16_t);
  for (const ValueSortedList& l : st.set_lists) bytes += list_bytes(l);
  bytes += st.q.capacity() * sizeof(std::int16_t) + st.m.capacity() * sizeof(float) +
           st.bits.capacity() * sizeof(std::uint64_t) + st.global.capacity() * sizeof(glm::vec4) +
           base_values_.capacity() * sizeof(float);
  return bytes;
}

namespace {

// The 12-bit floor the lists must hold for a mode: the transfer function's, and LMIP's threshold
// (the voxels between it and the floor are part of the climb even where they classify as black).
unsigned required_floor(Mode mode, const TransferFunction& tf, float threshold) {
  const unsigned f = first_visible(tf);
  return mode == Mode::kLmip ? std::min(f, threshold12(threshold)) : f;
}

}  // namespace

void ValueSortedMip::prepare(const Scene& scene) {
  State& st = *state_;
  st = State{};
  st.scene = &scene;
  const std::string where = scene.file + ": method.mip: ";
  if (scene.mode != Mode::kMip && scene.mode != Mode::kLmip && scene.mode != Mode::kDmip)
    throw InputError(where + "the value-sorted path renders modes mip, lmip and dmip, not " + std::string(to_string(scene.mode)));
  if (options_.path == MipPath::kContours && scene.mode != Mode::kMip)
    throw InputError(where + "contours is a MIP (mode mip), not " + std::string(to_string(scene.mode)));
  const bool eliminating = options_.elimination.test != EliminationOptions::Test::kNone || options_.elimination.view_sets;
  if (eliminating && scene.mode != Mode::kMip)
    throw InputError(scene.file + ": method.elimination: voxel elimination keeps every ray's maximum, which is exact for "
                     "mode mip only (an eliminated voxel can end an LMIP climb or win after depth weighting)");
  st.tf = options_.has_window ? window_function(options_.window_center, options_.window_width) : scene.transfer_function;
  st.lmip_threshold = scene.lmip.threshold;
  st.dmip = scene.dmip;
  st.contours = options_.contours;
  st.preview_voxels = options_.preview_voxels;
  st.preview_ms = options_.preview_ms;
  st.codec = GradientCodec(options_.gradient_bits);
  const Volume& volume = *scene.volume;
  st.empty = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  if (st.empty) return;
  st.grid = extraction_grid(volume);
  if (glm::any(glm::greaterThan(st.grid.dims, VoxelPosition::kLimit)))
    throw InputError(scene.file + ": volume: the value-sorted MIP packs voxel positions in 32 bits (x, y < 2048, "
                     "z < 1024); the extraction grid is " + std::to_string(st.grid.dims.x) + " x " +
                     std::to_string(st.grid.dims.y) + " x " + std::to_string(st.grid.dims.z) + " (use mip: composite)");
  build();
}

void ValueSortedMip::build() {
  State& st = *state_;
  const Scene& scene = *st.scene;
  const auto t0 = Clock::now();
  const bool contours = options_.path == MipPath::kContours;
  st.stored_floor = required_floor(scene.mode, st.tf, st.lmip_threshold);
  st.list = {};
  st.set_mask.clear();
  for (ValueSortedList& l : st.set_lists) l = {};
  st.contour_list = {};
  st.last = nullptr;
  counters_.stored = counters_.candidates = 0;
  if (st.stored_floor == kNothing) {  // nothing is visible: nothing to extract
    st.list.built = st.contour_list.built = true;
    return;
  }
  ObjectRule rule;
  rule.has_range = true;
  rule.range_lo = extraction_floor(st.stored_floor);
  rule.range_hi = 1.0f;
  rule.criterion = Criterion::kAll;
  Extraction ex = extract(*scene.volume, nullptr, scene.window, {rule}, st.codec, options_.threads, options_.keep);
  ++counters_.extractions;
  counters_.extraction_s = ex.seconds;
  // One axis copy holds every voxel once; the other two are dropped at once.
  RenderList copy = std::move(ex.objects.front().copies[2]);
  ex.objects.clear();
  const glm::ivec3 dims = st.grid.dims;
  const std::size_t n = copy.size();
  check_memory(static_cast<std::uint64_t>(n) * (contours ? 16u : 12u), "shearwarp: the value-sorted voxel list");
  // The voxels in extraction order: packed position and 12-bit value (contours: code, magnitude).
  std::vector<std::uint32_t> position(n);
  std::vector<std::uint16_t> key(n);
  std::vector<std::uint16_t> m16;
  float largest = 0.0f;
  for (const RenderListEntry& e : copy.entries)
    for (std::uint32_t i = e.first; i < e.last_in_slice; ++i) {
      const std::uint32_t w = copy.words[i];
      position[i] = VoxelPosition::pack(e.offset_u + Packed::u(w), e.offset_v + Packed::v(w), static_cast<unsigned>(e.slice));
      key[i] = static_cast<std::uint16_t>(quantise12(copy.attributes.value[i]));
      // Contours: magnitudes relative to the largest of the candidates (at or above the floor).
      if (key[i] >= st.stored_floor) largest = std::max(largest, copy.attributes.magnitude[i]);
    }
  const auto bound = [&](ValueSortedList& l) {
    for (const std::uint32_t p : l.positions) {
      const glm::ivec3 c(VoxelPosition::x(p), VoxelPosition::y(p), VoxelPosition::z(p));
      l.lo = glm::min(l.lo, c);
      l.hi = glm::max(l.hi, c);
    }
  };
  if (contours) {
    // Grouped by gradient code (entries), the voxels of a group by descending magnitude: two
    // stable counting sorts, magnitude first (least significant key), then code.
    std::vector<std::uint32_t> order;
    order.reserve(n);
    m16.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      m16[i] = quantise_magnitude(copy.attributes.magnitude[i], largest);
      if (key[i] >= st.stored_floor && copy.attributes.gradient[i] != GradientCodec::kZero) order.push_back(static_cast<std::uint32_t>(i));
    }
    counters_.candidates = order.size();
    std::vector<std::uint32_t> by_magnitude(order.size());
    {
      std::vector<std::uint32_t> start(65537, 0);
      for (const std::uint32_t i : order) ++start[65535u - m16[i] + 1];
      for (std::size_t b = 0; b < 65536; ++b) start[b + 1] += start[b];
      for (const std::uint32_t i : order) by_magnitude[start[65535u - m16[i]]++] = i;
    }
    const std::size_t codes = static_cast<std::size_t>(st.codec.size());
    std::vector<std::uint32_t> start(codes + 1, 0);
    for (const std::uint32_t i : by_magnitude) ++start[copy.attributes.gradient[i] + 1u];
    for (std::size_t b = 0; b < codes; ++b) start[b + 1] += start[b];
    ValueSortedList& l = st.contour_list;
    l.positions.resize(by_magnitude.size());
    l.magnitude.resize(by_magnitude.size());
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (const std::uint32_t i : by_magnitude) {
      const std::uint32_t to = fill[copy.attributes.gradient[i]]++;
      l.positions[to] = position[i];
      l.magnitude[to] = m16[i];
    }
    for (std::size_t c = 0; c < codes; ++c)
      if (start[c] != start[c + 1]) l.entries.push_back({static_cast<std::uint16_t>(c), start[c], start[c + 1]});
    bound(l);
    l.built = true;
    counters_.stored = l.positions.size();
    ++counters_.sorts;
    counters_.sort_ms = ms_between(t0, Clock::now()) - counters_.extraction_s * 1e3;
    return;
  }
  copy = {};
  counters_.candidates = n;
  // Elimination (000 §4.1.1) on the 12-bit values, the ones the frame compares: voxels below the
  // stored floor are not listed, so they enter as 0 (below every candidate; with a tolerance that
  // only keeps more voxels).
  std::vector<std::uint8_t> keep;
  std::vector<std::uint32_t> set_bits;
  const EliminationOptions& eo = options_.elimination;
  if (eo.test != EliminationOptions::Test::kNone || eo.view_sets) {
    check_memory(static_cast<std::uint64_t>(dims.x) * dims.y * dims.z * 8u, "shearwarp: the elimination grid");
    std::vector<std::uint16_t> values(static_cast<std::size_t>(dims.x) * dims.y * dims.z, 0);
    const auto index = [&](std::uint32_t p) {
      return (static_cast<std::size_t>(VoxelPosition::z(p)) * dims.y + VoxelPosition::y(p)) * dims.x + VoxelPosition::x(p);
    };
    for (std::size_t i = 0; i < n; ++i) values[index(position[i])] = key[i];
    EliminationOptions o = eo;
    o.tolerance = static_cast<std::uint16_t>(std::lround(options_.elimination_tolerance * 4095.0f));
    o.threads = options_.threads;
    EliminationResult r = eliminate(values, dims, static_cast<std::uint16_t>(st.stored_floor), o);
    counters_.elimination_s = r.independent_seconds + r.view_set_seconds;
    keep.resize(n);
    if (eo.view_sets) set_bits.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t at = index(position[i]);
      keep[i] = key[i] >= st.stored_floor ? r.kept[at] : 1;  // below the floor: never drawn, kept as listed
      if (eo.view_sets) set_bits[i] = r.kept_for_set.empty() ? ~0u : r.kept_for_set[at];
    }
  }
  // The histogram sort (000 §4.1.2): linear in the voxels, stable (extraction order inside an entry).
  std::vector<std::uint32_t> start(kLevels + 1, 0);
  std::size_t kept = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (keep.empty() || keep[i]) ++start[key[i] + 1u], ++kept;
  for (std::size_t b = 0; b < kLevels; ++b) start[b + 1] += start[b];
  ValueSortedList& l = st.list;
  l.positions.resize(kept);
  if (eo.view_sets) st.set_mask.resize(kept);
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep.empty() && !keep[i]) continue;
    const std::uint32_t to = fill[key[i]]++;
    l.positions[to] = position[i];
    if (eo.view_sets) {
      std::uint16_t mask = 0;
      for (int c = 0; c < 12; ++c)
        if ((set_bits[i] >> set_of_distinct(c)) & 1u) mask = static_cast<std::uint16_t>(mask | (1u << c));
      // Below the floor a voxel is never a candidate: it stays listed in every set (never drawn).
      st.set_mask[to] = key[i] >= st.stored_floor ? mask : std::uint16_t{0xFFF};
    }
  }
  for (unsigned q = 0; q < kLevels; ++q)
    if (start[q] != start[q + 1]) l.entries.push_back({static_cast<std::uint16_t>(q), start[q], start[q + 1]});
  bound(l);
  l.built = true;
  counters_.stored = l.positions.size();
  ++counters_.sorts;
  counters_.sort_ms = ms_between(t0, Clock::now()) - (counters_.extraction_s + counters_.elimination_s) * 1e3;
}

// The list of one distinct view set: the sorted list filtered by the set's bit, which keeps the
// order (no second sort), built on first use.
const ValueSortedList& ValueSortedMip::view_set_list(int c) {
  State& st = *state_;
  ValueSortedList& l = st.set_lists[static_cast<std::size_t>(c)];
  if (l.built) return l;
  const auto t0 = Clock::now();
  for (const ValueEntry& e : st.list.entries) {
    const std::uint32_t first = static_cast<std::uint32_t>(l.positions.size());
    for (std::uint32_t i = e.first; i < e.last; ++i)
      if ((st.set_mask[i] >> c) & 1u) l.positions.push_back(st.list.positions[i]);
    if (l.positions.size() > first) l.entries.push_back({e.value, first, static_cast<std::uint32_t>(l.positions.size())});
  }
  l.positions.shrink_to_fit();
  l.lo = st.list.lo;
  l.hi = st.list.hi;
  l.built = true;
  ++counters_.sorts;
  counters_.sort_ms = ms_between(t0, Clock::now());
  return l;
}

std::vector<std::pair<std::string, double>> ValueSortedMip::prepare_stats() const {
  std::vector<std::pair<std::string, double>> out = {
      {"extraction_s", counters_.extraction_s},
      {"candidate_voxels", static_cast<double>(counters_.candidates)},
      {"stored_voxels", static_cast<double>(counters_.stored)},
      {"sort_ms", counters_.sort_ms}};
  if (options_.elimination.test != EliminationOptions::Test::kNone || options_.elimination.view_sets)
    out.push_back({"elimination_s", counters_.elimination_s});
  return out;
}

void ValueSortedMip::set_transfer_function(const TransferFunction& tf) {
  State& st = *state_;
  st.tf = tf;
  if (!st.scene) return;
  const unsigned floor = required_floor(st.scene->mode, st.tf, st.lmip_threshold);
  // The contour list is not sorted by value: a floor moved either way selects other voxels.
  if (floor < st.stored_floor || (options_.path == MipPath::kContours && floor != st.stored_floor)) st.needs_extraction = true;
}

void ValueSortedMip::set_window(float center, float width) {
  if (options_.path == MipPath::kContours)
    throw InputError("shearwarp: window: does not apply to mip: contours (its intensities have their own threshold)");
  if (!(width > 0.0f) || !std::isfinite(center) || !std::isfinite(width))
    throw InputError("shearwarp: window: the width must be positive and both finite");
  set_transfer_function(window_function(center, width));
}

void ValueSortedMip::set_lmip_threshold(float threshold) {
  if (!(threshold >= 0.0f && threshold <= 1.0f)) throw InputError("shearwarp: lmip.threshold: must be in [0, 1]");
  State& st = *state_;
  st.lmip_threshold = threshold;
  if (st.scene && required_floor(st.scene->mode, st.tf, threshold) < st.stored_floor) st.needs_extraction = true;
}

void ValueSortedMip::set_dmip_weights(float front, float back) {
  if (!(front >= 0.0f && front <= 1.0f && back >= 0.0f && back <= 1.0f))
    throw InputError("shearwarp: dmip: front and back must be in [0, 1]");
  state_->dmip.front = front;
  state_->dmip.back = back;
}

void ValueSortedMip::set_contours(const ContourOptions& contours) {
  if (!(contours.exponent >= 0.5f && contours.exponent <= 64.0f) || !(contours.threshold >= 0.0f && contours.threshold <= 1.0f) ||
      !(contours.magnitude_lo >= 0.0f && contours.magnitude_hi <= 1.0f && contours.magnitude_lo < contours.magnitude_hi))
    throw InputError("shearwarp: contours: exponent in [0.5, 64], threshold in [0, 1], 0 <= magnitude lo < hi <= 1");
  state_->contours = contours;
}

void ValueSortedMip::set_preview(std::int64_t voxels, double ms) {
  if (voxels < 0 || !(ms >= 0.0)) throw InputError("shearwarp: preview: the budgets must be non-negative");
  state_->preview_voxels = voxels;
  state_->preview_ms = ms;
}

Image ValueSortedMip::render(const View& view, FrameStats& stats) {
  State& st = *state_;
  const Scene& scene = *st.scene;
  const auto t_start = Clock::now();
  Image image(view.width, view.height, scene.background);
  if (st.empty) return image;
  if (view.projection != Projection::kOrthographic)
    throw InputError(scene.file + ": camera.projection: shearwarp renders parallel projections "
                     "(docs/shearwarp.md says what perspective would take)");
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  if (st.needs_extraction) {
    build();
    st.needs_extraction = false;
  }
  const auto t0 = Clock::now();
  const ShearFactorization f = factorize(view.forward, st.grid.dims);
  factorization_ = f;
  const bool contours = options_.path == MipPath::kContours;
  counters_.view_set = -1;
  const ValueSortedList* chosen = contours ? &st.contour_list : &st.list;
  if (!contours && options_.elimination.view_sets) {
    counters_.view_set = view_set(view.forward);
    chosen = &view_set_list(distinct_set(counters_.view_set));
  }
  const ValueSortedList& list = *chosen;
  st.last = chosen;
  const std::size_t pixels = f.pixels();
  if (pixels >= (std::size_t{1} << 31))
    throw InputError(scene.file + ": the base plane of " + std::to_string(f.width) + " x " + std::to_string(f.height) +
                     " pixels is beyond shearwarp's 2^31");
  const PixelTemplates t(f, st.grid.dims);
  const std::size_t n = list.positions.size();
  const std::uint32_t* pos = list.positions.data();
  counters_.list_voxels = n;
  counters_.projected = counters_.skipped = counters_.skipped_entries = counters_.preview_skipped = 0;
  counters_.groups_skipped = counters_.tail_skipped = 0;

  // What this frame projects: from the floor (entries below it are black: skipped whole), and with
  // a preview budget only the highest-valued voxels.
  const unsigned floor = first_visible(st.tf);
  const std::size_t floor_at = options_.optimize ? position_of_value(list, floor) : 0;
  std::size_t budget = n;
  if (st.preview_voxels > 0) budget = std::min<std::size_t>(budget, static_cast<std::size_t>(st.preview_voxels));
  if (st.preview_ms > 0.0 && st.voxels_per_ms > 0.0)
    budget = std::min<std::size_t>(budget, static_cast<std::size_t>(st.voxels_per_ms * st.preview_ms));
  const std::size_t preview_at = contours ? 0 : n - budget;
  const int chunks = team(n, kChunk, threads);
  const int pixel_team = team(pixels, kPixelGrain, threads);
  counters_.chunks = chunks;
  counters_.bands = 1;
  check_memory(static_cast<std::uint64_t>(pixels) * (16u + 4u * static_cast<unsigned>(chunks)), "shearwarp: the base plane");
  const auto t1 = Clock::now();

  // Ascending, comparison-free splats of [begin, end) into chunk buffers: chunk c holds the values
  // of its part, the last write being the largest; the highest chunk with a value wins.
  const auto splat_max = [&](std::size_t begin, std::size_t end, std::int16_t* out) {
    st.q.assign(static_cast<std::size_t>(chunks) * pixels, -1);
#pragma omp parallel for schedule(static, 1) num_threads(chunks)
    for (int c = 0; c < chunks; ++c) {
      std::int16_t* buffer = st.q.data() + static_cast<std::size_t>(c) * pixels;
      const std::size_t b = cut(begin, end, chunks, c), e_end = cut(begin, end, chunks, c + 1);
      for (auto e = entry_at(list, b); e != list.entries.end() && e->first < e_end; ++e) {
        const std::int16_t q = static_cast<std::int16_t>(e->value);
        const std::size_t hi = std::min<std::size_t>(e->last, e_end);
        for (std::size_t i = std::max<std::size_t>(e->first, b); i < hi; ++i) buffer[t.pixel(pos[i])] = q;
      }
    }
    const std::int64_t np = static_cast<std::int64_t>(pixels);
#pragma omp parallel for schedule(static) num_threads(pixel_team)
    for (std::int64_t p = 0; p < np; ++p) {
      std::int16_t v = -1;
      for (int c = chunks - 1; c >= 0 && v < 0; --c) v = st.q[static_cast<std::size_t>(c) * pixels + static_cast<std::size_t>(p)];
      out[p] = v;
    }
    counters_.projected += end > begin ? end - begin : 0;
  };

  std::vector<std::int16_t> result_q;  // MIP, LMIP: the pixel's 12-bit value
  std::vector<float> result_m;         // DMIP, contours
  if (contours) {
    // Groups whose representative (the group's largest magnitude) is below the threshold are
    // skipped whole; inside a group the intensity only falls, so the first one below ends it.
    const std::vector<float> table = contour_table(st.codec, glm::vec3(-glm::normalize(view.forward)), st.contours.exponent);
    const ContourOptions co = st.contours;
    const int parts = team(n, kChunk, threads);
    st.m.assign(static_cast<std::size_t>(parts) * pixels, -1.0f);
    const int groups = static_cast<int>(list.entries.size());
    std::uint64_t projected = 0, groups_skipped = 0, tail_skipped = 0;
#pragma omp parallel num_threads(parts) reduction(+ : projected, groups_skipped, tail_skipped)
    {
      float* out = st.m.data() + static_cast<std::size_t>(omp_get_thread_num()) * pixels;
#pragma omp for schedule(dynamic, 8)
      for (int gi = 0; gi < groups; ++gi) {
        const ValueEntry& e = list.entries[static_cast<std::size_t>(gi)];
        const float c = table[e.value];
        if (c * contour_magnitude_weight(list.magnitude[e.first], co) < co.threshold) {
          groups_skipped += 1;
          tail_skipped += e.last - e.first;  // counted with the tails: voxels not projected
          continue;
        }
        std::uint32_t i = e.first;
        for (; i < e.last; ++i) {
          const float intensity = c * contour_magnitude_weight(list.magnitude[i], co);
          if (intensity < co.threshold) break;
          float& v = out[t.pixel(pos[i])];
          if (intensity > v) v = intensity;
        }
        projected += i - e.first;
        tail_skipped += e.last - i;
      }
    }
    result_m.resize(pixels);
    const std::int64_t np = static_cast<std::int64_t>(pixels);
#pragma omp parallel for schedule(static) num_threads(pixel_team)
    for (std::int64_t p = 0; p < np; ++p) {
      float v = -1.0f;
      for (int c = 0; c < parts; ++c) v = std::max(v, st.m[static_cast<std::size_t>(c) * pixels + static_cast<std::size_t>(p)]);
      result_m[static_cast<std::size_t>(p)] = v;
    }
    counters_.projected = projected;
    counters_.groups_skipped = groups_skipped;
    counters_.tail_skipped = tail_skipped;
  } else {
    const std::size_t begin = std::max(floor_at, preview_at);
    counters_.skipped = floor_at;
    counters_.skipped_entries = static_cast<std::uint64_t>(entry_at(list, floor_at) - list.entries.begin());
    counters_.preview_skipped = begin - floor_at;
    if (scene.mode == Mode::kMip) {
      result_q.resize(pixels);
      splat_max(begin, n, result_q.data());
    } else if (scene.mode == Mode::kDmip) {
      // Depth-shaded MIP: the value of an entry scaled by each voxel's depth weight (the
      // templates), written where it is larger.
      const DepthTemplates depth = [&] {
        glm::dvec3 lo, hi;
        scene.domain(lo, hi);
        return DepthTemplates(st.grid, view.forward, lo, hi, st.dmip);
      }();
      st.m.assign(static_cast<std::size_t>(chunks) * pixels, -1.0f);
#pragma omp parallel for schedule(static, 1) num_threads(chunks)
      for (int c = 0; c < chunks; ++c) {
        float* buffer = st.m.data() + static_cast<std::size_t>(c) * pixels;
        const std::size_t b = cut(begin, n, chunks, c), e_end = cut(begin, n, chunks, c + 1);
        for (auto e = entry_at(list, b); e != list.entries.end() && e->first < e_end; ++e) {
          const float value = value12(e->value);
          const std::size_t hi = std::min<std::size_t>(e->last, e_end);
          for (std::size_t i = std::max<std::size_t>(e->first, b); i < hi; ++i) {
            const std::uint32_t p = pos[i];
            const float modulated = value * depth.weight(VoxelPosition::x(p), VoxelPosition::y(p), VoxelPosition::z(p));
            float& v = buffer[t.pixel(p)];
            v = std::max(v, modulated);  // branch-free: the order of arrival is random
          }
        }
      }
      result_m.resize(pixels);
      const std::int64_t np = static_cast<std::int64_t>(pixels);
#pragma omp parallel for schedule(static) num_threads(pixel_team)
      for (std::int64_t p = 0; p < np; ++p) {
        float v = -1.0f;
        for (int c = 0; c < chunks; ++c) v = std::max(v, st.m[static_cast<std::size_t>(c) * pixels + static_cast<std::size_t>(p)]);
        result_m[static_cast<std::size_t>(p)] = v;
      }
      counters_.projected = n - begin;
    } else {
      // LMIP. The voxels below the threshold first, by the plain MIP (they only count where no
      // voxel reaches it); then the ones at or above it, in ascending order, against the
      // back-clipping depth zb[] (docs/mip.md).
      const unsigned threshold = threshold12(st.lmip_threshold);
      const std::size_t at_threshold = position_of_value(list, threshold);
      const std::size_t climb_from = std::max(at_threshold, preview_at);  // the climb needs voxels below the floor too
      result_q.resize(pixels);
      splat_max(begin, std::max(begin, at_threshold), result_q.data());
      const std::uint16_t none = static_cast<std::uint16_t>(f.nw);  // beyond every rank
      const bool exact = options_.lmip_rule == LmipRule::kExact;
      // One record per pixel, so that a voxel touches one cache line: word 0 holds zb (bits
      // 0-15), the accepted value (16-31, 0xFFFF none) and, for the two rules, z (32-47); the
      // exact rule's set of projected ranks follows in `words` words.
      const std::size_t words = exact ? (static_cast<std::size_t>(f.nw) + 63) / 64 : 0, record = 1 + words;
      check_memory(static_cast<std::uint64_t>(pixels) * record * 8u, "shearwarp: the LMIP depth buffers");
      const std::uint64_t start = none | (std::uint64_t{0xFFFF} << 16) | (std::uint64_t{none} << 32);
      st.bits.assign(pixels * record, 0);
      for (std::size_t p = 0; p < pixels; ++p) st.bits[p * record] = start;
      // Row bands: every pixel belongs to one thread, which sees its voxels in list order.
      const int bands = team(n - climb_from, kChunk, threads);
      counters_.bands = bands;
      const int rows = f.height + 2;
      std::uint64_t projected = 0;
#pragma omp parallel for schedule(static, 1) num_threads(bands) reduction(+ : projected)
      for (int band = 0; band < bands; ++band) {
        const std::int32_t lo = static_cast<std::int32_t>(static_cast<std::size_t>(rows * band / bands) * f.stride());
        const std::int32_t hi = static_cast<std::int32_t>(static_cast<std::size_t>(rows * (band + 1) / bands) * f.stride());
        std::vector<std::pair<std::uint64_t*, unsigned>> entry_voxels;
        for (auto e = entry_at(list, climb_from); e != list.entries.end(); ++e) {
          const std::uint64_t q = e->value;
          entry_voxels.clear();
          for (std::size_t i = std::max<std::size_t>(e->first, climb_from); i < e->last; ++i) {
            const std::int32_t p = t.pixel(pos[i]);
            if (p < lo || p >= hi) continue;
            const unsigned r = t.ray_rank(pos[i]);
            std::uint64_t* px = st.bits.data() + static_cast<std::size_t>(p) * record;
            std::uint64_t head = px[0];
            const unsigned zb = static_cast<unsigned>(head & 0xFFFFu);
            ++projected;
            if (exact) {
              // Accepted in front of the back clip; the clip moves to the nearest voxel projected
              // before this one that lies behind it (a smaller value behind: the climb ended
              // before it). The entry's own voxels join the set after the whole entry.
              if (r < zb) head = (head & ~(std::uint64_t{0xFFFF} << 16)) | (q << 16);
              const std::uint64_t* b = px + 1;
              const unsigned from = r + 1u;
              std::size_t k = from >> 6;
              if (k < words) {
                std::uint64_t word = b[k] & (~std::uint64_t{0} << (from & 63u));
                while (word == 0 && ++k < words) word = b[k];
                if (word != 0) {
                  const unsigned next = static_cast<unsigned>(k * 64) + static_cast<unsigned>(__builtin_ctzll(word));
                  if (next < zb) head = (head & ~std::uint64_t{0xFFFF}) | next;
                }
              }
              px[0] = head;
              entry_voxels.push_back({px, r});
            } else {  // the thesis's rules as printed
              const unsigned z = static_cast<unsigned>((head >> 32) & 0xFFFFu);
              if (r < z) px[0] = z | (q << 16) | (std::uint64_t{r} << 32);
              else if (r < zb) px[0] = zb | (q << 16) | (std::uint64_t{r} << 32);
            }
          }
          for (const auto& [px, r] : entry_voxels) px[1 + (r >> 6)] |= std::uint64_t{1} << (r & 63u);
        }
      }
      for (std::size_t p = 0; p < pixels; ++p) {
        const unsigned above = static_cast<unsigned>((st.bits[p * record] >> 16) & 0xFFFFu);
        if (above != 0xFFFF) result_q[p] = static_cast<std::int16_t>(above);
      }
      counters_.projected += projected;
    }
  }
  const auto t2 = Clock::now();
  counters_.projection_ms = ms_between(t1, t2);
  if (counters_.projected > 0 && counters_.projection_ms > 0.0)
    st.voxels_per_ms = static_cast<double>(counters_.projected) / counters_.projection_ms;

  // Classification, once per pixel (docs/optical-model.md: MIP classifies the maximum).
  st.global.assign(pixels, glm::vec4(0.0f));
  base_values_.assign(pixels, -1.0f);
  if (!result_q.empty()) {
    std::array<glm::vec4, kLevels> lut;
    for (unsigned q = 0; q < kLevels; ++q) {
      const glm::vec4 c = st.tf.evaluate(value12(q));
      lut[q] = glm::vec4(glm::vec3(c) * c.a, c.a);
    }
    for (std::size_t p = 0; p < pixels; ++p)
      if (result_q[p] >= 0) {
        st.global[p] = lut[static_cast<std::size_t>(result_q[p])];
        base_values_[p] = value12(static_cast<unsigned>(result_q[p]));
      }
  } else {
    for (std::size_t p = 0; p < pixels; ++p) {
      const float v = result_m[p];
      if (!(v >= 0.0f)) continue;
      base_values_[p] = v;
      if (contours) {
        st.global[p] = glm::vec4(v);  // white at opacity v, associated
      } else {
        const glm::vec4 c = st.tf.evaluate(v);
        st.global[p] = glm::vec4(glm::vec3(c) * c.a, c.a);
      }
    }
  }
  // The base-plane rectangle the listed voxels reach: the splat offsets are monotone in w.
  BaseBox box;
  if (list.hi.x >= list.lo.x) {
    const int lw = list.lo[f.w_axis], hw = list.hi[f.w_axis];
    box.u0 = std::min(f.offset_u(lw), f.offset_u(hw)) + list.lo[f.u_axis];
    box.u1 = std::max(f.offset_u(lw), f.offset_u(hw)) + list.hi[f.u_axis];
    box.v0 = std::min(f.offset_v(lw), f.offset_v(hw)) + list.lo[f.v_axis];
    box.v1 = std::max(f.offset_v(lw), f.offset_v(hw)) + list.hi[f.v_axis];
  }
  const auto t3 = Clock::now();
  warp_base_plane(view, st.grid, f, st.global.data(), box, scene.background, image,
                  team(static_cast<std::size_t>(view.width) * view.height, kPixelGrain, threads));
  const auto t4 = Clock::now();
  stats.phases_ms.push_back({"image", ms_between(t_start, t0)});
  stats.phases_ms.push_back({"setup", ms_between(t0, t1)});
  stats.phases_ms.push_back({"project", ms_between(t1, t2)});
  stats.phases_ms.push_back({"classify", ms_between(t2, t3)});
  stats.phases_ms.push_back({"warp", ms_between(t3, t4)});
  stats.voxels += counters_.projected;
  stats.samples += counters_.projected;
  return image;
}

}  // namespace hvr::voxellist
