// tet-raycast against closed forms and independent integrations on linear fields (world space):
// homogeneous chords, opacity ramps, the iso-plane, MIP, a mesh with a cavity and a C-shaped one,
// the structured ray caster on the same field, determinism, refusals and degenerate rays.
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/metrics.h"
#include "core/phantoms/tet_phantoms.h"
#include "raycast/tet_raycaster.h"
#include "tests/support/expect.h"
#include "tests/support/scenes.h"

namespace hvr {
namespace {

using raycast::CellInterval;
using test::render;

// ---- meshes and scenes built by hand ----

// A Kuhn split of the n^3-point grid on [-1, 1]^3: every cube cut into the six tetrahedra around
// its main diagonal, the same way in every cube, so the mesh is conforming. Cubes for which
// `removed(i, j, k)` holds are left out. Values f(point).
std::shared_ptr<TetMesh> grid_mesh(int n, const std::function<double(const glm::dvec3&)>& f,
                                   const std::function<bool(int, int, int)>& removed = {}) {
  auto mesh = std::make_shared<TetMesh>();
  mesh->name = "grid";
  const auto index = [n](int i, int j, int k) { return static_cast<std::uint32_t>((k * n + j) * n + i); };
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i) {
        const glm::dvec3 p(-1.0 + 2.0 * i / (n - 1), -1.0 + 2.0 * j / (n - 1), -1.0 + 2.0 * k / (n - 1));
        mesh->points.push_back(p);
        mesh->values.push_back(f(p));
      }
  static constexpr int kPermutations[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k + 1 < n; ++k)
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i) {
        if (removed && removed(i, j, k)) continue;
        for (const auto& perm : kPermutations) {
          glm::ivec3 c(i, j, k);
          std::array<std::uint32_t, 4> t;
          t[0] = index(c.x, c.y, c.z);
          for (int s = 0; s < 3; ++s) {
            c[perm[s]] += 1;
            t[s + 1] = index(c.x, c.y, c.z);
          }
          mesh->tets.push_back(t);
        }
      }
  clean(*mesh, "grid");
  return mesh;
}

double linear_field(const glm::dvec3& p) { return p.x + 2.0 * p.y + 3.0 * p.z; }  // range [-6, 6]

Scene mesh_scene(std::shared_ptr<const TetMesh> mesh, ValueWindow window, double reference, int image,
                 double azimuth = 0.0, double elevation = 0.0) {
  Scene s;
  s.file = "<test>";
  s.mesh = std::move(mesh);
  s.volume_name = "grid";
  s.window = window;
  s.reference_length = reference;
  s.width = s.height = image;
  s.camera.azimuth_deg = azimuth;
  s.camera.elevation_deg = elevation;
  return s;
}

// The demo scene's transfer function: kinks at 0.3, 0.5 and 0.7, colour and opacity varying.
TransferFunction demo_tf() {
  return TransferFunction({{0.0, {0.0, 0.0, 0.0, 0.0}},
                           {0.3, {0.2, 0.4, 1.0, 0.0}},
                           {0.5, {1.0, 0.9, 0.5, 0.1}},
                           {0.7, {1.0, 0.4, 0.1, 0.3}},
                           {1.0, {1.0, 0.2, 0.1, 0.5}}});
}

// ---- independent references ----

// Parametric range of a ray inside the box [lo, hi] (t >= 0); empty when t1 <= t0.
struct Chord {
  double t0 = 0.0, t1 = 0.0;
  double length() const { return std::max(0.0, t1 - t0); }
};
Chord chord(const Ray& r, glm::dvec3 lo, glm::dvec3 hi) {
  Chord c{0.0, std::numeric_limits<double>::infinity()};
  for (int a = 0; a < 3; ++a) {
    if (r.direction[a] == 0.0) {
      if (r.origin[a] < lo[a] || r.origin[a] > hi[a]) return {};
      continue;
    }
    double u = (lo[a] - r.origin[a]) / r.direction[a], v = (hi[a] - r.origin[a]) / r.direction[a];
    if (u > v) std::swap(u, v);
    c.t0 = std::max(c.t0, u);
    c.t1 = std::min(c.t1, v);
  }
  return c.t1 > c.t0 ? c : Chord{};
}

// The transfer function in double, right-continuous (docs/optical-model.md), written apart from
// the renderer's.
glm::dvec4 tf_double(const TransferFunction& tf, double s) {
  const auto& p = tf.points();
  if (s < p.front().s) return p.front().rgba;
  for (std::size_t k = p.size() - 1; k-- > 0;)
    if (s >= p[k].s && s < p[k + 1].s) return p[k].rgba + (p[k + 1].rgba - p[k].rgba) * ((s - p[k].s) / (p[k + 1].s - p[k].s));
  return p.back().rgba;
}

