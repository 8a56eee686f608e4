// Clip-plane convolution (002 §4): the GL passes against the CPU filters and analytic answers, the
// sampled plane against the ray caster's trilinear field, `hvr slice` on the command line, and the
// embedded view against slice3d's clipped rendering.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <sys/wait.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/image_filters.h"
#include "core/io/volume_io.h"
#include "gl/convolution.h"
#include "raycast/ray_march.h"
#include "tests/support/cli.h"
#include "tests/support/gl.h"

namespace hvr {

// Test names print the filter rather than the struct's bytes (found by ADL, so not in the anonymous namespace).
void PrintTo(const FilterSpec& s, std::ostream* os);
void PrintTo(const FilterSpec& s, std::ostream* os) {
  *os << to_string(s.kind) << " sigma " << s.sigma << " radius " << s.radius
      << (s.zero_crossings ? " zero crossings" : "");
}

namespace {

using test::context_missing;
using ::testing::HasSubstr;

float max_abs_difference(const GreyImage& a, const GreyImage& b) {
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  float worst = 0.0f;
  for (std::size_t i = 0; i < a.values.size(); ++i) worst = std::max(worst, std::abs(a.values[i] - b.values[i]));
  return worst;
}

float max_abs(const GreyImage& a) {
  float m = 0.0f;
  for (const float v : a.values) m = std::max(m, std::abs(v));
  return m;
}

GreyImage synthetic(int w, int h, float (*f)(int x, int y)) {
  GreyImage image(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) image.at(x, y) = f(x, y);
  return image;
}

GreyImage gl_filter(const GreyImage& image, const FilterSpec& spec) {
  gl::PlaneConvolver convolver(gl::ContextKind::kAuto);
  FrameStats stats;
  return convolver.filter(image, spec, stats);
}

FilterSpec spec_of(FilterKind kind, double sigma = 1.0, int radius = 1, bool zero_crossings = false) {
  FilterSpec s;
  s.kind = kind;
  s.sigma = sigma;
  s.radius = radius;
  s.zero_crossings = zero_crossings;
  return s;
}

// ---------------------------------------------------------------------------------------------
// Synthetic images with known answers. Integer-valued inputs keep every intermediate exact in
// float, so the analytic answer is exact for both implementations.

TEST(Convolution, SobelOfARampIsItsSlope) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const GreyImage ramp = synthetic(48, 40, [](int x, int y) { return float(3 * x + 2 * y); });
  const GreyImage cpu = sobel_magnitude(ramp), gpu = gl_filter(ramp, spec_of(FilterKind::kSobel));
  for (int y = 1; y + 1 < ramp.height; ++y)
    for (int x = 1; x + 1 < ramp.width; ++x) {
      ASSERT_EQ(cpu.at(x, y), std::sqrt(13.0f)) << x << "," << y;
      ASSERT_EQ(gpu.at(x, y), std::sqrt(13.0f)) << x << "," << y;
    }
  // Clamped to edge, the border's one-sided difference is half: gx = 3/2 in column 0.
  EXPECT_EQ(cpu.at(0, 5), std::sqrt(1.5f * 1.5f + 4.0f));
  EXPECT_EQ(max_abs_difference(cpu, gpu), 0.0f);
}

TEST(Convolution, LaplacianOfAQuadraticIsConstant) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const GreyImage q = synthetic(40, 36, [](int x, int y) { return float(x * x + 2 * y * y); });
  const GreyImage cpu = laplacian(q), gpu = gl_filter(q, spec_of(FilterKind::kLaplacian));
  for (int y = 1; y + 1 < q.height; ++y)
    for (int x = 1; x + 1 < q.width; ++x) {
      ASSERT_EQ(cpu.at(x, y), 6.0f) << x << "," << y;
      ASSERT_EQ(gpu.at(x, y), 6.0f) << x << "," << y;
    }
  EXPECT_EQ(max_abs_difference(cpu, gpu), 0.0f);
}

