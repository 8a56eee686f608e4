// Built-in phantoms: the grid samples the analytic function at the voxel centres.
#include <cmath>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/phantoms/phantoms.h"

namespace hvr::phantoms {
namespace {

TEST(Phantoms, GridSamplesTheFunctionAtVoxelCentres) {
  for (auto name : phantom_names()) {
    const Phantom p = make_phantom(name, 9);
    ASSERT_TRUE(p.field) << name;
    EXPECT_EQ(p.volume.origin(), glm::dvec3(-1.0));
    EXPECT_EQ(p.volume.world_max(), glm::dvec3(1.0));
    for (int k : {0, 4, 8})
      for (int i : {0, 3, 8}) {
        const glm::dvec3 w = glm::dvec3(-1.0) + glm::dvec3(i, 2, k) * 0.25;
        EXPECT_FLOAT_EQ(static_cast<float>(p.volume.value(i, 2, k)), static_cast<float>(p.field->value(w))) << name;
      }
  }
}

TEST(Phantoms, MarschnerLobbKnownValues) {
  // At the origin: (1 - 0 + 0.25 (1 + cos(12 pi))) / 2.5 = 1.5 / 2.5.
  EXPECT_NEAR(marschner_lobb({0, 0, 0}), 0.6, 1e-12);
  // At z = -1 the value is at least 0.8 (the 0.5 surface meets the bottom face open).
  EXPECT_GE(marschner_lobb({0.3, 0.2, -1.0}), 0.8 - 1e-12);
  EXPECT_NEAR(marschner_lobb({0, 0, 1}), 0.5 / 2.5, 1e-12);
}

TEST(Phantoms, SheppLoganHasOneLabelPerEllipsoid) {
  const Phantom p = make_phantom("shepp-logan", 64);
  ASSERT_TRUE(p.labels.has_value());
  std::vector<int> seen(11, 0);
  for (std::size_t i = 0; i < p.labels->voxel_count(); ++i) seen[static_cast<int>(p.labels->value(i))]++;
  for (int label = 0; label <= 5; ++label) EXPECT_GT(seen[label], 0) << label;  // the larger ones at 64^3
  EXPECT_NEAR(p.volume.value(32, 32, 32), 0.2, 1e-6);  // brain: 1 - 0.8
}

TEST(Phantoms, RejectsUnknownNameAndBadSize) {
  EXPECT_THROW(make_phantom("teapot", 8), InputError);
  EXPECT_THROW(make_phantom("blob", 1), InputError);
  try {
    make_phantom("marschner_lobb", 8, "s.json: volume.phantom");
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr("s.json: volume.phantom: unknown phantom \"marschner_lobb\""));
  }
}

}  // namespace
}  // namespace hvr::phantoms
