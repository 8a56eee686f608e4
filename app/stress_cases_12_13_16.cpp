// Hard cases 12, 13 and 16 of shared/HARD-CASES.md: RTVR gradients, the cubic ray-cell intersection, NaN and Inf
// voxels. The measured tables and the reasons for every failing row are in docs/stress.md (cases 12, 13, 16).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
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

// The code's own share of the shading error, method-free (reported): the scene-default Phong
// (ambient 0.25, diffuse 0.75, specular 0.25, headlight, two-sided, surface grey 0.9, lit colour
// min(1, rgb D + S)) at the code's direction against the exact normal, over random normals with
// |n.v| >= 0.1 (docs/shearwarp.md's "away from the silhouette": there a code can fall on the
// other side of n.v = 0). The image rows below show how much the method adds to it.
void gradient_code_shading(std::vector<Row>& rows, const Context& context) {
  const int n = context.quick ? 100000 : 1000000;
  const glm::dvec3 to_eye = glm::normalize(glm::dvec3(1.0, 2.0, 3.0));  // headlight: l = h = v
  for (const int bits : {12, 14}) {
    const voxellist::GradientCodec codec(bits);
    for (const int shininess : {1, 64}) {
      std::mt19937_64 rng(1250 + static_cast<unsigned>(bits));
      std::normal_distribution<double> normal;
      const auto shade = [&](glm::dvec3 nrm) {
        if (glm::dot(nrm, to_eye) < 0.0) nrm = -nrm;
        const double c = std::max(0.0, glm::dot(nrm, to_eye));
        return std::min(1.0, 0.9 * (0.25 + 0.75 * c) + 0.25 * std::pow(c, shininess));
      };
      double sum = 0.0, worst = 0.0;
      int kept = 0;
      for (int i = 0; i < n; ++i) {
        const double x = normal(rng);
        const double y = normal(rng);
        const double z = normal(rng);
        const glm::dvec3 dir = glm::normalize(glm::dvec3(x, y, z));
        if (std::abs(glm::dot(dir, to_eye)) < 0.1) continue;
        const double d =
            255.0 * std::abs(shade(glm::dvec3(codec.direction(codec.encode(glm::vec3(dir))))) - shade(dir));
        sum += d * d;
        worst = std::max(worst, d);
        ++kept;
      }
      const std::string setting =
          std::string(bits == 12 ? "12-bit octahedral" : "14-bit polar") + " shininess " + std::to_string(shininess);
      rows.push_back(report("-", setting, "shading_rmse_lsb", std::sqrt(sum / std::max(1, kept))));
      rows.push_back(report("-", setting, "shading_max_lsb", worst));
    }
  }
}

