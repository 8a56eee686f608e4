// tet-raycast: exact emission-absorption, MIP and iso-surfaces along rays through a tetrahedral
// mesh. World space; per ray the origin is moved to where the ray enters the mesh's box, and each
// face plane is evaluated from its smallest-index vertex, so the two cells sharing a face compute
// the same crossing t bit for bit (derivations and tolerances: docs/tet-raycast.md).
#include "raycast/tet_raycaster.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <omp.h>

#include "core/errors.h"
#include "core/json_reader.h"
#include "core/memory_budget.h"
#include "raycast/structured_raycaster.h"

namespace hvr::raycast {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// ---- ray / cell clipping ----

// Generic directions for the symbolic perturbation of a ray that lies in a face's plane: the ray
// is treated as moved by an infinitesimal multiple of the first of these that is not parallel to
// the face, so exactly one of the two cells sharing the face holds the stretch.
constexpr double kPerturbation[3][3] = {
    {0.5773502691896258, 0.3090169943749474, 0.7559289460184544},
    {-0.2672612419124244, 0.8017837257372732, 0.5345224838248488},
    {0.8164965809277260, -0.4082482904638630, 0.4082482904638631}};

// ---- the integral over one piece ----

// -mean of ln(1 - a) over a from p to q, both in [0, 1], a linear: with b = 1 - a and
// F(b) = b ln b - b, mean ln b = (F(b_q) - F(b_p)) / (b_q - b_p). Written with the larger b as
// base and e = 1 - b_lo / b_hi, it is -ln b_hi + 1 + (1 - e) ln(1 - e) / e, whose last two
// terms sum to e/2 + e^2/6 + ... = sum e^k / (k (k + 1)) (the series below e = 0.01, where the
// closed form would cancel).
double mean_extinction(double p, double q) {
  const double lo = std::min(p, q), hi = std::max(p, q);
  if (lo >= 1.0) return kInf;
  const double base = -std::log1p(-lo);
  if (hi == lo) return base;
  const double e = (hi - lo) / (1.0 - lo);  // in (0, 1]
  double rest;
  if (e < 1e-2) {
    // sum_{k=1..8} e^k / (k (k + 1)); the next term is below 1e-18 of the first.
    rest = 0.0;
    double ek = 1.0;
    for (int k = 1; k <= 8; ++k) {
      ek *= e;
      rest += ek / (k * (k + 1.0));
    }
  } else if (e >= 1.0) {
    rest = 1.0;  // b reaches 0 at one end: b ln b -> 0 there, the mean stays finite
  } else {
    rest = 1.0 + (1.0 - e) * std::log1p(-e) / e;
  }
  return base + rest;
}

// G(a) = integral of -ln(1 - u) du over [0, a] = (1 - a) ln(1 - a) + a, G(1) = 1; below
// a = 0.01 its series sum a^k / (k (k - 1)), k >= 2, where the closed form would cancel.
double extinction_integral(double a) {
  if (a >= 1.0) return 1.0;
  if (a < 1e-2) {
    double ak = a, g = 0.0;
    for (int k = 2; k <= 10; ++k) {
      ak *= a;
      g += ak / (k * (k - 1.0));
    }
    return g;
  }
  return (1.0 - a) * std::log1p(-a) + a;
}

// Opacity linear over a piece of `ell` reference lengths, x in [0, 1] the fraction along it.
struct LinearOpacity {
  LinearOpacity(double a0_, double a1_, double ell_) : a0(a0_), a1(a1_), ell(ell_) {
    // tau(x) = ell (G(a(x)) - G(a0)) / (a1 - a0): one logarithm per point. When the ends are
    // within 0.01 the difference would cancel; mean_extinction's series is used instead.
    if (std::abs(a1 - a0) >= 1e-2) {
      scale = ell / (a1 - a0);
      g0 = extinction_integral(a0);
    }
  }
  double a(double x) const { return x >= 1.0 ? a1 : std::clamp(a0 + (a1 - a0) * x, 0.0, 1.0); }
  // Optical depth from the piece's start to x.
  double tau(double x) const {
    if (x <= 0.0) return 0.0;
    if (scale != 0.0) return std::max(0.0, scale * (extinction_integral(a(x)) - g0));
    const double m = mean_extinction(a0, a(x));
    return m == kInf ? kInf : ell * x * m;
  }
  // Whether the 6-point rule is accurate on [x0, x1]: optical depth at most 1, and the singularity
  // of ln(1 - a) (where a would reach 1) at least as far away as the sub-piece is long, i.e.
  // b_min >= |b(x1) - b(x0)| (the error bound in docs/tet-raycast.md).
  bool smooth(double x0, double x1) const {
    const double p = a(x0), q = a(x1);
    const double hi = std::max(p, q), lo = std::min(p, q);
    if (1.0 - hi < hi - lo) return false;
    return (x1 - x0) * ell * -std::log1p(-hi) <= 1.0;
  }

