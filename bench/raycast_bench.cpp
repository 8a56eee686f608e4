// Google Benchmark: the reference ray caster on the Marschner–Lobb phantom at 512^2 —
// ms per frame and samples per second, for the reference settings and the fast settings.
#include <benchmark/benchmark.h>

#include "core/renderer.h"
#include "core/scene.h"
#include "raycast/structured_raycaster.h"

namespace {

void run(benchmark::State& state, const nlohmann::json& options, const char* mode) {
  hvr::raycast::register_methods();
  nlohmann::json doc = hvr::default_scene_json(static_cast<int>(state.range(0)));
  doc["image"] = {{"width", 512}, {"height", 512}};
  doc["mode"] = mode;
  if (std::string(mode) == "iso") doc["shading"] = {{"model", "phong"}};
  const hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  hvr::MethodOptions mo;
  mo.json = options;
  mo.threads = static_cast<int>(state.range(1));
  auto renderer = hvr::make_renderer("raycast", mo);
  renderer->prepare(scene);
  const hvr::View view = scene.view();
  std::uint64_t samples = 0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    hvr::Image image = renderer->render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
    samples += stats.samples + stats.voxels;
  }
  state.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(samples), benchmark::Counter::kIsRate);
  state.counters["samples_per_frame"] =
      benchmark::Counter(static_cast<double>(samples), benchmark::Counter::kAvgIterations);
}

void BM_RaycastReference(benchmark::State& state) { run(state, {{"step", 0.25}}, "dvr"); }
void BM_RaycastFast(benchmark::State& state) {
  run(state, {{"step", 0.25}, {"early_termination", 0.998}, {"empty_space_skipping", true}}, "dvr");
}
void BM_RaycastIso(benchmark::State& state) { run(state, nlohmann::json::object(), "iso"); }

// Args: phantom size, threads.
BENCHMARK(BM_RaycastReference)->Args({41, 1})->Args({41, 2})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RaycastFast)->Args({41, 2})->Args({161, 2})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RaycastIso)->Args({41, 2})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
