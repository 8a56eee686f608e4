// hvr stress: the gate helpers, the regression check against checked-in outcomes, and the command's
// handling of --cases and --expected.
#include <filesystem>
#include <fstream>
#include <limits>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "app/stress.h"
#include "tests/support/cli.h"

namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
namespace stress = hvr::app::stress;

std::filesystem::path tmp_dir(const std::string& name) {
  const auto dir = std::filesystem::path(HVR_TEST_TMP) / "stress" / name;
  std::filesystem::create_directories(dir);
  return dir;
}

void write(const std::filesystem::path& p, const std::string& text) { std::ofstream(p) << text; }

TEST(Stress, GatesPassOnTheirBoundAndFailOnNaN) {
  EXPECT_TRUE(stress::at_most("m", "s", "x", 1.0, 1.0).pass);
  EXPECT_FALSE(stress::at_most("m", "s", "x", 1.0 + 1e-12, 1.0).pass);
  EXPECT_FALSE(stress::at_most("m", "s", "x", std::numeric_limits<double>::quiet_NaN(), 1.0).pass);
  EXPECT_TRUE(stress::at_least("m", "s", "x", 2.0, 2.0).pass);
  EXPECT_FALSE(stress::at_least("m", "s", "x", 1.9, 2.0).pass);
  EXPECT_FALSE(stress::at_least("m", "s", "x", std::numeric_limits<double>::quiet_NaN(), 2.0).pass);
  const stress::Row r = stress::report("slice3d", "step 0.5", "rmse_lsb", 3.0);
  EXPECT_TRUE(r.pass);
  EXPECT_EQ(r.gate, "report");
  EXPECT_EQ(r.key(4), "4/slice3d/step 0.5/rmse_lsb");
}

TEST(Stress, RegressionsAreRowsThatPassedAndNowFailOrAreMissing) {
  const nlohmann::json expected = {{"1/a//x", "pass"}, {"1/b//x", "pass"}, {"1/c//x", "fail"}, {"1/d//x", "pass"}};
  // a still passes, b fails now, c failed before and still does, d is gone, e is new.
  const std::map<std::string, bool> outcome = {{"1/a//x", true}, {"1/b//x", false}, {"1/c//x", false}, {"1/e//x", true}};
  EXPECT_THAT(stress::regressions(expected, outcome),
              ElementsAre("1/b//x: passed before, fails now", "1/d//x: passed before, missing now"));
  // A row that failed before and passes now is an improvement, not a regression.
  EXPECT_TRUE(stress::regressions({{"1/c//x", "fail"}}, {{"1/c//x", true}}).empty());
}

// Case 17's rows pass on every path (docs/stress.md); the command fails only on what the expected
// file says passed, and only for the cases it ran.
TEST(Stress, CommandChecksTheExpectedOutcomesOfTheCasesItRan) {
  const auto dir = tmp_dir("command");
  const std::string out = " -o " + (dir / "out").string();
  write(dir / "same.json", R"({"17/raycast/1x1x1/nan_pixels": "pass", "1/raycast/no such/row": "pass"})");
  hvr::test::CliResult r = hvr::test::run_hvr("stress --quick --cases 17" + out + " --expected " + (dir / "same.json").string(), dir);
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("17 empty and tiny volumes"));
  EXPECT_THAT(hvr::test::slurp(dir / "out" / "stress.json"), HasSubstr("\"nan_pixels\""));

  write(dir / "lost.json", R"({"17/raycast/1x1x1/nan_pixels": "pass", "17/raycast/1x1x1/gone": "pass"})");
  r = hvr::test::run_hvr("stress --quick --cases 17" + out + " --expected " + (dir / "lost.json").string(), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("17/raycast/1x1x1/gone: passed before, missing now"));

  write(dir / "bad.json", R"({"17/raycast/1x1x1/nan_pixels": "maybe"})");
  r = hvr::test::run_hvr("stress --quick --cases 17" + out + " --expected " + (dir / "bad.json").string(), dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("\"17/raycast/1x1x1/nan_pixels\": expected \"pass\" or \"fail\""));
  EXPECT_EQ(hvr::test::lines(r.err), 1) << r.err;

  r = hvr::test::run_hvr("stress --cases 99" + out, dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("--cases: there is no case 99"));
}

}  // namespace