  double a0, a1, ell;
  double scale = 0.0, g0 = 0.0;
};

// Gauss-Legendre, 6 nodes, mapped to [0, 1]: exact for polynomials of degree 11.
constexpr int kNodes = 6;
constexpr double kGaussX[kNodes] = {0.033765242898423975, 0.16939530676686776, 0.38069040695840156,
                                    0.61930959304159844, 0.83060469323313224, 0.96623475710157603};
constexpr double kGaussW[kNodes] = {0.085662246189585178, 0.18038078652406931, 0.23395696728634552,
                                    0.23395696728634552, 0.18038078652406931, 0.085662246189585178};

// Beyond this optical depth the transmittance is below 1e-18: what is left of a piece adds nothing.
constexpr double kOpaqueDepth = 41.5;
// Bisection depth limit: a sub-piece shorter than 2^-50 of its piece (only next to a = 1) is
// taken with the midpoint rule; its share of the piece's integral is below 1e-15.
constexpr int kMaxDepth = 50;

enum class Part { kSmooth, kOpaque, kTiny };

// Cuts [x0, x1] into sub-pieces on which quadrature is accurate and calls f(x0, x1, part) on each,
// in order; `kOpaque` for the rest of a piece once its transmittance is negligible.
template <class F>
void subdivide(const LinearOpacity& op, double x0, double x1, int depth, F& f) {
  if (x0 > 0.0 && op.tau(x0) > kOpaqueDepth) return f(x0, x1, Part::kOpaque);
  if (op.smooth(x0, x1)) return f(x0, x1, Part::kSmooth);
  if (depth >= kMaxDepth) return f(x0, x1, Part::kTiny);
  const double xm = 0.5 * (x0 + x1);
  subdivide(op, x0, xm, depth + 1, f);
  subdivide(op, xm, x1, depth + 1, f);
}

// Tolerance of the lit colour's quadrature per channel, relative to the sub-piece's opacity (so
// at most 1e-6 absolute per piece); the shading's clamp to 1 and its max(0, n.l) put kinks inside
// a piece, which bisection localises. Shading is float (rounding ~1e-7): no tighter.
constexpr double kColourTolerance = 1e-6;
constexpr int kMaxRefinement = 16;

// The integral for any straight colour colour(x) (shading makes it non-linear): over each
// sub-piece, its exact opacity T(x0) - T(x1) times the quadrature mean of the colour weighted by
// sigma * T, bisected until the halves agree with the whole. Constant colour and the opacity are
// exact; only the colour's variation is integrated numerically.
template <class Colour>
PieceIntegral integrate_piece(double a0, double a1, double ell, const Colour& colour) {
  if (a0 <= 0.0 && a1 <= 0.0) return {};
  if (a0 >= 1.0 && a1 >= 1.0) return {colour(0.0), 1.0};  // sigma = inf from the start: opaque there
  const LinearOpacity op{a0, a1, ell};
  PieceIntegral r;
  r.alpha = -std::expm1(-op.tau(1.0));
  // The contribution of [x0, x1] given the transmittance at its ends.
  auto gauss = [&](double x0, double x1, double t0, double t1) {
    glm::dvec3 num(0.0);
    double den = 0.0;
    for (int i = 0; i < kNodes; ++i) {
      const double x = x0 + (x1 - x0) * kGaussX[i];
      const double w = kGaussW[i] * -std::log1p(-op.a(x)) * std::exp(-op.tau(x));
      num += w * colour(x);
      den += w;
    }
    return den > 0.0 ? (t0 - t1) * (num / den) : glm::dvec3(0.0);
  };
  auto refine = [&](auto& self, double x0, double x1, double t0, double t1, const glm::dvec3& whole,
                    int depth) -> glm::dvec3 {
    const double xm = 0.5 * (x0 + x1), tm = std::exp(-op.tau(xm));
    const glm::dvec3 left = gauss(x0, xm, t0, tm), right = gauss(xm, x1, tm, t1);
    const glm::dvec3 diff = glm::abs(left + right - whole);
    if (depth >= kMaxRefinement || std::max({diff.x, diff.y, diff.z}) <= kColourTolerance * (t0 - t1)) return left + right;
    return self(self, x0, xm, t0, tm, left, depth + 1) + self(self, xm, x1, tm, t1, right, depth + 1);
  };
  auto part = [&](double x0, double x1, Part kind) {
    if (kind == Part::kOpaque) return;
    const double t0 = std::exp(-op.tau(x0)), t1 = std::exp(-op.tau(x1));
    if (!(t0 - t1 > 0.0)) return;
    if (kind == Part::kTiny) {
      r.color += (t0 - t1) * colour(0.5 * (x0 + x1));
      return;
    }
    r.color += refine(refine, x0, x1, t0, t1, gauss(x0, x1, t0, t1), 0);
  };
  subdivide(op, 0.0, 1.0, 0, part);
  return r;
}

// ---- helpers ----

// Parametric range [t0, t1] (t >= 0) of a world ray inside the box [lo, hi]; false if it misses.
// A zero direction component tests the origin against the slab instead of dividing.
bool clip_to_bounds(const Ray& r, const glm::dvec3& lo, const glm::dvec3& hi, double& t0, double& t1) {
  t0 = 0.0;
  t1 = kInf;
  for (int a = 0; a < 3; ++a) {
    if (r.direction[a] == 0.0) {
      if (r.origin[a] < lo[a] || r.origin[a] > hi[a]) return false;
      continue;
    }
    double u = (lo[a] - r.origin[a]) / r.direction[a], v = (hi[a] - r.origin[a]) / r.direction[a];
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
  }
  return t1 >= t0;
}

double clamp01(double s) { return std::clamp(s, 0.0, 1.0); }

}  // namespace

