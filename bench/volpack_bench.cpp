// hvr_volpack_bench: the same volume and classification rendered by VolPack (Lacroute's
// shear-warp library, the classic peer) and by shearwarp, side by side in one run: preprocessing
// seconds, median frame milliseconds, and each image's error against the reference ray caster.
//
//   ./build/bench/hvr_volpack_bench [--size N] [--image N] [--frames N] [--volume FILE]
//                                   [--threshold T] [--iso V]
//
// --threshold is the normalised value where the transfer functions start (default 0.15, Shepp-Logan's
// soft tissue), --iso the iso-value (default 0.5, its skull); for bench/data/brainsmall.nhdr (VolPack's
// own MRI example) 0.3 and 0.35.
//
// Scenes: an opaque shaded iso-surface, a mostly opaque shaded DVR and a semi-transparent DVR of
// the Shepp-Logan phantom (or of --volume, normalised by its range). docs/shearwarp.md records the
// figures and says how the two renderers' models differ.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "bench/peers/volpack_peer.h"
#include "core/errors.h"
#include "core/metrics.h"
#include "core/renderer.h"
#include "core/scene.h"
#include "raycast/structured_raycaster.h"
#include "voxellist/shear_warp.h"

namespace {

using namespace hvr;

struct Case {
  const char* name;
  nlohmann::json scene;   // keys merged into the base scene
  nlohmann::json method;  // shearwarp options
};

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Timed {
  Image image;
  double prepare_s = 0.0, frame_ms = 0.0;
};

Timed run_hvr(const Scene& scene, const char* method, const nlohmann::json& options, int threads, int frames) {
  MethodOptions mo;
  mo.json = options.is_null() ? nlohmann::json::object() : options;
  mo.threads = threads;
  auto r = make_renderer(method, mo);
  Timed t;
  const auto p0 = std::chrono::steady_clock::now();
  r->prepare(scene);
  t.prepare_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - p0).count();
  const View view = scene.view();
  std::vector<double> ms;
  for (int f = 0; f < frames + 1; ++f) {
    FrameStats stats;
    const auto a = std::chrono::steady_clock::now();
    t.image = r->render(view, stats);
    if (f > 0) ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - a).count());
  }
  t.frame_ms = median(ms);
  return t;
}

