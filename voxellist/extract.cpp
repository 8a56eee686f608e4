// Extraction: docs/shearwarp.md describes the criteria and the resampling.
#include "voxellist/extract.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>

#include <omp.h>

#include "core/errors.h"
#include "core/memory_budget.h"

namespace hvr::voxellist {

void append_tile_entries(RenderList& list, const std::vector<std::uint32_t>& start, int nw, int tiles_u, int tiles_v,
                         std::uint16_t object) {
  for (int w = 0; w < nw; ++w)
    for (int tv = 0; tv < tiles_v; ++tv)
      for (int tu = 0; tu < tiles_u; ++tu) {
        const std::size_t key = (static_cast<std::size_t>(w) * static_cast<std::size_t>(tiles_v) + static_cast<std::size_t>(tv)) *
                                    static_cast<std::size_t>(tiles_u) + static_cast<std::size_t>(tu);
        if (start[key] == start[key + 1]) continue;
        RenderListEntry e;
        e.slice = w;
        e.offset_u = static_cast<std::uint16_t>(tu * kTile);
        e.offset_v = static_cast<std::uint16_t>(tv * kTile);
        e.first = start[key];
        e.last = e.first_clipped = e.last_clipped = e.last_in_slice = start[key + 1];
        e.object = object;
        for (std::uint32_t n = e.first; n < e.last_in_slice; ++n) {
          const auto u = static_cast<std::uint8_t>(Packed::u(list.words[n])), v = static_cast<std::uint8_t>(Packed::v(list.words[n]));
          e.u_min = std::min(e.u_min, u);
          e.u_max = std::max(e.u_max, u);
          e.v_min = std::min(e.v_min, v);
          e.v_max = std::max(e.v_max, v);
        }
        list.entries.push_back(e);
      }
}

namespace {

struct Record {
  std::uint16_t i, j;
  std::uint16_t value, gradient;
  float magnitude;
  std::uint16_t object;
  std::uint32_t hidden;
};

// The normalised field on the extraction grid, and its gradient (central differences on the
// original grid, interpolated trilinearly where the grid is resampled).
class GridSampler {
 public:
  GridSampler(const Volume& volume, const ValueWindow& window, const Grid& grid)
      : dims_(volume.dims()), spacing_(volume.spacing()), origin_(volume.origin()), grid_(grid),
        s_(normalised_samples(volume, window)) {}

  float value(int i, int j, int k) const {
    if (!grid_.resampled) return s_[index({i, j, k})];
    const glm::dvec3 q = to_original(i, j, k);
    glm::ivec3 c;
    glm::vec3 f;
    locate(q, c, f);
    float corner[8];
    for (int n = 0; n < 8; ++n) corner[n] = s_[index(c + glm::ivec3(n & 1, (n >> 1) & 1, n >> 2))];
    return trilinear(corner, f);
  }

  glm::vec3 gradient(int i, int j, int k) const {
    if (!grid_.resampled) return central_difference_gradient(s_, dims_, spacing_, {i, j, k});
    const glm::dvec3 q = to_original(i, j, k);
    glm::ivec3 c;
    glm::vec3 f;
    locate(q, c, f);
    glm::vec3 g(0.0f);
    for (int n = 0; n < 8; ++n) {
      const glm::ivec3 at = c + glm::ivec3(n & 1, (n >> 1) & 1, n >> 2);
      const float w = ((n & 1) ? f.x : 1.0f - f.x) * (((n >> 1) & 1) ? f.y : 1.0f - f.y) * ((n >> 2) ? f.z : 1.0f - f.z);
      if (w != 0.0f) g += w * central_difference_gradient(s_, dims_, spacing_, at);
    }
    return g;
  }

  // The label of the original voxel nearest to grid point (i, j, k).
  int label(const Volume& labels, int i, int j, int k) const {
    glm::ivec3 at{i, j, k};
    if (grid_.resampled) {
      const glm::dvec3 q = to_original(i, j, k);
      at = glm::clamp(glm::ivec3(glm::round(q)), glm::ivec3(0), dims_ - 1);
    }
    return static_cast<int>(std::lround(labels.value(index(at))));
  }

