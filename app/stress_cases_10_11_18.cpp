// Hard cases 10, 11 and 18 of shared/HARD-CASES.md: depth unprojection, perspective sweep planes, quantised ranges.
// The measured tables are in docs/stress.md (section "Cases 10, 11 and 18").
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "app/common.h"
#include "app/stress.h"
#include "app/stress_cases_1_9.h"
#include "core/errors.h"
#include "gl/errors.h"

namespace hvr::app::stress {

namespace {

using c19::clip_box;
using c19::covered;
using c19::key_number;
using c19::linear_segment;
using c19::masked_error;
using c19::MaskedError;
using c19::per_ray_image;
using c19::render_or_refuse;
using c19::silhouette;

// A timed render (one prepare, `context.frames` frames, no warm-up), or a "refused" report row.
std::optional<TimedRender> timed_or_refuse(std::vector<Row>& rows, const Scene& scene, const std::string& method,
                                           const nlohmann::json& options, const std::string& setting,
                                           const Context& context) {
  std::string why;
  try {
    return render_timed(scene, method, options, context.threads, context.frames, 0);
  } catch (const InputError& e) {
    why = e.what();
  } catch (const gl::GlError& e) {
    why = e.what();
  }
  Row r = report(method, setting, "refused", 1.0);
  r.note = why;
  rows.push_back(std::move(r));
  return std::nullopt;
}

// Largest per-channel difference (LSB of associated RGBA) and the number of pixels where
// `actual` is below `reference` by more than 1 LSB in some channel (missing light).
struct Difference {
  double max_lsb = 0.0;
  std::size_t darker = 0;
};
Difference difference(const Image& actual, const Image& reference) {
  HVR_CHECK(actual.width() == reference.width() && actual.height() == reference.height());
  Difference d;
  for (std::size_t i = 0; i < actual.pixels().size(); ++i) {
    bool dark = false;
    for (int c = 0; c < 4; ++c) {
      const double delta = (static_cast<double>(actual.pixels()[i][c]) - reference.pixels()[i][c]) * 255.0;
      d.max_lsb = std::isfinite(delta) ? std::max(d.max_lsb, std::abs(delta)) : std::numeric_limits<double>::infinity();
      dark = dark || delta < -1.0;
    }
    d.darker += dark;
  }
  return d;
}

// RMSE in LSB over the four channels of the pixels `mask` marks.
double region_rmse(const Image& actual, const Image& reference, const std::vector<char>& mask) {
  double sum = 0.0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    for (int c = 0; c < 4; ++c) {
      const double delta = (static_cast<double>(actual.pixels()[i][c]) - reference.pixels()[i][c]) * 255.0;
      sum += delta * delta;
    }
    ++n;
  }
  return n ? std::sqrt(sum / (4.0 * static_cast<double>(n))) : std::numeric_limits<double>::quiet_NaN();
}

// ---------------------------------------------------------------------------------------------
// Case 10: depth-buffer precision when the hybrid method unprojects its texture pass's depth.
// Three Gaussian blobs in an otherwise empty float volume (quick 128^3, full 256^3), perspective
// (fov 30, azimuth 30, elevation 20); the transfer function is exactly transparent below 0.1, so
// almost every ray is leapt. hybrid's `far_over_near` pulls the near plane to far / ratio, for
// ratio in {1e2, 1e4, 1e6}, with each depth precision it offers (`depth` float: reversed float
// depth; 24: 24-bit fixed point). Reference: the non-leaping image, which is the reference ray
// caster at the same step and early termination (hybrid has no switch that turns leaping off, and
// docs/hybrid.md says it takes exactly the ray caster's lattice samples inside its span, so any
// difference is a sample the leap skipped). Gates (HARD-CASES #10): f/n <= 1e4: max <= 1 LSB;
// 1e6: no pixel darker than the non-leaping image by more than 1 LSB. The ray caster's own leap
// (empty_space_skipping, which needs no depth buffer) gets the max gate once. Speed-up
// (non-leaping time / leaping time, one frame each) is a report row: speed is never gated. The
// paper's culling (culling = transfer_function: 8-bit opacity at slice samples), reported, shows
// that the measures see a leap that skips material.
std::vector<Row> depth_unprojection(const Context& context) {
  const int n = context.quick ? 128 : 256, image = context.quick ? 128 : 256;
  Volume volume(glm::ivec3(n), ScalarType::kFloat32);
  struct Blob {
    glm::dvec3 centre;
    double width, peak;
  };
  const std::vector<Blob> blobs = {{{0.30, 0.35, 0.40}, 0.06, 1.0}, {{0.66, 0.60, 0.52}, 0.05, 0.9},
                                   {{0.50, 0.28, 0.72}, 0.04, 0.8}};
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const glm::dvec3 p = glm::dvec3(i, j, k) / static_cast<double>(n - 1);
        double v = 0.0;
        for (const Blob& b : blobs) {
          const glm::dvec3 d = p - b.centre;
          v += b.peak * std::exp(-glm::dot(d, d) / (2.0 * b.width * b.width));
        }
        volume.set_value(volume.index(i, j, k), v);
      }
  Scene scene = volume_scene(std::move(volume), "case 10 blobs", image);
  scene.window = {0.0, 1.0};
  scene.camera.projection = Projection::kPerspective;
  scene.camera.azimuth_deg = 30.0;
  scene.camera.elevation_deg = 20.0;
  scene.transfer_function = TransferFunction({{0.0, {0, 0, 0, 0}},
                                              {0.1, {0.2, 0.3, 1.0, 0.0}},
                                              {0.5, {1.0, 0.6, 0.3, 0.04}},
                                              {1.0, {1.0, 1.0, 0.8, 0.15}}});
  const nlohmann::json ray_options = {{"step", 0.25}, {"early_termination", 1.0}};
  std::vector<Row> rows;
  const auto full = timed_or_refuse(rows, scene, "raycast", ray_options, "non-leaping", context);
  if (!full) return rows;
  rows.push_back(
      at_most("raycast", "non-leaping", "nan_pixels", static_cast<double>(non_finite_pixels(full->image)), 0.0));
  {
    nlohmann::json options = ray_options;
    options["empty_space_skipping"] = true;
    if (const auto leap = timed_or_refuse(rows, scene, "raycast", options, "empty_space_skipping", context)) {
      const Difference d = difference(leap->image, full->image);
      rows.push_back(at_most("raycast", "empty_space_skipping", "max_lsb", d.max_lsb, 1.0));
      rows.push_back(report("raycast", "empty_space_skipping", "speedup", full->median_ms / leap->median_ms));
    }
  }
  for (const std::string depth : {"float", "24"}) {
    for (const double ratio : {1e2, 1e4, 1e6}) {
      const std::string setting = "depth " + depth + " far_over_near " + key_number(ratio);
      nlohmann::json options = ray_options;
      options["depth"] = depth;
      options["far_over_near"] = ratio;
      const auto leap = timed_or_refuse(rows, scene, "hybrid", options, setting, context);
      if (!leap) break;  // a refusal is the same at every ratio
      const Difference d = difference(leap->image, full->image);
      rows.push_back(
          at_most("hybrid", setting, "nan_pixels", static_cast<double>(non_finite_pixels(leap->image)), 0.0));
      if (ratio <= 1e4) {
        rows.push_back(at_most("hybrid", setting, "max_lsb", d.max_lsb, 1.0));
        rows.push_back(report("hybrid", setting, "darker_pixels_over_1lsb", static_cast<double>(d.darker)));
      } else {
        rows.push_back(report("hybrid", setting, "max_lsb", d.max_lsb));
        rows.push_back(at_most("hybrid", setting, "darker_pixels_over_1lsb", static_cast<double>(d.darker), 0.0));
      }
      rows.push_back(report("hybrid", setting, "speedup", full->median_ms / leap->median_ms));
      // Work, deterministic unlike the time: what the depth margins leave of the leap.
      rows.push_back(report("hybrid", setting, "samples_vs_non_leaping",
                            static_cast<double>(leap->stats.samples) / static_cast<double>(full->stats.samples)));
    }
  }
  {
    nlohmann::json options = ray_options;
    options["culling"] = "transfer_function";
    const std::string setting = "culling transfer_function";
    if (const auto out = render_or_refuse(rows, scene, "hybrid", options, setting, context)) {
      const Difference d = difference(*out, full->image);
      rows.push_back(report("hybrid", setting, "max_lsb", d.max_lsb));
      rows.push_back(report("hybrid", setting, "darker_pixels_over_1lsb", static_cast<double>(d.darker)));
    }
  }
  return rows;
}