// Emission-absorption over [t0, t1] by classical Runge-Kutta on dtau/dt = sigma,
// dC/dt = c sigma exp(-tau), in `steps` steps per stretch between kinks; `colour(t, rgb)` may shade.
// Returns associated rgb and the transmittance, composited after `prior` (front to back).
struct Accumulated {
  glm::dvec3 color{0.0};
  double transmittance = 1.0;
};
void integrate_rk4(const std::function<glm::dvec4(double)>& rgba, double reference, double t0, double t1,
                   std::vector<double> kinks, int steps, Accumulated& acc) {
  kinks.push_back(t0);
  kinks.push_back(t1);
  std::sort(kinks.begin(), kinks.end());
  auto derivative = [&](double t, double tau) {
    const glm::dvec4 c = rgba(t);
    const double sigma = -std::log1p(-c.a) / reference;
    return std::pair{sigma, glm::dvec3(c) * (sigma * std::exp(-tau))};
  };
  for (std::size_t k = 0; k + 1 < kinks.size(); ++k) {
    const double a = std::max(kinks[k], t0), b = std::min(kinks[k + 1], t1);
    if (!(b > a)) continue;
    // The integrand's kinks sit at the stretch's ends: sample inside so each side is smooth.
    const double h = (b - a) / steps;
    double tau = 0.0;
    glm::dvec3 c(0.0);
    for (int i = 0; i < steps; ++i) {
      const double t = a + i * h;
      const double e = 1e-12 * h;  // keep the end samples on their own side of a step
      const auto k1 = derivative(t + e, tau);
      const auto k2 = derivative(t + 0.5 * h, tau + 0.5 * h * k1.first);
      const auto k3 = derivative(t + 0.5 * h, tau + 0.5 * h * k2.first);
      const auto k4 = derivative(t + h - e, tau + h * k3.first);
      c += h / 6 * (k1.second + 2.0 * k2.second + 2.0 * k3.second + k4.second);
      tau += h / 6 * (k1.first + 2 * k2.first + 2 * k3.first + k4.first);
    }
    acc.color += acc.transmittance * c;
    acc.transmittance *= std::exp(-tau);
  }
}

// The reference of a linear field v(x) = dot(gradient, x) along a ray, over the given stretches.
Accumulated linear_field_reference(const Scene& scene, const Ray& ray, const glm::dvec3& gradient,
                                   const std::vector<Chord>& stretches, int steps,
                                   const std::function<glm::dvec3(const glm::dvec3&)>& shade_colour = {}) {
  const double v0 = glm::dot(gradient, ray.origin), dv = glm::dot(gradient, ray.direction);
  auto s_at = [&](double t) { return std::clamp(scene.window.normalise(v0 + dv * t), 0.0, 1.0); };
  auto rgba = [&](double t) {
    glm::dvec4 c = tf_double(scene.transfer_function, s_at(t));
    if (shade_colour) c = glm::dvec4(shade_colour(glm::dvec3(c)), c.a);
    return c;
  };
  std::vector<double> kinks;
  if (dv != 0.0)
    for (double s : {0.0, 1.0})
      kinks.push_back((scene.window.lo + s * (scene.window.hi - scene.window.lo) - v0) / dv);
  if (dv != 0.0)
    for (const TfPoint& p : scene.transfer_function.points())
      kinks.push_back((scene.window.lo + p.s * (scene.window.hi - scene.window.lo) - v0) / dv);
  Accumulated acc;
  for (const Chord& c : stretches) integrate_rk4(rgba, scene.reference_length, c.t0, c.t1, kinks, steps, acc);
  return acc;
}

double max_channel_error(const glm::vec4& actual, const glm::dvec4& expected) {
  double e = 0.0;
  for (int c = 0; c < 4; ++c) e = std::max(e, std::abs(actual[c] - expected[c]));
  return e;
}

// ---- the piece integral ----

// a linear from 0 to 1 over one reference length: tau = integral of -ln(1 - a) da over [0, 1] = 1,
// though sigma is infinite at the end; constant a: tau = -ln(1 - a) d / ref. Double rounding.
TEST(TetRaycast, OpticalDepthClosedForms) {
  EXPECT_NEAR(raycast::linear_opacity_depth(0.0, 1.0, 1.0), 1.0, 1e-15);
  EXPECT_NEAR(raycast::linear_opacity_depth(1.0, 0.0, 2.5), 2.5, 1e-15);
  EXPECT_NEAR(raycast::linear_opacity_depth(0.3, 0.3, 1.7), -std::log(0.7) * 1.7, 1e-15);
  // Nearly equal ends take the series: continuous with the constant case to rounding.
  EXPECT_NEAR(raycast::linear_opacity_depth(0.3, 0.3 + 1e-9, 1.0), -std::log(0.7 - 0.5e-9), 1e-15);
  // 0 to 0.5: (1 / 0.5) * [(1 - a) ln(1 - a) + a] from 0 to 0.5.
  const double expected = 2.0 * (0.5 * std::log(0.5) + 0.5);
  EXPECT_NEAR(raycast::linear_opacity_depth(0.0, 0.5, 1.0), expected, 1e-15);
  EXPECT_EQ(raycast::linear_opacity_depth(1.0, 1.0, 1.0), std::numeric_limits<double>::infinity());
}

