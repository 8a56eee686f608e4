// hvr_tet_peer_tool: hvr's side of the VTK tetrahedral peer benchmark (bench/tet_peer.sh). Exports a
// mesh scene as VTK can read it, with the view in VTK's camera terms (world space), renders a
// scene with one hvr method and times it, and scores images against a reference.
//
//   hvr_tet_peer_tool export SCENE.json OUT_DIR
//   hvr_tet_peer_tool render SCENE.json METHOD OUT.exr [--frames N] [--threads N] [--gl auto|egl|osmesa]
//                                                      [--set key.path=value]... [--also OUT2.png]...
//   hvr_tet_peer_tool compare REFERENCE.exr IMAGE.(exr|png|tif)... [--label TEXT]
//
// Each prints one JSON object on stdout. docs/tet-peers.md says what view.json holds and why.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/errors.h"
#include "core/io/tet_mesh_io.h"
#include "core/io/volume_io.h"
#include "core/json_reader.h"
#include "core/metrics.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "gl/slice3d_renderer.h"
#include "raycast/structured_raycaster.h"

namespace {

using namespace hvr;
namespace fs = std::filesystem;

constexpr const char* kUsage =
    "usage: hvr_tet_peer_tool export SCENE.json OUT_DIR\n"
    "       hvr_tet_peer_tool render SCENE.json METHOD OUT.exr [--frames N] [--threads N] [--gl auto|egl|osmesa]\n"
    "                                [--set key.path=value]... [--also OUT2.png]...\n"
    "       hvr_tet_peer_tool compare REFERENCE IMAGE... [--label TEXT]\n";

// The format tag vtk_tet_peer.py checks, so the two sides cannot silently disagree on view.json.
constexpr const char* kViewFormat = "hvr-tet-peer-view 1";

nlohmann::json vec(const glm::dvec3& v) { return {v.x, v.y, v.z}; }

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

// A scene file with `method` as its method: the file's method object when it names that method,
// else {"name": method} (another method's options would fail that method's strict parser); then
// the --set overrides.
Scene load_for_method(const fs::path& path, const std::string& method, const std::vector<std::string>& sets) {
  nlohmann::json doc = read_scene_json(path);
  if (!doc.is_object()) throw InputError(path.string() + ": expected a JSON object");
  const auto it = doc.find("method");
  const bool same = it != doc.end() && it->is_object() && it->value("name", std::string()) == method;
  if (!same) doc["method"] = {{"name", method}};
  for (const auto& s : sets) apply_override(doc, s);
  return parse_scene(doc, path.string(), path.parent_path());
}

// export: the cleaned mesh the scene renders, as legacy VTK, and view.json. The transfer function
// goes out with its window undone (v = lo + s (hi - lo)), since VTK classifies raw values; hvr
// clamps s to [0, 1] and VTK clamps beyond its first and last point, which agree.
int export_command(const fs::path& scene_path, const fs::path& out_dir) {
  const Scene scene = load_scene(scene_path);
  if (!scene.mesh) throw InputError(scene.file + ": export needs a mesh scene (\"mesh\": {...})");
  if (scene.mode != Mode::kDvr)
    throw InputError(scene.file + ": mode " + std::string(to_string(scene.mode)) +
                     ": the VTK peer compares direct volume rendering (mode dvr) only");
  if (scene.shading.enabled) throw InputError(scene.file + ": shading: the VTK peer compares unshaded DVR only");
  if (!(scene.window.hi > scene.window.lo))
    throw InputError(scene.file + ": the value window [" + std::to_string(scene.window.lo) + ", " +
                     std::to_string(scene.window.hi) + "] has zero width; VTK needs raw values to classify");
  fs::create_directories(out_dir);
  io::write_tet_mesh_vtk(*scene.mesh, out_dir / "mesh.vtk");

  const View v = scene.view();
  const double lo = scene.window.lo, hi = scene.window.hi;
  nlohmann::json raw = nlohmann::json::array(), normalised = nlohmann::json::array();
  for (const TfPoint& p : scene.transfer_function.points()) {
    raw.push_back({lo + p.s * (hi - lo), p.rgba.r, p.rgba.g, p.rgba.b, p.rgba.a});
    normalised.push_back({p.s, p.rgba.r, p.rgba.g, p.rgba.b, p.rgba.a});
  }
  glm::dvec3 blo, bhi;
  scene.domain(blo, bhi);
  nlohmann::json j = {
      {"format", kViewFormat},
      {"scene", fs::absolute(scene_path).string()},
      {"mesh", "mesh.vtk"},
      {"cells", scene.mesh->tets.size()},
      {"points", scene.mesh->points.size()},
      {"bounds", {vec(blo), vec(bhi)}},
      {"width", v.width},
      {"height", v.height},
      // Pixel (x, y) is centred at x + 0.5, y + 0.5 across [-aspect, aspect] x [-1, 1] of the view
      // window, row 0 at the top (core/camera.h); OpenGL and VTK rasterise the same centres with
      // row 0 at the bottom, so VTK's images are flipped once on read-back.
      {"projection", v.projection == Projection::kOrthographic ? "orthographic" : "perspective"},
      {"eye", vec(v.eye)},
      {"target", vec(v.eye + v.forward)},
      {"forward", vec(v.forward)},
      {"up", vec(v.up)},
      {"right", vec(v.right)},
      {"near", v.near},
      {"far", v.far},
      {"window", {lo, hi}},
      {"transfer_function", {{"points", raw}, {"normalised_points", normalised}}},
      // World units; a is the opacity of a segment this long (docs/optical-model.md).
      {"reference_length", scene.reference_length},
      {"background", {scene.background.r, scene.background.g, scene.background.b, scene.background.a}},
      {"mesh_report",
       {{"cells_read", scene.mesh_report.cells_read},
        {"degenerate_removed", scene.mesh_report.degenerate_removed},
        {"inverted_reoriented", scene.mesh_report.inverted_reoriented}}},
  };
  if (v.projection == Projection::kOrthographic) {
    j["parallel_scale"] = v.half_height;  // VTK: half the view height in world units
  } else {
    j["view_angle_deg"] = 2.0 * std::atan(v.tan_half_fov_y) * 180.0 / std::numbers::pi;  // vertical
  }
  io::write_text_atomic(out_dir / "view.json", j.dump(2) + "\n");
  std::cout << nlohmann::json{{"mesh", (out_dir / "mesh.vtk").string()},
                              {"view", (out_dir / "view.json").string()},
                              {"cells", scene.mesh->tets.size()},
                              {"points", scene.mesh->points.size()},
                              {"reference_length", scene.reference_length}}
                   .dump()
            << "\n";
  return 0;
}

// render: as `hvr render --frames N --stats`: prepare timed apart, then 2 warm-ups when N > 1,
// then the median of N frames, each frame including the method's read-back into a float image.
// --also writes the same image again in another format (e.g. the reference as an 8-bit PNG, the
// floor of any 8-bit framebuffer's error).
int render_command(const fs::path& scene_path, const std::string& method, const fs::path& out,
                   const std::vector<fs::path>& also, int frames, int threads, const std::string& gl_backend,
                   const std::vector<std::string>& sets) {
  const Scene scene = load_for_method(scene_path, method, sets);
  MethodOptions options;
  options.json = scene.method_options;
  options.file = scene.file;
  options.threads = threads;
  options.gl = gl_backend;
  auto renderer = make_renderer(method, options);
  using clock = std::chrono::steady_clock;
  const auto p0 = clock::now();
  renderer->prepare(scene);
  const double prepare_ms = std::chrono::duration<double, std::milli>(clock::now() - p0).count();
  const View view = scene.view();
  const int warmups = frames > 1 ? 2 : 0;
  std::vector<double> frame_ms;
  Image image;
  FrameStats stats;
  for (int i = 0; i < warmups + frames; ++i) {
    stats = FrameStats();
    const auto f0 = clock::now();
    image = renderer->render(view, stats);
    const double ms = std::chrono::duration<double, std::milli>(clock::now() - f0).count();
    if (i >= warmups) frame_ms.push_back(ms);
  }
  if (image.non_finite_count() != 0)
    throw RuntimeError(method + ": produced " + std::to_string(image.non_finite_count()) +
                       " non-finite pixels (a bug; nothing written)");
  io::write_image(image, out);
  for (const fs::path& p : also) io::write_image(image, p);
  nlohmann::json phases = nlohmann::json::object(), prepared = nlohmann::json::object();
  for (const auto& [name, ms] : stats.phases_ms) phases[name] = ms;
  for (const auto& [name, value] : renderer->prepare_stats()) prepared[name] = value;
  std::cout << nlohmann::json{{"method", method},
                              {"image", out.string()},
                              {"also", std::vector<std::string>(also.begin(), also.end())},
                              {"prepare_ms", prepare_ms},
                              {"prepare", prepared},
                              {"frames", frames},
                              {"warmups", warmups},
                              {"frame_ms_median", median(frame_ms)},
                              {"frame_ms", frame_ms},
                              {"phases_ms", phases},
                              {"threads", threads},
                              {"cells", scene.mesh ? scene.mesh->tets.size() : 0},
                              {"width", view.width},
                              {"height", view.height}}
                   .dump()
            << "\n";
  return 0;
}

// JSON has no infinity: an identical image's PSNR is written as null.
nlohmann::json finite_or_null(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(); }

// compare: core/metrics.h on associated RGBA (read_image premultiplies PNG's and TIFF's straight
// alpha), every image against the first.
int compare_command(const fs::path& reference_path, const std::vector<fs::path>& images, const std::string& label) {
  const Image reference = io::read_image(reference_path);
  nlohmann::json rows = nlohmann::json::array();
  for (const fs::path& p : images) {
    const Image actual = io::read_image(p);
    if (actual.width() != reference.width() || actual.height() != reference.height())
      throw InputError(p.string() + ": " + std::to_string(actual.width()) + "x" + std::to_string(actual.height()) +
                       " pixels; the reference " + reference_path.string() + " has " +
                       std::to_string(reference.width()) + "x" + std::to_string(reference.height()));
    const ImageError e = compare_images(actual, reference);
    rows.push_back({{"image", p.string()},
                    {"rmse_lsb", e.rmse_lsb},
                    {"max_abs_lsb", e.max_abs_lsb},
                    {"psnr_db", finite_or_null(e.psnr_db)},
                    {"ssim", e.ssim},
                    {"fraction_above_4lsb", e.fraction_above_4lsb},
                    {"alpha_rmse_lsb", e.alpha_rmse_lsb},
                    {"alpha_max_lsb", e.alpha_max_lsb},
                    {"non_finite", e.non_finite}});
  }
  std::cout << nlohmann::json{{"reference", reference_path.string()},
                              {"reference_label", label.empty() ? reference_path.filename().string() : label},
                              {"metric", "core/metrics.h on associated RGBA, LSB = 1/255"},
                              {"images", rows}}
                   .dump(2)
            << "\n";
  return 0;
}

int parse_int(const std::string& flag, const std::string& text, int lo, int hi) {
  std::size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || v < lo || v > hi)
    throw InputError(flag + ": \"" + text + "\" is not an integer in " + std::to_string(lo) + ".." + std::to_string(hi));
  return v;
}

