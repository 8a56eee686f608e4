// Scene files: JSON with documented defaults (docs/scene-format.md) and strict validation.
#include "core/scene.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "core/errors.h"
#include "core/io/mesh_io.h"
#include "core/io/tet_mesh_io.h"
#include "core/io/volume_io.h"
#include "core/json_reader.h"
#include "core/phantoms/tet_phantoms.h"

namespace hvr {

std::string_view to_string(Mode mode) {
  switch (mode) {
    case Mode::kDvr: return "dvr";
    case Mode::kMip: return "mip";
    case Mode::kIso: return "iso";
    case Mode::kLmip: return "lmip";
    case Mode::kDmip: return "dmip";
  }
  return "?";
}

namespace {

// A fixed-length array of finite numbers in [lo, hi].
template <int N>
glm::vec<N, double> read_vector(JsonReader& r, std::string_view key, glm::vec<N, double> fallback,
                                double lo = -1e30, double hi = 1e30) {
  const auto& j = r.raw(key);
  if (j.is_null()) return fallback;
  if (!j.is_array() || j.size() != N) r.fail(key, "expected an array of " + std::to_string(N) + " numbers");
  glm::vec<N, double> v(0.0);
  for (int i = 0; i < N; ++i) {
    if (!j[i].is_number()) r.fail(key, "element " + std::to_string(i) + " is not a number");
    v[i] = j[i].get<double>();
    if (!std::isfinite(v[i]) || v[i] < lo || v[i] > hi) {
      std::ostringstream out;
      out << "element " << i << " = " << v[i] << " is outside [" << lo << ", " << hi << "]";
      r.fail(key, out.str());
    }
  }
  return v;
}

void read_volume_section(Scene& scene, JsonReader volume, const std::filesystem::path& base) {
  const bool has_file = volume.has("file"), has_phantom = volume.has("phantom");
  if (has_file == has_phantom)
    throw InputError(scene.file + ": volume: give exactly one of \"file\" or \"phantom\"");
  std::optional<SphericalDomain> shell;
  if (volume.has("spherical")) {
    auto sph = volume.object("spherical");
    SphericalDomain d;
    d.longitude = read_vector<2>(sph, "longitude", d.longitude, -180.0, 180.0);
    d.latitude = read_vector<2>(sph, "latitude", d.latitude, -90.0, 90.0);
    d.radius = read_vector<2>(sph, "radius", d.radius, 0.0, 1e12);
    d.center = read_vector<3>(sph, "center", d.center);
    if (!(d.longitude.y > d.longitude.x)) sph.fail("longitude", "needs low < high");
    if (!(d.latitude.y > d.latitude.x)) sph.fail("latitude", "needs low < high");
    if (!(d.radius.y > d.radius.x)) sph.fail("radius", "needs inner < outer");
    sph.finish();
    shell = d;
  }
  std::optional<ValueWindow> window;
  if (has_file) {
    std::filesystem::path path = volume.string("file", "");
    if (path.is_relative()) path = base / path;
    auto v = std::make_shared<Volume>(io::read_volume(path));
    const auto& range = v->range();
    window = ValueWindow{range.min, range.max};
    scene.volume_name = path.filename().string();
    scene.volume = std::move(v);
    if (volume.has("labels")) {
      std::filesystem::path labels = volume.string("labels", "");
      if (labels.is_relative()) labels = base / labels;
      auto l = std::make_shared<Volume>(io::read_volume(labels));
      if (l->dims() != scene.volume->dims())
        volume.fail("labels", "dimensions differ from the volume's");
      scene.labels = std::move(l);
    }
  } else {
    const std::string name = volume.string("phantom", "");
    const int size = volume.integer("size", 41, 2, 1024);
    auto ph = phantoms::make_phantom(name, size, scene.file + ": volume.phantom", shell);
    scene.spherical = ph.spherical;
    window = ph.window;
    scene.volume_name = name;
    // A Cartesian phantom put on a shell is data there, like a file: its function is not the field.
    scene.analytic = ph.spherical || !shell ? ph.field : nullptr;
    if (ph.labels) scene.labels = std::make_shared<Volume>(std::move(*ph.labels));
    scene.volume = std::make_shared<Volume>(std::move(ph.volume));
  }
  if (volume.has("range")) {
    const auto r = read_vector<2>(volume, "range", glm::dvec2(0.0));
    if (!(r.y > r.x)) volume.fail("range", "needs low < high");
    window = ValueWindow{r.x, r.y};
  }
  scene.window = *window;
  // A file's grid is placed on the given shell; a spherical phantom has its own, or samples the given one.
  if (shell) scene.spherical = shell;
  if (scene.spherical) check_spherical_grid(*scene.spherical, scene.volume->dims(), scene.file + ": volume.spherical");
  volume.finish();
}

// "clip": exactly one of {"box": {"min", "max"}}, {"sphere": {"center", "radius", "segments"}} and
// {"mesh": PATH (closed OBJ or STL)}, plus "keep": "outside" (default) | "inside".
ClipGeometry read_clip(const Scene& scene, JsonReader clip, const std::filesystem::path& base) {
  ClipGeometry g;
  const int given = int(clip.has("box")) + int(clip.has("sphere")) + int(clip.has("mesh"));
  if (given != 1) throw InputError(scene.file + ": clip: give exactly one of \"box\", \"sphere\" and \"mesh\"");
  g.keep_inside = clip.choice("keep", "outside", {"outside", "inside"}) == "inside";
  if (clip.has("box")) {
    g.shape = ClipGeometry::Shape::kBox;
    auto box = clip.object("box");
    g.lo = read_vector<3>(box, "min", glm::dvec3(0.0));
    g.hi = read_vector<3>(box, "max", glm::dvec3(0.0));
    if (!box.has("min") || !box.has("max")) box.fail(box.has("min") ? "max" : "min", "required");
    if (glm::any(glm::greaterThanEqual(g.lo, g.hi))) box.fail("max", "must exceed min on every axis");
    box.finish();
  } else if (clip.has("sphere")) {
    g.shape = ClipGeometry::Shape::kSphere;
    auto sphere = clip.object("sphere");
    if (!sphere.has("radius")) sphere.fail("radius", "required");
    g.center = read_vector<3>(sphere, "center", glm::dvec3(0.0));
    g.radius = sphere.number("radius", 1.0, 1e-12, 1e12);
    g.segments = sphere.integer("segments", g.segments, 8, 4096);
    if (g.segments % 2 != 0) sphere.fail("segments", "must be even (latitude takes half of them)");
    sphere.finish();
  } else {
    g.shape = ClipGeometry::Shape::kMesh;
    std::filesystem::path path = clip.string("mesh", "");
    if (path.is_relative()) path = base / path;
    g.file = path.string();
    auto mesh = std::make_shared<TriangleMesh>(io::read_mesh(path));
    check_closed(*mesh, g.file);
    g.inside_test = std::make_shared<InsideTest>(*mesh);
    g.mesh = std::move(mesh);
  }
  clip.finish();
  return g;
}

// "mesh": {"file": PATH, "array": NAME} or {"phantom": NAME, "size", "split", "points", "seed",
// "field"}, and "range" as for volumes.
void read_mesh_section(Scene& scene, JsonReader mesh, const std::filesystem::path& base) {
  const bool has_file = mesh.has("file"), has_phantom = mesh.has("phantom");
  if (has_file == has_phantom) throw InputError(scene.file + ": mesh: give exactly one of \"file\" or \"phantom\"");
  std::optional<ValueWindow> window;
  if (has_file) {
    std::filesystem::path path = mesh.string("file", "");
    if (path.is_relative()) path = base / path;
    const std::string array = mesh.string("array", "");
    auto m = std::make_shared<TetMesh>(io::read_tet_mesh(path, &scene.mesh_report, array));
    const ValueRange range = value_range(*m);
    window = ValueWindow{range.min, range.max};
    scene.volume_name = path.filename().string();
    scene.mesh = std::move(m);
  } else {
    const std::string name = mesh.string("phantom", "");
    phantoms::TetPhantomParams params;
    params.size = mesh.integer("size", params.size, 2, 257);
    params.split = mesh.integer("split", params.split, 5, 6);
    params.points = mesh.integer("points", params.points, 4, 10'000'000);
    params.seed = static_cast<std::uint64_t>(mesh.integer("seed", 1, 0, 2'000'000'000));
    params.field = mesh.string("field", params.field);
    auto ph = phantoms::make_tet_phantom(name, params, scene.file + ": mesh.phantom");
    window = ph.window;
    scene.volume_name = name;
    scene.analytic = ph.field;
    scene.mesh_report.cells_read = ph.mesh.tets.size();
    scene.mesh = std::make_shared<TetMesh>(std::move(ph.mesh));
  }
  if (mesh.has("range")) {
    const auto r = read_vector<2>(mesh, "range", glm::dvec2(0.0));
    if (!(r.y > r.x)) mesh.fail("range", "needs low < high");
    window = ValueWindow{r.x, r.y};
  }
  if (!std::isfinite(window->hi - window->lo))
    mesh.fail(has_file ? "file" : "phantom", "the value range is too wide to normalise (its width overflows a double)");
  scene.window = *window;
  mesh.finish();
}

// The side of a cube holding six cells of the mesh's mean volume: the grid spacing for a cube
// grid split into six tetrahedra, so one reference length means the same on both.
double mesh_reference_length(const TetMesh& mesh) {
  double total = 0.0;
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) total += std::abs(signed_volume(mesh, c));
  return std::cbrt(6.0 * total / static_cast<double>(mesh.tets.size()));
}

}  // namespace

TransferFunction read_transfer_function(JsonReader& tf) {
  const auto& pts = tf.raw("points");
  if (pts.is_null()) return TransferFunction();
  const std::string where = tf.where("points");
  if (!pts.is_array()) throw InputError(where + ": expected an array of [s, r, g, b, a] rows");
  std::vector<TfPoint> points;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const auto& row = pts[i];
    const std::string at = where + "[" + std::to_string(i) + "]";
    if (!row.is_array() || row.size() != 5) throw InputError(at + ": expected [s, r, g, b, a]");
    double v[5];
    for (int c = 0; c < 5; ++c) {
      if (!row[c].is_number()) throw InputError(at + ": element " + std::to_string(c) + " is not a number");
      v[c] = row[c].get<double>();
    }
    points.push_back({v[0], {v[1], v[2], v[3], v[4]}});
  }
  return TransferFunction(std::move(points), where);
}

glm::vec3 light_to_world(const View& view, const Shading& shading) {
  const glm::vec3 l = shading.light_direction_view;
  const glm::vec3 travel = glm::vec3(view.right) * l.x + glm::vec3(view.up) * l.y - glm::vec3(view.forward) * l.z;
  return -glm::normalize(travel);
}

void Scene::domain(glm::dvec3& lo, glm::dvec3& hi) const {
  if (spherical) {
    lo = spherical->center - glm::dvec3(spherical->radius.y);
    hi = spherical->center + glm::dvec3(spherical->radius.y);
  } else if (mesh) {
    bounds(*mesh, lo, hi);
  } else {
    lo = volume->world_min();
    hi = volume->world_max();
  }
}

View Scene::view() const {
  glm::dvec3 lo, hi;
  domain(lo, hi);
  return make_view(camera, lo, hi, width, height);
}

void require_input(const Scene& scene, std::string_view method, bool renders_meshes) {
  if (renders_meshes && !scene.mesh)
    throw InputError(scene.file + ": method " + std::string(method) + " renders tetrahedral meshes, and the scene has a volume (give \"mesh\")");
  if (!renders_meshes && !scene.volume)
    throw InputError(scene.file + ": method " + std::string(method) + " renders volumes, and the scene has a mesh (give \"volume\")");
}

void require_support(const Scene& scene, std::string_view method, Supports supports) {
  const std::string m(method);
  if ((scene.mode == Mode::kLmip || scene.mode == Mode::kDmip) && !supports.local_mip)
    throw InputError(scene.file + ": mode: method " + m + " does not render " + std::string(to_string(scene.mode)) +
                     " (shearwarp and raycast do)");
  if (scene.clip && !supports.clip)
    throw InputError(scene.file + ": clip: method " + m + " does not clip (raycast, slice3d and gl-iso do)");
  if (scene.spherical && !supports.spherical)
    throw InputError(scene.file + ": volume.spherical: method " + m +
                     " does not render spherical domains (raycast and slice3d do)");
}

nlohmann::json default_scene_json(int size) {
  return {
      {"volume", {{"phantom", "marschner-lobb"}, {"size", size}}},
      {"transfer_function",
       {{"points",
         {{0.0, 0.0, 0.0, 0.0, 0.0},
          {0.3, 0.2, 0.4, 1.0, 0.0},
          {0.5, 1.0, 0.9, 0.5, 0.1},
          {0.7, 1.0, 0.4, 0.1, 0.3},
          {1.0, 1.0, 0.2, 0.1, 0.5}}}}},
      // Marschner–Lobb's wavy 0.5 sheet lies across z = 0: view it from the +z side, obliquely.
      {"camera", {{"azimuth", 30}, {"elevation", 20}}},
      {"image", {{"width", 512}, {"height", 512}}},
      {"method", {{"name", "raycast"}}},
  };
}

Scene parse_scene(const nlohmann::json& doc, const std::string& file, const std::filesystem::path& base) {
  Scene scene;
  scene.file = file;
  JsonReader root(doc, file, "");
  const bool has_volume = root.has("volume"), has_mesh = root.has("mesh");
  if (!has_volume && !has_mesh) throw InputError(file + ": volume: required (\"file\" or \"phantom\"), or mesh for an unstructured grid");
  if (has_volume && has_mesh) throw InputError(file + ": give one of volume and mesh, not both");
  if (has_volume) read_volume_section(scene, root.object("volume"), base);
  else read_mesh_section(scene, root.object("mesh"), base);

  auto tf = root.object("transfer_function");
  scene.transfer_function = read_transfer_function(tf);
  scene.reference_length = tf.number(
      "reference_length",
      scene.spherical ? spherical_reference_length(*scene.spherical, scene.volume->dims())
      : scene.volume  ? scene.volume->min_spacing() : mesh_reference_length(*scene.mesh),
      1e-12, 1e12);
  if (!(scene.reference_length > 0.0)) tf.fail("reference_length", "must be positive");
  tf.finish();

  const std::string mode = root.choice("mode", "dvr", {"dvr", "mip", "iso", "lmip", "dmip"});
  scene.mode = mode == "mip" ? Mode::kMip : mode == "iso" ? Mode::kIso : mode == "lmip" ? Mode::kLmip
             : mode == "dmip" ? Mode::kDmip : Mode::kDvr;
  auto lmip = root.object("lmip");
  scene.lmip.threshold = static_cast<float>(lmip.number("threshold", scene.lmip.threshold, 0.0, 1.0));
  lmip.finish();
  auto dmip = root.object("dmip");
  scene.dmip.front = static_cast<float>(dmip.number("front", scene.dmip.front, 0.0, 1.0));
  scene.dmip.back = static_cast<float>(dmip.number("back", scene.dmip.back, 0.0, 1.0));
  dmip.finish();
  if (root.has("clip")) scene.clip = read_clip(scene, root.object("clip"), base);
  auto iso = root.object("iso");
  scene.iso_value = static_cast<float>(iso.number("value", 0.5, 0.0, 1.0));
  scene.iso_color = glm::vec3(read_vector<3>(iso, "color", glm::dvec3(0.9), 0.0, 1.0));
  iso.finish();

  if (root.has("shading")) {
    auto sh = root.object("shading");
    sh.choice("model", "phong", {"phong"});
    scene.shading.enabled = true;
    scene.shading.ambient = static_cast<float>(sh.number("ambient", scene.shading.ambient, 0.0, 1.0));
    scene.shading.diffuse = static_cast<float>(sh.number("diffuse", scene.shading.diffuse, 0.0, 1.0));
    scene.shading.specular = static_cast<float>(sh.number("specular", scene.shading.specular, 0.0, 1.0));
    scene.shading.shininess = static_cast<float>(sh.number("shininess", scene.shading.shininess, 1.0, 1024.0));
    const auto light = read_vector<3>(sh, "light_direction", glm::dvec3(scene.shading.light_direction_view));
    if (glm::length(light) < 1e-9) sh.fail("light_direction", "must not be the zero vector");
    scene.shading.light_direction_view = glm::vec3(glm::normalize(light));
    sh.finish();
  }

  auto cam = root.object("camera");
  scene.camera.projection =
      cam.choice("projection", "orthographic", {"orthographic", "perspective"}) == "perspective"
          ? Projection::kPerspective : Projection::kOrthographic;
  scene.camera.azimuth_deg = cam.number("azimuth", 0.0, -3600.0, 3600.0);
  scene.camera.elevation_deg = cam.number("elevation", 0.0, -90.0, 90.0);
  scene.camera.roll_deg = cam.number("roll", 0.0, -3600.0, 3600.0);
  scene.camera.zoom = cam.number("zoom", 1.0, 1e-3, 1e3);
  scene.camera.fov_y_deg = cam.number("fov_y", 30.0, 1e-3, 179.0);
  if (cam.has("eye")) scene.camera.eye = read_vector<3>(cam, "eye", glm::dvec3(0.0));
  if (cam.has("target")) scene.camera.target = read_vector<3>(cam, "target", glm::dvec3(0.0));
  if (cam.has("up")) scene.camera.up = read_vector<3>(cam, "up", glm::dvec3(0.0, 1.0, 0.0));
  if ((scene.camera.target || scene.camera.up) && !scene.camera.eye)
    cam.fail(scene.camera.target ? "target" : "up", "needs camera.eye as well");
  cam.finish();

  auto img = root.object("image");
  scene.width = img.integer("width", 256, 1, 16384);
  scene.height = img.integer("height", 256, 1, 16384);
  scene.background = glm::vec4(read_vector<4>(img, "background", glm::dvec4(0.0), 0.0, 1.0));
  if (glm::any(glm::greaterThan(glm::vec3(scene.background), glm::vec3(scene.background.a))))
    img.fail("background", "is associated RGBA: r, g, b must not exceed a");
  img.finish();

  const auto& method = root.raw("method");
  if (!method.is_null()) {
    JsonReader m(method, file, "method");  // checks it is an object
    scene.method_name = m.string("name", "raycast");
    scene.method_options = method;
    scene.method_options.erase("name");
  }
  root.finish();
  // A view that cannot be placed is a scene error too; find it now, not at render time.
  (void)scene.view();
  return scene;
}

nlohmann::json read_scene_json(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path.string() + ": cannot open the scene file");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/true, /*ignore_comments=*/true);
  } catch (const nlohmann::json::exception& e) {
    // parse_error, and out_of_range for a number no double holds (e.g. 2e400): found by fuzzing.
    throw InputError(path.string() + ": not valid JSON: " + e.what());
  }
  return doc;
}

Scene load_scene(const std::filesystem::path& path, const std::vector<std::string>& overrides) {
  nlohmann::json doc = read_scene_json(path);
  for (const auto& o : overrides) apply_override(doc, o);
  return parse_scene(doc, path.string(), path.parent_path());
}

}  // namespace hvr