// The piece integral against RK4 with 20000 steps (error ~h^4, < 1e-12 here) over thin, thick,
// nearly homogeneous and nearly opaque pieces. The quadrature's stated tolerance is 1e-9 absolute
// per channel per piece; measured worst 3.8e-11.
TEST(TetRaycast, PieceIntegralMatchesRungeKutta) {
  const double alphas[] = {0.0, 1e-6, 0.05, 0.3, 0.3 + 1e-7, 0.7, 0.95, 0.999};
  const double lengths[] = {1e-4, 0.02, 0.5, 1.0, 4.0, 40.0};
  const glm::dvec3 c0(0.9, 0.2, 0.0), c1(0.1, 0.8, 1.0);
  double worst = 0.0;
  std::string worst_case;
  for (double a0 : alphas)
    for (double a1 : alphas)
      for (double ell : lengths) {
        const auto r = raycast::integrate_linear_piece(glm::dvec4(c0, a0), glm::dvec4(c1, a1), ell);
        Accumulated acc;
        integrate_rk4([&](double t) { return glm::dvec4(c0 + (c1 - c0) * t, a0 + (a1 - a0) * t); }, 1.0 / ell, 0.0, 1.0,
                      {}, 20000, acc);
        const double e = std::max({std::abs(r.alpha - (1.0 - acc.transmittance)), std::abs(r.color.r - acc.color.r),
                                   std::abs(r.color.g - acc.color.g), std::abs(r.color.b - acc.color.b)});
        if (e > worst) {
          worst = e;
          worst_case = "a0 " + std::to_string(a0) + " a1 " + std::to_string(a1) + " length " + std::to_string(ell);
        }
        ASSERT_TRUE(std::isfinite(r.alpha) && std::isfinite(r.color.r)) << a0 << " " << a1 << " " << ell;
      }
  EXPECT_LE(worst, 1e-9) << worst_case;
}

// a = 1 over a whole piece is sigma = inf: opaque at its start, with the colour there. a reaching 1
// only at an end is integrable (tau = 1 for 0..1 over one reference length): no NaN, alpha = 1 - 1/e.
TEST(TetRaycast, FullOpacityIsHandledWithoutNan) {
  const auto opaque = raycast::integrate_linear_piece({0.4, 0.5, 0.6, 1.0}, {0.9, 0.9, 0.9, 1.0}, 3.0);
  EXPECT_EQ(opaque.alpha, 1.0);
  EXPECT_NEAR(opaque.color.r, 0.4, 1e-15);
  const auto touching = raycast::integrate_linear_piece({1.0, 1.0, 1.0, 0.0}, {0.0, 0.0, 0.0, 1.0}, 1.0);
  EXPECT_NEAR(touching.alpha, 1.0 - std::exp(-1.0), 1e-15);
  EXPECT_TRUE(std::isfinite(touching.color.r));
  EXPECT_GT(touching.color.r, 0.0);
  EXPECT_LT(touching.color.r, touching.alpha);
  const auto from_one = raycast::integrate_linear_piece({1.0, 1.0, 1.0, 1.0}, {0.0, 0.0, 0.0, 0.0}, 1.0);
  EXPECT_NEAR(from_one.alpha, 1.0 - std::exp(-1.0), 1e-15);
  EXPECT_TRUE(std::isfinite(from_one.color.r));
}

// ---- cell intervals ----

// Rays along grid lines (through vertices and along edges), in cube-face planes, in the Kuhn
// split's diagonal planes and along its diagonal edges: the intervals tile the chord exactly once
// (a ray in a face belongs to one side only), with no zero-length interval. Lengths: double
// rounding of t over a chord of ~2, so 1e-12.
TEST(TetRaycast, CellIntervalsTileDegenerateRays) {
  const auto mesh = grid_mesh(5, linear_field);
  const TetBvh bvh(*mesh);
  const raycast::CellFacePlanes planes(*mesh);
  const glm::dvec3 z(0.0, 0.0, -1.0);
  const Ray rays[] = {
      {{0.0, 0.0, 3.0}, z},                  // a grid line: vertices and edges all the way
      {{0.5, 0.1, 3.0}, z},                  // in the cube-face plane x = 0.5
      {{0.3, 0.3, 3.0}, z},                  // in the diagonal plane x = y
      {{-1.0, 0.2, 3.0}, z},                 // in the mesh's boundary plane x = -1
      {{-1.0, -1.0, 3.0}, z},                // along a boundary edge
      {{0.0, 3.0, 0.5}, {0.0, -1.0, 0.0}},   // along y through the grid line x = 0, z = 0.5
      {{-3.0, -3.0, -3.0}, glm::normalize(glm::dvec3(1.0))},  // the cubes' main diagonals (Kuhn edges)
      {{0.5, 0.5, 3.0}, glm::normalize(glm::dvec3(0.0, 0.0, -1.0))},
      {{2.0, 0.5, 3.0}, glm::normalize(glm::dvec3(-2.0, 0.0, -3.0))},  // through vertices (0.5 k, 0.5, ...)
  };
  std::vector<CellInterval> intervals;
  for (const Ray& ray : rays) {
    raycast::collect_cell_intervals(planes, bvh, ray.origin, ray.direction, intervals);
    const Chord c = chord(ray, glm::dvec3(-1.0), glm::dvec3(1.0));
    double total = 0.0;
    for (std::size_t k = 0; k < intervals.size(); ++k) {
      EXPECT_GT(intervals[k].t_out, intervals[k].t_in);
      total += intervals[k].t_out - intervals[k].t_in;
      if (k > 0) {
        EXPECT_NEAR(intervals[k].t_in, intervals[k - 1].t_out, 1e-12) << "gap or overlap at " << k;
      }
    }
    ASSERT_FALSE(intervals.empty()) << ray.origin.x << " " << ray.origin.y;
    EXPECT_NEAR(intervals.front().t_in, c.t0, 1e-12);
    EXPECT_NEAR(intervals.back().t_out, c.t1, 1e-12);
    EXPECT_NEAR(total, c.length(), 1e-12) << "origin " << ray.origin.x << " " << ray.origin.y << " " << ray.origin.z;
  }
}

