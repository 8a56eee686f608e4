// Extraction (000 §3.1, §4.3.1; 001 §3): one scan of the volume keeps the voxels that may
// contribute, object by object, and stores them as RenderLists (three axis copies each).
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/volume.h"
#include "voxellist/gradient_codes.h"
#include "voxellist/render_list.h"

namespace hvr::voxellist {

enum class Criterion {
  kIso,       // value >= iso with at least one 26-neighbour below it: a 6-connected voxel surface
  kAll,       // every voxel of the object
  kGradient,  // voxels of the object whose gradient magnitude is at least the threshold
};

// Which voxels make up an object (a label set, a normalised value range, or both), and which of
// them are kept. A voxel belongs to the first object whose membership it meets.
struct ObjectRule {
  std::vector<int> labels;     // empty: any label
  bool has_range = false;
  float range_lo = 0.0f, range_hi = 1.0f;  // normalised, inclusive
  Criterion criterion = Criterion::kAll;
  float iso = 0.5f;                 // kIso, normalised
  float gradient_threshold = 0.0f;  // kGradient, normalised units per world length
};

// The isotropic grid voxels are extracted on: the volume's own grid when its spacing is
// isotropic, else the box resampled at the smallest spacing (on the fly, 000 §3.3).
struct Grid {
  glm::ivec3 dims{0};
  double spacing = 1.0;
  glm::dvec3 origin{0.0};
  bool resampled = false;
};

struct ExtractedObject {
  std::array<RenderList, 3> copies;
  std::size_t voxels = 0;
  float max_magnitude = 0.0f;  // for the 4-bit gradient-magnitude channel's scale
  // Iso objects: whether the direction-cluster bits may be used. Not when the object's inside
  // reaches a face of the volume (a ray entering there meets no drawn surface voxel, so the
  // "an opaque voxel of the object came first" argument fails), nor when `keep` filtered voxels.
  bool cluster_culling = false;
};

struct Extraction {
  Grid grid;
  std::vector<ExtractedObject> objects;
  double seconds = 0.0;
  std::size_t scanned = 0;  // grid voxels looked at
};

// A world-space filter on extracted voxels (tests: clipping by reorder against re-extraction).
using KeepVoxel = std::function<bool(const glm::dvec3& world)>;

// `labels` may be null (then rules with labels match nothing and are an error the caller reports).
// InputError when the lists would exceed the memory budget.
Extraction extract(const Volume& volume, const Volume* labels, const ValueWindow& window,
                   const std::vector<ObjectRule>& rules, const GradientCodec& codec, int threads,
                   const KeepVoxel& keep = {});

// The isotropic grid extract() uses for a volume.
Grid extraction_grid(const Volume& volume);

// The entries of one copy whose voxels lie bucketed by (slice, tile) in scan order: `start` holds
// nw * tiles_v * tiles_u + 1 bucket starts into list.words; one entry per non-empty tile, its
// u/v bounds from the voxels' in-tile positions (extract and the .hvrl reader share it).
void append_tile_entries(RenderList& list, const std::vector<std::uint32_t>& start, int nw, int tiles_u, int tiles_v,
                         std::uint16_t object);

}  // namespace hvr::voxellist
