// Volume storage, validation and the value range / normalisation policy.
#include "core/volume.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "core/errors.h"
#include "core/memory_budget.h"

namespace hvr {

std::string_view to_string(ScalarType type) {
  switch (type) {
    case ScalarType::kUint8: return "uint8";
    case ScalarType::kUint16: return "uint16";
    case ScalarType::kFloat32: return "float32";
  }
  return "?";
}

std::size_t bytes_per_voxel(ScalarType type) {
  switch (type) {
    case ScalarType::kUint8: return 1;
    case ScalarType::kUint16: return 2;
    case ScalarType::kFloat32: return 4;
  }
  return 0;
}

namespace detail {
void check_failed(const char* expr, const char* file, int line) {
  std::ostringstream out;
  out << file << ":" << line << ": check failed: " << expr;
  throw InvariantError(out.str());
}
}  // namespace detail

Volume::Volume(glm::ivec3 dims, ScalarType type, glm::dvec3 spacing, glm::dvec3 origin,
               std::string_view what)
    : dims_(dims), spacing_(spacing), origin_(origin), type_(type) {
  const char* axes = "xyz";
  for (int a = 0; a < 3; ++a) {
    if (dims[a] < 1 || dims[a] > kMaxVolumeExtent) {
      std::ostringstream out;
      out << what << ": dimension " << axes[a] << " = " << dims[a] << " is outside [1, "
          << kMaxVolumeExtent << "]";
      throw InputError(out.str());
    }
    if (!std::isfinite(spacing[a]) || spacing[a] <= 0.0) {
      std::ostringstream out;
      out << what << ": spacing " << axes[a] << " = " << spacing[a] << " is not a positive finite number";
      throw InputError(out.str());
    }
    if (!std::isfinite(origin[a])) {
      std::ostringstream out;
      out << what << ": origin " << axes[a] << " = " << origin[a] << " is not finite";
      throw InputError(out.str());
    }
  }
  // 65535^3 voxels of 4 bytes fits in 64 bits, but not always in memory: the budget decides.
  const std::size_t count = voxel_count();
  const std::size_t bytes = count * bytes_per_voxel(type);
  {
    std::ostringstream out;
    out << what << ": " << dims.x << "x" << dims.y << "x" << dims.z << " " << to_string(type);
    check_memory(bytes, out.str());
  }
  switch (type) {
    case ScalarType::kUint8: data_ = std::vector<std::uint8_t>(count, 0); break;
    case ScalarType::kUint16: data_ = std::vector<std::uint16_t>(count, 0); break;
    case ScalarType::kFloat32: data_ = std::vector<float>(count, 0.0f); break;
  }
}

std::size_t Volume::voxel_count() const {
  return static_cast<std::size_t>(dims_.x) * static_cast<std::size_t>(dims_.y) *
         static_cast<std::size_t>(dims_.z);
}

double Volume::min_spacing() const { return std::min({spacing_.x, spacing_.y, spacing_.z}); }

double Volume::value(std::size_t i) const {
  return std::visit([i](const auto& v) { return static_cast<double>(v[i]); }, data_);
}

void Volume::set_value(std::size_t i, double v) {
  range_valid_ = false;
  std::visit(
      [i, v](auto& data) {
        using T = typename std::decay_t<decltype(data)>::value_type;
        if constexpr (std::is_integral_v<T>) {
          const double r = std::round(v);
          HVR_CHECK(r >= 0.0 && r <= static_cast<double>(std::numeric_limits<T>::max()));
          data[i] = static_cast<T>(r);
        } else {
          data[i] = static_cast<T>(v);
        }
      },
      data_);
}

void* Volume::data() {
  return std::visit([](auto& v) { return static_cast<void*>(v.data()); }, data_);
}
const void* Volume::data() const {
  return std::visit([](const auto& v) { return static_cast<const void*>(v.data()); }, data_);
}

const ValueRange& Volume::range() const {
  if (range_valid_) return range_;
  ValueRange r;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  std::visit(
      [&](const auto& data) {
        for (const auto raw : data) {
          const double v = static_cast<double>(raw);
          if (std::isnan(v)) { ++r.nan_count; continue; }
          if (std::isinf(v)) { (v > 0 ? r.pos_inf_count : r.neg_inf_count)++; continue; }
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
      },
      data_);
  if (lo <= hi) { r.min = lo; r.max = hi; }
  range_ = r;
  range_valid_ = true;
  return range_;
}

std::vector<float> normalised_samples(const Volume& volume, const ValueWindow& window) {
  std::vector<float> out(volume.voxel_count());
  const double lo = window.lo, width = window.hi - window.lo;
  auto convert = [&](const auto& data) {
    for (std::size_t i = 0; i < data.size(); ++i) {
      const double v = static_cast<double>(data[i]);
      double s;
      if (std::isnan(v)) s = 0.0;
      else if (std::isinf(v)) s = v > 0 ? 1.0 : 0.0;
      else s = width > 0.0 ? std::clamp((v - lo) / width, 0.0, 1.0) : 0.0;  // same division as ValueWindow::normalise
      out[i] = static_cast<float>(s);
    }
  };
  volume.visit(convert);
  return out;
}

glm::vec3 central_difference_gradient(const std::vector<float>& s, glm::ivec3 dims, glm::dvec3 spacing, glm::ivec3 at) {
  const auto index = [&](const glm::ivec3& v) {
    return (static_cast<std::size_t>(v.z) * dims.y + v.y) * dims.x + v.x;
  };
  glm::vec3 d(0.0f);
  for (int axis = 0; axis < 3; ++axis) {
    glm::ivec3 lo = at, hi = at;
    if (lo[axis] > 0) --lo[axis];
    if (hi[axis] < dims[axis] - 1) ++hi[axis];
    const int n = hi[axis] - lo[axis];
    if (n > 0) d[axis] = static_cast<float>((s[index(hi)] - s[index(lo)]) / (n * spacing[axis]));
  }
  return d;
}

std::vector<glm::vec3> central_difference_gradients(const std::vector<float>& s, glm::ivec3 dims,
                                                    glm::dvec3 spacing) {
  std::vector<glm::vec3> g(s.size());
  std::size_t n = 0;
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i) g[n++] = central_difference_gradient(s, dims, spacing, {i, j, k});
  return g;
}

}  // namespace hvr
