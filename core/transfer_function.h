// Piecewise-linear transfer function over the normalised scalar s in [0, 1].
// Colour is straight (not premultiplied) linear RGB; alpha is the opacity of a segment one
// reference length long (docs/optical-model.md).
#pragma once

#include <cmath>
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
  glm::vec4 evaluate(float s) const {
    // Fast path: the bucket of s lies inside one segment, evaluated as base + slope * (s - s0).
    if (s > s_f_.front() && s < s_f_.back()) {
      const int seg = bucket_segment_[static_cast<int>(s * kBuckets)];
      if (seg >= 0) return base_[seg] + slope_[seg] * (s - s_f_[seg]);
    }
    return evaluate_slow(s);
  }
  // Sampled table of `size` entries over [0, 1] (entry i at s = i / (size - 1)).
  std::vector<glm::vec4> lut(int size) const;
  // Largest alpha over [s0, s1]; used by empty-space skipping (exact for a piecewise-linear TF).
  float max_alpha(float s0, float s1) const;

 private:
  void build_index();
  glm::vec4 evaluate_slow(float s) const;
  std::vector<TfPoint> points_;
  std::vector<glm::vec4> rgba_f_;        // points_ as floats
  std::vector<float> s_f_;
  std::vector<int> bucket_first_;        // first segment that may contain a bucket's s
  std::vector<int> bucket_segment_;      // the one segment covering a whole bucket, or -1
  std::vector<glm::vec4> base_, slope_;  // per segment: value at its start, derivative in s
  static constexpr int kBuckets = 4096;
};

// Opacity correction: the associated colour of a segment of length `length_over_reference`
// reference lengths with straight colour rgb and per-reference opacity a:
// alpha' = 1 - (1 - a)^(d / ref), colour rgb * alpha'.
glm::vec4 associated_segment(const glm::vec4& straight, float length_over_reference);

// alpha' = 1 - (1 - a)^k for one fixed k = d / reference, tabulated: linear interpolation in a
// over 8192 intervals on [0, kExactAbove], exact above it, where the curve bends sharply.
// Interpolation error <= h^2/8 max|f''| < 5e-6 for every k in [0.001, 16] (the steps allowed),
// i.e. 0.001 LSB; the table exists because exact pow per sample was 40% of a frame.
class OpacityCorrection {
 public:
  explicit OpacityCorrection(float length_over_reference = 1.0f);
  float length_over_reference() const { return k_; }
  float alpha(float a) const {
    if (!(a > 0.0f)) return 0.0f;
    if (a >= kExactAbove) return a >= 1.0f ? 1.0f : -std::expm1(k_ * std::log1p(-a));
    const float x = a * scale_;
    const int i = static_cast<int>(x);
    const float w = x - static_cast<float>(i);
    return table_[i] + (table_[i + 1] - table_[i]) * w;
  }
  // Associated colour of a segment with straight colour rgb and per-reference opacity a.
  glm::vec4 segment(const glm::vec4& straight) const {
    const float corrected = alpha(straight.a);
    return glm::vec4(glm::vec3(straight) * corrected, corrected);
  }
  static constexpr float kExactAbove = 0.995f;

 private:
  float k_;
  float scale_;
  std::vector<float> table_;
};

}  // namespace hvr
