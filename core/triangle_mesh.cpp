// Closed triangle meshes (core/triangle_mesh.h): the closedness check, the binned ray-parity
// inside test, and the exact orientation predicates, all in world coordinates.
#include "core/triangle_mesh.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "core/errors.h"
#include "core/memory_budget.h"

namespace hvr {

namespace {

// ---------------------------------------------------------------------------------------------
// Exact signs of sums of products of doubles. Every finite double is m * 2^e with an integer
// 0 <= m < 2^53, so a product of up to three of them is an integer below 2^159 times a power of
// two, and a sum of such products is an integer once all are shifted to the smallest exponent.
// The sum is kept as two unsigned multi-word integers (positive and negative terms), compared at
// the end. Slow (up to ~200 words) but only reached when the floating-point filter cannot decide.

struct Dyadic {
  std::uint64_t mantissa;
  int exponent;
  bool negative;
};

Dyadic decompose(double x) {
  HVR_CHECK(std::isfinite(x));
  int exponent = 0;
  const double fraction = std::frexp(std::abs(x), &exponent);  // |x| = fraction * 2^exponent
  // fraction is in [0.5, 1) (frexp normalises subnormals too), so fraction * 2^53 is an integer.
  return {static_cast<std::uint64_t>(std::ldexp(fraction, 53)), exponent - 53, std::signbit(x)};
}

// A signed product of up to three doubles.
struct Product {
  std::array<double, 3> factors;
  int count;
  bool negate;
};

constexpr std::size_t kAccumulatorWords = 256;  // 8192 bits: exponents span at most ~6300 bits

// acc += value * 2^(32 * word).
void add_at(std::array<std::uint32_t, kAccumulatorWords>& acc, std::size_t word, std::uint64_t value) {
  while (value != 0) {
    HVR_CHECK(word < acc.size());
    const std::uint64_t sum = std::uint64_t{acc[word]} + (value & 0xffffffffu);
    acc[word] = static_cast<std::uint32_t>(sum);
    value = (value >> 32) + (sum >> 32);
    ++word;
  }
}

int exact_sign(const Product* terms, std::size_t count) {
  struct Term {
    std::array<std::uint32_t, 8> words;  // little-endian magnitude
    int size;
    int exponent;
    bool negative;
  };
  std::array<Term, 24> scaled{};
  HVR_CHECK(count <= scaled.size());
  std::size_t used = 0;
  int min_exponent = std::numeric_limits<int>::max();
  for (std::size_t i = 0; i < count; ++i) {
    Term t{};
    t.words[0] = 1;
    t.size = 1;
    t.negative = terms[i].negate;
    bool zero = false;
    for (int f = 0; f < terms[i].count; ++f) {
      const Dyadic d = decompose(terms[i].factors[static_cast<std::size_t>(f)]);
      if (d.mantissa == 0) {
        zero = true;
        break;
      }
      t.exponent += d.exponent;
      t.negative = t.negative != d.negative;
      // t.words *= mantissa, the mantissa as two 32-bit words (schoolbook).
      const std::array<std::uint64_t, 2> m{d.mantissa & 0xffffffffu, d.mantissa >> 32};
      std::array<std::uint32_t, 8> out{};
      for (int w = 0; w < t.size; ++w) {
        std::uint64_t carry = 0;
        for (int j = 0; j < 2; ++j) {
          const std::uint64_t v = std::uint64_t{t.words[static_cast<std::size_t>(w)]} * m[static_cast<std::size_t>(j)] +
                                  out[static_cast<std::size_t>(w + j)] + carry;
          out[static_cast<std::size_t>(w + j)] = static_cast<std::uint32_t>(v);
          carry = v >> 32;
        }
        out[static_cast<std::size_t>(w + 2)] = static_cast<std::uint32_t>(carry);
      }
      t.words = out;
      t.size += 2;
    }
    if (zero) continue;
    min_exponent = std::min(min_exponent, t.exponent);
    scaled[used++] = t;
  }
  if (used == 0) return 0;

  std::array<std::uint32_t, kAccumulatorWords> positive{}, negative{};
  for (std::size_t i = 0; i < used; ++i) {
    const Term& t = scaled[i];
    const auto shift = static_cast<std::size_t>(t.exponent - min_exponent);
    const std::size_t word = shift / 32, bit = shift % 32;
    auto& acc = t.negative ? negative : positive;
    for (int w = 0; w < t.size; ++w) {
      add_at(acc, word + static_cast<std::size_t>(w), std::uint64_t{t.words[static_cast<std::size_t>(w)]} << bit);
    }
  }
  for (std::size_t w = kAccumulatorWords; w-- > 0;) {
    if (positive[w] != negative[w]) return positive[w] > negative[w] ? 1 : -1;
  }
  return 0;
}

// The floating-point filters below follow Shewchuk, "Adaptive Precision Floating-Point
// Arithmetic and Fast Robust Geometric Predicates" (1997), §4.3 (error bounds A of orient2d and
// orient3d). His bounds assume no overflow and no underflow; they hold here because every
// coordinate difference is 0 or of magnitude in [2^-300, 2^300], so every product of up to three
// lies in [2^-900, 2^900] or is exactly 0. Otherwise the exact path decides.
constexpr double kEpsilon = 0x1p-53;
constexpr double kOrient2dBound = (3.0 + 16.0 * kEpsilon) * kEpsilon;
constexpr double kOrient3dBound = (7.0 + 56.0 * kEpsilon) * kEpsilon;

bool filterable(double difference) {
  const double m = std::abs(difference);
  return m == 0.0 || (m >= 0x1p-300 && m <= 0x1p300);
}

int sign_of(double x) { return x > 0.0 ? 1 : -1; }

// Sign of the projection's orientation for the perturbed point q + (h, h^2): det[u - q; v - q]
// gains h (u[1] - v[1]) + h^2 (v[0] - u[0]), so a tie falls to the first non-zero of those.
// Antisymmetric in (u, v), so two triangles sharing an edge always put q on opposite sides.
// 0 only when u == v.
int perturbed_side(const glm::dvec2& u, const glm::dvec2& v, const glm::dvec2& q) {
  const int s = orientation_2d(u, v, q);
  if (s != 0) return s;
  if (u[1] != v[1]) return u[1] > v[1] ? 1 : -1;
  if (v[0] != u[0]) return v[0] > u[0] ? 1 : -1;
  return 0;
}

// Shortest round-trip text, for messages.
std::string text_of(double v) {
  char buffer[64];
  const auto [end, ec] = std::to_chars(buffer, buffer + sizeof buffer, v);
  return ec == std::errc() ? std::string(buffer, end) : std::string("?");
}

std::string text_of(const glm::dvec3& v) {
  std::string out = "(";
  out.append(text_of(v.x)).append(", ").append(text_of(v.y)).append(", ").append(text_of(v.z)).append(")");
  return out;
}

template <class... Args>
[[noreturn]] void mesh_error(std::string_view what, const Args&... args) {
  std::ostringstream out;
  out << what << ": ";
  (out << ... << args);
  throw InputError(out.str());
}

constexpr int kMaxBinsPerSide = 512;

}  // namespace

int orientation_2d(const glm::dvec2& a, const glm::dvec2& b, const glm::dvec2& c) {
  const double acx = a.x - c.x, bcx = b.x - c.x, acy = a.y - c.y, bcy = b.y - c.y;
  if (filterable(acx) && filterable(bcx) && filterable(acy) && filterable(bcy)) {
    const double left = acx * bcy, right = acy * bcx;
    const double det = left - right;
    const double sum = std::abs(left) + std::abs(right);
    const double bound = kOrient2dBound * sum;
    if (det > bound || -det > bound) return sign_of(det);
    if (sum == 0.0) return 0;  // both products exactly 0 (no underflow in range)
  }
  // det[a - c; b - c] = a0 b1 - a1 b0 - c0 b1 + c1 b0 - a0 c1 + a1 c0.
  const Product terms[] = {
      {{a.x, b.y, 0.0}, 2, false}, {{a.y, b.x, 0.0}, 2, true}, {{c.x, b.y, 0.0}, 2, true},
      {{c.y, b.x, 0.0}, 2, false}, {{a.x, c.y, 0.0}, 2, true}, {{a.y, c.x, 0.0}, 2, false},
  };
  return exact_sign(terms, std::size(terms));
}

int orientation_3d(const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, const glm::dvec3& d) {
  const double adx = a.x - d.x, bdx = b.x - d.x, cdx = c.x - d.x;
  const double ady = a.y - d.y, bdy = b.y - d.y, cdy = c.y - d.y;
  const double adz = a.z - d.z, bdz = b.z - d.z, cdz = c.z - d.z;
  if (filterable(adx) && filterable(bdx) && filterable(cdx) && filterable(ady) && filterable(bdy) &&
      filterable(cdy) && filterable(adz) && filterable(bdz) && filterable(cdz)) {
    const double bdxcdy = bdx * cdy, cdxbdy = cdx * bdy;
    const double cdxady = cdx * ady, adxcdy = adx * cdy;
    const double adxbdy = adx * bdy, bdxady = bdx * ady;
    const double det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady);
    const double permanent = (std::abs(bdxcdy) + std::abs(cdxbdy)) * std::abs(adz) +
                             (std::abs(cdxady) + std::abs(adxcdy)) * std::abs(bdz) +
                             (std::abs(adxbdy) + std::abs(bdxady)) * std::abs(cdz);
    const double bound = kOrient3dBound * permanent;
    if (det > bound || -det > bound) return sign_of(det);
    if (permanent == 0.0) return 0;
  }
  // det[a - d; b - d; c - d] = det(a, b, c) - det(d, b, c) - det(a, d, c) - det(a, b, d), each a
  // sum of six triple products (the terms with d twice vanish).
  std::array<Product, 24> terms{};
  std::size_t n = 0;
  auto add_det = [&](const glm::dvec3& r, const glm::dvec3& s, const glm::dvec3& t, bool negate) {
    terms[n++] = {{r.x, s.y, t.z}, 3, negate};
    terms[n++] = {{r.x, s.z, t.y}, 3, !negate};
    terms[n++] = {{r.y, s.x, t.z}, 3, !negate};
    terms[n++] = {{r.y, s.z, t.x}, 3, negate};
    terms[n++] = {{r.z, s.x, t.y}, 3, negate};
    terms[n++] = {{r.z, s.y, t.x}, 3, !negate};
  };
  add_det(a, b, c, false);
  add_det(d, b, c, true);
  add_det(a, d, c, true);
  add_det(a, b, d, true);
  return exact_sign(terms.data(), n);
}

