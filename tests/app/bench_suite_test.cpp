// hvr bench: the suite parser, sweep expansion, statistics, the writers, the metrics on known image
// pairs (those tests/core/metrics_test.cpp does not have), and `hvr bench` on a tiny suite.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/wait.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "app/bench_suite.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/metrics.h"
#include "tests/support/files.h"

namespace hvr::app::bench {
namespace {

using ::testing::HasSubstr;

// A volume scene small enough to load in a millisecond.
nlohmann::json tiny_scene(const std::string& mode = "dvr") {
  return {{"volume", {{"phantom", "marschner-lobb"}, {"size", 9}}},
          {"mode", mode},
          {"image", {{"width", 32}, {"height", 32}}}};
}

nlohmann::json good_suite() {
  return nlohmann::json::parse(R"({
    "name": "unit", "frames": 3, "warmups": 1,
    "views": [{"azimuth": 30, "elevation": 20}, {"azimuth": 45}],
    "scenes": [
      {"name": "ml", "scene": {"volume": {"phantom": "marschner-lobb", "size": 9}, "image": {"width": 32, "height": 32}},
       "reference": {"method": "raycast", "options": {"step": 0.1}}},
      {"name": "ml-mip", "scene": {"volume": {"phantom": "marschner-lobb", "size": 9}, "mode": "mip"},
       "views": [{"elevation": 10}]}
    ],
    "methods": [
      {"method": "slice3d", "options": {"tf_size": 256}, "sweep": {"step": [1, 0.5], "precision": ["rgba8", "rgba16f"]},
       "scenes": ["ml"]},
      {"method": "raycast", "label": "caster"}
    ]})");
}

Suite parse(const nlohmann::json& doc, const std::filesystem::path& base = ".") {
  register_all_methods();
  return parse_suite(doc, "suite.json", base);
}

// The message of the InputError parsing `doc` throws, or "" when it parses.
std::string error_of(const nlohmann::json& doc) {
  try {
    Suite s = parse(doc);
    validate(s, expand(s));
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(BenchSuite, ParsesAGoodSuite) {
  const Suite s = parse(good_suite());
  EXPECT_EQ(s.name, "unit");
  EXPECT_EQ(s.frames, 3);
  EXPECT_EQ(s.warmups, 1);
  ASSERT_EQ(s.views.size(), 2u);
  EXPECT_EQ(s.views[1].azimuth_deg, 45.0);
  EXPECT_EQ(s.views[1].elevation_deg, 0.0);
  EXPECT_FALSE(s.views[1].scene_camera);
  ASSERT_EQ(s.scenes.size(), 2u);
  EXPECT_EQ(s.scenes[0].scene->width, 32);
  EXPECT_EQ(s.scenes[0].reference.label(), "raycast step=0.1");
  EXPECT_EQ(s.scenes[0].views.size(), 2u);   // the suite's
  ASSERT_EQ(s.scenes[1].views.size(), 1u);   // its own
  EXPECT_EQ(s.scenes[1].views[0].elevation_deg, 10.0);
  // A phantom scene without a reference is measured against the analytic function.
  EXPECT_EQ(s.scenes[1].reference.label(), "raycast-analytic step=0.05");
  ASSERT_EQ(s.methods.size(), 2u);
  EXPECT_EQ(s.methods[0].series, "slice3d tf_size=256");
  EXPECT_EQ(s.methods[0].scenes, std::vector<std::size_t>{0});
  EXPECT_EQ(s.methods[1].series, "caster");
  EXPECT_EQ(s.methods[1].scenes, (std::vector<std::size_t>{0, 1}));  // every volume scene
}

TEST(BenchSuite, DefaultsAndSceneFiles) {
  const auto dir = test::fresh_test_dir("bench");
  nlohmann::json mesh = {{"mesh", {{"phantom", "structured"}, {"size", 4}, {"field", "marschner-lobb"}}},
                         {"image", {{"width", 16}, {"height", 16}}}};
  test::write_file(dir / "mesh.json", mesh.dump());
  const nlohmann::json doc = {{"scenes", {{{"name", "m"}, {"file", "mesh.json"}}}},
                              {"methods", {{{"method", "tet-slice"}}}}};
  const Suite s = parse(doc, dir);
  EXPECT_EQ(s.frames, 5);
  EXPECT_EQ(s.warmups, 2);
  ASSERT_EQ(s.views.size(), 1u);
  EXPECT_TRUE(s.views[0].scene_camera);
  EXPECT_EQ(s.scenes[0].reference.label(), "tet-raycast");
  EXPECT_EQ(s.scenes[0].scene->file, (dir / "mesh.json").string());
  EXPECT_EQ(s.methods[0].scenes, std::vector<std::size_t>{0});
}

TEST(BenchSuite, EachBadInputNamesItsKey) {
  struct Case {
    std::string patch;     // a JSON merge patch applied to good_suite()
    std::string expected;  // a part of the one-line message
  };
  const std::vector<Case> cases = {
      {R"({"frmes": 3})", "suite.json: unknown key \"frmes\" (did you mean \"frames\"?)"},
      {R"({"frames": 0})", "suite.json: frames: 0 is outside [1, 1000]"},
      {R"({"warmups": 1.5})", "suite.json: warmups: expected an integer"},
      {R"({"views": []})", "suite.json: views: expected at least one entry"},
      {R"({"views": [{"azimuth": 30, "elevaton": 2}]})", "suite.json: views[0]: unknown key \"elevaton\""},
      {R"({"views": [{}]})", "suite.json: views[0]: give azimuth and/or elevation"},
      {R"({"views": [{"elevation": 95}]})", "suite.json: views[0].elevation: 95 is outside [-90, 90]"},
      {R"({"scenes": null})", "suite.json: scenes: required"},
      {R"({"scenes": {}})", "suite.json: scenes: expected an array"},
      {R"({"scenes": [{"scene": {}}]})", "suite.json: scenes[0].name: required"},
      {R"({"scenes": [{"name": "a b", "scene": {}}]})", "suite.json: scenes[0].name: \"a b\": use letters"},
      {R"({"scenes": [{"name": "a"}]})", "suite.json: scenes[0]: give one of \"scene\" (inline) and \"file\""},
      {R"({"scenes": [{"name": "a", "file": "nowhere.json"}]})", "nowhere.json: cannot open the scene file"},
      {R"({"scenes": [{"name": "a", "scene": {"volume": {"phantom": "blob", "size": 8}, "camra": {}}}]})",
       "suite.json: scenes[0].scene: unknown key \"camra\""},
      {R"({"scenes": [{"name": "a", "scene": {"volume": {"phantom": "blob", "size": 8}}, "refrence": {}}]})",
       "suite.json: scenes[0]: unknown key \"refrence\""},
      {R"({"scenes": [{"name": "a", "scene": {"volume": {"phantom": "blob", "size": 8}}, "reference": {"method": "raytrace"}}]})",
       "suite.json: scenes[0].reference.method: unknown method \"raytrace\""},
      {R"({"scenes": [{"name": "ml", "scene": {"volume": {"phantom": "blob", "size": 8}}, "reference": {"method": "raycast", "options": {"stp": 1}}}]})",
       "suite.json: scenes[0].reference"},
      {R"({"methods": []})", "suite.json: methods: expected at least one entry"},
      {R"({"methods": [{"method": "slise3d"}]})", "suite.json: methods[0].method: unknown method \"slise3d\""},
      {R"({"methods": [{"method": "raycast", "sweeps": {}}]})", "suite.json: methods[0]: unknown key \"sweeps\" (did you mean \"sweep\"?)"},
      {R"({"methods": [{"method": "raycast", "options": [1]}]})", "suite.json: methods[0].options: expected an object"},
      {R"({"methods": [{"method": "raycast", "sweep": {"step": 0.5}}]})", "suite.json: methods[0].sweep.step: expected an array"},
      {R"({"methods": [{"method": "raycast", "sweep": {"step": []}}]})", "suite.json: methods[0].sweep.step: expected at least one entry"},
      {R"({"methods": [{"method": "raycast", "sweep": {"step": [1, {}]}}]})", "suite.json: methods[0].sweep.step[1]: expected a number, string or boolean"},
      {R"({"methods": [{"method": "raycast", "sweep": {"step": [1, 1]}}]})", "suite.json: methods[0].sweep.step[1]: 1 is listed twice"},
      {R"({"methods": [{"method": "raycast", "options": {"step": 1}, "sweep": {"step": [1, 2]}}]})",
       "suite.json: methods[0].sweep.step: also set in methods[0].options"},
      {R"({"methods": [{"method": "raycast", "options": {"step": 1}, "sweep": {"step.x": [1, 2]}}]})",
       "suite.json: methods[0].sweep.step.x: a part of the path is not an object"},
      {R"({"methods": [{"method": "raycast", "scenes": ["nope"]}]})", "suite.json: methods[0].scenes[0]: no scene named \"nope\" (the suite has ml, ml-mip)"},
      {R"({"methods": [{"method": "raycast", "scenes": "ml"}]})", "suite.json: methods[0].scenes: expected an array"},
      {R"({"methods": [{"method": "raycast", "scenes": ["ml", "ml"]}]})", "suite.json: methods[0].scenes[1]: \"ml\" is listed twice"},
      {R"({"methods": [{"method": "tet-slice"}]})", "suite.json: methods[0].method: tet-slice draws meshes and no scene"},
      // Method options are the method's own parser's: validate() names the entry and the key.
      {R"({"methods": [{"method": "raycast", "options": {"stpe": 1}}]})", "suite.json: methods[0]"},
      {R"({"methods": [{"method": "raycast", "sweep": {"step": [1, 99]}}]})", "suite.json: methods[0] (step=99)"},
      {R"({"methods": [{"method": "raycast"}, {"method": "raycast"}]})", "suite.json: methods[1]: scene ml: \"raycast\" default is also methods[0]'s"},
  };
  for (const auto& c : cases) {
    nlohmann::json doc = good_suite();
    doc.merge_patch(nlohmann::json::parse(c.patch));
    const std::string message = error_of(doc);
    EXPECT_THAT(message, HasSubstr(c.expected)) << c.patch;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
  // The option parsers' messages name the key too.
  nlohmann::json doc = good_suite();
  doc.merge_patch(nlohmann::json::parse(R"({"methods": [{"method": "raycast", "options": {"stpe": 1}}]})"));
  EXPECT_THAT(error_of(doc), HasSubstr("stpe"));
  EXPECT_EQ(error_of(good_suite()), "");
}

TEST(BenchSuite, ExpandsTheSweepProductSceneBySceneLastKeyFastest) {
  const Suite s = parse(good_suite());
  const std::vector<Point> points = expand(s);
  // ml: 2 steps x 2 precisions of slice3d, then raycast; ml-mip: raycast.
  ASSERT_EQ(points.size(), 6u);
  const std::vector<std::string> settings = {"precision=rgba8 step=1", "precision=rgba8 step=0.5",
                                             "precision=rgba16f step=1", "precision=rgba16f step=0.5"};
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(points[i].scene, 0u);
    EXPECT_EQ(points[i].method, "slice3d");
    EXPECT_EQ(points[i].setting, settings[i]);
    EXPECT_EQ(points[i].options["tf_size"], 256);  // the fixed options stay
    EXPECT_EQ(points[i].options["step"], points[i].params["step"]);
    EXPECT_EQ(points[i].params.size(), 2u);
  }
  EXPECT_EQ(points[1].options, nlohmann::json::parse(R"({"tf_size": 256, "step": 0.5, "precision": "rgba8"})"));
  EXPECT_EQ(points[4].series, "caster");
  EXPECT_EQ(points[4].setting, "default");
  EXPECT_TRUE(points[4].params.empty());
  EXPECT_EQ(points[5].scene, 1u);
  EXPECT_EQ(points[5].method, "raycast");
}

TEST(BenchSuite, SweepsNestedOptionPaths) {
  nlohmann::json doc = good_suite();
  doc["methods"] = nlohmann::json::parse(R"([{"method": "shearwarp", "options": {"contours": {"threshold": 0.1}},
      "sweep": {"contours.exponent": [2, 4, 8]}, "label": "sw"}])");
  const Suite s = parse(doc);
  const std::vector<Point> points = expand(s);
  ASSERT_EQ(points.size(), 6u);  // two volume scenes
  EXPECT_EQ(points[2].setting, "contours.exponent=8");
  EXPECT_EQ(points[2].options, nlohmann::json::parse(R"({"contours": {"threshold": 0.1, "exponent": 8}})"));
  EXPECT_EQ(points[2].params, nlohmann::json::parse(R"({"contours.exponent": 8})"));
  // The same nested key in options and in the sweep is ambiguous.
  doc["methods"][0]["sweep"] = {{"contours.threshold", {0.1, 0.2}}};
  EXPECT_THAT(error_of(doc), HasSubstr("methods[0].sweep.contours.threshold: also set in methods[0].options"));
}

TEST(BenchSuite, ShippedSuitesParseAndValidate) {
  register_all_methods();
  for (const char* name : {"default.json", "quick.json"}) {
    const Suite s = load_suite(plot_script().parent_path() / name);
    const std::vector<Point> points = expand(s);
    EXPECT_GT(points.size(), 10u) << name;
    validate(s, points);
  }
}

// Median of an odd count is the middle value, of an even count the mean of the middle two.
TEST(BenchStatistics, MedianMinMax) {
  const Statistics odd = statistics({5.0, 1.0, 3.0});
  EXPECT_EQ(odd.median, 3.0);
  EXPECT_EQ(odd.min, 1.0);
  EXPECT_EQ(odd.max, 5.0);
  const Statistics even = statistics({4.0, 1.0, 3.0, 10.0});
  EXPECT_EQ(even.median, 3.5);
  EXPECT_EQ(even.min, 1.0);
  EXPECT_EQ(even.max, 10.0);
  const Statistics one = statistics({7.25});
  EXPECT_EQ(one.median, 7.25);
  EXPECT_EQ(one.min, 7.25);
  EXPECT_EQ(one.max, 7.25);
  const Statistics ties = statistics({2.0, 2.0, 9.0, 2.0});
  EXPECT_EQ(ties.median, 2.0);
  EXPECT_THROW(statistics({}), InvariantError);
}

TEST(BenchStatistics, PooledErrorsAreTheRootMeanSquare) {
  ImageError a, b;
  a.rmse_lsb = 3.0;
  a.max_abs_lsb = 10.0;
  a.ssim = 0.9;
  a.fraction_above_4lsb = 0.2;
  b.rmse_lsb = 4.0;
  b.max_abs_lsb = 7.0;
  b.ssim = 0.7;
  b.non_finite = 2;
  const ImageError p = pool_errors({a, b});
  EXPECT_DOUBLE_EQ(p.rmse_lsb, std::sqrt(12.5));  // (9 + 16) / 2 over same-sized images
  EXPECT_DOUBLE_EQ(p.psnr_db, psnr_from_rmse_lsb(std::sqrt(12.5)));
  EXPECT_EQ(p.max_abs_lsb, 10.0);
  EXPECT_DOUBLE_EQ(p.ssim, 0.8);
  EXPECT_DOUBLE_EQ(p.fraction_above_4lsb, 0.1);
  EXPECT_EQ(p.non_finite, 2u);
}

// A constant offset of k LSB on every channel: RMSE = max = k, PSNR = 20 log10(255 / k); on flat
// images SSIM reduces to its luminance term (2 mu_x mu_y + C1) / (mu_x^2 + mu_y^2 + C1), the
// variance terms being (0 + C2) / (0 + C2).
TEST(BenchMetrics, ConstantOffsetOfKLsb) {
  for (double k : {1.0, 3.0, 5.0}) {
    const float base = 0.4f;
    const auto offset = static_cast<float>(k / 255.0);
    const Image reference(16, 12, glm::vec4(base)), actual(16, 12, glm::vec4(base + offset));
    const ImageError e = compare_images(actual, reference);
    // float storage: base + k/255 is off from the exact sum by at most half a float ulp (3e-8 at 0.4), 1e-5 LSB.
    EXPECT_NEAR(e.rmse_lsb, k, 1e-4) << k;
    EXPECT_NEAR(e.max_abs_lsb, k, 1e-4) << k;
    EXPECT_NEAR(e.psnr_db, 20.0 * std::log10(255.0 / k), 1e-3) << k;
    EXPECT_NEAR(e.alpha_rmse_lsb, k, 1e-4) << k;
    EXPECT_NEAR(e.alpha_max_lsb, k, 1e-4) << k;
    EXPECT_EQ(e.fraction_above_4lsb, k > 4 ? 1.0 : 0.0) << k;
    const double mx = 255.0 * (base + offset), my = 255.0 * base;
    const double c1 = 6.5025;
    EXPECT_NEAR(e.ssim, (2 * mx * my + c1) / (mx * mx + my * my + c1), 1e-9) << k;
    EXPECT_LT(e.ssim, 1.0);
  }
}

// Alpha is measured apart from colour: an offset on alpha alone gives alpha RMSE = max = k, the
// four-channel RMSE k / 2 (one channel of four), and an SSIM of 1 (SSIM is of r, g, b).
TEST(BenchMetrics, AlphaOnlyOffsetIsMeasuredSeparately) {
  const double k = 6.0;
  Image reference(8, 8, glm::vec4(0.2f, 0.3f, 0.4f, 0.5f)), actual = reference;
  for (auto& p : actual.pixels()) p.a += static_cast<float>(k / 255.0);
  const ImageError e = compare_images(actual, reference);
  EXPECT_NEAR(e.alpha_rmse_lsb, k, 1e-4);
  EXPECT_NEAR(e.alpha_max_lsb, k, 1e-4);
  EXPECT_NEAR(e.rmse_lsb, k / 2, 1e-4);
  EXPECT_NEAR(e.max_abs_lsb, k, 1e-4);
  EXPECT_EQ(e.ssim, 1.0);
  EXPECT_EQ(e.fraction_above_4lsb, 1.0);
}

Measurement sample_point(const std::string& status) {
  Measurement m;
  m.scene = "ml";
  m.method = "slice3d";
  m.series = "slice3d, \"quoted\"";
  m.setting = "step=0.5";
  m.params = {{"step", 0.5}};
  m.status = status;
  m.reason = status == "ok" ? "" : "scene.json: mode: no";
  m.frame_ms = {2.0, 1.5, 3.0};
  m.error.rmse_lsb = 0.0;
  m.error.psnr_db = psnr_from_rmse_lsb(0.0);
  m.method_bytes = 3 << 20;
  return m;
}

TEST(BenchWriters, JsonCsvAndMarkdownHoldEveryPoint) {
  RunInfo run;
  run.suite = "unit";
  run.cpu = "test cpu";
  run.references = {{"ml", "raycast step=0.05"}};
  const std::vector<Measurement> points = {sample_point("ok"), sample_point("skipped")};
  const nlohmann::json j = results_json(run, points);
  EXPECT_EQ(j["format"], "hvr-bench-results");
  EXPECT_EQ(j["run"]["machine"]["cpu"], "test cpu");
  for (const char* key : {"date", "hvr_version", "build_type", "threads", "gl", "command"})
    EXPECT_TRUE(j["run"].contains(key)) << key;
  ASSERT_EQ(j["points"].size(), 2u);
  EXPECT_EQ(j["points"][0]["error"]["psnr_db"], "inf");  // JSON has no infinity
  EXPECT_EQ(j["points"][0]["frame_ms"]["median"], 2.0);
  EXPECT_EQ(j["points"][0]["memory"]["method_bytes"], 3u << 20);
  EXPECT_EQ(j["points"][1]["status"], "skipped");
  EXPECT_EQ(j["scenes"][0]["reference"], "raycast step=0.05");
  const std::string csv = results_csv(points);
  EXPECT_EQ(csv.substr(0, csv.find('\n')).substr(0, 40), "scene,method,series,setting,status,prepa");
  EXPECT_THAT(csv, HasSubstr("ml,slice3d,\"slice3d, \"\"quoted\"\"\",step=0.5,ok,"));
  const std::string md = results_markdown(run, points);
  EXPECT_THAT(md, HasSubstr("## ml (reference: raycast step=0.05)"));
  EXPECT_THAT(md, HasSubstr("| slice3d, \"quoted\" | step=0.5 | 0.0 | 2.0 (1.5-3.0) | 0.000 |"));
  EXPECT_THAT(md, HasSubstr("- skipped: slice3d, \"quoted\" step=0.5: scene.json: mode: no"));
}

struct Result {
  int code;
  std::string err;
};

Result run_hvr(const std::string& args, const std::filesystem::path& dir) {
  const std::string cmd = std::string(HVR_BINARY) + " " + args + " >" + (dir / "out.txt").string() + " 2>" +
                          (dir / "err.txt").string();
  const int status = std::system(cmd.c_str());
  std::ifstream in(dir / "err.txt");
  std::stringstream s;
  s << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, s.str()};
}

