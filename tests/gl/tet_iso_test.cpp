// tet-iso against tet-raycast (iso mode, vertex normals), against the exact first crossing of the
// mesh's piecewise-linear field computed here per ray (plain and as the paper blends it), and
// against the analytic plane of a linear field; the interval index against the naive scan;
// weights, thread count, options, refusals and GL resources.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>

#include <gtest/gtest.h>

#include "core/metrics.h"
#include "core/phantoms/tet_phantoms.h"
#include "gl/errors.h"
#include "gl/tet_interval_index.h"
#include "gl/tet_iso_renderer.h"
#include "raycast/ray_march.h"
#include "tests/support/expect.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;
using test::split_error;
using test::Split;

Scene phantom_mesh_scene(const nlohmann::json& mesh, int image, float iso, bool shaded,
                         const nlohmann::json& camera = nlohmann::json::object()) {
  nlohmann::json doc = {{"mesh", mesh},
                        {"mode", "iso"},
                        {"iso", {{"value", iso}}},
                        {"image", {{"width", image}, {"height", image}}},
                        {"camera", camera}};
  if (shaded) doc["shading"] = {{"model", "phong"}};
  return parse_scene(doc, "<test>", ".");
}

// A scene around an in-memory mesh, window [lo, hi].
Scene own_mesh_scene(TetMesh mesh, double lo, double hi, int image, float iso, bool shaded) {
  Scene s;
  s.file = "<test>";
  s.window = ValueWindow{lo, hi};
  s.mesh = std::make_shared<TetMesh>(std::move(mesh));
  s.volume_name = "hand-made";
  s.width = image;
  s.height = image;
  s.mode = Mode::kIso;
  s.iso_value = iso;
  s.shading.enabled = shaded;
  return s;
}

Image render_iso(const Scene& scene, const nlohmann::json& options = nlohmann::json::object(),
                 FrameStats* stats_out = nullptr, int threads = 0, const std::string& context = "auto") {
  gl::register_methods();
  MethodOptions mo;
  mo.json = options;
  mo.threads = threads;
  mo.gl = context;
  auto r = make_renderer("tet-iso", mo);
  r->prepare(scene);
  FrameStats stats;
  Image image = r->render(scene.view(), stats);
  if (stats_out) *stats_out = stats;
  return image;
}

Image render_raycast(const Scene& scene) { return test::render(scene, "tet-raycast", {{"normals", "vertex"}}); }

// The four phantom families of the issue, small enough for a test.
struct Phantom {
  const char* name;
  nlohmann::json mesh;
};
const Phantom kPhantoms[] = {
    {"structured-5", {{"phantom", "structured"}, {"size", 9}, {"split", 5}}},
    {"structured-6", {{"phantom", "structured"}, {"size", 9}, {"split", 6}}},
    {"delaunay-ball", {{"phantom", "delaunay-ball"}, {"points", 2000}}},
    {"irregular", {{"phantom", "irregular"}, {"size", 5}}},
};

// ---- the exact first crossing, per ray ----

// The ray's stretch inside a cell, [t_in, t_out], or false: clipped by the four face planes.
bool clip_to_cell(const TetMesh& m, std::size_t cell, const Ray& ray, double& t_in, double& t_out) {
  const auto& t = m.tets[cell];
  t_in = -INFINITY;
  t_out = INFINITY;
  for (int i = 0; i < 4; ++i) {
    const glm::dvec3 a = m.points[t[(i + 1) % 4]], b = m.points[t[(i + 2) % 4]], c = m.points[t[(i + 3) % 4]];
    glm::dvec3 n = glm::cross(b - a, c - a);
    if (glm::dot(n, m.points[t[i]] - a) > 0.0) n = -n;  // outward
    const double denom = glm::dot(n, ray.direction), dist = glm::dot(n, ray.origin - a);
    if (denom == 0.0) {
      if (dist > 0.0) return false;
      continue;
    }
    const double th = -dist / denom;
    if (denom < 0.0) t_in = std::max(t_in, th);
    else t_out = std::min(t_out, th);
  }
  return t_out > t_in;
}