// ---- DVR against closed forms ----

class TetRaycastHomogeneous : public ::testing::TestWithParam<std::pair<double, double>> {};

// Constant colour and opacity: alpha = 1 - (1 - a)^(L / ref) for the analytic chord L through
// [-1, 1]^3, at every angle, including axis-aligned views of an odd-sized image whose rays run
// along grid lines and in face planes (a face counted twice or missed would be off by far more).
// Double arithmetic, float output: measured worst 3.0e-8; bound 1e-6 (0.0003 LSB).
TEST_P(TetRaycastHomogeneous, MatchesChordFormula) {
  const auto [azimuth, elevation] = GetParam();
  Scene scene = mesh_scene(grid_mesh(9, linear_field), {-6.0, 6.0}, 0.3, 33, azimuth, elevation);
  scene.transfer_function = TransferFunction({{0.0, {0.8, 0.6, 0.4, 0.3}}});
  FrameStats stats;
  const Image image = render(scene, "tet-raycast", nlohmann::json::object(), 0, &stats);
  const View view = scene.view();
  double worst = 0.0;
  std::uint64_t hits = 0;
  for (int y = 0; y < image.height(); ++y)
    for (int x = 0; x < image.width(); ++x) {
      const double l = chord(view.pixel_ray(x + 0.5, y + 0.5), glm::dvec3(-1.0), glm::dvec3(1.0)).length();
      hits += l > 0.0;
      const double alpha = 1.0 - std::pow(0.7, l / 0.3);
      worst = std::max(worst, max_channel_error(image.at(x, y), {0.8 * alpha, 0.6 * alpha, 0.4 * alpha, alpha}));
    }
  EXPECT_LE(worst, 1e-6) << "azimuth " << azimuth << " elevation " << elevation;
  EXPECT_EQ(image.non_finite_count(), 0u);
  EXPECT_GE(stats.rays, hits - 4 * static_cast<std::uint64_t>(image.width()));  // grazing rays may miss
  EXPECT_LE(stats.rays, hits + 4 * static_cast<std::uint64_t>(image.width()));
}

INSTANTIATE_TEST_SUITE_P(TetRaycast, TetRaycastHomogeneous,
                         ::testing::Values(std::pair{0.0, 0.0}, std::pair{90.0, 0.0}, std::pair{45.0, 0.0},
                                           std::pair{30.0, 20.0}, std::pair{45.0, 35.26438968},
                                           std::pair{45.0 + 1e-6, 0.0}, std::pair{10.0, 89.9}));

// The built-in phantoms on [-1, 1]^3 (5 and 6 tetrahedra per cube, the 12-per-cube irregular
// topology) with a constant transfer function: the chord formula again, axis-aligned and oblique.
// Same bound and reason as TetRaycastHomogeneous (measured worst 3.0e-8).
TEST(TetRaycast, PhantomMeshesMatchChordFormula) {
  struct Case {
    const char* phantom;
    int split;
  };
  for (const Case& k : {Case{"structured", 5}, Case{"structured", 6}, Case{"irregular", 6}})
    for (auto [azimuth, elevation] : {std::pair{0.0, 0.0}, std::pair{35.0, 25.0}}) {
      phantoms::TetPhantomParams params;
      params.size = 7;
      params.split = k.split;
      params.field = "linear";
      auto ph = phantoms::make_tet_phantom(k.phantom, params);
      clean(ph.mesh, k.phantom);
      Scene scene = mesh_scene(std::make_shared<TetMesh>(std::move(ph.mesh)), ph.window, 0.3, 33, azimuth, elevation);
      scene.transfer_function = TransferFunction({{0.0, {0.8, 0.6, 0.4, 0.3}}});
      const Image image = render(scene, "tet-raycast");
      const View view = scene.view();
      double worst = 0.0;
      for (int y = 0; y < image.height(); ++y)
        for (int x = 0; x < image.width(); ++x) {
          const double l = chord(view.pixel_ray(x + 0.5, y + 0.5), glm::dvec3(-1.0), glm::dvec3(1.0)).length();
          const double alpha = 1.0 - std::pow(0.7, l / 0.3);
          worst = std::max(worst, max_channel_error(image.at(x, y), {0.8 * alpha, 0.6 * alpha, 0.4 * alpha, alpha}));
        }
      EXPECT_LE(worst, 1e-6) << k.phantom << " split " << k.split << " azimuth " << azimuth;
    }
}