// ---------------------------------------------------------------------------------------------
// Case 11: perspective sweep planes with a 90-degree field of view. A linear ramp
// s = (x + y/2) / (x_max + y_max/2) on a wide, thin float slab (quick 96x96x16, full 160x160x24,
// unit spacing) seen from close above its top face, so the slab fills the whole image and the
// corner rays (54.7 degrees off the axis) cross it with a 1.7x longer chord than the centre ray.
// Reference: analytic. Trilinear interpolation reproduces a linear field, so s is linear along
// every ray and c19::linear_segment integrates the piecewise-linear transfer function exactly
// (HARD-CASES §1.2); no reference renderer is involved.
// Regions (pixel centres in NDC, x and y in [-1, 1]): centre = |x| <= 0.25 and |y| <= 0.25 (rays
// within 19 degrees of the axis); corners = |x| >= 0.75 and |y| >= 0.75 (rays 47 to 55 degrees off
// it, where the step length and opacity correction per ray differ most from the centre's).
// Gates (HARD-CASES #11): Approx over the image (silhouettes left out of max and > 4 LSB), and
// corner RMSE <= 1.5 x centre RMSE (the centre's floored at 0.29 LSB, see below), for sweep and
// every other method that draws perspective.
constexpr double kRmseFloorLsb = 0.29;  // HARD-CASES §2.2: RMSE of an exact image rounded to 8 bits

