// Google Benchmark: slice3d and slice2d on the Marschner–Lobb phantom at 512^2 (llvmpipe on CPU-only machines),
// ms per frame for slice spacings and accumulation precisions. Skips when there is no GL context.
#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "gl/context.h"
#include "core/phantoms/phantoms.h"
#include "gl/compositing.h"
#include "gl/errors.h"
#include "gl/framebuffer.h"
#include "gl/loader.h"
#include "gl/objects.h"
#include "gl/shaders.h"
#include "gl/slice3d_renderer.h"

namespace {

void run_slicer(benchmark::State& state, const char* method, const nlohmann::json& options);

void BM_Slice3d(benchmark::State& state, const char* precision) {
  run_slicer(state, "slice3d", {{"step", static_cast<double>(state.range(1)) / 100.0}, {"precision", precision}});
}

void BM_Slice2d(benchmark::State& state, bool interpolate) {
  run_slicer(state, "slice2d", {{"step", static_cast<double>(state.range(1)) / 100.0}, {"interpolate", interpolate}});
}

void run_slicer(benchmark::State& state, const char* method, const nlohmann::json& options) {
  if (!hvr::bench::gl_available(state)) return;
  nlohmann::json doc = hvr::default_scene_json(static_cast<int>(state.range(0)));
  doc["image"] = {{"width", 512}, {"height", 512}};
  const hvr::Scene scene = hvr::parse_scene(doc, "<bench>", ".");
  hvr::MethodOptions mo;
  mo.json = options;
  auto renderer = hvr::make_renderer(method, mo);
  renderer->prepare(scene);
  const hvr::View view = scene.view();
  std::uint64_t fragments = 0;
  double slices_ms = 0.0;  // the slicing loop alone (no target set-up, no readback)
  for (auto _ : state) {
    hvr::FrameStats stats;
    hvr::Image image = renderer->render(view, stats);
    benchmark::DoNotOptimize(image.pixels().data());
    fragments += stats.fragments;
    for (const auto& [phase, ms] : stats.phases_ms)
      if (phase == "slices") slices_ms += ms;
  }
  state.counters["fragments_per_s"] = benchmark::Counter(static_cast<double>(fragments), benchmark::Counter::kIsRate);
  state.counters["loop_fragments_per_s"] = static_cast<double>(fragments) / (slices_ms * 1e-3);
  state.counters["fragments_per_frame"] =
      benchmark::Counter(static_cast<double>(fragments), benchmark::Counter::kAvgIterations);
}

// The driver's raw fill rate for what slicing does per fragment: one 3D-texture fetch, one
// transfer-function fetch and a blend, over `layers` full-screen quads at 512^2 into RGBA16F.
void BM_FillRateLimit(benchmark::State& state) {
  using namespace hvr::gl;
  std::shared_ptr<Context> context;
  try {
    context = shared_context(ContextKind::kAuto);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  const int layers = static_cast<int>(state.range(0));
  Program program = build_program("slice3d.vert", "fillrate.frag");
  const auto ph = hvr::phantoms::make_phantom("marschner-lobb", 41);
  const auto samples = hvr::normalised_samples(ph.volume, ph.window);
  Texture volume, tf;
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, volume.id());
  glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, 41, 41, 41, 0, GL_RED, GL_FLOAT, samples.data());
  set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
  glActiveTexture(GL_TEXTURE1);
  upload_transfer_function(tf, hvr::TransferFunction(), 4096);
  std::vector<float> quads;
  for (int l = 0; l < layers; ++l) {
    const float z = -0.99f + 1.98f * static_cast<float>(l) / static_cast<float>(std::max(layers - 1, 1));
    for (const auto& [x, y] : {std::pair{-1.f, -1.f}, {1.f, -1.f}, {1.f, 1.f}, {-1.f, -1.f}, {1.f, 1.f}, {-1.f, 1.f}})
      quads.insert(quads.end(), {x, y, z});
  }
  VertexArray vao;
  Buffer buffer;
  glBindVertexArray(vao.id());
  glBindBuffer(GL_ARRAY_BUFFER, buffer.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(quads.size() * sizeof(float)), quads.data(), GL_STATIC_DRAW);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  OffscreenTarget target(512, 512, Precision::kRgba16f);
  glUseProgram(program.id());
  const glm::mat4 identity(1.0f);
  glUniformMatrix4fv(glGetUniformLocation(program.id(), "u_clip_from_world"), 1, GL_FALSE, &identity[0][0]);
  glUniform1i(glGetUniformLocation(program.id(), "u_volume"), 0);
  glUniform1i(glGetUniformLocation(program.id(), "u_transfer_function"), 1);
  std::uint64_t fragments = 0;
  for (auto _ : state) {
    target.bind();
    begin_compositing(false);
    glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(quads.size() / 3));
    glFinish();
    fragments += static_cast<std::uint64_t>(layers) * 512 * 512;
  }
  end_compositing();
  check("fill-rate limit");
  state.counters["fragments_per_s"] = benchmark::Counter(static_cast<double>(fragments), benchmark::Counter::kIsRate);
}

BENCHMARK(BM_FillRateLimit)->Arg(100)->Arg(200)->Unit(benchmark::kMillisecond)->UseRealTime();

// Args: phantom size, step in hundredths of a reference length.
BENCHMARK_CAPTURE(BM_Slice3d, rgba16f, "rgba16f")->Args({41, 50})->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Slice3d, rgba32f, "rgba32f")->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Slice3d, rgba8, "rgba8")->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Slice2d, interpolated, true)->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Slice2d, plain, false)->Args({41, 25})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
