// shearwarp's value-sorted MIP family (000 §4.1.2-4.1.4, §4.4.1): bit-exact against the composite
// path and against brute-force staircase rays (MIP, LMIP, DMIP, contours), windowing, the preview,
// interaction without re-preprocessing, thread independence, elimination, option errors, and the
// error against the reference ray caster.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/metrics.h"
#include "tests/support/scenes.h"
#include "voxellist/extract.h"
#include "voxellist/shear_factorization.h"
#include "voxellist/shear_warp.h"
#include "voxellist/value_sorted_mip.h"

namespace hvr {
namespace {

using voxellist::ShearWarpRenderer;
using voxellist::ValueSortedMip;
using voxellist::ValueEntry;
using voxellist::ValueSortedList;

voxellist::ShearWarpOptions options_from(const nlohmann::json& json, int threads = 0) {
  MethodOptions mo;
  mo.json = json;
  mo.threads = threads;
  return voxellist::parse_shear_warp_options(mo);
}

struct Frame {
  Image image;
  FrameStats stats;
  std::vector<float> base;
  voxellist::ShearFactorization f;
  voxellist::ValueSortedCounters counters;
};

// A renderer prepared once, rendering many views.
class Prepared {
 public:
  Prepared(const Scene& scene, const nlohmann::json& json = nlohmann::json::object(), int threads = 0)
      : renderer_(options_from(json, threads)) {
    renderer_.prepare(scene);
  }
  Frame operator()(const View& view) {
    Frame out;
    out.image = renderer_.render(view, out.stats);
    if (const ValueSortedMip* vs = renderer_.value_sorted()) {
      out.base = vs->base_values();
      out.f = vs->factorization();
      out.counters = vs->counters();
    }
    return out;
  }
  ShearWarpRenderer& renderer() { return renderer_; }
  ValueSortedMip& sorted() { return *renderer_.value_sorted(); }

