// hvr bench: the speed-versus-error sweep of a suite (app/bench_suite.h). Per point: prepare time,
// frame times at each view, memory, work counters and the error against the scene's reference;
// then results.csv, results.json, results.md and the plots (bench/plot.py).
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include <unistd.h>

#include "app/bench_suite.h"
#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/io/volume_io.h"

namespace hvr::app {

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

// The views of a scene: each suite view replaces the scene camera's direction (an explicit eye too).
std::vector<View> views_of(const bench::SuiteScene& s) {
  std::vector<View> views;
  glm::dvec3 lo, hi;
  s.scene->domain(lo, hi);
  for (const auto& v : s.views) {
    CameraSpec camera = s.scene->camera;
    if (!v.scene_camera) {
      camera.azimuth_deg = v.azimuth_deg;
      camera.elevation_deg = v.elevation_deg;
      camera.eye.reset();
      camera.target.reset();
      camera.up.reset();
    }
    views.push_back(make_view(camera, lo, hi, s.scene->width, s.scene->height));
  }
  return views;
}

std::unique_ptr<Renderer> make(const std::string& method, const nlohmann::json& options, const std::string& where,
                               int threads) {
  MethodOptions o;
  o.json = options;
  o.file = where;
  o.threads = threads;
  o.gl = gl_backend();
  return make_renderer(method, o);
}

// A progress line on stderr: rewritten in place on a terminal, one line per point otherwise.
class Progress {
 public:
  Progress() : terminal_(isatty(STDERR_FILENO) == 1) {}
  void say(const std::string& line) {
    if (terminal_) std::cerr << "\r\033[K" << line << std::flush;
    else std::cerr << line << "\n";
    open_ = terminal_;
  }
  void done() {
    if (open_) std::cerr << "\n";
    open_ = false;
  }

 private:
  bool terminal_, open_ = false;
};

struct Settings {
  int threads = 0, frames = 5, warmups = 2;
  bool images = false;
};

bench::Measurement run_point(const bench::Suite& suite, const bench::Point& p, const std::vector<View>& views,
                             const std::vector<Image>& references, const Settings& settings, Image& first_image) {
  const bench::SuiteScene& s = suite.scenes[p.scene];
  bench::Measurement m;
  m.scene = s.name;
  m.method = p.method;
  m.series = p.series;
  m.setting = p.setting;
  m.params = p.params;
  m.options = p.options;
  bench::reset_peak_rss();
  try {
    auto renderer = make(p.method, p.options, suite.file + ": methods[" + std::to_string(p.entry) + "]", settings.threads);
    require_input(*s.scene, p.method, method_renders_meshes(p.method));
    const auto t0 = Clock::now();
    renderer->prepare(*s.scene);
    m.prepare_ms = ms_since(t0);
    m.prepare_stats = renderer->prepare_stats();
    std::vector<double> all_ms;
    std::vector<ImageError> errors;
    double samples = 0, voxels = 0, fragments = 0, rays = 0, slices = 0;
    for (std::size_t v = 0; v < views.size(); ++v) {
      std::vector<double> frame_ms;
      Image image;
      FrameStats last;
      for (int i = 0; i < settings.warmups + settings.frames; ++i) {
        FrameStats stats;
        const auto f0 = Clock::now();
        image = renderer->render(views[v], stats);
        const double ms = ms_since(f0);
        if (i >= settings.warmups) frame_ms.push_back(ms);
        last = std::move(stats);
      }
      bench::ViewResult r;
      r.azimuth_deg = s.views[v].scene_camera ? s.scene->camera.azimuth_deg : s.views[v].azimuth_deg;
      r.elevation_deg = s.views[v].scene_camera ? s.scene->camera.elevation_deg : s.views[v].elevation_deg;
      r.frame_ms = bench::statistics(frame_ms);
      r.error = compare_images(image, references[v]);
      r.counters = bench::counters_of(last);
      if (r.error.non_finite != 0 && m.status == "ok") {
        m.status = "error";
        m.reason = std::to_string(r.error.non_finite) + " non-finite pixels at view " + std::to_string(v);
      }
      all_ms.insert(all_ms.end(), frame_ms.begin(), frame_ms.end());
      errors.push_back(r.error);
      samples += static_cast<double>(r.counters.samples);
      voxels += static_cast<double>(r.counters.voxels);
      fragments += static_cast<double>(r.counters.fragments);
      rays += static_cast<double>(r.counters.rays);
      slices += static_cast<double>(r.counters.slices);
      m.views.push_back(r);
      if (v == 0) first_image = std::move(image);
    }
    m.method_bytes = renderer->memory_bytes();
    m.frame_ms = bench::statistics(all_ms);
    m.error = bench::pool_errors(errors);
    const double n = static_cast<double>(views.size());
    auto mean = [n](double total) { return static_cast<std::uint64_t>(std::llround(total / n)); };
    m.counters = {mean(samples), mean(voxels), mean(fragments), mean(rays), mean(slices)};
  } catch (const InputError& e) {
    m.status = "skipped";  // the method refuses the scene (or an option for it): information, not a failure
    m.reason = e.what();
  } catch (const std::exception& e) {
    m.status = "error";
    m.reason = e.what();
  }
  m.peak_rss_bytes = bench::peak_rss_bytes();
  return m;
}

std::string format_seconds(double s) {
  char buf[32];
  if (s < 100) std::snprintf(buf, sizeof buf, "%.1f s", s);
  else std::snprintf(buf, sizeof buf, "%d min %02d s", static_cast<int>(s) / 60, static_cast<int>(s) % 60);
  return buf;
}

}  // namespace

