// MIP voxel elimination (000 §4.1.1): the kept sets leave every MIP image of shearwarp bit for
// bit unchanged, over a dense grid of directions (ties and axis switches included), or change it
// by at most the tolerance; hand-made cases the sweeps must keep and must remove; thread-count
// independence.
#include "voxellist/mip_elimination.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "core/errors.h"
#include "tests/support/scenes.h"
#include "voxellist/extract.h"
#include "voxellist/shear_warp.h"

namespace hvr {
namespace {

using voxellist::EliminationOptions;
using voxellist::EliminationResult;

// A test volume of raw 16-bit values, normalised by the window [0, 65535] so that the extraction's
// 16-bit value is the raw value itself (what the elimination is given).
struct Raw {
  glm::ivec3 dims;
  std::vector<std::uint16_t> v;
  std::size_t index(int i, int j, int k) const { return (static_cast<std::size_t>(k) * dims.y + j) * dims.x + i; }
};

Raw make_raw(glm::ivec3 dims) {
  return Raw{dims, std::vector<std::uint16_t>(static_cast<std::size_t>(dims.x) * dims.y * dims.z, 0)};
}

Raw noise(glm::ivec3 dims, unsigned seed) {
  Raw r = make_raw(dims);
  std::mt19937 rng(seed);
  for (auto& x : r.v) x = static_cast<std::uint16_t>(rng() & 0xFFFFu);
  return r;
}

// Noise averaged over 3 x 3 x 3 (clamped at the faces): local maxima a few voxels apart.
Raw smoothed_noise(glm::ivec3 dims, unsigned seed) {
  const Raw n = noise(dims, seed);
  Raw r = make_raw(dims);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        double s = 0.0;
        for (int c = 0; c < 27; ++c) {
          const glm::ivec3 q =
              glm::clamp(glm::ivec3(i + c % 3 - 1, j + c / 3 % 3 - 1, k + c / 9 - 1), glm::ivec3(0), dims - 1);
          s += n.v[n.index(q.x, q.y, q.z)];
        }
        r.v[r.index(i, j, k)] = static_cast<std::uint16_t>(std::lround(s / 27.0));
      }
  return r;
}

Raw blobs(glm::ivec3 dims, unsigned seed) {
  Raw r = make_raw(dims);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> at(0.0, 1.0);
  std::vector<glm::dvec4> c;  // centre, width
  for (int n = 0; n < 4; ++n) {
    // One draw per statement: a constructor's arguments are drawn in an unspecified order (GCC
    // right to left, clang left to right: two different volumes). This is GCC's order, the volume
    // the figures in these comments were measured on.
    const double w = 1.5 + 3.0 * at(rng), z = at(rng) * dims.z, y = at(rng) * dims.y, x = at(rng) * dims.x;
    c.emplace_back(x, y, z, w);
  }
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        double s = 0.0;
        for (const glm::dvec4& b : c) {
          const glm::dvec3 d = glm::dvec3(i, j, k) - glm::dvec3(b);
          s += std::exp(-glm::dot(d, d) / (2.0 * b.w * b.w));
        }
        r.v[r.index(i, j, k)] = static_cast<std::uint16_t>(std::lround(std::min(1.0, s / 1.5) * 60000.0));
      }
  return r;
}

// Boxes of a few levels: large regions of equal values, where ties decide what may go.
Raw plateaus(glm::ivec3 dims, unsigned seed) {
  Raw r = make_raw(dims);
  std::mt19937 rng(seed);
  for (auto& x : r.v) x = 8000;
  for (int n = 0; n < 7; ++n) {
    glm::ivec3 lo, hi;
    for (int a = 0; a < 3; ++a) {
      lo[a] = static_cast<int>(rng() % static_cast<unsigned>(dims[a]));
      hi[a] = std::min(dims[a], lo[a] + 2 + static_cast<int>(rng() % 7u));
    }
    const auto level = static_cast<std::uint16_t>(16000 * (1 + rng() % 3u));
    for (int k = lo.z; k < hi.z; ++k)
      for (int j = lo.y; j < hi.y; ++j)
        for (int i = lo.x; i < hi.x; ++i) r.v[r.index(i, j, k)] = level;
  }
  return r;
}