// The optical model's iso mode on the piecewise-linear field: the first change of inside-ness
// (clamp(s) >= iso) along the ray, exact per cell. Unlike tet-raycast, a ray that re-enters a
// non-convex mesh in the other state counts the re-entry as the change (what tet-iso shows, see
// NonConvexMeshAgreesExceptAcrossGaps). Shaded with the vertex gradients interpolated at the hit,
// or with `faces_blended` as 004 §4.1 does: the colours lit at the crossing cell's entry and exit,
// blended with the crossing's weight q between them.
Image exact_iso(const Scene& scene, const View& view, bool faces_blended = false) {
  const TetMesh& m = *scene.mesh;
  const TetBvh bvh(m);
  const std::vector<glm::dvec3> g = vertex_gradients(m);
  const double width = scene.window.hi - scene.window.lo;
  raycast::MarchSettings settings;
  settings.shading = scene.shading.enabled;
  settings.phong = scene.shading;
  settings.light_to_world = light_to_world(view, scene.shading);
  const double iso = scene.iso_value;
  auto inside = [&](double s) { return std::clamp(s, 0.0, 1.0) >= iso; };
  Image image(view.width, view.height, scene.background);
  struct Segment {
    double t_in, t_out, s_in, s_out;
    std::size_t cell;
  };
  std::vector<Segment> segments;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      segments.clear();
      bvh.for_each_cell_on_ray(ray.origin, ray.direction, 0.0, 1e30, [&](std::size_t c) {
        double t0, t1;
        if (!clip_to_cell(m, c, ray, t0, t1)) return;
        const CellLinear f = cell_linear(m, c);
        segments.push_back({t0, t1, scene.window.normalise(f.at(ray.origin + t0 * ray.direction)),
                            scene.window.normalise(f.at(ray.origin + t1 * ray.direction)), c});
      });
      if (segments.empty()) continue;
      std::sort(segments.begin(), segments.end(), [](const Segment& a, const Segment& b) { return a.t_in < b.t_in; });
      const bool start = inside(segments[0].s_in);
      const Segment* hit = nullptr;
      double t_hit = 0.0;
      for (const Segment& s : segments) {
        if (inside(s.s_in) != start) {
          hit = &s;
          t_hit = s.t_in;
          break;
        }
        if (inside(s.s_out) != start) {
          hit = &s;
          t_hit = s.t_in + (iso - s.s_in) / (s.s_out - s.s_in) * (s.t_out - s.t_in);
          break;
        }
      }
      if (!hit) continue;
      auto lit = [&](double t) {
        const glm::dvec4 b = barycentric(m, hit->cell, ray.origin + t * ray.direction);
        glm::dvec3 grad(0.0);
        for (int i = 0; i < 4; ++i) grad += b[i] * g[m.tets[hit->cell][static_cast<std::size_t>(i)]];
        if (!settings.shading) return scene.iso_color;
        return raycast::shade(scene.iso_color, glm::vec3(grad / (width > 0 ? width : 1.0)), glm::vec3(-ray.direction),
                              settings);
      };
      glm::vec3 c = lit(t_hit);
      if (faces_blended) {
        const double q = (t_hit - hit->t_in) / (hit->t_out - hit->t_in);
        c = glm::vec3((1.0 - q) * glm::dvec3(lit(hit->t_in)) + q * glm::dvec3(lit(hit->t_out)));
      }
      image.at(x, y) = glm::vec4(c, 1.0f);
    }
  return image;
}

// Per pixel (row-major): does the ray leave the mesh and meet it again?
std::vector<bool> rays_with_gaps(const Scene& scene, const View& view) {
  const TetMesh& m = *scene.mesh;
  const TetBvh bvh(m);
  std::vector<bool> gaps(static_cast<std::size_t>(view.width) * view.height, false);
  std::vector<std::pair<double, double>> stretches;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      stretches.clear();
      bvh.for_each_cell_on_ray(ray.origin, ray.direction, 0.0, 1e30, [&](std::size_t c) {
        double t0, t1;
        if (clip_to_cell(m, c, ray, t0, t1)) stretches.emplace_back(t0, t1);
      });
      std::sort(stretches.begin(), stretches.end());
      double end = -INFINITY;
      for (const auto& [t0, t1] : stretches) {
        if (end > -INFINITY && t0 > end + 1e-9) gaps[static_cast<std::size_t>(y) * view.width + x] = true;
        end = std::max(end, t1);
      }
    }
  return gaps;
}

// Pixels whose coverage (alpha > 0.5) differs, counted where the truth's 3x3 neighbourhood is all
// covered or all empty: off the surface's outline, where a pixel centre within rounding of an
// edge may go either way.
// `skip`: pixels (row-major) left out.
std::size_t coverage_mismatches(const Image& a, const Image& truth, const std::vector<bool>& skip = {}) {
  std::size_t n = 0;
  for (int y = 0; y < truth.height(); ++y)
    for (int x = 0; x < truth.width(); ++x) {
      if (!skip.empty() && skip[static_cast<std::size_t>(y) * truth.width() + x]) continue;
      int covered = 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = std::clamp(x + dx, 0, truth.width() - 1), yy = std::clamp(y + dy, 0, truth.height() - 1);
          covered += truth.at(xx, yy).a > 0.5f;
        }
      if (covered != 0 && covered != 9) continue;
      n += (a.at(x, y).a > 0.5f) != (truth.at(x, y).a > 0.5f);
    }
  return n;
}

