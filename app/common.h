// Helpers shared by the subcommands: scene loading, timed rendering, tables.
#pragma once

#include <filesystem>
#include <memory>
#include <cstdint>
#include <string>
#include <vector>

#include "core/metrics.h"
#include "core/renderer.h"
#include "core/scene.h"

namespace hvr::app {

// The --gl choice (auto | egl | osmesa) every GL method of this run uses.
std::string& gl_backend();

// Registers every module's methods (call once at start-up).
void register_all_methods();

// The scene at `path`, or the built-in demo scene when path is empty; overrides applied.
Scene load_scene_or_default(const std::string& path, const std::vector<std::string>& overrides);

struct TimedRender {
  Image image;
  FrameStats stats;          // of the last frame
  double prepare_ms = 0.0;
  std::vector<std::pair<std::string, double>> prepare_stats;
  std::uint64_t memory_bytes = 0;  // what the method built for the scene (Renderer::memory_bytes)
  double median_ms = 0.0;    // over `frames` timed frames after the warm-ups
  std::vector<double> frame_ms;
};

// prepare once, `warmups` untimed frames, then `frames` timed ones.
TimedRender render_timed(const Scene& scene, const std::string& method, const nlohmann::json& method_options,
                         int threads, int frames, int warmups);

double median(std::vector<double> v);

// A row of `hvr compare` / `hvr demo`.
struct ComparisonRow {
  std::string label;         // method plus its options
  TimedRender result;
  ImageError error;
};
std::string format_table(const std::vector<ComparisonRow>& rows, const std::string& reference_label);
std::string rows_to_csv(const std::vector<ComparisonRow>& rows);
nlohmann::json rows_to_json(const std::vector<ComparisonRow>& rows);

}  // namespace hvr::app