TEST(Convolution, BlurOfAConstantIsTheConstant) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const GreyImage c(37, 29, 0.7f);
  for (const FilterSpec& spec : {spec_of(FilterKind::kBlur, 0.6), spec_of(FilterKind::kBlur, 3.0),
                                 spec_of(FilterKind::kBox, 1.0, 1), spec_of(FilterKind::kBox, 1.0, 5)}) {
    // Each pass adds 2R + 1 rounded products, and the float taps sum to 1 within (2R + 1) ulp:
    // a bound of 2 (2R + 1) ulp of 0.7 per pass, two passes. Measured: at most 6e-8 (one ulp).
    const int taps = spec.kind == FilterKind::kBox ? 2 * spec.radius + 1 : 2 * int(std::ceil(3 * spec.sigma)) + 1;
    const float bound = 2.0f * 2.0f * float(taps) * 0.7f * 1.2e-7f;
    const GreyImage cpu = apply_filter(c, spec), gpu = gl_filter(c, spec);
    for (std::size_t i = 0; i < c.values.size(); ++i) {
      ASSERT_NEAR(cpu.values[i], 0.7f, bound) << to_string(spec.kind) << " " << i;
      ASSERT_NEAR(gpu.values[i], 0.7f, bound) << to_string(spec.kind) << " " << i;
    }
  }
}

TEST(Convolution, MedianRemovesOutliers) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  GreyImage spike(24, 20, 0.25f);
  spike.at(7, 9) = 5.0f;
  GreyImage block(24, 20, 0.25f);  // 4 of a 5x5 window's 25 values: under half, so removed too
  for (int y = 9; y < 11; ++y)
    for (int x = 7; x < 9; ++x) block.at(x, y) = -3.0f;
  const GreyImage flat(24, 20, 0.25f);
  EXPECT_EQ(max_abs_difference(median(spike, 1), flat), 0.0f);
  EXPECT_EQ(max_abs_difference(gl_filter(spike, spec_of(FilterKind::kMedian, 1.0, 1)), flat), 0.0f);
  EXPECT_EQ(max_abs_difference(median(block, 2), flat), 0.0f);
  EXPECT_EQ(max_abs_difference(gl_filter(block, spec_of(FilterKind::kMedian, 1.0, 2)), flat), 0.0f);
  // A 3x3 median keeps a 2x2 block's corner pixels' neighbours: 4 of 9 is under half as well, but a
  // 3x3 block (9 of 9 at its centre) stays. The median is a selection, so GL equals CPU exactly.
  GreyImage big(24, 20, 0.25f);
  for (int y = 5; y < 8; ++y)
    for (int x = 5; x < 8; ++x) big.at(x, y) = 2.0f;
  EXPECT_EQ(median(big, 1).at(6, 6), 2.0f);
  EXPECT_EQ(max_abs_difference(median(big, 1), gl_filter(big, spec_of(FilterKind::kMedian, 1.0, 1))), 0.0f);
}

TEST(Convolution, LogOfAQuadraticIsItsLaplacian) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  // The Gaussian is symmetric and sums to 1, so it maps x^2 + y^2 to x^2 + y^2 + 2 var: the
  // Laplacian after it is 4 wherever no tap reaches the border.
  const GreyImage q = synthetic(32, 32, [](int x, int y) { return float(x * x + y * y); });
  const FilterSpec spec = spec_of(FilterKind::kLog, 1.2);
  const GreyImage cpu = apply_filter(q, spec), gpu = gl_filter(q, spec);
  const int r = int(std::ceil(3 * spec.sigma)) + 1;
  float worst = 0.0f;
  for (int y = r; y + r < q.height; ++y)
    for (int x = r; x + r < q.width; ++x)
      worst = std::max({worst, std::abs(cpu.at(x, y) - 4.0f), std::abs(gpu.at(x, y) - 4.0f)});
  // The blurred values reach 2 * 31^2 ~ 1922, where a float ulp is 1.2e-4; the Laplacian's five
  // terms cancel to 4, keeping their rounding (a few ulp of ~2000). Measured: 9.8e-4; gate 2e-3.
  EXPECT_LE(worst, 2e-3f);
}

