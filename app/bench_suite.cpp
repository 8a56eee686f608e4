// hvr bench: suite parsing and expansion, statistics, the machine description and the writers.
#include "app/bench_suite.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <iostream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include <omp.h>
#include <sys/resource.h>

#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/json_reader.h"
#include "gl/context.h"
#include "gl/errors.h"

#ifndef HVR_VERSION
#define HVR_VERSION "unknown"
#endif
#ifndef HVR_BUILD_TYPE
#define HVR_BUILD_TYPE "unknown"
#endif
#ifndef HVR_SOURCE_DIR
#define HVR_SOURCE_DIR "."
#endif

namespace hvr::app::bench {

namespace {

std::string indexed(const std::string& key, std::size_t i) { return key + "[" + std::to_string(i) + "]"; }

// A sweep or option value as it reads in a label: strings bare, everything else as JSON.
std::string value_text(const nlohmann::json& v) { return v.is_string() ? v.get<std::string>() : v.dump(); }

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const auto dot = path.find('.', start);
    parts.push_back(path.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) return parts;
    start = dot + 1;
  }
}

const nlohmann::json* find_path(const nlohmann::json& doc, const std::string& path) {
  const nlohmann::json* node = &doc;
  for (const auto& key : split_path(path)) {
    if (!node->is_object()) return nullptr;
    auto it = node->find(key);
    if (it == node->end()) return nullptr;
    node = &*it;
  }
  return node;
}

// Sets doc[a][b]... = value for the key path "a.b"; false when a step on the way is not an object.
bool set_path(nlohmann::json& doc, const std::string& path, const nlohmann::json& value) {
  nlohmann::json* node = &doc;
  const auto parts = split_path(path);
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (node->is_null()) *node = nlohmann::json::object();
    if (!node->is_object()) return false;
    if (i + 1 == parts.size()) {
      (*node)[parts[i]] = value;
      return true;
    }
    node = &(*node)[parts[i]];
  }
  return false;
}

bool registered(const std::string& method) {
  const auto all = registered_methods();
  return std::find(all.begin(), all.end(), method) != all.end();
}

std::string method_list() {
  std::string list;
  for (const auto& m : registered_methods()) list += (list.empty() ? "" : ", ") + m;
  return list;
}

// A non-empty array at `key`, or InputError naming it.
const nlohmann::json& array_at(JsonReader& reader, const std::string& key, bool required) {
  const nlohmann::json& j = reader.raw(key);
  if (j.is_null() && !required) return j;
  if (j.is_null()) reader.fail(key, "required (an array)");
  if (!j.is_array()) reader.fail(key, std::string("expected an array, found ") + j.type_name());
  if (j.empty()) reader.fail(key, "expected at least one entry");
  return j;
}

std::vector<SuiteView> read_views(JsonReader& reader, const std::string& key) {
  const nlohmann::json& list = array_at(reader, key, false);
  if (list.is_null()) return {SuiteView{0.0, 0.0, true}};
  std::vector<SuiteView> views;
  for (std::size_t i = 0; i < list.size(); ++i) {
    JsonReader v(list[i], reader.file(), reader.path_of(indexed(key, i)));
    if (!v.has("azimuth") && !v.has("elevation"))
      throw InputError(reader.where(indexed(key, i)) + ": give azimuth and/or elevation (degrees)");
    views.push_back({v.number("azimuth", 0.0, -360.0, 360.0), v.number("elevation", 0.0, -90.0, 90.0), false});
    v.finish();
  }
  return views;
}

// Names go into file names (plots, images): letters, digits, '-', '_' and '.'.
bool plain_name(const std::string& name) {
  if (name.empty() || name.front() == '.') return false;
  return std::all_of(name.begin(), name.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'; });
}

SuiteReference default_reference(const Scene& scene) {
  if (scene.mesh) return {"tet-raycast", nlohmann::json::object()};
  if (scene.analytic) return {"raycast-analytic", {{"step", 0.05}}};
  return {"raycast", {{"step", 0.05}}};
}

std::string read_file_text(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// The first "KEY<sep>VALUE" line's value in a /proc- or os-release-style file, trimmed.
std::string field_of(const std::string& text, const std::string& key, char sep) {
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(key, 0) != 0) continue;
    const auto at = line.find(sep);
    if (at == std::string::npos) continue;
    const std::string name = line.substr(0, at);
    if (name.find_first_not_of(" \t", key.size()) != std::string::npos) continue;  // a longer key
    std::string value = line.substr(at + 1);
    const auto b = value.find_first_not_of(" \t\"");
    const auto e = value.find_last_not_of(" \t\"\r");
    return b == std::string::npos ? std::string() : value.substr(b, e - b + 1);
  }
  return {};
}