// ---- public building blocks ----

CellFacePlanes::CellFacePlanes(const TetMesh& mesh, int threads) {
  check_memory(mesh.tets.size() * sizeof(Planes), mesh.name + ": tet-raycast face planes");
  glm::dvec3 lo, hi;
  bounds(mesh, lo, hi);
  centre_ = 0.5 * (lo + hi);
  planes_.resize(mesh.tets.size());
  const auto n = static_cast<std::int64_t>(mesh.tets.size());
#pragma omp parallel for schedule(static) num_threads(threads > 0 ? threads : omp_get_max_threads())
  for (std::int64_t c = 0; c < n; ++c) {
    const auto& tet = mesh.tets[c];
    Planes& p = planes_[c];
    for (int i = 0; i < 4; ++i) {
      // The face opposite vertex i with its vertices sorted by index: the order both cells use.
      std::uint32_t f[3];
      int k = 0;
      for (int j = 0; j < 4; ++j)
        if (j != i) f[k++] = tet[j];
      if (f[0] > f[1]) std::swap(f[0], f[1]);
      if (f[1] > f[2]) std::swap(f[1], f[2]);
      if (f[0] > f[1]) std::swap(f[0], f[1]);
      const glm::dvec3& pa = mesh.points[f[0]];
      glm::dvec3 normal = glm::cross(mesh.points[f[1]] - pa, mesh.points[f[2]] - pa);
      // Outward when the opposite vertex lies behind it; negating is exact, so the neighbour's
      // plane is this one's exact negative.
      const double side = glm::dot(normal, mesh.points[tet[i]] - pa);
      double offset = glm::dot(normal, pa - centre_);
      if (side > 0.0) {
        normal = -normal;
        offset = -offset;
      }
      if (!(side != 0.0) || !std::isfinite(side)) {
        normal = glm::dvec3(0.0);  // a flat cell (only in a mesh clean() has not seen) holds no point
        offset = -1.0;
      }
      p.nx[i] = normal.x;
      p.ny[i] = normal.y;
      p.nz[i] = normal.z;
      p.offset[i] = offset;
    }
  }
}