 private:
  std::size_t index(const glm::ivec3& v) const {
    return (static_cast<std::size_t>(v.z) * dims_.y + v.y) * dims_.x + v.x;
  }
  glm::dvec3 to_original(int i, int j, int k) const {
    const glm::dvec3 world = grid_.origin + glm::dvec3(i, j, k) * grid_.spacing;
    return glm::clamp((world - origin_) / spacing_, glm::dvec3(0.0), glm::dvec3(dims_ - 1));
  }
  void locate(const glm::dvec3& q, glm::ivec3& c, glm::vec3& f) const {
    c = glm::clamp(glm::ivec3(glm::floor(q)), glm::ivec3(0), glm::max(dims_ - 2, glm::ivec3(0)));
    f = glm::vec3(q - glm::dvec3(c));
    for (int a = 0; a < 3; ++a)
      if (dims_[a] == 1) c[a] = 0, f[a] = 0.0f;
  }
  float trilinear(const float* v, const glm::vec3& f) const {
    const auto get = [&](int n) { return v[n]; };
    const float x00 = get(0) + (get(1) - get(0)) * f.x, x10 = get(2) + (get(3) - get(2)) * f.x;
    const float x01 = get(4) + (get(5) - get(4)) * f.x, x11 = get(6) + (get(7) - get(6)) * f.x;
    const float y0 = x00 + (x10 - x00) * f.y, y1 = x01 + (x11 - x01) * f.y;
    return y0 + (y1 - y0) * f.z;
  }

