// Hard cases 7-9 of shared/HARD-CASES.md: special view directions (exact axes, 45 degrees, the
// axis switch, grazing elevation), non-cubic voxel spacing, and bricking seams. World space.
#include <algorithm>
#include <cmath>
#include <limits>

#include "app/stress_cases_1_9.h"
#include "core/errors.h"
#include "gl/bricks.h"

namespace hvr::app::stress::c19 {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;

Image reference_render(const Scene& scene, const nlohmann::json& options, const Context& context, const std::string& what) {
  std::string why;
  std::optional<Image> out = try_render(scene, "raycast", options, context, why);
  if (!out) throw InvariantError(what + ": the reference ray caster refused the scene: " + why);
  return std::move(*out);
}

// Case 7: views exactly along +x and -x, exactly 45 degrees, 45 -/+ 1e-6 rad, +x + 1e-6 rad and
// 89.9 degrees of elevation. A zero direction component must not make 0 * inf = NaN; a ray in a
// cell face must not flicker; the principal axis of 2D stacks and shear-warp changes at 45
// degrees, and the image must not jump there. Scenes: the Gaussian blob (DVR) and the
// Marschner-Lobb 0.5 iso-surface, shaded. Reference: none needed: the measure is the same
// method's image at neighbouring angles. Gates (HARD-CASES #7): 0 NaN in every view; raycast and
// 3D slicing (slice3d, gl-iso) max <= 1 LSB between theta and theta + 1e-6 rad (theta = 90 and
// 45); 2D slicing and shear-warp: RMSE <= 3 LSB between 45 - 1e-6 and 45 + 1e-6 (the switch);
// the other pairs of those and the other methods' pairs reported.
std::vector<Row> special_views(const Context& context) {
  const int image = context.quick ? 64 : 192;
  const double eps = 1e-6 * kDegPerRad;
  struct ViewSpec {
    std::string name;
    double azimuth, elevation;
  };
  const std::vector<ViewSpec> views = {{"+x", 90, 0},           {"+x+1e-6", 90 + eps, 0}, {"-x", -90, 0},
                                       {"45", 45, 0},           {"45-1e-6", 45 - eps, 0}, {"45+1e-6", 45 + eps, 0},
                                       {"elevation 89.9", 0, 89.9}};
  const std::vector<std::string> neighbour_gated = {"raycast", "slice3d", "gl-iso"};
  const std::vector<std::string> switch_gated = {"slice2d", "shearwarp"};
  std::vector<Row> rows;
  struct Target {
    std::string name;
    Scene scene;
  };
  const int size = context.quick ? 33 : 41;
  const std::vector<Target> targets = {
      {"blob", scene_from({{"volume", {{"phantom", "blob"}, {"size", size}}},
                           {"transfer_function", {{"points", {{0, 0, 0, 0, 0}, {0.2, 0.2, 0.5, 1, 0.02}, {0.6, 1, 0.8, 0.4, 0.1}, {1, 1, 1, 1, 0.3}}}}},
                           {"image", {{"width", image}, {"height", image}}}},
                          "case 7 blob")},
      {"marschner-lobb iso", scene_from({{"volume", {{"phantom", "marschner-lobb"}, {"size", 41}}},
                                         {"mode", "iso"},
                                         {"iso", {{"value", 0.5}}},
                                         {"shading", {{"model", "phong"}}},
                                         {"image", {{"width", image}, {"height", image}}}},
                                        "case 7 marschner-lobb")}};
  for (const Target& t : targets) {
    for (const std::string& method : volume_methods()) {
      std::vector<Image> images;
      Scene s = t.scene;
      bool refused = false;
      for (const ViewSpec& v : views) {
        s.camera.azimuth_deg = v.azimuth;
        s.camera.elevation_deg = v.elevation;
        const auto out = render_or_refuse(rows, s, method, nlohmann::json::object(), t.name, context);
        if (!out) {
          refused = true;
          break;
        }
        rows.push_back(at_most(method, t.name + " view " + v.name, "nan_pixels", static_cast<double>(out->non_finite_count()), 0.0));
        images.push_back(*out);
      }
      if (refused) continue;
      const bool gated_neighbours = std::find(neighbour_gated.begin(), neighbour_gated.end(), method) != neighbour_gated.end();
      const bool gated_switch = std::find(switch_gated.begin(), switch_gated.end(), method) != switch_gated.end();
      const auto pair = [&](std::size_t a, std::size_t b, bool gate_max, bool gate_rmse) {
        const ImageError e = compare_images(images[b], images[a]);
        const std::string setting = t.name + " " + views[a].name + " vs " + views[b].name;
        rows.push_back(gate_max ? at_most(method, setting, "max_lsb", e.max_abs_lsb, 1.0) : report(method, setting, "max_lsb", e.max_abs_lsb));
        rows.push_back(gate_rmse ? at_most(method, setting, "rmse_lsb", e.rmse_lsb, 3.0) : report(method, setting, "rmse_lsb", e.rmse_lsb));
      };
      pair(0, 1, gated_neighbours, false);  // +x vs +x + 1e-6
      pair(3, 5, gated_neighbours, false);  // 45 vs 45 + 1e-6
      pair(4, 5, false, gated_switch);      // across the axis switch
    }
  }
  return rows;
}

// Trilinear interpolation of per-voxel vectors at index-space p (inside the grid).
glm::dvec3 interpolate_vectors(const std::vector<glm::vec3>& g, glm::ivec3 dims, const glm::dvec3& p) {
  const glm::ivec3 base = glm::clamp(glm::ivec3(glm::floor(p)), glm::ivec3(0), dims - 2);
  const glm::dvec3 f = p - glm::dvec3(base);
  glm::dvec3 out(0.0);
  for (int c = 0; c < 8; ++c) {
    const glm::ivec3 o(c & 1, (c >> 1) & 1, (c >> 2) & 1);
    const glm::ivec3 q = base + o;
    const double w = (o.x ? f.x : 1 - f.x) * (o.y ? f.y : 1 - f.y) * (o.z ? f.z : 1 - f.z);
    out += w * glm::dvec3(g[(static_cast<std::size_t>(q.z) * dims.y + q.y) * dims.x + q.x]);
  }
  return out;
}

// Case 8: 64x64x22 voxels with spacing (1, 1, 3) against 64^3 with spacing 1 over the same
// domain [0, 63]^3 (quick: 34x34x12 and 34^3). Fields: a ramp along z (the coarse axis;
// trilinear interpolation reproduces it on either grid) and the distance from the centre (a
// shell transfer function; iso-surface at radius 20). Step lengths and opacity correction must be
// in world units, gradients divided by the spacing, and 2D stacks differ in count per axis.
// References: the ramp analytic (linear_segment: s is linear along every ray); the shell raycast
// at step 0.05 on the same anisotropic grid. Gates (HARD-CASES #8): DVR Tight; the anisotropic
// render within RMSE 3 LSB of the isotropic one (DVR and shaded iso); mean normal error <= 3
// degrees for core's central-difference gradients (core/volume.h), which the ray casters and
// slicers interpolate. No method returns its normals, so per method the error of n . v recovered
// from diffuse-only shading is reported: a lower bound of its normal error.
std::vector<Row> anisotropic(const Context& context) {
  const int nxy = context.quick ? 34 : 64, nz = (nxy - 1) / 3 + 1, image = context.quick ? 64 : 192;
  const double extent = nxy - 1, window_hi = 56.0 * extent / 63.0, radius = 20.0 * extent / 63.0;
  const glm::dvec3 centre(0.5 * extent);
  enum class Field { kRamp, kShell };
  std::vector<Row> rows;
  const auto make = [&](Field field, bool aniso) {
    const glm::ivec3 dims(nxy, nxy, aniso ? nz : nxy);
    const glm::dvec3 spacing(1.0, 1.0, aniso ? 3.0 : 1.0);
    Volume v(dims, ScalarType::kFloat32, spacing);
    for (int k = 0; k < dims.z; ++k)
      for (int j = 0; j < dims.y; ++j)
        for (int i = 0; i < dims.x; ++i) {
          const glm::dvec3 p = glm::dvec3(i, j, k) * spacing;
          v.set_value(v.index(i, j, k), field == Field::kShell ? glm::length(p - centre) : p.z);
        }
    Scene s = volume_scene(std::move(v), field == Field::kShell ? "case 8 shell" : "case 8 ramp", image);
    s.window = {0.0, field == Field::kShell ? window_hi : extent};
    s.camera.azimuth_deg = 30.0;
    s.camera.elevation_deg = 20.0;
    const double r = radius / window_hi;
    s.transfer_function = field == Field::kShell
                              ? TransferFunction({{0.0, {1, 1, 1, 0}}, {r - 0.1, {0.3, 0.6, 1, 0}}, {r, {1, 0.8, 0.4, 0.12}}, {r + 0.1, {1, 0.3, 0.2, 0}}})
                              : TransferFunction({{0.0, {0.2, 0.4, 1, 0.0}}, {0.5, {1, 0.8, 0.3, 0.01}}, {1.0, {1, 0.2, 0.2, 0.02}}});
    s.iso_value = static_cast<float>(r);
    return s;
  };

  for (const Field field : {Field::kRamp, Field::kShell}) {
    const Scene aniso = make(field, true), iso_grid = make(field, false);
    const std::string name = field == Field::kShell ? "shell" : "ramp";
    Image reference;
    if (field == Field::kShell) {
      reference = reference_render(aniso, {{"step", 0.05}}, context, "case 8");
    } else {
      glm::dvec3 lo, hi;
      aniso.domain(lo, hi);
      reference = per_ray_image(aniso, [&](const Ray& ray) {
        const auto span = clip_box(ray, lo, hi);
        if (!span) return glm::dvec4(0.0);
        const double z0 = ray.origin.z + span->first * ray.direction.z, z1 = ray.origin.z + span->second * ray.direction.z;
        return linear_segment(aniso.transfer_function, aniso.reference_length, z0 / extent, z1 / extent,
                              span->second - span->first);
      });
    }
    const std::vector<char> edge = silhouette(covered(reference, 0.5f / 255.0f), image, image);
    for (const std::string& method : volume_methods()) {
      const auto a = render_or_refuse(rows, aniso, method, nlohmann::json::object(), name + " dvr", context);
      if (!a) continue;
      add_tight_rows(rows, method, name + " dvr", masked_error(*a, reference, edge));
      const auto b = render_or_refuse(rows, iso_grid, method, nlohmann::json::object(), name + " dvr isotropic", context);
      if (!b) continue;
      rows.push_back(at_most(method, name + " dvr", "aniso_vs_iso_rmse_lsb", compare_images(*a, *b).rmse_lsb, 3.0));
    }
  }

  // Normals: the shared central-difference gradients on the anisotropic grid, at 2000 points of
  // the sphere of radius 20 spread by the golden angle.
  const Scene shell = make(Field::kShell, true);
  {
    const Volume& v = *shell.volume;
    const std::vector<glm::vec3> g = central_difference_gradients(normalised_samples(v, shell.window), v.dims(), v.spacing());
    double sum = 0.0, worst = 0.0;
    const int points = 2000;
    for (int i = 0; i < points; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / points, phi = i * kPi * (3.0 - std::sqrt(5.0));
      const glm::dvec3 u(std::sqrt(1 - z * z) * std::cos(phi), std::sqrt(1 - z * z) * std::sin(phi), z);
      const glm::dvec3 grad = interpolate_vectors(g, v.dims(), (centre + radius * u) / v.spacing());
      const double angle = std::acos(std::clamp(glm::dot(glm::normalize(grad), u), -1.0, 1.0)) * kDegPerRad;
      sum += angle;
      worst = std::max(worst, angle);
    }
    rows.push_back(at_most("core", "central differences spacing (1,1,3)", "mean_normal_error_deg", sum / points, 3.0));
    rows.push_back(report("core", "central differences spacing (1,1,3)", "max_normal_error_deg", worst));
  }

  // Shaded iso-surface: anisotropic against isotropic, and n . v from diffuse-only shading.
  Scene iso_a = shell, iso_i = make(Field::kShell, false);
  for (Scene* s : {&iso_a, &iso_i}) {
    s->mode = Mode::kIso;
    s->shading.enabled = true;
  }
  Scene diffuse = iso_a;
  diffuse.shading.ambient = 0.0f;
  diffuse.shading.diffuse = 1.0f;
  diffuse.shading.specular = 0.0f;
  const View view = diffuse.view();
  // The analytic sphere's n . v at each pixel's first hit, or -1 where the ray misses it.
  std::vector<double> true_nv(static_cast<std::size_t>(image) * image, -1.0);
  for (int y = 0; y < image; ++y)
    for (int x = 0; x < image; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      const glm::dvec3 oc = ray.origin - centre;
      const double b = glm::dot(oc, ray.direction), disc = b * b - (glm::dot(oc, oc) - radius * radius);
      if (disc <= 0.0) continue;
      const glm::dvec3 p = ray.origin + (-b - std::sqrt(disc)) * ray.direction;
      true_nv[static_cast<std::size_t>(y) * image + x] = -glm::dot(glm::normalize(p - centre), ray.direction);
    }
  std::vector<char> sphere_cover(true_nv.size());
  for (std::size_t i = 0; i < true_nv.size(); ++i) sphere_cover[i] = true_nv[i] >= 0.0;
  const std::vector<char> sphere_edge = silhouette(sphere_cover, image, image);
  for (const std::string& method : volume_methods()) {
    const auto a = render_or_refuse(rows, iso_a, method, nlohmann::json::object(), "shell iso", context);
    if (!a) continue;
    const auto b = render_or_refuse(rows, iso_i, method, nlohmann::json::object(), "shell iso isotropic", context);
    if (!b) continue;
    rows.push_back(at_most(method, "shell iso", "aniso_vs_iso_rmse_lsb", compare_images(*a, *b).rmse_lsb, 3.0));
    const auto d = render_or_refuse(rows, diffuse, method, nlohmann::json::object(), "shell iso diffuse", context);
    if (!d) continue;
    double sum = 0.0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < true_nv.size(); ++i) {
      if (!sphere_cover[i] || sphere_edge[i] || !(d->pixels()[i].a >= 0.5f)) continue;
      const double nv = std::clamp(static_cast<double>(d->pixels()[i].g) / static_cast<double>(diffuse.iso_color.g), 0.0, 1.0);
      sum += std::abs(std::acos(nv) - std::acos(std::min(true_nv[i], 1.0))) * kDegPerRad;
      ++n;
    }
    rows.push_back(report(method, "shell iso diffuse", "view_angle_error_mean_deg", n ? sum / static_cast<double>(n) : 0.0));
  }
  return rows;
}