nlohmann::json number_json(double v) {
  if (std::isfinite(v)) return v;
  if (std::isnan(v)) return "nan";
  return v > 0 ? "inf" : "-inf";
}

std::string number_text(double v, const char* format = "%.6g") {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::string md_cell(std::string s) {
  std::string out;
  for (char c : s) out += c == '|' ? std::string("\\|") : c == '\n' ? std::string(" ") : std::string(1, c);
  return out;
}

nlohmann::json stats_json(const Statistics& s) {
  return {{"median", number_json(s.median)}, {"min", number_json(s.min)}, {"max", number_json(s.max)}};
}

nlohmann::json error_json(const ImageError& e) {
  return {{"rmse_lsb", number_json(e.rmse_lsb)},
          {"max_abs_lsb", number_json(e.max_abs_lsb)},
          {"psnr_db", number_json(e.psnr_db)},
          {"ssim", number_json(e.ssim)},
          {"fraction_above_4lsb", number_json(e.fraction_above_4lsb)},
          {"alpha_rmse_lsb", number_json(e.alpha_rmse_lsb)},
          {"alpha_max_lsb", number_json(e.alpha_max_lsb)},
          {"non_finite", e.non_finite}};
}

nlohmann::json counters_json(const Counters& c) {
  return {{"samples", c.samples}, {"voxels", c.voxels}, {"fragments", c.fragments}, {"rays", c.rays},
          {"slices", c.slices}};
}

std::string mib(std::uint64_t bytes) { return number_text(static_cast<double>(bytes) / (1024.0 * 1024.0), "%.2f"); }

// Scene names in order: the run's references first, then any others the points name.
std::vector<std::string> scene_order(const RunInfo& run, const std::vector<Measurement>& points) {
  std::vector<std::string> order;
  for (const auto& [name, label] : run.references) order.push_back(name);
  for (const auto& p : points)
    if (std::find(order.begin(), order.end(), p.scene) == order.end()) order.push_back(p.scene);
  return order;
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

}  // namespace

std::string SuiteReference::label() const {
  std::string out = method;
  for (auto it = options.begin(); it != options.end(); ++it) out += " " + it.key() + "=" + value_text(it.value());
  return out;
}

Suite parse_suite(const nlohmann::json& doc, const std::string& file, const std::filesystem::path& base,
                  const std::vector<std::string>& scene_overrides) {
  JsonReader root(doc, file, "");
  Suite suite;
  suite.file = file;
  suite.name = root.string("name", std::filesystem::path(file).stem().string());
  suite.frames = root.integer("frames", 5, 1, 1000);
  suite.warmups = root.integer("warmups", 2, 0, 100);
  suite.views = read_views(root, "views");

  const nlohmann::json& scenes = array_at(root, "scenes", true);
  for (std::size_t i = 0; i < scenes.size(); ++i) {
    const std::string key = indexed("scenes", i);
    JsonReader r(scenes[i], file, key);
    SuiteScene s;
    s.name = r.string("name", "");
    if (s.name.empty()) r.fail("name", "required (a short name for the results and plots)");
    if (!plain_name(s.name)) r.fail("name", "\"" + s.name + "\": use letters, digits, '-', '_' and '.' only");
    for (const auto& other : suite.scenes)
      if (other.name == s.name) r.fail("name", "\"" + s.name + "\" names an earlier scene too");
    const bool inline_scene = r.has("scene"), scene_file = r.has("file");
    if (inline_scene == scene_file) throw InputError(file + ": " + key + ": give one of \"scene\" (inline) and \"file\"");
    nlohmann::json scene_doc;
    std::string scene_name;
    std::filesystem::path scene_base = base;
    if (inline_scene) {
      scene_doc = r.raw("scene");
      if (!scene_doc.is_object()) r.fail("scene", std::string("expected an object, found ") + scene_doc.type_name());
      scene_name = file + ": " + key + ".scene";
    } else {
      const std::filesystem::path path = base / r.string("file", "");
      scene_doc = read_scene_json(path);
      scene_name = path.string();
      scene_base = path.parent_path();
    }
    for (const auto& o : scene_overrides) apply_override(scene_doc, o);
    s.scene = std::make_shared<const Scene>(parse_scene(scene_doc, scene_name, scene_base));
    if (r.has("reference")) {
      JsonReader ref = r.object("reference");
      s.reference.method = ref.string("method", "");
      if (s.reference.method.empty()) ref.fail("method", "required");
      if (!registered(s.reference.method))
        ref.fail("method", "unknown method \"" + s.reference.method + "\" (methods: " + method_list() + ")");
      const nlohmann::json& options = ref.raw("options");
      if (!options.is_null() && !options.is_object())
        ref.fail("options", std::string("expected an object, found ") + options.type_name());
      if (options.is_object()) s.reference.options = options;
      ref.finish();
    } else {
      s.reference = default_reference(*s.scene);
    }
    s.views = r.has("views") ? read_views(r, "views") : suite.views;
    r.finish();
    suite.scenes.push_back(std::move(s));
  }

  const nlohmann::json& methods = array_at(root, "methods", true);
  for (std::size_t i = 0; i < methods.size(); ++i) {
    const std::string key = indexed("methods", i);
    JsonReader r(methods[i], file, key);
    SuiteMethod m;
    m.method = r.string("method", "");
    if (m.method.empty()) r.fail("method", "required");
    if (!registered(m.method)) r.fail("method", "unknown method \"" + m.method + "\" (methods: " + method_list() + ")");
    const nlohmann::json& options = r.raw("options");
    if (!options.is_null() && !options.is_object())
      r.fail("options", std::string("expected an object, found ") + options.type_name());
    if (options.is_object()) m.options = options;
    m.series = r.string("label", "");
    if (m.series.empty()) {
      m.series = m.method;
      for (auto it = m.options.begin(); it != m.options.end(); ++it)
        m.series += " " + it.key() + "=" + value_text(it.value());
    }
    JsonReader sweep = r.object("sweep");
    const nlohmann::json& sweep_doc = r.raw("sweep");
    if (sweep_doc.is_object()) {
      for (auto it = sweep_doc.begin(); it != sweep_doc.end(); ++it) {
        const std::string& option = it.key();
        const auto parts = split_path(option);
        if (std::any_of(parts.begin(), parts.end(), [](const std::string& p) { return p.empty(); }))
          sweep.fail(option, "empty key in the option path");
        const nlohmann::json& values = array_at(sweep, option, true);
        std::vector<nlohmann::json> list;
        for (std::size_t k = 0; k < values.size(); ++k) {
          const nlohmann::json& v = values[k];
          if (!v.is_number() && !v.is_string() && !v.is_boolean())
            sweep.fail(indexed(option, k), std::string("expected a number, string or boolean, found ") + v.type_name());
          if (std::find(list.begin(), list.end(), v) != list.end())
            sweep.fail(indexed(option, k), v.dump() + " is listed twice");
          list.push_back(v);
        }
        if (find_path(m.options, option) != nullptr)
          sweep.fail(option, "also set in " + key + ".options; give it in one place");
        nlohmann::json probe = m.options;
        if (!set_path(probe, option, list.front()))
          sweep.fail(option, "a part of the path is not an object in " + key + ".options");
        m.sweep.emplace_back(option, std::move(list));
      }
    }
    const nlohmann::json& names = r.raw("scenes");
    if (names.is_null()) {
      // Every scene of the kind the method draws; a mode it does not draw is a skipped point.
      const bool meshes = method_renders_meshes(m.method);
      for (std::size_t k = 0; k < suite.scenes.size(); ++k)
        if ((suite.scenes[k].scene->mesh != nullptr) == meshes) m.scenes.push_back(k);
      if (m.scenes.empty())
        r.fail("method", m.method + " draws " + (meshes ? "meshes" : "volumes") + " and no scene of the suite has one");
    } else {
      const nlohmann::json& list = array_at(r, "scenes", true);
      for (std::size_t k = 0; k < list.size(); ++k) {
        if (!list[k].is_string()) r.fail(indexed("scenes", k), std::string("expected a scene name, found ") + list[k].type_name());
        const std::string name = list[k].get<std::string>();
        std::size_t found = suite.scenes.size();
        std::string known;
        for (std::size_t s = 0; s < suite.scenes.size(); ++s) {
          if (suite.scenes[s].name == name) found = s;
          known += (known.empty() ? "" : ", ") + suite.scenes[s].name;
        }
        if (found == suite.scenes.size())
          r.fail(indexed("scenes", k), "no scene named \"" + name + "\" (the suite has " + known + ")");
        if (std::find(m.scenes.begin(), m.scenes.end(), found) != m.scenes.end())
          r.fail(indexed("scenes", k), "\"" + name + "\" is listed twice");
        m.scenes.push_back(found);
      }
    }
    sweep.finish();
    r.finish();
    suite.methods.push_back(std::move(m));
  }
  root.finish();
  return suite;
}

Suite load_suite(const std::filesystem::path& path, const std::vector<std::string>& scene_overrides) {
  if (!std::ifstream(path)) throw InputError(path.string() + ": cannot open the suite file");
  const nlohmann::json doc = read_scene_json(path);
  return parse_suite(doc, path.string(), path.parent_path(), scene_overrides);
}

std::vector<Point> expand(const Suite& suite) {
  constexpr std::size_t kMaxPoints = 100000;
  std::vector<Point> points;
  std::map<std::tuple<std::size_t, std::string, std::string>, std::size_t> seen;
  for (std::size_t s = 0; s < suite.scenes.size(); ++s) {
    for (std::size_t e = 0; e < suite.methods.size(); ++e) {
      const SuiteMethod& m = suite.methods[e];
      if (std::find(m.scenes.begin(), m.scenes.end(), s) == m.scenes.end()) continue;
      std::vector<std::size_t> at(m.sweep.size(), 0);  // an odometer over the sweep's values
      while (true) {
        Point p;
        p.scene = s;
        p.entry = e;
        p.method = m.method;
        p.series = m.series;
        p.options = m.options;
        for (std::size_t k = 0; k < m.sweep.size(); ++k) {
          const auto& [option, values] = m.sweep[k];
          p.params[option] = values[at[k]];
          set_path(p.options, option, values[at[k]]);  // checked by parse_suite
          p.setting += (p.setting.empty() ? "" : " ") + option + "=" + value_text(values[at[k]]);
        }
        if (p.setting.empty()) p.setting = "default";
        const auto [it, fresh] = seen.emplace(std::tuple{s, p.series, p.setting}, e);
        if (!fresh)
          throw InputError(suite.file + ": methods[" + std::to_string(e) + "]: scene " + suite.scenes[s].name +
                           ": \"" + p.series + "\" " + p.setting + " is also methods[" + std::to_string(it->second) +
                           "]'s; give one of them a \"label\"");
        points.push_back(std::move(p));
        if (points.size() > kMaxPoints)
          throw InputError(suite.file + ": the sweeps give more than " + std::to_string(kMaxPoints) + " points");
        bool wrapped = true;  // every key back at its first value: the product is done
        for (std::size_t k = m.sweep.size(); k-- > 0;) {
          if (++at[k] < m.sweep[k].second.size()) {
            wrapped = false;
            break;
          }
          at[k] = 0;
        }
        if (wrapped) break;
      }
    }
  }
  return points;
}

void validate(const Suite& suite, const std::vector<Point>& points) {
  auto check = [&](const std::string& where, const std::string& method, const nlohmann::json& options) {
    MethodOptions o;
    o.json = options;
    o.file = suite.file + ": " + where;
    o.gl = gl_backend();
    try {
      (void)make_renderer(method, o);
    } catch (const gl::GlError&) {
      // No GL context here: the points say so when they run; the options were read before it.
    }
  };
  for (std::size_t s = 0; s < suite.scenes.size(); ++s)
    check("scenes[" + std::to_string(s) + "].reference", suite.scenes[s].reference.method,
          suite.scenes[s].reference.options);
  std::set<std::pair<std::size_t, std::string>> done;
  for (const auto& p : points)
    if (done.emplace(p.entry, p.options.dump()).second)
      check("methods[" + std::to_string(p.entry) + "] (" + p.setting + ")", p.method, p.options);
}

Statistics statistics(std::vector<double> values) {
  if (values.empty()) throw InvariantError("statistics of an empty list");
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  const double median = n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  return {median, values.front(), values.back()};
}

Counters counters_of(const FrameStats& stats) {
  return {stats.samples, stats.voxels, stats.fragments, stats.rays, stats.slices};
}

Measurement measurement_of(const std::string& scene, const std::string& method, const std::string& series,
                           const std::string& setting, const TimedRender& render, const ImageError& error,
                           std::uint64_t method_bytes) {
  Measurement m;
  m.scene = scene;
  m.method = method;
  m.series = series;
  m.setting = setting;
  m.prepare_ms = render.prepare_ms;
  if (!render.frame_ms.empty()) m.frame_ms = statistics(render.frame_ms);
  m.error = error;
  m.counters = counters_of(render.stats);
  m.method_bytes = method_bytes;
  m.peak_rss_bytes = peak_rss_bytes();
  m.prepare_stats = render.prepare_stats;
  return m;
}

ImageError pool_errors(const std::vector<ImageError>& errors) {
  ImageError out;
  if (errors.empty()) return out;
  double sq = 0.0, alpha_sq = 0.0, ssim = 0.0, above = 0.0;
  out.non_finite = 0;
  for (const auto& e : errors) {
    sq += e.rmse_lsb * e.rmse_lsb;
    alpha_sq += e.alpha_rmse_lsb * e.alpha_rmse_lsb;
    ssim += e.ssim;
    above += e.fraction_above_4lsb;
    out.max_abs_lsb = std::max(out.max_abs_lsb, e.max_abs_lsb);
    out.alpha_max_lsb = std::max(out.alpha_max_lsb, e.alpha_max_lsb);
    out.non_finite += e.non_finite;
  }
  const double n = static_cast<double>(errors.size());
  out.rmse_lsb = std::sqrt(sq / n);
  out.alpha_rmse_lsb = std::sqrt(alpha_sq / n);
  out.psnr_db = psnr_from_rmse_lsb(out.rmse_lsb);
  out.ssim = ssim / n;
  out.fraction_above_4lsb = above / n;
  return out;
}

std::uint64_t peak_rss_bytes() {
  const std::string hwm = field_of(read_file_text("/proc/self/status"), "VmHWM", ':');
  if (!hwm.empty()) return std::strtoull(hwm.c_str(), nullptr, 10) * 1024;  // "12345 kB"
  rusage usage{};
  if (getrusage(RUSAGE_SELF, &usage) == 0) return static_cast<std::uint64_t>(usage.ru_maxrss) * 1024;
  return 0;
}

bool reset_peak_rss() {
  std::ofstream out("/proc/self/clear_refs");
  out << "5";
  out.flush();
  return out.good();
}

RunInfo describe_run(int threads_requested) {
  RunInfo run;
  char date[32];
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", &utc);
  run.date = date;
  run.hvr_version = HVR_VERSION;
  run.build_type = HVR_BUILD_TYPE;
  const std::string cpuinfo = read_file_text("/proc/cpuinfo");
  run.cpu = field_of(cpuinfo, "model name", ':');
  if (run.cpu.empty()) run.cpu = "unknown";
  std::istringstream lines(cpuinfo);
  std::string line;
  while (std::getline(lines, line)) run.cores += line.rfind("processor", 0) == 0 ? 1 : 0;
  if (run.cores == 0) run.cores = static_cast<int>(std::thread::hardware_concurrency());
  run.os = field_of(read_file_text("/etc/os-release"), "PRETTY_NAME", '=');
  const std::string mem = field_of(read_file_text("/proc/meminfo"), "MemTotal", ':');
  run.memory_bytes = mem.empty() ? 0 : std::strtoull(mem.c_str(), nullptr, 10) * 1024;
  run.threads_requested = threads_requested;
  run.threads = threads_requested > 0 ? threads_requested : omp_get_max_threads();
  try {
    const auto context = gl::shared_context(gl::parse_context_kind(gl_backend()));
    const gl::ContextInfo& info = context->info();
    run.gl_backend = info.backend;
    run.gl_vendor = info.vendor;
    run.gl_renderer = info.renderer;
    run.gl_version = info.version;
  } catch (const std::exception& e) {
    run.gl_renderer = std::string("unavailable: ") + e.what();
  }
  return run;
}

std::string results_csv(const std::vector<Measurement>& points) {
  std::ostringstream out;
  out << "scene,method,series,setting,status,prepare_ms,frame_ms_median,frame_ms_min,frame_ms_max,rmse_lsb,"
         "max_abs_lsb,psnr_db,ssim,fraction_above_4lsb,alpha_rmse_lsb,alpha_max_lsb,non_finite,samples,voxels,"
         "fragments,rays,slices,method_bytes,peak_rss_bytes,reason\n";
  for (const auto& p : points) {
    const ImageError& e = p.error;
    const Counters& c = p.counters;
    out << csv_field(p.scene) << ',' << csv_field(p.method) << ',' << csv_field(p.series) << ','
        << csv_field(p.setting) << ',' << p.status << ',' << number_text(p.prepare_ms) << ','
        << number_text(p.frame_ms.median) << ',' << number_text(p.frame_ms.min) << ',' << number_text(p.frame_ms.max)
        << ',' << number_text(e.rmse_lsb) << ',' << number_text(e.max_abs_lsb) << ',' << number_text(e.psnr_db) << ','
        << number_text(e.ssim) << ',' << number_text(e.fraction_above_4lsb) << ',' << number_text(e.alpha_rmse_lsb)
        << ',' << number_text(e.alpha_max_lsb) << ',' << e.non_finite << ',' << c.samples << ',' << c.voxels << ','
        << c.fragments << ',' << c.rays << ',' << c.slices << ',' << p.method_bytes << ',' << p.peak_rss_bytes << ','
        << csv_field(p.reason) << '\n';
  }
  return out.str();
}

nlohmann::json results_json(const RunInfo& run, const std::vector<Measurement>& points) {
  nlohmann::json scenes = nlohmann::json::array();
  for (const auto& [name, label] : run.references) scenes.push_back({{"name", name}, {"reference", label}});
  nlohmann::json list = nlohmann::json::array();
  for (const auto& p : points) {
    nlohmann::json prepared = nlohmann::json::object();
    for (const auto& [name, value] : p.prepare_stats) prepared[name] = number_json(value);
    nlohmann::json views = nlohmann::json::array();
    for (const auto& v : p.views)
      views.push_back({{"azimuth", v.azimuth_deg},
                       {"elevation", v.elevation_deg},
                       {"frame_ms", stats_json(v.frame_ms)},
                       {"error", error_json(v.error)},
                       {"counters", counters_json(v.counters)}});
    list.push_back({{"scene", p.scene},
                    {"method", p.method},
                    {"series", p.series},
                    {"setting", p.setting},
                    {"params", p.params},
                    {"options", p.options},
                    {"status", p.status},
                    {"reason", p.reason},
                    {"prepare_ms", number_json(p.prepare_ms)},
                    {"frame_ms", stats_json(p.frame_ms)},
                    {"error", error_json(p.error)},
                    {"counters", counters_json(p.counters)},
                    {"memory", {{"method_bytes", p.method_bytes}, {"peak_rss_bytes", p.peak_rss_bytes}}},
                    {"prepare_stats", prepared},
                    {"views", views}});
  }
  return {{"format", "hvr-bench-results"},
          {"format_version", 1},
          {"run",
           {{"suite", run.suite},
            {"suite_file", run.suite_file},
            {"command", run.command},
            {"date", run.date},
            {"hvr_version", run.hvr_version},
            {"build_type", run.build_type},
            {"machine", {{"cpu", run.cpu}, {"cores", run.cores}, {"memory_bytes", run.memory_bytes}, {"os", run.os}}},
            {"threads", run.threads},
            {"threads_requested", run.threads_requested},
            {"gl",
             {{"backend", run.gl_backend}, {"vendor", run.gl_vendor}, {"renderer", run.gl_renderer},
              {"version", run.gl_version}}},
            {"frames", run.frames},
            {"warmups", run.warmups}}},
          {"scenes", scenes},
          {"points", list}};
}

std::string results_markdown(const RunInfo& run, const std::vector<Measurement>& points) {
  std::ostringstream out;
  out << "# hvr bench" << (run.suite.empty() ? "" : ": " + run.suite) << "\n\n";
  out << "- machine: " << run.cpu << ", " << run.cores << " logical cores, "
      << number_text(static_cast<double>(run.memory_bytes) / (1024.0 * 1024.0 * 1024.0), "%.1f") << " GiB"
      << (run.os.empty() ? "" : ", " + run.os) << "\n";
  out << "- GL: " << run.gl_renderer << (run.gl_version.empty() ? "" : ", OpenGL " + run.gl_version)
      << (run.gl_backend.empty() ? "" : " (" + run.gl_backend + ")") << "\n";
  out << "- hvr " << run.hvr_version << " (" << run.build_type << "), " << run.threads << " threads, " << run.date
      << "\n";
  if (!run.command.empty()) out << "- command: `" << run.command << "`\n";
  if (run.frames > 0)
    out << "- timing: prepare once; per view " << run.warmups << " warm-up and " << run.frames
        << " timed frames; frame ms is the median (min-max) over every timed frame of every view\n";
  out << "- errors in LSB (1/255) of associated RGBA against the scene's reference, pooled over the views "
         "(RMSE as the root of the mean square)\n";
  for (const auto& scene : scene_order(run, points)) {
    std::string reference;
    for (const auto& [name, label] : run.references)
      if (name == scene) reference = label;
    out << "\n## " << scene << (reference.empty() ? "" : " (reference: " + reference + ")") << "\n\n";
    out << "| method | setting | prepare ms | frame ms | RMSE | max | PSNR dB | SSIM | >4 LSB % | method MiB | "
           "peak RSS MiB |\n";
    out << "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|\n";
    std::string left_out;
    for (const auto& p : points) {
      if (p.scene != scene) continue;
      if (p.status != "ok") {
        left_out += "- " + p.status + ": " + p.series + " " + p.setting + ": " + p.reason + "\n";
        if (p.status == "skipped") continue;
      }
      out << "| " << md_cell(p.series) << " | " << md_cell(p.setting) << " | " << number_text(p.prepare_ms, "%.1f")
          << " | " << number_text(p.frame_ms.median, "%.1f") << " (" << number_text(p.frame_ms.min, "%.1f") << "-"
          << number_text(p.frame_ms.max, "%.1f") << ") | " << number_text(p.error.rmse_lsb, "%.3f") << " | "
          << number_text(p.error.max_abs_lsb, "%.2f") << " | " << number_text(p.error.psnr_db, "%.2f") << " | "
          << number_text(p.error.ssim, "%.4f") << " | " << number_text(100.0 * p.error.fraction_above_4lsb, "%.3f")
          << " | " << mib(p.method_bytes) << " | " << mib(p.peak_rss_bytes) << " |\n";
    }
    if (!left_out.empty()) out << "\n" << left_out;
  }
  return out.str();
}

void write_results(const std::filesystem::path& dir, const RunInfo& run, const std::vector<Measurement>& points) {
  std::filesystem::create_directories(dir);
  io::write_text_atomic(dir / "results.csv", results_csv(points));
  io::write_text_atomic(dir / "results.json", results_json(run, points).dump(1) + "\n");
  io::write_text_atomic(dir / "results.md", results_markdown(run, points));
}

std::filesystem::path plot_script() { return std::filesystem::path(HVR_SOURCE_DIR) / "bench" / "plot.py"; }

bool run_plot_script(const std::filesystem::path& dir) {
  const std::filesystem::path script = plot_script();
  const char* done = "; results.csv, results.json and results.md are written";
  if (!std::filesystem::exists(script)) {
    std::cerr << "hvr: warning: no plots: " << script.string() << " is missing" << done << "\n";
    return false;
  }
  // python3 on PATH first; then Debian's own, which has python3-matplotlib when PATH's python3 is
  // another installation (pyenv, a virtual environment) that cannot see it.
  std::string python;
  bool any_python = false;
  for (const std::string candidate : {"python3", "/usr/bin/python3"}) {
    if (std::system(("command -v " + candidate + " >/dev/null 2>&1").c_str()) != 0) continue;
    any_python = true;
    if (std::system((candidate + " -c 'import matplotlib' >/dev/null 2>&1").c_str()) == 0) {
      python = candidate;
      break;
    }
  }
  if (!any_python) {
    std::cerr << "hvr: warning: no plots: python3 is not installed" << done << "\n";
    return false;
  }
  if (python.empty()) {
    std::cerr << "hvr: warning: no plots: python3 has no matplotlib (Debian: apt-get install "
                 "python3-matplotlib; ./dev.sh installs it)"
              << done << "\n";
    return false;
  }
  const int status = std::system((python + " " + shell_quote(script.string()) + " " + shell_quote(dir.string())).c_str());
  if (status != 0)
    throw RuntimeError(script.string() + " failed (status " + std::to_string(status) + ") on " +
                       dir.string() + "; the results files are written");
  return true;
}

}  // namespace hvr::app::bench