bool CellFacePlanes::clip_local(std::uint32_t cell, const glm::dvec3& o, const glm::dvec3& d, double& t_in,
                                double& t_out) const {
  const Planes& p = planes_[cell];
  double lo = 0.0, hi = kInf;
  for (int i = 0; i < 4; ++i) {
    const double nd = p.nx[i] * d.x + p.ny[i] * d.y + p.nz[i] * d.z;
    const double h = p.nx[i] * o.x + p.ny[i] * o.y + p.nz[i] * o.z - p.offset[i];
    if (nd == 0.0) {
      // Parallel to the face: inside it or not for the whole ray, by the sign of h; in its plane,
      // by the side the perturbation moves the ray to.
      double side = h;
      for (int k = 0; k < 3 && side == 0.0; ++k)
        side = p.nx[i] * kPerturbation[k][0] + p.ny[i] * kPerturbation[k][1] + p.nz[i] * kPerturbation[k][2];
      if (!(side < 0.0)) return false;
      continue;
    }
    const double t = -h / nd;  // the same number in the cells on both sides of the face
    if (nd < 0.0) lo = std::max(lo, t);
    else hi = std::min(hi, t);
    if (!(hi > lo)) return false;
  }
  if (!std::isfinite(hi)) return false;
  t_in = lo;
  t_out = hi;
  return true;
}

void collect_cell_intervals(const CellFacePlanes& planes, const TetBvh& bvh, const glm::dvec3& origin,
                            const glm::dvec3& direction, std::vector<CellInterval>& out, std::uint64_t* candidates) {
  out.clear();
  std::uint64_t n = 0;
  const glm::dvec3 local = origin - planes.centre();
  bvh.for_each_cell_on_ray(origin, direction, 0.0, kInf, [&](std::uint32_t cell) {
    ++n;
    double t_in, t_out;
    if (planes.clip_local(cell, local, direction, t_in, t_out)) out.push_back({t_in, t_out, cell});
  });
  std::sort(out.begin(), out.end(), [](const CellInterval& a, const CellInterval& b) {
    if (a.t_in != b.t_in) return a.t_in < b.t_in;
    if (a.t_out != b.t_out) return a.t_out < b.t_out;
    return a.cell < b.cell;
  });
  if (candidates) *candidates += n;
}

double linear_opacity_depth(double a0, double a1, double length_over_reference) {
  if (!(length_over_reference > 0.0)) return 0.0;
  return LinearOpacity{clamp01(a0), clamp01(a1), length_over_reference}.tau(1.0);
}

PieceIntegral integrate_linear_piece(const glm::dvec4& rgba0, const glm::dvec4& rgba1, double length_over_reference) {
  const double a0 = clamp01(rgba0.a), a1 = clamp01(rgba1.a), ell = length_over_reference;
  const glm::dvec3 c0(rgba0), c1(rgba1);
  if (!(ell > 0.0) || (a0 <= 0.0 && a1 <= 0.0)) return {};
  if (a0 >= 1.0 && a1 >= 1.0) return {c0, 1.0};
  const LinearOpacity op{a0, a1, ell};
  const double tau = op.tau(1.0);
  const double alpha = -std::expm1(-tau);
  if (c0 == c1) return {c0 * alpha, alpha};
  // Linear colour, by parts (sigma T = -dT/dt): C = c1 alpha - (c1 - c0) J, J = mean of 1 - T
  // over the piece. The nodes take 1 - exp(-tau), not expm1 (a fifth of a frame): its absolute
  // error, 1e-16, is what the colour sees.
  double j = 0.0;
  if (a0 == a1) {
    j = tau < 1e-4 ? tau * (0.5 - tau * (1.0 / 6 - tau * (1.0 / 24 - tau / 120))) : 1.0 + std::expm1(-tau) / tau;
  } else {
    auto part = [&](double x0, double x1, Part kind) {
      const double len = x1 - x0;
      if (kind == Part::kOpaque) j += len;
      else if (kind == Part::kTiny) j += len * -std::expm1(-op.tau(0.5 * (x0 + x1)));
      else
        for (int i = 0; i < kNodes; ++i) j += kGaussW[i] * len * (1.0 - std::exp(-op.tau(x0 + len * kGaussX[i])));
    };
    subdivide(op, 0.0, 1.0, 0, part);
  }
  return {c1 * alpha - (c1 - c0) * j, alpha};
}

