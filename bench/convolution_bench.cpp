// Google Benchmark: clip-plane convolution (002 §4) at 512^2 on a 128^3 Marschner–Lobb volume,
// per filter: the GL passes (pass 1 + filter passes + readback, with the filter passes alone as a
// counter) and the CPU filters of core/image_filters.h on the same image. Skips without GL.
#include <benchmark/benchmark.h>

#include "bench/gl_bench.h"
#include "core/image_filters.h"
#include "core/scene.h"
#include "gl/context.h"
#include "gl/convolution.h"

namespace {

hvr::FilterSpec bench_spec(int index) {
  hvr::FilterSpec s;
  switch (index) {
    case 0: s.kind = hvr::FilterKind::kNone; break;
    case 1: s.kind = hvr::FilterKind::kSobel; break;
    case 2:
      s.kind = hvr::FilterKind::kMedian;
      s.radius = 1;
      break;
    case 3:
      s.kind = hvr::FilterKind::kMedian;
      s.radius = 2;
      break;
    case 4: s.kind = hvr::FilterKind::kLaplacian; break;
    case 5:
      s.kind = hvr::FilterKind::kLog;
      s.sigma = 2.0;
      break;
    case 6:
      s.kind = hvr::FilterKind::kLog;
      s.sigma = 2.0;
      s.zero_crossings = true;
      break;
    case 7:
      s.kind = hvr::FilterKind::kBlur;
      s.sigma = 2.0;
      break;
    default:
      s.kind = hvr::FilterKind::kBox;
      s.radius = 3;
      break;
  }
  return s;
}

std::string label(const hvr::FilterSpec& s) {
  std::string l(hvr::to_string(s.kind));
  if (s.kind == hvr::FilterKind::kMedian || s.kind == hvr::FilterKind::kBox) l += " r" + std::to_string(s.radius);
  if (s.kind == hvr::FilterKind::kLog || s.kind == hvr::FilterKind::kBlur) l += " sigma 2";
  if (s.zero_crossings) l += " +zero crossings";
  return l;
}

struct Setup {
  hvr::Scene scene;
  hvr::gl::PlaneGrid grid;
};

const Setup& setup() {
  static const Setup s = [] {
    nlohmann::json doc = hvr::default_scene_json(128);
    Setup out{hvr::parse_scene(doc, "<bench>", "."), {}};
    const hvr::Volume& v = *out.scene.volume;
    const auto plane = hvr::gl::parse_plane("0.1,0.2,0.05,1,2,3", v.world_min(), v.world_max(), "bench");
    out.grid = hvr::gl::make_plane_grid(plane, v, glm::ivec2(512, 512), "bench");
    return out;
  }();
  return s;
}

void BM_GlConvolution(benchmark::State& state) {
  if (!hvr::bench::gl_available(state)) return;
  const hvr::FilterSpec spec = bench_spec(static_cast<int>(state.range(0)));
  state.SetLabel(label(spec));
  hvr::gl::PlaneConvolver convolver(hvr::gl::ContextKind::kAuto);
  convolver.prepare(setup().scene);
  double filter_ms = 0.0;
  for (auto _ : state) {
    hvr::FrameStats stats;
    const hvr::GreyImage out = convolver.sample_and_filter(setup().grid, spec, stats);
    benchmark::DoNotOptimize(out.values.data());
    for (const auto& [phase, ms] : stats.phases_ms)
      if (phase == "filter passes") filter_ms += ms;
  }
  state.counters["filter_passes_ms"] = benchmark::Counter(filter_ms, benchmark::Counter::kAvgIterations);
}

void BM_CpuFilter(benchmark::State& state) {
  const hvr::FilterSpec spec = bench_spec(static_cast<int>(state.range(0)));
  state.SetLabel(label(spec));
  hvr::GreyImage image(512, 512);
  for (int y = 0; y < 512; ++y)
    for (int x = 0; x < 512; ++x) image.at(x, y) = static_cast<float>(std::sin(0.05 * x) * std::cos(0.031 * y));
  for (auto _ : state) {
    const hvr::GreyImage out = hvr::apply_filter(image, spec);
    benchmark::DoNotOptimize(out.values.data());
  }
}

BENCHMARK(BM_GlConvolution)->DenseRange(0, 8)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CpuFilter)->DenseRange(0, 8)->Unit(benchmark::kMillisecond);

}  // namespace
