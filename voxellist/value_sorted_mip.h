// The value-sorted MIP family of shearwarp (000 §4.1.2-4.1.4, §4.4.1): the voxels at or above the
// transfer function's floor, sorted by their 12-bit value with a counting sort and grouped into
// entries of one value (the value stored once, a packed 32-bit position per voxel), projected in
// ascending value order onto the shear/warp base plane (nearest-neighbour splats, the
// factorisation and warp of shear_factorization.h) and warped. On top of it: entries below the
// floor skipped at no cost (windowing), a preview of the highest-valued voxels only, MIP voxel
// elimination (mip_elimination.h), LMIP with back-clipping depth buffers, depth-shaded MIP with
// depth templates, and the MIP of contours (voxels grouped by gradient code, sorted by gradient
// magnitude). docs/mip.md has the derivations and the measured figures.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <glm/glm.hpp>

#include "core/renderer.h"
#include "core/scene.h"
#include "core/transfer_function.h"
#include "voxellist/extract.h"
#include "voxellist/mip_elimination.h"
#include "voxellist/shear_factorization.h"

namespace hvr {
class JsonReader;
}

namespace hvr::voxellist {

// Which shearwarp path renders a MIP-family scene (option `mip`).
enum class MipPath {
  kAuto,         // value-sorted, unless the options need the object path (objects, clipping, series, ...)
  kValueSorted,  // this file
  kComposite,    // the object path of shear_warp.cpp (mode mip only)
  kContours,     // the MIP of contours (mode mip)
};

// LMIP's ascending-order rules (docs/mip.md): kExact keeps, per base-plane pixel, which slices'
// above-threshold voxels have been projected, so the back-clipping depth is the nearest of them
// behind a new voxel and the result is the definition's (core/scene.h LocalMip). kTwoBuffer is the
// thesis's two rules on z[] and zb[] as printed, which can lose the front part of a climb.
enum class LmipRule { kExact, kTwoBuffer };

struct ContourOptions {
  float exponent = 4.0f;       // p in (1 - |n.v|)^p
  float threshold = 0.1f;      // intensities below it are black (and skipped)
  float magnitude_lo = 0.0f;   // g(m): 0 at or below lo, 1 at or above hi, linear between, m the
  float magnitude_hi = 0.5f;   // gradient magnitude relative to the largest one of the voxels
};

struct ValueSortedOptions {
  MipPath path = MipPath::kAuto;
  bool has_window = false;       // a window replaces the transfer function: values below
  float window_center = 0.5f;    // center - width / 2 are black (transparent), above center +
  float window_width = 1.0f;     // width / 2 white, a ramp between (normalised values)
  EliminationOptions elimination{EliminationOptions::Test::kNone, 10, 0, false, 0};
  float elimination_tolerance = 0.0f;  // normalised; to 12-bit units for eliminate()
  std::int64_t preview_voxels = 0;     // > 0: project only this many of the highest-valued voxels
  double preview_ms = 0.0;             // > 0: as many as the measured rate projects in this time
  LmipRule lmip_rule = LmipRule::kExact;
  ContourOptions contours;
  bool optimize = true;          // skip the entries below the floor (false: project them, drawn black)
  int gradient_bits = 12;
  int threads = 0;
  KeepVoxel keep;                // programmatic only: drop voxels at extraction (tests)
};

// Reads this file's keys of the shearwarp "method" object into `o` (the caller finishes `r`).
void read_value_sorted_options(JsonReader& r, ValueSortedOptions& o);

// A RenderListEntry of the value-sorted list: voxels [first, last) of `positions` share `value`.
struct ValueEntry {
  std::uint16_t value = 0;  // 12-bit value, or the gradient code for the contour list
  std::uint32_t first = 0, last = 0;
};

// Voxel coordinates packed into 32 bits: x in bits 0-10, y in 11-21, z in 22-31.
struct VoxelPosition {
  static constexpr std::uint32_t pack(unsigned x, unsigned y, unsigned z) { return x | (y << 11) | (z << 22); }
  static constexpr unsigned x(std::uint32_t p) { return p & 0x7FFu; }
  static constexpr unsigned y(std::uint32_t p) { return (p >> 11) & 0x7FFu; }
  static constexpr unsigned z(std::uint32_t p) { return p >> 22; }
  static constexpr glm::ivec3 kLimit{2048, 2048, 1024};
};

struct ValueSortedList {
  std::vector<ValueEntry> entries;       // ascending value
  std::vector<std::uint32_t> positions;  // VoxelPosition words, entry by entry
  std::vector<std::uint16_t> magnitude;  // contour list only: the relative gradient magnitude, 16-bit
  glm::ivec3 lo{0}, hi{-1};              // the voxels' bounding box (grid coordinates)
  bool built = false;
};

// The 12-bit value of a normalised 16-bit value: the composite path's quantisation.
constexpr unsigned quantise12(std::uint16_t v) { return (v * 4095u + 32767u) / 65535u; }
// The normalised value of a 12-bit value, as the transfer function look-up table takes it.
inline float value12(unsigned q) { return static_cast<float>(q) / 4095.0f; }

// DMIP's depth templates (000 §4.1.4): the depth fraction of a voxel along the view direction,
// 0 at the near side of the domain's bounding sphere and 1 at its far side, as a sum of three
// per-axis tables; the weight is linear in it, `front` to `back` (core/scene.h DepthShadedMip).
struct DepthTemplates {
  std::array<std::vector<float>, 3> fraction;
  float front = 1.0f, back = 0.25f;
  DepthTemplates() = default;
  DepthTemplates(const Grid& grid, const glm::dvec3& forward, const glm::dvec3& domain_lo, const glm::dvec3& domain_hi,
                 const DepthShadedMip& dmip);
  float weight(unsigned x, unsigned y, unsigned z) const {
    const float f = std::min(std::max(fraction[0][x] + fraction[1][y] + fraction[2][z], 0.0f), 1.0f);
    return front + (back - front) * f;
  }
};

// The MIP of contours: the intensity of a voxel, g(m) (1 - |n.v|)^p from its gradient code's
// per-view table entry and its 16-bit relative magnitude.
inline float contour_magnitude_weight(std::uint16_t m16, const ContourOptions& o) {
  const float m = static_cast<float>(m16) / 65535.0f;
  if (!(o.magnitude_hi > o.magnitude_lo)) return m >= o.magnitude_hi ? 1.0f : 0.0f;
  const float g = (m - o.magnitude_lo) / (o.magnitude_hi - o.magnitude_lo);
  return g < 0.0f ? 0.0f : g > 1.0f ? 1.0f : g;
}
// The 16-bit relative magnitude the contour list stores.
inline std::uint16_t quantise_magnitude(float magnitude, float largest) {
  const float r = largest > 0.0f ? magnitude / largest : 0.0f;
  return static_cast<std::uint16_t>(std::lround(std::clamp(r, 0.0f, 1.0f) * 65535.0f));
}
// (1 - |n.v|)^p per gradient code (code 0, the zero gradient, draws nothing).
std::vector<float> contour_table(const GradientCodec& codec, const glm::vec3& to_viewer, float exponent);

struct ValueSortedCounters {
  int extractions = 0;            // grid scans (prepare, and a floor lowered below the stored one)
  int sorts = 0;                  // counting sorts: the list, each view set's list
  std::uint64_t stored = 0;       // voxels in the sorted list (after the direction-independent test)
  std::uint64_t candidates = 0;   // voxels at or above the stored floor, before elimination
  double extraction_s = 0.0, elimination_s = 0.0, sort_ms = 0.0;
  // The last frame:
  int view_set = -1;                      // with view sets
  std::uint64_t list_voxels = 0;          // in the list the frame used
  std::uint64_t projected = 0;            // voxels splatted
  std::uint64_t skipped = 0;              // voxels in entries skipped below the floor
  std::uint64_t skipped_entries = 0;
  std::uint64_t preview_skipped = 0;      // voxels left out by the preview budget
  std::uint64_t groups_skipped = 0, tail_skipped = 0;  // contours: whole groups, and group tails
  double projection_ms = 0.0;
  int chunks = 1, bands = 1;              // how the projection was shared out (value chunks, LMIP row bands)
};

class ValueSortedMip {
 public:
  explicit ValueSortedMip(const ValueSortedOptions& options);
  ~ValueSortedMip();
  // Extraction, elimination and the sort. The scene must outlive the renderer.
  void prepare(const Scene& scene);
  Image render(const View& view, FrameStats& stats);
  std::vector<std::pair<std::string, double>> prepare_stats() const;