std::vector<Row> perspective_sweep(const Context& context) {
  const glm::ivec3 dims = context.quick ? glm::ivec3(96, 96, 16) : glm::ivec3(160, 160, 24);
  const int image = context.quick ? 64 : 256;
  Volume volume(dims, ScalarType::kFloat32);
  const double top = (dims.x - 1) + 0.5 * (dims.y - 1);
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) volume.set_value(volume.index(i, j, k), i + 0.5 * j);
  Scene scene = volume_scene(std::move(volume), "case 11 slab", image);
  scene.window = {0.0, top};
  scene.transfer_function = TransferFunction({{0.0, {0.2, 0.4, 1.0, 0.01}},
                                              {0.5, {0.3, 1.0, 0.3, 0.04}},
                                              {1.0, {1.0, 0.3, 0.2, 0.02}}});
  scene.camera.projection = Projection::kPerspective;
  scene.camera.fov_y_deg = 90.0;
  // Above the top face at 0.6 of the half-width: the corner ray meets the top face at 0.6 and the
  // bottom face at 0.6 + depth / half-width of the half-width, inside the slab. A small offset
  // keeps rays off the grid's symmetry planes.
  const glm::dvec3 centre = 0.5 * glm::dvec3(dims - 1);
  const double height = 0.6 * centre.x;
  scene.camera.eye = glm::dvec3(centre.x + 1.3, centre.y + 0.7, (dims.z - 1) + height);
  glm::dvec3 lo, hi;
  scene.domain(lo, hi);
  const Image reference = per_ray_image(scene, [&](const Ray& ray) {
    const auto span = clip_box(ray, lo, hi);
    if (!span) return glm::dvec4(0.0);
    const glm::dvec3 a = ray.origin + span->first * ray.direction, b = ray.origin + span->second * ray.direction;
    return linear_segment(scene.transfer_function, scene.reference_length, (a.x + 0.5 * a.y) / top,
                          (b.x + 0.5 * b.y) / top, span->second - span->first);
  });
  const std::vector<char> edge = silhouette(covered(reference, 0.5f / 255.0f), image, image);
  std::vector<char> centre_region(edge.size(), 0), corner_region(edge.size(), 0);
  for (int y = 0; y < image; ++y)
    for (int x = 0; x < image; ++x) {
      const double u = std::abs(2.0 * (x + 0.5) / image - 1.0), v = std::abs(2.0 * (y + 0.5) / image - 1.0);
      const std::size_t i = static_cast<std::size_t>(y) * image + x;
      centre_region[i] = u <= 0.25 && v <= 0.25;
      corner_region[i] = u >= 0.75 && v >= 0.75;
    }
  std::vector<Row> rows;
  // The slab must fill the image for the corner region to mean anything.
  const std::size_t uncovered = edge.size() - c19::count(covered(reference, 0.5f / 255.0f));
  rows.push_back(at_most("-", "", "uncovered_reference_pixels", static_cast<double>(uncovered), 0.0));
  for (const std::string& method : volume_methods()) {
    const auto out = render_or_refuse(rows, scene, method, nlohmann::json::object(), "perspective 90", context);
    if (!out) continue;
    const MaskedError e = masked_error(*out, reference, edge);
    rows.push_back(at_most(method, "perspective 90", "nan_pixels", static_cast<double>(e.non_finite), 0.0));
    rows.push_back(at_most(method, "perspective 90", "rmse_lsb", e.rmse_lsb, 2.0));
    rows.push_back(at_most(method, "perspective 90", "max_lsb_off_silhouette", e.max_lsb, 8.0));
    rows.push_back(at_most(method, "perspective 90", "above_4lsb_%", 100.0 * e.fraction_above_4, 0.1));
    const double centre_rmse = region_rmse(*out, reference, centre_region);
    const double corner_rmse = region_rmse(*out, reference, corner_region);
    rows.push_back(report(method, "perspective 90", "centre_rmse_lsb", centre_rmse));
    rows.push_back(report(method, "perspective 90", "corner_rmse_lsb", corner_rmse));
    rows.push_back(report(method, "perspective 90", "corner_over_centre_rmse_raw", corner_rmse / centre_rmse));
    // Gated with the centre's RMSE floored at 0.29 LSB, HARD-CASES §2.2's floor (an exact renderer
    // rounded to 8 bits): measured, raycast and sweep are at 1e-4 LSB in both regions (float
    // rounding), where the ratio of two noise levels (2.7 and 5.2) says nothing about the rays.
    rows.push_back(at_most(method, "perspective 90", "corner_over_centre_rmse",
                           corner_rmse / std::max(centre_rmse, kRmseFloorLsb), 1.5));
    // sweep's screen-linear interpolation on the inclined planes (002 §5's caveat), reported: the
    // Approx rows see it (measured RMSE 4.6 LSB full, 3.7 quick), the corner ratio does not (0.78:
    // the error is not concentrated in the corners).
    if (method_help(method).find("perspective_correction") == std::string::npos) continue;
    const std::string setting = "perspective 90 perspective_correction false";
    if (const auto off = render_or_refuse(rows, scene, method, {{"perspective_correction", false}}, setting, context)) {
      rows.push_back(report(method, setting, "rmse_lsb", masked_error(*off, reference, edge).rmse_lsb));
      rows.push_back(report(method, setting, "corner_over_centre_rmse",
                            region_rmse(*off, reference, corner_region) /
                                std::max(region_rmse(*off, reference, centre_region), kRmseFloorLsb)));
    }
  }
  return rows;
}

