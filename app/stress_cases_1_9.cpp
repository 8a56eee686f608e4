// Hard cases 1-9 of shared/HARD-CASES.md: the shared helpers (analytic references in world space,
// double precision; masks; gate classes) and cases 1-3 (transfer-function sampling, opacity
// correction, accumulation precision). Cases 4-6 are in stress_cases_1_9_iso.cpp, 7-9 in
// stress_cases_1_9_views.cpp; docs/stress.md has the measured tables.
#include "app/stress_cases_1_9.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <sstream>

#include "core/errors.h"

namespace hvr::app::stress {

namespace c19 {

std::optional<nlohmann::json> step_options(const std::string& method, double step) {
  // Every method documents its options one per line in its help ("  step  sample spacing ..."),
  // so a method registered later is swept without a list here. slice3d's and gl-iso's step is the
  // slice spacing, slice2d's the spacing along the central ray, hybrid's the ray caster's.
  std::istringstream help(method_help(method));
  std::string line;
  while (std::getline(help, line)) {
    std::istringstream words(line);
    std::string first;
    if (words >> first && first == "step") return nlohmann::json{{"step", step}};
  }
  return std::nullopt;
}

std::optional<Image> render_or_refuse(std::vector<Row>& rows, const Scene& scene, const std::string& method,
                                      const nlohmann::json& options, const std::string& setting, const Context& context) {
  std::string why;
  std::optional<Image> out = try_render(scene, method, options, context, why);
  if (!out) {
    Row r = report(method, setting, "refused", 1.0);
    r.note = why;
    rows.push_back(std::move(r));
  }
  return out;
}

std::optional<std::pair<double, double>> clip_box(const Ray& ray, const glm::dvec3& lo, const glm::dvec3& hi) {
  double t0 = -std::numeric_limits<double>::infinity(), t1 = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double o = ray.origin[a], d = ray.direction[a];
    if (d == 0.0) {
      if (o < lo[a] || o > hi[a]) return std::nullopt;
      continue;
    }
    double ta = (lo[a] - o) / d, tb = (hi[a] - o) / d;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  if (!(t1 > t0)) return std::nullopt;
  return std::make_pair(t0, t1);
}

Image per_ray_image(const Scene& scene, const std::function<glm::dvec4(const Ray&)>& pixel) {
  const View view = scene.view();
  Image out(view.width, view.height);
#pragma omp parallel for schedule(dynamic)
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) out.at(x, y) = glm::vec4(pixel(view.pixel_ray(x + 0.5, y + 0.5)));
  return out;
}

namespace {

// The exact image of a box of constant value 0 under the scene's transfer function: per ray, the
// closed-form chord through the box.
Image homogeneous_box_image(const Scene& scene) {
  glm::dvec3 lo, hi;
  scene.domain(lo, hi);
  return per_ray_image(scene, [&](const Ray& ray) {
    const auto span = clip_box(ray, lo, hi);
    return span ? linear_segment(scene.transfer_function, scene.reference_length, 0.0, 0.0, span->second - span->first)
                : glm::dvec4(0.0);
  });
}

// 8-point Gauss-Legendre on [-1, 1].
constexpr std::array<double, 4> kGlNode = {0.1834346424956498, 0.5255324099163290, 0.7966664774136267,
                                           0.9602898564975363};
constexpr std::array<double, 4> kGlWeight = {0.3626837833783620, 0.3137066458778873, 0.2223810344533745,
                                             0.1012285362903763};

template <class F>
double gauss_legendre(const F& f, double a, double b, int pieces) {
  double sum = 0.0;
  const double h = (b - a) / pieces;
  for (int p = 0; p < pieces; ++p) {
    const double mid = a + (p + 0.5) * h, half = 0.5 * h;
    for (int i = 0; i < 4; ++i)
      sum += kGlWeight[i] * half * (f(mid - half * kGlNode[i]) + f(mid + half * kGlNode[i]));
  }
  return sum;
}

// The transfer function's linear piece that holds s (constant beyond its ends), evaluated at `at`.
glm::dvec4 tf_piece(const std::vector<TfPoint>& pts, double s, double at) {
  if (s <= pts.front().s) return pts.front().rgba;
  if (s >= pts.back().s) return pts.back().rgba;
  std::size_t j = 0;
  while (j + 1 < pts.size() && pts[j + 1].s <= s) ++j;
  const TfPoint& a = pts[j];
  const TfPoint& b = pts[j + 1];
  return a.rgba + (b.rgba - a.rgba) * ((at - a.s) / (b.s - a.s));
}

}  // namespace

glm::dvec4 linear_segment(const TransferFunction& tf, double reference_length, double s_in, double s_out,
                          double length) {
  if (!(length > 0.0)) return glm::dvec4(0.0);
  const std::vector<TfPoint>& pts = tf.points();
  std::vector<double> cuts = {0.0, 1.0};
  const double ds = s_out - s_in;
  if (ds != 0.0)
    for (const TfPoint& p : pts) {
      const double u = (p.s - s_in) / ds;
      if (u > 0.0 && u < 1.0) cuts.push_back(u);
    }
  std::sort(cuts.begin(), cuts.end());
  glm::dvec3 colour(0.0);
  double transmittance = 1.0;
  for (std::size_t i = 0; i + 1 < cuts.size() && transmittance > 0.0; ++i) {
    const double len = (cuts[i + 1] - cuts[i]) * length;
    if (!(len > 0.0)) continue;
    const double s0 = s_in + ds * cuts[i], s1 = s_in + ds * cuts[i + 1];
    const double mid = 0.5 * (s0 + s1);
    const glm::dvec4 c0 = tf_piece(pts, mid, s0), c1 = tf_piece(pts, mid, s1);
    if (c0.a >= 1.0 || c1.a >= 1.0) throw InvariantError("linear_segment: opacity 1 has infinite extinction");
    // tau(v) = int_0^v -ln(b(w)) dw / reference with b = 1 - a linear from b0 to b1 over the piece.
    const double b0 = 1.0 - c0.a, b1 = 1.0 - c1.a, m = (b1 - b0) / len;
    const auto big_f = [](double b) { return b > 0.0 ? b * std::log(b) - b : -b; };
    const auto tau = [&](double v) {
      if (std::abs(m * v) <= 1e-7 * b0) return -v * (std::log(b0) + m * v / (2.0 * b0)) / reference_length;
      return -(big_f(b0 + m * v) - big_f(b0)) / m / reference_length;
    };
    const double t_end = transmittance * std::exp(-tau(len));
    // int c sigma T dv = c0 T0 - c1 T1 + c' int T dv (c linear over the piece, dT = -sigma T dv).
    const double int_t = transmittance * gauss_legendre([&](double v) { return std::exp(-tau(v)); }, 0.0, len, 4);
    const glm::dvec3 rgb0(c0), rgb1(c1);
    colour += rgb0 * transmittance - rgb1 * t_end + (rgb1 - rgb0) / len * int_t;
    transmittance = t_end;
  }
  return glm::dvec4(colour, 1.0 - transmittance);
}

std::vector<char> covered(const Image& image, float threshold) {
  std::vector<char> out(image.pixels().size());
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = image.pixels()[i].a > threshold;
  return out;
}

std::vector<char> silhouette(const std::vector<char>& coverage, int width, int height) {
  std::vector<char> out(coverage.size(), 0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const char c = coverage[static_cast<std::size_t>(y) * width + x];
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int u = x + dx, v = y + dy;
          if (u < 0 || v < 0 || u >= width || v >= height) continue;
          if (coverage[static_cast<std::size_t>(v) * width + u] != c) out[static_cast<std::size_t>(y) * width + x] = 1;
        }
    }
  return out;
}

