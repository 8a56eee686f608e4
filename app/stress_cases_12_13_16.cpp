// Hard cases 12, 13 and 16 of shared/HARD-CASES.md: RTVR gradients, the cubic ray-cell intersection, NaN and Inf voxels.
// The measured tables and the reasons for every failing row are in docs/stress.md (cases 12, 13, 16).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "app/stress_cases_1_9.h"
#include "core/errors.h"
#include "core/phantoms/phantoms.h"
#include "raycast/cell_intersection.h"
#include "voxellist/gradient_codes.h"

namespace hvr::app::stress {

namespace {

using c19::clip_box;
using c19::covered;
using c19::per_ray_image;
using c19::render_or_refuse;
using c19::silhouette;

constexpr double kDegPerRad = 57.29577951308232;

// ---- shared helpers ----

// Image error in LSB over the pixels `keep` marks (all four channels of associated RGBA):
// RMSE and max. A non-finite difference makes both infinite, so it can never pass a gate.
struct KeptError {
  double rmse_lsb = 0.0, max_lsb = 0.0;
  std::size_t kept = 0;
};

KeptError kept_error(const Image& actual, const Image& reference, const std::vector<char>& keep) {
  KeptError e;
  double sum = 0.0;
  const auto& a = actual.pixels();
  const auto& r = reference.pixels();
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (!keep[i]) continue;
    ++e.kept;
    for (int c = 0; c < 4; ++c) {
      const double d = std::abs(static_cast<double>(a[i][c]) - static_cast<double>(r[i][c])) * 255.0;
      if (!std::isfinite(d)) {
        e.rmse_lsb = e.max_lsb = std::numeric_limits<double>::infinity();
        return e;
      }
      sum += d * d;
      e.max_lsb = std::max(e.max_lsb, d);
    }
  }
  e.rmse_lsb = e.kept ? std::sqrt(sum / (4.0 * static_cast<double>(e.kept))) : 0.0;
  return e;
}

std::vector<char> all_pixels(const Image& image) { return std::vector<char>(image.pixels().size(), 1); }

// The largest difference, in 8-bit codes, between the two images as an RGBA8 framebuffer or PNG
// would hold them (round to nearest, clamped): what "exact (0 LSB)" can mean for a method whose
// float output carries its own quantisation (shearwarp classifies 12-bit values).
double max_rgba8_difference(const Image& a, const Image& b) {
  double worst = 0.0;
  const auto code = [](float v) { return std::isfinite(v) ? std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f) : -1000L; };
  for (std::size_t i = 0; i < a.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c)
      worst = std::max(worst, static_cast<double>(std::labs(code(a.pixels()[i][c]) - code(b.pixels()[i][c]))));
  return worst;
}

// The grey MIP classification: associated (s, s, s, s), so a pixel's red channel is the
// normalised value the method found (over the default transparent black background).
TransferFunction grey_mip_tf() { return TransferFunction({{0.0, {1, 1, 1, 0}}, {1.0, {1, 1, 1, 1}}}); }

// ---- case 12: RTVR 12-bit gradients, shading look-up, nearest-neighbour splats ----

// The angle between a direction and its code's dictionary direction, over random directions
// (Gaussian triples normalised: uniform on the sphere; seeded). Method-free: the codec alone.
void gradient_code_angles(std::vector<Row>& rows, const Context& context) {
  const int n = context.quick ? 100000 : 1000000;
  for (const int bits : {12, 14}) {
    const voxellist::GradientCodec codec(bits);
    std::mt19937_64 rng(1200 + static_cast<unsigned>(bits));
    std::normal_distribution<double> normal;
    double sum = 0.0, worst = 0.0;
    for (int i = 0; i < n; ++i) {
      const double x = normal(rng);
      const double y = normal(rng);
      const double z = normal(rng);
      const glm::dvec3 dir = glm::normalize(glm::dvec3(x, y, z));
      const glm::dvec3 got(codec.direction(codec.encode(glm::vec3(dir))));
      const double angle = std::acos(std::clamp(glm::dot(dir, glm::normalize(got)), -1.0, 1.0)) * kDegPerRad;
      sum += angle;
      worst = std::max(worst, angle);
    }
    const std::string setting = bits == 12 ? "12-bit octahedral" : "14-bit polar";
    rows.push_back(at_most("-", setting, "mean_angle_deg", sum / n, 1.5));
    rows.push_back(at_most("-", setting, "max_angle_deg", worst, 4.0));
  }
}

