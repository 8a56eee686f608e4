// Reference ray caster: one ray per pixel centre, index-space marching, OpenMP over tiles.
// Every pixel is computed by one thread from its own inputs, so the image does not depend on the
// thread count.
#include "raycast/structured_raycaster.h"

#include <algorithm>
#include <chrono>
#include <limits>

#include <omp.h>

#include "core/errors.h"
#include "core/json_reader.h"
#include "raycast/tet_raycaster.h"

namespace hvr::raycast {

// ---- geometry ----

Span clip_to_box(const IndexRay& ray, const glm::dvec3& hi, double t_min) {
  Span s{t_min, std::numeric_limits<double>::infinity()};
  for (int a = 0; a < 3; ++a) {
    const double o = ray.origin[a], d = ray.direction[a];
    if (d == 0.0) {
      if (o < 0.0 || o > hi[a]) return Span{};
      continue;
    }
    double t0 = (0.0 - o) / d, t1 = (hi[a] - o) / d;
    if (t0 > t1) std::swap(t0, t1);
    s.t_in = std::max(s.t_in, t0);
    s.t_out = std::min(s.t_out, t1);
  }
  return s.empty() ? Span{} : s;
}

// ---- grid field ----

GridField::GridField(const Volume& volume, const ValueWindow& window, bool with_gradients)
    : dims_(volume.dims()), spacing_(volume.spacing()), s_(normalised_samples(volume, window)) {
  if (with_gradients) gradients_ = central_difference_gradients(s_, dims_, spacing_);
}

void GridField::corners(const glm::ivec3& c, CellCorners& out) const {
  for (int n = 0; n < 8; ++n) {
    const int i = c.x + (n & 1), j = c.y + ((n >> 1) & 1), k = c.z + ((n >> 2) & 1);
    out[n] = s_[(static_cast<std::size_t>(k) * dims_.y + j) * dims_.x + i];
  }
}

void GridField::build_empty_blocks(const TransferFunction& tf) {
  const glm::ivec3 cells = glm::max(dims_ - 1, glm::ivec3(1));
  blocks_ = (cells + kBlock - 1) / kBlock;
  empty_.assign(static_cast<std::size_t>(blocks_.x) * blocks_.y * blocks_.z, 0);
  for (int bz = 0; bz < blocks_.z; ++bz)
    for (int by = 0; by < blocks_.y; ++by)
      for (int bx = 0; bx < blocks_.x; ++bx) {
        float lo = std::numeric_limits<float>::infinity(), hi = -lo;
        const glm::ivec3 b0 = glm::ivec3(bx, by, bz) * kBlock;
        const glm::ivec3 b1 = glm::min(b0 + kBlock, dims_ - 1);
        for (int k = b0.z; k <= b1.z; ++k)
          for (int j = b0.y; j <= b1.y; ++j)
            for (int i = b0.x; i <= b1.x; ++i) {
              const float v = s_[(static_cast<std::size_t>(k) * dims_.y + j) * dims_.x + i];
              lo = std::min(lo, v);
              hi = std::max(hi, v);
            }
        // Trilinear values stay within the corner range, so zero opacity over [lo, hi] is exact.
        empty_[(static_cast<std::size_t>(bz) * blocks_.y + by) * blocks_.x + bx] = tf.max_alpha(lo, hi) <= 0.0f;
      }
}

double GridField::block_exit(const IndexRay& ray, const glm::dvec3& p, bool& empty) const {
  glm::ivec3 b;
  for (int a = 0; a < 3; ++a)
    b[a] = std::clamp(static_cast<int>(std::floor(p[a] / kBlock)), 0, blocks_[a] - 1);
  empty = empty_[(static_cast<std::size_t>(b.z) * blocks_.y + b.y) * blocks_.x + b.x] != 0;
  double exit = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    const double d = ray.direction[a];
    if (d == 0.0) continue;
    const double plane = d > 0 ? std::min<double>((b[a] + 1) * kBlock, dims_[a] - 1) : b[a] * kBlock;
    exit = std::min(exit, (plane - ray.origin[a]) / d);
  }
  return exit;
}

// ---- continuous field ----