 private:
  ShearWarpRenderer renderer_;
};

Frame render(const Scene& scene, const View& view, const nlohmann::json& json = nlohmann::json::object(), int threads = 0) {
  return Prepared(scene, json, threads)(view);
}

// A ramp transfer function visible from the first 12-bit level up (floor 1): every voxel with a
// non-zero value is listed, so a brute force over the whole grid sees the same voxels.
const nlohmann::json kRamp = {{"points", {{0, 1, 1, 1, 0}, {1, 1, 1, 1, 1}}}};
TransferFunction ramp() { return TransferFunction({{0.0, glm::dvec4(1, 1, 1, 0)}, {1.0, glm::dvec4(1, 1, 1, 1)}}); }

// Blobs plus noise on few levels (many equal values, many local maxima along a ray), uint8.
Scene noisy_blobs(int size, int image, std::uint32_t seed = 7) {
  Volume v(glm::ivec3(size), ScalarType::kUint8);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<glm::dvec4> blobs;
  for (int b = 0; b < 6; ++b) blobs.push_back({u(rng) * size, u(rng) * size, u(rng) * size, (0.1 + 0.15 * u(rng)) * size});
  for (int k = 0; k < size; ++k)
    for (int j = 0; j < size; ++j)
      for (int i = 0; i < size; ++i) {
        double s = 0.0;
        for (const glm::dvec4& b : blobs) {
          const double d = glm::length(glm::dvec3(i, j, k) - glm::dvec3(b));
          s = std::max(s, 1.0 - d / b.w);
        }
        s = s > 0.0 ? 0.3 + 0.7 * s : 0.0;
        if (u(rng) < 0.15) s = std::max(s, 0.4 * u(rng));  // sparse low noise
        v.set_value(v.index(i, j, k), std::round(s * 24.0) * 10.0);  // 25 levels
      }
  Scene scene = test::scene_for(std::move(v), image, image);
  scene.window = ValueWindow{0.0, 255.0};
  scene.transfer_function = ramp();
  return scene;
}

Scene shepp(int size, int image, nlohmann::json extra = nlohmann::json::object()) {
  if (!extra.contains("transfer_function"))
    extra["transfer_function"] = {{"points", {{0, 0, 0, 0, 0}, {0.15, 0, 0, 0, 0}, {0.2, 0.9, 0.7, 0.5, 0.3}, {1, 1, 1, 1, 1}}}};
  extra["camera"] = {{"azimuth", 30}, {"elevation", 20}};
  return test::phantom_scene("shepp-logan", size, image, extra);
}

// Views covering the three principal axes, both directions and the four shear-sign quadrants,
// with exact ties (axis-aligned, 45 degrees) among them.
std::vector<View> views(Scene scene) {
  std::vector<View> out;
  for (const double az : {0.0, 20.0, 45.0, 100.0, 160.0, 200.0, 250.0, 315.0})
    for (const double el : {-70.0, -35.0, 0.0, 15.0, 45.0, 75.0}) {
      scene.camera.azimuth_deg = az;
      scene.camera.elevation_deg = el;
      out.push_back(scene.view());
    }
  return out;
}

// ---- the brute force: per base-plane pixel, the voxels nearest-neighbour splatting puts there ----

// The 12-bit value of every grid voxel, quantised as extraction and the value-sorted list do.
std::vector<unsigned> grid_values(const Scene& scene) {
  const std::vector<float> s = normalised_samples(*scene.volume, scene.window);
  std::vector<unsigned> q(s.size());
  for (std::size_t i = 0; i < s.size(); ++i)
    q[i] = voxellist::quantise12(static_cast<std::uint16_t>(std::lround(std::clamp(s[i], 0.0f, 1.0f) * 65535.0f)));
  return q;
}

struct RayVoxel {
  unsigned q;
  glm::ivec3 at;
};

// The staircase ray of base-plane pixel (iu, iv), front to back: in slice w the voxel
// (iu - offset_u(w), iv - offset_v(w)) when it lies in the grid.
std::vector<RayVoxel> staircase(const voxellist::ShearFactorization& f, const glm::ivec3& dims, const std::vector<unsigned>& q,
                                int iu, int iv) {
  std::vector<RayVoxel> ray;
  for (int r = 0; r < f.nw; ++r) {
    const int w = f.forward_w ? r : f.nw - 1 - r;
    const int u = iu - f.offset_u(w), v = iv - f.offset_v(w);
    if (u < 0 || v < 0 || u >= f.nu || v >= f.nv) continue;
    glm::ivec3 at;
    at[f.u_axis] = u;
    at[f.v_axis] = v;
    at[f.w_axis] = w;
    ray.push_back({q[(static_cast<std::size_t>(at.z) * dims.y + at.y) * dims.x + at.x], at});
  }
  return ray;
}

// The definitions (core/scene.h, raycast/ray_march.h) on a ray's 12-bit values.
float mip_of(const std::vector<RayVoxel>& ray) {
  int m = -1;
  for (const RayVoxel& v : ray) m = std::max(m, static_cast<int>(v.q));
  return m < 0 ? -1.0f : voxellist::value12(static_cast<unsigned>(m));
}
float lmip_of(const std::vector<RayVoxel>& ray, float threshold) {
  float maximum = -1.0f, climb = -1.0f;
  bool climbing = false;
  for (const RayVoxel& r : ray) {
    const float v = voxellist::value12(r.q);
    maximum = std::max(maximum, v);
    if (v < threshold) continue;
    if (!climbing) climbing = true, climb = v;
    else if (v >= climb) climb = v;
    else break;
  }
  return climbing ? climb : maximum;
}
float dmip_of(const std::vector<RayVoxel>& ray, const voxellist::DepthTemplates& depth) {
  float m = -1.0f;
  for (const RayVoxel& r : ray)
    m = std::max(m, voxellist::value12(r.q) * depth.weight(static_cast<unsigned>(r.at.x), static_cast<unsigned>(r.at.y),
                                                           static_cast<unsigned>(r.at.z)));
  return m;
}

// The brute-force base plane (padded like the renderer's) for a mode. Values <= 0 are "nothing"
// on both sides: the renderer does not list value-0 voxels (the floor is 1), which only ever
// decide a ray whose result is 0 (black, transparent).
std::vector<float> brute_force(const Scene& scene, const View& view, const voxellist::ShearFactorization& f) {
  const std::vector<unsigned> q = grid_values(scene);
  const glm::ivec3 dims = scene.volume->dims();
  glm::dvec3 lo, hi;
  scene.domain(lo, hi);
  const voxellist::DepthTemplates depth(voxellist::extraction_grid(*scene.volume), view.forward, lo, hi, scene.dmip);
  std::vector<float> base(f.pixels(), -1.0f);
  for (int iv = 0; iv < f.height; ++iv)
    for (int iu = 0; iu < f.width; ++iu) {
      const std::vector<RayVoxel> ray = staircase(f, dims, q, iu, iv);
      if (ray.empty()) continue;
      const float v = scene.mode == Mode::kMip ? mip_of(ray) : scene.mode == Mode::kLmip ? lmip_of(ray, scene.lmip.threshold)
                                                                                          : dmip_of(ray, depth);
      base[f.padded(iu, iv)] = v;
    }
  return base;
}

std::vector<float> nothing_at_zero(std::vector<float> base) {
  for (float& v : base)
    if (v <= 0.0f) v = -1.0f;
  return base;
}

// The brute-force plane classified and warped as the renderer does (whole plane as the box).
Image warp_of(const Scene& scene, const View& view, const voxellist::ShearFactorization& f, const std::vector<float>& base) {
  std::vector<glm::vec4> rgba(base.size(), glm::vec4(0.0f));
  for (std::size_t p = 0; p < base.size(); ++p)
    if (base[p] >= 0.0f) {
      const glm::vec4 c = scene.transfer_function.evaluate(base[p]);
      rgba[p] = glm::vec4(glm::vec3(c) * c.a, c.a);
    }
  Image image(view.width, view.height, scene.background);
  voxellist::warp_base_plane(view, voxellist::extraction_grid(*scene.volume), f, rgba.data(), {0, f.width - 1, 0, f.height - 1},
                             scene.background, image, 1);
  return image;
}

std::size_t differing(const std::vector<float>& a, const std::vector<float>& b) {
  if (a.size() != b.size()) return std::max(a.size(), b.size());
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.size(); ++i) n += a[i] != b[i];
  return n;
}

// ---------------------------------------------------------------------------------------------

// Same voxels, same splats (nearest neighbour, the shared factorisation), the same per-pixel
// maximum of the same 12-bit values, the same classification and warp: bit-identical images.
TEST(ValueSortedMip, EqualsTheCompositePathBitExactly) {
  Scene scene = shepp(40, 64);
  scene.mode = Mode::kMip;
  int compared = 0;
  Prepared value_sorted(scene), object_path(scene, {{"mip", "composite"}});
  for (const View& view : views(scene)) {
    const Frame sorted = value_sorted(view);
    const Frame composite = object_path(view);
    ASSERT_FALSE(sorted.base.empty()) << "the default path of mode mip is the value-sorted one";
    EXPECT_TRUE(test::bit_identical(sorted.image, composite.image)) << "view forward " << view.forward.x << " "
                                                                     << view.forward.y << " " << view.forward.z;
    // The same voxels are drawn: the composite's count of visited voxels is its extracted set.
    EXPECT_EQ(sorted.stats.voxels, composite.stats.voxels);
    ++compared;
  }
  EXPECT_EQ(compared, 48);
}

// MIP, LMIP (several thresholds, ties everywhere) and DMIP on the base plane and on the warped
// image, against the definitions applied to each base-plane pixel's staircase ray.
TEST(ValueSortedMip, BasePlaneMatchesBruteForceStaircaseRays) {
  Scene scene = noisy_blobs(24, 48);
  struct Case {
    Mode mode;
    float a, b;  // lmip: threshold; dmip: front, back
  };
  for (const Case c : {Case{Mode::kMip, 0, 0}, Case{Mode::kLmip, 0.0f, 0}, Case{Mode::kLmip, 0.35f, 0},
                       Case{Mode::kLmip, 0.6f, 0}, Case{Mode::kLmip, 0.95f, 0}, Case{Mode::kDmip, 1.0f, 0.25f},
                       Case{Mode::kDmip, 0.3f, 1.0f}, Case{Mode::kDmip, 1.0f, 0.0f}}) {
    scene.mode = c.mode;
    scene.lmip.threshold = c.a;
    scene.dmip = {c.a, c.b};
    std::size_t rays = 0;
    Prepared renderer(scene);
    for (const View& view : views(scene)) {
      const Frame run = renderer(view);
      const std::vector<float> expected = nothing_at_zero(brute_force(scene, view, run.f));
      ASSERT_EQ(differing(nothing_at_zero(run.base), expected), 0u)
          << to_string(c.mode) << " " << c.a << " " << c.b << " forward " << view.forward.x << " " << view.forward.y << " "
          << view.forward.z;
      EXPECT_TRUE(test::bit_identical(run.image, warp_of(scene, view, run.f, expected))) << to_string(c.mode);
      rays += static_cast<std::size_t>(std::count_if(expected.begin(), expected.end(), [](float v) { return v > 0.0f; }));
    }
    EXPECT_GT(rays, 10000u) << "the views see the volume";
  }
}

// The thesis's two rules on z[] and zb[] (000 §4.1.4) forget the front of a climb when a voxel
// between z and zb moves z back: along the ray 14, 4, 19, 13 (all above the threshold) the climb
// is 14 (4 ends it), the two rules give 19. Equal values (3, 3, 5) continue the climb.
TEST(ValueSortedMip, ExactLmipRulesWhereTheTwoBufferRulesFail) {
  for (const auto& [column, exact_value, two_buffer_value] :
       {std::tuple{std::vector<double>{14, 4, 19, 13}, 14.0, 19.0}, std::tuple{std::vector<double>{3, 3, 5, 0}, 5.0, 5.0},
        std::tuple{std::vector<double>{5, 3, 3, 6}, 5.0, 5.0}}) {
    Volume v(glm::ivec3(2, 2, 4), ScalarType::kFloat32);
    for (int k = 0; k < 4; ++k) v.set_value(v.index(0, 0, k), column[static_cast<std::size_t>(k)]);
    v.set_value(v.index(1, 1, 0), 20.0);  // fixes the window at [0, 20]
    Scene scene = test::scene_for(std::move(v), 16, 16);
    scene.mode = Mode::kLmip;
    scene.lmip.threshold = 0.1f;
    scene.transfer_function = ramp();
    scene.camera.azimuth_deg = 180.0;  // rays along +z: the column is one base-plane pixel, z = 0 first
    scene.camera.elevation_deg = 0.0;
    const View view = scene.view();
    const Frame exact = render(scene, view);
    const Frame two = render(scene, view, {{"lmip_rule", "two_buffer"}});
    const std::size_t p = exact.f.padded(0, 0);
    EXPECT_FLOAT_EQ(exact.base[p], voxellist::value12(voxellist::quantise12(static_cast<std::uint16_t>(std::lround(exact_value / 20.0 * 65535.0)))));
    EXPECT_FLOAT_EQ(two.base[p], voxellist::value12(voxellist::quantise12(static_cast<std::uint16_t>(std::lround(two_buffer_value / 20.0 * 65535.0)))));
    EXPECT_EQ(differing(nothing_at_zero(exact.base), nothing_at_zero(brute_force(scene, view, exact.f))), 0u);
  }
  // On a volume with many local maxima the two rules differ on some rays (measured: 2784 of 71601
  // drawn base-plane pixels, 3.9%, docs/mip.md); the exact rule is the brute force's (above).
  Scene scene = noisy_blobs(32, 64);
  scene.mode = Mode::kLmip;
  scene.lmip.threshold = 0.35f;
  Prepared exact(scene), two(scene, {{"lmip_rule", "two_buffer"}});
  std::size_t differ = 0, drawn = 0;
  for (const View& view : views(scene)) {
    const Frame a = exact(view), b = two(view);
    differ += differing(a.base, b.base);
    drawn += static_cast<std::size_t>(std::count_if(a.base.begin(), a.base.end(), [](float v) { return v > 0.0f; }));
  }
  std::printf("two_buffer differs from exact on %zu of %zu drawn base-plane pixels\n", differ, drawn);
  EXPECT_GT(differ, 0u);
}

// A window set on a list sorted for the full ramp maps its low end to black: those entries are
// skipped whole, and the image is the one that classifies every listed voxel (optimize false),
// the one of a list extracted for the window, and the composite path's with the window's ramp as
// its transfer function.
TEST(ValueSortedMip, WindowingSkipsEntriesAndEqualsClassifyingEverything) {
  Scene scene = noisy_blobs(32, 64);
  scene.mode = Mode::kMip;
  Scene ramp_scene = scene;
  // The window's ramp, with its ends computed as the renderer does (from the float options).
  const double lo = 0.6f - 0.5 * 0.3f, hi = 0.6f + 0.5 * 0.3f;
  ramp_scene.transfer_function = TransferFunction({{0.0, glm::dvec4(1, 1, 1, 0)}, {lo, glm::dvec4(1, 1, 1, 0)},
                                                   {hi, glm::dvec4(1, 1, 1, 1)}, {1.0, glm::dvec4(1, 1, 1, 1)}});
  Prepared windowed(scene), all(scene, {{"optimize", false}});
  Prepared for_window(scene, {{"window", {{"center", 0.6}, {"width", 0.3}}}}), composite(ramp_scene, {{"mip", "composite"}});
  windowed.sorted().set_window(0.6f, 0.3f);
  all.sorted().set_window(0.6f, 0.3f);
  for (const View& view : views(scene)) {
    const Image a = windowed(view).image, b = all(view).image;
    const auto& c = windowed.sorted().counters();
    const Frame extracted = for_window(view);
    EXPECT_TRUE(test::bit_identical(a, b));
    EXPECT_TRUE(test::bit_identical(a, extracted.image));
    EXPECT_TRUE(test::bit_identical(a, composite(view).image));
    EXPECT_EQ(c.skipped_entries, 11u) << "the levels 1..11 of 24 lie below 0.45";
    EXPECT_EQ(c.skipped + c.projected, c.list_voxels);
    EXPECT_LT(c.projected, c.list_voxels / 2) << "most voxels lie below the window (measured: 1795 of 7987 projected)";
    EXPECT_EQ(all.sorted().counters().projected, c.list_voxels);
    EXPECT_LT(extracted.counters.list_voxels, c.list_voxels / 2) << "a list sorted for the window holds only its voxels";
    EXPECT_EQ(c.extractions, 1);
  }
}

// The preview projects the top of the sorted list: a subset of the final frame's voxels, so each
// base-plane value is at most the final one (MIP and DMIP take maxima) and, with this monotone
// ramp and a black background, so is every image channel; an unlimited budget is the final frame.
TEST(ValueSortedMip, PreviewRendersTheHighestValuedVoxels) {
  Scene scene = noisy_blobs(32, 64);
  for (const Mode mode : {Mode::kMip, Mode::kDmip}) {
    scene.mode = mode;
    for (const View& view : {views(scene)[9], views(scene)[30]}) {
      const Frame full = render(scene, view);
      const std::uint64_t budget = full.counters.projected / 5;
      const Frame preview = render(scene, view, {{"preview_voxels", budget}});
      const Frame unlimited = render(scene, view, {{"preview_voxels", full.counters.list_voxels}});
      EXPECT_EQ(preview.counters.projected, budget);
      EXPECT_EQ(preview.counters.preview_skipped + preview.counters.skipped + budget, full.counters.list_voxels);
      EXPECT_TRUE(test::bit_identical(unlimited.image, full.image));
      std::size_t lower = 0;
      for (std::size_t p = 0; p < full.base.size(); ++p) {
        EXPECT_LE(preview.base[p], full.base[p]);
        lower += preview.base[p] < full.base[p];
      }
      EXPECT_GT(lower, 100u) << "the budget leaves voxels out";
      for (std::size_t i = 0; i < full.image.pixels().size(); ++i)
        for (int ch = 0; ch < 4; ++ch) ASSERT_LE(preview.image.pixels()[i][ch], full.image.pixels()[i][ch]);
    }
  }
  // A time budget: the rate measured on the first frame sizes the second (timing-dependent, so
  // only the direction is asserted).
  scene.mode = Mode::kMip;
  ShearWarpRenderer r(options_from({{"preview_ms", 1e-4}}));
  r.prepare(scene);
  FrameStats s1, s2;
  r.render(scene.view(), s1);
  const std::uint64_t first = r.value_sorted()->counters().projected;
  r.render(scene.view(), s2);
  EXPECT_LT(r.value_sorted()->counters().projected, first);
}

// lmip.threshold, the DMIP weights and the window change per frame without extraction or sort,
// and give the image of a renderer prepared with them; a threshold below the listed voxels
// extracts again (documented), still exact.
TEST(ValueSortedMip, ThresholdAndWeightChangesNeedNoPreprocessing) {
  Scene scene = noisy_blobs(24, 48);
  scene.transfer_function = TransferFunction({{0.0, glm::dvec4(0.0)}, {0.2, glm::dvec4(0.0)}, {1.0, glm::dvec4(1.0)}});
  scene.mode = Mode::kLmip;
  scene.lmip.threshold = 0.3f;
  const View view = views(scene)[20];
  ShearWarpRenderer r(options_from(nlohmann::json::object()));
  r.prepare(scene);
  FrameStats stats;
  r.render(view, stats);
  // The value-sorted path counts its own lists (the composite path's RenderLists are not built).
  const ValueSortedList& sorted = r.value_sorted()->list();
  EXPECT_GE(r.memory_bytes(), sorted.positions.size() * sizeof(std::uint32_t) + sorted.entries.size() * sizeof(ValueEntry));
  EXPECT_GT(sorted.positions.size(), 0u);
  for (const float t : {0.5f, 0.8f, 0.25f, 0.6f}) {
    r.value_sorted()->set_lmip_threshold(t);
    const Image image = r.render(view, stats);
    Scene fresh = scene;
    fresh.lmip.threshold = t;
    EXPECT_TRUE(test::bit_identical(image, render(fresh, view).image)) << t;
    EXPECT_EQ(r.value_sorted()->counters().extractions, 1);
    EXPECT_EQ(r.value_sorted()->counters().sorts, 1);
  }
  r.value_sorted()->set_lmip_threshold(0.05f);  // below the transfer function's floor (0.2)
  Scene low = scene;
  low.lmip.threshold = 0.05f;
  EXPECT_TRUE(test::bit_identical(r.render(view, stats), render(low, view).image));
  EXPECT_EQ(r.value_sorted()->counters().extractions, 2);

  scene.mode = Mode::kDmip;
  ShearWarpRenderer d(options_from(nlohmann::json::object()));
  d.prepare(scene);
  d.render(view, stats);
  for (const auto& [front, back] : {std::pair{0.9f, 0.1f}, std::pair{0.2f, 1.0f}}) {
    d.value_sorted()->set_dmip_weights(front, back);
    Scene fresh = scene;
    fresh.dmip = {front, back};
    EXPECT_TRUE(test::bit_identical(d.render(view, stats), render(fresh, view).image));
    EXPECT_EQ(d.value_sorted()->counters().extractions, 1);
    EXPECT_EQ(d.value_sorted()->counters().sorts, 1);
  }
  d.value_sorted()->set_window(0.7f, 0.2f);
  scene.dmip = {0.2f, 1.0f};
  EXPECT_TRUE(test::bit_identical(d.render(view, stats), render(scene, view, {{"window", {{"center", 0.7}, {"width", 0.2}}}}).image));
  EXPECT_EQ(d.value_sorted()->counters().extractions, 1);
}

TEST(ValueSortedMip, ImageDoesNotDependOnTheThreadCount) {
  Scene scene = noisy_blobs(64, 64);  // listed voxels: three chunks of 16384 and more
  const View view = views(scene)[14];
  for (const Mode mode : {Mode::kMip, Mode::kLmip, Mode::kDmip}) {
    scene.mode = mode;
    scene.lmip.threshold = 0.3f;
    for (const nlohmann::json& o : {nlohmann::json::object(), nlohmann::json{{"lmip_rule", "two_buffer"}},
                                    nlohmann::json{{"preview_voxels", 50000}}}) {
      if (mode != Mode::kLmip && o.contains("lmip_rule")) continue;
      const Frame one = render(scene, view, o, 1);
      ASSERT_GT(one.counters.list_voxels, 3u * 16384u);
      for (const int threads : {2, 3}) {
        const Frame many = render(scene, view, o, threads);
        EXPECT_GE(mode == Mode::kLmip ? many.counters.bands : many.counters.chunks, 2) << "the work is shared out";
        EXPECT_TRUE(test::bit_identical(one.image, many.image)) << to_string(mode) << " " << o.dump() << " " << threads;
        EXPECT_EQ(differing(one.base, many.base), 0u);
      }
    }
  }
  scene.mode = Mode::kMip;
  const Frame one = render(scene, view, {{"mip", "contours"}}, 1);
  EXPECT_TRUE(test::bit_identical(one.image, render(scene, view, {{"mip", "contours"}}, 3).image));
}

// Elimination removes voxels that are no ray's maximum (mip_elimination.h, tolerance 0): the
// images do not change, for any view, with the direction-independent tests and the view sets.
TEST(ValueSortedMip, EliminationLeavesTheImagesUnchanged) {
  Scene scene = shepp(32, 48);
  scene.mode = Mode::kMip;
  for (const char* test : {"fast", "full", "view_sets"}) {
    std::uint64_t stored = 0, candidates = 0;
    Prepared eliminated(scene, {{"elimination", test}}), everything(scene);
    for (const View& view : views(scene)) {
      const Frame run = eliminated(view);
      EXPECT_TRUE(test::bit_identical(run.image, everything(view).image)) << test;
      stored = run.counters.list_voxels;
      candidates = run.counters.candidates;
    }
    EXPECT_LT(stored, candidates) << test << ": something is eliminated";
    std::printf("elimination %s: %llu of %llu voxels listed (last view)\n", test, static_cast<unsigned long long>(stored),
                static_cast<unsigned long long>(candidates));
  }
}

// The MIP of contours against its brute force: per base-plane pixel the largest intensity
// g(m) (1 - |n.v|)^p at or above the threshold; groups and group tails are skipped.
TEST(ValueSortedMip, ContourMipMatchesBruteForceAndSkipsGroups) {
  Scene scene = shepp(32, 48, {{"transfer_function", {{"points", {{0, 1, 1, 1, 0.1}, {1, 1, 1, 1, 1}}}}}});
  scene.mode = Mode::kMip;
  const voxellist::ContourOptions co{4.0f, 0.15f, 0.05f, 0.6f};
  const nlohmann::json options = {{"mip", "contours"}, {"contours", {{"exponent", 4.0}, {"threshold", 0.15}, {"magnitude", {0.05, 0.6}}}}};
  // The brute force's voxels: every grid voxel (the floor is 0), its gradient code and magnitude
  // as extraction computes them.
  const voxellist::GradientCodec codec(12);
  voxellist::ObjectRule rule;
  const voxellist::Extraction ex = voxellist::extract(*scene.volume, nullptr, scene.window, {rule}, codec, 1);
  const voxellist::RenderList& copy = ex.objects[0].copies[2];
  const glm::ivec3 dims = ex.grid.dims;
  std::vector<std::uint16_t> code(static_cast<std::size_t>(dims.x) * dims.y * dims.z, 0), m16(code.size(), 0);
  float largest = 0.0f;
  for (std::size_t i = 0; i < copy.size(); ++i) largest = std::max(largest, copy.attributes.magnitude[i]);
  for (const voxellist::RenderListEntry& e : copy.entries)
    for (std::uint32_t i = e.first; i < e.last_in_slice; ++i) {
      const std::size_t at = (static_cast<std::size_t>(e.slice) * dims.y + voxellist::Packed::v(copy.words[i])) * dims.x +
                             voxellist::Packed::u(copy.words[i]);
      code[at] = copy.attributes.gradient[i];
      m16[at] = voxellist::quantise_magnitude(copy.attributes.magnitude[i], largest);
    }
  std::uint64_t groups = 0, tails = 0;
  Prepared renderer(scene, options);
  for (const View& view : views(scene)) {
    const Frame run = renderer(view);
    const std::vector<float> table = voxellist::contour_table(codec, glm::vec3(-glm::normalize(view.forward)), co.exponent);
    const voxellist::ShearFactorization& f = run.f;
    std::vector<float> expected(f.pixels(), -1.0f);
    std::vector<unsigned> index(code.size());
    for (std::size_t i = 0; i < index.size(); ++i) index[i] = static_cast<unsigned>(i);
    for (int iv = 0; iv < f.height; ++iv)
      for (int iu = 0; iu < f.width; ++iu)
        for (const RayVoxel& r : staircase(f, dims, index, iu, iv)) {
          if (code[r.q] == 0) continue;
          const float intensity = table[code[r.q]] * voxellist::contour_magnitude_weight(m16[r.q], co);
          if (intensity >= co.threshold) expected[f.padded(iu, iv)] = std::max(expected[f.padded(iu, iv)], intensity);
        }
    ASSERT_EQ(differing(run.base, expected), 0u) << view.forward.x << " " << view.forward.y << " " << view.forward.z;
    groups += run.counters.groups_skipped;
    tails += run.counters.tail_skipped;
    EXPECT_LT(run.counters.projected, run.counters.list_voxels / 2) << "most voxels are no contour of this view";
  }
  EXPECT_GT(groups, 1000u);
  EXPECT_GT(tails, 10000u);
}

// The ray caster samples the trilinear field along each ray at a fine step; shearwarp takes one
// voxel per slice, nearest-neighbour splatted, 12-bit values, then warps bilinearly. Their MIP
// values differ where the field varies within a voxel (edges), and LMIP's climb can stop at a
// different local maximum where samples and voxels differ. Gates: the measured RMSE (in the
// comments, 8-bit LSB) plus 15%, next to the MIP's, which is the same sampling difference.
TEST(ValueSortedMip, LmipAndDmipAgreeWithTheRayCaster) {
  struct Case {
    Mode mode;
    double rmse;
  };
  // Measured (Shepp-Logan 64^3, 128^2): MIP 14.2, LMIP 27.6, DMIP 11.0 LSB RMSE.
  for (const Case c : {Case{Mode::kMip, 16.3}, Case{Mode::kLmip, 31.7}, Case{Mode::kDmip, 12.7}}) {
    Scene scene = shepp(64, 128);
    scene.mode = c.mode;
    scene.lmip.threshold = 0.25f;
    scene.dmip = {1.0f, 0.3f};
    const Image reference = test::render(scene, "raycast", {{"step", 0.05}});
    const Image image = render(scene, scene.view()).image;
    const auto e = compare_images(image, reference);
    std::printf("%s: rmse %.2f LSB, max %.1f LSB\n", to_string(c.mode).data(), e.rmse_lsb, e.max_abs_lsb);
    EXPECT_LT(e.rmse_lsb, c.rmse) << to_string(c.mode);
    EXPECT_EQ(image.non_finite_count(), 0u);
  }
}

TEST(ValueSortedMip, OptionErrorsNameTheKey) {
  const auto fails = [](const nlohmann::json& json, const char* key) {
    try {
      options_from(json);
      ADD_FAILURE() << json.dump() << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  fails({{"contours", {{"exponent", 4}}}}, "method.contours");
  fails({{"mip", "composite"}, {"window", {{"center", 0.5}, {"width", 0.2}}}}, "method.window");
  fails({{"mip", "composite"}, {"elimination", "fast"}}, "method.elimination");
  fails({{"elimination_tolerance", 0.01}}, "method.elimination_tolerance");
  fails({{"elimination", "fast"}, {"elimination_distance", 4}}, "method.elimination_distance");
  fails({{"preview_voxels", 1.5}}, "method.preview_voxels");
  fails({{"mip", "contours"}, {"contours", {{"magnitude", {0.5, 0.2}}}}}, "method.contours.magnitude");
  fails({{"mip", "contours"}, {"contours", {{"expo", 4}}}}, "expo");
  fails({{"mip", "sorted"}}, "method.mip");

  const auto prepare_fails = [](Scene scene, const nlohmann::json& json, const char* key) {
    ShearWarpRenderer r(options_from(json));
    try {
      r.prepare(scene);
      ADD_FAILURE() << json.dump() << " was accepted for mode " << to_string(scene.mode);
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(key), std::string::npos) << e.what();
    }
  };
  Scene scene = noisy_blobs(8, 16);
  scene.mode = Mode::kLmip;
  prepare_fails(scene, {{"elimination", "fast"}}, "method.elimination");
  prepare_fails(scene, {{"mip", "composite"}}, "method.mip");
  prepare_fails(scene, {{"mip", "contours"}}, "method.mip");
  prepare_fails(scene, {{"objects", {{{"composite", "mip"}}}}}, "method.objects");
  scene.mode = Mode::kMip;
  prepare_fails(scene, {{"objects", {{{"composite", "mip"}}}}, {"window", {{"center", 0.5}, {"width", 0.2}}}}, "method.window");
  prepare_fails(scene, {{"mip", "value_sorted"}, {"clip_planes", {{{"normal", {1, 0, 0}}, {"offset", 0}}}}}, "method.clip_planes");
  scene.mode = Mode::kDvr;
  prepare_fails(scene, {{"mip", "value_sorted"}}, "method.mip");
  prepare_fails(scene, {{"preview_voxels", 10}}, "method.preview_voxels");
}

}  // namespace
}  // namespace hvr
