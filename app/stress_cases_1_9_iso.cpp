// Hard cases 4-6 of shared/HARD-CASES.md: iso-surfaces against the domain boundary, iso-values
// equal to voxel values with flat (zero-gradient) regions, and one-voxel-thin features. World
// space; coverage is decided per pixel-centre ray, as every method decides it.
#include <algorithm>
#include <cmath>

#include "app/stress_cases_1_9.h"
#include "core/errors.h"

namespace hvr::app::stress::c19 {

namespace {

constexpr float kCoverageAlpha = 0.5f;  // iso pixels are opaque (alpha 1) or background

// Pixels whose centre ray meets the domain box.
std::vector<char> in_domain(const Scene& scene) {
  glm::dvec3 lo, hi;
  scene.domain(lo, hi);
  return covered(per_ray_image(scene, [&](const Ray& ray) { return clip_box(ray, lo, hi) ? glm::dvec4(1.0) : glm::dvec4(0.0); }),
                 0.5f);
}

// Pixels whose coverage differs from the reference's, as a percentage of the pixels whose ray
// meets the domain (the pixels where a surface could be; docs/stress.md says why not of the
// covered pixels).
double mismatch_percent(const std::vector<char>& actual, const std::vector<char>& reference,
                        const std::vector<char>& domain) {
  std::size_t differ = 0;
  for (std::size_t i = 0; i < actual.size(); ++i) differ += actual[i] != reference[i];
  const std::size_t base = std::max<std::size_t>(count(domain), 1);
  return 100.0 * static_cast<double>(differ) / static_cast<double>(base);
}

// Pixels whose centre ray misses the domain box and is not within one pixel of one that meets it:
// nothing may be drawn there (no skirts, no clamp-to-edge halo).
std::vector<char> outside_domain(const std::vector<char>& domain, int width, int height) {
  const std::vector<char> ring = silhouette(domain, width, height);
  std::vector<char> out(domain.size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = !domain[i] && !ring[i];
  return out;
}

std::size_t drawn_outside(const Image& image, const std::vector<char>& outside, const glm::vec4& background) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < outside.size(); ++i) n += outside[i] && image.pixels()[i] != background;
  return n;
}

// The iso methods' settings: each default, plus gl-iso's other ways of finding rays that start
// inside (boundary faces, the reference's rule) and its gradientless shading where it matters.
std::vector<std::pair<std::string, nlohmann::json>> iso_runs(bool shading_variants) {
  std::vector<std::pair<std::string, nlohmann::json>> runs;
  for (const std::string& m : volume_methods()) {
    runs.push_back({m, nlohmann::json::object()});
    if (m == "gl-iso") {
      runs.push_back({m, {{"boundary", "faces"}}});
      if (shading_variants) runs.push_back({m, {{"shading", "gradientless"}}});
    }
  }
  return runs;
}

std::string options_label(const nlohmann::json& options) {
  std::string out;
  for (auto it = options.begin(); it != options.end(); ++it)
    out += " " + it.key() + " " + (it->is_string() ? it->get<std::string>() : it->dump());
  return out;
}

// Case 4: iso-surfaces that meet the volume's boundary. (a) A sphere of radius 0.6 centred on the
// corner (1, -1, 1) of the [-1, 1]^3 domain, a corner on the silhouette from the camera
// (30, 20), so some rays enter and leave the box inside the ball: by the documented convention
// (docs/optical-model.md, "the domain's boundary is not a surface") they show nothing, where a
// cap would cover them. The camera aims at the corner with zoom 2, so the ball and the empty
// space beyond the corner fill the image. Reference: analytic, the ray's clipped segment
// crosses the sphere.
// (b) Marschner-Lobb 41^3 at 0.5 seen from below (elevation -30): the surface is open at z = -1.
// Reference: the trilinear interpolant's exact crossings (raycast), not the analytic function:
// the two coverages differ by 2% of the domain's pixels at 41^3 (reported below), which is
// reconstruction, not boundary handling (docs/stress.md). Gates (HARD-CASES #4): coverage
// mismatch <= 0.5% of the domain's pixels; zero non-background pixels outside the projected
// domain (one pixel from its outline or more).
std::vector<Row> iso_boundary(const Context& context) {
  const int image = context.quick ? 128 : 256;
  std::vector<Row> rows;

  struct Target {
    std::string name;
    Scene scene;
    Image reference;
  };
  std::vector<Target> targets;
  {
    const int n = context.quick ? 32 : 48;
    const double spacing = 2.0 / (n - 1), radius = 0.6, scale = 2.0 * std::sqrt(3.0);
    const glm::dvec3 corner(1.0, -1.0, 1.0);
    Volume v(glm::ivec3(n), ScalarType::kFloat32, glm::dvec3(spacing), glm::dvec3(-1.0));
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i)
          v.set_value(v.index(i, j, k), 1.0 - glm::length(glm::dvec3(-1.0) + spacing * glm::dvec3(i, j, k) - corner) / scale);
    Scene s = volume_scene(std::move(v), "case 4 corner sphere", image);
    s.window = {0.0, 1.0};
    s.mode = Mode::kIso;
    s.iso_value = static_cast<float>(1.0 - radius / scale);
    s.camera.azimuth_deg = 30.0;
    s.camera.elevation_deg = 20.0;
    s.camera.target = corner;
    s.camera.zoom = 2.0;
    glm::dvec3 lo, hi;
    s.domain(lo, hi);
    Image ref = per_ray_image(s, [&](const Ray& ray) {
      const auto span = clip_box(ray, lo, hi);
      if (!span) return glm::dvec4(0.0);
      // |o + t d - c|^2 = R^2: covered when a root lies strictly inside the clipped segment.
      const glm::dvec3 oc = ray.origin - corner;
      const double b = glm::dot(oc, ray.direction), q = glm::dot(oc, oc) - radius * radius, disc = b * b - q;
      if (disc <= 0.0) return glm::dvec4(0.0);
      const double r0 = -b - std::sqrt(disc), r1 = -b + std::sqrt(disc);
      const bool hit = (r0 > span->first && r0 < span->second) || (r1 > span->first && r1 < span->second);
      return hit ? glm::dvec4(1.0) : glm::dvec4(0.0);
    });
    targets.push_back({"corner sphere", std::move(s), std::move(ref)});
  }
  {
    Scene s = scene_from({{"volume", {{"phantom", "marschner-lobb"}, {"size", 41}}},
                          {"mode", "iso"},
                          {"iso", {{"value", 0.5}}},
                          {"camera", {{"azimuth", 30}, {"elevation", -30}}},
                          {"image", {{"width", image}, {"height", image}}}},
                         "case 4 marschner-lobb");
    std::string why;
    std::optional<Image> ref = try_render(s, "raycast", nlohmann::json::object(), context, why);
    if (!ref) throw InvariantError("case 4: the reference ray caster refused Marschner-Lobb: " + why);
    // How far the trilinear surface's coverage is from the analytic function's: the analytic
    // crossings of rho = 0.5 along each clipped ray, sampled every 0.004 (the radial wavelength
    // is >= 0.106), against the reference's.
    glm::dvec3 lo, hi;
    s.domain(lo, hi);
    const Image analytic = per_ray_image(s, [&](const Ray& ray) {
      const auto span = clip_box(ray, lo, hi);
      if (!span) return glm::dvec4(0.0);
      const auto inside = [&](double t) { return phantoms::marschner_lobb(ray.origin + t * ray.direction) >= 0.5; };
      const bool first = inside(span->first);
      const int steps = static_cast<int>(std::ceil((span->second - span->first) / 0.004));
      for (int i = 1; i <= steps; ++i)
        if (inside(span->first + (span->second - span->first) * i / steps) != first) return glm::dvec4(1.0);
      return glm::dvec4(0.0);
    });
    rows.push_back(report("-", "marschner-lobb", "trilinear_vs_analytic_coverage_mismatch_%",
                          mismatch_percent(covered(*ref, kCoverageAlpha), covered(analytic, kCoverageAlpha), in_domain(s))));
    targets.push_back({"marschner-lobb", std::move(s), std::move(*ref)});
  }