// ---- options ----

TetRaycastOptions parse_tet_raycast_options(const MethodOptions& options) {
  TetRaycastOptions o;
  JsonReader r(options.json, options.file, "method");
  o.normals = r.choice("normals", "vertex", {"vertex", "cell"}) == "cell" ? TetNormals::kCell : TetNormals::kVertex;
  o.early_termination = r.number("early_termination", o.early_termination, 0.5, 1.0);
  r.finish();
  o.threads = options.threads;
  return o;
}

// ---- the renderer ----

struct TetRaycaster::RayWork {
  std::vector<CellInterval> intervals;
  std::vector<double> ts, us;  // piece ends of one interval: t and unclamped s
  std::uint64_t integrated = 0, rays = 0;
};

TetRaycaster::TetRaycaster(const TetRaycastOptions& options) : options_(options) {}

void TetRaycaster::prepare(const Scene& scene) {
  require_input(scene, "tet-raycast", true);
  require_support(scene, "tet-raycast", {});
  scene_ = &scene;
  mesh_ = scene.mesh.get();
  const TetMesh& mesh = *mesh_;
  check_memory(mesh.tets.size() * sizeof(CellLinear), mesh.name + ": tet-raycast cell functions");
  const auto start = std::chrono::steady_clock::now();
  bvh_ = TetBvh(mesh);
  bvh_build_ms_ = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  planes_ = CellFacePlanes(mesh, threads);
  cells_.resize(mesh.tets.size());
  const auto n = static_cast<std::int64_t>(mesh.tets.size());
#pragma omp parallel for schedule(static) num_threads(threads)
  for (std::int64_t c = 0; c < n; ++c) cells_[c] = cell_linear(mesh, static_cast<std::size_t>(c));
  // Vertex gradients only when something is shaded with them (MIP is never shaded).
  const bool shaded = scene.shading.enabled && scene.mode != Mode::kMip;
  vertex_gradients_.clear();
  if (shaded && options_.normals == TetNormals::kVertex) vertex_gradients_ = vertex_gradients(mesh);
  bounds(mesh, lo_, hi_);
  gap_tolerance_ = 1e-9 * glm::length(hi_ - lo_);

  tf_s_.clear();
  tf_rgba_.clear();
  breaks_ = {0.0, 1.0};
  for (const TfPoint& p : scene.transfer_function.points()) {
    tf_s_.push_back(p.s);
    tf_rgba_.push_back(p.rgba);
    if (p.s > 0.0 && p.s < 1.0) breaks_.push_back(p.s);
  }
  std::sort(breaks_.begin(), breaks_.end());
  breaks_.erase(std::unique(breaks_.begin(), breaks_.end()), breaks_.end());
  settings_ = make_march_settings(scene, 1.0, options_.early_termination);
}

std::uint64_t TetRaycaster::memory_bytes() const {
  return bvh_.memory_bytes() + planes_.memory_bytes() + cells_.size() * sizeof(CellLinear) +
         vertex_gradients_.size() * sizeof(glm::dvec3);
}

std::vector<std::pair<std::string, double>> TetRaycaster::prepare_stats() const {
  return {{"bvh nodes", static_cast<double>(bvh_.node_count())},
          {"bvh build ms", bvh_build_ms_},
          {"memory bytes", static_cast<double>(memory_bytes())}};
}