std::size_t covered_pixels(const Image& a) {
  return static_cast<std::size_t>(std::count_if(a.pixels().begin(), a.pixels().end(), [](const glm::vec4& p) { return p.a > 0.5f; }));
}

std::string describe(const std::string& what, const Split& e, std::size_t mismatches) {
  char text[256];
  std::snprintf(text, sizeof text, "%s: RMSE %.3f LSB, interior max %.2f LSB, %zu coverage mismatches", what.c_str(),
                e.rmse_lsb, e.interior_max_lsb, mismatches);
  return text;
}

// ---- the interval index ----

// Normalised values and cells of a phantom, as tet-iso prepares them.
struct Cells {
  std::vector<float> s;
  std::vector<std::array<std::uint32_t, 4>> tets;
};
Cells phantom_cells(const nlohmann::json& mesh) {
  const Scene scene = phantom_mesh_scene(mesh, 8, 0.5f, false);
  Cells c;
  for (const double v : scene.mesh->values) c.s.push_back(static_cast<float>(scene.window.normalise(v)));
  c.tets = scene.mesh->tets;
  return c;
}

// Iso-values that probe the index's edges: every distinct vertex value (at most 300 of them) and
// its float neighbours, midpoints, the range ends and values outside [0, 1].
std::vector<float> probe_values(const std::vector<float>& s) {
  std::set<float> distinct(s.begin(), s.end());
  std::vector<float> all(distinct.begin(), distinct.end());
  std::vector<float> probes = {0.0f, 1.0f, -0.25f, 1.25f, 0.5f, std::nextafter(1.0f, 0.0f), std::nextafter(0.0f, 1.0f)};
  const std::size_t stride = std::max<std::size_t>(1, all.size() / 300);
  for (std::size_t i = 0; i < all.size(); i += stride) {
    probes.push_back(all[i]);
    probes.push_back(std::nextafter(all[i], -1.0f));
    probes.push_back(std::nextafter(all[i], 2.0f));
    if (i + 1 < all.size()) probes.push_back(0.5f * (all[i] + all[i + 1]));
  }
  return probes;
}

TEST(TetIso, IntervalIndexReturnsExactlyTheNaiveCells) {
  std::vector<std::pair<std::string, Cells>> meshes;
  for (const Phantom& p : kPhantoms) meshes.emplace_back(p.name, phantom_cells(p.mesh));
  // Random values, with repeats and values outside the window (clamped by the optical model),
  // on the structured cells: every interval boundary and clamp case the phantoms may miss.
  Cells random = phantom_cells(kPhantoms[1].mesh);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> level(-3, 23);
  for (float& v : random.s) v = static_cast<float>(level(rng)) / 20.0f;  // -0.15 .. 1.15 in steps of 1/20
  meshes.emplace_back("random levels", random);
  std::size_t checked = 0;
  for (const auto& [name, c] : meshes)
    for (const int k : {1, 3, 20, 64, 1000}) {
      const gl::TetIntervalIndex index(c.s, c.tets, k);
      for (const float iso : probe_values(c.s)) {
        const auto q = index.query(c.s, c.tets, iso);
        const auto naive = gl::crossing_cells_naive(c.s, c.tets, iso, 1);
        ASSERT_EQ(q.cells, naive) << name << ", K " << k << ", iso " << iso;
        EXPECT_GE(q.candidates, q.cells.size());
        ++checked;
      }
      // Each stream holds exactly the cells whose clamped range meets its interval (bins of
      // floor(s K), the last one closed): the paper's bit definition.
      for (int i = 0; i < k; i += std::max(1, k / 16)) {
        std::vector<std::uint32_t> expected;
        for (std::uint32_t cell = 0; cell < c.tets.size(); ++cell) {
          float lo = 2.0f, hi = -1.0f;
          for (const auto v : c.tets[cell]) {
            lo = std::min(lo, std::clamp(c.s[v], 0.0f, 1.0f));
            hi = std::max(hi, std::clamp(c.s[v], 0.0f, 1.0f));
          }
          auto bin = [k](float v) { return std::min(k - 1, static_cast<int>(std::floor(double(v) * k))); };
          if (bin(lo) <= i && i <= bin(hi)) expected.push_back(cell);
        }
        EXPECT_EQ(index.decode(i), expected) << name << ", K " << k << ", interval " << i;
      }
    }
  EXPECT_GT(checked, 5000u);
}

TEST(TetIso, NaiveScanIsTheSameWhateverTheThreadCount) {
  const Cells c = phantom_cells(kPhantoms[2].mesh);
  for (const float iso : {0.2f, 0.5f, 0.8f}) {
    const auto one = gl::crossing_cells_naive(c.s, c.tets, iso, 1);
    EXPECT_FALSE(one.empty());
    EXPECT_TRUE(std::is_sorted(one.begin(), one.end()));
    for (const int threads : {2, 3, 7}) EXPECT_EQ(gl::crossing_cells_naive(c.s, c.tets, iso, threads), one) << threads;
  }
}

