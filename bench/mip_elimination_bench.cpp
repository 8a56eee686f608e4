// Google Benchmark: MIP voxel elimination (000 §4.1.1, Table 4.1): the share of voxels removed and
// the preprocessing time of the fast and full direction-independent tests (tolerance 0 and 1% of
// the value range) and of the 24 view-sets, on Shepp-Logan, Marschner-Lobb and a synthetic
// angiogram, 64^3 and 128^3. docs/mip-elimination.md has the table.
//
// Counters: removed_pct (of the candidates: voxels at or above the floor), set_removed_pct (the
// mean over the 24 view-sets), candidates, stored_24 and stored_12 (voxels stored for all sets,
// as a multiple of the volume's voxel count, when every set is stored or s and s ^ 4 share one).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "core/phantoms/phantoms.h"
#include "core/volume.h"
#include "voxellist/mip_elimination.h"

namespace {

using hvr::voxellist::EliminationOptions;

// A synthetic angiogram: a tree of bright tubes (Gaussian cross-section, radius 0.7 to 2.5 voxels)
// over a dim, noisy background: the MIP case the thesis measured on.
std::vector<std::uint16_t> angiogram(int n) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::size_t count = static_cast<std::size_t>(n) * n * n;
  std::vector<float> s(count);
  for (float& x : s) x = static_cast<float>(0.05 + 0.12 * u(rng));
  struct Segment {
    glm::dvec3 a, b;
    double radius, level;
  };
  std::vector<Segment> tree;
  std::vector<Segment> open{{glm::dvec3(0.5, 0.5, 0.02) * double(n), glm::dvec3(0.5, 0.5, 0.3) * double(n), 2.5, 1.0}};
  while (!open.empty() && tree.size() < 60) {
    const Segment seg = open.back();
    open.pop_back();
    tree.push_back(seg);
    if (seg.radius < 0.8) continue;
    for (int child = 0; child < 2; ++child) {
      glm::dvec3 jitter;  // drawn z, y, x in turn: argument order is unspecified, and GCC's was this
      for (int a = 2; a >= 0; --a) jitter[a] = u(rng) - 0.5;
      const glm::dvec3 dir = glm::normalize(seg.b - seg.a + jitter * 0.9 * glm::length(seg.b - seg.a));
      const glm::dvec3 end = glm::clamp(seg.b + dir * (0.25 * n * (0.5 + u(rng))), glm::dvec3(1.0), glm::dvec3(n - 2));
      open.push_back({seg.b, end, seg.radius * 0.75, seg.level * (0.8 + 0.15 * u(rng))});
    }
  }
  for (const Segment& seg : tree) {
    const glm::dvec3 lo = glm::max(glm::min(seg.a, seg.b) - 3.0 * seg.radius, glm::dvec3(0.0));
    const glm::dvec3 hi = glm::min(glm::max(seg.a, seg.b) + 3.0 * seg.radius, glm::dvec3(n - 1));
    const glm::dvec3 ab = seg.b - seg.a;
    for (int k = static_cast<int>(lo.z); k <= static_cast<int>(hi.z); ++k)
      for (int j = static_cast<int>(lo.y); j <= static_cast<int>(hi.y); ++j)
        for (int i = static_cast<int>(lo.x); i <= static_cast<int>(hi.x); ++i) {
          const glm::dvec3 p(i, j, k);
          const double t = std::clamp(glm::dot(p - seg.a, ab) / glm::dot(ab, ab), 0.0, 1.0);
          const double d = glm::length(p - (seg.a + t * ab));
          const double v = seg.level * std::exp(-d * d / (2.0 * seg.radius * seg.radius));
          float& x = s[(static_cast<std::size_t>(k) * n + j) * n + i];
          x = std::max(x, static_cast<float>(v));
        }
  }
  std::vector<std::uint16_t> out(count);
  for (std::size_t i = 0; i < count; ++i)
    out[i] = static_cast<std::uint16_t>(std::lround(std::clamp(s[i], 0.0f, 1.0f) * 65535.0f));
  return out;
}

// The 16-bit values shearwarp extracts: the phantom normalised by its nominal window.
std::vector<std::uint16_t> values_of(int phantom, int n) {
  if (phantom == 2) return angiogram(n);
  const hvr::phantoms::Phantom p = hvr::phantoms::make_phantom(phantom == 0 ? "shepp-logan" : "marschner-lobb", n);
  const std::vector<float> s = hvr::normalised_samples(p.volume, p.window);
  std::vector<std::uint16_t> out(s.size());
  for (std::size_t i = 0; i < s.size(); ++i)
    out[i] = static_cast<std::uint16_t>(std::lround(std::clamp(s[i], 0.0f, 1.0f) * 65535.0f));
  return out;
}

// range(0): 0 Shepp-Logan, 1 Marschner-Lobb, 2 angiogram; range(1): size; range(2): 0 fast t=0,
// 1 full t=0, 2 fast t=1%, 3 full t=1%, 4 full t=0 and the 24 view-sets, 5 full t=0 with the
// replacement, 6 the view-sets alone (no independent test first).
void BM_MipElimination(benchmark::State& state) {
  const int n = static_cast<int>(state.range(1));
  const std::vector<std::uint16_t> values = values_of(static_cast<int>(state.range(0)), n);
  // The floor: the lowest value (Shepp-Logan's air, 0) is black under a MIP window starting there.
  const std::uint16_t floor = static_cast<std::uint16_t>(*std::min_element(values.begin(), values.end()) + 1);
  const std::uint16_t top = *std::max_element(values.begin(), values.end());
  EliminationOptions o;
  const int config = static_cast<int>(state.range(2));
  o.test = config == 0 || config == 2 ? EliminationOptions::Test::kFast
           : config == 6              ? EliminationOptions::Test::kNone
                                      : EliminationOptions::Test::kFull;
  if (config == 2 || config == 3) o.tolerance = static_cast<std::uint16_t>(std::lround(0.01 * (top - floor)));
  o.view_sets = config == 4 || config == 6;
  o.replace_removed = config == 5;
  hvr::voxellist::EliminationResult r;
  for (auto _ : state) {
    r = hvr::voxellist::eliminate(values, glm::ivec3(n), floor, o);
    benchmark::DoNotOptimize(r.kept.data());
  }
  const double c = static_cast<double>(r.candidates);
  state.counters["candidates"] = c;
  state.counters["removed_pct"] = 100.0 * (c - static_cast<double>(r.kept_independent)) / c;
  state.counters["independent_s"] = r.independent_seconds;
  if (o.view_sets) {
    double stored = 0.0;
    for (std::size_t s : r.kept_per_set) stored += static_cast<double>(s);
    state.counters["set_removed_pct"] = 100.0 * (1.0 - stored / 24.0 / c);
    state.counters["stored_24"] = stored / static_cast<double>(values.size());
    state.counters["stored_12"] = stored / 2.0 / static_cast<double>(values.size());
    state.counters["sets_s"] = r.view_set_seconds;
  }
  state.counters["independent_stored"] = static_cast<double>(r.kept_independent) / static_cast<double>(values.size());
}

}  // namespace

BENCHMARK(BM_MipElimination)
    ->ArgsProduct({{0, 1, 2}, {64, 128}, {0, 1, 2, 3, 4, 5, 6}})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);