// Bright noise on the faces, edges and corners (rays enter and leave the volume there), dim noise inside.
Raw faces(glm::ivec3 dims, unsigned seed) {
  Raw r = make_raw(dims);
  std::mt19937 rng(seed);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        const int on = (i == 0 || i == dims.x - 1) + (j == 0 || j == dims.y - 1) + (k == 0 || k == dims.z - 1);
        // A ray entering through a side face often has its maximum there (the faces are brighter
        // than the inside), whatever the face voxels before it on the face hold.
        r.v[r.index(i, j, k)] =
            static_cast<std::uint16_t>((on ? 30000 + on * 8000 : 0) + static_cast<int>(rng() % 20000u));
      }
  return r;
}

Scene mip_scene(const Raw& raw, int image, double floor_s = 0.0) {
  Volume vol(raw.dims, ScalarType::kUint16);
  std::copy(raw.v.begin(), raw.v.end(), vol.values<std::uint16_t>().begin());
  Scene s = test::scene_for(std::move(vol), image, image);
  s.window = ValueWindow{0.0, 65535.0};
  s.mode = Mode::kMip;
  // A ramp from the floor up, so that the image is the ray maximum (and no voxel below the floor is
  // extracted); with floor 0 every voxel is.
  if (floor_s > 0.0)
    s.transfer_function = TransferFunction({{0.0, glm::dvec4(0.0)},
                                            {floor_s, glm::dvec4(0.0)},
                                            {floor_s + 1e-6, glm::dvec4(floor_s, floor_s, floor_s, 1.0)},
                                            {1.0, glm::dvec4(1.0)}});
  else
    s.transfer_function = TransferFunction({{0.0, glm::dvec4(0.0, 0.0, 0.0, 1.0)}, {1.0, glm::dvec4(1.0)}});
  return s;
}

// shearwarp of the scene, extracting only voxels `keep` accepts (empty: all).
class Mip {
 public:
  Mip(const Scene& scene, std::function<bool(std::size_t)> keep) {
    voxellist::ShearWarpOptions o;
    o.threads = 1;
    if (keep) {
      const voxellist::Grid g = voxellist::extraction_grid(*scene.volume);
      o.keep = [g, keep](const glm::dvec3& p) {
        const glm::ivec3 at(glm::round((p - g.origin) / g.spacing));
        return keep((static_cast<std::size_t>(at.z) * g.dims.y + at.y) * g.dims.x + at.x);
      };
    }
    r_ = std::make_unique<voxellist::ShearWarpRenderer>(o);
    r_->prepare(scene);
  }
  Image render(const View& view) {
    FrameStats stats;
    return r_->render(view, stats);
  }

 private:
  std::unique_ptr<voxellist::ShearWarpRenderer> r_;
};

View view_from(const Scene& scene, const glm::dvec3& toward_eye) {
  Scene s = scene;
  s.camera.eye = glm::dvec3(scene.volume->dims() - 1) * 0.5 + toward_eye;
  s.camera.target = glm::dvec3(scene.volume->dims() - 1) * 0.5;
  s.camera.up =
      std::abs(toward_eye.y) > 0.9 * glm::length(toward_eye) ? glm::dvec3(1.0, 0.0, 0.0) : glm::dvec3(0.0, 1.0, 0.0);
  return s.view();
}

// The directions of the invariance test: azimuth and elevation in steps of 7.5 degrees over the
// sphere (through the camera, as scenes give them), and exact diagonals and axes, where the
// principal axis and the shear signs switch (ties).
std::vector<View> directions(const Scene& scene) {
  std::vector<View> views;
  for (int e = -12; e <= 12; ++e)
    for (int a = 0; a < 48; ++a) {
      if (std::abs(e) == 12 && a > 0) break;
      Scene s = scene;
      s.camera.azimuth_deg = 7.5 * a;
      s.camera.elevation_deg = 7.5 * e;
      views.push_back(s.view());
    }
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = -1; z <= 1; ++z)
        if (x || y || z) views.push_back(view_from(scene, 40.0 * glm::dvec3(x, y, z)));
  // Near ties: one component a hair larger than another.
  for (const glm::dvec3& d :
       {glm::dvec3(1.0, 1.0 + 1e-12, 0.3), glm::dvec3(1.0 + 1e-12, -1.0, 0.2), glm::dvec3(0.4, -1.0, 1.0 + 1e-12),
        glm::dvec3(1.0, 0.0, 1e-13), glm::dvec3(-1e-13, 1.0, 0.0)})
    views.push_back(view_from(scene, 40.0 * d));
  return views;
}