std::vector<char> dilate(const std::vector<char>& mask, int width, int height, int radius) {
  std::vector<char> out(mask.size(), 0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      if (!mask[static_cast<std::size_t>(y) * width + x]) continue;
      for (int v = std::max(0, y - radius); v <= std::min(height - 1, y + radius); ++v)
        for (int u = std::max(0, x - radius); u <= std::min(width - 1, x + radius); ++u)
          out[static_cast<std::size_t>(v) * width + u] = 1;
    }
  return out;
}

std::size_t count(const std::vector<char>& mask) {
  return static_cast<std::size_t>(std::count(mask.begin(), mask.end(), 1));
}

MaskedError masked_error(const Image& actual, const Image& reference, const std::vector<char>& skip) {
  HVR_CHECK(actual.width() == reference.width() && actual.height() == reference.height());
  MaskedError e;
  e.non_finite = actual.non_finite_count();
  double sum = 0.0;
  std::size_t kept = 0, above = 0;
  const auto& a = actual.pixels();
  const auto& r = reference.pixels();
  for (std::size_t i = 0; i < a.size(); ++i) {
    double worst = 0.0;
    for (int c = 0; c < 4; ++c) {
      const double d = std::abs(static_cast<double>(a[i][c]) - static_cast<double>(r[i][c])) * 255.0;
      sum += std::isfinite(d) ? d * d : std::numeric_limits<double>::infinity();
      worst = std::isfinite(d) ? std::max(worst, d) : std::numeric_limits<double>::infinity();
    }
    if (skip[i]) continue;
    ++kept;
    e.max_lsb = std::max(e.max_lsb, worst);
    above += worst > 4.0;
  }
  e.rmse_lsb = std::sqrt(sum / (4.0 * static_cast<double>(a.size())));
  e.fraction_above_4 = kept ? static_cast<double>(above) / static_cast<double>(kept) : 0.0;
  return e;
}

