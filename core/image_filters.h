// The clip-plane filter toolbox of 002 §4 (Sobel, median, Laplacian, Marr–Hildreth, blur) on a
// single-channel float image in pixel units: the CPU definitions the GL passes (gl/convolution.h)
// are tested against. Every read outside the image takes the nearest edge pixel (clamp to edge,
// like GL_CLAMP_TO_EDGE and the GL passes' clamped texelFetch). Exact definitions: docs/convolution.md.
#pragma once

#include <string_view>
#include <vector>

namespace hvr {

// Row 0 at the top, x fastest.
struct GreyImage {
  int width = 0, height = 0;
  std::vector<float> values;

  GreyImage() = default;
  GreyImage(int w, int h, float fill = 0.0f)
      : width(w), height(h), values(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), fill) {}
  std::size_t index(int x, int y) const {
    return static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x);
  }
  float& at(int x, int y) { return values[index(x, y)]; }
  float at(int x, int y) const { return values[index(x, y)]; }
  // The pixel at (x, y) with both coordinates clamped into the image.
  float clamped(int x, int y) const;
};

enum class FilterKind { kNone, kSobel, kMedian, kLaplacian, kLog, kBlur, kBox };

// The taps of the separable filters are a uniform array in the GL pass; this bounds it.
inline constexpr int kMaxFilterRadius = 48;
inline constexpr double kMaxSigma = 16.0;  // ceil(3 * 16) = kMaxFilterRadius

struct FilterSpec {
  FilterKind kind = FilterKind::kNone;
  double sigma = 1.0;           // blur, log: Gaussian standard deviation in pixels
  int radius = 1;               // median: 1 (3x3) or 2 (5x5); box: half width (2 radius + 1 taps)
  bool zero_crossings = false;  // laplacian, log: mark the response's zero crossings instead
  float threshold = 0.0f;       // zero crossings: least |L(p) - L(q)| across a marked crossing
};

// "none" | "sobel" | "median" | "laplacian" | "log" | "blur" | "box"; InputError naming `what`.
FilterKind parse_filter_kind(std::string_view text, std::string_view what);
std::string_view to_string(FilterKind kind);
// InputError naming `what` for a parameter out of its range.
void validate(const FilterSpec& spec, std::string_view what);

// Gaussian taps w[0..2R], R = ceil(3 sigma): exp(-k^2 / (2 sigma^2)) for k = -R..R, normalised to
// sum 1 in double and rounded to float.
std::vector<float> gaussian_weights(double sigma);
// Box taps: 2 radius + 1 copies of float(1 / (2 radius + 1)).
std::vector<float> box_weights(int radius);

// out(x, y) = sum over k = -R..R, in that order, of w[k + R] * in(x + k, y) (rows) or
// in(x, y + k) (columns), accumulated in float from 0.
GreyImage convolve_rows(const GreyImage& in, const std::vector<float>& weights);
GreyImage convolve_columns(const GreyImage& in, const std::vector<float>& weights);
// sqrt(gx^2 + gy^2), gx = ((f(x+1, y-1) - f(x-1, y-1)) + 2 (f(x+1, y) - f(x-1, y)) +
// (f(x+1, y+1) - f(x-1, y+1))) / 8 and gy the same with the axes swapped: the derivative per pixel.
GreyImage sobel_magnitude(const GreyImage& in);
// (f(x-1, y) + f(x+1, y)) + (f(x, y-1) + f(x, y+1)) - 4 f(x, y), per pixel squared.
GreyImage laplacian(const GreyImage& in);
// The (2 radius + 1)^2 window's middle value in sorted order (an odd count: unique as a value).
GreyImage median(const GreyImage& in, int radius);
// 1 where the response changes sign toward a 4-neighbour q and p is the crossing's nearer side,
// else 0. Signs: L >= 0 is positive (so exact zeros belong to a crossing). p is marked when for
// some neighbour q: sign(L(p)) != sign(L(q)), |L(p) - L(q)| >= threshold, and |L(p)| < |L(q)|, or
// |L(p)| == |L(q)| with L(p) >= 0. A clamped neighbour is p itself and never crosses.
GreyImage zero_crossings(const GreyImage& response, float threshold);

// The filter's whole chain: blur = Gaussian rows then columns; box the same with box taps;
// log = Gaussian rows, columns, then the Laplacian; zero crossings last where asked.
GreyImage apply_filter(const GreyImage& in, const FilterSpec& spec);

}  // namespace hvr