// ---- images ----

// The implementation is exact: what the GPU draws is, to float rounding, the paper's image
// computed here in double (the crossing cell's entry and exit lit and blended with q). Measured:
// interior max <= 0.11 LSB, RMSE <= 0.007 LSB over all phantoms and iso-values, no coverage
// mismatch. Gate: 1 LSB interior max (float rasterisation of the face values and gradients), 0.1
// LSB RMSE, no coverage mismatch off the outline.
TEST(TetIso, DrawsThePapersBlendExactly) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const Phantom& p : kPhantoms)
    for (const float iso : {0.3f, 0.5f, 0.7f}) {
      const Scene scene = phantom_mesh_scene(p.mesh, 96, iso, true, {{"azimuth", 30}, {"elevation", 20}});
      const Image a = render_iso(scene);
      const Image paper = exact_iso(scene, scene.view(), true);
      const Split e = split_error(a, paper);
      const std::size_t mismatches = coverage_mismatches(a, paper);
      const std::string where = describe(std::string(p.name) + " iso " + std::to_string(iso), e, mismatches);
      EXPECT_EQ(a.non_finite_count(), 0u) << where;
      EXPECT_LE(e.interior_max_lsb, 1.0) << where;
      EXPECT_LE(e.rmse_lsb, 0.1) << where;
      EXPECT_EQ(mismatches, 0u) << where;
      EXPECT_GT(covered_pixels(paper), 500u) << where << ": the surface must be seen";
    }
}

// Against the reference. Coverage is exact off the outline (the same first crossing). Colour
// differs by what 004 §4.1 does: it blends the colours lit at the two faces, the reference shades
// the gradient interpolated at the crossing; Phong is not linear in the normal, most where the
// normal turns fast and in the highlight (DrawsThePapersBlendExactly shows that this is all of
// the error). Measured (96^2, iso 0.3 / 0.5 / 0.7, an orthographic and a perspective view), RMSE /
// interior max in LSB: structured-5 0.37-0.80 / 37; structured-6 0.11-0.41 / 29; delaunay-ball
// 1.4-2.5 / 91; irregular 7.6-13.2 / 148 (its vertex gradients cancel at every interior vertex,
// 12 or 24 cells pulling symmetrically, so the normal comes from the boundary and turns fast;
// docs/tet-iso.md). Gates, RMSE: 1.0, 0.5, 3.5, 16 LSB; no coverage mismatch. The interior max
// is not gated: it is one highlight pixel's blend, which the RMSE bounds on average.
class TetIsoPhantoms : public ::testing::TestWithParam<std::tuple<int, int>> {};

TEST_P(TetIsoPhantoms, MatchesTetRaycast) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const auto [phantom, view] = GetParam();
  const Phantom& p = kPhantoms[phantom];
  const nlohmann::json cameras[] = {{{"azimuth", 30}, {"elevation", 20}},
                                    {{"azimuth", -110}, {"elevation", -35}, {"projection", "perspective"}}};
  const double rmse_gate[] = {1.0, 0.5, 3.5, 16.0};
  for (const float iso : {0.3f, 0.5f, 0.7f}) {
    const Scene scene = phantom_mesh_scene(p.mesh, 96, iso, true, cameras[view]);
    const Image a = render_iso(scene);
    const Image reference = render_raycast(scene);
    const Split e = split_error(a, reference);
    const std::size_t mismatches = coverage_mismatches(a, reference);
    const std::string where = describe(std::string(p.name) + " view " + std::to_string(view) + " iso " + std::to_string(iso), e, mismatches);
    std::printf("measured %s\n", where.c_str());
    EXPECT_EQ(a.non_finite_count(), 0u) << where;
    EXPECT_LE(e.rmse_lsb, rmse_gate[phantom]) << where;
    EXPECT_EQ(mismatches, 0u) << where;
    EXPECT_GT(covered_pixels(reference), 500u) << where << ": the surface must be seen";
  }
}

INSTANTIATE_TEST_SUITE_P(Phantoms, TetIsoPhantoms, ::testing::Combine(::testing::Range(0, 4), ::testing::Range(0, 2)));