bool meets_tight(const MaskedError& e) { return e.non_finite == 0 && e.rmse_lsb <= 1.0 && e.max_lsb <= 3.0; }

bool meets_approx(const MaskedError& e) {
  return e.non_finite == 0 && e.rmse_lsb <= 2.0 && e.max_lsb <= 8.0 && e.fraction_above_4 <= 0.001;
}

void add_tight_rows(std::vector<Row>& rows, const std::string& method, const std::string& setting,
                    const MaskedError& e) {
  rows.push_back(at_most(method, setting, "rmse_lsb", e.rmse_lsb, 1.0));
  rows.push_back(at_most(method, setting, "max_lsb_off_silhouette", e.max_lsb, 3.0));
}

void add_error_reports(std::vector<Row>& rows, const std::string& method, const std::string& setting,
                       const MaskedError& e) {
  rows.push_back(report(method, setting, "rmse_lsb", e.rmse_lsb));
  rows.push_back(report(method, setting, "max_lsb_off_silhouette", e.max_lsb));
  rows.push_back(report(method, setting, "above_4lsb_%", 100.0 * e.fraction_above_4));
}

std::string key_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

namespace {

constexpr double kDegPerRad = 57.29577951308232;

// Case 1: a transfer function of eight tent peaks, each 1/255 wide in s, on the linear ramp
// phantom (s = (x + 1) / 2 on [-1, 1]^3, 64^3). Point-sampled post-classification misses the
// peaks between samples; the error falls as the sampling rate rises. Reference: analytic. The
// ramp is linear and trilinear interpolation reproduces it, so s is linear along every ray and
// linear_segment integrates the transfer function exactly (no reference renderer involved).
// Gate (HARD-CASES #1): the rate at which each path first meets Approx is at most 8 samples per
// voxel. No registered path pre-integrates, so "pre-integrated Tight at 1 sample/voxel" has no rows.
std::vector<Row> high_frequency_tf(const Context& context) {
  const int image = context.quick ? 64 : 256;
  nlohmann::json points = nlohmann::json::array({{0.0, 0, 0, 0, 0}});
  const std::array<glm::dvec3, 8> colours = {glm::dvec3(1, 0.2, 0.2), {1, 0.6, 0.1}, {0.9, 0.9, 0.2}, {0.3, 1, 0.3},
                                              {0.2, 0.9, 0.9},        {0.3, 0.4, 1},  {0.7, 0.3, 1},   {1, 1, 1}};
  const double half_width = 0.5 / 255.0;
  for (int k = 0; k < 8; ++k) {
    const double c = (2 * k + 1) / 16.0;
    const glm::dvec3& rgb = colours[static_cast<std::size_t>(k)];
    points.push_back({c - half_width, rgb.r, rgb.g, rgb.b, 0.0});
    points.push_back({c, rgb.r, rgb.g, rgb.b, 0.5});
    points.push_back({c + half_width, rgb.r, rgb.g, rgb.b, 0.0});
  }
  points.push_back({1.0, 0, 0, 0, 0});
  const Scene scene = scene_from({{"volume", {{"phantom", "ramp"}, {"size", 64}}},
                                  {"transfer_function", {{"points", points}}},
                                  {"camera", {{"azimuth", 30}, {"elevation", 20}}},
                                  {"image", {{"width", image}, {"height", image}}}},
                                 "case 1 ramp");
  glm::dvec3 lo, hi;
  scene.domain(lo, hi);
  const Image reference = per_ray_image(scene, [&](const Ray& ray) {
    const auto span = clip_box(ray, lo, hi);
    if (!span) return glm::dvec4(0.0);
    const double x0 = ray.origin.x + span->first * ray.direction.x, x1 = ray.origin.x + span->second * ray.direction.x;
    return linear_segment(scene.transfer_function, scene.reference_length, 0.5 * (x0 + 1.0), 0.5 * (x1 + 1.0),
                          span->second - span->first);
  });
  const std::vector<char> edge = silhouette(covered(reference, 0.5f / 255.0f), image, image);

  std::vector<Row> rows;
  for (const std::string& method : volume_methods()) {
    double reached = std::numeric_limits<double>::infinity();
    bool refused = false;
    if (!step_options(method, 1.0)) {
      // Sampling fixed by the grid: one setting; it counts as 1 sample per voxel if it meets Approx.
      const auto out = render_or_refuse(rows, scene, method, nlohmann::json::object(), "native", context);
      if (!out) continue;
      const MaskedError e = masked_error(*out, reference, edge);
      add_error_reports(rows, method, "native", e);
      if (meets_approx(e)) reached = 1.0;
    } else {
      // 16 is past the gate; it tells a failing path's owner how far off it is.
      for (const int rate : {1, 2, 4, 8, 16}) {
        const std::string setting = std::to_string(rate) + " samples/voxel";
        const auto out = render_or_refuse(rows, scene, method, *step_options(method, 1.0 / rate), setting, context);
        if (!out) {
          refused = true;
          break;
        }
        const MaskedError e = masked_error(*out, reference, edge);
        add_error_reports(rows, method, setting, e);
        if (meets_approx(e) && !std::isfinite(reached)) reached = rate;
      }
      // Float accumulation at the gate's rate, reported: it separates the accumulation precision's
      // share of the error from the sampling's.
      if (!refused && method_help(method).find("rgba32f") != std::string::npos) {
        nlohmann::json options = *step_options(method, 1.0 / 8);
        options["precision"] = "rgba32f";
        if (const auto out = render_or_refuse(rows, scene, method, options, "8 samples/voxel rgba32f", context))
          add_error_reports(rows, method, "8 samples/voxel rgba32f", masked_error(*out, reference, edge));
      }
    }
    if (refused) continue;
    Row r = at_most(method, "", "samples_per_voxel_to_approx", reached, 8.0);
    if (!std::isfinite(reached)) r.note = "Approx not reached at 16 samples/voxel or fewer";
    rows.push_back(std::move(r));
  }
  return rows;
}

// Case 2: a homogeneous cube with tau = 2 along an axis, seen at 0, 30, 45 and 54.74 degrees
// (the body diagonal). Slices of a 2D stack are d / cos(theta) apart along the ray, so without
// opacity correction per angle the image darkens or brightens with the view. Reference: the chord
// formula, alpha = 1 - exp(-sigma L) with L the pixel ray's chord through the voxel-centre box
// (linear_segment with a constant s). Gate (HARD-CASES #2): Tight at every angle. The max more
// than 3 pixels inside the outline is reported too, to tell an edge convention from the interior.
std::vector<Row> opacity_correction(const Context& context) {
  // The cube's size sets the opacity per slice (tau = 2 over n - 1 voxels), so quick keeps it.
  const int n = 48, image = context.quick ? 64 : 256;
  Volume volume(glm::ivec3(n), ScalarType::kFloat32);
  for (std::size_t i = 0; i < volume.voxel_count(); ++i) volume.set_value(i, 1.0);
  Scene scene = volume_scene(std::move(volume), "case 2 cube", image);
  const double a = 1.0 - std::exp(-2.0 / (n - 1));  // tau = 2 over the axis length n - 1
  scene.transfer_function = TransferFunction({{0.0, {1.0, 0.8, 0.6, a}}, {1.0, {1.0, 0.8, 0.6, a}}});
  struct ViewSpec {
    std::string name;
    double azimuth, elevation;
  };
  const std::vector<ViewSpec> views = {{"view 0", 0, 0}, {"view 30", 30, 0}, {"view 45", 45, 0},
                                       {"view 54.74", 45, std::atan(1.0 / std::sqrt(2.0)) * kDegPerRad}};
  std::vector<Row> rows;
  std::vector<std::string> refused;
  for (const ViewSpec& v : views) {
    scene.camera.azimuth_deg = v.azimuth;
    scene.camera.elevation_deg = v.elevation;
    const Image reference = homogeneous_box_image(scene);
    const std::vector<char> edge = silhouette(covered(reference, 0.5f / 255.0f), image, image);
    const std::vector<char> near_edge = dilate(edge, image, image, 2);
    // Each method's defaults (gated), slice2d's stored slices (gated: the paper's variant), and
    // float accumulation where a method offers it (reported: it separates the accumulation
    // precision's error from the opacity correction's).
    struct Run {
      std::string method, label;
      nlohmann::json options;
      bool gated;
    };
    std::vector<Run> runs;
    for (const std::string& method : volume_methods()) {
      runs.push_back({method, "", nlohmann::json::object(), true});
      if (method == "slice2d") runs.push_back({method, " stored slices", {{"interpolate", false}}, true});
      if (method_help(method).find("rgba32f") != std::string::npos)
        runs.push_back({method, " rgba32f", {{"precision", "rgba32f"}}, false});
    }
    for (const Run& r : runs) {
      if (std::find(refused.begin(), refused.end(), r.method + r.label) != refused.end()) continue;
      const auto out = render_or_refuse(rows, scene, r.method, r.options, "cube" + r.label, context);
      if (!out) {
        refused.push_back(r.method + r.label);
        continue;
      }
      const MaskedError e = masked_error(*out, reference, edge);
      if (r.gated) add_tight_rows(rows, r.method, v.name + r.label, e);
      else add_error_reports(rows, r.method, v.name + r.label, e);
      rows.push_back(report(r.method, v.name + r.label, "max_lsb_interior", masked_error(*out, reference, near_edge).max_lsb));
    }
  }
  return rows;
}

// Case 3: many slices with 8-bit accumulation. A homogeneous 16^3 slab seen along z, total
// opacity A in {0.5, 0.9, 0.99}, crossed by N in {64 ... 1024} samples (slice3d: `slices`
// across the bounding sphere, scaled so that N fall in the slab; the others: step = depth / N).
// Per-slice opacity 1 - (1 - A)^(1/N) rounds to few or no 8-bit levels. Reference: the chord
// formula (every interior ray has chord 15, so the exact pixel is (C A, A)). Gate (HARD-CASES #3):
// each path's default pipeline within 2 LSB everywhere off the silhouette; RGBA8 recorded, and
// the max more than 3 pixels inside the outline (to tell an edge convention from the interior).
std::vector<Row> many_slices(const Context& context) {
  const int n = 16, image = context.quick ? 32 : 48;
  const double depth = n - 1;
  const std::vector<int> counts = context.quick ? std::vector<int>{64, 256, 1024} : std::vector<int>{64, 128, 256, 512, 1024};
  std::vector<Row> rows;
  std::vector<std::string> refused;
  for (const double total : {0.5, 0.9, 0.99}) {
    Volume volume(glm::ivec3(n), ScalarType::kFloat32);
    for (std::size_t i = 0; i < volume.voxel_count(); ++i) volume.set_value(i, 1.0);
    Scene scene = volume_scene(std::move(volume), "case 3 slab", image);
    const double a = 1.0 - std::pow(1.0 - total, 1.0 / depth);
    scene.transfer_function = TransferFunction({{0.0, {0.9, 0.7, 0.5, a}}, {1.0, {0.9, 0.7, 0.5, a}}});
    glm::dvec3 lo, hi;
    scene.domain(lo, hi);
    const Image reference = homogeneous_box_image(scene);
    const std::vector<char> edge = silhouette(covered(reference, 0.5f / 255.0f), image, image);
    const std::vector<char> near_edge = dilate(edge, image, image, 2);
    const std::string a_name = "A " + key_number(total);
    for (const std::string& method : volume_methods()) {
      if (std::find(refused.begin(), refused.end(), method) != refused.end()) continue;
      const bool stepped = step_options(method, 1.0).has_value();
      const bool has_precision = method == "slice2d" || method == "slice3d";
      // One (N, precision) point; false when the method refuses the scene.
      const auto run = [&](int slices, bool rgba8) {
        nlohmann::json options = nlohmann::json::object();
        if (method == "slice3d")
          options["slices"] = static_cast<int>(std::lround(slices * glm::length(hi - lo) / depth));
        else if (stepped)
          options = *step_options(method, depth / slices / scene.reference_length);
        if (rgba8) options["precision"] = "rgba8";
        const std::string setting = a_name + (stepped ? " N " + std::to_string(slices) : " native") + (rgba8 ? " rgba8" : "");
        const auto out = render_or_refuse(rows, scene, method, options, "slab", context);
        if (!out) return false;
        const MaskedError e = masked_error(*out, reference, edge);
        if (rgba8) rows.push_back(report(method, setting, "max_lsb_off_silhouette", e.max_lsb));
        else rows.push_back(at_most(method, setting, "max_lsb_off_silhouette", e.max_lsb, 2.0));
        rows.push_back(report(method, setting, "max_lsb_interior", masked_error(*out, reference, near_edge).max_lsb));
        return true;
      };
      bool ok = true;
      for (const int slices : stepped ? counts : std::vector<int>{0})
        for (const bool rgba8 : {false, true})
          if (ok && (!rgba8 || has_precision)) ok = run(slices, rgba8);
      if (!ok) refused.push_back(method);
    }
  }
  return rows;
}

}  // namespace

std::vector<Row> case1_high_frequency_tf(const Context& context) { return high_frequency_tf(context); }
std::vector<Row> case2_opacity_correction(const Context& context) { return opacity_correction(context); }
std::vector<Row> case3_many_slices(const Context& context) { return many_slices(context); }

}  // namespace c19

void register_cases_1_to_9() {
  register_case(1, "high-frequency transfer function", c19::case1_high_frequency_tf);
  register_case(2, "opacity correction vs angle", c19::case2_opacity_correction);
  register_case(3, "8-bit accumulation, many slices", c19::case3_many_slices);
  register_case(4, "iso-surface touching the boundary", c19::case4_iso_boundary);
  register_case(5, "iso equal to voxel values, flat regions", c19::case5_plateaus);
  register_case(6, "thin one-voxel features", c19::case6_thin_features);
  register_case(7, "grazing, exact-axis and 45 degree views", c19::case7_special_views);
  register_case(8, "non-cubic voxel spacing", c19::case8_anisotropic);
  register_case(9, "bricking seams", c19::case9_bricking);
}

}  // namespace hvr::app::stress