// A field with structure at several scales over the whole box: Marschner-Lobb stretched to it.
Volume structured_volume(glm::ivec3 dims) {
  Volume v(dims, ScalarType::kFloat32);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) {
        const glm::dvec3 p = 2.0 * glm::dvec3(i, j, k) / glm::dvec3(dims - 1) - 1.0;
        v.set_value(v.index(i, j, k), phantoms::marschner_lobb(p));
      }
  return v;
}

// Case 9: a volume above the texture limit. 100x90x70 (quick 70x60x50), max_texture_size 32, for
// every method with that option (slice2d, slice3d, gl-iso): 4x3x3 bricks sharing their boundary
// planes. Float accumulation (rgba32f) where the method has a precision option. Measures: the
// bricked image against the same method unbricked, at (30, 20) and along -z; and along -z, where
// the brick planes x = const and y = const project to lines, the mean error against the reference
// on pixels within one pixel of those lines against the mean elsewhere (the unbricked ratio is
// reported as the control). References: raycast step 0.05 (DVR), raycast exact (iso). Gates
// (HARD-CASES #9): DVR max <= 1 LSB, shaded (DVR or iso) max <= 2 LSB; seam mean <= 1.5x elsewhere.
std::vector<Row> bricking(const Context& context) {
  const glm::ivec3 dims = context.quick ? glm::ivec3(70, 60, 50) : glm::ivec3(100, 90, 70);
  const int image = context.quick ? 96 : 256, limit = 32;
  std::vector<Row> rows;
  Scene base = volume_scene(structured_volume(dims), "case 9", image);
  base.window = {0.0, 1.0};
  base.transfer_function = TransferFunction(
      {{0.0, {0, 0, 0, 0}}, {0.3, {0.2, 0.5, 1, 0.02}}, {0.5, {1, 0.9, 0.5, 0.1}}, {1.0, {1, 0.2, 0.1, 0.3}}});

  // Brick planes parallel to z, in world x and y.
  const gl::BrickGrid grid = gl::make_brick_grid(dims, limit, "case 9");
  std::vector<double> planes_x, planes_y;
  for (int bx = 0; bx + 1 < grid.counts.x; ++bx) planes_x.push_back(grid.extents[grid.index(bx, 0, 0)].hi.x);
  for (int by = 0; by + 1 < grid.counts.y; ++by) planes_y.push_back(grid.extents[grid.index(0, by, 0)].hi.y);

  struct Variant {
    std::string name;
    Mode mode;
    bool shaded;
  };
  const std::vector<Variant> variants = {{"dvr", Mode::kDvr, false}, {"shaded dvr", Mode::kDvr, true}, {"shaded iso", Mode::kIso, true}};
  struct ViewSpec {
    std::string name;
    double azimuth, elevation;
  };
  const std::vector<ViewSpec> views = {{"view (30,20)", 30, 20}, {"view -z", 0, 0}};
  for (const Variant& variant : variants) {
    Scene s = base;
    s.mode = variant.mode;
    s.shading.enabled = variant.shaded;
    s.iso_value = 0.5f;
    for (const ViewSpec& v : views) {
      s.camera.azimuth_deg = v.azimuth;
      s.camera.elevation_deg = v.elevation;
      const bool axis_view = v.elevation == 0.0 && v.azimuth == 0.0;
      Image reference;
      std::vector<char> seam, other;
      if (axis_view) {
        reference = reference_render(s, variant.mode == Mode::kIso ? nlohmann::json::object() : nlohmann::json{{"step", 0.05}},
                                     context, "case 9");
        const std::vector<char> cover = covered(reference, 0.5f / 255.0f);
        const std::vector<char> edge = silhouette(cover, image, image);
        const View view = s.view();
        const double pixel = glm::length(view.pixel_ray(1.5, 0.5).origin - view.pixel_ray(0.5, 0.5).origin);
        seam.assign(cover.size(), 0);
        other.assign(cover.size(), 0);
        for (int y = 0; y < image; ++y)
          for (int x = 0; x < image; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * image + x;
            if (!cover[i] || edge[i]) continue;
            const glm::dvec3 o = view.pixel_ray(x + 0.5, y + 0.5).origin;
            bool near = false;
            for (const double px : planes_x) near = near || std::abs(o.x - px) <= pixel;
            for (const double py : planes_y) near = near || std::abs(o.y - py) <= pixel;
            (near ? seam : other)[i] = 1;
          }
      }
      const auto mean_error = [](const Image& a, const Image& r, const std::vector<char>& mask) {
        double sum = 0.0;
        std::size_t n = 0;
        for (std::size_t i = 0; i < mask.size(); ++i) {
          if (!mask[i]) continue;
          for (int c = 0; c < 4; ++c) sum += std::abs(static_cast<double>(a.pixels()[i][c]) - r.pixels()[i][c]) * 255.0;
          n += 4;
        }
        return n ? sum / static_cast<double>(n) : 0.0;
      };
      const auto seam_ratio = [&](const Image& a) {
        const double on = mean_error(a, reference, seam), off = mean_error(a, reference, other);
        return on == 0.0 ? 0.0 : off > 0.0 ? on / off : std::numeric_limits<double>::infinity();
      };
      for (const std::string& method : volume_methods()) {
        if (method_help(method).find("max_texture_size") == std::string::npos) continue;
        nlohmann::json options = nlohmann::json::object();
        if (method_help(method).find("rgba32f") != std::string::npos) options["precision"] = "rgba32f";
        const std::string setting = variant.name + " " + v.name;
        const auto whole = render_or_refuse(rows, s, method, options, setting, context);
        if (!whole) continue;
        nlohmann::json bricked_options = options;
        bricked_options["max_texture_size"] = limit;
        const auto bricked = render_or_refuse(rows, s, method, bricked_options, setting + " bricked", context);
        if (!bricked) continue;
        rows.push_back(at_most(method, setting, "nan_pixels", static_cast<double>(bricked->non_finite_count()), 0.0));
        rows.push_back(at_most(method, setting, "bricked_vs_unbricked_max_lsb", compare_images(*bricked, *whole).max_abs_lsb,
                               variant.shaded ? 2.0 : 1.0));
        if (axis_view) {
          rows.push_back(at_most(method, setting, "seam_vs_elsewhere_mean_error_ratio", seam_ratio(*bricked), 1.5));
          rows.push_back(report(method, setting, "unbricked_seam_vs_elsewhere_ratio", seam_ratio(*whole)));
        }
      }
    }
  }
  return rows;
}

}  // namespace

std::vector<Row> case7_special_views(const Context& context) { return special_views(context); }
std::vector<Row> case8_anisotropic(const Context& context) { return anisotropic(context); }
std::vector<Row> case9_bricking(const Context& context) { return bricking(context); }

}  // namespace hvr::app::stress::c19
