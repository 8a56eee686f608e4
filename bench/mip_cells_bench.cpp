// Google Benchmark: mipcells against raycast's MIP at 256^2 on Marschner-Lobb and Shepp-Logan.
// raycast's grid MIP is exact per trilinear cell, as mipcells is, so the two are compared at equal
// (zero) error; the max_err_lsb counter is mipcells' measured difference from raycast. Counters:
// cells reached in the sorted list, exact segment maxima and pixel tests per frame (docs/mipcells.md).
#include <map>
#include <utility>

#include <benchmark/benchmark.h>

#include "core/metrics.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "raycast/structured_raycaster.h"
#include "voxellist/mip_cells.h"
#include "voxellist/shear_warp.h"

namespace {

// range: 0 Marschner-Lobb (its default transfer function, transparent below 0.3), 1 Shepp-Logan
// (transparent below 0.15, as a window on soft tissue would be).
hvr::Scene mip_scene(int size, int phantom) {
  nlohmann::json doc = hvr::default_scene_json(size);
  doc["mode"] = "mip";
  doc["image"] = {{"width", 256}, {"height", 256}};
  if (phantom == 1) {
    doc["volume"]["phantom"] = "shepp-logan";
    doc["transfer_function"] = {{"points", {{0, 0, 0, 0, 0}, {0.15, 0, 0, 0, 0}, {0.3, 0.9, 0.7, 0.5, 0.5}, {1, 1, 1, 1, 1}}}};
  }
  return hvr::parse_scene(doc, "<bench>", ".");
}

const hvr::Image& raycast_image(const hvr::Scene& scene, int size, int phantom) {
  static std::map<std::pair<int, int>, hvr::Image> cache;
  auto it = cache.find({size, phantom});
  if (it != cache.end()) return it->second;
  hvr::raycast::register_methods();
  hvr::MethodOptions mo;
  mo.json = {{"step", 0.05}};
  auto r = hvr::make_renderer("raycast", mo);
  r->prepare(scene);
  hvr::FrameStats stats;
  return cache[{size, phantom}] = r->render(scene.view(), stats);
}

// range(0): volume size; range(1): phantom; range(2): 0 everything on, 1 no elimination, 2 no bound.
void BM_MipCells(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0)), phantom = static_cast<int>(state.range(1));
  const hvr::Scene scene = mip_scene(size, phantom);
  hvr::MethodOptions mo;
  if (state.range(2) == 1) mo.json = {{"elimination", false}};
  if (state.range(2) == 2) mo.json = {{"bound", false}};
  hvr::voxellist::MipCellsRenderer renderer(hvr::voxellist::parse_mip_cells_options(mo));
  renderer.prepare(scene);
  const hvr::View view = scene.view();
  hvr::Image image;
  for (auto _ : state) {
    hvr::FrameStats stats;
    image = renderer.render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
  }
  const hvr::voxellist::MipCellsFrame& f = renderer.last_frame();
  state.counters["list_cells"] = static_cast<double>(f.list_cells);
  state.counters["cells_reached"] = static_cast<double>(f.cells_reached);
  state.counters["exact"] = static_cast<double>(f.exact_evaluations);
  state.counters["pixel_tests"] = static_cast<double>(f.pixel_tests);
  for (const auto& [key, value] : renderer.prepare_stats()) {
    if (key == "cells above the floor") state.counters["above_floor"] = value;
    if (key == "elimination s") state.counters["elimination_s"] = value;
  }
  state.counters["max_err_lsb"] = hvr::compare_images(image, raycast_image(scene, size, phantom)).max_abs_lsb;
}

void BM_RaycastMip(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0)), phantom = static_cast<int>(state.range(1));
  const hvr::Scene scene = mip_scene(size, phantom);
  hvr::raycast::register_methods();
  hvr::MethodOptions mo;
  mo.json = {{"step", 0.05}};
  auto renderer = hvr::make_renderer("raycast", mo);
  renderer->prepare(scene);
  const hvr::View view = scene.view();
  std::uint64_t cells = 0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    benchmark::DoNotOptimize(renderer->render(view, stats).pixels().data());
    cells += stats.voxels;
  }
  state.counters["cells_per_frame"] = benchmark::Counter(static_cast<double>(cells), benchmark::Counter::kAvgIterations);
}

}  // namespace

BENCHMARK(BM_MipCells)->ArgsProduct({{64, 128}, {0, 1}, {0, 1, 2}})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RaycastMip)->ArgsProduct({{64, 128}, {0, 1}})->Unit(benchmark::kMillisecond)->UseRealTime();