TEST(Convolution, ZeroCrossingsOfACubicMarkOneColumn) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  // f = (x - 15.25)^3: the discrete Laplacian is 6 (x - 15.25) exactly (values are multiples of
  // 1/64 well inside float's exact range), negative up to x = 15, positive from x = 16; x = 15
  // is nearer zero (-1.5 against 4.5), so column 15 is marked. Clamped to edge, the border columns
  // see one-sided differences, f(1) - f(0) = 653 at x = 0 and f(30) - f(31) = -697 at x = 31, so
  // columns 1 (-85.5) and 30 (88.5) are marked too, as the nearer sides of those crossings.
  const GreyImage cubic = synthetic(32, 12, [](int x, int) {
    const float d = float(x) - 15.25f;
    return d * d * d;
  });
  const FilterSpec spec = spec_of(FilterKind::kLaplacian, 1.0, 1, true);
  const GreyImage cpu = apply_filter(cubic, spec), gpu = gl_filter(cubic, spec);
  for (int y = 0; y < cubic.height; ++y)
    for (int x = 0; x < cubic.width; ++x) {
      const float expected = x == 1 || x == 15 || x == 30 ? 1.0f : 0.0f;
      ASSERT_EQ(cpu.at(x, y), expected) << x << "," << y;
      ASSERT_EQ(gpu.at(x, y), expected) << x << "," << y;
    }
  // A threshold above the interior crossing's step (6) and below the border ones' (738, 786)
  // keeps only the border marks.
  FilterSpec high = spec;
  high.threshold = 6.5f;
  const GreyImage cpu_high = apply_filter(cubic, high), gpu_high = gl_filter(cubic, high);
  for (int y = 0; y < cubic.height; ++y)
    for (int x = 0; x < cubic.width; ++x) {
      const float expected = x == 1 || x == 30 ? 1.0f : 0.0f;
      ASSERT_EQ(cpu_high.at(x, y), expected) << x << "," << y;
      ASSERT_EQ(gpu_high.at(x, y), expected) << x << "," << y;
    }
}

// ---------------------------------------------------------------------------------------------
// The sampled plane of a phantom.

Scene marschner_lobb(int size) { return test::phantom_scene("marschner-lobb", size, 64); }

// Pass 1 on the CPU: the ray caster's trilinear field at each pixel centre, clamped to the box.
GreyImage trilinear_plane(const Scene& scene, const gl::PlaneGrid& grid) {
  const Volume& v = *scene.volume;
  const raycast::GridField field(v, scene.window, false);
  GreyImage out(grid.width, grid.height);
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x) {
      const glm::dvec3 q = (grid.world(x, y) - v.origin()) / v.spacing();
      out.at(x, y) = field.sample(glm::clamp(q, glm::dvec3(0.0), glm::dvec3(v.dims() - 1)));
    }
  return out;
}

GreyImage gl_plane(const Scene& scene, const gl::PlaneGrid& grid, const FilterSpec& spec) {
  gl::PlaneConvolver convolver(gl::ContextKind::kAuto);
  convolver.prepare(scene);
  FrameStats stats;
  return convolver.sample_and_filter(grid, spec, stats);
}

const char* const kOblique = "0.1,0.2,0.05,1,2,3";

TEST(ConvolutionPlane, SampledPlaneMatchesTheTrilinearField) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = marschner_lobb(41);
  const Volume& v = *scene.volume;
  for (const char* text : {kOblique, "z=0.3", "x=1", "-0.3,0.1,0,1,0,0.2"}) {
    const gl::PlaneGrid grid =
        gl::make_plane_grid(gl::parse_plane(text, v.world_min(), v.world_max(), "p"), v, {}, "p");
    const GreyImage gpu = gl_plane(scene, grid, {}), cpu = trilinear_plane(scene, grid);
    // Pass 1 interpolates as the CPU does (same cell, same lerp order, float weights); only the
    // position differs: float in the shader (~2^-24 relative rounding of positions up to 40
    // voxels, a few 1e-6 voxel per term), double here, times slopes below ~0.3 per voxel.
    // Measured: max 1.0e-6 (oblique), 0 to 1.8e-7 (the others; llvmpipe, Mesa 22.3.6). Gate 4e-6.
    EXPECT_LE(max_abs_difference(gpu, cpu), 4e-6f) << text;
  }
}

