// Volume construction limits, value range with non-finite voxels, normalisation policy.
#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/volume.h"

namespace hvr {
namespace {

using ::testing::HasSubstr;

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "<no InputError>";
}

TEST(Volume, RejectsBadDimensionsAndSpacing) {
  EXPECT_THAT(message_of([] { Volume(glm::ivec3(0, 4, 4), ScalarType::kUint8, glm::dvec3(1), glm::dvec3(0), "a.nrrd"); }),
              HasSubstr("a.nrrd: dimension x = 0"));
  EXPECT_THAT(message_of([] { Volume(glm::ivec3(4, 65536, 4), ScalarType::kUint8); }), HasSubstr("dimension y = 65536"));
  EXPECT_THAT(message_of([] { Volume(glm::ivec3(65535), ScalarType::kFloat32, glm::dvec3(1), glm::dvec3(0), "big.raw"); }),
              HasSubstr("big.raw: 65535x65535x65535 float32: needs"));
  EXPECT_THAT(message_of([] { Volume(glm::ivec3(4), ScalarType::kUint8, glm::dvec3(1, 0, 1)); }),
              HasSubstr("spacing y = 0"));
  EXPECT_THAT(message_of([] { Volume(glm::ivec3(4), ScalarType::kUint8, glm::dvec3(1, 1, -2)); }),
              HasSubstr("spacing z = -2"));
  EXPECT_THAT(message_of([] { Volume(glm::ivec3(4), ScalarType::kUint8, glm::dvec3(NAN, 1, 1)); }),
              HasSubstr("spacing x = nan"));
}

TEST(Volume, RangeCountsNonFiniteVoxelsAndIgnoresThem) {
  Volume v(glm::ivec3(4, 1, 1), ScalarType::kFloat32);
  v.set_value(0, 2.0);
  v.set_value(1, NAN);
  v.set_value(2, INFINITY);
  v.set_value(3, -5.0);
  const auto& r = v.range();
  EXPECT_EQ(r.min, -5.0);
  EXPECT_EQ(r.max, 2.0);
  EXPECT_EQ(r.nan_count, 1u);
  EXPECT_EQ(r.pos_inf_count, 1u);
  EXPECT_EQ(r.neg_inf_count, 0u);
}

TEST(Volume, NormalisedSamplesFollowTheDocumentedPolicy) {
  Volume v(glm::ivec3(5, 1, 1), ScalarType::kFloat32);
  const double values[] = {10.0, 20.0, NAN, INFINITY, -INFINITY};
  for (int i = 0; i < 5; ++i) v.set_value(i, values[i]);
  const auto s = normalised_samples(v, ValueWindow{10.0, 20.0});
  EXPECT_EQ(s[0], 0.0f);
  EXPECT_EQ(s[1], 1.0f);
  EXPECT_EQ(s[2], 0.0f);  // NaN -> low end
  EXPECT_EQ(s[3], 1.0f);  // +Inf -> high end
  EXPECT_EQ(s[4], 0.0f);  // -Inf -> low end
  // A constant volume (window of zero width) maps every finite value to 0.
  const auto flat = normalised_samples(v, ValueWindow{3.0, 3.0});
  EXPECT_EQ(flat[0], 0.0f);
  EXPECT_EQ(flat[1], 0.0f);
  EXPECT_EQ(flat[3], 1.0f);
}

TEST(Volume, WorldBoxSpansVoxelCentres) {
  Volume v(glm::ivec3(3, 5, 2), ScalarType::kUint16, glm::dvec3(0.5, 1.0, 3.0), glm::dvec3(1.0, 2.0, 3.0));
  EXPECT_EQ(v.world_max(), glm::dvec3(2.0, 6.0, 6.0));
  EXPECT_EQ(v.min_spacing(), 0.5);
  EXPECT_EQ(v.size_bytes(), 3u * 5 * 2 * 2);
}

}  // namespace
}  // namespace hvr