// The sphere distance field (phantom "sphere", iso |p| = 0.6) shaded with Phong at shininess 1
// (the broad lobe: "diffuse") and 64, seen obliquely. Reference: `raycast` (exact first hit of the
// trilinear interpolant, interpolated central-difference gradients): the same field and gradients,
// so what remains is shearwarp's own error (gradient codes, voxel-centre shading, nearest-neighbour
// splats, the warp). The RMSE is over the pixels the reference covers, less its silhouette (within
// 1 px of a coverage edge, HARD-CASES §2.1): over the whole image the background's zeros would
// dilute it by the covered fraction (about 10%). The gated RMSE is over the interior, the covered
// pixels more than 3 px from the silhouette: shearwarp's voxel-staircase outline, blurred by the
// bilinear warp, reaches 2-3 px past the reference's (a splat-position error, not a shading one);
// the 1 px §2.1 mask leaves that ring in, and its RMSE is reported beside.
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
    const std::vector<char> near_edge = c19::dilate(edge, image, image, 2);
    std::vector<char> interior(cover.size());
    for (std::size_t i = 0; i < keep.size(); ++i) {
      keep[i] = cover[i] && !edge[i];
      interior[i] = cover[i] && !near_edge[i];
    }
    const double limit = shininess == 1 ? 3.0 : 8.0;
    for (const int bits : {12, 14}) {
      const std::string s = setting + (bits == 12 ? "" : " 14-bit");
      const auto out = render_or_refuse(rows, scene, "shearwarp", {{"gradient_bits", bits}}, s, context);
      if (!out) continue;
      const KeptError e = kept_error(*out, *reference, keep);
      // The 12-bit code is the case; the 14-bit one is recorded beside it to show the code's share.
      const KeptError inner = kept_error(*out, *reference, interior);
      if (bits == 12)
        rows.push_back(at_most("shearwarp", s, "rmse_lsb_interior", inner.rmse_lsb, limit));
      else
        rows.push_back(report("shearwarp", s, "rmse_lsb_interior", inner.rmse_lsb));
      rows.push_back(report("shearwarp", s, "max_lsb_interior", inner.max_lsb));
      rows.push_back(at_most("shearwarp", s, "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
      rows.push_back(report("shearwarp", s, "rmse_lsb_covered_off_silhouette", e.rmse_lsb));
      rows.push_back(report("shearwarp", s, "max_lsb_covered_off_silhouette", e.max_lsb));
      rows.push_back(
          report("shearwarp", s, "rmse_lsb_whole_image", kept_error(*out, *reference, all_pixels(*out)).rmse_lsb));
      const std::vector<char> got = covered(*out, 0.5f);
      std::size_t differ = 0;
      for (std::size_t i = 0; i < got.size(); ++i) differ += got[i] != cover[i];
      rows.push_back(report(
          "shearwarp", s, "coverage_mismatch_%",
          100.0 * static_cast<double>(differ) / static_cast<double>(std::max<std::size_t>(1, c19::count(cover)))));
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
// interpolation at all. Gate: 0 LSB after rounding to 8 bits; the float difference is reported
// (shearwarp's 12-bit classification alone is up to 0.031 LSB). Rotated view (30, 20): RMSE <= 6 LSB.
void blob_mip(std::vector<Row>& rows, const Context& context) {
  const int n = context.quick ? 65 : 129;
  struct ViewSpec {
    std::string name;
    double azimuth, elevation, zoom;
  };
  const std::vector<ViewSpec> views = {{"blob axis", 0, 0, std::sqrt(3.0) * (n - 1) / n},
                                       {"blob rotated", 30, 20, 1.0}};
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
    rows.push_back(report("raycast", v.name, "rmse_lsb_vs_analytic",
                          kept_error(*reference, analytic, all_pixels(analytic)).rmse_lsb));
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
      rows.push_back(
          report(method, v.name, "rmse_lsb_vs_analytic", kept_error(*out, analytic, all_pixels(analytic)).rmse_lsb));
    }
  }
}

// Two Gaussian blobs on a float grid, a dimmer one (peak 0.6) in front of a brighter one (peak 1),
// LMIP threshold 0.3: LMIP must show the front blob wherever its maximum along the ray reaches the
// threshold, the back one elsewhere. Reference: analytic per ray (the blobs are far enough apart
// that each one's maximum along the ray is its own closed form to < 1e-2, the other's tail there), which decides the
// correct blob; a pixel picked the blob whose maximum its value is closer to. Pixels whose decision a small error could
// flip are left out (the analogue of silhouettes): a front maximum within 0.04 of the threshold, or two candidate
// maxima within 0.04 of each other, and their 1 px neighbours (below). Gate: 0 wrong pixels (100% correct).
void two_blob_lmip(std::vector<Row>& rows, const Context& context) {
  const int n = context.quick ? 64 : 96, image = context.quick ? 96 : 160;
  struct Blob {
    glm::dvec3 centre;
    double width, peak;
  };
  const std::array<Blob, 2> blobs = {Blob{{0.25, 0.1, 0.45}, 0.15, 0.6}, Blob{{-0.1, 0.0, -0.35}, 0.22, 1.0}};
  const double threshold = 0.3, margin = 0.04;
  Volume volume(glm::ivec3(n), ScalarType::kFloat32, glm::dvec3(2.0 / (n - 1)), glm::dvec3(-1.0));
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const glm::dvec3 p = glm::dvec3(-1.0) + glm::dvec3(i, j, k) * (2.0 / (n - 1));
        double s = 0.0;
        for (const Blob& b : blobs)
          s += b.peak * std::exp(-glm::dot(p - b.centre, p - b.centre) / (2.0 * b.width * b.width));
        volume.set_value(volume.index(i, j, k), s);
      }
  Scene scene = volume_scene(std::move(volume), "case 12 two blobs", image);
  scene.window = {0.0, 1.0};
  scene.mode = Mode::kLmip;
  scene.lmip.threshold = static_cast<float>(threshold);
  scene.transfer_function = grey_mip_tf();
  scene.camera.zoom = 2.0;  // the blobs fill the image's centre, not a tenth of it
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
        if (m[front] > threshold)
          expected[i] = static_cast<int>(front);
        else if (m[back] > threshold + margin)
          expected[i] = static_cast<int>(back);
      }
    // The decision edge is a discontinuity of the image, like a silhouette: pixels within 1 px of
    // a pixel with another label (undecidable counts as one) are left out, as HARD-CASES §2.1
    // leaves silhouettes out of max-error gates.
    std::vector<int> label = expected;
    for (int y = 0; y < image; ++y)
      for (int x = 0; x < image; ++x)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            const int u = std::clamp(x + dx, 0, image - 1), w = std::clamp(y + dy, 0, image - 1);
            if (expected[static_cast<std::size_t>(w) * image + u] != expected[static_cast<std::size_t>(y) * image + x])
              label[static_cast<std::size_t>(y) * image + x] = -1;
          }
    expected = label;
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
  gradient_code_shading(rows, context);
  sphere_shading(rows, context);
  blob_mip(rows, context);
  two_blob_lmip(rows, context);
  return rows;
}