AnalyticFieldSampler::AnalyticFieldSampler(std::shared_ptr<const phantoms::AnalyticField> field,
                                           const Volume& volume, const ValueWindow& window)
    : field_(std::move(field)), origin_(volume.origin()), spacing_(volume.spacing()), window_(window) {}

float AnalyticFieldSampler::sample(const glm::dvec3& p) const {
  const double v = window_.normalise(field_->value(origin_ + p * spacing_));
  return static_cast<float>(std::clamp(v, 0.0, 1.0));
}

glm::vec3 AnalyticFieldSampler::gradient(const glm::dvec3& p) const {
  const glm::dvec3 w = origin_ + p * spacing_;
  constexpr double h = 1e-4;
  glm::dvec3 g;
  for (int a = 0; a < 3; ++a) {
    glm::dvec3 e(0.0);
    e[a] = h;
    g[a] = (window_.normalise(field_->value(w + e)) - window_.normalise(field_->value(w - e))) / (2 * h);
  }
  return glm::vec3(g);
}

// ---- iso-surfaces ----

namespace {

// Walks the trilinear cells the ray crosses inside `span` (3-D DDA in index space; ties step x,
// then y, then z, so the walk is deterministic). For each cell with a segment of positive length,
// visit(cell, t0, t1) is called; it returns false to stop the walk.
template <class Visit>
void walk_cells(const GridField& field, const IndexRay& ray, Span span, Visit&& visit) {
  if (span.empty()) return;
  const glm::ivec3 dims = field.dims();
  const glm::dvec3 p_in = ray.origin + span.t_in * ray.direction;
  glm::ivec3 cell;
  glm::dvec3 t_max, t_delta;
  glm::ivec3 step;
  for (int a = 0; a < 3; ++a) {
    cell[a] = std::clamp(static_cast<int>(std::floor(p_in[a])), 0, dims[a] - 2);
    const double d = ray.direction[a];
    if (d > 0) { step[a] = 1; t_max[a] = (cell[a] + 1 - ray.origin[a]) / d; t_delta[a] = 1.0 / d; }
    else if (d < 0) { step[a] = -1; t_max[a] = (cell[a] - ray.origin[a]) / d; t_delta[a] = -1.0 / d; }
    else { step[a] = 0; t_max[a] = std::numeric_limits<double>::infinity(); t_delta[a] = t_max[a]; }
  }
  double t0 = span.t_in;
  const int max_cells = dims.x + dims.y + dims.z + 3;
  for (int n = 0; n < max_cells && t0 < span.t_out; ++n) {
    const double t1 = std::min({t_max.x, t_max.y, t_max.z, span.t_out});
    if (t1 > t0 && !visit(cell, t0, t1)) return;
    t0 = std::max(t0, t1);
    int a = 0;
    if (t_max.y < t_max[a]) a = 1;
    if (t_max.z < t_max[a]) a = 2;
    cell[a] += step[a];
    if (cell[a] < 0 || cell[a] > dims[a] - 2) return;
    t_max[a] += t_delta[a];
  }
}

}  // namespace

std::optional<double> first_hit_grid(const GridField& field, const IndexRay& ray, Span span, float iso,
                                     std::uint64_t& cells, std::optional<bool> start_state) {
  if (span.empty()) return std::nullopt;
  const bool start_inside =
      start_state ? *start_state : inside_iso(field.sample(ray.origin + span.t_in * ray.direction), iso);
  std::optional<double> hit;
  CellCorners v;
  walk_cells(field, ray, span, [&](const glm::ivec3& cell, double t0, double t1) {
    ++cells;
    field.corners(cell, v);
    for (double& c : v) c -= iso;
    // A cell whose corners all lie on one side is wholly on that side (the interpolant is a convex
    // combination of them), exactly, where the ray's cubic is not: its expanded coefficients may
    // round a value that is exactly 0 at a face (a corner equal to the iso-value) to just below,
    // and report crossings that do not exist (hvr stress, case 5). Such a cell either continues
    // the state or, when the last cell's cubic rounded the shared face the other way, changes it
    // at its entry.
    const bool all_inside = std::all_of(v.begin(), v.end(), [](double c) { return c >= 0.0; });
    const bool all_outside = std::all_of(v.begin(), v.end(), [](double c) { return c < 0.0; });
    if (all_inside || all_outside) {
      if (all_inside == start_inside) return true;
      hit = t0;
      return false;
    }
    const glm::dvec3 local = ray.origin + t0 * ray.direction - glm::dvec3(cell);
    if (auto tau = first_state_change(ray_cubic(v, local, ray.direction), t1 - t0, start_inside)) {
      hit = t0 + *tau;
      return false;
    }
    return true;
  });
  return hit;
}