// A perspective eye inside the mesh: the rays start in a cell (t >= 0 only) and the chord runs to
// the exit; an opaque background is composited behind, C + (1 - A) background. Same bound as the
// homogeneous views (measured worst 5.9e-8).
TEST(TetRaycast, PerspectiveEyeInsideTheMeshOverBackground) {
  Scene scene = mesh_scene(grid_mesh(9, linear_field), {-6.0, 6.0}, 0.3, 32);
  scene.transfer_function = TransferFunction({{0.0, {0.8, 0.6, 0.4, 0.3}}});
  scene.camera.projection = Projection::kPerspective;
  scene.camera.fov_y_deg = 70.0;
  scene.camera.eye = glm::dvec3(0.1, 0.2, 0.3);
  scene.camera.target = glm::dvec3(0.1, 0.2, -1.0);
  scene.background = glm::vec4(0.1f, 0.2f, 0.3f, 1.0f);
  const Image image = render(scene, "tet-raycast");
  const View view = scene.view();
  double worst = 0.0;
  for (int y = 0; y < image.height(); ++y)
    for (int x = 0; x < image.width(); ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      const double l = chord(ray, glm::dvec3(-1.0), glm::dvec3(1.0)).length();
      ASSERT_GT(l, 0.0);
      const double alpha = 1.0 - std::pow(0.7, l / 0.3);
      const glm::dvec4 bg(0.1f, 0.2f, 0.3f, 1.0f);
      worst = std::max(worst, max_channel_error(image.at(x, y), glm::dvec4(0.8 * alpha, 0.6 * alpha, 0.4 * alpha, alpha) +
                                                                   (1.0 - alpha) * bg));
    }
  EXPECT_LE(worst, 1e-6);
}

// Opacity and colour ramps on a linear field against Runge-Kutta along each pixel ray (RK4, 400
// steps per stretch between the transfer function's kinks: ~1e-10 here): along the view axis with
// a single ramp, obliquely with the demo transfer function's four segments, and with a window that
// clamps both ends. Measured worst 3.0e-8 (float output); bound 1e-6 (0.0003 LSB).
TEST(TetRaycast, OpacityRampMatchesIndependentIntegration) {
  struct Case {
    double azimuth, elevation;
    glm::dvec3 gradient;
    ValueWindow window;
    TransferFunction tf;
  };
  const Case cases[] = {
      {0.0, 0.0, {0.0, 0.0, 1.0}, {-1.0, 1.0}, TransferFunction({{0.0, {1.0, 0.5, 0.0, 0.0}}, {1.0, {0.0, 0.5, 1.0, 0.9}}})},
      {30.0, 20.0, {1.0, 2.0, 3.0}, {-6.0, 6.0}, demo_tf()},
      {-60.0, -35.0, {1.0, 2.0, 3.0}, {-3.0, 4.0}, demo_tf()},  // the window clamps both ends
  };
  for (const Case& k : cases) {
    const glm::dvec3 g = k.gradient;
    Scene scene = mesh_scene(grid_mesh(7, [g](const glm::dvec3& p) { return glm::dot(g, p); }), k.window, 0.2, 24,
                             k.azimuth, k.elevation);
    scene.transfer_function = k.tf;
    const Image image = render(scene, "tet-raycast");
    const View view = scene.view();
    double worst = 0.0;
    for (int y = 0; y < image.height(); ++y)
      for (int x = 0; x < image.width(); ++x) {
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        const Chord c = chord(ray, glm::dvec3(-1.0), glm::dvec3(1.0));
        const Accumulated ref = linear_field_reference(scene, ray, g, {c}, 400);
        worst = std::max(worst, max_channel_error(image.at(x, y), glm::dvec4(ref.color, 1.0 - ref.transmittance)));
      }
    EXPECT_LE(worst, 1e-6) << "azimuth " << k.azimuth;
    EXPECT_GT(image.at(12, 12).a, 0.05f) << "the scene must not be empty";
  }
}

// Shaded DVR on a linear field: the gradient is the same constant everywhere, for vertex and cell
// normals alike, so the reference is RK4 with the straight colour lit by the shared Phong function.
// The lit colour's quadrature tolerance (1e-6 of the opacity) plus float shading: bound 2e-6;
// measured worst 1.3e-6.
TEST(TetRaycast, ShadedRampMatchesIndependentIntegration) {
  const glm::dvec3 g(1.0, 2.0, 3.0);
  Scene scene = mesh_scene(grid_mesh(7, linear_field), {-6.0, 6.0}, 0.2, 24, 30.0, 20.0);
  scene.transfer_function = demo_tf();
  scene.shading.enabled = true;
  const View view = scene.view();
  raycast::MarchSettings settings = raycast::make_march_settings(scene, 1.0, 1.0);
  settings.light_to_world = light_to_world(view, scene.shading);
  for (const char* normals : {"vertex", "cell"}) {
    const Image image = render(scene, "tet-raycast", {{"normals", normals}});
    double worst = 0.0;
    for (int y = 0; y < image.height(); ++y)
      for (int x = 0; x < image.width(); ++x) {
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        const Chord c = chord(ray, glm::dvec3(-1.0), glm::dvec3(1.0));
        const glm::vec3 to_viewer = -glm::vec3(ray.direction);
        const Accumulated ref = linear_field_reference(scene, ray, g, {c}, 400, [&](const glm::dvec3& rgb) {
          return glm::dvec3(raycast::shade(glm::vec3(rgb), glm::vec3(g / 12.0), to_viewer, settings));
        });
        worst = std::max(worst, max_channel_error(image.at(x, y), glm::dvec4(ref.color, 1.0 - ref.transmittance)));
      }
    EXPECT_LE(worst, 2e-6) << normals;
  }
}

