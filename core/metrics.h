// Image error metrics in LSB (1/255 steps) on associated RGBA, as shared/HARD-CASES.md §2 defines.
#pragma once

#include <string>

#include "core/image.h"

namespace hvr {

struct ImageError {
  double rmse_lsb = 0.0;          // over r, g, b, a together
  double max_abs_lsb = 0.0;
  double psnr_db = 0.0;           // 20 log10(255 / rmse); +inf for identical images
  double fraction_above_4lsb = 0.0;  // pixels with any channel off by more than 4 LSB
  double alpha_rmse_lsb = 0.0, alpha_max_lsb = 0.0;
  double ssim = 1.0;              // mean SSIM of r, g, b (Wang et al. 2004; Gaussian 11x11 window)
  std::size_t non_finite = 0;     // NaN/Inf pixels in `actual`
};

// Both images must have the same size (InvariantError otherwise).
ImageError compare_images(const Image& actual, const Image& reference);

// PSNR for an RMSE in LSB.
double psnr_from_rmse_lsb(double rmse_lsb);

// Absolute difference image, scaled by `gain` and opaque, for looking at.
Image difference_image(const Image& actual, const Image& reference, float gain = 10.0f);

}  // namespace hvr
