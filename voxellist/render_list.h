// The RenderList (000 §3.2, 001 §3.1): an object's extracted voxels, one copy per principal axis,
// grouped into RenderListEntries of one slice (and one 256 x 256 tile of it) each, over a packed
// array of 32-bit renderable voxels with the attribute arrays beside it.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace hvr::voxellist {

// A renderable voxel: 8-bit in-tile coordinates u (bits 0-7) and v (bits 8-15), then the
// attributes the object's LUT mode reads: a 12-bit main channel (bits 16-27) and a 4-bit second
// channel (bits 28-31), or one 14-bit gradient code (bits 16-29) with 14-bit codes. The low 16 bits
// are v * 256 + u, so a block sorted by them is sorted by row: a band of base-plane rows is a
// contiguous range of it.
struct Packed {
  static constexpr std::uint32_t word(unsigned u, unsigned v, unsigned main, unsigned second) {
    return u | (v << 8) | (main << 16) | (second << 28);
  }
  static constexpr unsigned u(std::uint32_t w) { return w & 0xFFu; }
  static constexpr unsigned v(std::uint32_t w) { return (w >> 8) & 0xFFu; }
  static constexpr unsigned position(std::uint32_t w) { return w & 0xFFFFu; }
  static constexpr unsigned main12(std::uint32_t w) { return (w >> 16) & 0xFFFu; }
  static constexpr unsigned second4(std::uint32_t w) { return w >> 28; }
  static constexpr unsigned code14(std::uint32_t w) { return (w >> 16) & 0x3FFFu; }
};
inline constexpr int kTile = 256;  // in-slice extent one entry covers (the 8-bit coordinates)

// One slice (and tile) of one object. Voxels [first, last_in_slice) of the copy's arrays belong to
// it, in four blocks (001 Fig. 3): [first, last) rendered with the object's properties,
// [last, first_clipped) not contributing under them, [first_clipped, last_clipped) rendered with
// the clipped properties, [last_clipped, last_in_slice) not contributing under those. Each block
// keeps the extraction order (row, then column). The per-entry state of 001 (object opacity, LUT
// set, render mode, for clipped and non-clipped voxels) is the object's, named by `object`.
struct RenderListEntry {
  int slice = 0;                     // the coordinate along the copy's axis
  std::uint16_t offset_u = 0, offset_v = 0;  // the tile's origin: the coordinates' high bits
  std::uint32_t first = 0, last = 0, first_clipped = 0, last_clipped = 0, last_in_slice = 0;
  std::uint16_t object = 0;
  std::uint8_t u_min = 255, u_max = 0, v_min = 255, v_max = 0;  // the voxels' in-tile bounds
};

// The voxel arrays of one axis copy, reordered together.
struct Attributes {
  std::vector<std::uint16_t> value;     // normalised scalar, 16-bit (value / 65535)
  std::vector<std::uint16_t> gradient;  // GradientCodec code
  std::vector<float> magnitude;         // gradient magnitude, normalised units per world length
  // Iso-surface voxels: bit 4 * (ray travels -w) + 2 * (s_u < 0) + (s_v < 0) set when the voxel
  // is hidden from every view of that direction cluster (000 §3.1 classifies by viewing-direction
  // cluster): the voxels of the slice in front of it that can share its base-plane pixel (a 2 x 2
  // block, given the signs of the per-slice shear) are all inside the surface, so the ray met an
  // opaque voxel of the object before it.
  std::vector<std::uint8_t> hidden;
};

struct RenderList {
  int axis = 2;           // w: the principal axis this copy serves
  int u_axis = 0, v_axis = 1;
  std::vector<RenderListEntry> entries;  // sorted by slice
  std::vector<std::uint32_t> words;      // the renderable voxels
  Attributes attributes;
  std::size_t size() const { return words.size(); }

  // Room for `count` voxels in the words and every attribute.
  void resize(std::size_t count) {
    words.resize(count);
    attributes.value.resize(count);
    attributes.gradient.resize(count);
    attributes.magnitude.resize(count);
    attributes.hidden.resize(count);
  }
  // Voxel `at`: its in-tile position (u, v), the 12-bit value in the word and, in the second
  // channel, nothing until a mode fills it (shear_warp.cpp rebuilds it per mode); its attributes,
  // and of `hidden` (copy a's bits at 8a) this copy's byte.
  void store(std::uint32_t at, unsigned u, unsigned v, std::uint16_t value, std::uint16_t gradient, float magnitude,
             std::uint32_t hidden) {
    words[at] = Packed::word(u % kTile, v % kTile, (value * 4095u + 32767u) / 65535u, 0);
    attributes.value[at] = value;
    attributes.gradient[at] = gradient;
    attributes.magnitude[at] = magnitude;
    attributes.hidden[at] = static_cast<std::uint8_t>(hidden >> (8 * axis));
  }
};

// Copy axis a: w = a, and (u, v) the other two axes in increasing order, so that scanning the
// volume z, y, x and bucketing by w leaves every bucket sorted by (v, u).
constexpr std::array<int, 3> copy_axes(int axis) {
  return axis == 0 ? std::array<int, 3>{1, 2, 0} : axis == 1 ? std::array<int, 3>{0, 2, 1} : std::array<int, 3>{0, 1, 2};
}

}  // namespace hvr::voxellist