float max_intensity_grid(const GridField& field, const IndexRay& ray, Span span, std::uint64_t& cells) {
  double m = -1.0;
  CellCorners v;
  walk_cells(field, ray, span, [&](const glm::ivec3& cell, double t0, double t1) {
    ++cells;
    field.corners(cell, v);
    const glm::dvec3 local = ray.origin + t0 * ray.direction - glm::dvec3(cell);
    m = std::max(m, cubic_maximum(ray_cubic(v, local, ray.direction), t1 - t0));
    return true;
  });
  return static_cast<float>(m);
}

std::optional<double> first_hit_analytic(const AnalyticFieldSampler& field, const IndexRay& ray, Span span,
                                         const MarchSettings& s, std::uint64_t& samples) {
  if (span.empty()) return std::nullopt;
  auto at = [&](double t) { ++samples; return field.sample(ray.origin + t * ray.direction); };
  const bool start = inside_iso(at(span.t_in), s.iso_value);
  double prev = span.t_in;
  for (double k = std::floor(span.t_in / s.step) + 1.0;; k += 1.0) {
    const double t = std::min(k * s.step, span.t_out);
    if (inside_iso(at(t), s.iso_value) != start) {
      double a = prev, b = t;
      for (int it = 0; it < 60; ++it) {
        const double m = 0.5 * (a + b);
        if (inside_iso(at(m), s.iso_value) == start) a = m; else b = m;
      }
      return b;
    }
    if (t >= span.t_out) return std::nullopt;
    prev = t;
  }
}

// ---- the renderer ----

MarchSettings make_march_settings(const Scene& scene, double step, double early_termination) {
  MarchSettings s;
  s.step = step * scene.reference_length;
  s.reference_length = scene.reference_length;
  s.full_step = OpacityCorrection(static_cast<float>(step));
  s.early_termination = static_cast<float>(early_termination);
  s.shading = scene.shading.enabled;
  s.phong = scene.shading;
  s.iso_value = scene.iso_value;
  s.iso_color = scene.iso_color;
  if (scene.clip && scene.volume) {
    s.clip = &*scene.clip;
    s.world_origin = scene.volume->origin();
    s.world_spacing = scene.volume->spacing();
  }
  return s;
}

RaycastOptions parse_raycast_options(const MethodOptions& options) {
  RaycastOptions o;
  JsonReader r(options.json, options.file, "method");
  o.step = r.number("step", o.step, 1e-3, 16.0);
  o.early_termination = r.number("early_termination", o.early_termination, 0.5, 1.0);
  o.empty_space_skipping = r.boolean("empty_space_skipping", o.empty_space_skipping);
  r.finish();
  o.threads = options.threads;
  return o;
}

StructuredRaycaster::StructuredRaycaster(const RaycastOptions& options, bool analytic)
    : options_(options), analytic_(analytic) {}