// The scene as VolPack sees it: 8-bit voxels, the transfer function at the 256 values, the view
// as a similarity from VolPack's object space (the voxel-centre box, centred, longest side 1).
Timed run_volpack(const Scene& scene, int frames, float max_ray_opacity) {
  const Volume& v = *scene.volume;
  const std::vector<float> s = normalised_samples(v, scene.window);
  std::vector<std::uint8_t> bytes(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) bytes[i] = static_cast<std::uint8_t>(std::lround(s[i] * 255.0f));
  peers::VolpackScene p;
  p.voxels = bytes.data();
  p.nx = v.dims().x;
  p.ny = v.dims().y;
  p.nz = v.dims().z;
  for (int q = 0; q < 256; ++q) {
    const float x = static_cast<float>(q) / 255.0f;
    glm::vec4 c;
    if (scene.mode == Mode::kIso) c = x >= scene.iso_value ? glm::vec4(scene.iso_color, 1.0f) : glm::vec4(0.0f);
    else c = scene.transfer_function.evaluate(x);
    p.opacity[static_cast<std::size_t>(q)] = std::clamp(c.a, 0.0f, 1.0f);
    for (int k = 0; k < 3; ++k) p.rgb[static_cast<std::size_t>(q)][static_cast<std::size_t>(k)] = c[k];
  }
  p.shaded = scene.shading.enabled || scene.mode == Mode::kIso;
  p.ambient = scene.shading.ambient;
  p.diffuse = scene.shading.diffuse;
  p.specular = scene.shading.specular;
  p.shininess = scene.shading.shininess;
  p.light_dir_view = scene.shading.light_direction_view;
  p.max_ray_opacity = max_ray_opacity;
  p.min_opacity = 0.002f;
  const View view = scene.view();
  // world = centre + object * (longest world side); the image covers view y in [-half_height, half_height].
  const glm::dvec3 extent = v.world_max() - v.world_min();
  const double longest = std::max({extent.x, extent.y, extent.z});
  const glm::dvec3 centre = 0.5 * (v.world_min() + v.world_max());
  glm::dmat4 world_from_object(longest);
  world_from_object[3] = glm::dvec4(centre, 1.0);
  glm::dmat4 image_scale(1.0 / (2.0 * view.half_height));
  image_scale[3][3] = 1.0;
  p.view_from_object = glm::mat4(image_scale * view.view_from_world * world_from_object);
  p.width = view.width;
  p.height = view.height;
  const peers::VolpackResult r = peers::render_volpack(p, frames);
  Timed t;
  t.prepare_s = r.timings.classify_s;
  t.frame_ms = r.timings.frame_ms;
  t.image = Image(view.width, view.height);
  for (std::size_t i = 0; i < t.image.pixels().size(); ++i) {
    glm::vec4 c;
    for (int k = 0; k < 4; ++k) c[k] = r.rgba[i * 4 + static_cast<std::size_t>(k)] / 255.0f;
    t.image.pixels()[i] = c + (1.0f - c.a) * scene.background;
  }
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  int size = 256, image = 512, frames = 10;
  double threshold = 0.15, iso = 0.5;
  std::string volume_file;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "hvr_volpack_bench: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--size") size = std::stoi(next());
    else if (a == "--image") image = std::stoi(next());
    else if (a == "--frames") frames = std::stoi(next());
    else if (a == "--volume") volume_file = next();
    else if (a == "--threshold") threshold = std::stod(next());
    else if (a == "--iso") iso = std::stod(next());
    else {
      std::fprintf(stderr, "usage: hvr_volpack_bench [--size N] [--image N] [--frames N] [--volume FILE] [--threshold T] [--iso V]\n");
      return 2;
    }
  }
  raycast::register_methods();
  voxellist::register_methods();
  const double t = threshold, mid = std::min(0.95, std::max(t + 0.1, 0.5));
  const nlohmann::json opaque_tf = {{"points", {{0, 0, 0, 0, 0}, {t, 0, 0, 0, 0}, {t + 0.05, 0.9, 0.7, 0.5, 0.8},
                                                {mid, 0.9, 0.8, 0.6, 0.9}, {1, 1, 1, 1, 1}}}};
  const nlohmann::json glass_tf = {{"points", {{0, 0, 0, 0, 0}, {t, 0, 0, 0, 0}, {t + 0.05, 0.9, 0.7, 0.5, 0.05},
                                               {mid, 0.9, 0.8, 0.6, 0.3}, {1, 1, 1, 1, 0.9}}}};
  const std::vector<Case> cases = {
      {"iso-surface (shaded, opaque)", {{"mode", "iso"}, {"iso", {{"value", iso}}}, {"shading", {{"model", "phong"}}}}, {}},
      {"DVR shaded, mostly opaque", {{"transfer_function", opaque_tf}, {"shading", {{"model", "phong"}}}}, {}},
      {"DVR unshaded, semi-transparent", {{"transfer_function", glass_tf}}, {}},
  };
  try {
    std::printf("| scene | renderer | preprocess s | frame ms (median of %d) | RMSE LSB | max LSB | SSIM |\n", frames);
    std::printf("|---|---|---|---|---|---|---|\n");
    for (const Case& c : cases) {
      nlohmann::json doc = default_scene_json(size);
      if (volume_file.empty()) {
        doc["volume"] = {{"phantom", "shepp-logan"}, {"size", size}};
      } else {
        doc["volume"] = {{"file", std::filesystem::absolute(volume_file).string()}};
      }
      doc["image"] = {{"width", image}, {"height", image}};
      doc["camera"] = {{"azimuth", 30}, {"elevation", 20}};
      for (auto it = c.scene.begin(); it != c.scene.end(); ++it) doc[it.key()] = it.value();
      const Scene scene = parse_scene(doc, "<bench>", ".");
      const Image reference = run_hvr(scene, "raycast", {{"step", 0.25}}, 0, 1).image;
      const auto row = [&](const char* who, const Timed& timed) {
        const auto e = compare_images(timed.image, reference);
        std::printf("| %s | %s | %.3f | %.2f | %.2f | %.1f | %.4f |\n", c.name, who, timed.prepare_s, timed.frame_ms, e.rmse_lsb,
                    e.max_abs_lsb, e.ssim);
        std::fflush(stdout);
      };
      row("VolPack (1 thread, max ray opacity 0.95)", run_volpack(scene, frames, 0.95f));
      row("VolPack (1 thread, max ray opacity 1)", run_volpack(scene, frames, 1.0f));
      row("shearwarp (1 thread)", run_hvr(scene, "shearwarp", c.method, 1, frames));
      row("shearwarp (2 threads)", run_hvr(scene, "shearwarp", c.method, 2, frames));
      nlohmann::json et = c.method.is_null() ? nlohmann::json::object() : c.method;
      et["early_termination"] = 0.95;
      row("shearwarp (2 threads, early termination 0.95)", run_hvr(scene, "shearwarp", et, 2, frames));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hvr_volpack_bench: %s\n", e.what());
    return 2;
  }
  return 0;
}
