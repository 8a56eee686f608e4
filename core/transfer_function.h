// Piecewise-linear transfer function over the normalised scalar s in [0, 1].
// Colour is straight (not premultiplied) linear RGB; alpha is the opacity of a segment one
// reference length long (docs/optical-model.md).
#pragma once

#include <string_view>
#include <vector>

#include <glm/glm.hpp>

namespace hvr {

struct TfPoint {
  double s = 0.0;
  glm::dvec4 rgba{0.0};
};

class TransferFunction {
 public:
  TransferFunction();  // the default: a grey ramp, transparent at 0, opacity 0.5 at 1
  // Points sorted by s (equal s allowed: a step), s, r, g, b, a each in [0, 1], at least one
  // point. Throws InputError naming `what`.
  explicit TransferFunction(std::vector<TfPoint> points, std::string_view what = "transfer_function.points");

  const std::vector<TfPoint>& points() const { return points_; }

  // Straight rgb and per-reference-length alpha at s; s outside [0, 1] classifies as the ends.
  // Exact evaluation of the piecewise-linear function (no table), O(1) through a bucket index.
  glm::vec4 evaluate(float s) const;
  // Sampled table of `size` entries over [0, 1] (entry i at s = i / (size - 1)).
  std::vector<glm::vec4> lut(int size) const;
  // Largest alpha over [s0, s1]; used by empty-space skipping (exact for a piecewise-linear TF).
  float max_alpha(float s0, float s1) const;

 private:
  void build_index();
  std::vector<TfPoint> points_;
  std::vector<glm::vec4> rgba_f_;        // points_ as floats
  std::vector<float> s_f_;
  std::vector<int> bucket_first_;        // first segment that may contain a bucket's s
  static constexpr int kBuckets = 256;
};

// Opacity correction: the associated colour of a segment of length `length_over_reference`
// reference lengths with straight colour rgb and per-reference opacity a:
// alpha' = 1 - (1 - a)^(d / ref), colour rgb * alpha'.
glm::vec4 associated_segment(const glm::vec4& straight, float length_over_reference);

}  // namespace hvr
