// Image helpers.
#include "core/image.h"

#include <cmath>

namespace hvr {

std::size_t Image::non_finite_count() const {
  std::size_t n = 0;
  for (const auto& p : pixels_)
    if (!std::isfinite(p.r) || !std::isfinite(p.g) || !std::isfinite(p.b) || !std::isfinite(p.a)) ++n;
  return n;
}

}  // namespace hvr