void StructuredRaycaster::prepare(const Scene& scene) {
  require_input(scene, name(), false);
  require_support(scene, name(), {.local_mip = true, .clip = true, .spherical = true});
  if (scene.clip && (scene.mode == Mode::kLmip || scene.mode == Mode::kDmip))
    throw InputError(scene.file + ": clip: " + std::string(name()) + " clips modes dvr, mip and iso, not " +
                     std::string(to_string(scene.mode)));
  scene_ = &scene;
  spherical_.reset();
  if (scene.spherical) {  // a shell: world-space fields and their own march (docs/spherical.md)
    spherical_ = std::make_unique<SphericalRaycaster>(scene, analytic_, options_.step, options_.early_termination,
                                                      options_.threads);
    return;
  }
  const Volume& volume = *scene.volume;
  origin_ = volume.origin();
  spacing_ = volume.spacing();
  // Documented rule: a volume with an extent of 1 on any axis spans no cells, so nothing is drawn.
  empty_domain_ = glm::any(glm::lessThan(volume.dims(), glm::ivec3(2)));
  settings_ = make_march_settings(scene, options_.step, options_.early_termination);
  grid_.reset();
  continuous_.reset();
  if (analytic_) {
    if (!scene.analytic)
      throw InputError(scene.file + ": method.name: raycast-analytic needs a built-in phantom (volume \"" +
                       scene.volume_name + "\" has no analytic function)");
    continuous_.emplace(scene.analytic, volume, scene.window);
  } else if (!empty_domain_) {
    // Gradients only when something is shaded; the block map only when skipping is on.
    const bool gradients = scene.shading.enabled;
    grid_.emplace(volume, scene.window, gradients);
    if (options_.empty_space_skipping && scene.mode == Mode::kDvr) grid_->build_empty_blocks(scene.transfer_function);
  }
}

IndexRay index_ray(const Ray& world, const glm::dvec3& origin, const glm::dvec3& spacing) {
  return IndexRay{(world.origin - origin) / spacing, world.direction / spacing, world.direction};
}

template <class Field>
glm::vec4 trace_ray(const Field& field, const TraceSetup& setup, const Ray& world, std::uint64_t& work,
                    std::uint64_t& rays, Span active) {
  const Scene& scene = *setup.scene;
  const MarchSettings& settings = *setup.settings;
  const IndexRay ray = index_ray(world, setup.origin, setup.spacing);
  const glm::dvec3 hi = glm::dvec3(scene.volume->dims() - 1);
  const Span span = clip_to_box(ray, hi, 0.0);
  if (!span.empty()) ++rays;
  glm::vec4 c(0.0f);
  switch (scene.mode) {
    case Mode::kDvr:
      c = march_dvr(field, scene.transfer_function, ray, span, settings, work, active);
      break;
    case Mode::kMip: {
      float m;
      // Under a clip the grid's MIP, too, is taken at the kept lattice samples (docs/stencil-clip.md).
      if constexpr (std::is_same_v<Field, GridField>)
        m = settings.clip ? march_mip(field, ray, span, settings, work) : max_intensity_grid(field, ray, span, work);
      else m = march_mip(field, ray, span, settings, work);
      if (m >= 0.0f) {
        const glm::vec4 tf = scene.transfer_function.evaluate(m);
        c = glm::vec4(glm::vec3(tf) * tf.a, tf.a);
      }
      break;
    }
    case Mode::kLmip:
    case Mode::kDmip: {
      float m;
      if (scene.mode == Mode::kLmip) {
        m = march_lmip(field, ray, span, settings, scene.lmip.threshold, work);
      } else {
        // Depth runs over the domain's bounding sphere along the ray (docs/scene-format.md).
        glm::dvec3 box_lo, box_hi;
        scene.domain(box_lo, box_hi);
        const double centre = glm::dot(0.5 * (box_lo + box_hi) - world.origin, world.direction);
        const double radius = 0.5 * glm::length(box_hi - box_lo);
        m = march_dmip(field, ray, span, settings, scene.dmip.front, scene.dmip.back, centre - radius, centre + radius,
                       work);
      }
      if (m >= 0.0f) {
        const glm::vec4 tf = scene.transfer_function.evaluate(m);
        c = glm::vec4(glm::vec3(tf) * tf.a, tf.a);
      }
      break;
    }
    case Mode::kIso: {
      std::optional<double> t;
      if (settings.clip) {
        if (!span.empty()) {
          const float iso = settings.iso_value;
          const bool inside = inside_iso(field.sample(ray.origin + span.t_in * ray.direction), iso);
          if constexpr (std::is_same_v<Field, GridField>) {
            t = first_hit_clipped(field, ray, span, settings, inside, [&](Span segment) {
              return first_hit_grid(field, ray, segment, iso, work, inside);
            }, work);
          } else {
            t = first_hit_clipped(field, ray, span, settings, inside, [&](Span segment) -> std::optional<double> {
              auto at = [&](double u) { ++work; return inside_iso(field.sample(ray.origin + u * ray.direction), iso); };
              if (at(segment.t_out) == inside) return std::nullopt;
              double a = segment.t_in, b = segment.t_out;
              for (int it = 0; it < 60; ++it) {
                const double m = 0.5 * (a + b);
                if (at(m) == inside) a = m; else b = m;
              }
              return b;
            }, work);
          }
        }
      } else if constexpr (std::is_same_v<Field, GridField>) {
        if (!span.empty()) {
          // The search starts where `active` does, from the state at the ray's entry.
          const bool inside = inside_iso(field.sample(ray.origin + span.t_in * ray.direction), settings.iso_value);
          const Span searched{std::max(span.t_in, active.t_in), std::min(span.t_out, active.t_out)};
          t = first_hit_grid(field, ray, searched, settings.iso_value, work, inside);
        }
      } else {
        t = first_hit_analytic(field, ray, span, settings, work);
      }
      if (t) {
        glm::vec3 color = settings.iso_color;
        if (settings.shading)
          color = shade(color, field.gradient(ray.origin + *t * ray.direction), -glm::vec3(world.direction), settings);
        c = glm::vec4(color, 1.0f);
      }
      break;
    }
  }
  return c + (1.0f - c.a) * scene.background;
}

