// Voxel elimination for MIP (000 §4.1.1): which voxels can never be a ray's maximum, either for
// any viewing direction (the 26-neighbour fast test, the recursive ray-bundle test) or for the
// directions of one of 24 view-sets (the shadowed-voxel and leading-voxel sweeps).
//
// The ray model is the shear/warp renderer's: with nearest-neighbour splats onto the base plane,
// a pixel's ray meets one voxel per slice of the principal axis w, and from one slice to the next
// its (u, v) index moves by 0 or by sign(s_u), sign(s_v) (|s_u|, |s_v| <= 1). A view-set fixes the
// axis, the direction along it and the two shear signs, so every ray of every view in it walks
// the same kind of staircase; that is what makes the elimination exact for the whole set.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "core/camera.h"

namespace hvr::voxellist {

// The view-set of a viewing direction `forward` (world space, the grid's axes):
// 8 * w + 4 * (d_w < 0) + 2 * (s_u < 0) + (s_v < 0), with w the axis of the largest |d|, (u, v)
// copy_axes(w), and s_u = -d_u / d_w, s_v = -d_v / d_w — the shear/warp renderer's own choice
// (the same ties). Sets s and s ^ 4 see the same rays backwards: the same MIP, 12 distinct sets.
int view_set(const glm::dvec3& forward);

struct EliminationOptions {
  enum class Test { kNone, kFast, kFull };
  Test test = Test::kFull;     // direction-independent test
  int distance = 10;           // kFull: how far (voxels) ray bundles are tracked, 1..30
  // A voxel is compared as this much lower (value units of `values`). It is spent once: by the
  // direction-independent test when one runs (the sweeps then start exact from its result), else
  // by the shadowed-voxel sweep; so every kept set changes an image by at most this much.
  std::uint16_t tolerance = 0;
  bool view_sets = false;      // also the 24 direction-dependent sets (the two sweeps)
  // The thesis's replacement: a removed voxel blocks later (higher-valued) tests with the lowest
  // key that hid it instead of its own (sound: docs/mip-elimination.md). Off by default: it
  // removed at most 0.05 percentage points more on the phantoms, and it orders the test by value buckets, which
  // costs parallelism (docs, Table 4.1).
  bool replace_removed = false;
  int threads = 0;             // 0: all hardware threads; the result does not depend on it
};

struct EliminationResult {
  glm::ivec3 dims{0};
  // Per voxel (x fastest): kept by the direction-independent test (1) or removed (0).
  std::vector<std::uint8_t> kept;
  // With view_sets: per voxel, bit s set when the voxel is kept for view-set s (a subset of
  // `kept`); empty otherwise.
  std::vector<std::uint32_t> kept_for_set;
  std::size_t candidates = 0;                 // voxels at or above `floor`
  std::size_t kept_independent = 0;
  std::array<std::size_t, 24> kept_per_set{};
  double independent_seconds = 0.0, view_set_seconds = 0.0;
};

// `values`: the volume's voxels (x fastest) on the extraction grid, a non-decreasing 16-bit mapping
// of the scalar at least as fine as what the renderer compares (the extraction's 16-bit value is;
// if values[a] >= values[b], the renderer must not see b above a). Voxels below `floor` are never
// candidates (they map to black; they are neither kept nor counted); lower than every candidate,
// they can hide none. The renderer must draw exactly the voxels at or above `floor`: a voxel it
// skips may be the one that stood in for a removed voxel of equal value. With tolerance 0 no kept set changes any MIP image of its views; with
// tolerance t the ray maxima drop by at most t. InputError on a size mismatch or a bad option.
EliminationResult eliminate(const std::vector<std::uint16_t>& values, glm::ivec3 dims, std::uint16_t floor,
                            const EliminationOptions& options);

}  // namespace hvr::voxellist