// The sphere distance field (phantom "sphere", iso |p| = 0.6) shaded with Phong at shininess 1
// (the broad lobe: "diffuse") and 64, seen obliquely. Reference: `raycast` (exact first hit of the
// trilinear interpolant, interpolated central-difference gradients): the same field and gradients,
// so what remains is shearwarp's own error (gradient codes, voxel-centre shading, nearest-neighbour
// splats, the warp). The RMSE is over the pixels the reference covers, less its silhouette (within
// 1 px of a coverage edge, HARD-CASES §2.1): over the whole image the background's zeros would
// dilute it by the covered fraction (about 10%).
void sphere_shading(std::vector<Row>& rows, const Context& context) {
  const int n = context.quick ? 64 : 128, image = context.quick ? 128 : 256;
  for (const int shininess : {1, 64}) {
    const Scene scene = scene_from({{"volume", {{"phantom", "sphere"}, {"size", n}}},
                                    {"mode", "iso"},
                                    {"iso", {{"value", 0.6 / std::sqrt(3.0)}}},
                                    {"shading", {{"model", "phong"}, {"shininess", shininess}}},
                                    {"camera", {{"azimuth", 30}, {"elevation", 20}}},
                                    {"image", {{"width", image}, {"height", image}}}},
                                   "case 12 sphere");
    const std::string setting = "sphere " + std::to_string(n) + "^3 shininess " + std::to_string(shininess);
    const auto reference = render_or_refuse(rows, scene, "raycast", nlohmann::json::object(), setting, context);
    if (!reference) continue;
    const std::vector<char> cover = covered(*reference, 0.5f);
    const std::vector<char> edge = silhouette(cover, image, image);
    std::vector<char> keep(cover.size());
    for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = cover[i] && !edge[i];
    const double limit = shininess == 1 ? 3.0 : 8.0;
    for (const int bits : {12, 14}) {
      const std::string s = setting + (bits == 12 ? "" : " 14-bit");
      const auto out = render_or_refuse(rows, scene, "shearwarp", {{"gradient_bits", bits}}, s, context);
      if (!out) continue;
      const KeptError e = kept_error(*out, *reference, keep);
      // The 12-bit code is the case; the 14-bit one is recorded beside it to show the code's share.
      if (bits == 12) rows.push_back(at_most("shearwarp", s, "rmse_lsb_covered_off_silhouette", e.rmse_lsb, limit));
      else rows.push_back(report("shearwarp", s, "rmse_lsb_covered_off_silhouette", e.rmse_lsb));
      rows.push_back(report("shearwarp", s, "max_lsb_covered_off_silhouette", e.max_lsb));
      rows.push_back(report("shearwarp", s, "rmse_lsb_whole_image", kept_error(*out, *reference, all_pixels(*out)).rmse_lsb));
      const std::vector<char> got = covered(*out, 0.5f);
      std::size_t differ = 0;
      for (std::size_t i = 0; i < got.size(); ++i) differ += got[i] != cover[i];
      rows.push_back(report("shearwarp", s, "coverage_mismatch_%", 100.0 * static_cast<double>(differ) /
                                                                       static_cast<double>(std::max<std::size_t>(1, c19::count(cover)))));
    }
  }
}

