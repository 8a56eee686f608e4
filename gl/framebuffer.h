// Offscreen render targets with a chosen accumulation precision, read back into core's Image.
#pragma once

#include <optional>
#include <string_view>
#include <vector>

#include "core/image.h"
#include "gl/objects.h"

namespace hvr::gl {

enum class Precision { kRgba8, kRgba16f, kRgba32f };
// The depth/stencil attachment: 24-bit fixed point or 32-bit float depth, both with 8-bit stencil.
enum class DepthFormat { kDepth24, kDepth32f };
Precision parse_precision(std::string_view text, std::string_view what);
std::string_view to_string(Precision p);

class OffscreenTarget {
 public:
  // Colour + depth/stencil.
  OffscreenTarget(int width, int height, Precision precision, DepthFormat depth = DepthFormat::kDepth24);
  void bind() const;  // binds the framebuffer and sets the viewport
  // Reads the colour attachment; GL's bottom-left origin becomes the Image's top row 0.
  Image read() const;
  // Reads the window-space depth in [0, 1], row 0 at the top like read().
  std::vector<float> read_depth() const;
  int width() const { return width_; }
  int height() const { return height_; }
  Precision precision() const { return precision_; }
  DepthFormat depth_format() const { return depth_; }

 private:
  int width_, height_;
  Precision precision_;
  DepthFormat depth_;
  Framebuffer framebuffer_;
  Texture color_;
  Renderbuffer depth_stencil_;
};

// Attaches a 2D colour texture and a 2D depth/stencil texture to `f` (left bound as GL_FRAMEBUFFER),
// draws into the colour one, and throws GlError naming `who` when the framebuffer is incomplete.
void attach_color_and_depth_stencil(const Framebuffer& f, const Texture& color, const Texture& depth_stencil,
                                    std::string_view who);

// The target a renderer draws into, kept across frames and made anew only when the size or the
// precision changes.
class TargetCache {
 public:
  OffscreenTarget& get(int width, int height, Precision precision, DepthFormat depth = DepthFormat::kDepth24) {
    if (!target_ || target_->width() != width || target_->height() != height || target_->precision() != precision ||
        target_->depth_format() != depth)
      target_.emplace(width, height, precision, depth);
    return *target_;
  }

 private:
  std::optional<OffscreenTarget> target_;
};

}  // namespace hvr::gl
