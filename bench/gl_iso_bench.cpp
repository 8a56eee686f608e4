// Google Benchmark: gl-iso (004 §3) at 512^2 on a 128^3 phantom, the two shading variants and the
// unshaded surface: ms per frame, the bytes of the volume textures, and the image error against
// the reference ray caster's exact iso-surface (same shading, specular 0: gl-iso shades ambient +
// diffuse). Skips when there is no GL context.
#include <map>
#include <string>

#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "core/metrics.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "gl/context.h"
#include "gl/gl_iso_renderer.h"
#include "raycast/structured_raycaster.h"

namespace {

constexpr int kImage = 512;

hvr::Scene iso_scene(const std::string& phantom, double iso, bool shaded) {
  nlohmann::json doc = hvr::default_scene_json(128);
  doc["volume"]["phantom"] = phantom;
  doc["image"] = {{"width", kImage}, {"height", kImage}};
  doc["mode"] = "iso";
  doc["iso"] = {{"value", iso}};
  if (shaded) doc["shading"] = {{"model", "phong"}, {"specular", 0.0}};
  return hvr::parse_scene(doc, "<bench>", ".");
}

// The reference image per scene, computed once (the exact ray caster takes seconds at 512^2).
const hvr::Image& reference(const std::string& key, const hvr::Scene& scene) {
  static std::map<std::string, hvr::Image> cache;
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  hvr::raycast::register_methods();
  auto r = hvr::make_renderer("raycast", hvr::MethodOptions{});
  r->prepare(scene);
  hvr::FrameStats stats;
  return cache.emplace(key, r->render(scene.view(), stats)).first->second;
}

// range(0): 0 Marschner-Lobb at 0.5 (touches the box), 1 the blob at 0.5 (closed);
// range(1): 0 gradient, 1 gradient-less, 2 unshaded;
// range(2): 0 the multi-pass method (side both, boundary slices: the defaults), 1 boundary faces,
// 2 the single pass (side exterior).
void BM_GlIso(benchmark::State& state) {
  if (!hvr::bench::gl_available(state)) return;
  const std::string phantom = state.range(0) == 0 ? "marschner-lobb" : "blob";
  const bool shaded = state.range(1) != 2;
  const hvr::Scene scene = iso_scene(phantom, 0.5, shaded);
  hvr::MethodOptions mo;
  mo.json = {{"shading", state.range(1) == 1 ? "gradientless" : "gradient"}};
  if (state.range(2) == 1) mo.json["boundary"] = "faces";
  if (state.range(2) == 2) mo.json["side"] = "exterior";
  hvr::gl::GlIsoRenderer renderer(hvr::gl::parse_gl_iso_options(mo));
  renderer.prepare(scene);
  const hvr::View view = scene.view();
  hvr::Image image;
  std::map<std::string, double> phase_ms;
  for (auto _ : state) {
    hvr::FrameStats stats;
    image = renderer.render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
    for (const auto& [phase, ms] : stats.phases_ms) phase_ms[phase] += ms;
  }
  const double n = static_cast<double>(state.iterations());
  for (const auto& [phase, ms] : phase_ms) state.counters[phase + "_ms"] = ms / n;
  state.counters["texture_MiB"] = static_cast<double>(renderer.texture_bytes()) / (1024.0 * 1024.0);
  const hvr::ImageError e = hvr::compare_images(image, reference(phantom + (shaded ? "s" : "u"), scene));
  state.counters["rmse_lsb"] = e.rmse_lsb;
  state.counters["above_4lsb"] = e.fraction_above_4lsb;
}

}  // namespace

BENCHMARK(BM_GlIso)->ArgsProduct({{0, 1}, {0, 1, 2}, {0}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_GlIso)->ArgsProduct({{0}, {0}, {1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();
