// The hvr command: exit codes, one-line errors, complete output files.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/io/volume_io.h"
#include "core/metrics.h"
#include "tests/support/cli.h"

namespace {

using ::testing::HasSubstr;


std::filesystem::path tmp_dir(const std::string& name) {
  const auto dir = std::filesystem::path(HVR_TEST_TMP) / "cli" / name;
  std::filesystem::create_directories(dir);
  return dir;
}


using Result = hvr::test::CliResult;
using hvr::test::lines;
using hvr::test::slurp;

Result run(const std::string& args, const std::string& name) { return hvr::test::run_hvr(args, tmp_dir(name)); }


TEST(Cli, RendersTheBuiltInSceneAndWritesTheImage) {
  const auto dir = tmp_dir("render");
  const auto png = dir / "ml.png";
  std::filesystem::remove(png);
  const Result r = run("render -o " + png.string() + " --set image.width=48 --set image.height=40 --stats", "render");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("\"method\":\"raycast\""));
  const hvr::Image image = hvr::io::read_image(png);
  EXPECT_EQ(image.width(), 48);
  EXPECT_EQ(image.height(), 40);
  // No temporary files left behind.
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.path().extension() == ".png";
  EXPECT_EQ(files, 1);
}

TEST(Cli, BadSceneKeyExitsTwoWithOneLine) {
  const auto dir = tmp_dir("badkey");
  std::ofstream(dir / "scene.json") << R"({"volume": {"phantom": "blob", "size": 8}, "method": {"name": "raycast", "slises": 3}})";
  const Result r = run("render " + (dir / "scene.json").string() + " -o " + (dir / "x.png").string(), "badkey");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("scene.json: method: unknown key \"slises\""));
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x.png"));
}

TEST(Cli, MissingVolumeFileExitsTwo) {
  const auto dir = tmp_dir("missing");
  std::ofstream(dir / "scene.json") << R"({"volume": {"file": "nowhere.nii.gz"}})";
  const Result r = run("render " + (dir / "scene.json").string() + " -o " + (dir / "x.png").string(), "missing");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("nowhere.nii.gz"));
  EXPECT_EQ(lines(r.err), 1) << r.err;
}

TEST(Cli, BadOverrideAndUnknownMethodExitTwo) {
  Result r = run("render --stats --set camera.zoom=0", "override");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("camera.zoom"));
  r = run("render --stats --method nosuch", "method");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("unknown method \"nosuch\""));
  r = run("info " + (tmp_dir("info") / "nothing.nrrd").string(), "info");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("nothing.nrrd"));
  r = run("render --stats --gl vulkan", "glkind");
  EXPECT_EQ(r.code, 2);
  EXPECT_THAT(r.err, HasSubstr("--gl"));
  r = run("render --stats --method slice3d --set mode=iso", "slice3d_iso");
  if (r.code == 1) {  // a machine without any GL context says so
    EXPECT_THAT(r.err, HasSubstr("no OpenGL context"));
  } else {
    EXPECT_EQ(r.code, 2);
    EXPECT_THAT(r.err, HasSubstr("mode: slice3d renders dvr and mip"));
  }
  r = run("frobnicate", "subcommand");
  EXPECT_EQ(r.code, 2);
}

TEST(Cli, InfoReportsNonFiniteVoxels) {
  const auto dir = tmp_dir("info_nan");
  hvr::Volume v(glm::ivec3(4, 3, 2), hvr::ScalarType::kFloat32, glm::dvec3(1, 2, 3));
  v.set_value(0, std::nan(""));
  v.set_value(1, INFINITY);
  v.set_value(2, 7.5);
  hvr::io::write_volume(v, dir / "v.nrrd");
  const Result r = run("info " + (dir / "v.nrrd").string(), "info_nan");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("4 x 3 x 2"));
  EXPECT_THAT(r.out, HasSubstr("1 NaN, 1 +Inf, 0 -Inf"));
  EXPECT_THAT(r.out, HasSubstr("0 .. 7.5"));
}