int run(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty()) throw InputError(std::string("no subcommand\n") + kUsage);
  const std::string cmd = args[0];
  std::vector<std::string> positional, sets, also;
  int frames = 1, threads = 0;
  std::string gl_backend = "auto", label;
  for (std::size_t i = 1; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw InputError(a + ": needs a value");
      return args[++i];
    };
    if (a == "--frames") frames = parse_int(a, value(), 1, 1000);
    else if (a == "--threads") threads = parse_int(a, value(), 0, 1024);
    else if (a == "--gl") gl_backend = value();
    else if (a == "--set") sets.push_back(value());
    else if (a == "--label") label = value();
    else if (a == "--also") also.push_back(value());
    else if (a.starts_with("--")) throw InputError(a + ": unknown option\n" + kUsage);
    else positional.push_back(a);
  }
  if (gl_backend != "auto" && gl_backend != "egl" && gl_backend != "osmesa")
    throw InputError("--gl: \"" + gl_backend + "\" is not auto, egl or osmesa");
  if (cmd == "export") {
    if (positional.size() != 2) throw InputError(std::string("export: needs SCENE.json OUT_DIR\n") + kUsage);
    return export_command(positional[0], positional[1]);
  }
  if (cmd == "render") {
    if (positional.size() != 3) throw InputError(std::string("render: needs SCENE.json METHOD OUT\n") + kUsage);
    gl::register_methods();
    raycast::register_methods();
    return render_command(positional[0], positional[1], positional[2], std::vector<fs::path>(also.begin(), also.end()),
                          frames, threads, gl_backend, sets);
  }
  if (cmd == "compare") {
    if (positional.size() < 2) throw InputError(std::string("compare: needs REFERENCE IMAGE...\n") + kUsage);
    return compare_command(positional[0], std::vector<fs::path>(positional.begin() + 1, positional.end()), label);
  }
  throw InputError("unknown subcommand \"" + cmd + "\"\n" + kUsage);
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const InputError& e) {
    std::fprintf(stderr, "hvr_tet_peer_tool: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hvr_tet_peer_tool: %s\n", e.what());
    return 1;
  }
}
