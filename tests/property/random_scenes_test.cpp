// No NaN out: random valid scenes — phantoms, transfer functions, modes, cameras including
// degenerate ones — through every method. Each either renders an image whose every channel is
// finite and in [0, 1], or refuses the scene with an InputError (a documented limit, such as MIP
// in the hybrid method or an eye inside the volume for sweep). Nothing else may happen.
#include <cmath>
#include <random>
#include <string>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "gl/slice3d_renderer.h"
#include "raycast/structured_raycaster.h"
#include "sweep/sweep_renderer.h"
#include "tests/support/gl.h"
#include "voxellist/shear_warp.h"

namespace hvr {
namespace {

nlohmann::json random_scene(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  auto pick = [&](int n) { return static_cast<int>(rng() % static_cast<unsigned>(n)); };
  const char* phantoms[] = {"marschner-lobb", "shepp-logan", "sphere", "blob", "ramp"};
  const char* modes[] = {"dvr", "mip", "iso"};
  nlohmann::json doc = default_scene_json(2 + pick(15));
  doc["volume"]["phantom"] = phantoms[pick(5)];
  doc["mode"] = modes[pick(3)];
  doc["iso"] = {{"value", pick(4) == 0 ? 0.0 : pick(4) == 0 ? 1.0 : unit(rng)}};
  // Transfer function: 2 to 6 points on increasing s, opacities often exactly 0 or 1.
  nlohmann::json points = nlohmann::json::array();
  const int n = 2 + pick(5);
  for (int i = 0; i < n; ++i) {
    const double s = n == 1 ? 0.0 : static_cast<double>(i) / (n - 1);
    const int kind = pick(4);
    const double a = kind == 0 ? 0.0 : kind == 1 ? 1.0 : unit(rng);
    points.push_back({s, unit(rng), unit(rng), unit(rng), a});
  }
  doc["transfer_function"] = {{"points", points}};
  if (pick(2) == 0) doc["shading"] = {{"model", "phong"}, {"light_direction", {unit(rng) - 0.5, unit(rng) - 0.5, -unit(rng) - 0.01}}};
  nlohmann::json camera = {{"projection", pick(2) == 0 ? "orthographic" : "perspective"},
                           {"azimuth", unit(rng) * 720.0 - 360.0},
                           {"elevation", pick(5) == 0 ? (pick(2) == 0 ? 90.0 : -90.0) : unit(rng) * 180.0 - 90.0},
                           {"roll", unit(rng) * 360.0},
                           {"zoom", std::exp(unit(rng) * 4.0 - 2.0)},
                           {"fov_y", 1.0 + unit(rng) * 169.0}};
  switch (pick(6)) {
    case 0: camera["eye"] = {0.1, -0.2, 0.3}; break;                                  // inside the volume
    case 1: camera["eye"] = {0.0, 0.0, 50.0}; break;                                  // far away, on an axis
    case 2: camera["eye"] = {0.0, 3.0, 0.0}; camera["up"] = {0.0, 0.0, 1.0}; break;  // looking straight down
    default: break;
  }
  doc["camera"] = camera;
  const int w = 1 + pick(24), h = 1 + pick(24);
  doc["image"] = {{"width", w}, {"height", h}};
  if (pick(3) == 0) doc["image"]["background"] = {0.1, 0.1, 0.2, 0.5};
  return doc;
}

TEST(RandomScenes, EveryMethodGivesFinitePixelsInRangeOrAnInputError) {
  raycast::register_methods();
  gl::register_methods();
  sweep::register_methods();
  voxellist::register_methods();
  const bool gl_available = test::context_missing("auto").empty();
  const std::vector<std::pair<std::string, nlohmann::json>> methods = {
      {"raycast", {{"step", 0.5}}},       {"raycast-analytic", {{"step", 0.5}}}, {"slice3d", {{"step", 0.5}}},
      {"slice2d", {{"step", 0.5}}},       {"hybrid", {{"step", 0.5}}},           {"sweep", {{"step", 0.5}}},
      {"sweep", {{"step", 0.5}, {"resampling", "cpu"}}},
      {"shearwarp", nlohmann::json::object()},
      {"shearwarp", {{"gradient_bits", 14}, {"buffers", "two_level"}, {"clip_planes", {{{"normal", {1, 0.3, 0}}, {"offset", 0.1}}}}}},
  };
  std::mt19937 rng(20261214);
  int rendered = 0, refused = 0;
  for (int i = 0; i < 60; ++i) {
    const nlohmann::json doc = random_scene(rng);
    Scene scene;
    try {
      scene = parse_scene(doc, "<random " + std::to_string(i) + ">", ".");
    } catch (const InputError&) {
      ++refused;
      continue;
    }
    for (const auto& [method, options] : methods) {
      const bool needs_gl = method.starts_with("slice") || method == "hybrid" ||
                            (method == "sweep" && !options.contains("resampling"));
      if (needs_gl && !gl_available) continue;
      const std::string where = method + " " + options.dump() + " on scene " + std::to_string(i) + ": " + doc.dump();
      try {
        MethodOptions mo;
        mo.json = options;
        auto r = make_renderer(method, mo);
        r->prepare(scene);
        FrameStats stats;
        const Image image = r->render(scene.view(), stats);
        ASSERT_EQ(image.width(), scene.width) << where;
        bool ok = true;
        glm::vec4 bad(0.0f);
        for (const glm::vec4& p : image.pixels())
          for (int c = 0; c < 4; ++c) {
            // Associated RGBA composited in float: "over" can round a hair above 1.
            const bool good = std::isfinite(p[c]) && p[c] >= 0.0f && p[c] <= 1.0f + 1e-5f;
            if (!good && ok) bad = p;
            ok = ok && good;
          }
        EXPECT_TRUE(ok) << where << "\nfirst bad pixel " << bad.r << " " << bad.g << " " << bad.b << " " << bad.a;
        ++rendered;
      } catch (const InputError&) {
        ++refused;
      }
    }
  }
  // The property must not hold vacuously: most combinations render. The documented refusals
  // (hybrid and sweep refuse MIP, the slicers refuse iso, sweep an eye inside the volume) are
  // about a quarter of the pairs: measured 315 rendered, 105 refused.
  EXPECT_GE(rendered, 2 * refused) << rendered << " rendered, " << refused << " refused";
}

}  // namespace
}  // namespace hvr
