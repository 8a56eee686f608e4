#include "voxellist/gradient_codes.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace hvr::voxellist {

namespace {

// Octahedral map: the unit sphere folded onto the square [-1, 1]^2.
glm::vec2 octahedral(const glm::vec3& n) {
  const float l1 = std::abs(n.x) + std::abs(n.y) + std::abs(n.z);
  glm::vec2 p(n.x / l1, n.y / l1);
  if (n.z < 0.0f) {
    const glm::vec2 folded((1.0f - std::abs(p.y)) * (p.x >= 0.0f ? 1.0f : -1.0f),
                           (1.0f - std::abs(p.x)) * (p.y >= 0.0f ? 1.0f : -1.0f));
    p = folded;
  }
  return p;
}

glm::vec3 unfold(glm::vec2 p) {
  glm::vec3 n(p.x, p.y, 1.0f - std::abs(p.x) - std::abs(p.y));
  if (n.z < 0.0f) {
    const float x = (1.0f - std::abs(n.y)) * (n.x >= 0.0f ? 1.0f : -1.0f);
    const float y = (1.0f - std::abs(n.x)) * (n.y >= 0.0f ? 1.0f : -1.0f);
    n.x = x;
    n.y = y;
  }
  return glm::normalize(n);
}

constexpr double kPi = std::numbers::pi;

}  // namespace

GradientCodec::GradientCodec(int bits) : bits_(bits) {
  if (bits != 12 && bits != 14) throw std::invalid_argument("gradient codes have 12 or 14 bits");
  side_ = bits == 12 ? 64 : 128;
  dictionary_.assign(static_cast<std::size_t>(size()), glm::vec3(0.0f));
  for (int b = 0; b < side_; ++b)
    for (int a = 0; a < side_; ++a) {
      const int code = b * side_ + a;
      if (code == kZero) continue;
      if (bits_ == 12) {
        const float side = static_cast<float>(side_);
        dictionary_[code] = unfold({(static_cast<float>(a) + 0.5f) / side * 2.0f - 1.0f, (static_cast<float>(b) + 0.5f) / side * 2.0f - 1.0f});
      } else {
        const double theta = (b + 0.5) / side_ * kPi, phi = (a + 0.5) / side_ * 2.0 * kPi;
        dictionary_[code] = glm::vec3(glm::dvec3(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                                                 std::cos(theta)));
      }
    }
}

std::uint16_t GradientCodec::encode_raw(const glm::vec3& n) const {
  int a = 0, b = 0;
  if (bits_ == 12) {
    const glm::vec2 p = octahedral(n);
    a = static_cast<int>((p.x + 1.0f) * 0.5f * static_cast<float>(side_));
    b = static_cast<int>((p.y + 1.0f) * 0.5f * static_cast<float>(side_));
  } else {
    const double theta = std::acos(std::clamp(static_cast<double>(n.z), -1.0, 1.0));
    double phi = std::atan2(static_cast<double>(n.y), static_cast<double>(n.x));
    if (phi < 0.0) phi += 2.0 * kPi;
    a = static_cast<int>(phi / (2.0 * kPi) * side_);
    b = static_cast<int>(theta / kPi * side_);
  }
  a = std::clamp(a, 0, side_ - 1);
  b = std::clamp(b, 0, side_ - 1);
  return static_cast<std::uint16_t>(b * side_ + a);
}

std::uint16_t GradientCodec::encode(const glm::vec3& g) const {
  const float len = glm::length(g);
  if (!(len > 1e-12f)) return kZero;
  const glm::vec3 n = g / len;
  std::uint16_t code = encode_raw(n);
  if (code != kZero) return code;
  // The cell of code 0 is lent to the zero gradient: its directions take the best neighbour.
  float best = -2.0f;
  for (const int c : {1, side_, side_ + 1}) {
    const float d = glm::dot(dictionary_[c], n);
    if (d > best) best = d, code = static_cast<std::uint16_t>(c);
  }
  return code;
}

}  // namespace hvr::voxellist