double max_abs(const Image& a, const Image& b) {
  double m = 0.0;
  for (std::size_t i = 0; i < a.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c) m = std::max(m, static_cast<double>(std::abs(a.pixels()[i][c] - b.pixels()[i][c])));
  return m;
}

std::function<bool(std::size_t)> kept_of(const EliminationResult& r) {
  return [&r](std::size_t i) { return r.kept[i] != 0; };
}
std::function<bool(std::size_t)> kept_for(const EliminationResult& r, int set) {
  return [&r, set](std::size_t i) { return ((r.kept_for_set[i] >> set) & 1u) != 0; };
}

struct Invariance {
  std::size_t views = 0, independent_mismatch = 0, set_mismatch = 0;
};

// Every direction: the image with only the independent set, and with only the view-set of the
// direction, against the image of all voxels.
Invariance check_invariance(const Scene& scene, const EliminationResult& r) {
  Mip all(scene, {});
  Mip independent(scene, kept_of(r));
  std::vector<std::unique_ptr<Mip>> per_set(24);
  Invariance out;
  for (const View& view : directions(scene)) {
    const Image reference = all.render(view);
    const int s = voxellist::view_set(view.forward);
    if (!per_set[static_cast<std::size_t>(s)])
      per_set[static_cast<std::size_t>(s)] = std::make_unique<Mip>(scene, kept_for(r, s));
    out.independent_mismatch += !test::bit_identical(reference, independent.render(view));
    out.set_mismatch += !test::bit_identical(reference, per_set[static_cast<std::size_t>(s)]->render(view));
    ++out.views;
  }
  return out;
}

EliminationOptions full_with_sets() {
  EliminationOptions o;
  o.view_sets = true;
  o.threads = 1;
  return o;
}

// `independent_removes`: whether the direction-independent test is expected to remove anything
// (on convex blobs it cannot: every voxel is the maximum of the ray tangent to its level set).
void expect_invariant(const Raw& raw, const EliminationOptions& options, const char* what,
                      bool independent_removes = true) {
  const Scene scene = mip_scene(raw, 40);
  const EliminationResult r = voxellist::eliminate(raw.v, raw.dims, 0, options);
  ASSERT_EQ(r.kept_for_set.size(), raw.v.size());
  // Something was removed (else the invariance would say nothing).
  if (independent_removes) {
    EXPECT_LT(r.kept_independent, r.candidates) << what;
  }
  for (int s = 0; s < 24; ++s)
    EXPECT_LT(r.kept_per_set[static_cast<std::size_t>(s)], r.kept_independent) << what << " set " << s;
  const Invariance inv = check_invariance(scene, r);
  EXPECT_GT(inv.views, 1000u);
  EXPECT_EQ(inv.independent_mismatch, 0u) << what;
  EXPECT_EQ(inv.set_mismatch, 0u) << what;
}

TEST(MipElimination, ViewSetFollowsTheShearWarpFactorisation) {
  // w: the largest |d| (the first axis on a tie); bit 2: d_w < 0; bits 1, 0: s_u, s_v < 0, with
  // s = -d_u / d_w.
  EXPECT_EQ(voxellist::view_set({0.0, 0.0, 1.0}), 16);
  EXPECT_EQ(voxellist::view_set({0.0, 0.0, -1.0}), 20);
  EXPECT_EQ(voxellist::view_set({0.2, -0.3, 1.0}), 16 + 2);       // s_u = -0.2 < 0, s_v = 0.3
  EXPECT_EQ(voxellist::view_set({0.2, -0.3, -1.0}), 16 + 4 + 1);  // s_u = 0.2, s_v = -0.3
  EXPECT_EQ(voxellist::view_set({1.0, 1.0, 0.0}), 0 + 2);         // a tie: x; u = y, s_u = -1
  EXPECT_EQ(voxellist::view_set({0.5, -1.0, -1.0}), 8 + 4 + 1);   // a tie: y; (u, v) = (x, z)
  EXPECT_EQ(voxellist::view_set({1.0, 1.0, 1.0}), 3);
  EXPECT_THROW(voxellist::view_set({0.0, 0.0, 0.0}), InputError);
}