// The weights are what makes the surface smooth (004 Figure 9): with one half each, the cells'
// faces show. Measured against tet-raycast (96^2, iso 0.3 / 0.5 / 0.7), RMSE equal / interpolated:
// structured-5 4.6-5.0x, structured-6 6.8-9.0x, delaunay-ball 1.8-2.3x. Gate: 1.5x. (Not on the
// irregular phantom, whose vertex gradients cancel: see MatchesTetRaycast.)
TEST(TetIso, EqualWeightsAreMeasurablyWorse) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (int phantom = 0; phantom < 3; ++phantom)
    for (const float iso : {0.3f, 0.5f, 0.7f}) {
      const Scene scene = phantom_mesh_scene(kPhantoms[phantom].mesh, 96, iso, true, {{"azimuth", 30}, {"elevation", 20}});
      const Image reference = render_raycast(scene);
      const double interpolated = split_error(render_iso(scene), reference).rmse_lsb;
      const double equal = split_error(render_iso(scene, {{"weights", "equal"}}), reference).rmse_lsb;
      std::printf("measured %s iso %.1f: RMSE interpolated %.3f, equal %.3f LSB (%.1fx)\n", kPhantoms[phantom].name, iso,
                  interpolated, equal, equal / interpolated);
      EXPECT_GE(equal, 1.5 * interpolated) << kPhantoms[phantom].name << " iso " << iso;
    }
}

// A linear field's iso-surface is a plane: a pixel is covered exactly when its ray's stretch in
// the box [-1, 1]^3 starts and ends on opposite sides of it, and the normal is constant, so the
// colour is one Phong evaluation. Checked on every pixel whose crossing is not within 1e-3 (world)
// of the box's surface (the plane polygon's outline, where rounding decides): 9 210 to all 9 216
// pixels, the exact axis view (faces edge-on) included. Measured: no coverage mismatch, colour
// max < 0.001 LSB. Gates: no mismatch; colour 0.5 LSB (the gradients are floats on the GPU).
TEST(TetIso, LinearFieldGivesExactCoverage) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const nlohmann::json mesh = {{"phantom", "structured"}, {"size", 9}, {"split", 6}, {"field", "linear"}};
  const nlohmann::json cameras[] = {{{"azimuth", 30}, {"elevation", 20}},
                                    {{"azimuth", 0}, {"elevation", 0}},
                                    {{"azimuth", -40}, {"elevation", 35}, {"projection", "perspective"}}};
  for (const nlohmann::json& camera : cameras)
    for (const float iso : {0.3f, 0.5f, 0.62f})
      for (const bool shaded : {false, true}) {
        const Scene scene = phantom_mesh_scene(mesh, 96, iso, shaded, camera);
        const View view = scene.view();
        const Image a = render_iso(scene);
        raycast::MarchSettings settings;
        settings.shading = shaded;
        settings.phong = scene.shading;
        settings.light_to_world = light_to_world(view, scene.shading);
        const glm::dvec3 grad(1.0, 2.0, 3.0);  // x + 2y + 3z
        std::size_t mismatches = 0, checked = 0, covered = 0;
        double colour_max = 0.0;
        for (int y = 0; y < view.height; ++y)
          for (int x = 0; x < view.width; ++x) {
            const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
            double t0 = -INFINITY, t1 = INFINITY;
            for (int k = 0; k < 3; ++k) {
              if (ray.direction[k] == 0.0) {
                if (std::abs(ray.origin[k]) > 1.0) t1 = -INFINITY;  // parallel to the slab, outside it
                continue;
              }
              double ta = (-1.0 - ray.origin[k]) / ray.direction[k], tb = (1.0 - ray.origin[k]) / ray.direction[k];
              if (ta > tb) std::swap(ta, tb);
              t0 = std::max(t0, ta);
              t1 = std::min(t1, tb);
            }
            bool expected = false;
            if (t1 > t0) {
              auto s = [&](double t) { return scene.window.normalise(glm::dot(grad, ray.origin + t * ray.direction)); };
              const double s0 = s(t0), s1 = s(t1);
              expected = (s0 >= iso) != (s1 >= iso);
              if (expected) {
                const double t_hit = t0 + (iso - s0) / (s1 - s0) * (t1 - t0);
                if (t_hit - t0 < 1e-3 || t1 - t_hit < 1e-3) continue;
              } else if (std::abs(s0 - iso) < 1e-4 || std::abs(s1 - iso) < 1e-4) {
                continue;
              }
            }
            ++checked;
            const glm::vec4 p = a.at(x, y);
            mismatches += (p.a > 0.5f) != expected;
            if (!expected) continue;
            ++covered;
            const glm::vec3 c = shaded ? raycast::shade(scene.iso_color, glm::vec3(grad), glm::vec3(-ray.direction), settings)
                                       : scene.iso_color;
            for (int k = 0; k < 3; ++k) colour_max = std::max(colour_max, 255.0 * std::abs(double(p[k]) - c[k]));
          }
        const std::string where = camera.dump() + " iso " + std::to_string(iso) + (shaded ? " shaded" : "");
        std::printf("measured %s: %zu of %zu pixels checked, colour max %.3f LSB\n", where.c_str(), checked,
                    static_cast<std::size_t>(view.width) * view.height, colour_max);
        EXPECT_EQ(mismatches, 0u) << where << " (" << checked << " pixels checked)";
        EXPECT_LE(colour_max, 0.5) << where;
        EXPECT_GT(covered, 1000u) << where << ": the plane must be seen";
      }
}

