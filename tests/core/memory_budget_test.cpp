// The memory budget: sizes are parsed strictly, and a small header claiming a huge volume is an
// input error before any allocation (HARD-CASES: resource limits).
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/memory_budget.h"
#include "core/volume.h"

namespace hvr {
namespace {

using ::testing::HasSubstr;

TEST(MemoryBudget, ParsesSizesStrictly) {
  EXPECT_EQ(parse_memory_size("4096", "x"), 4096u);
  EXPECT_EQ(parse_memory_size("3K", "x"), 3u << 10);
  EXPECT_EQ(parse_memory_size("64m", "x"), 64u << 20);
  EXPECT_EQ(parse_memory_size("2G", "x"), std::uint64_t{2} << 30);
  for (const char* bad : {"", "0", "-1", "1.5G", "12Q", "G", "99999999999999999999", "17179869184G"})
    EXPECT_THROW(parse_memory_size(bad, "x"), InputError) << bad;
}

class WithBudget : public ::testing::Test {
 protected:
  void SetUp() override { set_memory_budget(std::uint64_t{1} << 20); }  // 1 MiB
  void TearDown() override { set_memory_budget(0); }
};

TEST_F(WithBudget, VolumesBeyondTheBudgetAreRefusedBeforeAllocation) {
  EXPECT_NO_THROW(Volume(glm::ivec3(64), ScalarType::kUint8, glm::dvec3(1.0), glm::dvec3(0.0), "small"));
  try {
    Volume(glm::ivec3(128), ScalarType::kFloat32, glm::dvec3(1.0), glm::dvec3(0.0), "big");
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("big: 128x128x128 float32: needs 8388608 bytes, more than the memory budget of 1048576"));
  }
}

// A 100-byte gzip NRRD header claiming 65535^3 float voxels: the decoded size is unknown until
// decoded, so only the budget stands between it and a 1 PiB allocation.
TEST_F(WithBudget, TinyHeaderClaimingAHugeVolumeIsAnInputError) {
  const auto dir = std::filesystem::path(HVR_TEST_TMP) / "budget";
  std::filesystem::create_directories(dir);
  const auto path = dir / "huge.nrrd";
  std::ofstream(path, std::ios::binary) << "NRRD0004\ntype: float\ndimension: 3\nsizes: 65535 65535 65535\n"
                                           "endian: little\nencoding: gzip\n\n\x1f\x8b\x08";
  EXPECT_LT(std::filesystem::file_size(path), 120u);
  try {
    io::read_volume(path);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("huge.nrrd"));
    EXPECT_THAT(e.what(), HasSubstr("memory budget"));
  }
}

}  // namespace
}  // namespace hvr