void check_closed(const TriangleMesh& mesh, std::string_view what) {
  const std::size_t count = mesh.triangles.size();
  if (count < 4) mesh_error(what, "a closed mesh needs at least 4 triangles, this one has ", count);
  const std::size_t vertex_count = mesh.vertices.size();
  for (std::size_t i = 0; i < vertex_count; ++i) {
    const glm::dvec3& v = mesh.vertices[i];
    if (!std::isfinite(v.x) || !std::isfinite(v.y) || !std::isfinite(v.z)) {
      mesh_error(what, "vertex ", i, " ", text_of(v), " is not finite");
    }
  }
  check_memory(std::uint64_t{count} * 3 * sizeof(std::uint64_t), std::string(what) + ": edges");
  std::vector<std::uint64_t> edges;
  edges.reserve(count * 3);
  for (std::size_t t = 0; t < count; ++t) {
    const glm::ivec3& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || static_cast<std::size_t>(tri[k]) >= vertex_count) {
        mesh_error(what, "triangle ", t, " refers to vertex ", tri[k], ", which does not exist (there are ",
                   vertex_count, " vertices, counting from 0)");
      }
    }
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[2] == tri[0]) {
      mesh_error(what, "triangle ", t, " (vertices ", tri[0], ", ", tri[1], ", ", tri[2], ") repeats a vertex");
    }
    const glm::dvec3 &a = mesh.vertices[static_cast<std::size_t>(tri[0])],
                     &b = mesh.vertices[static_cast<std::size_t>(tri[1])],
                     &c = mesh.vertices[static_cast<std::size_t>(tri[2])];
    // Zero area exactly: the cross product vanishes, i.e. all three coordinate-plane
    // projections are degenerate.
    if (orientation_2d({a.x, a.y}, {b.x, b.y}, {c.x, c.y}) == 0 &&
        orientation_2d({a.y, a.z}, {b.y, b.z}, {c.y, c.z}) == 0 &&
        orientation_2d({a.z, a.x}, {b.z, b.x}, {c.z, c.x}) == 0) {
      mesh_error(what, "triangle ", t, " (vertices ", tri[0], ", ", tri[1], ", ", tri[2], ": ", text_of(a), ", ",
                 text_of(b), ", ", text_of(c), ") has zero area");
    }
    for (int k = 0; k < 3; ++k) {
      const auto u = static_cast<std::uint64_t>(tri[k]), v = static_cast<std::uint64_t>(tri[(k + 1) % 3]);
      edges.push_back((std::min(u, v) << 32) | std::max(u, v));
    }
  }
  std::sort(edges.begin(), edges.end());
  std::size_t bad = 0, first_bad = 0, first_bad_count = 0;
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && edges[j] == edges[i]) ++j;
    if (j - i != 2) {
      if (bad == 0) {
        first_bad = i;
        first_bad_count = j - i;
      }
      ++bad;
    }
    i = j;
  }
  if (bad != 0) {
    const std::uint64_t u = edges[first_bad] >> 32, v = edges[first_bad] & 0xffffffffu;
    mesh_error(what, "the edge between vertices ", u, " and ", v, " (counting from 0; ", text_of(mesh.vertices[u]),
               " and ", text_of(mesh.vertices[v]), ") is used by ", first_bad_count,
               first_bad_count == 1 ? " triangle" : " triangles", ", not 2, so the mesh is not closed (",
               bad, bad == 1 ? " edge is" : " edges are", " not used by exactly 2)");
  }
}

