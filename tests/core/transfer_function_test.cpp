// Transfer function evaluation, validation and opacity correction.
#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/transfer_function.h"

namespace hvr {
namespace {

using ::testing::HasSubstr;

TEST(TransferFunction, EvaluatesPiecewiseLinearExactly) {
  const TransferFunction tf({{0.2, {0, 0, 0, 0}}, {0.6, {1, 0.5, 0.25, 0.8}}, {0.6, {0, 1, 0, 0.1}}, {1.0, {0, 0, 1, 0.3}}});
  EXPECT_EQ(tf.evaluate(0.0f), glm::vec4(0.0f));
  EXPECT_EQ(tf.evaluate(-1.0f), glm::vec4(0.0f));
  EXPECT_NEAR(tf.evaluate(0.4f).a, 0.4f, 1e-6f);
  EXPECT_NEAR(tf.evaluate(0.5f).r, 0.75f, 1e-6f);
  // A step: right-continuous at s = 0.6.
  EXPECT_NEAR(tf.evaluate(0.6f).a, 0.1f, 1e-6f);
  EXPECT_NEAR(tf.evaluate(0.8f).a, 0.2f, 1e-6f);
  EXPECT_EQ(tf.evaluate(2.0f), glm::vec4(0, 0, 1, 0.3f));
  EXPECT_EQ(tf.evaluate(NAN), glm::vec4(0.0f));
  // The table samples the same function.
  const auto lut = tf.lut(11);
  EXPECT_NEAR(lut[4].a, 0.4f, 1e-6f);
  EXPECT_FLOAT_EQ(tf.max_alpha(0.3f, 0.9f), 0.8f);
  EXPECT_FLOAT_EQ(tf.max_alpha(0.0f, 0.2f), 0.0f);
}

TEST(TransferFunction, RejectsBadPoints) {
  auto message = [](std::vector<TfPoint> p) {
    try {
      TransferFunction tf(std::move(p), "s.json: transfer_function.points");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("<none>");
  };
  EXPECT_THAT(message({}), HasSubstr("needs at least one point"));
  EXPECT_THAT(message({{0.0, {0, 0, 0, 0}}, {0.5, {0, 0, 0, 1.2}}}),
              HasSubstr("s.json: transfer_function.points[1]: a 1.2 is outside [0, 1]"));
  EXPECT_THAT(message({{0.5, {0, 0, 0, 0}}, {0.2, {0, 0, 0, 1}}}), HasSubstr("points[1]: s 0.2 is less than"));
  EXPECT_THAT(message({{0.5, {NAN, 0, 0, 0}}}), HasSubstr("points[0]: r nan"));
}

// 1 - (1 - a)^(d/ref): alpha 0.1 over sqrt(2) reference lengths is 0.138 (HARD-CASES #2).
TEST(TransferFunction, OpacityCorrectionFollowsTheSegmentLength) {
  const glm::vec4 seg = associated_segment({1.0f, 0.5f, 0.0f, 0.1f}, std::sqrt(2.0f));
  EXPECT_NEAR(seg.a, 1.0 - std::pow(0.9, std::sqrt(2.0)), 1e-7);
  EXPECT_NEAR(seg.a, 0.138, 5e-4);
  EXPECT_NEAR(seg.g, 0.5f * seg.a, 1e-7);
  EXPECT_EQ(associated_segment({1, 1, 1, 0}, 3.0f), glm::vec4(0.0f));
  EXPECT_EQ(associated_segment({1, 1, 1, 1}, 0.01f).a, 1.0f);
}

}  // namespace
}  // namespace hvr

namespace hvr {
namespace {

// The tabulated correction stays within its documented bound (h^2/8 max|f''| < 5e-6) of the exact
// formula for every step the options allow.
TEST(TransferFunction, TabulatedOpacityCorrectionIsWithinItsBound) {
  for (float k : {0.001f, 0.05f, 0.15f, 0.25f, 0.5f, 1.0f, 1.5f, 3.0f, 16.0f}) {
    const OpacityCorrection table(k);
    double worst = 0.0;
    for (int i = 0; i <= 100000; ++i) {
      const float a = static_cast<float>(i) / 100000.0f;
      const double exact = 1.0 - std::pow(1.0 - static_cast<double>(a), static_cast<double>(k));
      worst = std::max(worst, std::abs(table.alpha(a) - exact));
    }
    EXPECT_LE(worst, 5e-6) << "k " << k;
  }
}

}  // namespace
}  // namespace hvr
