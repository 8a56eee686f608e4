// Google Benchmark: slice3d on the Marschner–Lobb phantom at 512^2 (llvmpipe on CPU-only machines),
// ms per frame for slice spacings and accumulation precisions. Skips when there is no GL context.
#include <benchmark/benchmark.h>

#include "core/renderer.h"
#include "core/scene.h"
#include "gl/context.h"
#include "gl/slice3d_renderer.h"

namespace {

void BM_Slice3d(benchmark::State& state, const char* precision) {
  try {
    hvr::gl::shared_context(hvr::gl::ContextKind::kAuto);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  hvr::gl::register_methods();
  nlohmann::json doc = hvr::default_scene_json(static_cast<int>(state.range(0)));
  doc["image"] = {{"width", 512}, {"height", 512}};
  const hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  hvr::MethodOptions mo;
  mo.json = {{"step", static_cast<double>(state.range(1)) / 100.0}, {"precision", precision}};
  auto renderer = hvr::make_renderer("slice3d", mo);
  renderer->prepare(scene);
  const hvr::View view = scene.view();
  for (auto _ : state) {
    hvr::FrameStats stats;
    hvr::Image image = renderer->render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
  }
}

// Args: phantom size, step in hundredths of a reference length.
BENCHMARK_CAPTURE(BM_Slice3d, rgba16f, "rgba16f")->Args({41, 50})->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Slice3d, rgba32f, "rgba32f")->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Slice3d, rgba8, "rgba8")->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
