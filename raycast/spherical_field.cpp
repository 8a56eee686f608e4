// Spherical shells in the ray casters: world-space fields and the per-pixel march (docs/spherical.md).
// Every pixel is computed by one thread from its own inputs, so the image does not depend on the
// thread count.
#include "raycast/spherical_field.h"

#include <chrono>
#include <cmath>

#include <omp.h>

#include "core/errors.h"
#include "raycast/structured_raycaster.h"

namespace hvr::raycast {

SphericalGridField::SphericalGridField(const Volume& volume, const ValueWindow& window, const SphericalDomain& domain)
    : mapping_(make_spherical_mapping(domain, volume.dims())), s_(normalised_samples(volume, window)) {}

namespace {
// Base index and fraction along a clamped (non-periodic) axis of n >= 2 voxels.
inline void locate_clamped(double p, int n, int& i, float& f) {
  const double q = std::clamp(p, 0.0, static_cast<double>(n - 1));
  i = std::min(static_cast<int>(q), n - 2);
  f = static_cast<float>(q - i);
}
}  // namespace

float SphericalGridField::at_index(const glm::dvec3& index) const {
  const glm::ivec3 d = mapping_.dims;
  int x0, x1, y0, z0;
  float fx, fy, fz;
  if (mapping_.periodic) {
    // The seam cell joins column nx - 1 to column 0, as GL_REPEAT does.
    x0 = std::clamp(static_cast<int>(std::floor(index.x)), 0, d.x - 1);
    fx = static_cast<float>(index.x - x0);
    x1 = x0 + 1 == d.x ? 0 : x0 + 1;
  } else {
    locate_clamped(index.x, d.x, x0, fx);
    x1 = x0 + 1;
  }
  locate_clamped(index.y, d.y, y0, fy);
  locate_clamped(index.z, d.z, z0, fz);
  const std::size_t row = static_cast<std::size_t>(d.x), slab = row * static_cast<std::size_t>(d.y);
  const std::size_t b = static_cast<std::size_t>(z0) * slab + static_cast<std::size_t>(y0) * row;
  const std::size_t a0 = static_cast<std::size_t>(x0), a1 = static_cast<std::size_t>(x1);
  auto lerp = [](float a, float c, float f) { return a + (c - a) * f; };
  const float c00 = lerp(s_[b + a0], s_[b + a1], fx);
  const float c10 = lerp(s_[b + row + a0], s_[b + row + a1], fx);
  const float c01 = lerp(s_[b + slab + a0], s_[b + slab + a1], fx);
  const float c11 = lerp(s_[b + slab + row + a0], s_[b + slab + row + a1], fx);
  return lerp(lerp(c00, c10, fy), lerp(c01, c11, fy), fz);
}

float SphericalGridField::sample(const glm::dvec3& world) const {
  const auto index = index_from_world(mapping_, world);
  return index ? at_index(*index) : kOutsideShell;
}

SphericalAnalyticField::SphericalAnalyticField(std::shared_ptr<const phantoms::AnalyticField> field,
                                               const ValueWindow& window, const SphericalDomain& domain,
                                               glm::ivec3 dims)
    : field_(std::move(field)), window_(window), mapping_(make_spherical_mapping(domain, dims)) {}

float SphericalAnalyticField::sample(const glm::dvec3& world) const {
  if (!inside_shell(mapping_, spherical_from_world(mapping_, world))) return kOutsideShell;
  return static_cast<float>(std::clamp(window_.normalise(field_->value(world)), 0.0, 1.0));
}

SphericalRaycaster::SphericalRaycaster(const Scene& scene, bool analytic, double step, double early_termination,
                                       int threads)
    : scene_(scene), threads_(threads), outer_radius_(scene.spherical->radius.y) {
  const std::string method = analytic ? "raycast-analytic" : "raycast";
  const std::string what = " is not drawn on a spherical domain (" + method + " renders dvr and mip there)";
  if (scene.mode != Mode::kDvr && scene.mode != Mode::kMip)
    throw InputError(scene.file + ": mode: " + std::string(to_string(scene.mode)) + what);
  if (scene.shading.enabled) throw InputError(scene.file + ": shading: shading" + what);
  if (scene.clip) throw InputError(scene.file + ": clip: clipping" + what);
  settings_ = make_march_settings(scene, step, early_termination);
  const Volume& volume = *scene.volume;
  if (analytic) {
    if (!scene.analytic)
      throw InputError(scene.file + ": method.name: raycast-analytic needs an analytic function, and volume \"" +
                       scene.volume_name + "\" on a spherical shell has none (spherical phantoms have one)");
    analytic_.emplace(scene.analytic, scene.window, *scene.spherical, volume.dims());
  } else {
    grid_.emplace(volume, scene.window, *scene.spherical);
  }
}

template <class Field>
glm::vec4 SphericalRaycaster::trace(const Field& field, const Ray& ray, std::uint64_t& samples,
                                    std::uint64_t& rays) const {
  // The chord of the outer sphere (t >= 0: in front of the eye, or of the orthographic eye plane).
  const glm::dvec3 o = ray.origin - scene_.spherical->center;
  const double b = glm::dot(o, ray.direction);
  const double disc = b * b - (glm::dot(o, o) - outer_radius_ * outer_radius_);
  glm::vec4 c(0.0f);
  if (disc > 0.0) {
    const double root = std::sqrt(disc);
    const double t_in = std::max(-b - root, 0.0), t_out = -b + root;
    const double step = settings_.step;
    const double k_first = std::ceil(t_in / step), k_last = std::floor(t_out / step);
    if (t_out > t_in) ++rays;
    if (scene_.mode == Mode::kMip) {
      float m = kOutsideShell;
      for (double k = k_first; k <= k_last; k += 1.0) {
        m = std::max(m, field.sample(ray.origin + (k * step) * ray.direction));
        ++samples;
      }
      if (m >= 0.0f) {
        const glm::vec4 tf = scene_.transfer_function.evaluate(m);
        c = glm::vec4(glm::vec3(tf) * tf.a, tf.a);
      }
    } else {
      for (double k = k_first; k <= k_last && c.a < settings_.early_termination; k += 1.0) {
        const float v = field.sample(ray.origin + (k * step) * ray.direction);
        ++samples;
        if (v < 0.0f) continue;  // outside the shell: empty
        const glm::vec4 straight = scene_.transfer_function.evaluate(v);
        if (straight.a > 0.0f) c += (1.0f - c.a) * settings_.full_step.segment(straight);
      }
    }
  }
  return c + (1.0f - c.a) * scene_.background;
}

Image SphericalRaycaster::render(const View& view, FrameStats& stats) const {
  const auto start = std::chrono::steady_clock::now();
  Image image(view.width, view.height, scene_.background);
  constexpr int kTile = 16;
  const int tiles_x = (view.width + kTile - 1) / kTile, tiles_y = (view.height + kTile - 1) / kTile;
  const int tiles = tiles_x * tiles_y;
  std::uint64_t samples = 0, rays = 0;
  const int threads = threads_ > 0 ? threads_ : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) reduction(+ : samples, rays)
  for (int tile = 0; tile < tiles; ++tile) {
    const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
    const int x1 = std::min(x0 + kTile, view.width), y1 = std::min(y0 + kTile, view.height);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        image.at(x, y) = grid_ ? trace(*grid_, ray, samples, rays) : trace(*analytic_, ray, samples, rays);
      }
  }
  stats.samples += samples;
  stats.rays += rays;
  stats.phases_ms.emplace_back(
      "rays", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  return image;
}

}  // namespace hvr::raycast
