// A scalar volume on a regular grid. World position of voxel (i, j, k) is
// origin + (i, j, k) * spacing; the rendered domain is the box spanned by the voxel centres.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include <glm/glm.hpp>

namespace hvr {

enum class ScalarType { kUint8, kUint16, kFloat32 };

std::string_view to_string(ScalarType type);
std::size_t bytes_per_voxel(ScalarType type);

// The finite values a volume holds, and how many are not finite.
struct ValueRange {
  double min = 0.0, max = 0.0;       // over finite voxels; both 0 when none is finite
  std::size_t nan_count = 0, pos_inf_count = 0, neg_inf_count = 0;
  bool empty() const { return max <= min; }
};

// The largest extent accepted per axis (and by every loader).
inline constexpr int kMaxVolumeExtent = 65535;

class Volume {
 public:
  Volume() = default;
  // Zero-filled volume. Throws InputError (naming `what`) on a zero or oversized extent,
  // an element count that overflows, or non-positive / non-finite spacing.
  Volume(glm::ivec3 dims, ScalarType type, glm::dvec3 spacing = glm::dvec3(1.0),
         glm::dvec3 origin = glm::dvec3(0.0), std::string_view what = "volume");

  glm::ivec3 dims() const { return dims_; }
  glm::dvec3 spacing() const { return spacing_; }
  glm::dvec3 origin() const { return origin_; }
  ScalarType type() const { return type_; }
  std::size_t voxel_count() const;
  std::size_t size_bytes() const { return voxel_count() * bytes_per_voxel(type_); }

  // World-space box spanned by the voxel centres (degenerate along an axis of extent 1).
  glm::dvec3 world_min() const { return origin_; }
  glm::dvec3 world_max() const { return origin_ + glm::dvec3(dims_ - 1) * spacing_; }
  // Smallest spacing: the default reference length of the optical model.
  double min_spacing() const;

  std::size_t index(int i, int j, int k) const {
    return (static_cast<std::size_t>(k) * dims_.y + j) * dims_.x + i;
  }
  // Raw value as double (NaN and Inf pass through).
  double value(std::size_t index) const;
  double value(int i, int j, int k) const { return value(index(i, j, k)); }
  void set_value(std::size_t index, double v);  // rounds and range-checks for integer types

  // Raw storage, x fastest; the vector type matches type().
  void* data();
  const void* data() const;
  template <class T> std::vector<T>& values() { return std::get<std::vector<T>>(data_); }
  template <class T> const std::vector<T>& values() const { return std::get<std::vector<T>>(data_); }

  // Calls f with the typed storage vector.
  template <class F> decltype(auto) visit(F&& f) const { return std::visit(std::forward<F>(f), data_); }

  // Finite range and non-finite counts (computed on first use, then cached; reset by set_value).
  const ValueRange& range() const;

 private:
  glm::ivec3 dims_{0};
  glm::dvec3 spacing_{1.0};
  glm::dvec3 origin_{0.0};
  ScalarType type_ = ScalarType::kUint8;
  std::variant<std::vector<std::uint8_t>, std::vector<std::uint16_t>, std::vector<float>> data_;
  mutable bool range_valid_ = false;
  mutable ValueRange range_;
};

// The normalisation every method uses: scalar s in [lo, hi] -> (s - lo) / (hi - lo).
// When hi == lo every finite value maps to 0 (documented in docs/optical-model.md).
struct ValueWindow {
  double lo = 0.0, hi = 1.0;
  double normalise(double v) const { return hi > lo ? (v - lo) / (hi - lo) : 0.0; }
};

// Normalised float copy of a volume under the documented sanitising policy:
// NaN -> 0 (the window's low end), +Inf -> 1, -Inf -> 0; finite values are normalised by `window`
// and clamped to [0, 1] (the transfer function's domain; values outside the window classify as
// its ends, which is what a window means).
std::vector<float> normalised_samples(const Volume& volume, const ValueWindow& window);

// The same at one voxel, for methods that keep no gradient volume (sweep's smooth normals).
glm::vec3 central_difference_gradient(const std::vector<float>& samples, glm::ivec3 dims, glm::dvec3 spacing,
                                      glm::ivec3 at);
// Central differences of normalised samples (x fastest) at every voxel, one-sided at the faces,
// in normalised units per world length (divided by the spacing): the gradients every shaded method
// interpolates.
std::vector<glm::vec3> central_difference_gradients(const std::vector<float>& samples, glm::ivec3 dims,
                                                    glm::dvec3 spacing);

}  // namespace hvr
