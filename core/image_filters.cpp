// The filter toolbox on the CPU, pixel units, clamp to edge. The order of every sum is part of the
// definition (docs/convolution.md): the GL passes add in the same order, so the two agree to the
// rounding of fused or reordered float operations only.
#include "core/image_filters.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/errors.h"

namespace hvr {

float GreyImage::clamped(int x, int y) const { return at(std::clamp(x, 0, width - 1), std::clamp(y, 0, height - 1)); }

FilterKind parse_filter_kind(std::string_view text, std::string_view what) {
  for (const FilterKind k : {FilterKind::kNone, FilterKind::kSobel, FilterKind::kMedian, FilterKind::kLaplacian,
                             FilterKind::kLog, FilterKind::kBlur, FilterKind::kBox})
    if (to_string(k) == text) return k;
  throw InputError(std::string(what) + ": \"" + std::string(text) +
                   "\" is not one of none, sobel, median, laplacian, log, blur, box");
}

std::string_view to_string(FilterKind kind) {
  switch (kind) {
    case FilterKind::kNone: return "none";
    case FilterKind::kSobel: return "sobel";
    case FilterKind::kMedian: return "median";
    case FilterKind::kLaplacian: return "laplacian";
    case FilterKind::kLog: return "log";
    case FilterKind::kBlur: return "blur";
    case FilterKind::kBox: return "box";
  }
  return "?";
}

void validate(const FilterSpec& spec, std::string_view what) {
  const std::string w(what);
  const bool gaussian = spec.kind == FilterKind::kBlur || spec.kind == FilterKind::kLog;
  if (gaussian && !(spec.sigma > 0.0 && spec.sigma <= kMaxSigma))
    throw InputError(w + ": sigma " + std::to_string(spec.sigma) + " is outside (0, 16] pixels");
  if (spec.kind == FilterKind::kMedian && spec.radius != 1 && spec.radius != 2)
    throw InputError(w + ": median radius " + std::to_string(spec.radius) + " is not 1 (3x3) or 2 (5x5)");
  if (spec.kind == FilterKind::kBox && (spec.radius < 1 || spec.radius > kMaxFilterRadius))
    throw InputError(w + ": box radius " + std::to_string(spec.radius) + " is outside [1, 48]");
  const bool second_derivative = spec.kind == FilterKind::kLaplacian || spec.kind == FilterKind::kLog;
  if (spec.zero_crossings && !second_derivative)
    throw InputError(w + ": zero crossings are for laplacian and log, not " + std::string(to_string(spec.kind)));
  if (!(spec.threshold >= 0.0f) || !std::isfinite(spec.threshold))
    throw InputError(w + ": zero-crossing threshold " + std::to_string(spec.threshold) + " is not a finite value >= 0");
}

std::vector<float> gaussian_weights(double sigma) {
  HVR_CHECK(sigma > 0.0 && sigma <= kMaxSigma);
  const int r = static_cast<int>(std::ceil(3.0 * sigma));
  std::vector<double> w(static_cast<std::size_t>(2 * r + 1));
  double sum = 0.0;
  for (int k = -r; k <= r; ++k) sum += w[static_cast<std::size_t>(k + r)] = std::exp(-k * k / (2.0 * sigma * sigma));
  std::vector<float> out(w.size());
  for (std::size_t i = 0; i < w.size(); ++i) out[i] = static_cast<float>(w[i] / sum);
  return out;
}

std::vector<float> box_weights(int radius) {
  HVR_CHECK(radius >= 1 && radius <= kMaxFilterRadius);
  return std::vector<float>(static_cast<std::size_t>(2 * radius + 1), static_cast<float>(1.0 / (2 * radius + 1)));
}

namespace {

template <bool kRows>
GreyImage convolve(const GreyImage& in, const std::vector<float>& weights) {
  HVR_CHECK(weights.size() % 2 == 1);
  const int r = static_cast<int>(weights.size() / 2);
  GreyImage out(in.width, in.height);
  for (int y = 0; y < in.height; ++y)
    for (int x = 0; x < in.width; ++x) {
      float sum = 0.0f;
      for (int k = -r; k <= r; ++k)
        sum += weights[static_cast<std::size_t>(k + r)] * (kRows ? in.clamped(x + k, y) : in.clamped(x, y + k));
      out.at(x, y) = sum;
    }
  return out;
}

}  // namespace

GreyImage convolve_rows(const GreyImage& in, const std::vector<float>& weights) { return convolve<true>(in, weights); }
GreyImage convolve_columns(const GreyImage& in, const std::vector<float>& weights) {
  return convolve<false>(in, weights);
}

GreyImage sobel_magnitude(const GreyImage& in) {
  GreyImage out(in.width, in.height);
  for (int y = 0; y < in.height; ++y)
    for (int x = 0; x < in.width; ++x) {
      const auto f = [&](int dx, int dy) { return in.clamped(x + dx, y + dy); };
      const float gx = ((f(1, -1) - f(-1, -1)) + 2.0f * (f(1, 0) - f(-1, 0)) + (f(1, 1) - f(-1, 1))) * 0.125f;
      const float gy = ((f(-1, 1) - f(-1, -1)) + 2.0f * (f(0, 1) - f(0, -1)) + (f(1, 1) - f(1, -1))) * 0.125f;
      out.at(x, y) = std::sqrt(gx * gx + gy * gy);
    }
  return out;
}

GreyImage laplacian(const GreyImage& in) {
  GreyImage out(in.width, in.height);
  for (int y = 0; y < in.height; ++y)
    for (int x = 0; x < in.width; ++x)
      out.at(x, y) = ((in.clamped(x - 1, y) + in.clamped(x + 1, y)) + (in.clamped(x, y - 1) + in.clamped(x, y + 1))) -
                     4.0f * in.at(x, y);
  return out;
}

GreyImage median(const GreyImage& in, int radius) {
  HVR_CHECK(radius == 1 || radius == 2);
  GreyImage out(in.width, in.height);
  std::vector<float> window;
  for (int y = 0; y < in.height; ++y)
    for (int x = 0; x < in.width; ++x) {
      window.clear();
      for (int dy = -radius; dy <= radius; ++dy)
        for (int dx = -radius; dx <= radius; ++dx) window.push_back(in.clamped(x + dx, y + dy));
      const auto middle = window.begin() + static_cast<std::ptrdiff_t>(window.size() / 2);
      std::nth_element(window.begin(), middle, window.end());
      out.at(x, y) = *middle;
    }
  return out;
}

GreyImage zero_crossings(const GreyImage& response, float threshold) {
  GreyImage out(response.width, response.height);
  for (int y = 0; y < response.height; ++y)
    for (int x = 0; x < response.width; ++x) {
      const float p = response.at(x, y);
      bool marked = false;
      for (const auto& [dx, dy] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
        const float q = response.clamped(x + dx, y + dy);
        if ((p >= 0.0f) == (q >= 0.0f) || !(std::abs(p - q) >= threshold)) continue;
        marked = marked || std::abs(p) < std::abs(q) || (std::abs(p) == std::abs(q) && p >= 0.0f);
      }
      out.at(x, y) = marked ? 1.0f : 0.0f;
    }
  return out;
}

GreyImage apply_filter(const GreyImage& in, const FilterSpec& spec) {
  validate(spec, "filter");
  GreyImage out;
  switch (spec.kind) {
    case FilterKind::kNone: out = in; break;
    case FilterKind::kSobel: out = sobel_magnitude(in); break;
    case FilterKind::kMedian: out = median(in, spec.radius); break;
    case FilterKind::kLaplacian: out = laplacian(in); break;
    case FilterKind::kLog: {
      const auto w = gaussian_weights(spec.sigma);
      out = laplacian(convolve_columns(convolve_rows(in, w), w));
      break;
    }
    case FilterKind::kBlur: {
      const auto w = gaussian_weights(spec.sigma);
      out = convolve_columns(convolve_rows(in, w), w);
      break;
    }
    case FilterKind::kBox: {
      const auto w = box_weights(spec.radius);
      out = convolve_columns(convolve_rows(in, w), w);
      break;
    }
  }
  if (spec.zero_crossings) out = zero_crossings(out, spec.threshold);
  return out;
}

}  // namespace hvr