TEST(ConvolutionPlane, AxisPlanePixelsSitOnVoxelCentres) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = marschner_lobb(17);
  const Volume& v = *scene.volume;
  // z = 0.75 of 16 cells is voxel plane 12; image +x is world +x, image up world +y.
  const gl::PlaneGrid grid =
      gl::make_plane_grid(gl::parse_plane("z=0.75", v.world_min(), v.world_max(), "p"), v, {}, "p");
  ASSERT_EQ(grid.width, 17);
  ASSERT_EQ(grid.height, 17);
  const GreyImage gpu = gl_plane(scene, grid, {});
  const std::vector<float> s = normalised_samples(v, scene.window);
  float worst = 0.0f;
  for (int y = 0; y < 17; ++y)
    for (int x = 0; x < 17; ++x) worst = std::max(worst, std::abs(gpu.at(x, y) - s[v.index(x, 16 - y, 12)]));
  // Texel centres up to the rounding of the float index position (~1e-6 voxel). Measured 0; gate 1e-6.
  EXPECT_LE(worst, 1e-6f);
}

class ConvolutionFilters : public ::testing::TestWithParam<FilterSpec> {};

TEST_P(ConvolutionFilters, GlMatchesCpuOnThePhantomPlane) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const FilterSpec spec = GetParam();
  const Scene scene = marschner_lobb(41);
  const Volume& v = *scene.volume;
  const gl::PlaneGrid grid =
      gl::make_plane_grid(gl::parse_plane(kOblique, v.world_min(), v.world_max(), "p"), v, {}, "p");
  // The filter alone: the CPU filters GL's own pass 1, so only the filter passes differ.
  const GreyImage plane = gl_plane(scene, grid, {});
  const GreyImage gpu = gl_plane(scene, grid, spec), cpu = apply_filter(plane, spec);
  const float difference = max_abs_difference(gpu, cpu);
  const std::string what = std::string(to_string(spec.kind)) + (spec.zero_crossings ? " zero crossings" : "");
  if (spec.kind == FilterKind::kMedian || spec.kind == FilterKind::kNone) {
    EXPECT_EQ(difference, 0.0f) << what;  // selection only: no arithmetic to round
  } else if (spec.zero_crossings) {
    // Marks are 0 or 1; a rounding difference in the response can flip a mark only where it is
    // within rounding of zero or of a tie. Measured: no flip. Gate: none.
    EXPECT_EQ(difference, 0.0f) << what;
  } else {
    // The same sums in the same order. Measured: 0 for every filter (llvmpipe keeps the order and
    // fuses nothing). A GPU may fuse a multiply and add (one rounding instead of two), about an ulp
    // of the terms per tap, up to 2R + 1 = 13 taps here: gate 2e-6 of the largest response.
    EXPECT_LE(difference, 2e-6f * std::max(max_abs(cpu), 1e-6f)) << what;
  }
}

INSTANTIATE_TEST_SUITE_P(Toolbox, ConvolutionFilters,
                         ::testing::Values(spec_of(FilterKind::kNone), spec_of(FilterKind::kSobel),
                                           spec_of(FilterKind::kMedian, 1.0, 1), spec_of(FilterKind::kMedian, 1.0, 2),
                                           spec_of(FilterKind::kLaplacian), spec_of(FilterKind::kLog, 1.5),
                                           spec_of(FilterKind::kLog, 1.5, 1, true), spec_of(FilterKind::kBlur, 2.0),
                                           spec_of(FilterKind::kBox, 1.0, 3)),
                         [](const ::testing::TestParamInfo<FilterSpec>& param_info) {
                           return std::string(to_string(param_info.param.kind)) + std::to_string(param_info.index);
                         });

TEST(ConvolutionPlane, PlaneOutsideTheBoxIsAnInputError) {
  const Scene scene = marschner_lobb(9);
  const Volume& v = *scene.volume;
  const auto grid = [&](const std::string& text) {
    return gl::make_plane_grid(gl::parse_plane(text, v.world_min(), v.world_max(), "--plane"), v, {}, "--plane");
  };
  EXPECT_THROW(grid("0,0,1.5,0,0,1"), InputError);
  EXPECT_THROW(grid("z=1.2"), InputError);
  EXPECT_THROW(grid("0,0,0,0,0,0"), InputError);
  EXPECT_THROW(grid("w=0.5"), InputError);
  EXPECT_THROW(grid("0,0,0,1,nan,0"), InputError);
  EXPECT_NO_THROW(grid("0,0,1,0,0,1"));  // on the face: the face itself
}