void add_bench_command(CLI::App& app) {
  struct Args {
    std::string suite, output;
    std::vector<std::string> sets;
    int threads = 0, frames = 0, warmups = -1;
    bool quick = false, images = false, no_plots = false;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("bench", "The speed-versus-error sweep of a suite: CSV, JSON, markdown and plots");
  cmd->add_option("suite", args->suite, "Suite JSON file (default: bench/default.json, or bench/quick.json with --quick)");
  cmd->add_option("-o,--output", args->output, "Folder for results.csv, results.json, results.md and the plots")
      ->required();
  cmd->add_flag("--quick", args->quick,
                "CI smoke run: bench/quick.json when no suite is given; a given suite at 1 warm-up, 1 frame and "
                "its first view");
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_option("--frames", args->frames, "Timed frames per view (default: the suite's)")->check(CLI::Range(1, 1000));
  cmd->add_option("--warmups", args->warmups, "Untimed frames per view first (default: the suite's)")
      ->check(CLI::Range(0, 100));
  cmd->add_option("--set", args->sets, "Override a key of every scene: key.path=value; repeatable")
      ->allow_extra_args(false);
  cmd->add_flag("--images", args->images, "Also write each point's first view (images/*.png) and the references");
  cmd->add_flag("--no-plots", args->no_plots, "Do not run bench/plot.py");
  cmd->callback([args] {
    const auto start = Clock::now();
    const bool default_suite = args->suite.empty();
    const std::filesystem::path suite_path =
        default_suite ? bench::plot_script().parent_path() / (args->quick ? "quick.json" : "default.json")
                      : std::filesystem::path(args->suite);
    bench::Suite suite = bench::load_suite(suite_path, args->sets);
    if (args->quick && !default_suite) {
      suite.frames = 1;
      suite.warmups = 1;
      for (auto& s : suite.scenes) s.views.resize(1);
    }
    Settings settings{args->threads, args->frames > 0 ? args->frames : suite.frames,
                      args->warmups >= 0 ? args->warmups : suite.warmups, args->images};
    const std::vector<bench::Point> points = bench::expand(suite);
    bench::validate(suite, points);
    const std::filesystem::path dir = args->output;
    std::filesystem::create_directories(dir);
    if (settings.images) std::filesystem::create_directories(dir / "images");

    bench::RunInfo run = bench::describe_run(settings.threads);
    run.suite = suite.name;
    run.suite_file = suite_path.string();
    run.command = "hvr bench " + suite_path.string() + " -o " + dir.string() + (args->quick ? " --quick" : "") +
                  (args->threads ? " --threads " + std::to_string(args->threads) : "") +
                  (args->frames ? " --frames " + std::to_string(args->frames) : "") +
                  (args->warmups >= 0 ? " --warmups " + std::to_string(args->warmups) : "");
    for (const auto& s : args->sets) run.command += " --set " + s;
    run.frames = settings.frames;
    run.warmups = settings.warmups;

    // Every reference first, once per scene and view: a reference that cannot draw its scene is a bad
    // suite, found before any point is measured.
    Progress progress;
    std::vector<std::vector<View>> views(suite.scenes.size());
    std::vector<std::vector<Image>> references(suite.scenes.size());
    for (std::size_t i = 0; i < suite.scenes.size(); ++i) {
      const bench::SuiteScene& s = suite.scenes[i];
      views[i] = views_of(s);
      const std::string where = suite.file + ": scenes[" + std::to_string(i) + "].reference";
      progress.say("bench: reference " + s.name + " (" + s.reference.label() + "), " +
                   std::to_string(views[i].size()) + " view(s)");
      auto renderer = make(s.reference.method, s.reference.options, where, settings.threads);
      try {
        require_input(*s.scene, s.reference.method, method_renders_meshes(s.reference.method));
        renderer->prepare(*s.scene);
        for (const View& v : views[i]) {
          FrameStats stats;
          references[i].push_back(renderer->render(v, stats));
          if (references[i].back().non_finite_count() != 0)
            throw RuntimeError(where + ": " + s.reference.method + " produced non-finite pixels");
        }
      } catch (const InputError& e) {
        throw InputError(where + ": " + e.what());
      }
      run.references.emplace_back(s.name, s.reference.label());
      if (settings.images) io::write_image(references[i].front(), dir / "images" / (s.name + "_reference.png"));
    }

    std::vector<bench::Measurement> results;
    const auto points_start = Clock::now();
    std::size_t failed = 0;
    for (std::size_t k = 0; k < points.size(); ++k) {
      const bench::Point& p = points[k];
      std::string line = "bench " + std::to_string(k + 1) + "/" + std::to_string(points.size()) + " " +
                         suite.scenes[p.scene].name + " " + p.series + " " + p.setting;
      if (k > 0) {
        const double elapsed = ms_since(points_start) / 1e3;
        line += " ... " + format_seconds(elapsed / static_cast<double>(k) * static_cast<double>(points.size() - k)) +
                " left";
      }
      progress.say(line);
      Image first;
      results.push_back(run_point(suite, p, views[p.scene], references[p.scene], settings, first));
      const bench::Measurement& m = results.back();
      if (m.status == "error") {
        ++failed;
        progress.done();
        std::cerr << "bench: " << m.scene << " " << m.series << " " << m.setting << ": failed: " << m.reason << "\n";
      }
      if (settings.images && m.status != "skipped" && first.width() > 0) {
        char index[16];
        std::snprintf(index, sizeof index, "%03zu", k);
        io::write_image(first, dir / "images" / (m.scene + "_" + index + "_" + m.method + ".png"));
      }
    }
    progress.done();
    bench::write_results(dir, run, results);
    if (!args->no_plots) bench::run_plot_script(dir);
    std::size_t skipped = 0;
    for (const auto& m : results) skipped += m.status == "skipped" ? 1 : 0;
    std::cout << "bench " << suite.name << ": " << results.size() << " points (" << results.size() - skipped - failed
              << " measured, " << skipped << " skipped, " << failed << " failed) in "
              << format_seconds(ms_since(start) / 1e3) << "; wrote " << (dir / "results.md").string() << ", "
              << (dir / "results.csv").string() << ", " << (dir / "results.json").string() << "\n";
    if (failed != 0)
      throw RuntimeError("bench: " + std::to_string(failed) + " of " + std::to_string(results.size()) +
                         " points failed (results.md lists them)");
  });
}

}  // namespace hvr::app
