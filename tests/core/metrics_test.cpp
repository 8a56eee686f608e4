// Image metrics on constructed differences with known values.
#include <cmath>

#include <gtest/gtest.h>

#include "core/metrics.h"

namespace hvr {
namespace {

TEST(Metrics, KnownDifferences) {
  Image a(10, 10, glm::vec4(0.5f)), b(10, 10, glm::vec4(0.5f));
  ImageError e = compare_images(a, b);
  EXPECT_EQ(e.rmse_lsb, 0.0);
  EXPECT_TRUE(std::isinf(e.psnr_db));
  EXPECT_NEAR(e.ssim, 1.0, 1e-12);
  // One pixel, one channel off by 10 LSB: RMSE = sqrt(100 / 400) = 0.5 LSB.
  b.at(3, 4).g += 10.0f / 255.0f;
  e = compare_images(b, a);
  EXPECT_NEAR(e.rmse_lsb, 0.5, 1e-4);
  EXPECT_NEAR(e.max_abs_lsb, 10.0, 1e-3);
  EXPECT_NEAR(e.psnr_db, 20.0 * std::log10(255.0 / 0.5), 1e-3);
  EXPECT_NEAR(e.fraction_above_4lsb, 0.01, 1e-12);
  EXPECT_EQ(e.alpha_rmse_lsb, 0.0);
  EXPECT_LT(e.ssim, 1.0);
  // Alpha is measured on its own.
  b.at(0, 0).a += 2.0f / 255.0f;
  e = compare_images(b, a);
  EXPECT_NEAR(e.alpha_max_lsb, 2.0, 1e-3);
  EXPECT_NEAR(e.alpha_rmse_lsb, std::sqrt(4.0 / 100.0), 1e-4);
  // A NaN pixel counts and is the largest error.
  b.at(9, 9).r = NAN;
  e = compare_images(b, a);
  EXPECT_EQ(e.non_finite, 1u);
  EXPECT_EQ(e.max_abs_lsb, 255.0);
}

TEST(Metrics, PsnrLandmarks) {
  EXPECT_NEAR(psnr_from_rmse_lsb(1.0), 48.13, 0.01);
  EXPECT_NEAR(psnr_from_rmse_lsb(2.0), 42.11, 0.01);
}

}  // namespace
}  // namespace hvr