double TetRaycaster::normalised(std::uint32_t cell, const glm::dvec3& x) const {
  return scene_->window.normalise(cells_[cell].at(x));
}

glm::dvec3 TetRaycaster::gradient_at(std::uint32_t cell, const glm::dvec3& x) const {
  const ValueWindow& w = scene_->window;
  if (!(w.hi > w.lo)) return glm::dvec3(0.0);  // a zero-width window maps everything to s = 0
  const double scale = 1.0 / (w.hi - w.lo);
  if (options_.normals == TetNormals::kCell || vertex_gradients_.empty()) return cells_[cell].gradient * scale;
  const glm::dvec4 l = barycentric(*mesh_, cell, x);
  const auto& t = mesh_->tets[cell];
  return (l[0] * vertex_gradients_[t[0]] + l[1] * vertex_gradients_[t[1]] + l[2] * vertex_gradients_[t[2]] +
          l[3] * vertex_gradients_[t[3]]) * scale;
}

// Straight rgb and per-reference alpha at s, right-continuous at a step (docs/optical-model.md).
glm::dvec4 TetRaycaster::tf_at(double s) const {
  const auto k = std::upper_bound(tf_s_.begin(), tf_s_.end(), s) - tf_s_.begin() - 1;  // last point with s_k <= s
  if (k < 0) return tf_rgba_.front();
  if (k + 1 >= static_cast<std::ptrdiff_t>(tf_s_.size())) return tf_rgba_.back();
  const double w = (s - tf_s_[k]) / (tf_s_[k + 1] - tf_s_[k]);  // s_{k+1} > s >= s_k
  return tf_rgba_[k] + (tf_rgba_[k + 1] - tf_rgba_[k]) * w;
}

void TetRaycaster::dvr(const Ray& ray, RayWork& work, glm::dvec3& color, double& transmittance) const {
  const Scene& scene = *scene_;
  const bool shaded = scene.shading.enabled;
  const double inv_ref = 1.0 / scene.reference_length;
  const double stop_at = 1.0 - options_.early_termination;  // transmittance at which the ray stops
  const glm::vec3 to_viewer = -glm::vec3(ray.direction);
  std::vector<double>& ts = work.ts;
  std::vector<double>& us = work.us;
  for (const CellInterval& iv : work.intervals) {
    if (transmittance <= stop_at) break;
    ++work.integrated;
    const glm::dvec3 x0 = ray.origin + iv.t_in * ray.direction, x1 = ray.origin + iv.t_out * ray.direction;
    const double u0 = normalised(iv.cell, x0), u1 = normalised(iv.cell, x1);
    const double len = iv.t_out - iv.t_in;
    glm::dvec3 g0(0.0), g1(0.0);
    if (shaded) {
      g0 = gradient_at(iv.cell, x0);
      g1 = options_.normals == TetNormals::kCell ? g0 : gradient_at(iv.cell, x1);
    }
    // Piece ends: the interval's ends and where s crosses a control point or a window end, in
    // the order the ray meets them; s and the transfer function are linear between them.
    ts.assign(1, iv.t_in);
    us.assign(1, u0);
    if (u1 != u0) {
      const double du = u1 - u0;
      auto add = [&](double b) {
        ts.push_back(std::clamp(iv.t_in + (b - u0) / du * len, iv.t_in, iv.t_out));
        us.push_back(b);
      };
      if (u1 > u0) {
        for (auto it = std::upper_bound(breaks_.begin(), breaks_.end(), u0); it != breaks_.end() && *it < u1; ++it) add(*it);
      } else {
        for (auto it = std::lower_bound(breaks_.begin(), breaks_.end(), u0); it != breaks_.begin();) {
          --it;
          if (!(*it > u1)) break;
          add(*it);
        }
      }
    }
    ts.push_back(iv.t_out);
    us.push_back(u1);
    for (std::size_t p = 0; p + 1 < ts.size() && transmittance > stop_at; ++p) {
      const double piece = ts[p + 1] - ts[p];
      if (!(piece > 0.0)) continue;
      const double sa = clamp01(us[p]), sb = clamp01(us[p + 1]);
      glm::dvec4 ca, cb;
      if (sa == sb) {
        ca = cb = tf_at(sa);
      } else {
        // The whole piece lies in the transfer-function segment of its midpoint.
        const double m = 0.5 * (sa + sb);
        const auto k = std::upper_bound(tf_s_.begin(), tf_s_.end(), m) - tf_s_.begin() - 1;
        if (k < 0 || k + 1 >= static_cast<std::ptrdiff_t>(tf_s_.size())) {
          ca = cb = tf_at(m);
        } else {
          const glm::dvec4 slope = (tf_rgba_[k + 1] - tf_rgba_[k]) / (tf_s_[k + 1] - tf_s_[k]);
          ca = tf_rgba_[k] + slope * (sa - tf_s_[k]);
          cb = tf_rgba_[k] + slope * (sb - tf_s_[k]);
        }
      }
      PieceIntegral r;
      if (!shaded) {
        r = integrate_linear_piece(ca, cb, piece * inv_ref);
      } else {
        const double fa = (ts[p] - iv.t_in) / len, fb = (ts[p + 1] - iv.t_in) / len;
        const glm::dvec3 ga = g0 + (g1 - g0) * fa, gb = g0 + (g1 - g0) * fb;
        auto colour = [&](double x) {
          const glm::vec3 rgb(glm::dvec3(ca) + (glm::dvec3(cb) - glm::dvec3(ca)) * x);
          const glm::vec3 g(ga + (gb - ga) * x);
          return glm::dvec3(shade(rgb, g, to_viewer, settings_));
        };
        r = integrate_piece(std::clamp(ca.a, 0.0, 1.0), std::clamp(cb.a, 0.0, 1.0), piece * inv_ref, colour);
      }
      color += transmittance * r.color;
      transmittance *= 1.0 - r.alpha;
    }
  }
}