  // Interaction. None re-sorts; one that lowers the floor below the stored voxels' (a transfer
  // function or window showing lower values, an LMIP threshold below them) extracts again before
  // the next frame.
  void set_transfer_function(const TransferFunction& tf);
  void set_window(float center, float width);
  void set_lmip_threshold(float threshold);
  void set_dmip_weights(float front, float back);
  void set_contours(const ContourOptions& contours);
  void set_preview(std::int64_t voxels, double ms);

  const ValueSortedCounters& counters() const { return counters_; }
  // Test hooks: the last frame's factorisation and, per padded base-plane pixel, the ray's value
  // before classification (normalised; DMIP: modulated; contours: the intensity), -1 where no
  // voxel was projected.
  const ShearFactorization& factorization() const { return factorization_; }
  const std::vector<float>& base_values() const { return base_values_; }
  // The sorted list the last frame used.
  const ValueSortedList& list() const;
  // What prepare and the frames built: the sorted lists, the view-set mask and the frame buffers.
  std::uint64_t memory_bytes() const;

 private:
  struct State;
  void build();                                  // extraction, elimination, the sort
  const ValueSortedList& view_set_list(int set);  // a distinct view set's list, built on first use
  std::unique_ptr<State> state_;
  ValueSortedOptions options_;
  ValueSortedCounters counters_;
  ShearFactorization factorization_;
  std::vector<float> base_values_;
};

}  // namespace hvr::voxellist