  for (const Target& t : targets) {
    const std::vector<char> ref_cover = covered(t.reference, kCoverageAlpha);
    const std::vector<char> domain = in_domain(t.scene);
    const std::vector<char> outside = outside_domain(domain, image, image);
    std::vector<std::string> refused;
    for (const auto& [method, options] : iso_runs(false)) {
      if (std::find(refused.begin(), refused.end(), method) != refused.end()) continue;
      const std::string setting = t.name + options_label(options);
      const auto out = render_or_refuse(rows, t.scene, method, options, setting, context);
      if (!out) {
        refused.push_back(method);
        continue;
      }
      rows.push_back(at_most(method, setting, "nan_pixels", static_cast<double>(out->non_finite_count()), 0.0));
      rows.push_back(at_most(method, setting, "coverage_mismatch_%",
                             mismatch_percent(covered(*out, kCoverageAlpha), ref_cover, domain), 0.5));
      rows.push_back(at_most(method, setting, "pixels_outside_domain",
                             static_cast<double>(drawn_outside(*out, outside, t.scene.background)), 0.0));
    }
  }
  return rows;
}

// Case 5: an 8-bit volume of plateaus with step edges: 0 around, 128 over a prism through the
// whole depth, 255 over a smaller prism inside it (window [0, 255]).
// (a) Iso-values 128 (equal to the plateau: "inside" is s >= iso, so the plateau is inside and
// the surface is exactly its boundary voxel plane) and 127.5 (the surface 1/256 voxel outside
// that plane), Phong-shaded, camera (30, 20). Reference: analytic. The inside is the closed box
// P of the plateau's voxel centres (between 128 and 0 the interpolant is below 128 off the plane;
// between 128 and 255 it is at least 128), so a ray shows a surface exactly when its clipped
// segment has points both in P and outside it (at 127.5 the surface lies 1/256 voxel outside P's
// faces, far below a pixel, so P serves for both). Not raycast: at iso 128 its cubic roots in the
// cells of equal corners find spurious crossings (docs/stress.md). Gates: 0 NaN; coverage
// mismatch <= 0.1% of the domain's pixels.
// (b) The same volume in shaded DVR, seen exactly along -z: rays whose 4x4 column
// neighbourhood is all 128 see a zero gradient everywhere, so the documented fallback (the
// normal toward the viewer, docs/optical-model.md) decides their colour exactly: a homogeneous
// chord of the colour min(1, rgb (ambient + diffuse) + specular). Reference: the same method,
// unshaded, with that colour in the transfer function, which isolates the fallback from the
// method's integration error (that error against the closed form is reported). Float
// accumulation where a method has a precision option. Gate: max <= 1 LSB over those pixels
// (the Exact class; 1 LSB is the floor of §2.2).
std::vector<Row> plateaus(const Context& context) {
  const int n = context.quick ? 24 : 40, image = context.quick ? 64 : 128;
  Volume v(glm::ivec3(n), ScalarType::kUint8);
  const int plateau_x = n * 55 / 100, plateau_y = n * 65 / 100, top_x = n / 4, top_y = n * 3 / 10;
  const auto value_at = [&](int i, int j) { return i < top_x && j < top_y ? 255 : i < plateau_x && j < plateau_y ? 128 : 0; };
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) v.set_value(v.index(i, j, k), value_at(i, j));
  Scene base = volume_scene(std::move(v), "case 5 plateaus", image);
  base.window = {0.0, 255.0};
  base.shading.enabled = true;
  std::vector<Row> rows;

  // (a) iso 128 and 127.5.
  for (const double raw : {128.0, 127.5}) {
    Scene s = base;
    s.mode = Mode::kIso;
    s.iso_value = static_cast<float>(raw / 255.0);
    s.camera.azimuth_deg = 30.0;
    s.camera.elevation_deg = 20.0;
    const std::string name = "iso " + key_number(raw);
    glm::dvec3 lo, hi;
    s.domain(lo, hi);
    const glm::dvec3 p_hi(plateau_x - 1, plateau_y - 1, n - 1);
    const Image analytic = per_ray_image(s, [&](const Ray& ray) {
      const auto span = clip_box(ray, lo, hi);
      const auto in_p = clip_box(ray, lo, p_hi);
      if (!span || !in_p) return glm::dvec4(0.0);
      const bool all_inside = in_p->first <= span->first && in_p->second >= span->second;
      return all_inside ? glm::dvec4(0.0) : glm::dvec4(1.0);
    });
    const std::vector<char> ref_cover = covered(analytic, kCoverageAlpha);
    const std::vector<char> domain = in_domain(s);
    std::string why;
    const std::optional<Image> shading_ref = try_render(s, "raycast", nlohmann::json::object(), context, why);
    if (!shading_ref) throw InvariantError("case 5: the reference ray caster refused the plateaus: " + why);
    const std::vector<char> edge = silhouette(covered(*shading_ref, kCoverageAlpha), image, image);
    std::vector<std::string> refused;
    for (const auto& [method, options] : iso_runs(true)) {
      if (std::find(refused.begin(), refused.end(), method) != refused.end()) continue;
      const std::string setting = name + options_label(options);
      const auto out = render_or_refuse(rows, s, method, options, setting, context);
      if (!out) {
        refused.push_back(method);
        continue;
      }
      rows.push_back(at_most(method, setting, "nan_pixels", static_cast<double>(out->non_finite_count()), 0.0));
      rows.push_back(at_most(method, setting, "coverage_mismatch_%",
                             mismatch_percent(covered(*out, kCoverageAlpha), ref_cover, domain), 0.1));
      if (method != "raycast")
        rows.push_back(report(method, setting, "shading_rmse_lsb_vs_raycast", masked_error(*out, *shading_ref, edge).rmse_lsb));
    }
  }

  // (b) shaded DVR, flat columns.
  Scene s = base;
  s.camera.azimuth_deg = 0.0;
  s.camera.elevation_deg = 0.0;
  const glm::dvec3 rgb(0.6, 0.5, 0.4);
  const double a = 0.05;
  s.transfer_function = TransferFunction({{0.0, {0, 0, 0, 0}},
                                          {0.3, {rgb.r, rgb.g, rgb.b, 0.0}},
                                          {0.4, {rgb.r, rgb.g, rgb.b, a}},
                                          {0.6, {rgb.r, rgb.g, rgb.b, a}},
                                          {1.0, {0.3, 0.6, 0.9, 0.2}}});
  const Shading& sh = s.shading;
  const glm::dvec3 lit = glm::min(glm::dvec3(1.0), rgb * double(sh.ambient + sh.diffuse) + glm::dvec3(sh.specular));
  const TransferFunction lit_tf({{0.0, {lit.r, lit.g, lit.b, a}}});
  Scene unshaded = s;
  unshaded.shading.enabled = false;
  unshaded.transfer_function = TransferFunction({{0.0, {0, 0, 0, 0}},
                                                 {0.3, {lit.r, lit.g, lit.b, 0.0}},
                                                 {0.4, {lit.r, lit.g, lit.b, a}},
                                                 {0.6, {lit.r, lit.g, lit.b, a}},
                                                 {1.0, {0.3, 0.6, 0.9, 0.2}}});
  glm::dvec3 lo, hi;
  s.domain(lo, hi);
  const View view = s.view();
  std::vector<char> flat(static_cast<std::size_t>(image) * image, 0);
  const Image expected = per_ray_image(s, [&](const Ray& ray) {
    const auto span = clip_box(ray, lo, hi);
    return span ? linear_segment(lit_tf, s.reference_length, 0.0, 0.0, span->second - span->first) : glm::dvec4(0.0);
  });
  for (int y = 0; y < image; ++y)
    for (int x = 0; x < image; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      if (!clip_box(ray, lo, hi)) continue;
      // Trilinear weights reach columns floor(p) and floor(p) + 1; their central differences one
      // more each side.
      const int i0 = static_cast<int>(std::floor(ray.origin.x)), j0 = static_cast<int>(std::floor(ray.origin.y));
      bool all = true;
      for (int j = j0 - 1; j <= j0 + 2 && all; ++j)
        for (int i = i0 - 1; i <= i0 + 2 && all; ++i)
          all = value_at(std::clamp(i, 0, n - 1), std::clamp(j, 0, n - 1)) == 128;
      flat[static_cast<std::size_t>(y) * image + x] = all;
    }
  const std::vector<char> edge = silhouette(covered(expected, 0.5f / 255.0f), image, image);
  std::vector<char> skip(flat.size());
  for (std::size_t i = 0; i < skip.size(); ++i) skip[i] = !flat[i] || edge[i];
  const double zero_gradient = static_cast<double>(flat.size() - count(skip));
  for (const std::string& method : volume_methods()) {
    nlohmann::json options = nlohmann::json::object();
    if (method_help(method).find("rgba32f") != std::string::npos) options["precision"] = "rgba32f";
    const auto out = render_or_refuse(rows, s, method, options, "shaded dvr", context);
    if (!out) continue;
    const auto plain = render_or_refuse(rows, unshaded, method, options, "unshaded dvr", context);
    if (!plain) continue;
    rows.push_back(at_most(method, "shaded dvr", "nan_pixels", static_cast<double>(out->non_finite_count()), 0.0));
    rows.push_back(report(method, "shaded dvr", "zero_gradient_pixels", zero_gradient));
    rows.push_back(at_most(method, "shaded dvr", "zero_gradient_max_lsb_vs_unshaded_lit",
                           masked_error(*out, *plain, skip).max_lsb, 1.0));
    rows.push_back(report(method, "shaded dvr", "zero_gradient_max_lsb_vs_closed_form", masked_error(*out, expected, skip).max_lsb));
  }
  return rows;
}