template glm::vec4 trace_ray<GridField>(const GridField&, const TraceSetup&, const Ray&, std::uint64_t&, std::uint64_t&,
                                        Span);
template glm::vec4 trace_ray<AnalyticFieldSampler>(const AnalyticFieldSampler&, const TraceSetup&, const Ray&,
                                                   std::uint64_t&, std::uint64_t&, Span);

Image StructuredRaycaster::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  if (spherical_) return spherical_->render(view, stats);
  const auto start = std::chrono::steady_clock::now();
  Image image(view.width, view.height, scene_->background);
  if (empty_domain_) {
    stats.phases_ms.emplace_back("rays", 0.0);
    return image;
  }
  settings_.light_to_world = light_to_world(view, scene_->shading);

  constexpr int kTile = 16;
  const int tiles_x = (view.width + kTile - 1) / kTile, tiles_y = (view.height + kTile - 1) / kTile;
  const int tiles = tiles_x * tiles_y;
  const TraceSetup setup{scene_, &settings_, origin_, spacing_};
  std::uint64_t work = 0, rays = 0;
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) reduction(+ : work, rays)
  for (int tile = 0; tile < tiles; ++tile) {
    const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
    const int x1 = std::min(x0 + kTile, view.width), y1 = std::min(y0 + kTile, view.height);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) {
        const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
        image.at(x, y) = analytic_ ? trace_ray(*continuous_, setup, ray, work, rays) : trace_ray(*grid_, setup, ray, work, rays);
      }
  }
  // Grid iso-surfaces and MIP count the cells they solved; everything else counts samples.
  if (scene_->mode != Mode::kDvr && !analytic_) stats.voxels += work; else stats.samples += work;
  stats.rays += rays;
  stats.phases_ms.emplace_back(
      "rays", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  return image;
}

void register_methods() {
  register_tet_raycast_method();
  static const char* kHelp =
      "  step                  sample spacing in reference lengths (default 0.25, 0.001..16)\n"
      "  early_termination     stop a ray once its opacity reaches this (default 1 = off, 0.5..1)\n"
      "  empty_space_skipping  skip 8^3-cell blocks the transfer function makes transparent\n"
      "                        (exact: the image is unchanged; default false)\n";
  register_method("raycast",
                  std::string("Structured reference ray caster: trilinear grid, exact iso-surface.\n") + kHelp,
                  [](const MethodOptions& o) {
                    return std::make_unique<StructuredRaycaster>(parse_raycast_options(o), false);
                  });
  register_method("raycast-analytic",
                  std::string("Ground truth for built-in phantoms: samples the continuous function.\n") + kHelp,
                  [](const MethodOptions& o) {
                    return std::make_unique<StructuredRaycaster>(parse_raycast_options(o), true);
                  });
}

}  // namespace hvr::raycast