TEST(MipElimination, ImagesUnchangedOnNoise) {
  expect_invariant(noise({14, 12, 13}, 1), full_with_sets(), "noise");
  EliminationOptions o = full_with_sets();
  o.replace_removed = true;
  expect_invariant(noise({13, 14, 12}, 14), o, "noise, replacement");
}

TEST(MipElimination, ImagesUnchangedOnSmoothBlobs) {
  expect_invariant(blobs({16, 17, 15}, 2), full_with_sets(), "blobs", false);
}

TEST(MipElimination, ImagesUnchangedOnPlateaus) {
  expect_invariant(plateaus({16, 13, 12}, 3), full_with_sets(), "plateaus");
  // With the replacement, and the fast test alone.
  EliminationOptions o = full_with_sets();
  o.replace_removed = true;
  expect_invariant(plateaus({12, 15, 13}, 4), o, "plateaus, replacement");
  o.test = EliminationOptions::Test::kFast;
  expect_invariant(plateaus({13, 12, 14}, 5), o, "plateaus, fast");
}

TEST(MipElimination, ImagesUnchangedWhereTheVolumeTouchesItsFaces) {
  expect_invariant(faces({12, 15, 18}, 6), full_with_sets(), "faces");
  EliminationOptions o = full_with_sets();
  o.test = EliminationOptions::Test::kNone;  // the sweeps on all voxels
  expect_invariant(faces({15, 12, 13}, 7), o, "faces, sweeps alone", false);
}

// Voxels below the floor are not extracted; the elimination is told so and must not let them
// stand in for a removed voxel.
TEST(MipElimination, ImagesUnchangedWithAFloor) {
  const Raw raw = plateaus({14, 13, 12}, 8);
  const std::uint16_t floor = 16000;
  // The transfer function's visible support starts between 15999 and 16000: extraction there.
  const Scene scene = mip_scene(raw, 40, (floor - 0.5) / 65535.0);
  const EliminationResult r = voxellist::eliminate(raw.v, raw.dims, floor, full_with_sets());
  std::size_t below = 0;
  for (std::size_t i = 0; i < raw.v.size(); ++i) {
    below += raw.v[i] < floor;
    EXPECT_TRUE(raw.v[i] >= floor || (r.kept[i] == 0 && r.kept_for_set[i] == 0));
  }
  EXPECT_EQ(r.candidates, raw.v.size() - below);
  const Invariance inv = check_invariance(scene, r);
  EXPECT_EQ(inv.independent_mismatch, 0u);
  EXPECT_EQ(inv.set_mismatch, 0u);
}

// The kept set of another view-set is not good enough: the view-sets are really direction-specific
// (and the invariance test can see a wrong set).
TEST(MipElimination, AnotherViewSetChangesSomeImages) {
  const Raw raw = blobs({16, 16, 16}, 9);
  const Scene scene = mip_scene(raw, 40);
  const EliminationResult r = voxellist::eliminate(raw.v, raw.dims, 0, full_with_sets());
  Mip all(scene, {});
  std::size_t changed = 0, views = 0;
  for (int a = 0; a < 360; a += 30) {
    Scene s = scene;
    s.camera.azimuth_deg = a + 10.0;
    s.camera.elevation_deg = 20.0;
    const View view = s.view();
    const int set = voxellist::view_set(view.forward);
    Mip wrong(scene, kept_for(r, set ^ 2));  // the other sign of s_u
    changed += !test::bit_identical(all.render(view), wrong.render(view));
    ++views;
  }
  EXPECT_GE(changed, views / 2);
}