// A standard digital plane (6-connected: |n . (v - c)| within half of |n|_1) of ones in zeros.
Volume digital_plane(int n, const glm::dvec3& normal) {
  Volume v(glm::ivec3(n), ScalarType::kFloat32);
  const glm::dvec3 c(0.5 * (n - 1));
  const double half = 0.5 * (std::abs(normal.x) + std::abs(normal.y) + std::abs(normal.z));
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const double d = glm::dot(normal, glm::dvec3(i, j, k) - c);
        if (d >= -half && d < half) v.set_value(v.index(i, j, k), 1.0);
      }
  return v;
}

// A 6-connected digital line of ones through the centre along `dir`: the voxels nearest the
// line, consecutive ones joined by steps along one axis at a time.
Volume digital_tube(int n, const glm::dvec3& dir) {
  Volume v(glm::ivec3(n), ScalarType::kFloat32);
  const glm::dvec3 c(0.5 * (n - 1));
  const glm::dvec3 d = glm::normalize(dir);
  glm::ivec3 last(-1);
  for (double t = -2.0 * n; t <= 2.0 * n; t += 0.01) {
    const glm::dvec3 p = c + t * d;
    const glm::ivec3 q(static_cast<int>(std::lround(p.x)), static_cast<int>(std::lround(p.y)), static_cast<int>(std::lround(p.z)));
    if (glm::any(glm::lessThan(q, glm::ivec3(0))) || glm::any(glm::greaterThanEqual(q, glm::ivec3(n)))) continue;
    if (last.x >= 0)
      for (int a = 0; a < 3; ++a)
        while (last[a] != q[a]) {
          last[a] += q[a] > last[a] ? 1 : -1;
          v.set_value(v.index(last.x, last.y, last.z), 1.0);
        }
    v.set_value(v.index(q.x, q.y, q.z), 1.0);
    last = q;
  }
  return v;
}