InsideTest::InsideTest(const TriangleMesh& closed_mesh) {
  const std::size_t vertex_count = closed_mesh.vertices.size();
  HVR_CHECK(closed_mesh.triangles.size() < std::numeric_limits<std::uint32_t>::max());
  check_memory(std::uint64_t{closed_mesh.triangles.size()} * sizeof(Triangle), "inside test: triangles");
  triangles_.reserve(closed_mesh.triangles.size());
  bool first = true;
  for (const glm::ivec3& tri : closed_mesh.triangles) {
    for (int k = 0; k < 3; ++k) HVR_CHECK(tri[k] >= 0 && static_cast<std::size_t>(tri[k]) < vertex_count);
    Triangle t{};
    t.a = closed_mesh.vertices[static_cast<std::size_t>(tri[0])];
    t.b = closed_mesh.vertices[static_cast<std::size_t>(tri[1])];
    t.c = closed_mesh.vertices[static_cast<std::size_t>(tri[2])];
    for (const glm::dvec3& v : {t.a, t.b, t.c}) {
      HVR_CHECK(std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z));
      lo_ = first ? v : glm::min(lo_, v);
      hi_ = first ? v : glm::max(hi_, v);
      first = false;
    }
    // A triangle whose (y, z) projection has no area is parallel to the ray: the perturbed ray
    // never meets it.
    t.orientation = orientation_2d({t.a.y, t.a.z}, {t.b.y, t.b.z}, {t.c.y, t.c.z});
    if (t.orientation == 0) continue;
    t.x_min = std::min({t.a.x, t.b.x, t.c.x});
    t.x_max = std::max({t.a.x, t.b.x, t.c.x});
    t.y_min = std::min({t.a.y, t.b.y, t.c.y});
    t.y_max = std::max({t.a.y, t.b.y, t.c.y});
    t.z_min = std::min({t.a.z, t.b.z, t.c.z});
    t.z_max = std::max({t.a.z, t.b.z, t.c.z});
    triangles_.push_back(t);
  }

  // About sqrt(n) bins per side, so that a typical triangle covers a few bins and a bin holds a
  // few triangles.
  const double side = std::ceil(std::sqrt(static_cast<double>(triangles_.size())));
  const int bins = static_cast<int>(std::clamp(side, 1.0, static_cast<double>(kMaxBinsPerSide)));
  const double extent_y = hi_.y - lo_.y, extent_z = hi_.z - lo_.z;
  bins_y_ = extent_y > 0.0 ? bins : 1;
  bins_z_ = extent_z > 0.0 ? bins : 1;
  // An infinite extent (overflow) gives 0 bins per unit: everything in bin 0, still correct.
  bins_per_y_ = extent_y > 0.0 ? bins_y_ / extent_y : 0.0;
  bins_per_z_ = extent_z > 0.0 ? bins_z_ / extent_z : 0.0;

  // A triangle goes into every bin its (y, z) box overlaps. bin_y and bin_z are monotone, so a
  // point inside that box falls into one of them.
  const std::size_t bin_count = static_cast<std::size_t>(bins_y_) * static_cast<std::size_t>(bins_z_);
  std::uint64_t entries = 0;
  for (const Triangle& t : triangles_) {
    entries += static_cast<std::uint64_t>(bin_y(t.y_max) - bin_y(t.y_min) + 1) *
               static_cast<std::uint64_t>(bin_z(t.z_max) - bin_z(t.z_min) + 1);
  }
  check_memory(entries * sizeof(std::uint32_t) + (bin_count + 1) * sizeof(std::size_t), "inside test: bins");
  bin_start_.assign(bin_count + 1, 0);
  for (const Triangle& t : triangles_) {
    for (int z = bin_z(t.z_min); z <= bin_z(t.z_max); ++z) {
      for (int y = bin_y(t.y_min); y <= bin_y(t.y_max); ++y) {
        ++bin_start_[static_cast<std::size_t>(z) * static_cast<std::size_t>(bins_y_) + static_cast<std::size_t>(y) + 1];
      }
    }
  }
  for (std::size_t i = 0; i < bin_count; ++i) bin_start_[i + 1] += bin_start_[i];
  bin_triangles_.resize(static_cast<std::size_t>(entries));
  std::vector<std::size_t> fill(bin_start_.begin(), bin_start_.end() - 1);
  for (std::size_t i = 0; i < triangles_.size(); ++i) {
    const Triangle& t = triangles_[i];
    for (int z = bin_z(t.z_min); z <= bin_z(t.z_max); ++z) {
      for (int y = bin_y(t.y_min); y <= bin_y(t.y_max); ++y) {
        const std::size_t bin = static_cast<std::size_t>(z) * static_cast<std::size_t>(bins_y_) + static_cast<std::size_t>(y);
        bin_triangles_[fill[bin]++] = static_cast<std::uint32_t>(i);
      }
    }
  }
}