// ---------------------------------------------------------------------------------------------
// Case 18: 16-bit and float ranges quantised to 8 or 12 bits. Orthographic (azimuth 30, elevation
// 20), quick 48^3 at 64^2, full 64^3 at 128^2. Scenes:
// - "ramp16": uint16 ramp 0 ... 65535 along x, window the full range, a smooth four-point function.
// - "window 40": uint16 ramp of slope 1 raw unit per voxel around 32768, one voxel at 0 and one at
//   65535 (corners; both classify as the window's ends either way) so the data range is the full
//   16 bits, and the scene window [32748, 32788]: 40 raw units, less than one 8-bit code (257
//   units) of the data range. A path that quantises the data range to 8 bits before windowing
//   sees the whole window as one or two codes.
// - "tf 40 of 65535": the same volume, window the full range, the transfer function's breakpoints
//   40 raw units apart (2.5 entries of a 4096-entry table).
// - "ct12 float32" and "ct12 uint16+1024": the signed 12-bit CT range -1024 ... 3071 (65 per voxel
//   along x), window [-160, 240] (a soft-tissue window). core/volume.h's ScalarType has no signed
//   16-bit type (uint8, uint16, float32), so the signed values are stored as float32 and as uint16
//   with the DICOM-style offset 1024 (window shifted with them); both must give the same image.
// - "window 40 iso" and "window 40 mip": the "window 40" volume as an iso-surface at the window's
//   centre and as MIP, for the methods that draw only those modes (gl-iso, mipcells).
// Reference: the reference ray caster on the same data at step 0.05 (float samples of the
// normalised values, so no quantisation; its default step is gated too). Gate (HARD-CASES #18):
// every method's default pipeline within 2 LSB off silhouettes. The plain 8-bit results are report
// rows: gl-iso's `bits 8` (data texture) and slice2d/slice3d's `precision rgba8` (accumulation).
std::vector<Row> quantised_ranges(const Context& context) {
  const int n = context.quick ? 48 : 64, image = context.quick ? 64 : 128;
  const auto make = [&](ScalarType type, const std::function<double(int)>& along_x) {
    Volume v(glm::ivec3(n), type);
    for (int k = 0; k < n; ++k)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) v.set_value(v.index(i, j, k), along_x(i));
    return v;
  };
  const TransferFunction smooth({{0.0, {0.2, 0.4, 1.0, 0.0}},
                                 {0.3, {0.3, 1.0, 0.3, 0.03}},
                                 {0.7, {1.0, 0.8, 0.2, 0.01}},
                                 {1.0, {1.0, 0.2, 0.2, 0.05}}});
  const TransferFunction window_tf(
      {{0.0, {0.2, 0.4, 1.0, 0.0}}, {0.5, {0.3, 1.0, 0.3, 0.03}}, {1.0, {1.0, 0.3, 0.2, 0.05}}});
  struct Spec {
    std::string name;
    Scene scene;
  };
  std::vector<Spec> specs;
  const auto add = [&](const std::string& name, Volume v, ValueWindow window, const TransferFunction& tf, Mode mode) {
    Scene s = volume_scene(std::move(v), "case 18 " + name, image);
    s.window = window;
    s.transfer_function = tf;
    s.mode = mode;
    s.camera.azimuth_deg = 30.0;
    s.camera.elevation_deg = 20.0;
    specs.push_back({name, std::move(s)});
  };
  add("ramp16", make(ScalarType::kUint16, [&](int i) { return std::round(65535.0 * i / (n - 1)); }), {0.0, 65535.0},
      smooth, Mode::kDvr);
  const auto gentle = [&] {
    Volume v = make(ScalarType::kUint16, [&](int i) { return 32768.0 - n / 2 + i; });
    v.set_value(v.index(0, 0, 0), 0.0);
    v.set_value(v.index(n - 1, n - 1, n - 1), 65535.0);
    return v;
  };
  const ValueWindow window40{32748.0, 32788.0};
  add("window 40", gentle(), window40, window_tf, Mode::kDvr);
  {
    const double lo = window40.lo / 65535.0, hi = window40.hi / 65535.0;
    const TransferFunction narrow({{0.0, {0.2, 0.4, 1.0, 0.0}},
                                   {lo, {0.2, 0.4, 1.0, 0.0}},
                                   {0.5 * (lo + hi), {0.3, 1.0, 0.3, 0.03}},
                                   {hi, {1.0, 0.3, 0.2, 0.05}},
                                   {1.0, {1.0, 0.3, 0.2, 0.05}}});
    add("tf 40 of 65535", gentle(), {0.0, 65535.0}, narrow, Mode::kDvr);
  }
  add("ct12 float32", make(ScalarType::kFloat32, [](int i) { return -1024.0 + 65.0 * i; }), {-160.0, 240.0}, window_tf,
      Mode::kDvr);
  add("ct12 uint16+1024", make(ScalarType::kUint16, [](int i) { return 65.0 * i; }), {864.0, 1264.0}, window_tf,
      Mode::kDvr);
  add("window 40 iso", gentle(), window40, window_tf, Mode::kIso);
  add("window 40 mip", gentle(), window40, window_tf, Mode::kMip);

  std::vector<Row> rows;
  {
    Row r = report("-", "ct12", "signed_int16_scalar_type", 0.0);
    r.note = "core/volume.h ScalarType is uint8, uint16, float32: stored as float32 and as uint16 + 1024";
    rows.push_back(std::move(r));
  }
  std::optional<Image> ct_float_reference;
  for (const Spec& spec : specs) {
    const auto reference =
        render_or_refuse(rows, spec.scene, "raycast", {{"step", 0.05}}, spec.name + " reference", context);
    if (!reference) continue;
    if (spec.name == "ct12 float32") ct_float_reference = reference;
    if (spec.name == "ct12 uint16+1024" && ct_float_reference)
      rows.push_back(at_most("raycast", "ct12 uint16+1024 reference", "max_lsb_vs_float32",
                             difference(*reference, *ct_float_reference).max_lsb, 1.0));
    const std::vector<char> coverage = covered(*reference, 0.5f / 255.0f);
    const std::vector<char> edge = silhouette(coverage, image, image);
    rows.push_back(report("raycast", spec.name + " reference", "silhouette_pixels_%",
                          100.0 * static_cast<double>(c19::count(edge)) / static_cast<double>(edge.size())));
    // A float32 copy of a uint16 volume: each method's image of it tells the data path's
    // quantisation apart from the method's sampling error (report rows).
    std::optional<Scene> float_copy;
    if (spec.scene.volume->type() == ScalarType::kUint16 && spec.scene.mode == Mode::kDvr) {
      const Volume& v = *spec.scene.volume;
      Volume f(v.dims(), ScalarType::kFloat32, v.spacing(), v.origin());
      for (std::size_t i = 0; i < v.voxel_count(); ++i) f.set_value(i, v.value(i));
      float_copy = spec.scene;
      float_copy->volume = std::make_shared<Volume>(std::move(f));
    }
    for (const std::string& method : volume_methods()) {
      const auto out = render_or_refuse(rows, spec.scene, method, nlohmann::json::object(), spec.name, context);
      if (!out) continue;
      const MaskedError e = masked_error(*out, *reference, edge);
      rows.push_back(at_most(method, spec.name, "nan_pixels", static_cast<double>(e.non_finite), 0.0));
      rows.push_back(at_most(method, spec.name, "max_lsb_off_silhouette", e.max_lsb, 2.0));
      rows.push_back(report(method, spec.name, "rmse_lsb", e.rmse_lsb));
      // An unshaded plane has one colour wherever it is: where it is shows in the coverage.
      const auto coverage_mismatch = [&](const Image& img) {
        const std::vector<char> mine = covered(img, 0.5f / 255.0f);
        std::size_t mismatch = 0;
        for (std::size_t i = 0; i < mine.size(); ++i) mismatch += mine[i] != coverage[i];
        return 100.0 * static_cast<double>(mismatch) / static_cast<double>(mine.size());
      };
      if (spec.scene.mode == Mode::kIso)
        rows.push_back(report(method, spec.name, "coverage_mismatch_%", coverage_mismatch(*out)));
      if (float_copy)
        if (const auto own = render_or_refuse(rows, *float_copy, method, nlohmann::json::object(),
                                              spec.name + " float32 copy", context))
          rows.push_back(report(method, spec.name, "max_lsb_vs_own_float32_render", difference(*out, *own).max_lsb));
      // The same at a fine step, with float accumulation where the method offers it (a finer step
      // with half-float accumulation adds case 3's error): what is left is neither the step's error
      // nor the accumulation's.
      if (spec.scene.mode == Mode::kDvr && method != "raycast")
        if (std::optional<nlohmann::json> fine_options = c19::step_options(method, 0.1)) {
          const bool float_accumulation = method_help(method).find("rgba32f") != std::string::npos;
          if (float_accumulation) (*fine_options)["precision"] = "rgba32f";
          const std::string setting = spec.name + (float_accumulation ? " step 0.1 rgba32f" : " step 0.1");
          if (const auto fine = render_or_refuse(rows, spec.scene, method, *fine_options, setting, context))
            rows.push_back(
                report(method, setting, "max_lsb_off_silhouette", masked_error(*fine, *reference, edge).max_lsb));
          // A 40-unit function in a 65535-unit window spans 2.5 entries of the default table.
          if (spec.name == "tf 40 of 65535" && method_help(method).find("tf_size") != std::string::npos) {
            (*fine_options)["tf_size"] = 16384;  // 65536 is accepted but above llvmpipe's texture limit
            if (const auto big =
                    render_or_refuse(rows, spec.scene, method, *fine_options, setting + " tf_size 16384", context))
              rows.push_back(report(method, setting + " tf_size 16384", "max_lsb_off_silhouette",
                                    masked_error(*big, *reference, edge).max_lsb));
          }
        }
      std::optional<nlohmann::json> eight_bit;
      if (method == "gl-iso") eight_bit = nlohmann::json{{"bits", 8}};
      if (method == "slice2d" || method == "slice3d") eight_bit = nlohmann::json{{"precision", "rgba8"}};
      if (!eight_bit) continue;
      const std::string setting = spec.name + (method == "gl-iso" ? " bits 8" : " rgba8");
      if (const auto plain = render_or_refuse(rows, spec.scene, method, *eight_bit, setting, context)) {
        rows.push_back(
            report(method, setting, "max_lsb_off_silhouette", masked_error(*plain, *reference, edge).max_lsb));
        if (spec.scene.mode == Mode::kIso)
          rows.push_back(report(method, setting, "coverage_mismatch_%", coverage_mismatch(*plain)));
      }
    }
  }
  return rows;
}

}  // namespace

void register_cases_10_11_18() {
  register_case(10, "24-bit depth unprojection", depth_unprojection);
  register_case(11, "perspective sweep planes", perspective_sweep);
  register_case(18, "16-bit and float ranges quantised", quantised_ranges);
}

}  // namespace hvr::app::stress