TEST(ConvolutionPlane, FilterSpecErrors) {
  const auto message = [](const FilterSpec& spec) {
    try {
      validate(spec, "--filter");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_THAT(message(spec_of(FilterKind::kMedian, 1.0, 3)), HasSubstr("median radius 3 is not 1 (3x3) or 2 (5x5)"));
  EXPECT_THAT(message(spec_of(FilterKind::kBlur, 0.0)), HasSubstr("sigma 0.000000 is outside (0, 16]"));
  EXPECT_THAT(message(spec_of(FilterKind::kLog, 17.0)), HasSubstr("is outside (0, 16]"));
  EXPECT_THAT(message(spec_of(FilterKind::kBox, 1.0, 49)), HasSubstr("box radius 49 is outside [1, 48]"));
  EXPECT_THAT(message(spec_of(FilterKind::kSobel, 1.0, 1, true)),
              HasSubstr("zero crossings are for laplacian and log"));
  FilterSpec negative = spec_of(FilterKind::kLog, 1.0, 1, true);
  negative.threshold = -1.0f;
  EXPECT_THAT(message(negative), HasSubstr("threshold"));
  EXPECT_EQ(message(spec_of(FilterKind::kMedian, 1.0, 2)), "");
  EXPECT_THROW(parse_filter_kind("gauss", "--filter"), InputError);
}

// ---------------------------------------------------------------------------------------------
// The command line.


std::filesystem::path tmp_dir(const std::string& name) {
  const auto dir = std::filesystem::path(HVR_TEST_TMP) / "slice" / name;
  std::filesystem::create_directories(dir);
  return dir;
}


using Result = test::CliResult;
using test::lines;
using test::slurp;

Result run(const std::string& args, const std::filesystem::path& dir) { return test::run_hvr(args, dir); }


std::filesystem::path write_scene(const std::filesystem::path& dir, const std::string& json) {
  std::ofstream(dir / "scene.json") << json;
  return dir / "scene.json";
}

TEST(SliceCli, WritesTheFilteredPlane) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto dir = tmp_dir("writes");
  const auto scene = write_scene(dir, R"({"volume": {"phantom": "marschner-lobb", "size": 21}})");
  std::filesystem::remove(dir / "out.png");
  std::filesystem::remove(dir / "raw.exr");
  const Result r = run("slice " + scene.string() + " --plane " + kOblique + " --filter sobel -o " +
                           (dir / "out.png").string() + " --raw " + (dir / "raw.exr").string(),
                       dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.out, HasSubstr("filter sobel"));
  const Image png = io::read_image(dir / "out.png");
  const Image raw = io::read_image(dir / "raw.exr");
  // The same grid as the library's: the PNG is the raw response under the printed grey range.
  const Scene s = load_scene(scene);
  const Volume& v = *s.volume;
  const gl::PlaneGrid grid =
      gl::make_plane_grid(gl::parse_plane(kOblique, v.world_min(), v.world_max(), "p"), v, {}, "p");
  ASSERT_EQ(png.width(), grid.width);
  ASSERT_EQ(png.height(), grid.height);
  const std::vector<std::uint8_t> mask = gl::plane_mask(grid, v);
  int inside = 0, outside = 0;
  float largest = 0.0f;
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x) {
      const bool in = mask[static_cast<std::size_t>(y * grid.width + x)] != 0;
      (in ? inside : outside) += 1;
      EXPECT_EQ(png.at(x, y).a, in ? 1.0f : 0.0f);
      EXPECT_EQ(raw.at(x, y).a, in ? 1.0f : 0.0f);
      if (in) largest = std::max(largest, raw.at(x, y).r);
    }
  EXPECT_GT(inside, 0);
  EXPECT_GT(outside, 0);  // an oblique plane's rectangle overhangs its polygon
  // Auto range for sobel is [0, max inside]: the largest response is white (8-bit: within 1/510).
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x)
      if (png.at(x, y).a == 1.0f) {
        EXPECT_NEAR(png.at(x, y).r, raw.at(x, y).r / largest, 0.5f / 255 + 1e-6f);
      }
  int files = 0;  // no temporary files left behind
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.path().extension() != ".txt";
  EXPECT_EQ(files, 3);  // scene, png, exr
}