int InsideTest::bin_y(double y) const {
  const double f = (y - lo_.y) * bins_per_y_;
  if (!(f >= 1.0)) return 0;  // below the first bin's end, or NaN (0 * inf)
  if (f >= bins_y_) return bins_y_ - 1;
  return static_cast<int>(f);
}

int InsideTest::bin_z(double z) const {
  const double f = (z - lo_.z) * bins_per_z_;
  if (!(f >= 1.0)) return 0;
  if (f >= bins_z_) return bins_z_ - 1;
  return static_cast<int>(f);
}

bool InsideTest::inside(const glm::dvec3& p) const {
  // The perturbed point p + (-h, h^2, h^4) is inside the box exactly when p is inside this
  // half-open one; outside it, the parity is even anyway. Also false for NaN.
  if (!(p.x > lo_.x && p.x <= hi_.x && p.y >= lo_.y && p.y < hi_.y && p.z >= lo_.z && p.z < hi_.z)) return false;
  const std::size_t bin =
      static_cast<std::size_t>(bin_z(p.z)) * static_cast<std::size_t>(bins_y_) + static_cast<std::size_t>(bin_y(p.y));
  const glm::dvec2 q(p.y, p.z);
  bool in = false;
  for (std::size_t i = bin_start_[bin]; i < bin_start_[bin + 1]; ++i) {
    const Triangle& t = triangles_[bin_triangles_[i]];
    // The perturbed (y, z) lies in a triangle only if y_min <= y < y_max and z_min <= z < z_max.
    // If p.x > x_max the plane is met behind p.
    if (p.y < t.y_min || p.y >= t.y_max || p.z < t.z_min || p.z >= t.z_max || p.x > t.x_max) continue;
    const glm::dvec2 a(t.a.y, t.a.z), b(t.b.y, t.b.z), c(t.c.y, t.c.z);
    if (perturbed_side(a, b, q) != t.orientation || perturbed_side(b, c, q) != t.orientation ||
        perturbed_side(c, a, q) != t.orientation) {
      continue;
    }
    // The ray meets the plane at x = p.x + det[a - p; b - p; c - p] / (twice the signed projected
    // area); on the plane itself the perturbed point is a hair behind it (-h along x): a crossing.
    if (p.x < t.x_min) {
      in = !in;
      continue;
    }
    const int o = orientation_3d(t.a, t.b, t.c, p);
    if (o == 0 || o == t.orientation) in = !in;
  }
  return in;
}

}  // namespace hvr
