// Image metrics. Computed here rather than through OpenImageIO's compare so that core/ keeps
// OIIO at its I/O edge (STYLE.md) and so alpha and SSIM follow HARD-CASES.md exactly.
#include "core/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "core/errors.h"

namespace hvr {

double psnr_from_rmse_lsb(double rmse_lsb) {
  return rmse_lsb > 0.0 ? 20.0 * std::log10(255.0 / rmse_lsb) : std::numeric_limits<double>::infinity();
}

namespace {

// SSIM of one channel in 0..255 units: 11x11 Gaussian window (sigma 1.5), C1 = (0.01*255)^2,
// C2 = (0.03*255)^2 (Wang et al. 2004; the constants of VTK's vtkImageSSIM). Windows are
// truncated at the image border.
double ssim_channel(const Image& a, const Image& b, int c) {
  const int w = a.width(), h = a.height();
  constexpr int kRadius = 5;
  double kernel[2 * kRadius + 1];
  double ksum = 0.0;
  for (int i = -kRadius; i <= kRadius; ++i) ksum += kernel[i + kRadius] = std::exp(-(i * i) / (2.0 * 1.5 * 1.5));
  for (double& k : kernel) k /= ksum;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  // Separable blur of x, y, x^2, y^2, xy.
  std::vector<double> fields[5];
  for (auto& f : fields) f.assign(n, 0.0);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double u = 255.0 * a.at(x, y)[c], v = 255.0 * b.at(x, y)[c];
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      fields[0][i] = u; fields[1][i] = v; fields[2][i] = u * u; fields[3][i] = v * v; fields[4][i] = u * v;
    }
  std::vector<double> tmp(n);
  for (auto& f : fields) {
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        double s = 0.0, ws = 0.0;
        for (int k = -kRadius; k <= kRadius; ++k) {
          const int xx = x + k;
          if (xx < 0 || xx >= w) continue;
          s += kernel[k + kRadius] * f[static_cast<std::size_t>(y) * w + xx];
          ws += kernel[k + kRadius];
        }
        tmp[static_cast<std::size_t>(y) * w + x] = s / ws;
      }
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        double s = 0.0, ws = 0.0;
        for (int k = -kRadius; k <= kRadius; ++k) {
          const int yy = y + k;
          if (yy < 0 || yy >= h) continue;
          s += kernel[k + kRadius] * tmp[static_cast<std::size_t>(yy) * w + x];
          ws += kernel[k + kRadius];
        }
        f[static_cast<std::size_t>(y) * w + x] = s / ws;
      }
  }
  constexpr double c1 = 6.5025, c2 = 58.5225;
  double total = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double mu_x = fields[0][i], mu_y = fields[1][i];
    const double var_x = fields[2][i] - mu_x * mu_x, var_y = fields[3][i] - mu_y * mu_y;
    const double cov = fields[4][i] - mu_x * mu_y;
    total += ((2 * mu_x * mu_y + c1) * (2 * cov + c2)) / ((mu_x * mu_x + mu_y * mu_y + c1) * (var_x + var_y + c2));
  }
  return total / static_cast<double>(n);
}

}  // namespace

ImageError compare_images(const Image& actual, const Image& reference) {
  HVR_CHECK_EQ(actual.width(), reference.width());
  HVR_CHECK_EQ(actual.height(), reference.height());
  ImageError e;
  e.non_finite = actual.non_finite_count();
  double sum_sq = 0.0, alpha_sq = 0.0;
  std::size_t above = 0;
  const auto& pa = actual.pixels();
  const auto& pr = reference.pixels();
  for (std::size_t i = 0; i < pa.size(); ++i) {
    bool over = false;
    for (int c = 0; c < 4; ++c) {
      double d = 255.0 * std::abs(static_cast<double>(pa[i][c]) - pr[i][c]);
      if (!std::isfinite(d)) d = 255.0;  // a NaN counts as the largest possible error
      sum_sq += d * d;
      e.max_abs_lsb = std::max(e.max_abs_lsb, d);
      over = over || d > 4.0;
      if (c == 3) {
        alpha_sq += d * d;
        e.alpha_max_lsb = std::max(e.alpha_max_lsb, d);
      }
    }
    above += over ? 1 : 0;
  }
  const double n = static_cast<double>(pa.size());
  e.rmse_lsb = std::sqrt(sum_sq / (4.0 * n));
  e.alpha_rmse_lsb = std::sqrt(alpha_sq / n);
  e.psnr_db = psnr_from_rmse_lsb(e.rmse_lsb);
  e.fraction_above_4lsb = static_cast<double>(above) / n;
  e.ssim = (ssim_channel(actual, reference, 0) + ssim_channel(actual, reference, 1) +
            ssim_channel(actual, reference, 2)) / 3.0;
  return e;
}

Image difference_image(const Image& actual, const Image& reference, float gain) {
  HVR_CHECK_EQ(actual.width(), reference.width());
  HVR_CHECK_EQ(actual.height(), reference.height());
  Image out(actual.width(), actual.height());
  for (std::size_t i = 0; i < out.pixels().size(); ++i) {
    const glm::vec4 d = glm::abs(actual.pixels()[i] - reference.pixels()[i]) * gain;
    // Colour differences in their own channels; an alpha-only difference shows as grey.
    const glm::vec3 rgb = glm::max(glm::vec3(d), glm::vec3(d.a));
    out.pixels()[i] = glm::vec4(glm::min(rgb, glm::vec3(1.0f)), 1.0f);
  }
  return out;
}

}  // namespace hvr