// A mesh with an interior cavity (a 2^3 block of cubes removed) and a C-shaped one (a slot open to
// +y through the whole depth): the intervals sort across the gaps, and the gaps are empty space.
// Homogeneous: 1 - (1 - a)^(L' / ref) with L' the cube's chord less the removed box's; demo
// transfer function: RK4 over the remaining stretches. Bounds as for the convex cases above
// (measured worst 3.0e-8 for both).
TEST(TetRaycast, NonConvexMeshesMatchTheRemainingStretches) {
  struct Case {
    std::function<bool(int, int, int)> removed;
    glm::dvec3 box_lo, box_hi;
  };
  const Case cases[] = {
      {[](int i, int j, int k) { return i >= 3 && i < 5 && j >= 3 && j < 5 && k >= 3 && k < 5; },
       glm::dvec3(-0.25), glm::dvec3(0.25)},
      {[](int i, int j, int) { return i >= 2 && i < 6 && j >= 3; }, {-0.5, -0.25, -1.0}, {0.5, 1.0, 1.0}},
  };
  for (const Case& k : cases) {
    Scene scene = mesh_scene(grid_mesh(9, linear_field, k.removed), {-6.0, 6.0}, 0.2, 40, 20.0, 15.0);
    const View view = scene.view();
    auto stretches = [&](const Ray& ray) {
      const Chord outer = chord(ray, glm::dvec3(-1.0), glm::dvec3(1.0)), inner = chord(ray, k.box_lo, k.box_hi);
      if (inner.length() <= 0.0) return std::vector<Chord>{outer};
      return std::vector<Chord>{{outer.t0, inner.t0}, {inner.t1, outer.t1}};
    };
    scene.transfer_function = TransferFunction({{0.0, {0.8, 0.6, 0.4, 0.3}}});
    const Image homogeneous = render(scene, "tet-raycast");
    scene.transfer_function = demo_tf();
    const Image ramp = render(scene, "tet-raycast");
    double worst_homogeneous = 0.0, worst_ramp = 0.0;
    int through_gap = 0;
    for (int y = 0; y < view.height; ++y)
      for (int x = 0; x < view.width; ++x) {
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        double l = 0.0;
        for (const Chord& c : stretches(ray)) l += c.length();
        through_gap += chord(ray, k.box_lo, k.box_hi).length() > 0.0;
        const double alpha = 1.0 - std::pow(0.7, l / 0.2);
        worst_homogeneous =
            std::max(worst_homogeneous, max_channel_error(homogeneous.at(x, y), {0.8 * alpha, 0.6 * alpha, 0.4 * alpha, alpha}));
        const Accumulated ref = linear_field_reference(scene, ray, glm::dvec3(1.0, 2.0, 3.0), stretches(ray), 400);
        worst_ramp = std::max(worst_ramp, max_channel_error(ramp.at(x, y), glm::dvec4(ref.color, 1.0 - ref.transmittance)));
      }
    EXPECT_GT(through_gap, 50) << "the view must look through the removed block";
    EXPECT_LE(worst_homogeneous, 1e-6);
    EXPECT_LE(worst_ramp, 1e-6);
  }
}

// The structured ray caster on the same linear field sampled on a 17^3 grid (trilinear
// reconstruction of a linear field is exact), at a step of 0.02 reference lengths: what remains
// is its lattice quadrature of the transfer function's kinks and float compositing. Measured
// max 0.0034 LSB; bound 0.02 LSB max.
TEST(TetRaycast, AgreesWithStructuredRaycasterOnGriddedRamp) {
  const int n = 17;
  Volume volume(glm::ivec3(n), ScalarType::kFloat32, glm::dvec3(2.0 / (n - 1)), glm::dvec3(-1.0));
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        volume.set_value(volume.index(i, j, k), linear_field(glm::dvec3(-1.0) + glm::dvec3(i, j, k) * (2.0 / (n - 1))));
  Scene grid = test::scene_for(std::move(volume), 64, 64);
  grid.window = {-6.0, 6.0};
  grid.reference_length = 0.2;
  grid.transfer_function = demo_tf();
  grid.camera.azimuth_deg = 30.0;
  grid.camera.elevation_deg = 20.0;
  Scene mesh = mesh_scene(grid_mesh(9, linear_field), {-6.0, 6.0}, 0.2, 64, 30.0, 20.0);
  mesh.transfer_function = demo_tf();
  const Image structured = render(grid, "raycast", {{"step", 0.02}});
  const Image tet = render(mesh, "tet-raycast");
  const ImageError e = compare_images(structured, tet);
  EXPECT_LE(e.max_abs_lsb, 0.02) << "rmse " << e.rmse_lsb;
  EXPECT_GT(tet.at(32, 32).a, 0.05f);
}

// ---- MIP and iso-surfaces ----