TEST(SliceCli, BadInputExitsTwoWithOneLine) {
  const auto dir = tmp_dir("bad");
  const auto scene = write_scene(dir, R"({"volume": {"phantom": "blob", "size": 9}})").string();
  const auto out = (dir / "x.png").string();
  struct Case {
    std::string args, message;
  };
  // Each run starts the binary (~0.6 s here), so the CLI sees one case per kind of check; the
  // library's messages are covered in-process (PlaneOutsideTheBoxIsAnInputError, FilterSpecErrors).
  for (const Case& c : std::vector<Case>{
           {"--plane q=1 -o " + out, "--plane \"q=1\": expected x=F, y=F or z=F"},
           {"--plane 0,0,5,0,0,1 -o " + out, "misses the volume's domain box"},
           {"--plane z=0.5 --filter sobol -o " + out, "--filter: \"sobol\" is not one of"},
           {"--plane z=0.5 --filter sobel --sigma 2 -o " + out, "--sigma: filter sobel has no sigma"},
           {"--plane z=0.5 --size 12 -o " + out, "--size \"12\": expected WxH"},
       }) {
    const Result r = run("slice " + scene + " " + c.args, dir);
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.message)) << c.args;
    EXPECT_EQ(lines(r.err), 1) << c.args << ": " << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args;
  }
  // --embed with a scene that clips already.
  const auto clipped = write_scene(dir, R"({"volume": {"phantom": "blob", "size": 9},
                                            "clip": {"box": {"min": [0, 0, 0], "max": [1, 1, 1]}}})");
  const Result r = run("slice " + clipped.string() + " --plane z=0.5 --embed " + out, dir);
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_THAT(r.err, HasSubstr("clip: --embed cuts the volume open"));
  EXPECT_EQ(lines(r.err), 1) << r.err;
}

// ---------------------------------------------------------------------------------------------
// The embedded view.