// Case 6: one-voxel-thin features. A standard digital plane with its normal tilted (azimuth 35,
// elevation 20) seen face-on, and a 6-connected one-voxel tube seen across, both 0/1 float.
// Iso 0.5 and DVR (opacity from s 0.3 to 0.6). A sample spacing above the feature's width can
// step over it: sampling at <= 0.5 voxel must not. Hole: a pixel the reference covers (iso:
// alpha >= 0.5; DVR: alpha >= 0.25) that the render leaves at background (iso: alpha < 0.5; DVR:
// alpha < 0.05), off the reference's silhouette. References: raycast exact iso; raycast step
// 0.05 for DVR. Gate (HARD-CASES #6): 0 holes at step <= 0.5 on every DVR and iso path; steps
// 1 and 2 reported. A path without a step option (one sample per voxel slice) is gated at its
// only setting.
std::vector<Row> thin_features(const Context& context) {
  std::vector<Row> rows;
  const double deg = 3.14159265358979323846 / 180.0;
  const glm::dvec3 normal(std::cos(20 * deg) * std::sin(35 * deg), std::sin(20 * deg), std::cos(20 * deg) * std::cos(35 * deg));
  struct Feature {
    std::string name;
    Volume volume;
    double azimuth, elevation, zoom;
  };
  std::vector<Feature> features;
  features.push_back({"plate", digital_plane(context.quick ? 32 : 48, normal), 35.0, 20.0, 1.0});
  features.push_back({"tube", digital_tube(24, {1.0, 0.45, 0.3}), 10.0, 15.0, 1.5});
  const int image = context.quick ? 96 : 160;
  for (Feature& f : features) {
    Scene base = volume_scene(std::move(f.volume), "case 6 " + f.name, image);
    base.window = {0.0, 1.0};
    base.camera.azimuth_deg = f.azimuth;
    base.camera.elevation_deg = f.elevation;
    base.camera.zoom = f.zoom;
    base.transfer_function =
        TransferFunction({{0.0, {1, 1, 1, 0}}, {0.3, {1, 1, 1, 0}}, {0.6, {1, 0.9, 0.8, 0.8}}, {1.0, {1, 0.9, 0.8, 0.8}}});
    for (const bool iso : {false, true}) {
      Scene s = base;
      if (iso) {
        s.mode = Mode::kIso;
        s.iso_value = 0.5f;
      }
      const float ref_alpha = iso ? 0.5f : 0.25f, background_alpha = iso ? 0.5f : 0.05f;
      std::string why;
      const std::optional<Image> ref =
          try_render(s, "raycast", iso ? nlohmann::json::object() : nlohmann::json{{"step", 0.05}}, context, why);
      if (!ref) throw InvariantError("case 6: the reference ray caster refused the " + f.name + ": " + why);
      const std::vector<char> ref_cover = covered(*ref, ref_alpha);
      const std::vector<char> edge = silhouette(ref_cover, image, image);
      const std::string label = f.name + (iso ? " iso" : " dvr");
      for (const std::string& method : volume_methods()) {
        const bool stepped = step_options(method, 1.0).has_value();
        for (const double step : stepped ? std::vector<double>{0.25, 0.5, 1.0, 2.0} : std::vector<double>{0.0}) {
          const std::string setting = label + (stepped ? " step " + key_number(step) : " native");
          const auto out = render_or_refuse(rows, s, method, stepped ? *step_options(method, step) : nlohmann::json::object(),
                                            label, context);
          if (!out) break;
          std::size_t holes = 0;
          for (std::size_t i = 0; i < ref_cover.size(); ++i)
            holes += ref_cover[i] && !edge[i] && !(out->pixels()[i].a >= background_alpha);
          if (step <= 0.5) rows.push_back(at_most(method, setting, "hole_pixels", static_cast<double>(holes), 0.0));
          else rows.push_back(report(method, setting, "hole_pixels", static_cast<double>(holes)));
        }
      }
    }
  }
  return rows;
}

}  // namespace

std::vector<Row> case4_iso_boundary(const Context& context) { return iso_boundary(context); }
std::vector<Row> case5_plateaus(const Context& context) { return plateaus(context); }
std::vector<Row> case6_thin_features(const Context& context) { return thin_features(context); }

}  // namespace hvr::app::stress::c19