// On a linear field the largest s along a ray is at the chord's entry or exit; classified once
// (rgb a, a) like the structured ray caster. The renderer takes s at the cells' interval ends in
// double: equal to rounding, so the float classification differs by float rounding only: bound
// 1e-7, measured 7.4e-9.
TEST(TetRaycast, MipIsExact) {
  const glm::dvec3 g(1.0, 2.0, 3.0);
  for (auto [azimuth, elevation] : {std::pair{30.0, 20.0}, std::pair{0.0, 0.0}, std::pair{135.0, -50.0}}) {
    Scene scene = mesh_scene(grid_mesh(9, linear_field), {-6.0, 6.0}, 0.2, 33, azimuth, elevation);
    scene.transfer_function = demo_tf();
    scene.mode = Mode::kMip;
    const Image image = render(scene, "tet-raycast");
    const View view = scene.view();
    double worst = 0.0;
    for (int y = 0; y < view.height; ++y)
      for (int x = 0; x < view.width; ++x) {
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        const Chord c = chord(ray, glm::dvec3(-1.0), glm::dvec3(1.0));
        glm::dvec4 expected(0.0);
        if (c.length() > 1e-9) {
          const double v = std::max(glm::dot(g, ray.origin + c.t0 * ray.direction), glm::dot(g, ray.origin + c.t1 * ray.direction));
          const glm::vec4 tf = scene.transfer_function.evaluate(static_cast<float>(std::clamp((v + 6.0) / 12.0, 0.0, 1.0)));
          expected = glm::dvec4(glm::dvec3(tf) * static_cast<double>(tf.a), tf.a);
        } else if (c.length() > 0.0) {
          continue;  // grazing a corner: in or out of the mesh by rounding
        }
        worst = std::max(worst, max_channel_error(image.at(x, y), expected));
      }
    EXPECT_LE(worst, 1e-7) << "azimuth " << azimuth;
  }
}

// The iso-surface of a linear field is a plane: the first hit is the ray/plane intersection,
// to 1e-12 world units (double rounding over t ~ 5; measured 1.8e-15), and a pixel is covered
// exactly when the plane crosses its chord. The level 0 passes through many vertices and edges.
TEST(TetRaycast, IsoPlaneIsHitExactly) {
  const glm::dvec3 g(1.0, 2.0, 3.0);
  for (float iso : {0.5f, 0.6f, 0.13f})
    for (auto [azimuth, elevation] : {std::pair{30.0, 20.0}, std::pair{0.0, 0.0}, std::pair{-100.0, 60.0}}) {
      Scene scene = mesh_scene(grid_mesh(9, linear_field), {-6.0, 6.0}, 0.2, 33, azimuth, elevation);
      scene.mode = Mode::kIso;
      scene.iso_value = iso;
      raycast::TetRaycaster renderer{raycast::TetRaycastOptions{}};
      renderer.prepare(scene);
      const View view = scene.view();
      FrameStats stats;
      const Image image = renderer.render(view, stats);
      const double level = -6.0 + 12.0 * static_cast<double>(iso);
      double worst = 0.0;
      int covered = 0;
      for (int y = 0; y < view.height; ++y)
        for (int x = 0; x < view.width; ++x) {
          const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
          const Chord c = chord(ray, glm::dvec3(-1.0), glm::dvec3(1.0));
          const double gd = glm::dot(g, ray.direction);
          const double t = gd != 0.0 ? (level - glm::dot(g, ray.origin)) / gd : std::numeric_limits<double>::quiet_NaN();
          if (!(std::abs(t - c.t0) > 1e-9 && std::abs(t - c.t1) > 1e-9)) continue;  // on the chord's ends: either
          const bool expected = c.length() > 0.0 && t > c.t0 && t < c.t1;
          const auto hit = renderer.iso_hit(ray);
          ASSERT_EQ(hit.has_value(), expected) << "pixel " << x << " " << y;
          EXPECT_EQ(image.at(x, y).a, expected ? 1.0f : 0.0f) << "pixel " << x << " " << y;
          if (expected) {
            worst = std::max(worst, std::abs(*hit - t));
            ++covered;
          }
        }
      EXPECT_LE(worst, 1e-12) << "iso " << iso << " azimuth " << azimuth;
      EXPECT_GT(covered, 10) << "iso " << iso << " azimuth " << azimuth;
    }
}

// ---- determinism, refusals, degenerate rays ----

TEST(TetRaycast, DeterministicAcrossThreadCounts) {
  Scene scene = mesh_scene(grid_mesh(9, [](const glm::dvec3& p) { return std::sin(3 * p.x) * std::cos(2 * p.y) + p.z; }),
                           {-2.0, 2.0}, 0.2, 48, 25.0, 15.0);
  scene.transfer_function = demo_tf();
  scene.shading.enabled = true;
  for (Mode mode : {Mode::kDvr, Mode::kMip, Mode::kIso}) {
    scene.mode = mode;
    const Image one = render(scene, "tet-raycast", nlohmann::json::object(), 1);
    const Image two = render(scene, "tet-raycast", nlohmann::json::object(), 2);
    EXPECT_TRUE(test::bit_identical(one, two)) << to_string(mode);
    EXPECT_GT(one.at(24, 24).a, 0.0f) << to_string(mode);
  }
}