// ---- case 13: the cubic of Marmitt et al. 2004 in the ray-cell intersection ----

using Long = long double;

// The trilinear interpolant of a cell's corners at cell-local (x, y, z), in long double, evaluated
// directly (not through the cubic's coefficients, so the reference also checks ray_cubic).
Long trilinear(const raycast::CellCorners& v, Long x, Long y, Long z) {
  const auto lerp = [](Long a, Long b, Long t) { return a + (b - a) * t; };
  const Long c00 = lerp(v[0], v[1], x), c10 = lerp(v[2], v[3], x), c01 = lerp(v[4], v[5], x), c11 = lerp(v[6], v[7], x);
  return lerp(lerp(c00, c10, y), lerp(c01, c11, y), z);
}

// The first two state changes (s >= iso flips) along origin + tau * direction, tau in [0, end],
// relative to `start_inside`. Brackets: 64 even samples plus the roots of the long-double cubic's
// derivative, so the interpolant is monotone between consecutive brackets (at most one change
// each) and a root pair of any separation above long double's resolution is seen; each change is
// bisected to 1e-19 cell.
struct RootPair {
  std::optional<Long> first, second;
};

RootPair reference_roots(const raycast::CellCorners& v, double iso, const std::array<Long, 3>& o,
                         const std::array<Long, 3>& d, Long end, bool start_inside) {
  const auto inside = [&](Long t) {
    return trilinear(v, o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]) >= Long(iso);
  };
  // s(tau) = sum of the trilinear monomials; only the derivative's roots are needed here.
  const Long a1 = Long(v[1]) - v[0], a2 = Long(v[2]) - v[0], a3 = Long(v[4]) - v[0];
  const Long a4 = Long(v[3]) - v[1] - v[2] + v[0], a5 = Long(v[5]) - v[1] - v[4] + v[0],
             a6 = Long(v[6]) - v[2] - v[4] + v[0];
  const Long a7 = Long(v[7]) - v[3] - v[5] - v[6] + v[1] + v[2] + v[4] - v[0];
  const Long c1 = a1 * d[0] + a2 * d[1] + a3 * d[2] + a4 * (o[0] * d[1] + o[1] * d[0]) +
                  a5 * (o[0] * d[2] + o[2] * d[0]) + a6 * (o[1] * d[2] + o[2] * d[1]) +
                  a7 * (o[0] * o[1] * d[2] + o[0] * o[2] * d[1] + o[1] * o[2] * d[0]);
  const Long c2 = a4 * d[0] * d[1] + a5 * d[0] * d[2] + a6 * d[1] * d[2] +
                  a7 * (o[0] * d[1] * d[2] + o[1] * d[0] * d[2] + o[2] * d[0] * d[1]);
  const Long c3 = a7 * d[0] * d[1] * d[2];
  std::vector<Long> at;
  for (int k = 0; k <= 64; ++k) at.push_back(end * k / 64);
  const Long qa = 3 * c3, qb = 2 * c2, qc = c1;
  if (qa != 0) {
    const Long disc = qb * qb - 4 * qa * qc;
    if (disc >= 0) {
      const Long root = std::sqrt(disc);
      at.push_back((-qb - root) / (2 * qa));
      at.push_back((-qb + root) / (2 * qa));
    }
  } else if (qb != 0) {
    at.push_back(-qc / qb);
  }
  at.erase(std::remove_if(at.begin(), at.end(), [&](Long t) { return !(t >= 0 && t <= end); }), at.end());
  std::sort(at.begin(), at.end());
  RootPair out;
  bool state = start_inside;
  for (std::size_t i = 0; i < at.size(); ++i) {
    if (inside(at[i]) == state) continue;
    Long lo = i ? at[i - 1] : at[0], hi = at[i];
    for (int it = 0; it < 100 && i; ++it) {
      const Long mid = (lo + hi) / 2;
      if (inside(mid) == state)
        lo = mid;
      else
        hi = mid;
    }
    (out.first ? out.second : out.first) = hi;
    if (out.second) break;
    state = !state;
  }
  return out;
}

// One ray through one cell: what the method found and what the reference found, on one parameter.
struct Trial {
  std::optional<double> method;
  RootPair reference;
  bool started = false;  // false: the trial was not set up (nothing to count)
};

struct Tally {
  std::size_t trials = 0, roots = 0, missed = 0, close_pairs = 0, spurious = 0, non_finite = 0;
  double max_dt = 0.0;
};

