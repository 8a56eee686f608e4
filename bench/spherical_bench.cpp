// Google Benchmark: spherical domains (docs/spherical.md), ms per frame of slice3d's pixel-texture
// slicer and of raycast on the atmosphere phantom at 512^2. Arguments: phantom size (2 * size x size
// x size voxels), step in hundredths of a reference length. slice3d skips when there is no GL context.
#include <exception>
#include <string>

#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "gl/context.h"
#include "gl/slice3d_renderer.h"
#include "raycast/structured_raycaster.h"

namespace {

hvr::Scene atmosphere_scene(int size) {
  const nlohmann::json doc = {
      {"volume", {{"phantom", "atmosphere"}, {"size", size}}},
      {"transfer_function",
       {{"points",
         {{0.0, 0.0, 0.0, 0.0, 0.0}, {0.1, 0.2, 0.4, 1.0, 0.01}, {0.4, 1.0, 0.8, 0.3, 0.04}, {1.0, 1.0, 1.0, 1.0, 0.15}}}}},
      {"camera", {{"azimuth", -60}, {"elevation", 20}, {"zoom", 1.6}}},
      {"image", {{"width", 512}, {"height", 512}}}};
  return hvr::parse_scene(doc, "<bench>", ".");
}

void run(benchmark::State& state, const char* method, const char* precision) {
  if (std::string(method) == "slice3d") {
    if (!hvr::bench::gl_available(state)) return;
  }
  hvr::raycast::register_methods();
  const hvr::Scene scene = atmosphere_scene(static_cast<int>(state.range(0)));
  hvr::MethodOptions mo;
  mo.json = {{"step", static_cast<double>(state.range(1)) / 100.0}};
  if (precision) mo.json["precision"] = precision;
  auto renderer = hvr::make_renderer(method, mo);
  renderer->prepare(scene);
  const hvr::View view = scene.view();
  std::uint64_t fragments = 0, samples = 0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    hvr::Image image = renderer->render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
    fragments += stats.fragments;
    samples += stats.samples;
  }
  state.counters["fragments_per_frame"] =
      benchmark::Counter(static_cast<double>(fragments), benchmark::Counter::kAvgIterations);
  state.counters["samples_per_frame"] =
      benchmark::Counter(static_cast<double>(samples), benchmark::Counter::kAvgIterations);
}

void BM_SphericalSlice3d(benchmark::State& state) { run(state, "slice3d", "rgba16f"); }
void BM_SphericalRaycast(benchmark::State& state) { run(state, "raycast", nullptr); }

}  // namespace

BENCHMARK(BM_SphericalSlice3d)->Args({32, 50})->Args({32, 25})->Args({64, 50})->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_SphericalRaycast)->Args({32, 50})->Args({32, 25})->Args({64, 50})->Unit(benchmark::kMillisecond)
    ->UseRealTime();