  glm::ivec3 dims_;
  glm::dvec3 spacing_, origin_;
  Grid grid_;
  std::vector<float> s_;
};

bool member(const ObjectRule& rule, float value, int label) {
  if (!rule.labels.empty() && std::find(rule.labels.begin(), rule.labels.end(), label) == rule.labels.end())
    return false;
  return !rule.has_range || (value >= rule.range_lo && value <= rule.range_hi);
}

// Buckets an object's voxels (in scan order z, y, x) into the copy for `axis`.
RenderList build_copy(const std::vector<std::vector<Record>>& slices, std::uint16_t object, int axis,
                      const Grid& grid, std::size_t count) {
  RenderList list;
  list.axis = axis;
  const std::array<int, 3> axes = copy_axes(axis);
  list.u_axis = axes[0];
  list.v_axis = axes[1];
  const int nu = grid.dims[axes[0]], nv = grid.dims[axes[1]], nw = grid.dims[axes[2]];
  const int tiles_u = (nu + kTile - 1) / kTile, tiles_v = (nv + kTile - 1) / kTile;
  const std::size_t keys = static_cast<std::size_t>(nw) * tiles_u * tiles_v;
  std::vector<std::uint32_t> start(keys + 1, 0);
  const auto key_of = [&](const glm::ivec3& p) {
    return (static_cast<std::size_t>(p[axes[2]]) * tiles_v + p[axes[1]] / kTile) * tiles_u + p[axes[0]] / kTile;
  };
  for (std::size_t k = 0; k < slices.size(); ++k)
    for (const Record& r : slices[k])
      if (r.object == object) ++start[key_of({r.i, r.j, static_cast<int>(k)}) + 1];
  for (std::size_t n = 0; n < keys; ++n) start[n + 1] += start[n];
  list.resize(count);
  std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
  for (std::size_t k = 0; k < slices.size(); ++k)
    for (const Record& r : slices[k]) {
      if (r.object != object) continue;
      const glm::ivec3 p{r.i, r.j, static_cast<int>(k)};
      list.store(fill[key_of(p)]++, static_cast<unsigned>(p[axes[0]]), static_cast<unsigned>(p[axes[1]]), r.value,
                 r.gradient, r.magnitude, r.hidden);
    }
  append_tile_entries(list, start, nw, tiles_u, tiles_v, object);
  return list;
}

}  // namespace

Grid extraction_grid(const Volume& volume) {
  Grid g;
  const glm::dvec3 s = volume.spacing();
  g.spacing = volume.min_spacing();
  g.origin = volume.origin();
  g.resampled = std::abs(s.x - s.y) > 1e-9 * g.spacing || std::abs(s.y - s.z) > 1e-9 * g.spacing;
  if (!g.resampled) {
    g.dims = volume.dims();
    return g;
  }
  for (int a = 0; a < 3; ++a)
    g.dims[a] = static_cast<int>(std::floor((volume.dims()[a] - 1) * s[a] / g.spacing + 1e-9)) + 1;
  return g;
}

Extraction extract(const Volume& volume, const Volume* labels, const ValueWindow& window,
                   const std::vector<ObjectRule>& rules, const GradientCodec& codec, int threads,
                   const KeepVoxel& keep) {
  const auto t0 = std::chrono::steady_clock::now();
  Extraction out;
  out.grid = extraction_grid(volume);
  if (rules.empty()) return out;
  const Grid& g = out.grid;
  if (g.dims.x > 65535 || g.dims.y > 65535 || g.dims.z > 65535)
    throw InputError("volume: the isotropic extraction grid would exceed 65535 voxels per axis");
  check_memory(static_cast<std::uint64_t>(volume.voxel_count()) * sizeof(float), "shearwarp: the normalised copy for extraction");
  const GridSampler field(volume, window, g);
  std::vector<std::vector<Record>> slices(static_cast<std::size_t>(g.dims.z));
  const int n_threads = threads > 0 ? threads : omp_get_max_threads();

  // The first object whose membership a grid voxel meets, or -1.
  const bool constrained = rules.size() > 1 || !rules.front().labels.empty() || rules.front().has_range;
  const auto object_at = [&](int i, int j, int k, float s) {
    const int label = labels ? field.label(*labels, i, j, k) : 0;
    for (std::size_t o = 0; o < rules.size(); ++o)
      if (member(rules[o], s, label)) return static_cast<int>(o);
    return -1;
  };
  // The records are checked against the memory budget as they grow (an InputError after the
  // loop), and any exception inside the parallel loop (the `keep` hook's, an allocation's) is
  // carried out of it instead of terminating.
  const std::uint64_t record_limit = memory_budget() / (3 * 13 + sizeof(Record));
  std::atomic<std::uint64_t> records{0};
  std::atomic<bool> stop{false};
  std::exception_ptr failure;
  std::mutex failure_mutex;
  std::vector<std::uint8_t> touches_face(rules.size(), 0);
  std::mutex face_mutex;
#pragma omp parallel for schedule(dynamic, 1) num_threads(n_threads)
  for (int k = 0; k < g.dims.z; ++k) {
    if (stop.load(std::memory_order_relaxed)) continue;
    std::vector<Record>& slice = slices[static_cast<std::size_t>(k)];
    std::vector<std::uint8_t> face(rules.size(), 0);
    try {
    for (int j = 0; j < g.dims.y; ++j)
      for (int i = 0; i < g.dims.x; ++i) {
        const float s = field.value(i, j, k);
        const int object = object_at(i, j, k, s);
        if (object < 0) continue;
        const ObjectRule& rule = rules[static_cast<std::size_t>(object)];
        if (rule.criterion == Criterion::kIso) {
          if (!(s >= rule.iso)) continue;
          if (i == 0 || j == 0 || k == 0 || i == g.dims.x - 1 || j == g.dims.y - 1 || k == g.dims.z - 1)
            face[static_cast<std::size_t>(object)] = 1;
          // The object's surface: a neighbour below the iso-value, or one that is not the object's
          // (so that an object touching another one is closed there too).
          bool below = false;
          for (int dk = -1; dk <= 1 && !below; ++dk)
            for (int dj = -1; dj <= 1 && !below; ++dj)
              for (int di = -1; di <= 1 && !below; ++di) {
                const int x = i + di, y = j + dj, z = k + dk;
                if (x < 0 || y < 0 || z < 0 || x >= g.dims.x || y >= g.dims.y || z >= g.dims.z) continue;
                const float n = field.value(x, y, z);
                below = n < rule.iso || (constrained && object_at(x, y, z, n) != object);
              }
          if (!below) continue;
        }
        const glm::vec3 grad = field.gradient(i, j, k);
        const float magnitude = glm::length(grad);
        if (rule.criterion == Criterion::kGradient && !(magnitude >= rule.gradient_threshold)) continue;
        if (keep && !keep(g.origin + glm::dvec3(i, j, k) * g.spacing)) continue;
        std::uint32_t hidden = 0;  // byte a: the clusters of copy a (render_list.h)
        if (rule.criterion == Criterion::kIso) {
          const glm::ivec3 at{i, j, k};
          for (int a = 0; a < 3; ++a) {
            const std::array<int, 3> axes = copy_axes(a);
            for (int sign = 0; sign < 2; ++sign) {
              glm::ivec3 front = at;
              front[a] += sign == 0 ? -1 : 1;  // a ray travelling +a crossed slice a - 1 first
              if (front[a] < 0 || front[a] >= g.dims[a]) continue;
              bool in[3][3];  // [du + 1][dv + 1]: inside the object's surface
              for (int du = -1; du <= 1; ++du)
                for (int dv = -1; dv <= 1; ++dv) {
                  glm::ivec3 q = front;
                  q[axes[0]] += du;
                  q[axes[1]] += dv;
                  bool inside = q[axes[0]] >= 0 && q[axes[1]] >= 0 && q[axes[0]] < g.dims[axes[0]] && q[axes[1]] < g.dims[axes[1]];
                  if (inside) {
                    const float n = field.value(q.x, q.y, q.z);
                    inside = n >= rule.iso && (!constrained || object_at(q.x, q.y, q.z, n) == object);
                  }
                  in[du + 1][dv + 1] = inside;
                }
              // The voxel of the front slice on the same base-plane pixel is at u + {0, 1} when the
              // per-slice shift grows toward the front (s >= 0 seen from slice w - 1), else u + {-1, 0}.
              for (int su_neg = 0; su_neg < 2; ++su_neg)
                for (int sv_neg = 0; sv_neg < 2; ++sv_neg) {
                  const int u0 = (sign == 0) == (su_neg == 0) ? 1 : 0, v0 = (sign == 0) == (sv_neg == 0) ? 1 : 0;
                  if (in[u0][v0] && in[u0 + 1][v0] && in[u0][v0 + 1] && in[u0 + 1][v0 + 1])
                    hidden |= 1u << (8 * a + 4 * sign + 2 * su_neg + sv_neg);
                }
            }
          }
        }
        slice.push_back({static_cast<std::uint16_t>(i), static_cast<std::uint16_t>(j),
                         static_cast<std::uint16_t>(std::lround(std::clamp(s, 0.0f, 1.0f) * 65535.0f)),
                         codec.encode(grad), magnitude, static_cast<std::uint16_t>(object), hidden});
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
      stop = true;
    }
    if (records.fetch_add(slice.size()) + slice.size() > record_limit) stop = true;
    std::lock_guard<std::mutex> lock(face_mutex);
    for (std::size_t o = 0; o < rules.size(); ++o) touches_face[o] |= face[o];
  }
  if (failure) std::rethrow_exception(failure);
  check_memory(records.load() * (3 * 13 + sizeof(Record)), "shearwarp: the RenderLists of this volume");
  out.scanned = static_cast<std::size_t>(g.dims.x) * g.dims.y * g.dims.z;

  std::vector<std::size_t> counts(rules.size(), 0);
  std::vector<float> max_magnitude(rules.size(), 0.0f);
  for (const auto& slice : slices)
    for (const Record& r : slice) {
      ++counts[r.object];
      max_magnitude[r.object] = std::max(max_magnitude[r.object], r.magnitude);
    }
  out.objects.resize(rules.size());
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::min(n_threads, 3)) collapse(2)
  for (int o = 0; o < static_cast<int>(rules.size()); ++o)
    for (int axis = 0; axis < 3; ++axis)
      out.objects[static_cast<std::size_t>(o)].copies[static_cast<std::size_t>(axis)] =
          build_copy(slices, static_cast<std::uint16_t>(o), axis, g, counts[static_cast<std::size_t>(o)]);
  for (std::size_t o = 0; o < rules.size(); ++o) {
    out.objects[o].cluster_culling = rules[o].criterion == Criterion::kIso && !touches_face[o] && !keep;
    out.objects[o].voxels = counts[o];
    out.objects[o].max_magnitude = max_magnitude[o];
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace hvr::voxellist