// Counts per HARD-CASES #13: a first root is missed when the method returns nothing or a root
// more than 1e-4 cell after it, counted only where the first root pair (the crossing in and back
// out) is at least 1e-4 cell apart; closer pairs are a tangency within the gate's resolution and
// are counted apart. |dt| is over the first roots the method did not miss (an early spurious root
// shows there). A root where the reference has none is counted as spurious (reported).
void tally(const Trial& t, Tally& out) {
  ++out.trials;
  if (t.method && !std::isfinite(*t.method)) ++out.non_finite;
  if (!t.reference.first) {
    out.spurious += t.method.has_value();
    return;
  }
  ++out.roots;
  const Long first = *t.reference.first;
  if (t.reference.second && *t.reference.second - first < Long(1e-4)) {
    ++out.close_pairs;
    return;
  }
  if (!t.method || Long(*t.method) > first + Long(1e-4)) {
    ++out.missed;
    return;
  }
  out.max_dt = std::max(out.max_dt, static_cast<double>(std::abs(Long(*t.method) - first)));
}

// The method as the ray caster calls it (first_hit_grid): corners less iso, cell-local origin.
std::optional<double> method_root(raycast::CellCorners v, double iso, const glm::dvec3& origin,
                                  const glm::dvec3& direction, double end, bool start_inside) {
  for (double& c : v) c -= iso;
  return raycast::first_state_change(raycast::ray_cubic(v, origin, direction), end, start_inside);
}

// A trial in one cell with a cell-local ray; the start state is the reference's at tau = 0 (the
// ray caster passes the state its previous cell ended in, which is the same).
Trial cell_trial(const raycast::CellCorners& v, double iso, const glm::dvec3& origin, const glm::dvec3& direction,
                 double end) {
  const std::array<Long, 3> o = {origin.x, origin.y, origin.z}, d = {direction.x, direction.y, direction.z};
  const bool start = trilinear(v, o[0], o[1], o[2]) >= Long(iso);
  Trial t;
  t.started = true;
  t.reference = reference_roots(v, iso, o, d, end, start);
  t.method = method_root(v, iso, origin, direction, end, start);
  return t;
}

// A point on face f (axis f / 2 at value f % 2) of the unit cell.
glm::dvec3 face_point(int f, double a, double b) {
  glm::dvec3 p;
  const int axis = f / 2;
  p[axis] = f % 2;
  p[(axis + 1) % 3] = a;
  p[(axis + 2) % 3] = b;
  return p;
}

void add_tally_rows(std::vector<Row>& rows, const std::string& setting, const Tally& t) {
  rows.push_back(at_most("-", setting, "missed_first_roots", static_cast<double>(t.missed), 0.0));
  rows.push_back(at_most("-", setting, "max_dt_cell", t.max_dt, 1e-4));
  rows.push_back(at_most("-", setting, "nan_results", static_cast<double>(t.non_finite), 0.0));
  rows.push_back(report("-", setting, "trials", static_cast<double>(t.trials)));
  rows.push_back(report("-", setting, "first_roots", static_cast<double>(t.roots)));
  rows.push_back(report("-", setting, "close_pairs_below_1e-4", static_cast<double>(t.close_pairs)));
  rows.push_back(report("-", setting, "spurious_roots", static_cast<double>(t.spurious)));
}

// Runs `make(i)` for i < count in parallel (each trial's inputs were drawn beforehand, in order,
// so the result does not depend on the thread count) and tallies in index order.
Tally run_trials(std::size_t count, const std::function<Trial(std::size_t)>& make) {
  std::vector<Trial> trials(count);
  const auto n = static_cast<std::ptrdiff_t>(count);
#pragma omp parallel for schedule(dynamic, 256)
  for (std::ptrdiff_t i = 0; i < n; ++i) trials[static_cast<std::size_t>(i)] = make(static_cast<std::size_t>(i));
  Tally t;
  for (const Trial& trial : trials)
    if (trial.started) tally(trial, t);
  return t;
}

// Random corner values in [0, 1], iso in [0.1, 0.9], and a ray from a random point on one face to
// a random point on another: the bulk of the test.
struct RandomCell {
  raycast::CellCorners v;
  double iso;
  glm::dvec3 entry, exit;
};

std::vector<RandomCell> random_cells(std::size_t count, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<RandomCell> cells(count);
  for (RandomCell& c : cells) {
    for (double& x : c.v) x = unit(rng);
    c.iso = 0.1 + 0.8 * unit(rng);
    const int f_in = static_cast<int>(rng() % 6);
    int f_out = static_cast<int>(rng() % 5);
    if (f_out >= f_in) ++f_out;
    const double a = unit(rng);
    const double b = unit(rng);
    c.entry = face_point(f_in, a, b);
    const double e = unit(rng);
    const double g = unit(rng);
    c.exit = face_point(f_out, e, g);
  }
  return cells;
}

Trial random_trial(const RandomCell& c) {
  const glm::dvec3 span = c.exit - c.entry;
  const double end = glm::length(span);
  if (!(end > 1e-9)) return {};
  return cell_trial(c.v, c.iso, c.entry, span / end, end);
}