// Lossy: with tolerance t (16-bit units) every ray maximum drops by at most t, so the 12-bit value
// the renderer classifies by drops by at most t * 4095 / 65535 plus one step of rounding; on the
// grey ramp (intensity = value) and through the bilinear warp (a convex combination) an image
// channel by at most (t * 4095 / 65535 + 1) / 4095 = 0.01856 for t = 1200. Measured: 0.0152 with
// the full test spending the tolerance, 0.0175 with the shadowed-voxel sweep spending it.
TEST(MipElimination, ToleranceBoundsTheImageError) {
  const Raw raw = blobs({16, 15, 14}, 10);
  const Scene scene = mip_scene(raw, 40);
  for (const EliminationOptions::Test test : {EliminationOptions::Test::kFull, EliminationOptions::Test::kNone}) {
    EliminationOptions exact = full_with_sets(), lossy = full_with_sets();
    exact.test = lossy.test = test;
    lossy.replace_removed = true;  // the replacement and the tolerance together
    lossy.tolerance = 1200;
    const EliminationResult r0 = voxellist::eliminate(raw.v, raw.dims, 0, exact);
    const EliminationResult r = voxellist::eliminate(raw.v, raw.dims, 0, lossy);
    if (test == EliminationOptions::Test::kFull) {
      EXPECT_LT(r.kept_independent, r0.kept_independent * 9 / 10);
    }
    std::size_t kept0 = 0, kept = 0;
    for (int s = 0; s < 24; ++s)
      kept0 += r0.kept_per_set[static_cast<std::size_t>(s)], kept += r.kept_per_set[static_cast<std::size_t>(s)];
    EXPECT_LT(kept, kept0);
    const double bound = (lossy.tolerance * 4095.0 / 65535.0 + 1.0) / 4095.0 + 1e-6;
    Mip all(scene, {});
    Mip independent(scene, kept_of(r));
    std::vector<std::unique_ptr<Mip>> per_set(24);
    double worst = 0.0;
    for (const View& view : directions(scene)) {
      const int s = voxellist::view_set(view.forward);
      if (!per_set[static_cast<std::size_t>(s)])
        per_set[static_cast<std::size_t>(s)] = std::make_unique<Mip>(scene, kept_for(r, s));
      const Image reference = all.render(view);
      worst = std::max(worst, max_abs(reference, independent.render(view)));
      worst = std::max(worst, max_abs(reference, per_set[static_cast<std::size_t>(s)]->render(view)));
    }
    EXPECT_LE(worst, bound);
    EXPECT_GT(worst, 0.0);  // the tolerance was used
  }
}

// Hand-made: a voxel behind a bright 2 x 2 block that covers every predecessor a ray of view-set 16
// (w = z, d_z > 0, s_u, s_v >= 0: u and v step by 0 or -1 per slice) can come from is shadowed for
// that set (and its reverse, 20), but a ray of set 18 (s_u < 0: u steps by 0 or +1) can pass beside
// the block, so there it stays; a voxel behind a single bright voxel stays for every set.
TEST(MipElimination, SweepsRemoveShadowedVoxelsAndKeepVoxelsARayCanReachAroundAWall) {
  Raw r = make_raw({9, 9, 9});
  for (auto& x : r.v) x = 100;
  const std::size_t hidden = r.index(3, 3, 4), open = r.index(6, 6, 4);
  r.v[hidden] = r.v[open] = 500;
  for (const glm::ivec2 d : {glm::ivec2(0, 0), glm::ivec2(1, 0), glm::ivec2(0, 1), glm::ivec2(1, 1)})
    r.v[r.index(3 + d.x, 3 + d.y, 3)] = 1000;
  r.v[r.index(6, 6, 3)] = 1000;
  const EliminationResult e = voxellist::eliminate(r.v, r.dims, 0, full_with_sets());
  ASSERT_TRUE(e.kept[hidden]);  // the maximum of rays along x and y
  ASSERT_TRUE(e.kept[open]);
  EXPECT_FALSE((e.kept_for_set[hidden] >> 16) & 1u);
  EXPECT_FALSE((e.kept_for_set[hidden] >> 20) & 1u);
  EXPECT_TRUE((e.kept_for_set[hidden] >> 18) & 1u);
  EXPECT_TRUE((e.kept_for_set[hidden] >> 17) & 1u);
  for (int s = 0; s < 16; ++s) EXPECT_TRUE((e.kept_for_set[hidden] >> s) & 1u) << s;
  EXPECT_EQ(e.kept_for_set[open], 0xFFFFFFu);
  for (int s = 0; s < 24; ++s) EXPECT_TRUE((e.kept_for_set[r.index(3, 3, 3)] >> s) & 1u) << s;
}