TEST(ConvolutionEmbed, PlanePixelsAreTheFilteredImageAndTheRestIsTheClippedRender) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto dir = tmp_dir("embed");
  const auto scene_path = write_scene(dir, R"({"volume": {"phantom": "marschner-lobb", "size": 21},
      "camera": {"azimuth": 35, "elevation": 25}, "image": {"width": 64, "height": 56},
      "method": {"name": "slice3d", "step": 0.5}})");
  std::filesystem::remove(dir / "view.png");
  const Result r = run("slice " + scene_path.string() + " --plane " + kOblique + " --filter blur --sigma 1.5 --raw " +
                           (dir / "raw.exr").string() + " --embed " + (dir / "view.exr").string(),
                       dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const Image view_image = io::read_image(dir / "view.exr");
  const Image raw = io::read_image(dir / "raw.exr");

  // The clipped render by hand: the same cut through slice3d.
  const Scene scene = load_scene(scene_path);
  const Volume& v = *scene.volume;
  const gl::SlicePlane plane = gl::parse_plane(kOblique, v.world_min(), v.world_max(), "p");
  const gl::PlaneGrid grid = gl::make_plane_grid(plane, v, {}, "p");
  const View view = scene.view();
  Scene cut = scene;
  cut.clip = gl::front_cut(plane, view, v);
  const Image clipped = test::render_gl(cut, scene.method_options);
  GreyImage response(grid.width, grid.height);
  for (int y = 0; y < grid.height; ++y)
    for (int x = 0; x < grid.width; ++x) response.at(x, y) = raw.at(x, y).r;
  int on_plane = 0, off_plane = 0;
  float worst_plane = 0.0f, worst_rest = 0.0f;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      glm::dvec3 hit;
      const glm::vec4 got = view_image.at(x, y);
      if (gl::view_pixel_on_plane(view, grid, v, x, y, hit)) {
        ++on_plane;
        // Bilinear in the filtered image at the plane point, the grey of blur's range [0, 1].
        const glm::dvec2 p = grid.pixel(hit);
        const int x0 = int(std::floor(p.x)), y0 = int(std::floor(p.y));
        const float tx = float(p.x - x0), ty = float(p.y - y0);
        const float expected =
            std::clamp((1 - ty) * ((1 - tx) * response.clamped(x0, y0) + tx * response.clamped(x0 + 1, y0)) +
                           ty * ((1 - tx) * response.clamped(x0, y0 + 1) + tx * response.clamped(x0 + 1, y0 + 1)),
                       0.0f, 1.0f);
        worst_plane = std::max({worst_plane, std::abs(got.r - expected), std::abs(got.a - 1.0f)});
      } else {
        ++off_plane;
        for (int c = 0; c < 4; ++c) worst_rest = std::max(worst_rest, std::abs(got[c] - clipped.at(x, y)[c]));
      }
    }
  EXPECT_GT(on_plane, 200);
  EXPECT_GT(off_plane, 200);
  // The cut took effect: behind the plane's pixels the clipped render shows what lies behind the
  // plane, not the whole volume's front. Measured: 723 of 1217 plane pixels differ by > 1/255
  // from the uncut render; gate: a third.
  const Image whole = test::render_gl(scene, scene.method_options);
  int differ = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      glm::dvec3 hit;
      if (gl::view_pixel_on_plane(view, grid, v, x, y, hit) &&
          std::abs(whole.at(x, y).r - clipped.at(x, y).r) > 1.0f / 255)
        ++differ;
    }
  EXPECT_GT(differ, on_plane / 3);
  // And it is the cut the reference ray caster makes with the same mesh (its exact inside test):
  // slicing's error against the ray caster is no larger with the cut than without. Measured
  // (step 0.5): RMSE 3.114 cut, 3.113 uncut; interior max 35.4 LSB both (slicing's chord-end error
  // on this small 21^3 volume, HARD-CASES §2.1). Gates: uncut + 0.3 LSB RMSE, + 2 LSB max.
  const test::Split cut_error = test::split_error(clipped, test::render(cut, "raycast", {{"step", 0.5}}));
  const test::Split uncut_error = test::split_error(whole, test::render(scene, "raycast", {{"step", 0.5}}));
  EXPECT_LE(cut_error.rmse_lsb, uncut_error.rmse_lsb + 0.3);
  EXPECT_LE(cut_error.interior_max_lsb, uncut_error.interior_max_lsb + 2.0);
  // Both sides run the same float operations on the same float inputs (the EXR holds float32).
  // Measured: 0 and 0. Gate: exact.
  EXPECT_EQ(worst_plane, 0.0f);
  EXPECT_EQ(worst_rest, 0.0f);
}

// The cut-away geometry: closed (front_cut runs check_closed), the viewer's side of the plane
// inside it, the far side outside (voxel centres on the plane itself are left out: either is right).
TEST(ConvolutionEmbed, FrontCutHoldsTheViewersSideOnly) {
  const Scene scene = marschner_lobb(9);
  const Volume& v = *scene.volume;
  const gl::SlicePlane plane = gl::parse_plane(kOblique, v.world_min(), v.world_max(), "p");
  const View view = scene.view();
  const ClipGeometry cut = gl::front_cut(plane, view, v);
  const double toward = glm::dot(-view.forward, plane.normal) > 0 ? 1.0 : -1.0;
  int checked = 0;
  for (int k = 0; k < 9; ++k)
    for (int j = 0; j < 9; ++j)
      for (int i = 0; i < 9; ++i) {
        const glm::dvec3 p = v.world_min() + glm::dvec3(i, j, k) * v.spacing();
        const double d = toward * glm::dot(p - plane.point, plane.normal);
        if (std::abs(d) < 1e-9) continue;
        EXPECT_EQ(cut.inside(p), d > 0) << i << "," << j << "," << k;
        ++checked;
      }
  EXPECT_GT(checked, 600);
}

}  // namespace
}  // namespace hvr