TEST(Cli, CompareReportsTheReferenceError) {
  const Result r = run("compare --set image.width=32 --set image.height=32 --frames 1 --reference-step 0.25", "compare");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("raycast"));
  EXPECT_THAT(r.out, HasSubstr("errors against: raycast-analytic"));
}

// The hybrid method from the command line: --stats carries the paper's Table 1 columns, and compare
// lists it against the full ray cast at its own step, where it must be exact (docs/hybrid.md; the
// image tests hold it to 1/255, so a non-zero RMSE here would be a regression, not noise).
TEST(Cli, HybridStatsAndCompare) {
  const Result info = run("info --gl", "hybrid-info");
  if (info.code != 0 || info.out.find("OpenGL") == std::string::npos) GTEST_SKIP() << "no GL context: " << info.err;
  const Result r = run("render --method hybrid --set image.width=48 --set image.height=48 --stats", "hybrid-render");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* key : {"\"texture\"", "\"readback\"", "\"rays\":", "\"tables\"", "\"slices\""})
    EXPECT_THAT(r.out, HasSubstr(key));
  const Result c = run("compare --methods hybrid --reference raycast --reference-step 0.25 --set image.width=48 "
                       "--set image.height=48 --frames 1",
                       "hybrid-compare");
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_THAT(c.out, HasSubstr("hybrid"));
  EXPECT_THAT(c.out, HasSubstr("0.000      0.00      inf"));  // rmse, max, PSNR
}

// --memory-budget: a scene whose volume does not fit is one input-error line, exit 2, and no file.
TEST(Cli, MemoryBudgetRefusesLargeVolumes) {
  const auto png = tmp_dir("budget") / "out.png";
  std::filesystem::remove(png);
  const Result r = run("--memory-budget 1M render --set volume.size=100 -o " + png.string(), "budget");
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_THAT(r.err, HasSubstr("memory budget of 1048576"));
  EXPECT_FALSE(std::filesystem::exists(png));
  const Result bad = run("--memory-budget lots render -o " + png.string(), "budget-bad");
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr("--memory-budget"));
}

