// Google Benchmark: the sweep renderer's two columns of 002's Table 1 (hardware and software
// resampling) for Density (DVR) and Iso mode, Shepp-Logan at 512^2; docs/sweep.md has the phase
// breakdown from `hvr render --stats`. Skips when there is no GL context.
#include <benchmark/benchmark.h>

#include "core/renderer.h"
#include "core/scene.h"
#include "sweep/sweep_renderer.h"

namespace {

// range(0): volume size; range(1): 0 Density, 1 Iso; range(2): 0 GPU, 1 CPU resampling.
void BM_Sweep(benchmark::State& state) {
  nlohmann::json doc = hvr::default_scene_json(static_cast<int>(state.range(0)));
  doc["volume"]["phantom"] = "shepp-logan";
  doc["image"] = {{"width", 512}, {"height", 512}};
  if (state.range(1) == 1) {
    doc["mode"] = "iso";
    doc["shading"] = {{"model", "phong"}};
  }
  const hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  hvr::MethodOptions mo;
  mo.json = {{"step", 1.0}, {"resampling", state.range(2) == 0 ? "gpu" : "cpu"}};
  hvr::sweep::register_methods();
  std::unique_ptr<hvr::Renderer> renderer;
  try {
    renderer = hvr::make_renderer("sweep", mo);
    renderer->prepare(scene);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  const hvr::View view = scene.view();
  std::uint64_t samples = 0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    benchmark::DoNotOptimize(renderer->render(view, stats).pixels().data());
    samples += stats.samples;
  }
  state.counters["samples_per_frame"] = benchmark::Counter(static_cast<double>(samples), benchmark::Counter::kAvgIterations);
}

}  // namespace

BENCHMARK(BM_Sweep)->ArgsProduct({{128}, {0, 1}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