// On a constant volume every ray of a view-set needs one voxel; the shadowed-voxel sweep keeps the
// voxels a ray may start at (the three entry faces: n^3 - (n - 1)^3), the leading-voxel sweep none
// of them can go (each is some ray's only kept voxel). Sets s and s ^ 4 are the same rays.
TEST(MipElimination, ConstantVolumeKeepsTheEntryFacesOfEachSet) {
  Raw r = make_raw({10, 10, 10});
  for (auto& x : r.v) x = 3000;
  EliminationOptions o = full_with_sets();
  o.test = EliminationOptions::Test::kNone;
  const EliminationResult e = voxellist::eliminate(r.v, r.dims, 0, o);
  for (int s = 0; s < 24; ++s) EXPECT_EQ(e.kept_per_set[static_cast<std::size_t>(s)], 1000u - 729u) << s;
  for (std::size_t i = 0; i < r.v.size(); ++i)
    for (int s = 0; s < 24; s += 8) ASSERT_EQ((e.kept_for_set[i] >> s) & 0xFu, (e.kept_for_set[i] >> (s + 4)) & 0xFu);
}

// Large buckets of equal-ish values (plateaus plus a little noise), so that the buckets' voxels
// and the view-sets are shared among threads.
TEST(MipElimination, ResultDoesNotDependOnTheThreadCount) {
  Raw r = plateaus({32, 30, 28}, 11);
  std::mt19937 rng(12);
  for (auto& x : r.v) x = static_cast<std::uint16_t>(x + rng() % 200u);
  for (const bool replace : {false, true})
    for (const std::uint16_t tolerance : {std::uint16_t{0}, std::uint16_t{2000}}) {
      EliminationOptions o = full_with_sets();
      o.tolerance = tolerance;
      o.replace_removed = replace;
      o.threads = 1;
      const EliminationResult one = voxellist::eliminate(r.v, r.dims, 0, o);
      o.threads = 2;
      const EliminationResult two = voxellist::eliminate(r.v, r.dims, 0, o);
      o.threads = 3;
      const EliminationResult three = voxellist::eliminate(r.v, r.dims, 0, o);
      EXPECT_EQ(one.kept, two.kept);
      EXPECT_EQ(one.kept, three.kept);
      EXPECT_EQ(one.kept_for_set, two.kept_for_set);
      EXPECT_EQ(one.kept_for_set, three.kept_for_set);
      EXPECT_LT(one.kept_independent, one.candidates);
    }
}

TEST(MipElimination, FullTestRemovesAtLeastWhatTheFastTestRemoves) {
  const Raw raw = smoothed_noise({20, 20, 20}, 13);
  EliminationOptions fast, full;
  fast.test = EliminationOptions::Test::kFast;
  const EliminationResult a = voxellist::eliminate(raw.v, raw.dims, 0, fast);
  const EliminationResult b = voxellist::eliminate(raw.v, raw.dims, 0, full);
  EXPECT_LT(b.kept_independent, a.kept_independent);
  EXPECT_TRUE(a.kept_for_set.empty());
}

TEST(MipElimination, BadInputIsAnInputError) {
  EliminationOptions o;
  EXPECT_THROW(voxellist::eliminate(std::vector<std::uint16_t>(7), {2, 2, 2}, 0, o), InputError);
  EXPECT_THROW(voxellist::eliminate({}, {0, 2, 2}, 0, o), InputError);
  o.distance = 0;
  EXPECT_THROW(voxellist::eliminate(std::vector<std::uint16_t>(8), {2, 2, 2}, 0, o), InputError);
  o.distance = 31;
  EXPECT_THROW(voxellist::eliminate(std::vector<std::uint16_t>(8), {2, 2, 2}, 0, o), InputError);
}

}  // namespace
}  // namespace hvr
