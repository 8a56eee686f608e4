// Transfer function evaluation and opacity correction.
#include "core/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "core/errors.h"

namespace hvr {

TransferFunction::TransferFunction()
    : TransferFunction({{0.0, {1.0, 1.0, 1.0, 0.0}}, {1.0, {1.0, 1.0, 1.0, 0.5}}}) {}

TransferFunction::TransferFunction(std::vector<TfPoint> points, std::string_view what)
    : points_(std::move(points)) {
  if (points_.empty()) throw InputError(std::string(what) + ": needs at least one point");
  const char* names[] = {"s", "r", "g", "b", "a"};
  for (std::size_t i = 0; i < points_.size(); ++i) {
    const double v[5] = {points_[i].s, points_[i].rgba.r, points_[i].rgba.g, points_[i].rgba.b,
                         points_[i].rgba.a};
    for (int c = 0; c < 5; ++c) {
      if (!std::isfinite(v[c]) || v[c] < 0.0 || v[c] > 1.0) {
        std::ostringstream out;
        out << what << "[" << i << "]: " << names[c] << " " << v[c] << " is outside [0, 1]";
        throw InputError(out.str());
      }
    }
    if (i > 0 && points_[i].s < points_[i - 1].s) {
      std::ostringstream out;
      out << what << "[" << i << "]: s " << points_[i].s << " is less than the previous point's "
          << points_[i - 1].s << " (points must be sorted by s)";
      throw InputError(out.str());
    }
  }
  build_index();
}

void TransferFunction::build_index() {
  s_f_.clear();
  rgba_f_.clear();
  for (const auto& p : points_) {
    s_f_.push_back(static_cast<float>(p.s));
    rgba_f_.push_back(glm::vec4(p.rgba));
  }
  bucket_first_.assign(kBuckets + 1, 0);
  // Segment k spans [s_f_[k], s_f_[k+1]]; for bucket b the first segment whose end is >= the
  // bucket's start.
  const int n = static_cast<int>(s_f_.size());
  for (int b = 0; b <= kBuckets; ++b) {
    const float s = static_cast<float>(b) / kBuckets;
    int k = 0;
    while (k + 1 < n - 1 && s_f_[k + 1] < s) ++k;
    bucket_first_[b] = k;
  }
  // Buckets wholly inside one segment (of positive width) evaluate without a search.
  base_.assign(std::max(n - 1, 1), glm::vec4(0.0f));
  slope_.assign(base_.size(), glm::vec4(0.0f));
  for (int k = 0; k + 1 < n; ++k) {
    base_[k] = rgba_f_[k];
    if (s_f_[k + 1] > s_f_[k]) slope_[k] = (rgba_f_[k + 1] - rgba_f_[k]) / (s_f_[k + 1] - s_f_[k]);
  }
  bucket_segment_.assign(kBuckets + 1, -1);
  for (int b = 0; b < kBuckets; ++b) {
    const float lo = static_cast<float>(b) / kBuckets, hi = static_cast<float>(b + 1) / kBuckets;
    for (int k = 0; k + 1 < n; ++k)
      if (s_f_[k] < lo && s_f_[k + 1] > hi) bucket_segment_[b] = k;
  }
}

glm::vec4 TransferFunction::evaluate_slow(float s) const {
  const int n = static_cast<int>(s_f_.size());
  if (!(s > s_f_.front())) return rgba_f_.front();  // also catches NaN
  if (s >= s_f_.back()) return rgba_f_.back();
  const int bucket = std::min(kBuckets, static_cast<int>(s * kBuckets));
  int k = bucket_first_[bucket];
  while (k + 1 < n - 1 && s_f_[k + 1] < s) ++k;
  // Right-continuous at a step (two points with the same s): take the later one.
  while (k + 1 < n - 1 && s_f_[k + 1] <= s && s_f_[k + 2] == s_f_[k + 1]) ++k;
  const float s0 = s_f_[k], s1 = s_f_[k + 1];
  if (s1 <= s0) return rgba_f_[k + 1];
  const float w = (s - s0) / (s1 - s0);
  return rgba_f_[k] + (rgba_f_[k + 1] - rgba_f_[k]) * w;
}

std::vector<glm::vec4> TransferFunction::lut(int size) const {
  HVR_CHECK(size >= 2);
  std::vector<glm::vec4> out(size);
  for (int i = 0; i < size; ++i) out[i] = evaluate(static_cast<float>(i) / static_cast<float>(size - 1));
  return out;
}

float TransferFunction::max_alpha(float s0, float s1) const {
  if (s1 < s0) std::swap(s0, s1);
  float m = std::max(evaluate(s0).a, evaluate(s1).a);
  for (std::size_t i = 0; i < s_f_.size(); ++i)
    if (s_f_[i] >= s0 && s_f_[i] <= s1) m = std::max(m, rgba_f_[i].a);
  return m;
}

glm::vec4 associated_segment(const glm::vec4& straight, float length_over_reference) {
  const float a = straight.a;
  if (a <= 0.0f) return glm::vec4(0.0f);
  const float corrected =
      a >= 1.0f ? 1.0f : -std::expm1(length_over_reference * std::log1p(-a));
  return glm::vec4(glm::vec3(straight) * corrected, corrected);
}

OpacityCorrection::OpacityCorrection(float length_over_reference) : k_(length_over_reference) {
  constexpr int kIntervals = 8192;
  scale_ = kIntervals / kExactAbove;
  table_.resize(kIntervals + 2);
  for (int i = 0; i <= kIntervals + 1; ++i) {
    const double a = std::min(1.0, static_cast<double>(i) / scale_);
    table_[i] = a >= 1.0 ? 1.0f : static_cast<float>(-std::expm1(k_ * std::log1p(-a)));
  }
}

}  // namespace hvr