// The trilinear interpolant of a grid as an analytic field, so that raycast-analytic (fixed-step
// sampling plus bisection, no cubic) draws exactly the surface raycast intersects with the cubic.
class TrilinearField final : public phantoms::AnalyticField {
 public:
  explicit TrilinearField(std::shared_ptr<const Volume> volume) : volume_(std::move(volume)) {}
  double value(const glm::dvec3& world) const override {
    const glm::ivec3 dims = volume_->dims();
    const glm::dvec3 p =
        glm::clamp((world - volume_->origin()) / volume_->spacing(), glm::dvec3(0.0), glm::dvec3(dims - 1));
    const glm::ivec3 c = glm::min(glm::ivec3(glm::floor(p)), dims - 2);
    const glm::dvec3 f = p - glm::dvec3(c);
    raycast::CellCorners v;
    for (int k = 0; k < 8; ++k)
      v[static_cast<std::size_t>(k)] = volume_->value(c.x + (k & 1), c.y + (k >> 1 & 1), c.z + (k >> 2));
    return static_cast<double>(trilinear(v, f.x, f.y, f.z));
  }
  std::string_view name() const override { return "trilinear"; }

 private:
  std::shared_ptr<const Volume> volume_;
};

// The ML iso-surface (41^3, iso 0.5, unshaded: the surface colour where a ray hits, so the image
// is the coverage and a missed root is a full-contrast pixel) by raycast, against raycast-analytic
// sampling the grid's trilinear interpolant at a fine step (0.05 quick, 0.02 full reference
// lengths) and bisecting: the same surface found without the cubic. Gate: Tight off silhouettes,
// the silhouette being the pixels within 1 px of the reference's coverage edge (HARD-CASES §2.1).
// Shaded, the two differ in the gradient (interpolated central differences against the
// interpolant's own derivative), which is not this case's business.
void ml_iso_image(std::vector<Row>& rows, const Context& context) {
  const int image = context.quick ? 96 : 192;
  Scene scene = scene_from({{"volume", {{"phantom", "marschner-lobb"}, {"size", 41}}},
                            {"mode", "iso"},
                            {"iso", {{"value", 0.5}}},
                            {"camera", {{"azimuth", 30}, {"elevation", 20}}},
                            {"image", {{"width", image}, {"height", image}}}},
                           "case 13 ML");
  const auto out = render_or_refuse(rows, scene, "raycast", nlohmann::json::object(), "ML iso", context);
  scene.analytic = std::make_shared<TrilinearField>(scene.volume);
  const double step = context.quick ? 0.05 : 0.02;
  const auto reference =
      render_or_refuse(rows, scene, "raycast-analytic", {{"step", step}}, "ML iso reference", context);
  if (!out || !reference) return;
  const std::vector<char> cover = covered(*reference, 0.5f);
  // Both Tight bounds off the silhouette: the image is two-valued, so one silhouette pixel on the
  // other side of the edge alone is 2.5 LSB of whole-image RMSE at 96^2 (reported beside).
  const std::vector<char> edge = silhouette(cover, image, image);
  std::vector<char> keep(edge.size());
  for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = !edge[i];
  const KeptError e = kept_error(*out, *reference, keep);
  rows.push_back(at_most("raycast", "ML iso", "rmse_lsb_off_silhouette", e.rmse_lsb, 1.0));
  rows.push_back(at_most("raycast", "ML iso", "max_lsb_off_silhouette", e.max_lsb, 3.0));
  rows.push_back(
      report("raycast", "ML iso", "rmse_lsb_whole_image", kept_error(*out, *reference, all_pixels(*out)).rmse_lsb));
  rows.push_back(at_most("raycast", "ML iso", "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
  const std::vector<char> got = covered(*out, 0.5f);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < got.size(); ++i) differ += got[i] != cover[i];
  rows.push_back(report("raycast", "ML iso", "coverage_mismatch_pixels", static_cast<double>(differ)));
}

std::vector<Row> cubic_intersection(const Context& context) {
  std::vector<Row> rows;
  const std::size_t bulk = context.quick ? 100000 : 1000000, group = context.quick ? 20000 : 100000;
  {
    const std::vector<RandomCell> cells = random_cells(bulk, 1301);
    add_tally_rows(rows, "random cells", run_trials(bulk, [&](std::size_t i) { return random_trial(cells[i]); }));
  }
  {
    // Leading coefficient ~ 0: the xyz coefficient a7 forced to ~1e-13 (the cubic degenerates to a
    // quadratic up to rounding), and every other ray axis-parallel (c3 = c2 = 0 exactly: linear).
    std::vector<RandomCell> cells = random_cells(group, 1302);
    std::mt19937_64 rng(1303);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    for (std::size_t i = 0; i < cells.size(); ++i) {
      auto& v = cells[i].v;
      const double a7 = 1e-13 * unit(rng);
      v[7] = a7 + v[3] + v[5] + v[6] - v[1] - v[2] - v[4] + v[0];
      if (i % 2) {
        const int axis = static_cast<int>(i / 2 % 3);
        cells[i].exit = cells[i].entry = face_point(2 * axis, cells[i].entry.x, cells[i].entry.y);
        cells[i].exit[axis] = 1.0;
      }
    }
    add_tally_rows(rows, "leading coefficient ~0",
                   run_trials(group, [&](std::size_t i) { return random_trial(cells[i]); }));
  }
  {
    // Near-double roots: s = a + b x y (independent of z), a ray from (0, 1, z0) along (1, -1, dz):
    // s = a + b u (1 - u) with u = x, largest at u = 1/2; iso = a + b (1/4 - e) puts the two roots
    // u = 1/2 +- sqrt(e) a chosen gap apart (1e-2 ... 1e-6 cell along the ray, and 0: tangent).
    struct Setup {
      double a, b, z0, dz, gap;
    };
    const std::array<double, 8> gaps = {1e-2, 1e-3, 3e-4, 1.2e-4, 1e-4 * 0.5, 1e-5, 1e-6, 0.0};
    std::vector<Setup> setups(group);
    std::mt19937_64 rng(1304);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (std::size_t i = 0; i < group; ++i) {
      setups[i].a = unit(rng);
      setups[i].b = 0.5 + 1.5 * unit(rng);
      setups[i].z0 = 0.3 + 0.4 * unit(rng);
      setups[i].dz = 0.4 * unit(rng) - 0.2;
      setups[i].gap = gaps[i % gaps.size()];
    }
    add_tally_rows(rows, "near-double roots", run_trials(group, [&](std::size_t i) {
                     const Setup& s = setups[i];
                     raycast::CellCorners v;
                     for (int k = 0; k < 8; ++k)
                       v[static_cast<std::size_t>(k)] = s.a + s.b * ((k & 1) && (k & 2) ? 1.0 : 0.0);
                     const glm::dvec3 d = glm::normalize(glm::dvec3(1.0, -1.0, s.dz));
                     const double half_u = 0.5 * s.gap * d.x;  // the gap along the ray, as a gap in u = x
                     return cell_trial(v, s.a + s.b * (0.25 - half_u * half_u), {0.0, 1.0, s.z0}, d, 1.0 / d.x);
                   }));
  }
  {
    // A root exactly on the face two cells share: s = a + b x over x in [0, 2] (dyadic a, b, so
    // iso = a + b is exact and s = iso exactly at x = 1), a ray along +x (slightly oblique)
    // through cell A (x in [0, 1]) then cell B. The root must be found once, at the face: at A's
    // exit (closed end) or, if A misses it, at B's entry (t = 0). Reference: tau = 1 / d.x.
    struct Setup {
      double a, b, y, z, dy, dz;
    };
    std::vector<Setup> setups(group);
    std::mt19937_64 rng(1305);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (Setup& s : setups) {
      s.a = static_cast<double>(rng() % 1024) / 1024.0;
      s.b = static_cast<double>(1 + rng() % 256) / 256.0;
      s.y = 0.35 + 0.3 * unit(rng);
      s.z = 0.35 + 0.3 * unit(rng);
      s.dy = 0.3 * unit(rng) - 0.15;
      s.dz = 0.3 * unit(rng) - 0.15;
    }
    add_tally_rows(rows, "root on a cell face", run_trials(group, [&](std::size_t i) {
                     const Setup& s = setups[i];
                     raycast::CellCorners a_cell, b_cell;
                     for (int k = 0; k < 8; ++k) {
                       a_cell[static_cast<std::size_t>(k)] = s.a + s.b * (k & 1);
                       b_cell[static_cast<std::size_t>(k)] = s.a + s.b * (1 + (k & 1));
                     }
                     const double iso = s.a + s.b;
                     const glm::dvec3 d = glm::normalize(glm::dvec3(1.0, s.dy, s.dz));
                     const glm::dvec3 o(0.0, s.y, s.z);
                     const double t_face = 1.0 / d.x;  // the DDA's t_max.x for this cell
                     Trial t;
                     t.started = true;
                     t.reference.first = 1.0L / Long(d.x);
                     t.method = method_root(a_cell, iso, o, d, t_face, false);
                     if (!t.method) {
                       const glm::dvec3 local = o + t_face * d - glm::dvec3(1.0, 0.0, 0.0);
                       if (auto tau = method_root(b_cell, iso, local, d, t_face, false)) t.method = t_face + *tau;
                     }
                     return t;
                   }));
  }
  {
    // A corner value equal to iso, the ray starting at that corner into the cell: s = iso at
    // tau = 0 exactly, inside under s >= iso; the first change is where s falls below iso.
    std::vector<RandomCell> cells = random_cells(group, 1306);
    std::mt19937_64 rng(1307);
    std::uniform_real_distribution<double> unit(0.05, 1.0);
    for (RandomCell& c : cells) {
      c.iso = c.v[0];
      c.entry = glm::dvec3(0.0);
      const double x = unit(rng);
      const double y = unit(rng);
      const double z = unit(rng);
      const glm::dvec3 d = glm::normalize(glm::dvec3(x, y, z));
      c.exit = d / std::max({d.x, d.y, d.z});
    }
    add_tally_rows(rows, "corner value equal to iso",
                   run_trials(group, [&](std::size_t i) { return random_trial(cells[i]); }));
  }
  {
    // A far ray origin: the random cells' rays started 1e3, 1e6 or 1e9 cells back along the ray
    // from a cell at index (37, 12, 5). The method works as the ray caster does: the cell's entry
    // t0 from the slabs in double, the cell-local origin o + t0 d - cell, the hit t0 + tau. The
    // reference does the same in long double.
    const std::vector<RandomCell> cells = random_cells(group, 1308);
    const glm::dvec3 cell(37.0, 12.0, 5.0);
    add_tally_rows(
        rows, "far ray origin", run_trials(group, [&](std::size_t i) {
          const RandomCell& c = cells[i];
          const glm::dvec3 span = c.exit - c.entry;
          if (!(glm::length(span) > 1e-9)) return Trial{};
          const glm::dvec3 d = span / glm::length(span);
          const double distance = std::array<double, 3>{1e3, 1e6, 1e9}[i % 3];
          const glm::dvec3 o = cell + c.entry - distance * d;
          double t0 = -std::numeric_limits<double>::infinity(), t1 = std::numeric_limits<double>::infinity();
          Long l0 = -std::numeric_limits<Long>::infinity(), l1 = std::numeric_limits<Long>::infinity();
          for (int a = 0; a < 3; ++a) {
            if (d[a] == 0.0) continue;
            const double near_face = cell[a] + (d[a] > 0 ? 0.0 : 1.0), far_face = cell[a] + (d[a] > 0 ? 1.0 : 0.0);
            t0 = std::max(t0, (near_face - o[a]) / d[a]);
            t1 = std::min(t1, (far_face - o[a]) / d[a]);
            l0 = std::max(l0, (Long(near_face) - o[a]) / d[a]);
            l1 = std::min(l1, (Long(far_face) - o[a]) / d[a]);
          }
          if (!(t1 > t0) || !(l1 > l0)) return Trial{};
          const std::array<Long, 3> lo = {o.x + l0 * d.x - cell.x, o.y + l0 * d.y - cell.y, o.z + l0 * d.z - cell.z};
          const std::array<Long, 3> ld = {d.x, d.y, d.z};
          const bool start = trilinear(c.v, lo[0], lo[1], lo[2]) >= Long(c.iso);
          Trial t;
          t.started = true;
          t.reference = reference_roots(c.v, c.iso, lo, ld, l1 - l0, start);
          if (t.reference.first) t.reference.first = *t.reference.first + l0;
          if (t.reference.second) t.reference.second = *t.reference.second + l0;
          if (auto tau = method_root(c.v, c.iso, o + t0 * d - cell, d, t1 - t0, start)) t.method = t0 + *tau;
          return t;
        }));
  }
  ml_iso_image(rows, context);
  return rows;
}

// ---- case 16: NaN, Inf and huge values ----

// Renders, recording a refusal as a report row and any other exception as a failing row (a method
// that throws on non-finite voxels fails this case; it must not end the whole run).
std::optional<Image> render_guarded(std::vector<Row>& rows, const Scene& scene, const std::string& method,
                                    const std::string& setting, const Context& context) {
  try {
    return render_or_refuse(rows, scene, method, nlohmann::json::object(), setting, context);
  } catch (const std::exception& e) {
    Row r = at_most(method, setting, "exception", 1.0, 0.0);
    r.note = e.what();
    rows.push_back(std::move(r));
  }
  return std::nullopt;
}

// The float Marschner-Lobb grid (41^3) with, at seeded random voxels, 0.1% NaN, 0.1% +-Inf, 0.05%
// +-1e38 and 0.1% denormals (+-k * the smallest denormal, k < 2^20). Reference: the same method's
// render of the sanitised volume, the float grid normalised_samples makes under the documented
// policy (NaN -> 0, +Inf -> 1, -Inf -> 0, finite values windowed and clamped; docs/optical-model.md),
// drawn with the window [0, 1]: a method that sanitises as documented draws the two identically.
// Two windows: ML's nominal [0, 1] (what a phantom scene uses; 1e38 clamps to 1) and, full run
// only, the data's finite range [-1e38, 1e38], where every ML value normalises to 0.5 (a range
// that breaks a float max - min). Modes dvr, mip and iso (shaded), each on every method that draws
// it. Gate (HARD-CASES #16): 0 NaN pixels, max <= 1 LSB.
std::vector<Row> non_finite_voxels(const Context& context) {
  const int image = context.quick ? 64 : 128;
  Volume dirty = phantoms::make_phantom("marschner-lobb", 41).volume;
  {
    std::mt19937_64 rng(1601);
    const std::size_t count = dirty.voxel_count();
    const auto pick = [&] { return static_cast<std::size_t>(rng() % count); };
    for (std::size_t i = 0; i < count / 1000; ++i) dirty.set_value(pick(), std::numeric_limits<double>::quiet_NaN());
    for (std::size_t i = 0; i < count / 1000; ++i)
      dirty.set_value(pick(),
                      i % 2 ? -std::numeric_limits<double>::infinity() : std::numeric_limits<double>::infinity());
    for (std::size_t i = 0; i < count / 2000; ++i) dirty.set_value(pick(), i % 2 ? -1e38 : 1e38);
    for (std::size_t i = 0; i < count / 1000; ++i) {
      const double k = static_cast<double>(1 + rng() % (1u << 20));
      dirty.set_value(pick(), (i % 2 ? -k : k) * static_cast<double>(std::numeric_limits<float>::denorm_min()));
    }
  }
  const auto dirty_volume = std::make_shared<const Volume>(std::move(dirty));
  std::vector<Row> rows;
  rows.push_back(report("-", "", "nan_voxels", static_cast<double>(dirty_volume->range().nan_count)));
  rows.push_back(
      report("-", "", "inf_voxels",
             static_cast<double>(dirty_volume->range().pos_inf_count + dirty_volume->range().neg_inf_count)));
  struct WindowSpec {
    std::string name;
    ValueWindow window;
  };
  std::vector<WindowSpec> windows = {{"nominal window", {0.0, 1.0}}};
  if (!context.quick) windows.push_back({"data window", {dirty_volume->range().min, dirty_volume->range().max}});
  const TransferFunction dvr_tf({{0.0, {0, 0, 0, 0}},
                                 {0.45, {0.2, 0.4, 1.0, 0.0}},
                                 {0.5, {1.0, 0.9, 0.5, 0.3}},
                                 {0.55, {0.2, 0.4, 1.0, 0.05}},
                                 {1.0, {1.0, 0.2, 0.1, 0.6}}});
  for (const WindowSpec& w : windows) {
    const std::vector<float> clean_values = normalised_samples(*dirty_volume, w.window);
    Volume clean(dirty_volume->dims(), ScalarType::kFloat32, dirty_volume->spacing(), dirty_volume->origin());
    for (std::size_t i = 0; i < clean_values.size(); ++i) clean.set_value(i, clean_values[i]);
    Scene dirty_scene = volume_scene(*dirty_volume, "case 16 dirty", image);
    dirty_scene.window = w.window;
    Scene clean_scene = volume_scene(std::move(clean), "case 16 sanitised", image);
    clean_scene.window = {0.0, 1.0};
    for (Scene* scene : {&dirty_scene, &clean_scene}) {
      scene->camera.azimuth_deg = 30;
      scene->camera.elevation_deg = 20;
      scene->shading.enabled = true;
    }
    for (const Mode mode : {Mode::kDvr, Mode::kMip, Mode::kIso}) {
      const std::string setting = w.name + (mode == Mode::kDvr ? " dvr" : mode == Mode::kMip ? " mip" : " iso");
      for (Scene* scene : {&dirty_scene, &clean_scene}) {
        scene->mode = mode;
        scene->transfer_function = mode == Mode::kMip ? grey_mip_tf() : dvr_tf;
      }
      for (const std::string& method : volume_methods()) {
        const auto out = render_guarded(rows, dirty_scene, method, setting, context);
        if (!out) continue;
        rows.push_back(at_most(method, setting, "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
        const auto reference = render_guarded(rows, clean_scene, method, setting + " sanitised", context);
        if (!reference) continue;
        rows.push_back(at_most(method, setting, "max_lsb_vs_sanitised",
                               kept_error(*out, *reference, all_pixels(*out)).max_lsb, 1.0));
        // The corruption shows: against the uncorrupted grid the image differs (so the gate above
        // is not met by a method that ignores the voxels' values).
        if (method == "raycast" && w.name == "nominal window") {
          Scene original = clean_scene;
          original.volume = std::make_shared<const Volume>(phantoms::make_phantom("marschner-lobb", 41).volume);
          if (const auto plain = render_guarded(rows, original, method, setting + " uncorrupted", context))
            rows.push_back(
                report(method, setting, "max_lsb_vs_uncorrupted", kept_error(*out, *plain, all_pixels(*out)).max_lsb));
        }
      }
    }
  }
  return rows;
}
}  // namespace

void register_cases_12_13_16() {
  register_case(12, "RTVR 12-bit gradients, LUT shading", rtvr_gradients);
  register_case(13, "cubic ray-cell intersection", cubic_intersection);
  register_case(16, "NaN, Inf and huge voxel values", non_finite_voxels);
}

}  // namespace hvr::app::stress