TEST(TetRaycast, RefusesTheWrongInput) {
  Scene volume_scene = test::scene_for(Volume(glm::ivec3(4), ScalarType::kFloat32));
  raycast::TetRaycaster renderer{raycast::TetRaycastOptions{}};
  EXPECT_NE(test::input_error([&] { renderer.prepare(volume_scene); }).find("tet-raycast"), std::string::npos);
  // The app checks a volume method against a mesh scene before prepare (app/common.cpp).
  raycast::register_methods();
  const Scene mesh = mesh_scene(grid_mesh(3, linear_field), {-6.0, 6.0}, 0.2, 8);
  EXPECT_TRUE(method_renders_meshes("tet-raycast"));
  EXPECT_NE(test::input_error([&] { require_input(mesh, "raycast", method_renders_meshes("raycast")); }).find("mesh"),
            std::string::npos);
  MethodOptions bad;
  bad.json = {{"normals", "face"}};
  EXPECT_NE(test::input_error([&] { make_renderer("tet-raycast", bad); }).find("normals"), std::string::npos);
  EXPECT_NE(method_help("tet-raycast").find("early_termination"), std::string::npos);
}

// FrameStats and prepare_stats say what was done: one phase "rays", rays that met the mesh, the
// intervals integrated (every interval of every ray: no early termination by default), the BVH's
// nodes and the memory of the BVH, planes and cell functions.
TEST(TetRaycast, ReportsItsWork) {
  Scene scene = mesh_scene(grid_mesh(5, linear_field), {-6.0, 6.0}, 0.2, 16, 30.0, 20.0);
  scene.transfer_function = demo_tf();
  raycast::TetRaycaster renderer{raycast::TetRaycastOptions{}};
  renderer.prepare(scene);
  const View view = scene.view();
  FrameStats stats;
  renderer.render(view, stats);
  const TetBvh bvh(*scene.mesh);
  const raycast::CellFacePlanes planes(*scene.mesh);
  std::vector<CellInterval> intervals;
  std::uint64_t rays = 0, total = 0;
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      raycast::collect_cell_intervals(planes, bvh, ray.origin, ray.direction, intervals);
      rays += !intervals.empty();
      total += intervals.size();
    }
  EXPECT_EQ(stats.rays, rays);
  EXPECT_EQ(stats.samples, total);
  ASSERT_EQ(stats.phases_ms.size(), 1u);
  EXPECT_EQ(stats.phases_ms[0].first, "rays");
  double nodes = 0.0, bytes = 0.0;
  for (const auto& [key, value] : renderer.prepare_stats()) {
    if (key == "bvh nodes") nodes = value;
    if (key == "memory bytes") bytes = value;
  }
  EXPECT_EQ(nodes, static_cast<double>(bvh.node_count()));
  EXPECT_GE(bytes, static_cast<double>(scene.mesh->tets.size() * (sizeof(CellLinear) + planes.memory_bytes() / scene.mesh->tets.size())));
}

// Axis-aligned and face-parallel views of an odd-sized image put rays exactly through vertices,
// along edges and in faces, in every mode, shaded with both kinds of normals: never a NaN.
TEST(TetRaycast, NoNanOnDegenerateRays) {
  Scene scene = mesh_scene(grid_mesh(9, linear_field), {-6.0, 6.0}, 0.2, 33);
  scene.transfer_function = demo_tf();
  scene.shading.enabled = true;
  for (auto [azimuth, elevation] : {std::pair{0.0, 0.0}, std::pair{90.0, 0.0}, std::pair{45.0, 0.0}, std::pair{0.0, 90.0}})
    for (Mode mode : {Mode::kDvr, Mode::kMip, Mode::kIso})
      for (const char* normals : {"vertex", "cell"}) {
        scene.camera.azimuth_deg = azimuth;
        scene.camera.elevation_deg = elevation;
        scene.mode = mode;
        const Image image = render(scene, "tet-raycast", {{"normals", normals}});
        EXPECT_EQ(image.non_finite_count(), 0u) << azimuth << " " << elevation << " " << to_string(mode);
        EXPECT_GT(image.at(16, 16).a, 0.0f) << azimuth << " " << elevation << " " << to_string(mode);
      }
}

// Early termination stops at the given opacity: the missing light is at most (1 - A_t) of the
// remainder, and the default (1) is the full integral.
TEST(TetRaycast, EarlyTerminationBoundsTheMissingLight) {
  Scene scene = mesh_scene(grid_mesh(9, linear_field), {-6.0, 6.0}, 0.05, 32, 30.0, 20.0);
  scene.transfer_function = TransferFunction({{0.0, {0.8, 0.6, 0.4, 0.6}}, {1.0, {0.2, 0.9, 0.4, 0.9}}});
  FrameStats full_stats, early_stats;
  const Image full = render(scene, "tet-raycast", nlohmann::json::object(), 0, &full_stats);
  const Image early = render(scene, "tet-raycast", {{"early_termination", 0.99}}, 0, &early_stats);
  double worst = 0.0;
  for (std::size_t i = 0; i < full.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c) worst = std::max(worst, static_cast<double>(std::abs(full.pixels()[i][c] - early.pixels()[i][c])));
  EXPECT_LE(worst, 0.01 + 1e-6);
  EXPECT_LT(early_stats.samples, full_stats.samples);
}

}  // namespace
}  // namespace hvr
