// shearwarp: extraction (counts, 6-connectivity, packing beyond 256 per axis, resampling),
// gradient codes, the single-buffer and two-level paths, clipping by reorder, the optimiser,
// thread-count independence, the LUT modes, and the error against the reference ray caster.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <cmath>
#include <random>
#include <map>
#include <set>
#include <tuple>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/metrics.h"
#include "tests/support/scenes.h"
#include "voxellist/extract.h"
#include "voxellist/gradient_codes.h"
#include "voxellist/shear_warp.h"

namespace hvr {
namespace {

using voxellist::ShearWarpOptions;
using voxellist::ShearWarpRenderer;

struct Frame {
  Image image;
  FrameStats stats;
};

ShearWarpOptions options_from(const nlohmann::json& json, int threads = 0) {
  MethodOptions mo;
  mo.json = json.is_null() ? nlohmann::json::object() : json;
  mo.threads = threads;
  return voxellist::parse_shear_warp_options(mo);
}

Frame shear_warp(const Scene& scene, const nlohmann::json& json = nlohmann::json::object(), int threads = 0) {
  ShearWarpRenderer r(options_from(json, threads));
  r.prepare(scene);
  Frame run;
  run.image = r.render(scene.view(), run.stats);
  return run;
}

Scene phantom(const char* name, int size, int image, nlohmann::json extra = nlohmann::json::object()) {
  if (!extra.contains("camera")) extra["camera"] = {{"azimuth", 30}, {"elevation", 20}};
  return test::phantom_scene(name, size, image, extra);
}

// A ball on [-1, 1]^3: s = max(0, 1 - |p|), so iso 0.5 is the sphere of radius 0.5 (inside: s >= iso).
Scene ball(int size, int image, double azimuth = 25.0, double elevation = 15.0) {
  Volume v(glm::ivec3(size), ScalarType::kFloat32, glm::dvec3(2.0 / (size - 1)), glm::dvec3(-1.0));
  for (int k = 0; k < size; ++k)
    for (int j = 0; j < size; ++j)
      for (int i = 0; i < size; ++i) {
        const glm::dvec3 p = v.origin() + glm::dvec3(i, j, k) * v.spacing();
        v.set_value(v.index(i, j, k), std::max(0.0, 1.0 - glm::length(p)));
      }
  Scene s = test::scene_for(std::move(v), image, image);
  s.window = ValueWindow{0.0, 1.0};
  s.camera.azimuth_deg = azimuth;
  s.camera.elevation_deg = elevation;
  s.iso_value = 0.5f;
  return s;
}

const nlohmann::json kSheppTf = {{"points", {{0, 0, 0, 0, 0}, {0.15, 0, 0, 0, 0}, {0.2, 0.9, 0.7, 0.5, 0.05},
                                             {0.5, 0.9, 0.8, 0.6, 0.3}, {1, 1, 1, 1, 0.9}}}};

// A voxel is a surface voxel iff it is at or above the iso-value with a 26-neighbour below it.
TEST(Extraction, IsoSurfaceVoxelsAreExactlyTheBoundaryAndSeparateInsideFromOutside) {
  const Scene scene = phantom("sphere", 48, 64);
  const Volume& v = *scene.volume;
  const std::vector<float> s = normalised_samples(v, scene.window);
  voxellist::ObjectRule rule;
  rule.criterion = voxellist::Criterion::kIso;
  rule.iso = 0.5f;
  const voxellist::Extraction ex = voxellist::extract(v, nullptr, scene.window, {rule}, voxellist::GradientCodec(12), 2);
  const glm::ivec3 d = v.dims();
  std::set<std::tuple<int, int, int>> expected;
  for (int k = 0; k < d.z; ++k)
    for (int j = 0; j < d.y; ++j)
      for (int i = 0; i < d.x; ++i) {
        if (!(s[v.index(i, j, k)] >= 0.5f)) continue;
        bool below = false;
        for (int dk = -1; dk <= 1; ++dk)
          for (int dj = -1; dj <= 1; ++dj)
            for (int di = -1; di <= 1; ++di) {
              const int x = i + di, y = j + dj, z = k + dk;
              if (x >= 0 && y >= 0 && z >= 0 && x < d.x && y < d.y && z < d.z && s[v.index(x, y, z)] < 0.5f) below = true;
            }
        if (below) expected.insert({i, j, k});
      }
  ASSERT_GT(expected.size(), 1000u);
  EXPECT_EQ(ex.objects[0].voxels, expected.size());
  // Every axis copy holds the same voxels, at their own coordinates.
  for (int axis = 0; axis < 3; ++axis) {
    const voxellist::RenderList& list = ex.objects[0].copies[static_cast<std::size_t>(axis)];
    std::set<std::tuple<int, int, int>> got;
    for (const voxellist::RenderListEntry& e : list.entries)
      for (std::uint32_t n = e.first; n < e.last_in_slice; ++n) {
        glm::ivec3 p;
        p[list.u_axis] = e.offset_u + static_cast<int>(voxellist::Packed::u(list.words[n]));
        p[list.v_axis] = e.offset_v + static_cast<int>(voxellist::Packed::v(list.words[n]));
        p[axis] = e.slice;
        got.insert({p.x, p.y, p.z});
      }
    EXPECT_EQ(got, expected) << "axis " << axis;
  }
  // Separation: no voxel inside the surface (>= iso, not extracted) touches one below it, so any
  // 26-connected path from outside to inside crosses the extracted layer: it has no holes.
  for (int k = 1; k + 1 < d.z; ++k)
    for (int j = 1; j + 1 < d.y; ++j)
      for (int i = 1; i + 1 < d.x; ++i)
        if (s[v.index(i, j, k)] >= 0.5f && !expected.count({i, j, k})) {
          for (int n = 0; n < 27; ++n) ASSERT_GE(s[v.index(i + n % 3 - 1, j + n / 3 % 3 - 1, k + n / 9 - 1)], 0.5f);
        }
}

// No holes under the shear: an opaque iso-surface seen obliquely covers its projected disc.
TEST(ShearWarp, SixConnectedSurfaceShowsNoHolesAtObliqueViews) {
  for (const double azimuth : {0.0, 27.0, 45.0}) {
    Scene scene = ball(64, 128, azimuth, 35.0);
    scene.mode = Mode::kIso;
    const Frame run = shear_warp(scene);
    // The ball's iso-0.5 surface has radius 0.5 on [-1, 1]^3; the view's half height is sqrt(3),
    // so the disc's radius is 0.5 / sqrt(3) * 64 = 18.5 pixels. Inside 15 pixels of the centre
    // (clear of the silhouette's voxel steps) every pixel must be opaque.
    int holes = 0, inside = 0;
    for (int y = 0; y < 128; ++y)
      for (int x = 0; x < 128; ++x)
        if (std::hypot(x + 0.5 - 64.0, y + 0.5 - 64.0) < 15.0) {
          ++inside;
          if (run.image.at(x, y).a < 0.999f) ++holes;
        }
    EXPECT_GT(inside, 600);
    EXPECT_EQ(holes, 0) << "azimuth " << azimuth;
  }
}

// Volumes above 256 per axis: the in-slice coordinates' high bits live in the entry's offsets.
TEST(Extraction, PackingRoundTripsBeyond256PerAxis) {
  Volume v(glm::ivec3(300, 7, 270), ScalarType::kUint8);
  std::set<std::tuple<int, int, int>> expected;
  for (int k = 0; k < 270; ++k)
    for (int j = 0; j < 7; ++j)
      for (int i = 0; i < 300; ++i)
        if ((i * 7 + j * 3 + k * 5) % 11 == 0) {
          v.set_value(v.index(i, j, k), 200);
          expected.insert({i, j, k});
        }
  voxellist::ObjectRule rule;
  rule.has_range = true;
  rule.range_lo = 0.5f;
  const voxellist::Extraction ex = voxellist::extract(v, nullptr, ValueWindow{0, 255}, {rule}, voxellist::GradientCodec(14), 2);
  ASSERT_EQ(ex.objects[0].voxels, expected.size());
  for (int axis = 0; axis < 3; ++axis) {
    const voxellist::RenderList& list = ex.objects[0].copies[static_cast<std::size_t>(axis)];
    std::set<std::tuple<int, int, int>> got;
    int last_slice = -1;
    for (const voxellist::RenderListEntry& e : list.entries) {
      EXPECT_GE(e.slice, last_slice);  // entries sorted by slice
      last_slice = e.slice;
      EXPECT_EQ(e.offset_u % voxellist::kTile, 0);
      for (std::uint32_t n = e.first; n < e.last_in_slice; ++n) {
        if (n > e.first) {
          EXPECT_LT(voxellist::Packed::position(list.words[n - 1]), voxellist::Packed::position(list.words[n]));
        }
        glm::ivec3 p;
        p[list.u_axis] = e.offset_u + static_cast<int>(voxellist::Packed::u(list.words[n]));
        p[list.v_axis] = e.offset_v + static_cast<int>(voxellist::Packed::v(list.words[n]));
        p[axis] = e.slice;
        got.insert({p.x, p.y, p.z});
        EXPECT_EQ(list.attributes.value[n], 51400) << "200 / 255 as 16 bits";
      }
    }
    EXPECT_EQ(got, expected) << "axis " << axis;
  }
  // The word's fields round-trip.
  const std::uint32_t w = voxellist::Packed::word(255, 17, 4095, 9);
  EXPECT_EQ(voxellist::Packed::u(w), 255u);
  EXPECT_EQ(voxellist::Packed::v(w), 17u);
  EXPECT_EQ(voxellist::Packed::main12(w), 4095u);
  EXPECT_EQ(voxellist::Packed::second4(w), 9u);
  EXPECT_EQ(voxellist::Packed::code14(voxellist::Packed::word(3, 4, 0x3FFF & 16383, 0)), 16383u);
}

// The codes' worst angular error over many directions, and the reserved zero code.
TEST(GradientCodes, AngularErrorOfTwelveAndFourteenBitCodes) {
  std::mt19937 rng(7);
  std::normal_distribution<float> n(0.0f, 1.0f);
  for (const int bits : {12, 14}) {
    const voxellist::GradientCodec codec(bits);
    double worst = 0.0, sum = 0.0;
    const int count = 200000;
    for (int i = 0; i < count; ++i) {
      const glm::vec3 g = glm::normalize(glm::vec3(n(rng), n(rng), n(rng)));
      const std::uint16_t c = codec.encode(g * 3.0f);
      ASSERT_NE(c, voxellist::GradientCodec::kZero);
      const double angle = std::acos(std::clamp(static_cast<double>(glm::dot(codec.direction(c), g)), -1.0, 1.0));
      worst = std::max(worst, angle);
      sum += angle;
    }
    const double worst_deg = worst * 180.0 / 3.14159265358979;
    // Measured over these 200000 seeded directions: 12-bit octahedral worst 3.73 deg (mean 1.33),
    // 14-bit polar worst 1.57 deg (mean 0.71). The octahedral map's cells are 1/32 of the square
    // wide, stretched up to about 1.7x near the fold; the polar cells are pi/128 by 2 pi/128 at the
    // equator and narrow toward the poles. Gates: the measured worst plus 7%.
    std::printf("%d bits: worst %.3f deg, mean %.3f deg\n", bits, worst_deg, sum / count * 180.0 / 3.14159265358979);
    EXPECT_LT(worst_deg, bits == 12 ? 4.0 : 1.7) << bits << " bits";
    EXPECT_EQ(codec.encode(glm::vec3(0.0f)), voxellist::GradientCodec::kZero);
  }
}

double rmse_lsb(const Image& a, const Image& b) { return compare_images(a, b).rmse_lsb; }

// The single-buffer fast path and the object/global buffers agree where both apply.
TEST(ShearWarp, SingleBufferAndTwoLevelAgreeForDvr) {
  Scene scene = phantom("shepp-logan", 64, 96, {{"transfer_function", kSheppTf}, {"shading", {{"model", "phong"}}}});
  const Frame fast = shear_warp(scene);
  const Frame two = shear_warp(scene, {{"buffers", "two_level"}});
  // DVR inside one object and DVR between objects is "over" applied in the same order, only
  // grouped differently: float rounding, far below one LSB.
  EXPECT_LT(compare_images(fast.image, two.image).max_abs_lsb, 0.01);
  // MIP of one object: the value buffer, or the object buffer's maximum.
  scene.mode = Mode::kMip;
  const Frame mip_fast = shear_warp(scene);
  const Frame mip_two = shear_warp(scene, {{"buffers", "two_level"}, {"global", "mip"}});
  EXPECT_TRUE(test::bit_identical(mip_fast.image, mip_two.image));
}

TEST(ShearWarp, BackToFrontEqualsFrontToBack) {
  const Scene scene = phantom("shepp-logan", 64, 96, {{"transfer_function", kSheppTf}});
  const Frame ftb = shear_warp(scene);
  const Frame btf = shear_warp(scene, {{"order", "back_to_front"}});
  // The same over operator, accumulated from the other end: rounding only.
  EXPECT_LT(compare_images(ftb.image, btf.image).max_abs_lsb, 0.01);
}

// Clipping is a reorder of each entry, never a re-extraction, and gives the image that extracting
// only the unclipped voxels gives.
TEST(ShearWarp, ClippingByReorderEqualsReExtraction) {
  const Scene scene = phantom("shepp-logan", 64, 96, {{"transfer_function", kSheppTf}});
  const voxellist::ClipPlane plane{glm::dvec3(1.0, 0.0, 0.0), 0.1};  // axis-aligned: x > 0.1 clipped
  ShearWarpRenderer interactive(options_from({}));
  interactive.prepare(scene);
  FrameStats stats;
  const Image before = interactive.render(scene.view(), stats);
  interactive.set_clip_planes({plane});
  const Image clipped = interactive.render(scene.view(), stats);
  EXPECT_EQ(interactive.counters().extractions, 1);
  EXPECT_GE(interactive.counters().reorders, 2);
  ShearWarpOptions filtered = options_from({});
  filtered.keep = [](const glm::dvec3& p) { return !(p.x > 0.1); };
  ShearWarpRenderer extracted(filtered);
  extracted.prepare(scene);
  const Image reference = extracted.render(scene.view(), stats);
  EXPECT_TRUE(test::bit_identical(clipped, reference));
  EXPECT_GT(rmse_lsb(before, clipped), 1.0);  // the plane did cut something away
  // An oblique plane, and clipped voxels drawn with their own opacity and LUT instead of removed.
  interactive.set_clip_planes({voxellist::ClipPlane{glm::normalize(glm::dvec3(1.0, 1.0, 0.3)), 0.0}});
  voxellist::Appearance normal;
  normal.lut = voxellist::LutMode::kValue;
  voxellist::Appearance ghost{voxellist::LutMode::kOutline, 0.4f, true};
  interactive.set_appearance(0, normal, ghost);
  const Image ghosted = interactive.render(scene.view(), stats);
  EXPECT_EQ(interactive.counters().extractions, 1);
  EXPECT_EQ(ghosted.non_finite_count(), 0u);
  EXPECT_GT(rmse_lsb(ghosted, clipped), 1.0);
  std::size_t clipped_voxels = 0;  // in the copy this view uses (the others are arranged lazily)
  for (int axis = 0; axis < 3; ++axis) {
    std::size_t n = 0;
    for (const auto& e : interactive.render_list(0, axis).entries) n += e.last_in_slice - e.first_clipped;
    clipped_voxels = std::max(clipped_voxels, n);
  }
  EXPECT_GT(clipped_voxels, 1000u);
}

// The optimiser moves non-contributing voxels behind `last`; the image does not change, also
// after a transfer-function change that makes other voxels transparent.
TEST(ShearWarp, OptimiserReorderingDoesNotChangeTheImage) {
  for (const Mode mode : {Mode::kDvr, Mode::kMip}) {
    Scene scene = phantom("shepp-logan", 64, 96, {{"transfer_function", kSheppTf}, {"shading", {{"model", "phong"}}}});
    scene.mode = mode;
    ShearWarpRenderer on(options_from({}));
    ShearWarpRenderer off(options_from({{"optimize", false}}));
    on.prepare(scene);
    off.prepare(scene);
    FrameStats s_on, s_off;
    EXPECT_TRUE(test::bit_identical(on.render(scene.view(), s_on), off.render(scene.view(), s_off)));
    const TransferFunction narrow({{0.0, glm::dvec4(0.0)}, {0.45, glm::dvec4(0.0)}, {0.5, glm::dvec4(1.0, 0.5, 0.2, 0.4)},
                                   {0.55, glm::dvec4(0.0)}, {1.0, glm::dvec4(0.0)}});
    on.set_transfer_function(0, narrow);
    off.set_transfer_function(0, narrow);
    FrameStats t_on, t_off;
    const Image a = on.render(scene.view(), t_on), b = off.render(scene.view(), t_off);
    EXPECT_TRUE(test::bit_identical(a, b)) << to_string(mode);
    EXPECT_LT(t_on.voxels, t_off.voxels / 2) << "the optimised lists skip the voxels the narrow function hides";
    EXPECT_EQ(on.counters().extractions, 1);
  }
}

TEST(ShearWarp, ImageDoesNotDependOnTheThreadCount) {
  Scene scene = phantom("shepp-logan", 64, 96, {{"transfer_function", kSheppTf}, {"shading", {{"model", "phong"}}}});
  const nlohmann::json two_level = {{"objects", {{{"labels", {1, 2}}, {"composite", "surface"}, {"extract", "iso"}, {"iso", 0.1}, {"opacity", 0.4}},
                                                {{"labels", {3, 4, 5, 6, 7, 8, 9, 10}}, {"composite", "mip"}}}},
                                    {"global", "dvr"}};
  for (const nlohmann::json& options : {nlohmann::json::object(), two_level}) {
    const Frame one = shear_warp(scene, options, 1);
    const Frame two = shear_warp(scene, options, 2);
    const Frame five = shear_warp(scene, options, 5);
    EXPECT_TRUE(test::bit_identical(one.image, two.image));
    EXPECT_TRUE(test::bit_identical(one.image, five.image));
  }
}

// The error against the reference ray caster at a fine step, measured on Shepp-Logan 128^3.
TEST(ShearWarp, ErrorAgainstTheReferenceIsBounded) {
  struct Case {
    Mode mode;
    bool shaded;
    double rmse;  // the gate, LSB
  };
  // Measured (this commit, 256^2): DVR 11.2, shaded DVR 11.5, iso 11.4, MIP 6.6 LSB RMSE. The
  // method's own error: nearest-neighbour splats (each voxel moved by up to half a base-plane
  // pixel), classification at voxel centres instead of along the ray (pre-classification), slices
  // one voxel apart along the principal axis, the bilinear warp, and voxel-staircase silhouettes,
  // which dominate on this phantom's sharp ellipsoid edges. Gates: the measured values plus 15%.
  for (const Case c : {Case{Mode::kDvr, false, 12.9}, Case{Mode::kDvr, true, 13.2}, Case{Mode::kIso, true, 13.1},
                       Case{Mode::kMip, false, 7.5}}) {
    nlohmann::json extra = {{"transfer_function", kSheppTf}};
    if (c.shaded) extra["shading"] = {{"model", "phong"}};
    Scene scene = phantom("shepp-logan", 128, 256, extra);
    scene.mode = c.mode;
    const Image reference = test::render(scene, "raycast", {{"step", 0.05}});
    const Frame run = shear_warp(scene);
    const auto e = compare_images(run.image, reference);
    std::printf("%s%s: rmse %.2f LSB, max %.1f LSB\n", to_string(c.mode).data(), c.shaded ? " shaded" : "", e.rmse_lsb, e.max_abs_lsb);
    EXPECT_LT(e.rmse_lsb, c.rmse) << to_string(c.mode) << (c.shaded ? " shaded" : "");
    EXPECT_EQ(run.image.non_finite_count(), 0u);
  }
}

// The shading error a quantised gradient introduces: Phong of the code's direction against Phong
// of the exact direction, over the sphere's surface normals, in LSB of a white surface.
TEST(GradientCodes, ShadingErrorOfTwelveAndFourteenBitCodes) {
  std::mt19937 rng(11);
  std::normal_distribution<float> n(0.0f, 1.0f);
  // An oblique view: aligned with an axis, the polar code's cells would never straddle the
  // silhouette (n.v = 0), where two-sided lighting flips the normal.
  const glm::vec3 l = glm::normalize(glm::vec3(0.3f, 0.5f, 1.0f)), v = glm::normalize(glm::vec3(0.35f, -0.2f, 1.0f));
  const glm::vec3 h = glm::normalize(l + v);
  const auto phong = [&](glm::vec3 normal, float shininess) {
    if (glm::dot(normal, v) < 0.0f) normal = -normal;
    const float d = std::max(0.0f, glm::dot(normal, l));
    const float s = d > 0.0f ? std::pow(std::max(0.0f, glm::dot(normal, h)), shininess) : 0.0f;
    return std::min(1.0f, 0.25f + 0.75f * d + 0.25f * s);
  };
  for (const float shininess : {8.0f, 32.0f}) {
    for (const int bits : {12, 14}) {
      const voxellist::GradientCodec codec(bits);
      // Everywhere, and away from the silhouette band |n.v| < 0.1, where a code on the other side
      // of n.v = 0 than its gradient is flipped the other way by two-sided lighting.
      double worst = 0.0, sum2 = 0.0, worst_lit = 0.0, sum2_lit = 0.0;
      int lit = 0;
      const int count = 100000;
      for (int i = 0; i < count; ++i) {
        const glm::vec3 g = glm::normalize(glm::vec3(n(rng), n(rng), n(rng)));
        const double e = 255.0 * std::abs(phong(codec.direction(codec.encode(g)), shininess) - phong(g, shininess));
        worst = std::max(worst, e);
        sum2 += e * e;
        if (std::abs(glm::dot(g, v)) >= 0.1f) {
          worst_lit = std::max(worst_lit, e);
          sum2_lit += e * e;
          ++lit;
        }
      }
      const double rms = std::sqrt(sum2 / count), rms_lit = std::sqrt(sum2_lit / lit);
      std::printf("shininess %.0f, %d bits: shading error rms %.2f / worst %.1f LSB; away from the silhouette rms %.2f / worst %.1f\n",
                  shininess, bits, rms, worst, rms_lit, worst_lit);
      // Measured (seeded; docs/shearwarp.md's table), rms / away from the silhouette rms / worst:
      // shininess 8: 12 bits 8.41 / 3.10 / 12.1, 14 bits 4.79 / 1.19 / 4.3; shininess 32: 12 bits
      // 7.93 / 2.86 / 11.8, 14 bits 4.98 / 1.10 / 4.6 LSB. The worst overall, 115-117 LSB, is the
      // silhouette flip and not gated. Gates: the measured values plus 10%.
      const std::map<std::pair<int, int>, std::array<double, 3>> gate = {
          {{8, 12}, {9.3, 3.4, 13.3}}, {{8, 14}, {5.3, 1.31, 4.7}}, {{32, 12}, {8.8, 3.15, 13.0}}, {{32, 14}, {5.5, 1.21, 5.1}}};
      const std::array<double, 3> limit = gate.at({static_cast<int>(shininess), bits});
      EXPECT_LT(rms, limit[0]) << bits << " bits, shininess " << shininess;
      EXPECT_LT(rms_lit, limit[1]) << bits << " bits, shininess " << shininess;
      EXPECT_LT(worst_lit, limit[2]) << bits << " bits, shininess " << shininess;
    }
  }
}

// Iso-surface voxels hidden per direction cluster are skipped without changing the image.
TEST(ShearWarp, DirectionClusterCullingDoesNotChangeTheIsoImage) {
  for (const double azimuth : {0.0, 30.0, 135.0, 230.0}) {
    for (const double elevation : {-40.0, 20.0, 70.0}) {
      const Scene scene = phantom("shepp-logan", 48, 64, {{"mode", "iso"}, {"iso", {{"value", 0.15}}},
                                                          {"camera", {{"azimuth", azimuth}, {"elevation", elevation}}}});
      const Frame culled = shear_warp(scene);
      const Frame all = shear_warp(scene, {{"optimize", false}});
      EXPECT_TRUE(test::bit_identical(culled.image, all.image)) << azimuth << " " << elevation;
      EXPECT_LT(culled.stats.voxels, all.stats.voxels) << azimuth << " " << elevation;
    }
  }
}

// Several views from one extraction: the RenderLists are shared, only the tables change.
TEST(ShearWarp, SeveralViewsShareOneExtraction) {
  Scene scene = phantom("shepp-logan", 48, 64, {{"transfer_function", kSheppTf}});
  ShearWarpRenderer r(options_from({}));
  r.prepare(scene);
  for (const double azimuth : {0.0, 60.0, 120.0, 200.0}) {
    scene.camera.azimuth_deg = azimuth;
    FrameStats stats;
    const Image shared = r.render(scene.view(), stats);
    EXPECT_TRUE(test::bit_identical(shared, shear_warp(scene).image)) << azimuth;
  }
  EXPECT_EQ(r.counters().extractions, 1);
}

// Per-object compositing: a surface object shows its front-most voxel only, so a semi-transparent
// shell has exactly its opacity where it covers the image, while DVR of the same voxels stacks the
// shell's thickness; MIP of MIP and DVR between objects differ.
TEST(ShearWarp, PerObjectCompositingModes) {
  const Scene scene = ball(48, 64);
  const nlohmann::json shell = {{"extract", "iso"}, {"iso", 0.5}, {"lut", "phong"}, {"opacity", 0.4}};
  nlohmann::json surface = shell, dvr = shell;
  surface["composite"] = "surface";
  dvr["composite"] = "dvr";
  const Frame s = shear_warp(scene, {{"objects", {surface}}});
  const Frame d = shear_warp(scene, {{"objects", {dvr}}});
  // The centre ray meets the front and the back of the shell; with no other object between them
  // they are one segment, so the surface object shows its front-most voxel alone (exactly 0.4,
  // the shell's opacity), while DVR blends every voxel of both layers.
  const float a_surface = s.image.at(32, 32).a, a_dvr = d.image.at(32, 32).a;
  EXPECT_NEAR(a_surface, 0.4f, 1e-5f);
  EXPECT_GT(a_dvr, 0.6f);  // front and back layers, each a voxel or more thick
}

TEST(ShearWarp, TwoLevelRenderingOfLabelledObjects) {
  Scene scene = phantom("shepp-logan", 64, 96, {{"transfer_function", kSheppTf}, {"shading", {{"model", "phong"}}}});
  const nlohmann::json skull = {{"labels", {1, 2}}, {"extract", "iso"}, {"iso", 0.1}, {"composite", "surface"},
                                {"lut", "contour"}, {"opacity", 0.5}, {"color", {0.9, 0.9, 0.8}}, {"contour_color", {0.1, 0.2, 0.9}}};
  const nlohmann::json inner = {{"labels", {3, 4, 5, 6, 7, 8, 9, 10}}, {"composite", "mip"},
                                {"transfer_function", {{"points", {{0, 0, 0, 0, 0}, {0.1, 1, 0.3, 0.1, 0.6}, {1, 1, 1, 0, 1}}}}}};
  const Frame dvr = shear_warp(scene, {{"objects", {skull, inner}}, {"global", "dvr"}});
  const Frame mip = shear_warp(scene, {{"objects", {skull, inner}}, {"global", "mip"}});
  EXPECT_EQ(dvr.image.non_finite_count(), 0u);
  EXPECT_GT(rmse_lsb(dvr.image, mip.image), 1.0);
  // Each object alone covers less than both together under global DVR.
  const Frame skull_only = shear_warp(scene, {{"objects", {skull}}});
  double both = 0.0, alone = 0.0;
  for (std::size_t i = 0; i < dvr.image.pixels().size(); ++i) {
    both += dvr.image.pixels()[i].a;
    alone += skull_only.image.pixels()[i].a;
  }
  EXPECT_GT(both, alone * 1.05);
}

// The LUT modes: bright outlines light the silhouette and leave the facing centre dark; the
// gradient-opacity mode makes the flat interior of a constant ball transparent.
TEST(ShearWarp, OutlineAndGradientOpacityModes) {
  const Scene scene = ball(64, 128, 0.0, 0.0);
  const Frame outline = shear_warp(scene, {{"objects", {{{"extract", "iso"}, {"iso", 0.5}, {"lut", "outline"}, {"composite", "dvr"},
                                                         {"outline_opacity", true}, {"color", {1, 1, 1}}}}}});
  // Disc radius 0.5 / sqrt(3) * 64 = 18.5 px around (64, 64): the centre faces the viewer.
  const glm::vec4 centre = outline.image.at(64, 64);
  float rim = 0.0f;
  for (int x = 64 + 14; x < 64 + 20; ++x) rim = std::max(rim, outline.image.at(x, 64).r);
  EXPECT_LT(centre.r, 0.05f);
  EXPECT_GT(rim, 0.3f);  // measured 0.47: the silhouette voxels, (1 - |n.v|)^4 squared by the opacity
  // A plateau: s = 1 inside radius 0.5, falling to 0 at 0.6. Unweighted, the centre ray crosses
  // about 35 voxels at opacity 0.05 (1 - 0.95^35 = 0.83); weighted by the gradient magnitude
  // (zero on the plateau) only the two boundary shells, about 6 voxels, count (about 0.26).
  Scene plateau = scene;
  {
    Volume v = *scene.volume;
    for (int k = 0; k < 64; ++k)
      for (int j = 0; j < 64; ++j)
        for (int i = 0; i < 64; ++i) {
          const double r = glm::length(v.origin() + glm::dvec3(i, j, k) * v.spacing());
          v.set_value(v.index(i, j, k), std::clamp((0.6 - r) * 10.0, 0.0, 1.0));
        }
    plateau.volume = std::make_shared<Volume>(std::move(v));
  }
  const nlohmann::json ramp = {{"points", {{0, 1, 1, 1, 0}, {0.01, 1, 1, 1, 0.05}, {1, 1, 1, 1, 0.05}}}};
  const Frame value = shear_warp(plateau, {{"objects", {{{"lut", "value"}, {"range", {0.01, 1}}, {"transfer_function", ramp}}}}});
  const Frame weighted = shear_warp(plateau, {{"objects", {{{"lut", "gradient_opacity"}, {"range", {0.01, 1}}, {"transfer_function", ramp}}}}});
  EXPECT_GT(value.image.at(64, 64).a, 0.75f);
  EXPECT_LT(weighted.image.at(64, 64).a, 0.4f);
}

// Non-isotropic spacing is resampled during extraction: a sphere sampled at (1, 1, 2) renders
// close to the same sphere sampled isotropically.
TEST(Extraction, AnisotropicSpacingIsResampledOnTheFly) {
  Volume iso(glm::ivec3(49), ScalarType::kFloat32, glm::dvec3(1.0));
  Volume aniso(glm::ivec3(49, 49, 25), ScalarType::kFloat32, glm::dvec3(1.0, 1.0, 2.0));
  for (Volume* v : {&iso, &aniso})
    for (int k = 0; k < v->dims().z; ++k)
      for (int j = 0; j < v->dims().y; ++j)
        for (int i = 0; i < v->dims().x; ++i) {
          const glm::dvec3 p = glm::dvec3(i, j, k) * v->spacing() - glm::dvec3(24.0);
          v->set_value(v->index(i, j, k), std::max(0.0, 1.0 - glm::length(p) / 18.0));
        }
  const voxellist::Grid grid = voxellist::extraction_grid(aniso);
  EXPECT_TRUE(grid.resampled);
  EXPECT_EQ(grid.dims, glm::ivec3(49));
  Scene a = test::scene_for(iso, 64, 64), b = test::scene_for(aniso, 64, 64);
  for (Scene* s : {&a, &b}) {
    s->window = ValueWindow{0.0, 1.0};
    s->reference_length = 1.0;
    s->camera.azimuth_deg = 30;
    s->camera.elevation_deg = 20;
  }
  const Frame fa = shear_warp(a), fb = shear_warp(b);
  // The resampled field is the trilinear interpolant of a cone-shaped function sampled twice as
  // coarsely along z: close, not equal. Measured 0.9 LSB RMSE; gate 2.
  EXPECT_LT(rmse_lsb(fa.image, fb.image), 2.0);
}

// The SwitchNode: a series of volumes sharing one scene, each extracted once, settings carried over.
TEST(ShearWarp, TimeSeriesSwitchExtractsEachVolumeOnce) {
  std::filesystem::create_directories(HVR_TEST_TMP "/voxellist");
  const Scene first = phantom("shepp-logan", 40, 48, {{"transfer_function", kSheppTf}});
  const Scene second = phantom("marschner-lobb", 40, 48, {{"transfer_function", kSheppTf}});
  const std::string file = HVR_TEST_TMP "/voxellist/series_1.nrrd";
  io::write_volume(*second.volume, file);
  Scene scene = first;
  scene.window = ValueWindow{0.0, 1.0};
  Scene other = second;
  other.window = scene.window;
  ShearWarpRenderer r(options_from({{"series", {file}}}));
  r.prepare(scene);
  ASSERT_EQ(r.volume_count(), 2u);
  FrameStats stats;
  const Image a = r.render(scene.view(), stats);
  r.select_volume(1);
  const Image b = r.render(scene.view(), stats);
  r.select_volume(0);
  const Image a2 = r.render(scene.view(), stats);
  r.select_volume(1);
  const Image b2 = r.render(scene.view(), stats);
  EXPECT_EQ(r.counters().extractions, 2);
  EXPECT_TRUE(test::bit_identical(a, a2));
  EXPECT_TRUE(test::bit_identical(b, b2));
  EXPECT_TRUE(test::bit_identical(b, shear_warp(other).image));  // the second volume's own image
  EXPECT_GT(rmse_lsb(a, b), 1.0);
  EXPECT_THROW(r.select_volume(2), InputError);
  ShearWarpRenderer missing(options_from({{"series", {HVR_TEST_TMP "/voxellist/none.nrrd"}}, {"series_index", 1}}));
  EXPECT_THROW(missing.prepare(scene), InputError);
}

// A closed, non-convex clip mesh (an L-shaped prism, written as OBJ) clips by reorder exactly the
// voxels an analytic test of the same L finds; an open mesh is refused.
TEST(ShearWarp, ClipMeshEqualsTheAnalyticClip) {
  std::filesystem::create_directories(HVR_TEST_TMP "/voxellist");
  // The L: [x0, x0 + 2a] x [y0, y0 + a] and [x0, x0 + a] x [y0, y0 + 2a], z in [z0, z1]; corners off
  // the voxel lattice, so no voxel lies on a face.
  const double x0 = -0.613, y0 = -0.587, a = 0.71, z0 = -0.777, z1 = 0.693;
  const std::vector<glm::dvec2> polygon = {{0, 0}, {2, 0}, {2, 1}, {1, 1}, {1, 2}, {0, 2}};
  std::string obj;
  for (const double z : {z0, z1})
    for (const glm::dvec2& q : polygon) obj += "v " + std::to_string(x0 + a * q.x) + " " + std::to_string(y0 + a * q.y) + " " + std::to_string(z) + "\n";
  for (int i = 0; i < 6; ++i) {  // sides as quads (1-based, bottom i, top i + 6)
    const int j = (i + 1) % 6;
    obj += "f " + std::to_string(i + 1) + " " + std::to_string(j + 1) + " " + std::to_string(j + 7) + " " + std::to_string(i + 7) + "\n";
  }
  obj += "f 1 3 2\nf 1 4 3\nf 1 5 4\nf 1 6 5\n";      // bottom cap: a fan from the convex corner
  obj += "f 7 8 9\nf 7 9 10\nf 7 10 11\nf 7 11 12\n";  // top cap
  const std::string file = HVR_TEST_TMP "/voxellist/l_prism.obj";
  std::ofstream(file) << obj;
  const auto in_l = [&](const glm::dvec3& p) {
    if (!(p.z > z0 && p.z < z1)) return false;
    const double u = (p.x - x0) / a, v = (p.y - y0) / a;
    return (u > 0 && u < 2 && v > 0 && v < 1) || (u > 0 && u < 1 && v > 0 && v < 2);
  };
  const Scene scene = phantom("shepp-logan", 64, 96, {{"transfer_function", kSheppTf}});
  ShearWarpRenderer meshed(options_from({{"clip_meshes", {{{"file", file}}}}}));
  meshed.prepare(scene);
  FrameStats stats;
  const Image clipped = meshed.render(scene.view(), stats);
  ShearWarpOptions filtered = options_from({});
  filtered.keep = [&](const glm::dvec3& p) { return !in_l(p); };
  ShearWarpRenderer extracted(filtered);
  extracted.prepare(scene);
  EXPECT_TRUE(test::bit_identical(clipped, extracted.render(scene.view(), stats)));
  EXPECT_GT(rmse_lsb(clipped, shear_warp(scene).image), 1.0);
  // keep: inside is the complement.
  ShearWarpRenderer inside(options_from({{"clip_meshes", {{{"file", file}, {"keep", "inside"}}}}}));
  inside.prepare(scene);
  ShearWarpOptions complement = options_from({});
  complement.keep = in_l;
  ShearWarpRenderer kept(complement);
  kept.prepare(scene);
  EXPECT_TRUE(test::bit_identical(inside.render(scene.view(), stats), kept.render(scene.view(), stats)));
  // An open mesh (the top cap missing) is one clear error.
  const std::string open = HVR_TEST_TMP "/voxellist/open.obj";
  std::ofstream(open) << obj.substr(0, obj.find("f 7 8 9"));
  ShearWarpRenderer bad(options_from({{"clip_meshes", {{{"file", open}}}}}));
  EXPECT_THROW(bad.prepare(scene), InputError);
}

// Review findings, each a scene that used to go wrong.
// An iso object whose inside reaches the volume's faces: a ray entering through a face meets no
// drawn surface voxel, so direction-cluster culling must stay off (the image is the unculled one).
TEST(ShearWarp, ClusterCullingStaysExactWhenTheInsideTouchesTheBox) {
  Volume v(glm::ivec3(40), ScalarType::kFloat32, glm::dvec3(2.0 / 39.0), glm::dvec3(-1.0));
  for (int k = 0; k < 40; ++k)
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i) {
        const glm::dvec3 p = v.origin() + glm::dvec3(i, j, k) * v.spacing();
        v.set_value(v.index(i, j, k), glm::length(p - glm::dvec3(0.1, -0.05, 0.0)) < 0.55 ? 0.0 : 1.0);  // a cavity
      }
  Scene scene = test::scene_for(std::move(v), 64, 64);
  scene.window = ValueWindow{0.0, 1.0};
  scene.mode = Mode::kIso;
  scene.iso_value = 0.5f;
  scene.shading.enabled = true;
  scene.shading.light_direction_view = glm::normalize(glm::vec3(0.4f, -0.3f, -1.0f));
  for (const double azimuth : {20.0, 200.0}) {
    scene.camera.azimuth_deg = azimuth;
    scene.camera.elevation_deg = 25.0;
    EXPECT_TRUE(test::bit_identical(shear_warp(scene).image, shear_warp(scene, {{"optimize", false}}).image)) << azimuth;
  }
}

// Two-level rendering: a transparent voxel neither opens a segment nor takes a surface's place,
// so the optimiser, which removes such voxels, leaves the image unchanged.
TEST(ShearWarp, OptimiserLeavesTwoLevelImagesUnchanged) {
  const Scene scene = phantom("shepp-logan", 48, 64, {{"transfer_function", kSheppTf}});
  const nlohmann::json fade = {{"points", {{0, 0, 0, 0, 0}, {0.3, 0, 0, 0, 0}, {0.35, 1, 0.5, 0.2, 0.8}, {1, 1, 1, 1, 1}}}};
  const nlohmann::json objects = {{"objects", {{{"labels", {1, 2}}, {"composite", "surface"}, {"transfer_function", fade}},
                                               {{"labels", {3, 4, 5, 6, 7, 8, 9, 10}}, {"composite", "mip"}}}},
                                  {"clip_planes", {{{"normal", {0, 1, 0}}, {"offset", 0.3}}}}};
  nlohmann::json off = objects;
  off["optimize"] = false;
  EXPECT_TRUE(test::bit_identical(shear_warp(scene, objects).image, shear_warp(scene, off).image));
}

// A failing switch (a missing file) leaves the renderer on its current volume.
TEST(ShearWarp, FailedVolumeSwitchChangesNothing) {
  const Scene scene = phantom("shepp-logan", 32, 32, {{"transfer_function", kSheppTf}});
  ShearWarpRenderer r(options_from({{"series", {HVR_TEST_TMP "/voxellist/absent.nrrd"}}}));
  r.prepare(scene);
  FrameStats stats;
  const Image before = r.render(scene.view(), stats);
  EXPECT_THROW(r.select_volume(1), InputError);
  EXPECT_TRUE(test::bit_identical(before, r.render(scene.view(), stats)));
  r.select_volume(0);
  EXPECT_TRUE(test::bit_identical(before, r.render(scene.view(), stats)));
}

// The scene-derived object keeps the transfer function's opacity support; a function visible
// beyond it brings those voxels back (one more extraction), a narrower one does not.
TEST(ShearWarp, WiderTransferFunctionReExtractsTheDefaultObject) {
  Scene scene = phantom("shepp-logan", 48, 64, {{"transfer_function", {{"points", {{0, 0, 0, 0, 0}, {0.45, 0, 0, 0, 0},
                                                                                    {0.5, 1, 1, 1, 0.5}, {1, 1, 1, 1, 0.5}}}}}});
  ShearWarpRenderer r(options_from({}));
  r.prepare(scene);
  FrameStats stats;
  (void)r.render(scene.view(), stats);
  const TransferFunction wide({{0.0, glm::dvec4(0.0)}, {0.1, glm::dvec4(0.0)}, {0.2, glm::dvec4(0.9, 0.6, 0.3, 0.2)},
                               {1.0, glm::dvec4(1.0, 1.0, 1.0, 0.5)}});
  r.set_transfer_function(0, wide);
  const Image widened = r.render(scene.view(), stats);
  EXPECT_EQ(r.counters().extractions, 2);
  scene.transfer_function = wide;
  EXPECT_TRUE(test::bit_identical(widened, shear_warp(scene).image));
}

TEST(ShearWarp, BadOptionsAndScenesAreInputErrors) {
  Scene scene = phantom("sphere", 24, 32);
  EXPECT_THROW(options_from({{"gradient_bits", 13}}), InputError);
  EXPECT_THROW(options_from({{"objects", {{{"composite", "mip"}, {"lut", "phong"}}}}}), InputError);
  EXPECT_THROW(options_from({{"objects", {{{"range", {0.6, 0.2}}}}}}), InputError);
  EXPECT_THROW(options_from({{"clip_planes", {{{"normal", {0, 0, 0}}}}}}), InputError);
  EXPECT_THROW(options_from({{"objects", {{{"colour", {1, 0, 0}}}}}}), InputError);  // unknown key
  EXPECT_THROW(options_from({{"objects", {{{"composite", "mip"}, {"clipped", {{"opacity", 0.3}}}}}}}), InputError);
  {
    ShearWarpRenderer r(options_from({{"objects", {{{"labels", {1}}}}}}));
    EXPECT_THROW(r.prepare(scene), InputError);  // labels without a label volume
  }
  {
    Scene persp = phantom("sphere", 24, 32, {{"camera", {{"projection", "perspective"}}}});
    ShearWarpRenderer r(options_from({}));
    r.prepare(persp);
    FrameStats stats;
    EXPECT_THROW(r.render(persp.view(), stats), InputError);
  }
}

}  // namespace
}  // namespace hvr