bool TetRaycaster::intervals_along(const Ray& world, RayWork& work, Ray& ray, double& t_entry) const {
  double t_exit;
  if (!clip_to_bounds(world, lo_, hi_, t_entry, t_exit)) return false;
  // Rebased at the box entry so the clipping works with coordinates of the mesh's size.
  ray = Ray{world.origin + t_entry * world.direction, world.direction};
  collect_cell_intervals(planes_, bvh_, ray.origin, ray.direction, work.intervals);
  return !work.intervals.empty();
}

bool TetRaycaster::first_crossing(const Ray& ray, RayWork& work, double& t, std::uint32_t& cell) const {
  // The first change of inside-ness (s >= iso) where the field is defined: the state carries from
  // cell to touching cell and restarts after a gap (the mesh's boundary is no surface).
  const double iso = scene_->iso_value;
  bool started = false, inside = false;
  double end = -kInf;
  for (const CellInterval& iv : work.intervals) {
    ++work.integrated;
    const double u0 = normalised(iv.cell, ray.origin + iv.t_in * ray.direction);
    const double u1 = normalised(iv.cell, ray.origin + iv.t_out * ray.direction);
    const bool in0 = inside_iso(clamp01(u0), iso), in1 = inside_iso(clamp01(u1), iso);
    if (!started || iv.t_in > end + gap_tolerance_) {
      started = true;
      inside = in0;
    } else if (in0 != inside) {
      t = iv.t_in;  // the change sits on the face between two cells
      cell = iv.cell;
      return true;
    }
    if (in1 != inside) {  // s is linear in the cell: one root, and u1 != u0 here
      t = iv.t_in + std::clamp((iso - u0) / (u1 - u0), 0.0, 1.0) * (iv.t_out - iv.t_in);
      cell = iv.cell;
      return true;
    }
    end = std::max(end, iv.t_out);
  }
  return false;
}

std::optional<double> TetRaycaster::iso_hit(const Ray& world) const {
  HVR_CHECK(scene_ != nullptr);
  RayWork work;
  Ray ray;
  double t_entry, t;
  std::uint32_t cell;
  if (!intervals_along(world, work, ray, t_entry) || !first_crossing(ray, work, t, cell)) return std::nullopt;
  return t_entry + t;
}