// SIGTERM at any moment of a run that writes a large image: afterwards the image is either absent
// or complete (readable at its full size), and no temporary file is left beside it.
TEST(Cli, InterruptedRunLeavesNoPartialImage) {
  const auto dir = tmp_dir("interrupt");
  const auto exr = dir / "big.exr";
  bool saw_complete = false, saw_absent = false;
  for (const int delay_ms : {150, 300, 450, 600, 800, 1000, 1300, 1700}) {
    std::filesystem::remove(exr);
    const pid_t pid = fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string out = exr.string();
      execl(HVR_BINARY, HVR_BINARY, "render", "--set", "image.width=2048", "--set", "image.height=2048", "--set",
            "method.step=4", "-o", out.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    usleep(static_cast<useconds_t>(delay_ms) * 1000);
    kill(pid, SIGTERM);
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    int others = 0;
    for (const auto& e : std::filesystem::directory_iterator(dir)) others += e.path() != exr;
    EXPECT_EQ(others, 0) << "a temporary file was left after " << delay_ms << " ms";
    if (std::filesystem::exists(exr)) {
      const hvr::Image image = hvr::io::read_image(exr);
      EXPECT_EQ(image.width(), 2048);
      EXPECT_EQ(image.height(), 2048);
      saw_complete = true;
    } else {
      saw_absent = true;
    }
  }
  EXPECT_TRUE(saw_absent) << "no run was interrupted: the delays are too long for this machine";
  (void)saw_complete;  // whether some run finished first depends on the machine's speed
}

// The new methods' refusals and a scene number beyond double: one line naming what is wrong, exit 2.
// shearwarp on the labelled Shepp-Logan phantom: two objects with their own compositing and LUT
// modes, two-level rendering, a clip plane whose voxels keep their own opacity and LUT; compare
// includes it, and --stats reports the extraction.
TEST(Cli, ShearWarpObjectsClippingAndCompare) {
  const auto dir = tmp_dir("shearwarp");
  const auto scene = dir / "objects.json";
  std::ofstream(scene) << R"({
    "volume": {"phantom": "shepp-logan", "size": 48},
    "image": {"width": 64, "height": 64},
    "shading": {},
    "method": {"name": "shearwarp", "global": "dvr",
      "objects": [
        {"name": "skull", "labels": [1, 2], "extract": "iso", "iso": 0.1, "composite": "surface", "lut": "contour",
         "opacity": 0.6, "clipped": {"lut": "outline", "opacity": 0.3, "outline_opacity": true}},
        {"name": "brain", "labels": [3, 4, 5, 6, 7, 8, 9, 10], "composite": "mip"}],
      "clip_planes": [{"normal": [0, 0, 1], "offset": 0.2}]}
  })";
  const auto png = dir / "objects.png";
  const Result r = run("render " + scene.string() + " -o " + png.string() + " --stats", "shearwarp-render");
  ASSERT_EQ(r.code, 0) << r.err;
  for (const char* key : {"\"extracted_voxels\"", "\"voxels:skull\"", "\"voxels:brain\"", "\"shear\"", "\"warp\""})
    EXPECT_THAT(r.out, HasSubstr(key));
  const hvr::Image image = hvr::io::read_image(png);
  double alpha = 0.0;
  for (const auto& p : image.pixels()) alpha += p.a;
  EXPECT_GT(alpha, 100.0);  // something was drawn
  const Result c = run("compare --methods shearwarp --reference raycast --reference-step 0.25 --set image.width=48 "
                       "--set image.height=48 --frames 1",
                       "shearwarp-compare");
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_THAT(c.out, HasSubstr("shearwarp"));
}

TEST(Cli, NewMethodsAndScenesRefuseBadInputWithOneLine) {
  const auto dir = tmp_dir("refusals");
  const auto huge = dir / "huge.json";
  std::ofstream(huge) << R"({"image": {"width": 2e400}})";
  const std::pair<std::string, std::string> cases[] = {
      {"render --method hybrid --set mode=\"mip\" -o x.png", "mode: hybrid renders dvr and iso"},
      {"render --method sweep --set camera.projection=\"perspective\" --set camera.eye=[0,0,0.1] -o x.png",
       "camera: part of the volume is behind the eye"},
      {"render --method sweep --set method.normals=\"sobel\" -o x.png", "method.normals"},
      {"render --method hybrid --set method.far_over_near=0.5 -o x.png", "method.far_over_near"},
      {"render " + huge.string() + " -o x.png", "huge.json: not valid JSON"},
      {"render --method shearwarp --set 'method.objects=[{\"labels\": [1]}]' -o x.png", "has no volume.labels"},
      {"render --method shearwarp --set 'method.objects=[{\"composite\": \"mip\", \"lut\": \"outline\"}]' -o x.png",
       "method.objects[0].lut"},
      {"render --method shearwarp --set camera.projection=\"perspective\" -o x.png", "shearwarp renders parallel projections"},
      {"render --method shearwarp --set 'method.series=[\"missing.nrrd\"]' --set method.series_index=1 -o x.png",
       "missing.nrrd"},
  };
  int n = 0;
  for (const auto& [args, phrase] : cases) {
    const Result r = run(args, "refusals-" + std::to_string(n++));
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_EQ(lines(r.err), 1) << args << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr(phrase)) << args;
  }
}