// The paper's run finds the surface from outside: back face inside, front face outside. A ray
// that enters the mesh inside the surface needs the second run (back face outside, front face
// inside); without it such rays show the background. The linear field at iso 0.62 (x + 2y + 3z
// >= 1.44 inside) has most of the box's visible faces inside: measured, run 2 gives 2 938 of the
// 3 204 covered pixels at 96^2.
TEST(TetIso, FromInsideFindsTheSurfaceWhereRaysEnterInside) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const nlohmann::json mesh = {{"phantom", "structured"}, {"size", 9}, {"split", 6}, {"field", "linear"}};
  const Scene scene = phantom_mesh_scene(mesh, 96, 0.62f, true, {{"azimuth", 30}, {"elevation", 20}});
  const Image reference = render_raycast(scene);
  const Image both = render_iso(scene);
  const Image outside_only = render_iso(scene, {{"from_inside", false}});
  EXPECT_EQ(coverage_mismatches(both, reference), 0u);
  // What the second run adds is exactly the pixels whose ray enters inside: there the first run
  // finds no bracket (the entry cell's front face fails the inverted test).
  const std::size_t missing = coverage_mismatches(outside_only, reference);
  EXPECT_GT(missing, 500u) << "the scene must have rays that enter inside";
  std::printf("measured: run 2 adds %zu of %zu covered pixels\n", missing, covered_pixels(both));
  for (std::size_t i = 0; i < outside_only.pixels().size(); ++i)
    if (outside_only.pixels()[i].a > 0.5f) {
      ASSERT_EQ(outside_only.pixels()[i], both.pixels()[i]) << "pixel " << i << ": the first run alone must agree";
    }
  EXPECT_LT(covered_pixels(outside_only), covered_pixels(both));
}

// A C-shaped mesh (a slab of cells removed), seen along the notch's axis: rays cross the upper
// arm, the gap, then the lower arm. 004 §4.1's pairing of faces assumes the field is continuous
// along the ray, which a gap breaks: a bracket may pair a front face before the gap with a back
// face after it. On rays that meet the mesh in one stretch tet-iso agrees with tet-raycast
// exactly; on rays with a gap it may differ (docs/tet-iso.md has the cases).
TEST(TetIso, NonConvexMeshAgreesExceptAcrossGaps) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  phantoms::TetPhantomParams params;
  params.size = 9;
  params.field = "linear";
  phantoms::TetPhantom ph = phantoms::make_tet_phantom("structured", params);
  TetMesh c = ph.mesh;
  c.tets.clear();
  for (const auto& t : ph.mesh.tets) {
    glm::dvec3 centre(0.0);
    for (const auto v : t) centre += 0.25 * ph.mesh.points[v];
    if (!(centre.x > -0.25 && std::abs(centre.y) < 0.5)) c.tets.push_back(t);
  }
  ASSERT_LT(c.tets.size(), ph.mesh.tets.size());
  Scene scene = own_mesh_scene(std::move(c), -6.0, 6.0, 96, 0.55f, true);
  scene.camera.elevation_deg = 90.0;  // looking down -y, through both arms
  const View view = scene.view();
  const std::vector<bool> gaps = rays_with_gaps(scene, view);
  const Image reference = render_raycast(scene);
  for (const char* index : {"interval", "all"}) {
    const Image a = render_iso(scene, {{"index", index}});
    EXPECT_EQ(a.non_finite_count(), 0u);
    std::vector<bool> no_gaps(gaps.size());
    for (std::size_t i = 0; i < gaps.size(); ++i) no_gaps[i] = !gaps[i];
    EXPECT_EQ(coverage_mismatches(a, reference, gaps), 0u) << index << ": rays without a gap";
    std::printf("measured %s: %zu of %zu rays with a gap differ in coverage\n", index,
                coverage_mismatches(a, reference, no_gaps), static_cast<std::size_t>(std::count(gaps.begin(), gaps.end(), true)));
  }
  EXPECT_GT(std::count(gaps.begin(), gaps.end(), true), 1000) << "the view must cross the gap";
}

