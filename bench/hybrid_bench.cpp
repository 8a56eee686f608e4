// Google Benchmark: what the hybrid method saves (003 §3). The sphere phantom with a faint,
// constant opacity inside a ball of chosen radius and none outside: the ball's share of the box sets
// how much space is empty, so the rows show where the texture pass stops paying for itself. Against
// the full reference ray cast and the ray caster's own (transfer-function-dependent) block skipping.
// Plus the start-position error of 24-bit depth for far/near 10 and 1000.
#include <cmath>

#include <benchmark/benchmark.h>

#include "core/renderer.h"
#include "core/scene.h"
#include "gl/hybrid_renderer.h"
#include "gl/slice3d_renderer.h"
#include "raycast/structured_raycaster.h"

namespace {

constexpr int kImage = 512;

// The sphere phantom (s = |p| / sqrt(3) over [-1, 1]^3) with opacity 0.02 where |p| < radius.
hvr::Scene ball_scene(int size, double radius) {
  nlohmann::json doc = hvr::default_scene_json(size);
  doc["volume"]["phantom"] = "sphere";
  doc["image"] = {{"width", kImage}, {"height", kImage}};
  const double s = radius / std::sqrt(3.0);
  doc["transfer_function"] = {{"points", {{0.0, 0.9, 0.8, 0.6, 0.02}, {s, 0.9, 0.8, 0.6, 0.02},
                                          {std::min(s + 1e-3, 1.0), 0.9, 0.8, 0.6, 0.0}, {1.0, 0.9, 0.8, 0.6, 0.0}}}};
  return hvr::parse_scene(doc, "<bench>", ".");
}

hvr::Scene phantom_scene(const char* phantom, int size) {
  nlohmann::json doc = hvr::default_scene_json(size);
  doc["volume"]["phantom"] = phantom;
  doc["image"] = {{"width", kImage}, {"height", kImage}};
  return hvr::parse_scene(doc, "<bench>", ".");
}

void time_frames(benchmark::State& state, const hvr::Scene& scene, const char* method, const nlohmann::json& options) {
  hvr::raycast::register_methods();
  hvr::gl::register_methods();
  hvr::MethodOptions mo;
  mo.json = options;
  std::unique_ptr<hvr::Renderer> renderer;
  try {
    renderer = hvr::make_renderer(method, mo);
    renderer->prepare(scene);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  const hvr::View view = scene.view();
  std::uint64_t samples = 0, rays = 0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    hvr::Image image = renderer->render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
    samples += stats.samples;
    rays += stats.rays;
  }
  state.counters["samples_per_ray"] = rays ? static_cast<double>(samples) / static_cast<double>(rays) : 0.0;
  state.counters["rays_per_frame"] = benchmark::Counter(static_cast<double>(rays), benchmark::Counter::kAvgIterations);
}

// range(0): ball radius in percent of the half box; range(1): 0 full ray cast, 1 block skipping, 2 hybrid.
void BM_HybridSavings(benchmark::State& state) {
  const hvr::Scene scene = ball_scene(128, static_cast<double>(state.range(0)) / 100.0);
  switch (state.range(1)) {
    case 0: time_frames(state, scene, "raycast", {{"step", 0.25}}); break;
    case 1: time_frames(state, scene, "raycast", {{"step", 0.25}, {"empty_space_skipping", true}}); break;
    default: time_frames(state, scene, "hybrid", {{"step", 0.25}}); break;
  }
}

// The phantoms as they are: Shepp-Logan (head in a mostly empty box) and Marschner-Lobb (dense).
void BM_HybridPhantom(benchmark::State& state, const char* phantom, const char* method) {
  const int size = std::string(phantom) == "marschner-lobb" ? 41 : 128;
  time_frames(state, phantom_scene(phantom, size), method, {{"step", 0.25}});
}

// Start positions unprojected from the depth buffer against the exact intersection of each pixel
// ray with its culling plane (double precision), perspective, near plane at far / range(0); 24-bit
// depth (range(1) = 24) or reversed float depth (range(1) = 32). Counters in voxels over the pixels
// that hit material: the error, and the least room left between the exact hit and where the ray
// starts (t_first + one sample spacing) after the margins: negative would mean a late start.
void BM_HybridDepthError(benchmark::State& state) {
  nlohmann::json doc = hvr::default_scene_json(128);
  doc["volume"]["phantom"] = "shepp-logan";
  doc["image"] = {{"width", kImage}, {"height", kImage}};
  doc["camera"] = {{"azimuth", 30}, {"elevation", 20}, {"projection", "perspective"}, {"fov_y", 40}};
  const hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  const hvr::View view = scene.view();
  const double voxel = scene.volume->min_spacing();
  hvr::gl::HybridOptions o;
  o.depth = state.range(1) == 24 ? hvr::gl::DepthFormat::kDepth24 : hvr::gl::DepthFormat::kDepth32f;
  o.far_over_near = static_cast<double>(state.range(0));
  o.slicing = hvr::gl::HybridSlicing::k3d;
  try {
    hvr::gl::HybridRenderer r(o);
    r.prepare(scene);
    for (auto _ : state) {
      hvr::FrameStats stats;
      benchmark::DoNotOptimize(r.render(view, stats).pixels().data());
    }
    const hvr::gl::RayLimits& l = r.last_limits();
    double worst = 0.0, sum = 0.0, room = 1e300;
    std::size_t n = 0;
    for (int y = 0; y < view.height; ++y)
      for (int x = 0; x < view.width; ++x) {
        const std::size_t i = static_cast<std::size_t>(y) * view.width + x;
        if (std::isnan(l.t_hit[i])) continue;
        const hvr::Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        const double dn = glm::dot(ray.direction, l.plane_normal);
        const double k = std::round((glm::dot(ray.origin + l.t_hit[i] * ray.direction, l.plane_normal) - l.plane_offset) /
                                    l.plane_spacing);
        const double exact = (l.plane_offset + k * l.plane_spacing - glm::dot(ray.origin, l.plane_normal)) / dn;
        const double e = std::abs(l.t_hit[i] - exact) / voxel;
        worst = std::max(worst, e);
        sum += e;
        const double h = l.plane_spacing / std::abs(dn);
        room = std::min(room, (exact - (l.t_first[i] + h)) / voxel);
        ++n;
      }
    state.counters["start_error_max_voxels"] = worst;
    state.counters["start_error_mean_voxels"] = n ? sum / static_cast<double>(n) : 0.0;
    state.counters["start_room_min_voxels"] = room;
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
  }
}

}  // namespace

BENCHMARK(BM_HybridSavings)
    ->ArgsProduct({{20, 40, 60, 80, 100, 120, 173}, {0, 1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_HybridPhantom, shepp_logan_raycast, "shepp-logan", "raycast")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_HybridPhantom, shepp_logan_hybrid, "shepp-logan", "hybrid")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_HybridPhantom, marschner_lobb_raycast, "marschner-lobb", "raycast")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_HybridPhantom, marschner_lobb_hybrid, "marschner-lobb", "hybrid")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_HybridDepthError)->ArgsProduct({{10, 1000}, {24, 32}})->Iterations(1)->Unit(benchmark::kMillisecond)->UseRealTime();
