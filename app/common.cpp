// Shared app helpers.
#include "app/common.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <sstream>

#include "core/errors.h"
#include "core/json_reader.h"
#include "gl/slice3d_renderer.h"
#include "raycast/structured_raycaster.h"
#include "sweep/sweep_renderer.h"
#include "voxellist/shear_warp.h"

namespace hvr::app {

void register_all_methods() {
  raycast::register_methods();
  gl::register_methods();
  sweep::register_methods();
  voxellist::register_methods();
}

Scene load_scene_or_default(const std::string& path, const std::vector<std::string>& overrides) {
  if (!path.empty()) return load_scene(path, overrides);
  nlohmann::json doc = default_scene_json();
  for (const auto& o : overrides) apply_override(doc, o);
  return parse_scene(doc, "<built-in scene>", std::filesystem::current_path());
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

std::string& gl_backend() {
  static std::string backend = "auto";
  return backend;
}

TimedRender render_timed(const Scene& scene, const std::string& method, const nlohmann::json& method_options,
                         int threads, int frames, int warmups) {
  MethodOptions options;
  options.json = method_options;
  options.file = scene.file;
  options.threads = threads;
  options.gl = gl_backend();
  auto renderer = make_renderer(method, options);
  require_input(scene, method, method_renders_meshes(method));
  TimedRender out;
  using clock = std::chrono::steady_clock;
  const auto t0 = clock::now();
  renderer->prepare(scene);
  out.prepare_ms = std::chrono::duration<double, std::milli>(clock::now() - t0).count();
  out.prepare_stats = renderer->prepare_stats();
  out.memory_bytes = renderer->memory_bytes();
  const View view = scene.view();
  for (int i = 0; i < warmups + frames; ++i) {
    FrameStats stats;
    const auto f0 = clock::now();
    Image image = renderer->render(view, stats);
    const double ms = std::chrono::duration<double, std::milli>(clock::now() - f0).count();
    if (i >= warmups) out.frame_ms.push_back(ms);
    out.image = std::move(image);
    out.stats = std::move(stats);
  }
  out.median_ms = median(out.frame_ms);
  return out;
}

std::string format_table(const std::vector<ComparisonRow>& rows, const std::string& reference_label) {
  std::ostringstream out;
  char line[512];
  std::snprintf(line, sizeof line, "%-44s %10s %10s %10s %9s %9s %8s %7s %8s\n", "method", "prepare_ms",
                "frame_ms", "Msamples/s", "rmse_lsb", "max_lsb", "psnr_db", "ssim", ">4lsb_%");
  out << line;
  for (const auto& r : rows) {
    const double msps = r.result.median_ms > 0 ? static_cast<double>(r.result.stats.samples) / (r.result.median_ms * 1e3) : 0.0;
    std::snprintf(line, sizeof line, "%-44s %10.1f %10.1f %10.1f %9.3f %9.2f %8.2f %7.4f %8.3f\n",
                  r.label.c_str(), r.result.prepare_ms, r.result.median_ms, msps, r.error.rmse_lsb,
                  r.error.max_abs_lsb, r.error.psnr_db, r.error.ssim, 100.0 * r.error.fraction_above_4lsb);
    out << line;
  }
  out << "errors against: " << reference_label << " (LSB = 1/255 of associated RGBA)\n";
  return out.str();
}

std::string rows_to_csv(const std::vector<ComparisonRow>& rows) {
  std::ostringstream out;
  out << "method,prepare_ms,frame_ms,samples,rmse_lsb,max_lsb,psnr_db,ssim,frac_above_4lsb,alpha_rmse_lsb,alpha_max_lsb\n";
  for (const auto& r : rows)
    out << '"' << r.label << "\"," << r.result.prepare_ms << ',' << r.result.median_ms << ','
        << r.result.stats.samples << ',' << r.error.rmse_lsb << ',' << r.error.max_abs_lsb << ','
        << r.error.psnr_db << ',' << r.error.ssim << ',' << r.error.fraction_above_4lsb << ','
        << r.error.alpha_rmse_lsb << ',' << r.error.alpha_max_lsb << '\n';
  return out.str();
}

nlohmann::json rows_to_json(const std::vector<ComparisonRow>& rows) {
  nlohmann::json j = nlohmann::json::array();
  for (const auto& r : rows)
    j.push_back({{"method", r.label},
                 {"prepare_ms", r.result.prepare_ms},
                 {"frame_ms_median", r.result.median_ms},
                 {"frame_ms", r.result.frame_ms},
                 {"samples", r.result.stats.samples},
                 {"rmse_lsb", r.error.rmse_lsb},
                 {"max_abs_lsb", r.error.max_abs_lsb},
                 {"psnr_db", std::isfinite(r.error.psnr_db) ? nlohmann::json(r.error.psnr_db) : nlohmann::json("inf")},
                 {"ssim", r.error.ssim},
                 {"fraction_above_4lsb", r.error.fraction_above_4lsb},
                 {"alpha_rmse_lsb", r.error.alpha_rmse_lsb},
                 {"alpha_max_lsb", r.error.alpha_max_lsb},
                 {"non_finite_pixels", r.error.non_finite}});
  return j;
}

}  // namespace hvr::app