glm::vec4 TetRaycaster::trace(const Ray& world, RayWork& work) const {
  const Scene& scene = *scene_;
  Ray ray;
  double t_entry;
  if (!intervals_along(world, work, ray, t_entry)) return scene.background;
  ++work.rays;
  glm::vec4 c(0.0f);
  switch (scene.mode) {
    case Mode::kDvr: {
      glm::dvec3 color(0.0);
      double transmittance = 1.0;
      dvr(ray, work, color, transmittance);
      c = glm::vec4(glm::vec3(color), static_cast<float>(1.0 - transmittance));
      break;
    }
    case Mode::kLmip:
    case Mode::kDmip:
      break;  // refused by prepare (require_support)
    case Mode::kMip: {
      // s is linear in each cell, so its largest value along the ray is at an interval's end.
      double m = 0.0;
      for (const CellInterval& iv : work.intervals) {
        ++work.integrated;
        m = std::max({m, clamp01(normalised(iv.cell, ray.origin + iv.t_in * ray.direction)),
                      clamp01(normalised(iv.cell, ray.origin + iv.t_out * ray.direction))});
      }
      const glm::vec4 tf = scene.transfer_function.evaluate(static_cast<float>(m));
      c = glm::vec4(glm::vec3(tf) * tf.a, tf.a);
      break;
    }
    case Mode::kIso: {
      double t;
      std::uint32_t cell;
      if (first_crossing(ray, work, t, cell)) {
        glm::vec3 color = scene.iso_color;
        if (scene.shading.enabled)
          color = shade(color, glm::vec3(gradient_at(cell, ray.origin + t * ray.direction)), -glm::vec3(ray.direction),
                        settings_);
        c = glm::vec4(color, 1.0f);
      }
      break;
    }
  }
  return c + (1.0f - c.a) * scene.background;
}

Image TetRaycaster::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  const auto start = std::chrono::steady_clock::now();
  Image image(view.width, view.height, scene_->background);
  settings_.light_to_world = light_to_world(view, scene_->shading);

  constexpr int kTile = 16;
  const int tiles_x = (view.width + kTile - 1) / kTile, tiles_y = (view.height + kTile - 1) / kTile;
  const int tiles = tiles_x * tiles_y;
  std::uint64_t integrated = 0, rays = 0;
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  // Each pixel is computed by one thread from read-only inputs: the image does not depend on the
  // thread count or on which thread takes which tile.
#pragma omp parallel num_threads(threads) reduction(+ : integrated, rays)
  {
    RayWork work;
#pragma omp for schedule(dynamic, 1)
    for (int tile = 0; tile < tiles; ++tile) {
      const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
      const int x1 = std::min(x0 + kTile, view.width), y1 = std::min(y0 + kTile, view.height);
      for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) image.at(x, y) = trace(view.pixel_ray(x + 0.5, y + 0.5), work);
    }
    integrated += work.integrated;
    rays += work.rays;
  }
  stats.samples += integrated;
  stats.rays += rays;
  stats.phases_ms.emplace_back(
      "rays", std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
  return image;
}

void register_tet_raycast_method() {
  static const char* kHelp =
      "Reference ray caster for tetrahedral meshes: each ray/cell stretch split where the scalar\n"
      "crosses a transfer-function point, its opacity in closed form, its colour exact or by\n"
      "quadrature (1e-9 per piece; 1e-6 shaded); exact MIP and iso-surface (docs/tet-raycast.md).\n"
      "  normals               shading gradient: \"vertex\" (interpolated vertex gradients, as tet-iso)\n"
      "                        or \"cell\" (the cell's constant gradient); default \"vertex\"\n"
      "  early_termination     stop a ray once its opacity reaches this (default 1 = off, 0.5..1)\n";
  register_method(
      "tet-raycast", kHelp,
      [](const MethodOptions& o) { return std::make_unique<TetRaycaster>(parse_tet_raycast_options(o)); },
      /*renders_meshes=*/true);
}

}  // namespace hvr::raycast
