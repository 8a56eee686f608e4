// Google Benchmark: slice3d with and without stencil clipping (004 §2.1, docs/stencil-clip.md) on
// Marschner–Lobb 128^3 at 512^2, step 0.5: ms per frame for no clip, a box, a 64-segment sphere
// and a 2304-triangle torus mesh, kept outside; and the reference ray caster's analytic clip on
// the same scenes. slice3d skips when there is no GL context.
#include <cmath>
#include <memory>
#include <numbers>

#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "gl/context.h"
#include "gl/slice3d_renderer.h"
#include "raycast/structured_raycaster.h"

namespace {

// The torus of tests/gl/stencil_clip_test.cpp: around the z axis, radii 0.55 and 0.25.
hvr::TriangleMesh torus(int around, int tube) {
  const double pi = std::numbers::pi;
  hvr::TriangleMesh m;
  for (int i = 0; i < around; ++i)
    for (int j = 0; j < tube; ++j) {
      const double u = 2 * pi * i / around, v = 2 * pi * j / tube, rho = 0.55 + 0.25 * std::cos(v);
      m.vertices.push_back({rho * std::cos(u), rho * std::sin(u), 0.25 * std::sin(v)});
    }
  auto at = [&](int i, int j) { return (i % around) * tube + (j % tube); };
  for (int i = 0; i < around; ++i)
    for (int j = 0; j < tube; ++j) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return m;
}

// range(0): 0 no clip, 1 box, 2 sphere, 3 torus mesh.
hvr::Scene clip_scene(int shape) {
  nlohmann::json doc = hvr::default_scene_json(128);
  doc["image"] = {{"width", 512}, {"height", 512}};
  doc["camera"] = {{"azimuth", 30}, {"elevation", 20}};
  if (shape == 1) doc["clip"] = {{"box", {{"min", {-0.53, -0.41, -0.37}}, {"max", {0.47, 0.61, 0.43}}}}};
  if (shape == 2) doc["clip"] = {{"sphere", {{"center", {0.1, -0.05, 0.08}}, {"radius", 0.62}}}};
  hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  if (shape == 3) {
    hvr::ClipGeometry g;
    g.shape = hvr::ClipGeometry::Shape::kMesh;
    auto mesh = std::make_shared<hvr::TriangleMesh>(torus(48, 24));
    g.inside_test = std::make_shared<hvr::InsideTest>(*mesh);
    g.mesh = std::move(mesh);
    scene.clip = g;
  }
  return scene;
}

void run(benchmark::State& state, const char* method) {
  const hvr::Scene scene = clip_scene(static_cast<int>(state.range(0)));
  hvr::MethodOptions mo;
  mo.json = {{"step", 0.5}};
  auto renderer = hvr::make_renderer(method, mo);
  renderer->prepare(scene);
  const hvr::View view = scene.view();
  for (auto _ : state) {
    hvr::FrameStats stats;
    hvr::Image image = renderer->render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
  }
}
void BM_Slice3dClip(benchmark::State& state) {
  if (!hvr::bench::gl_available(state)) return;
  run(state, "slice3d");
}
BENCHMARK(BM_Slice3dClip)->ArgName("clip")->DenseRange(0, 3)->Unit(benchmark::kMillisecond)->UseRealTime();

// The reference: the analytic clip per sample (the mesh's exact parity test per sample is the
// costly one), all threads.
void BM_RaycastClip(benchmark::State& state) {
  hvr::raycast::register_methods();
  run(state, "raycast");
}
BENCHMARK(BM_RaycastClip)
    ->ArgName("clip")
    ->DenseRange(0, 3)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
