// Google Benchmark: shearwarp per frame on Shepp-Logan at 512^2 in its three scene-derived modes,
// with 12- and 14-bit gradient codes; the side-by-side VolPack comparison is hvr_volpack_bench
// (docs/shearwarp.md). Counters: voxels visited and composited per frame.
#include <benchmark/benchmark.h>

#include "core/renderer.h"
#include "core/scene.h"
#include "voxellist/shear_warp.h"

namespace {

// range(0): volume size; range(1): 0 DVR (shaded), 1 iso, 2 MIP; range(2): gradient bits.
void BM_ShearWarp(benchmark::State& state) {
  nlohmann::json doc = hvr::default_scene_json(static_cast<int>(state.range(0)));
  doc["volume"]["phantom"] = "shepp-logan";
  doc["image"] = {{"width", 512}, {"height", 512}};
  doc["transfer_function"] = {{"points", {{0, 0, 0, 0, 0}, {0.15, 0, 0, 0, 0}, {0.2, 0.9, 0.7, 0.5, 0.8}, {1, 1, 1, 1, 1}}}};
  doc["shading"] = {{"model", "phong"}};
  doc["mode"] = state.range(1) == 0 ? "dvr" : state.range(1) == 1 ? "iso" : "mip";
  const hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  hvr::MethodOptions mo;
  mo.json = {{"gradient_bits", static_cast<int>(state.range(2))}};
  hvr::voxellist::register_methods();
  auto renderer = hvr::make_renderer("shearwarp", mo);
  renderer->prepare(scene);
  const hvr::View view = scene.view();
  std::uint64_t visited = 0, composited = 0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    benchmark::DoNotOptimize(renderer->render(view, stats).pixels().data());
    visited += stats.voxels;
    composited += stats.samples;
  }
  state.counters["voxels_per_frame"] = benchmark::Counter(static_cast<double>(visited), benchmark::Counter::kAvgIterations);
  state.counters["composited_per_frame"] =
      benchmark::Counter(static_cast<double>(composited), benchmark::Counter::kAvgIterations);
}

}  // namespace

BENCHMARK(BM_ShearWarp)->ArgsProduct({{128, 256}, {0, 1, 2}, {12, 14}})->Unit(benchmark::kMillisecond)->UseRealTime();