// The Gaussian blob phantom (width 0.3, peak 1) in MIP, grey classification. Reference: `raycast`,
// whose MIP is the exact maximum of the trilinear interpolant per cell (cubic_maximum), so it
// isolates each method's projection error. The analytic maximum of the continuous Gaussian
// (closed form: the peak at the point of the clipped segment closest to the centre) is reported
// beside it; it adds the grid's reconstruction error.
// Axis-aligned view: the image is n x n pixels at a zoom that puts every pixel centre on a voxel
// column (pixel size = voxel spacing, n odd so the centre pixel is the centre column). Along an
// axis the trilinear interpolant is piecewise linear between voxels, so its maximum is a voxel's
// value: the MIP is exactly the column maximum, which a voxel-splatting method reproduces with no
// interpolation at all. Gate: 0 LSB after rounding to 8 bits (the float images differ by shearwarp's
// 12-bit classification, < 0.07 LSB; reported). Rotated view (30, 20): RMSE <= 6 LSB.
void blob_mip(std::vector<Row>& rows, const Context& context) {
  const int n = context.quick ? 65 : 129;
  struct ViewSpec {
    std::string name;
    double azimuth, elevation, zoom;
  };
  const std::vector<ViewSpec> views = {{"blob axis", 0, 0, std::sqrt(3.0) * (n - 1) / n}, {"blob rotated", 30, 20, 1.0}};
  for (const ViewSpec& v : views) {
    Scene scene = scene_from({{"volume", {{"phantom", "blob"}, {"size", n}}},
                              {"mode", "mip"},
                              {"camera", {{"azimuth", v.azimuth}, {"elevation", v.elevation}, {"zoom", v.zoom}}},
                              {"image", {{"width", n}, {"height", n}}}},
                             "case 12 blob");
    scene.transfer_function = grey_mip_tf();
    const auto reference = render_or_refuse(rows, scene, "raycast", nlohmann::json::object(), v.name, context);
    if (!reference) continue;
    glm::dvec3 lo, hi;
    scene.domain(lo, hi);
    const double w = 0.3;  // the blob phantom's width (core/phantoms GaussianBlob::kWidth)
    const Image analytic = per_ray_image(scene, [&](const Ray& ray) {
      const auto span = clip_box(ray, lo, hi);
      if (!span) return glm::dvec4(0.0);
      const double t = std::clamp(-glm::dot(ray.origin, ray.direction), span->first, span->second);
      const glm::dvec3 p = ray.origin + t * ray.direction;
      const double s = scene.window.normalise(std::exp(-glm::dot(p, p) / (2.0 * w * w)));
      return glm::dvec4(s);
    });
    rows.push_back(report("raycast", v.name, "rmse_lsb_vs_analytic", kept_error(*reference, analytic, all_pixels(analytic)).rmse_lsb));
    for (const std::string& method : volume_methods()) {
      if (method == "raycast") continue;
      const auto out = render_or_refuse(rows, scene, method, nlohmann::json::object(), v.name, context);
      if (!out) continue;
      const KeptError e = kept_error(*out, *reference, all_pixels(*out));
      rows.push_back(at_most(method, v.name, "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
      if (v.name == "blob axis") {
        rows.push_back(at_most(method, v.name, "max_lsb_rgba8", max_rgba8_difference(*out, *reference), 0.0));
        rows.push_back(report(method, v.name, "max_lsb_float", e.max_lsb));
      } else {
        rows.push_back(at_most(method, v.name, "rmse_lsb", e.rmse_lsb, 6.0));
        rows.push_back(report(method, v.name, "max_lsb", e.max_lsb));
      }
      rows.push_back(report(method, v.name, "rmse_lsb_vs_analytic", kept_error(*out, analytic, all_pixels(analytic)).rmse_lsb));
    }
  }
}

// Two Gaussian blobs on a float grid, a dimmer one (peak 0.6) in front of a brighter one (peak 1),
// LMIP threshold 0.3: LMIP must show the front blob wherever its maximum along the ray reaches the
// threshold, the back one elsewhere. Reference: analytic per ray (the blobs are far enough apart
// that each one's maximum along the ray is its own closed form to < 1e-3: the other's tail there is
// below 2e-4), which decides the correct blob; a pixel picked the blob whose maximum its value is
// closer to. Pixels whose decision a small error could flip are left out (the analogue of
// silhouettes): a front maximum within 0.04 of the threshold, or two candidate maxima within 0.04
// of each other. Gate: 0 wrong pixels (100% correct).
void two_blob_lmip(std::vector<Row>& rows, const Context& context) {
  const int n = context.quick ? 64 : 96, image = context.quick ? 64 : 128;
  struct Blob {
    glm::dvec3 centre;
    double width, peak;
  };
  const std::array<Blob, 2> blobs = {Blob{{0.25, 0.1, 0.45}, 0.12, 0.6}, Blob{{-0.1, 0.0, -0.35}, 0.2, 1.0}};
  const double threshold = 0.3, margin = 0.04;
  Volume volume(glm::ivec3(n), ScalarType::kFloat32, glm::dvec3(2.0 / (n - 1)), glm::dvec3(-1.0));
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const glm::dvec3 p = glm::dvec3(-1.0) + glm::dvec3(i, j, k) * (2.0 / (n - 1));
        double s = 0.0;
        for (const Blob& b : blobs) s += b.peak * std::exp(-glm::dot(p - b.centre, p - b.centre) / (2.0 * b.width * b.width));
        volume.set_value(volume.index(i, j, k), s);
      }
  Scene scene = volume_scene(std::move(volume), "case 12 two blobs", image);
  scene.window = {0.0, 1.0};
  scene.mode = Mode::kLmip;
  scene.lmip.threshold = static_cast<float>(threshold);
  scene.transfer_function = grey_mip_tf();
  struct ViewSpec {
    std::string name;
    double azimuth, elevation;
  };
  for (const ViewSpec& v : {ViewSpec{"lmip axis", 0, 0}, ViewSpec{"lmip rotated", 20, 15}}) {
    scene.camera.azimuth_deg = v.azimuth;
    scene.camera.elevation_deg = v.elevation;
    glm::dvec3 lo, hi;
    scene.domain(lo, hi);
    const View view = scene.view();
    // Per pixel: the expected blob (0 front, 1 back; -1 undecidable) and both blobs' maxima.
    std::vector<int> expected(static_cast<std::size_t>(image) * image, -1);
    std::vector<std::array<double, 2>> maxima(expected.size(), {0.0, 0.0});
    for (int y = 0; y < image; ++y)
      for (int x = 0; x < image; ++x) {
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        const auto span = clip_box(ray, lo, hi);
        if (!span) continue;
        std::array<double, 2> m{}, at{};
        for (std::size_t b = 0; b < 2; ++b) {
          const double t = std::clamp(glm::dot(blobs[b].centre - ray.origin, ray.direction), span->first, span->second);
          const glm::dvec3 d = ray.origin + t * ray.direction - blobs[b].centre;
          m[b] = blobs[b].peak * std::exp(-glm::dot(d, d) / (2.0 * blobs[b].width * blobs[b].width));
          at[b] = t;
        }
        const std::size_t front = at[0] <= at[1] ? 0 : 1, back = 1 - front;
        const std::size_t i = static_cast<std::size_t>(y) * image + x;
        maxima[i] = m;
        if (std::abs(m[front] - threshold) <= margin || std::abs(m[0] - m[1]) <= margin) continue;
        if (m[front] > threshold) expected[i] = static_cast<int>(front);
        else if (m[back] > threshold + margin) expected[i] = static_cast<int>(back);
      }
    std::size_t decidable = 0;
    for (const int e : expected) decidable += e >= 0;
    rows.push_back(report("-", v.name, "decidable_pixels", static_cast<double>(decidable)));
    for (const std::string& method : volume_methods()) {
      const auto out = render_or_refuse(rows, scene, method, nlohmann::json::object(), v.name, context);
      if (!out) continue;
      std::size_t wrong = 0;
      for (std::size_t i = 0; i < expected.size(); ++i) {
        if (expected[i] < 0) continue;
        const double r = out->pixels()[i].r;
        const int picked = std::abs(r - maxima[i][0]) <= std::abs(r - maxima[i][1]) ? 0 : 1;
        wrong += !(std::isfinite(r) && picked == expected[i]);
      }
      rows.push_back(at_most(method, v.name, "wrong_blob_pixels", static_cast<double>(wrong), 0.0));
      rows.push_back(at_most(method, v.name, "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
    }
  }
}

std::vector<Row> rtvr_gradients(const Context& context) {
  std::vector<Row> rows;
  gradient_code_angles(rows, context);
  sphere_shading(rows, context);
  blob_mip(rows, context);
  two_blob_lmip(rows, context);
  return rows;
}

}  // namespace

void register_cases_12_13_16() {
  register_case(12, "RTVR 12-bit gradients, LUT shading", rtvr_gradients);
}

}  // namespace hvr::app::stress
