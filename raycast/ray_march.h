// Ray-marching building blocks shared by the reference ray caster and the hybrid method:
// fields (trilinear grid, continuous function), box clipping, front-to-back compositing on a
// fixed sample lattice, MIP, and first-hit iso-surfaces. Positions are in the volume's index
// space (voxel centres at integers); the ray parameter t is in world units.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <vector>

#include <glm/glm.hpp>

#include "core/phantoms/phantoms.h"
#include "core/scene.h"
#include "core/transfer_function.h"
#include "raycast/cell_intersection.h"

namespace hvr::raycast {

// A ray in index space: p(t) = origin + t * direction, t in world units.
struct IndexRay {
  glm::dvec3 origin;
  glm::dvec3 direction;       // world direction / spacing (not unit)
  glm::dvec3 world_direction; // unit, world space (for shading)
};

// Parametric range of a ray inside the box [0, hi]^3 (index space); empty when t_out <= t_in.
// A zero direction component never divides (no 0 * inf).
struct Span {
  double t_in = 0.0, t_out = -1.0;
  bool empty() const { return !(t_out > t_in); }
  static Span everything() {
    return {-std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  }
  bool contains(double t) const { return t >= t_in && t <= t_out; }
};
Span clip_to_box(const IndexRay& ray, const glm::dvec3& hi, double t_min);

// The normalised volume, trilinearly interpolated, with optional central-difference gradients
// (normalised units per world length) and an optional empty-space block map.
class GridField {
 public:
  GridField() = default;
  GridField(const Volume& volume, const ValueWindow& window, bool with_gradients);

  glm::ivec3 dims() const { return dims_; }
  glm::dvec3 upper() const { return glm::dvec3(dims_ - 1); }
  float sample(const glm::dvec3& p) const;          // p in [0, dims - 1]
  glm::vec3 gradient(const glm::dvec3& p) const;    // requires with_gradients
  bool has_gradients() const { return !gradients_.empty(); }
  void corners(const glm::ivec3& cell, CellCorners& out) const;
  const std::vector<float>& samples() const { return s_; }
  // Bytes held: the normalised samples, the gradients and the block map, where built.
  std::uint64_t memory_bytes() const {
    return s_.size() * sizeof(float) + gradients_.size() * sizeof(glm::vec3) + empty_.size();
  }

  // Empty-space skipping: blocks of kBlock^3 cells whose value range has zero opacity.
  static constexpr int kBlock = 8;
  void build_empty_blocks(const TransferFunction& tf);
  bool has_empty_blocks() const { return !empty_.empty(); }
  // The t at which the ray leaves the block containing p (at parameter t), and whether that
  // block is empty.
  double block_exit(const IndexRay& ray, const glm::dvec3& p, bool& empty) const;

 private:
  glm::ivec3 dims_{0};
  glm::dvec3 spacing_{1.0};
  std::vector<float> s_;
  std::vector<glm::vec3> gradients_;
  glm::ivec3 blocks_{0};
  std::vector<std::uint8_t> empty_;
};

// The phantom's continuous function, normalised by the scene's window, in index space.
class AnalyticFieldSampler {
 public:
  AnalyticFieldSampler(std::shared_ptr<const phantoms::AnalyticField> field, const Volume& volume,
                       const ValueWindow& window);
  float sample(const glm::dvec3& p) const;
  glm::vec3 gradient(const glm::dvec3& p) const;  // central difference, h = 1e-4 world