TEST(BenchCli, RunsATinySuiteAndWritesParsableResults) {
  const auto dir = test::fresh_test_dir("bench");
  const nlohmann::json suite = {
      {"frames", 2}, {"warmups", 1},
      {"scenes", {{{"name", "ml"}, {"scene", tiny_scene()}, {"reference", {{"method", "raycast"}, {"options", {{"step", 0.1}}}}}}}},
      {"methods", {{{"method", "raycast"}, {"sweep", {{"step", {1, 0.5}}}}}, {{"method", "gl-iso"}}}}};
  test::write_file(dir / "suite.json", suite.dump());
  const Result r = run_hvr("bench " + (dir / "suite.json").string() + " -o " + (dir / "out").string() + " --no-plots", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("bench 3/3 ml gl-iso default"));
  std::ifstream in(dir / "out" / "results.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["format"], "hvr-bench-results");
  for (const char* key : {"machine", "gl", "build_type", "threads", "date", "hvr_version"})
    EXPECT_TRUE(j["run"].contains(key)) << key;
  EXPECT_EQ(j["run"]["frames"], 2);
  ASSERT_EQ(j["points"].size(), 3u);
  for (int i = 0; i < 2; ++i) {
    const auto& p = j["points"][i];
    EXPECT_EQ(p["status"], "ok") << p.dump();
    EXPECT_GT(p["frame_ms"]["median"].get<double>(), 0.0);
    EXPECT_GT(p["counters"]["samples"].get<double>(), 0.0);
    EXPECT_GT(p["memory"]["peak_rss_bytes"].get<double>(), 0.0);
    EXPECT_TRUE(p["error"]["rmse_lsb"].is_number());
  }
  // gl-iso draws mode iso only: the dvr scene is recorded as skipped, with the reason.
  EXPECT_EQ(j["points"][2]["status"], "skipped");
  EXPECT_THAT(j["points"][2]["reason"].get<std::string>(), HasSubstr("iso"));
  std::ifstream csv(dir / "out" / "results.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_THAT(header, HasSubstr("scene,method,series,setting,status,prepare_ms,frame_ms_median"));
  EXPECT_TRUE(std::filesystem::exists(dir / "out" / "results.md"));
}

TEST(BenchCli, BadSuiteExitsTwoWithOneLine) {
  const auto dir = test::fresh_test_dir("bench");
  const nlohmann::json suite = {{"scenes", {{{"name", "ml"}, {"scene", tiny_scene()}}}},
                                {"methods", {{{"method", "raycast"}, {"swep", {{"step", {1}}}}}}}};
  test::write_file(dir / "suite.json", suite.dump());
  const Result r = run_hvr("bench " + (dir / "suite.json").string() + " -o " + (dir / "out").string(), dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("suite.json: methods[0]: unknown key \"swep\" (did you mean \"sweep\"?)"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "out" / "results.json"));
}

}  // namespace
}  // namespace hvr::app::bench
