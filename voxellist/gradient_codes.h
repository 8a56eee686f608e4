// Quantised gradient directions (000 §4.3, §4.4): the index into the shading look-up tables.
// 12 bits: an octahedral map on a 64 x 64 grid (even spread over the sphere, one entry per code);
// 14 bits: the thesis's polar code, 7 bits of inclination and 7 of azimuth. Code 0 is reserved in
// both for a zero gradient, which the shading tables light by the optical model's rule (the
// normal faces the viewer). docs/shearwarp.md measures the shading error of each.
#pragma once

#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

namespace hvr::voxellist {

class GradientCodec {
 public:
  explicit GradientCodec(int bits = 12);  // 12 or 14; throws std::invalid_argument otherwise
  int bits() const { return bits_; }
  int size() const { return 1 << bits_; }
  // The code of a gradient: kZero for |g| <= 1e-12 (the optical model's zero-gradient threshold).
  std::uint16_t encode(const glm::vec3& gradient) const;
  // The unit direction a code stands for (the "gradient dictionary"; kZero gives (0, 0, 0)).
  const glm::vec3& direction(std::uint16_t code) const { return dictionary_[code]; }
  static constexpr std::uint16_t kZero = 0;

 private:
  std::uint16_t encode_raw(const glm::vec3& unit) const;
  int bits_;
  int side_;  // 64 (octahedral) or 128 (polar, per angle)
  std::vector<glm::vec3> dictionary_;
};

}  // namespace hvr::voxellist