 private:
  std::shared_ptr<const phantoms::AnalyticField> field_;
  glm::dvec3 origin_, spacing_;
  ValueWindow window_;
};

// The per-frame constants of the optical model.
struct MarchSettings {
  double step = 0.25;                 // world units
  OpacityCorrection full_step{0.25f}; // for samples that stand for exactly one step
  double reference_length = 1.0;      // world units
  float early_termination = 1.0f;     // stop once opacity >= this (1: never)
  bool shading = false;
  Shading phong;
  glm::vec3 light_to_world{0.0f, 0.0f, 1.0f};  // unit direction toward the light, world
  float iso_value = 0.5f;
  glm::vec3 iso_color{0.9f};
  // The scene's clip geometry (docs/stencil-clip.md): a sample at index-space p counts only when
  // the geometry keeps the world point world_origin + p * world_spacing. Null: nothing is clipped.
  const ClipGeometry* clip = nullptr;
  glm::dvec3 world_origin{0.0}, world_spacing{1.0};
  bool kept(const glm::dvec3& p) const { return clip == nullptr || clip->keeps(world_origin + p * world_spacing); }
};

// Phong with the documented rules (docs/optical-model.md): two-sided (the normal is flipped
// toward the viewer), and a zero gradient uses the view direction as its normal.
glm::vec3 shade(const glm::vec3& color, const glm::vec3& gradient, const glm::vec3& to_viewer,
                const MarchSettings& s);

// Front-to-back emission-absorption along the ray over [span.t_in, span.t_out], samples on the
// lattice t = k * step (k integer), each weighted by the length of its share of the span (the
// first and last absorb the partial ends, so a homogeneous chord integrates exactly).
// Only the samples whose t lies in `active` are taken (space leaping, 003 §3.2): the others are
// known to be transparent, so the lattice, the weights and the result are the full ray's.
template <class Field>
glm::vec4 march_dvr(const Field& field, const TransferFunction& tf, const IndexRay& ray, Span span,
                    const MarchSettings& s, std::uint64_t& samples, Span active = Span::everything());

// Maximum of the normalised scalar at the same lattice samples (plus the span's ends); the
// continuous field's MIP (the grid's is exact per cell, max_intensity_grid), and any field's MIP
// under a clip: only kept samples count, -1 when none is kept.
template <class Field>
float march_mip(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s,
                std::uint64_t& samples);

// LMIP (000 §4.1.4, docs/scene-format.md): the samples of the lattice (and the span's ends) at or
// above `threshold`, in ray order; the climb from the first of them goes on while the next is not
// smaller, and its last value is the ray's. With no sample at the threshold, the ray's maximum.
// -1 for an empty span.
template <class Field>
float march_lmip(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s, float threshold,
                 std::uint64_t& samples);

// DMIP: the largest value * weight(t) over the same samples, weight linear in t from `front` at
// t_front to `back` at t_back (the domain's bounding sphere along the ray). -1 for an empty span.
template <class Field>
float march_dmip(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s, float front, float back,
                 double t_front, double t_back, std::uint64_t& samples);

// The largest normalised scalar along the ray, exact per trilinear cell (-1 for an empty span).
float max_intensity_grid(const GridField& field, const IndexRay& ray, Span span, std::uint64_t& cells);

// First change of inside-ness (s >= iso) along the ray; exact per trilinear cell on a grid.
// `start_inside`: the state the search starts from (default: the state at span.t_in). The hybrid
// method searches from a later t with the state at the ray's entry, which no crossing separates.
std::optional<double> first_hit_grid(const GridField& field, const IndexRay& ray, Span span, float iso,
                                     std::uint64_t& cells, std::optional<bool> start_inside = std::nullopt);
// Same for a continuous field: lattice samples, then bisection of the bracketing step.
std::optional<double> first_hit_analytic(const AnalyticFieldSampler& field, const IndexRay& ray, Span span,
                                         const MarchSettings& s, std::uint64_t& samples);

// The iso-surface under s.clip (docs/stencil-clip.md). Samples: the span's ends and the lattice
// points between them; `start_inside` is the state at the ray's entry into the domain, clipped
// or not. Between two kept samples, search(Span) finds the first change away from that state
// (exact per cell on a grid, bisection for a continuous field). Where the ray enters the kept
// region (a clipped sample, then a kept one) with the state changed, the hit is the clip
// boundary, found by bisection of kept() between the two: the cut-open surface's cap.
template <class Field, class Search>
std::optional<double> first_hit_clipped(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s,
                                        bool start_inside, Search&& search, std::uint64_t& samples);

// ---- implementation of the inline functions and templates ----

namespace detail {
// Base cell and weights for trilinear interpolation at p (index space, inside [0, dims - 1]).
struct Trilinear {
  std::size_t base;
  std::size_t dx, dy, dz;
  float fx, fy, fz;
};
inline Trilinear locate(const glm::dvec3& p, const glm::ivec3& dims) {
  Trilinear t;
  int c[3];
  float f[3];
  for (int a = 0; a < 3; ++a) {
    const double q = std::clamp(p[a], 0.0, static_cast<double>(dims[a] - 1));
    int i = static_cast<int>(q);
    if (i > dims[a] - 2) i = std::max(dims[a] - 2, 0);
    c[a] = i;
    f[a] = static_cast<float>(q - i);
  }
  t.dx = dims.x > 1 ? 1 : 0;
  t.dy = dims.y > 1 ? static_cast<std::size_t>(dims.x) : 0;
  t.dz = dims.z > 1 ? static_cast<std::size_t>(dims.x) * dims.y : 0;
  t.base = (static_cast<std::size_t>(c[2]) * dims.y + c[1]) * dims.x + c[0];
  t.fx = f[0]; t.fy = f[1]; t.fz = f[2];
  return t;
}
template <class T>
inline T interpolate(const std::vector<T>& v, const Trilinear& t) {
  const std::size_t b = t.base;
  const T c00 = v[b] + (v[b + t.dx] - v[b]) * t.fx;
  const T c10 = v[b + t.dy] + (v[b + t.dy + t.dx] - v[b + t.dy]) * t.fx;
  const T c01 = v[b + t.dz] + (v[b + t.dz + t.dx] - v[b + t.dz]) * t.fx;
  const T c11 = v[b + t.dz + t.dy] + (v[b + t.dz + t.dy + t.dx] - v[b + t.dz + t.dy]) * t.fx;
  const T c0 = c00 + (c10 - c00) * t.fy;
  const T c1 = c01 + (c11 - c01) * t.fy;
  return c0 + (c1 - c0) * t.fz;
}
}  // namespace detail

inline float GridField::sample(const glm::dvec3& p) const {
  return detail::interpolate(s_, detail::locate(p, dims_));
}
inline glm::vec3 GridField::gradient(const glm::dvec3& p) const {
  return detail::interpolate(gradients_, detail::locate(p, dims_));
}


inline glm::vec3 shade(const glm::vec3& color, const glm::vec3& gradient, const glm::vec3& to_viewer,
                       const MarchSettings& s) {
  const float len = glm::length(gradient);
  glm::vec3 n = len > 1e-12f ? gradient / len : to_viewer;
  if (glm::dot(n, to_viewer) < 0.0f) n = -n;
  const glm::vec3& l = s.light_to_world;
  const float diffuse = std::max(0.0f, glm::dot(n, l));
  const glm::vec3 h = glm::normalize(l + to_viewer);
  const float spec = diffuse > 0.0f ? std::pow(std::max(0.0f, glm::dot(n, h)), s.phong.shininess) : 0.0f;
  // Clamped per channel (docs/optical-model.md): a lit colour never exceeds white.
  return glm::min(color * (s.phong.ambient + s.phong.diffuse * diffuse) + glm::vec3(s.phong.specular * spec), glm::vec3(1.0f));
}

// Straight colour (shaded when shading is on) and per-reference opacity at p.
template <class Field>
[[gnu::always_inline]] inline glm::vec4 classify(const Field& field, const TransferFunction& tf, const glm::dvec3& p,
                                                 const MarchSettings& s, const glm::vec3& to_viewer) {
  glm::vec4 c = tf.evaluate(field.sample(p));
  if (s.shading && c.a > 0.0f) c = glm::vec4(shade(glm::vec3(c), field.gradient(p), to_viewer, s), c.a);
  return c;
}

template <class Field>
glm::vec4 march_dvr(const Field& field, const TransferFunction& tf, const IndexRay& ray, Span span,
                    const MarchSettings& s, std::uint64_t& samples, Span active) {
  glm::vec4 acc(0.0f);
  if (span.empty()) return acc;
  const double step = s.step;
  const double k_first = std::ceil(span.t_in / step);
  const double k_last = std::floor(span.t_out / step);
  const glm::vec3 to_viewer = -glm::vec3(ray.world_direction);
  const float inv_ref = static_cast<float>(1.0 / s.reference_length);
  // A sample standing for a partial length (the chord's ends) takes the exact correction.
  auto partial = [&](double t, double length) {
    if (!active.contains(t)) return;
    const glm::dvec3 p = ray.origin + t * ray.direction;
    if (!s.kept(p)) return;  // clipped: transparent
    ++samples;
    const glm::vec4 c = classify(field, tf, p, s, to_viewer);
    acc += (1.0f - acc.a) * associated_segment(c, static_cast<float>(length) * inv_ref);
  };
  if (k_first > k_last) {  // no lattice point inside: one sample for the whole (short) span
    partial(0.5 * (span.t_in + span.t_out), span.t_out - span.t_in);
    return acc;
  }
  if (k_first == k_last) {  // one lattice point: it stands for the whole chord
    partial(k_first * step, span.t_out - span.t_in);
    return acc;
  }
  partial(k_first * step, k_first * step + 0.5 * step - span.t_in);
  // Interior samples, each one full step: the hot loop, with the accumulator in registers.
  glm::vec4 a = acc;
  std::uint64_t n = 0;
  double check_blocks_from = -std::numeric_limits<double>::infinity();  // inside a non-empty block until then
  // The interior samples that `active` keeps: k in [k_begin, k_end).
  const double k_begin = std::max(k_first + 1.0, std::ceil(active.t_in / step));
  const double k_end = std::min(k_last, std::floor(active.t_out / step) + 1.0);
  double k = k_begin;
  for (; k < k_end && a.a < s.early_termination; k += 1.0) {
    const double t = k * step;
    const glm::dvec3 p = ray.origin + t * ray.direction;
    if constexpr (requires { field.has_empty_blocks(); }) {
      if (t >= check_blocks_from && field.has_empty_blocks()) {
        bool empty = false;
        const double exit = field.block_exit(ray, p, empty);
        if (empty && exit > t) {  // every sample in the block is transparent: jump past it
          k = std::max(k, std::min(std::ceil(exit / step), k_end) - 1.0);
          continue;
        }
        check_blocks_from = exit;  // look again once the ray has left this block
      }
    }
    if (!s.kept(p)) continue;  // clipped: transparent
    ++n;
    const glm::vec4 c = classify(field, tf, p, s, to_viewer);
    if (c.a > 0.0f) a += (1.0f - a.a) * s.full_step.segment(c);
  }
  samples += n;
  acc = a;
  if (acc.a < s.early_termination) partial(k_last * step, span.t_out - (k_last * step - 0.5 * step));
  return acc;
}

template <class Field>
float march_mip(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s,
                std::uint64_t& samples) {
  if (span.empty()) return -1.0f;
  float m = -1.0f;
  auto take = [&](double t) {
    const glm::dvec3 p = ray.origin + t * ray.direction;
    if (!s.kept(p)) return;  // clipped: ignored
    m = std::max(m, field.sample(p));
    ++samples;
  };
  take(span.t_in);
  take(span.t_out);
  for (double k = std::ceil(span.t_in / s.step); k * s.step <= span.t_out; k += 1.0) take(k * s.step);
  return m;
}

namespace detail {
// Calls f(t) for t_in, every lattice t = k * step inside (t_in, t_out), and t_out, in order.
template <class F>
void for_each_sample(Span span, double step, F&& f) {
  f(span.t_in);
  for (double k = std::floor(span.t_in / step) + 1.0; k * step < span.t_out; k += 1.0) f(k * step);
  if (span.t_out > span.t_in) f(span.t_out);
}
}  // namespace detail

template <class Field>
float march_lmip(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s, float threshold,
                 std::uint64_t& samples) {
  if (span.empty()) return -1.0f;
  float maximum = -1.0f, climb = -1.0f;
  bool climbing = false, done = false;
  detail::for_each_sample(span, s.step, [&](double t) {
    if (done) return;
    const float v = field.sample(ray.origin + t * ray.direction);
    ++samples;
    maximum = std::max(maximum, v);
    if (v < threshold) return;  // below the threshold: not part of the climb (the paper's rule)
    if (!climbing) {
      climbing = true;
      climb = v;
    } else if (v >= climb) {
      climb = v;
    } else {
      done = true;
    }
  });
  return climbing ? climb : maximum;
}

template <class Field, class Search>
std::optional<double> first_hit_clipped(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s,
                                        bool start_inside, Search&& search, std::uint64_t& samples) {
  if (span.empty()) return std::nullopt;
  std::optional<double> hit;
  bool first = true, prev_kept = false;
  double prev_t = span.t_in;
  detail::for_each_sample(span, s.step, [&](double t) {
    if (hit) return;
    const glm::dvec3 p = ray.origin + t * ray.direction;
    const bool kept = s.kept(p);
    if (!first && kept) {
      if (prev_kept) {
        hit = search(Span{prev_t, t});
      } else {
        ++samples;
        if (inside_iso(field.sample(p), s.iso_value) != start_inside) {
          double a = prev_t, b = t;  // a clipped, b kept
          for (int it = 0; it < 60; ++it) {
            const double m = 0.5 * (a + b);
            if (s.kept(ray.origin + m * ray.direction)) b = m; else a = m;
          }
          hit = b;
        }
      }
    }
    first = false;
    prev_t = t;
    prev_kept = kept;
  });
  return hit;
}

template <class Field>
float march_dmip(const Field& field, const IndexRay& ray, Span span, const MarchSettings& s, float front, float back,
                 double t_front, double t_back, std::uint64_t& samples) {
  if (span.empty()) return -1.0f;
  float m = -1.0f;
  const double extent = std::max(t_back - t_front, 1e-300);
  detail::for_each_sample(span, s.step, [&](double t) {
    const double f = std::clamp((t - t_front) / extent, 0.0, 1.0);
    const float weight = static_cast<float>(front + (back - front) * f);
    m = std::max(m, field.sample(ray.origin + t * ray.direction) * weight);
    ++samples;
  });
  return m;
}

}  // namespace hvr::raycast