// The three selections draw the same faces wherever a crossing can be, so the images are the
// same: naive and interval draw the same cells in the same order (bit-identical); "all" adds
// cells without a crossing, whose faces never bracket one in a convex conforming mesh (before the
// first crossing every back face is on the ray's starting side; docs/tet-iso.md).
TEST(TetIso, SelectionsGiveTheSameImage) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const Phantom& p : kPhantoms) {
    const Scene scene = phantom_mesh_scene(p.mesh, 64, 0.45f, true, {{"azimuth", 50}, {"elevation", 10}});
    FrameStats si, sn, sa;
    const Image interval = render_iso(scene, {{"index", "interval"}}, &si);
    const Image naive = render_iso(scene, {{"index", "naive"}}, &sn);
    const Image all = render_iso(scene, {{"index", "all"}}, &sa);
    EXPECT_TRUE(test::bit_identical(interval, naive)) << p.name;
    // Where a ray passes through an edge, two back faces of the same depth can be the first lit:
    // the same point, the same edge gradients, interpolated on another triangle (float rounding).
    // Measured: max 0.027 LSB (delaunay-ball), 0 elsewhere. Gate 0.1 LSB.
    EXPECT_LE(compare_images(all, interval).max_abs_lsb, 0.1) << p.name;
    EXPECT_EQ(si.voxels, sn.voxels) << p.name;  // cells drawn
    EXPECT_EQ(sa.voxels, scene.mesh->tets.size()) << p.name;
    if (std::string(p.name) != "irregular") {  // there every cell crosses
      EXPECT_LT(si.voxels, sa.voxels) << p.name;
    }
    EXPECT_EQ(sn.samples, scene.mesh->tets.size()) << p.name;  // cells tested
    EXPECT_LE(si.samples, sn.samples) << p.name;
  }
}

// OpenMP only computes the weights (per pixel) and the naive scan (ordered chunks).
TEST(TetIso, SameImageWhateverTheThreadCount) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = phantom_mesh_scene(kPhantoms[2].mesh, 64, 0.5f, true, {{"azimuth", 20}, {"elevation", 30}});
  for (const char* index : {"interval", "naive"}) {
    const Image one = render_iso(scene, {{"index", index}}, nullptr, 1);
    const Image two = render_iso(scene, {{"index", index}}, nullptr, 2);
    EXPECT_TRUE(test::bit_identical(one, two)) << index;
  }
}

// The same frame through OSMesa and EGL (both llvmpipe here): the extra entry points resolve
// through either backend. Same driver, same rasteriser: bit-identical.
TEST(TetIso, OsmesaAndEglAgree) {
  const std::string egl = context_missing("egl"), osmesa = context_missing("osmesa");
  if (!egl.empty()) GTEST_SKIP() << "egl: " << egl;
  if (!osmesa.empty()) GTEST_SKIP() << "osmesa: " << osmesa;
  const Scene scene = phantom_mesh_scene(kPhantoms[1].mesh, 64, 0.5f, true, {{"azimuth", 30}, {"elevation", 20}});
  const Image a = render_iso(scene, nlohmann::json::object(), nullptr, 0, "egl");
  const Image b = render_iso(scene, nlohmann::json::object(), nullptr, 0, "osmesa");
  EXPECT_GT(covered_pixels(a), 500u);
  EXPECT_TRUE(test::bit_identical(a, b)) << "max " << compare_images(a, b).max_abs_lsb << " LSB";
}

TEST(TetIso, ReportsPhasesCountsAndPrepareStats) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene scene = phantom_mesh_scene(kPhantoms[1].mesh, 64, 0.5f, true);
  gl::register_methods();
  auto r = make_renderer("tet-iso", MethodOptions{});
  r->prepare(scene);
  FrameStats stats;
  r->render(scene.view(), stats);
  std::vector<std::string> names;
  for (const auto& [name, ms] : stats.phases_ms) {
    names.push_back(name);
    EXPECT_GE(ms, 0.0) << name;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"cells", "framebuffer", "faces", "weights"}));
  std::vector<float> s;
  for (const double v : scene.mesh->values) s.push_back(static_cast<float>(scene.window.normalise(v)));
  EXPECT_EQ(stats.voxels, gl::crossing_cells_naive(s, scene.mesh->tets, 0.5f).size());  // cells drawn
  EXPECT_GE(stats.samples, stats.voxels);                                                // cells tested
  EXPECT_GT(stats.fragments, 0u);
  double index_bytes = 0, vertex_bytes = 0;
  for (const auto& [name, value] : r->prepare_stats()) {
    if (name == "index bytes") index_bytes = value;
    if (name == "vertex buffer bytes") vertex_bytes = value;
  }
  EXPECT_GT(index_bytes, 0.0);
  EXPECT_EQ(vertex_bytes, static_cast<double>(scene.mesh->points.size() * 7 * sizeof(float)));
}