// Meshes from the command line: a mesh file through info, render with tet-raycast and compare
// (tet-slice against the exact tet-raycast, when GL is there), and the mismatch errors.
TEST(Cli, MeshFilesRenderCompareAndRefuseVolumeMethods) {
  const auto dir = tmp_dir("mesh");
  const auto vtk = dir / "cube.vtk";
  // Two tetrahedra would do; a hexahedron split by the reader shows the split is counted.
  std::ofstream(vtk) << "# vtk DataFile Version 3.0\ncube\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                        "POINTS 8 float\n-1 -1 -1 1 -1 -1 1 1 -1 -1 1 -1 -1 -1 1 1 -1 1 1 1 1 -1 1 1\n"
                        "CELLS 1 9\n8 0 1 2 3 4 5 6 7\nCELL_TYPES 1\n12\n"
                        "POINT_DATA 8\nSCALARS f float 1\nLOOKUP_TABLE default\n0 1 2 3 4 5 6 7\n";
  const Result info = run("info " + vtk.string(), "mesh-info");
  ASSERT_EQ(info.code, 0) << info.err;
  EXPECT_THAT(info.out, HasSubstr("tetrahedra"));
  EXPECT_THAT(info.out, HasSubstr("range:      0 .. 7"));
  const auto scene = dir / "mesh.json";
  std::ofstream(scene) << R"({"mesh": {"file": "cube.vtk"}, "image": {"width": 24, "height": 24},
                              "camera": {"azimuth": 30, "elevation": 20}, "method": {"name": "tet-raycast"}})";
  const auto png = dir / "mesh.png";
  const Result r = run("render " + scene.string() + " -o " + png.string() + " --stats", "mesh-render");
  ASSERT_EQ(r.code, 0) << r.err;
  const hvr::Image image = hvr::io::read_image(png);
  double alpha = 0.0;
  for (const auto& p : image.pixels()) alpha += p.a;
  EXPECT_GT(alpha, 10.0);  // the default grey ramp makes the cube visible
  const Result wrong = run("render " + scene.string() + " --method raycast -o " + png.string(), "mesh-wrong");
  EXPECT_EQ(wrong.code, 2);
  EXPECT_EQ(lines(wrong.err), 1) << wrong.err;
  EXPECT_THAT(wrong.err, HasSubstr("method raycast renders volumes, and the scene has a mesh"));
  const Result other = run("render --method tet-raycast -o " + png.string(), "mesh-other");
  EXPECT_EQ(other.code, 2);
  EXPECT_THAT(other.err, HasSubstr("method tet-raycast renders tetrahedral meshes"));
  const Result gl = run("info --gl", "mesh-gl");
  if (gl.code != 0 || gl.out.find("OpenGL") == std::string::npos) return;
  const Result c = run("compare " + scene.string() + " --frames 1", "mesh-compare");
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_THAT(c.out, HasSubstr("tet-slice"));
  EXPECT_THAT(c.out, HasSubstr("errors against: tet-raycast (exact)"));
}

}  // namespace

// The demo's tables and its bench-style results describe the same renders: one results.csv row per
// row of the per-mode tables, every error finite (a NaN image or a lost row would show here).
TEST(Cli, DemoWritesTheSheetTablesAndResultsForTheSameRenders) {
  const auto dir = tmp_dir("demo");
  std::filesystem::remove_all(dir / "out");
  const Result r = run("demo --size 9 --image 32 --frames 1 -o " + (dir / "out").string(), "demo");
  ASSERT_EQ(r.code, 0) << r.err;
  const hvr::Image sheet = hvr::io::read_image(dir / "out" / "sheet.png");
  EXPECT_GT(sheet.width(), 32);
  int table_rows = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir / "out"))
    if (e.path().filename().string().ends_with("_table.csv")) table_rows += lines(slurp(e.path())) - 1;
  const std::string csv = slurp(dir / "out" / "results.csv");
  EXPECT_GT(table_rows, 20);
  EXPECT_EQ(lines(csv) - 1, table_rows);
  EXPECT_EQ(csv.find("nan"), std::string::npos) << csv;
  EXPECT_FALSE(slurp(dir / "out" / "results.json").empty());
}
