// An RGBA float image: linear colour, associated (premultiplied) alpha, row 0 at the top.
#pragma once

#include <vector>

#include <glm/glm.hpp>

namespace hvr {

class Image {
 public:
  Image() = default;
  Image(int width, int height, glm::vec4 fill = glm::vec4(0.0f))
      : width_(width), height_(height), pixels_(static_cast<std::size_t>(width) * height, fill) {}

  int width() const { return width_; }
  int height() const { return height_; }
  glm::vec4& at(int x, int y) { return pixels_[static_cast<std::size_t>(y) * width_ + x]; }
  const glm::vec4& at(int x, int y) const { return pixels_[static_cast<std::size_t>(y) * width_ + x]; }
  std::vector<glm::vec4>& pixels() { return pixels_; }
  const std::vector<glm::vec4>& pixels() const { return pixels_; }

  // Number of pixels with a NaN or Inf in any channel (must be 0 for every renderer).
  std::size_t non_finite_count() const;

 private:
  int width_ = 0, height_ = 0;
  std::vector<glm::vec4> pixels_;
};

}  // namespace hvr