// On the irregular phantom (values 0 and 1) no cell crosses iso 0 (every s is inside): nothing is
// drawn. At iso 1 every cell crosses (its centre is inside), but the surface is the cells'
// centres, points that cover no pixel centre. Both give the background.
TEST(TetIso, NoSurfaceGivesTheBackground) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  for (const float iso : {0.0f, 1.0f}) {
    Scene scene = phantom_mesh_scene(kPhantoms[3].mesh, 32, iso, false);
    scene.background = glm::vec4(0.1f, 0.2f, 0.3f, 0.5f);
    FrameStats stats;
    const Image a = render_iso(scene, nlohmann::json::object(), &stats);
    for (const auto& p : a.pixels()) ASSERT_EQ(p, scene.background) << "iso " << iso;
    if (iso == 0.0f) EXPECT_EQ(stats.voxels, 0u);
    else EXPECT_EQ(stats.voxels, scene.mesh->tets.size());
  }
}

TEST(TetIso, RefusesBadScenesAndOptions) {
  gl::register_methods();
  auto make = [](const nlohmann::json& options) {
    MethodOptions mo;
    mo.json = options;
    mo.file = "s.json";
    return make_renderer("tet-iso", mo);
  };
  EXPECT_NE(test::input_error([&] { make({{"indexx", "naive"}}); }).find("unknown key \"indexx\""), std::string::npos);
  EXPECT_NE(test::input_error([&] { make({{"index", "octree"}}); }).find("index"), std::string::npos);
  EXPECT_NE(test::input_error([&] { make({{"index", "naive"}, {"intervals", 8}}); }).find("intervals"), std::string::npos);
  EXPECT_NE(test::input_error([&] { make({{"intervals", 0}}); }).find("intervals"), std::string::npos);
  EXPECT_NE(test::input_error([&] { make({{"weights", "half"}}); }).find("weights"), std::string::npos);
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const Scene volume = test::phantom_scene("marschner-lobb", 9, 16, {{"mode", "iso"}});
  EXPECT_NE(test::input_error([&] { make(nlohmann::json::object())->prepare(volume); }).find("tet-iso renders tetrahedral meshes"),
            std::string::npos);
  Scene dvr = phantom_mesh_scene(kPhantoms[0].mesh, 16, 0.5f, false);
  dvr.mode = Mode::kDvr;
  EXPECT_NE(test::input_error([&] { make(nlohmann::json::object())->prepare(dvr); }).find("mode"), std::string::npos);
  EXPECT_TRUE(method_renders_meshes("tet-iso"));
  // An eye inside the mesh leaves its cell without a front face: refused, not drawn wrong (a
  // review measured RMSE 117 LSB against tet-raycast for this view before the check).
  const Scene inside = phantom_mesh_scene(kPhantoms[0].mesh, 16, 0.5f, false,
                                          {{"projection", "perspective"}, {"eye", {0.05, 0.1, 0.2}}, {"fov_y", 90}});
  auto r = make(nlohmann::json::object());
  r->prepare(inside);
  FrameStats stats;
  EXPECT_NE(test::input_error([&] { r->render(inside.view(), stats); }).find("eye is inside the mesh"), std::string::npos);
  for (const char* key : {"index", "intervals", "weights", "from_inside"})
    EXPECT_NE(method_help("tet-iso").find(key), std::string::npos) << key;
}

// Every GL object a renderer makes is gone with it, a failed prepare included.
TEST(TetIso, ReleasesEveryGlObject) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  gl::register_methods();
  const Scene scene = phantom_mesh_scene(kPhantoms[1].mesh, 48, 0.5f, true);
  Scene dvr = scene;
  dvr.mode = Mode::kDvr;
  auto live = [] {
    GLuint top = 0;
    {
      gl::Texture t;
      gl::Buffer b;
      gl::Framebuffer f;
      gl::VertexArray v;
      top = std::max({t.id(), b.id(), f.id(), v.id()}) + 64;
    }
    int n = 0;
    for (GLuint name = 1; name <= top; ++name)
      n += (glIsTexture(name) ? 1 : 0) + (glIsBuffer(name) ? 1 : 0) + (glIsFramebuffer(name) ? 1 : 0) +
           (glIsVertexArray(name) ? 1 : 0) + (glIsProgram(name) ? 1 : 0) + (glIsQuery(name) ? 1 : 0);
    return n;
  };
  auto cycle = [&] {
    auto r = make_renderer("tet-iso", MethodOptions{});
    r->prepare(scene);
    FrameStats stats;
    r->render(scene.view(), stats);
    auto bad = make_renderer("tet-iso", MethodOptions{});
    EXPECT_THROW(bad->prepare(dvr), InputError);
  };
  cycle();  // the shared context's own first-use objects
  gl::shared_context(gl::ContextKind::kAuto)->make_current();
  const int before = live();
  for (int i = 0; i < 3; ++i) cycle();
  gl::shared_context(gl::ContextKind::kAuto)->make_current();
  EXPECT_EQ(live(), before);
}

}  // namespace
}  // namespace hvr
