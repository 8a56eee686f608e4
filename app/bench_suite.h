// hvr bench: the suite (scenes, methods, parameter sweeps), its expansion into measured points, the
// frame-time statistics, and the writers of results.csv, results.json and results.md that
// `hvr bench` and `hvr demo` share (docs/results.md describes the files; bench/plot.py draws them).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "app/common.h"
#include "core/metrics.h"
#include "core/renderer.h"
#include "core/scene.h"

namespace hvr::app::bench {

// ---- the suite ----

// A camera direction in degrees; `scene_camera` means the scene's own camera (no override).
struct SuiteView {
  double azimuth_deg = 0.0, elevation_deg = 0.0;
  bool scene_camera = false;
};

struct SuiteReference {
  std::string method;
  nlohmann::json options = nlohmann::json::object();
  std::string label() const;  // "raycast-analytic step=0.05"
};

struct SuiteScene {
  std::string name;                   // unique in the suite; names the scene in results and plots
  std::shared_ptr<const Scene> scene;
  SuiteReference reference;           // default: tet-raycast for meshes, raycast-analytic step 0.05
                                      // for phantoms, raycast step 0.05 otherwise
  std::vector<SuiteView> views;       // the suite's views unless the scene gives its own
};

// One entry of "methods": a method, its fixed options and the values to sweep.
struct SuiteMethod {
  std::string method;
  std::string series;                 // the curve's name: "label", else method plus fixed options
  nlohmann::json options = nlohmann::json::object();
  // Option key path ("step", "contours.exponent") -> the values to try; the points are the
  // cartesian product, keys in sorted order.
  std::vector<std::pair<std::string, std::vector<nlohmann::json>>> sweep;
  std::vector<std::size_t> scenes;    // indices into Suite::scenes
};

struct Suite {
  std::string name, file;             // file names the suite in messages
  int frames = 5, warmups = 2;        // timed frames per view, after the untimed warm-ups
  std::vector<SuiteView> views;       // default: one, the scene's camera
  std::vector<SuiteScene> scenes;
  std::vector<SuiteMethod> methods;
};

// Validates a suite document (every unknown key an InputError naming `file` and the key path) and
// loads its scenes; `scene_overrides` (--set key.path=value) apply to every scene before it is read.
// Method names must be registered (register_all_methods); their options are checked by validate().
Suite parse_suite(const nlohmann::json& doc, const std::string& file, const std::filesystem::path& base,
                  const std::vector<std::string>& scene_overrides = {});
// Reads a suite file (comments allowed); scene files and volumes resolve against its folder.
Suite load_suite(const std::filesystem::path& path, const std::vector<std::string>& scene_overrides = {});

// One method setting on one scene.
struct Point {
  std::size_t scene = 0, entry = 0;   // indices into Suite::scenes and Suite::methods
  std::string method, series;
  std::string setting;                // the sweep values, "precision=rgba8 step=0.5"; "default" when none
  nlohmann::json params = nlohmann::json::object();   // the sweep values by key path
  nlohmann::json options = nlohmann::json::object();  // what the method gets: fixed options plus params
};

// Every point, scene by scene (each scene's reference is rendered once), then entry by entry, then
// the sweep's product with its last key varying fastest. InputError when two points of a scene
// would have the same series and setting, naming both entries.
std::vector<Point> expand(const Suite& suite);

// Builds each point's renderer once without preparing it, so a bad option or method fails
// before anything is measured; the InputError names the entry ("file: methods[2]: ...").
void validate(const Suite& suite, const std::vector<Point>& points);

// ---- measurements ----

struct Statistics {
  double median = 0.0, min = 0.0, max = 0.0;
};
// Median (the mean of the middle two for an even count), min and max; InvariantError when empty.
Statistics statistics(std::vector<double> values);

struct Counters {                     // per frame, from FrameStats
  std::uint64_t samples = 0, voxels = 0, fragments = 0, rays = 0, slices = 0;
};
Counters counters_of(const FrameStats& stats);

struct ViewResult {
  double azimuth_deg = 0.0, elevation_deg = 0.0;
  Statistics frame_ms;
  ImageError error;
  Counters counters;                  // of the view's last frame
};

// One measured point, as the writers take it; `hvr demo` fills these from its own runs.
struct Measurement {
  std::string scene, method, series, setting;
  nlohmann::json params = nlohmann::json::object();   // swept values (may be empty)
  nlohmann::json options = nlohmann::json::object();
  std::string status = "ok";          // "ok" | "skipped" (the method refuses the scene) | "error"
  std::string reason;                 // why skipped or failed
  double prepare_ms = 0.0;
  Statistics frame_ms;                // over every timed frame of every view
  ImageError error;                   // pooled over the views (pool_errors)
  Counters counters;                  // per frame, the mean over the views
  std::uint64_t method_bytes = 0;     // what the method built for the scene (Renderer::memory_bytes)
  std::uint64_t peak_rss_bytes = 0;   // process peak resident set while the point ran (see peak_rss)
  std::vector<std::pair<std::string, double>> prepare_stats;
  std::vector<ViewResult> views;      // empty when the caller measured one view only
};

// The point's figures from one timed render (app/common.h) and its error; one view, no sweep values.
Measurement measurement_of(const std::string& scene, const std::string& method, const std::string& series,
                           const std::string& setting, const TimedRender& render, const ImageError& error,
                           std::uint64_t method_bytes = 0);

// Errors of several same-sized images as one: RMSEs pooled as the root of the mean square (so PSNR
// follows), maxima as the maximum, SSIM and the fraction above 4 LSB as means, non-finite pixels
// summed. Empty input gives a default ImageError.
ImageError pool_errors(const std::vector<ImageError>& errors);

// Peak resident set of the process in bytes (VmHWM, else getrusage's ru_maxrss); 0 when unknown.
std::uint64_t peak_rss_bytes();
// Lowers the peak to the current resident set (Linux /proc/self/clear_refs "5"), so that the next
// peak_rss_bytes() is the peak since now; false where the kernel does not allow it.
bool reset_peak_rss();

// ---- the run's context and the writers ----

struct RunInfo {
  std::string suite, suite_file;      // may be empty (hvr demo)
  std::string command;                // the command line that produced the results
  std::string date;                   // UTC, ISO 8601
  std::string hvr_version, build_type;
  std::string cpu, os;                // /proc/cpuinfo's model name, /etc/os-release's PRETTY_NAME
  int cores = 0;                      // logical processors
  std::uint64_t memory_bytes = 0;     // MemTotal
  int threads_requested = 0, threads = 0;  // --threads (0: all) and the count that gives
  std::string gl_backend, gl_vendor, gl_renderer, gl_version;  // "unavailable: WHY" in gl_renderer without GL
  int frames = 0, warmups = 0;
  // Per scene: its name and reference label, in order ({"ml41", "raycast-analytic step=0.05"}).
  std::vector<std::pair<std::string, std::string>> references;
};

// The machine, build and GL context of this process (it creates the --gl context to ask it).
RunInfo describe_run(int threads_requested);

std::string results_csv(const std::vector<Measurement>& points);
nlohmann::json results_json(const RunInfo& run, const std::vector<Measurement>& points);
std::string results_markdown(const RunInfo& run, const std::vector<Measurement>& points);
// results.csv, results.json and results.md in `dir` (created), each written whole or not at all.
void write_results(const std::filesystem::path& dir, const RunInfo& run, const std::vector<Measurement>& points);

// The plot script (bench/plot.py in the source tree, HVR_SOURCE_DIR at build time).
std::filesystem::path plot_script();
// Runs `python3 bench/plot.py DIR`; returns false after one warning line on stderr when python3,
// matplotlib or the script is missing (the results files stay valid); RuntimeError when the
// script itself fails.
bool run_plot_script(const std::filesystem::path& dir);

}  // namespace hvr::app::bench
