// Google Benchmark: shearwarp's MIP family on 128^3 phantoms (docs/mip.md, the analogue of 000
// Table 4.2): MIP by the object path and by the value-sorted list, without and with elimination
// (the direction-independent fast and full tests, and the view-set lists), windowed MIP (a window set on a
// list sorted for the whole ramp: its low entries are skipped), LMIP (exact and the thesis's two
// rules), depth-shaded MIP and the MIP of contours. Preparation is outside the timed loop.
// Counters: voxels projected per frame and voxels in the list the frame used.
#include <benchmark/benchmark.h>

#include "core/renderer.h"
#include "core/scene.h"
#include "voxellist/shear_warp.h"

namespace {

enum Variant { kComposite, kSorted, kFast, kViewSets, kWindowed, kWindowedViewSets, kLmip, kLmipTwoBuffer, kDmip, kContours, kFull };

// range(0): 0 Shepp-Logan, 1 Marschner-Lobb; range(1): image side; range(2): Variant; range(3): threads.
void BM_MipFamily(benchmark::State& state) {
  const auto variant = static_cast<Variant>(state.range(2));
  nlohmann::json doc = hvr::default_scene_json(128);
  doc["volume"]["phantom"] = state.range(0) == 0 ? "shepp-logan" : "marschner-lobb";
  doc["image"] = {{"width", state.range(1)}, {"height", state.range(1)}};
  // A grey ramp from the lowest value: every non-zero voxel is listed (MIP "without windowing").
  doc["transfer_function"] = {{"points", {{0, 1, 1, 1, 0}, {1, 1, 1, 1, 1}}}};
  doc["mode"] = variant == kLmip || variant == kLmipTwoBuffer ? "lmip" : variant == kDmip ? "dmip" : "mip";
  doc["lmip"] = {{"threshold", 0.5}};
  doc["dmip"] = {{"front", 1.0}, {"back", 0.25}};
  const hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  hvr::MethodOptions mo;
  mo.threads = static_cast<int>(state.range(3));
  switch (variant) {
    case kComposite: mo.json = {{"mip", "composite"}}; break;
    case kFast: mo.json = {{"elimination", "fast"}}; break;
    case kFull: mo.json = {{"elimination", "full"}}; break;
    case kViewSets:
    case kWindowedViewSets: mo.json = {{"elimination", "view_sets"}}; break;
    case kLmipTwoBuffer: mo.json = {{"lmip_rule", "two_buffer"}}; break;
    case kContours: mo.json = {{"mip", "contours"}}; break;
    default: break;
  }
  hvr::voxellist::register_methods();
  auto renderer = hvr::make_renderer("shearwarp", mo);
  renderer->prepare(scene);
  auto* shear_warp = dynamic_cast<hvr::voxellist::ShearWarpRenderer*>(renderer.get());
  if (variant == kWindowed || variant == kWindowedViewSets) shear_warp->value_sorted()->set_window(0.7f, 0.3f);
  const hvr::View view = scene.view();
  {
    hvr::FrameStats warm;  // a view set's list is built on its first frame
    renderer->render(view, warm);
  }
  std::uint64_t projected = 0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    benchmark::DoNotOptimize(renderer->render(view, stats).pixels().data());
    projected += stats.voxels;
  }
  state.counters["projected_per_frame"] = benchmark::Counter(static_cast<double>(projected), benchmark::Counter::kAvgIterations);
  if (const auto* sorted = shear_warp->value_sorted())
    state.counters["list_voxels"] = static_cast<double>(sorted->counters().list_voxels);
}

}  // namespace

// One thread for the table (the dev VM's second core is shared), two for the thread scaling.
BENCHMARK(BM_MipFamily)
    ->ArgsProduct({{0, 1}, {256, 512}, {kComposite, kSorted, kFast, kFull, kViewSets, kWindowed, kWindowedViewSets, kLmip, kLmipTwoBuffer, kDmip, kContours}, {1}})
    ->ArgsProduct({{1}, {512}, {kComposite, kSorted, kLmip, kDmip}, {2}})
    ->Iterations(40)  // fixed: each repetition prepares once (full elimination takes seconds)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
