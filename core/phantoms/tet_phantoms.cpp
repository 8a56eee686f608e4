// The built-in tetrahedral phantoms on [-1, 1]^3 (world units): split cube grids, TetGen's
// Delaunay mesh of a ball, and the 12-tetrahedra-per-cube irregular-topology test (paper 004 §4).
#include "core/phantoms/tet_phantoms.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#define TETLIBRARY
#include <tetgen.h>

#include "core/errors.h"
#include "core/memory_budget.h"

namespace hvr::phantoms {

namespace {

// f = x + 2y + 3z: every tetrahedron interpolates it exactly, the tests' analytic truth.
class LinearField final : public AnalyticField {
 public:
  double value(const glm::dvec3& p) const override { return p.x + 2.0 * p.y + 3.0 * p.z; }
  std::string_view name() const override { return "linear"; }
};

struct Field {
  std::shared_ptr<const AnalyticField> field;
  ValueWindow window;
};

Field resolve_field(const std::string& name, const std::string& what) {
  if (name == "linear") return {std::make_shared<LinearField>(), {-6.0, 6.0}};
  const auto& names = phantom_names();
  if (std::find(names.begin(), names.end(), name) == names.end()) {
    std::string list = "linear";
    for (auto n : names) list += ", " + std::string(n);
    throw InputError(what + ": field \"" + name + "\" is unknown (known: " + list + ")");
  }
  // The volume phantom of size 2 carries the continuous field and its nominal window.
  Phantom ph = make_phantom(name, 2, what);
  if (!ph.field) throw InputError(what + ": field \"" + name + "\" has no continuous function to sample");
  return {ph.field, ph.window};
}

void sample(TetMesh& mesh, const AnalyticField& field) {
  mesh.values.resize(mesh.points.size());
  for (std::size_t i = 0; i < mesh.points.size(); ++i) mesh.values[i] = field.value(mesh.points[i]);
}

// Grid point (i, j, k) of a size^3 grid on [-1, 1]^3, x fastest.
glm::dvec3 grid_point(int i, int j, int k, int size) {
  const double h = 2.0 / (size - 1);
  return glm::dvec3(-1.0 + i * h, -1.0 + j * h, -1.0 + k * h);
}

void add_grid_points(TetMesh& mesh, int size) {
  for (int k = 0; k < size; ++k)
    for (int j = 0; j < size; ++j)
      for (int i = 0; i < size; ++i) mesh.points.push_back(grid_point(i, j, k, size));
}

// The corners of cube (i, j, k) in VTK hexahedron order.
std::array<std::uint32_t, 8> cube_corners(int i, int j, int k, int size) {
  auto at = [size](int a, int b, int c) { return static_cast<std::uint32_t>(a + size * (b + size * c)); };
  return {at(i, j, k),         at(i + 1, j, k),         at(i + 1, j + 1, k),     at(i, j + 1, k),
          at(i, j, k + 1),     at(i + 1, j, k + 1),     at(i + 1, j + 1, k + 1), at(i, j + 1, k + 1)};
}

// Six tetrahedra around the main diagonal 0-6: every face is cut along the diagonal through its
// corner nearest (-1, -1, -1), the same in every cube, so neighbours conform.
constexpr int kSplit6[6][4] = {{0, 1, 2, 6}, {0, 2, 3, 6}, {0, 3, 7, 6}, {0, 7, 4, 6}, {0, 4, 5, 6}, {0, 5, 1, 6}};
// Five: the central tetrahedron of one alternating tetrad plus the four corners of the other.
// Cubes of even i + j + k take 0-2-5-7, odd ones 1-3-4-6, so a shared face is cut the same way
// from both sides.
constexpr int kSplit5Even[5][4] = {{0, 2, 5, 7}, {1, 0, 2, 5}, {3, 0, 2, 7}, {4, 0, 5, 7}, {6, 2, 5, 7}};
constexpr int kSplit5Odd[5][4] = {{1, 3, 4, 6}, {0, 1, 3, 4}, {2, 1, 3, 6}, {5, 1, 4, 6}, {7, 3, 4, 6}};

void check_size(const TetPhantomParams& params, const std::string& what) {
  if (params.size < 2 || params.size > 257)
    throw InputError(what + ": size " + std::to_string(params.size) + " is outside [2, 257]");
}

// Orients every cell positively (the templates' order is not) and checks nothing degenerated.
void finish(TetMesh& mesh, const std::string& what) {
  const TetMeshReport report = clean(mesh, what);
  HVR_CHECK_EQ(report.degenerate_removed, std::size_t{0});
}

TetPhantom structured(const TetPhantomParams& params, const std::string& what) {
  check_size(params, what);
  if (params.split != 5 && params.split != 6)
    throw InputError(what + ": split " + std::to_string(params.split) + " is not 5 or 6");
  const Field field = resolve_field(params.field, what);
  const int n = params.size;
  const std::uint64_t cubes = std::uint64_t(n - 1) * std::uint64_t(n - 1) * std::uint64_t(n - 1);
  const std::uint64_t points = std::uint64_t(n) * std::uint64_t(n) * std::uint64_t(n);
  check_memory(points * (sizeof(glm::dvec3) + sizeof(double) + 1) +
                   cubes * static_cast<std::uint64_t>(params.split) * sizeof(std::array<std::uint32_t, 4>),
               what + ": structured " + std::to_string(n) + "^3");
  TetPhantom ph;
  ph.mesh.name = "structured";
  ph.mesh.points.reserve(points);
  ph.mesh.tets.reserve(cubes * static_cast<std::uint64_t>(params.split));
  add_grid_points(ph.mesh, n);
  for (int k = 0; k + 1 < n; ++k)
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i) {
        const auto c = cube_corners(i, j, k, n);
        if (params.split == 6) {
          for (const auto& t : kSplit6) ph.mesh.tets.push_back({c[t[0]], c[t[1]], c[t[2]], c[t[3]]});
        } else {
          const auto& split = (i + j + k) % 2 == 0 ? kSplit5Even : kSplit5Odd;
          for (const auto& t : split) ph.mesh.tets.push_back({c[t[0]], c[t[1]], c[t[2]], c[t[3]]});
        }
      }
  sample(ph.mesh, *field.field);
  finish(ph.mesh, what);
  ph.field = field.field;
  ph.window = field.window;
  return ph;
}

TetPhantom irregular(const TetPhantomParams& params, const std::string& what) {
  check_size(params, what);
  const int n = params.size;
  const std::uint64_t cubes = std::uint64_t(n - 1) * std::uint64_t(n - 1) * std::uint64_t(n - 1);
  const std::uint64_t points = std::uint64_t(n) * std::uint64_t(n) * std::uint64_t(n) + cubes;
  check_memory(points * (sizeof(glm::dvec3) + sizeof(double) + 1) + 12 * cubes * sizeof(std::array<std::uint32_t, 4>),
               what + ": irregular " + std::to_string(n) + "^3");
  TetPhantom ph;
  ph.mesh.name = "irregular";
  ph.mesh.points.reserve(points);
  ph.mesh.tets.reserve(12 * cubes);
  add_grid_points(ph.mesh, n);
  ph.mesh.values.assign(ph.mesh.points.size(), 0.0);
  // Each cube face with the centre is a pyramid; append_cell cuts its quad through the face's
  // smallest index, which both cubes sharing the face agree on.
  static constexpr int kFaces[6][4] = {{0, 1, 2, 3}, {4, 5, 6, 7}, {0, 1, 5, 4}, {3, 2, 6, 7}, {0, 3, 7, 4}, {1, 2, 6, 5}};
  for (int k = 0; k + 1 < n; ++k)
    for (int j = 0; j + 1 < n; ++j)
      for (int i = 0; i + 1 < n; ++i) {
        const auto c = cube_corners(i, j, k, n);
        const auto centre = static_cast<std::uint32_t>(ph.mesh.points.size());
        ph.mesh.points.push_back(0.5 * (grid_point(i, j, k, n) + grid_point(i + 1, j + 1, k + 1, n)));
        ph.mesh.values.push_back(1.0);
        for (const auto& f : kFaces) {
          const std::array<std::uint32_t, 5> pyramid{c[f[0]], c[f[1]], c[f[2]], c[f[3]], centre};
          append_cell(ph.mesh, CellShape::kPyramid, pyramid, what);
        }
      }
  finish(ph.mesh, what);
  ph.window = {0.0, 1.0};
  return ph;
}

// A double in [0, 1) from the generator's top 53 bits: the same sequence with every standard
// library (std::uniform_real_distribution's is implementation-defined).
double unit_random(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

TetPhantom delaunay_ball(const TetPhantomParams& params, const std::string& what) {
  if (params.points < 4 || params.points > 10'000'000)
    throw InputError(what + ": points " + std::to_string(params.points) + " is outside [4, 10000000]");
  const Field field = resolve_field(params.field, what);
  const auto interior = static_cast<std::size_t>(params.points);
  // Surface points about as far apart as the interior ones (spacing h = (V / N)^(1/3), so about
  // 4 pi / h^2 of them; at least 200): the hull then approximates the sphere, and boundary cells
  // are no flatter than interior ones.
  const double h = std::cbrt(4.0 / 3.0 * std::numbers::pi / static_cast<double>(interior));
  const auto surface = static_cast<std::size_t>(std::max(200.0, std::round(4.0 * std::numbers::pi / (h * h))));
  const std::size_t total = interior + surface;
  // TetGen holds about 6.5 tetrahedra per point at roughly 150 bytes each, plus the point records
  // and our copy: about 1.5 KB per point.
  check_memory(total * 1500, what + ": delaunay-ball of " + std::to_string(total) + " points");

  tetgenio in, out;
  in.firstnumber = 0;
  in.numberofpoints = static_cast<int>(total);
  in.pointlist = new REAL[3 * total];  // tetgenio's destructor frees it
  std::mt19937_64 rng(params.seed);
  std::size_t n = 0;
  while (n < interior) {
    // One draw per statement: the order of a constructor's arguments is unspecified (GCC draws
    // right to left, clang left to right), and the phantom must not depend on the compiler. z, y,
    // x is the order GCC drew, which the documented figures were measured on.
    const double z = 2.0 * unit_random(rng) - 1.0;
    const double y = 2.0 * unit_random(rng) - 1.0;
    const double x = 2.0 * unit_random(rng) - 1.0;
    const glm::dvec3 p(x, y, z);
    if (glm::dot(p, p) >= 1.0) continue;
    in.pointlist[3 * n] = p.x;
    in.pointlist[3 * n + 1] = p.y;
    in.pointlist[3 * n + 2] = p.z;
    ++n;
  }
  // A Fibonacci lattice: evenly spread and deterministic.
  const double golden_angle = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (std::size_t i = 0; i < surface; ++i, ++n) {
    const double z = 1.0 - (2.0 * static_cast<double>(i) + 1.0) / static_cast<double>(surface);
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z)), phi = golden_angle * static_cast<double>(i);
    in.pointlist[3 * n] = r * std::cos(phi);
    in.pointlist[3 * n + 1] = r * std::sin(phi);
    in.pointlist[3 * n + 2] = z;
  }
  try {
    // Q quiet, z zero-based indices; no quality refinement, so the points are exactly ours.
    char switches[] = "Qz";
    tetrahedralize(switches, &in, &out);
  } catch (int code) {
    throw RuntimeError(what + ": TetGen failed (error " + std::to_string(code) + ")");
  }
  TetPhantom ph;
  ph.mesh.name = "delaunay-ball";
  ph.mesh.points.resize(static_cast<std::size_t>(out.numberofpoints));
  for (std::size_t i = 0; i < ph.mesh.points.size(); ++i)
    ph.mesh.points[i] = {out.pointlist[3 * i], out.pointlist[3 * i + 1], out.pointlist[3 * i + 2]};
  HVR_CHECK_EQ(out.numberofcorners, 4);
  ph.mesh.tets.resize(static_cast<std::size_t>(out.numberoftetrahedra));
  for (std::size_t c = 0; c < ph.mesh.tets.size(); ++c)
    for (int v = 0; v < 4; ++v) ph.mesh.tets[c][v] = static_cast<std::uint32_t>(out.tetrahedronlist[4 * c + v]);
  sample(ph.mesh, *field.field);
  // Delaunay cells of random points are never flat to 1e-12, but clean() would drop one if it were.
  clean(ph.mesh, what);
  ph.field = field.field;
  ph.window = field.window;
  return ph;
}

}  // namespace

const std::vector<std::string_view>& tet_phantom_names() {
  static const std::vector<std::string_view> names{"structured", "delaunay-ball", "irregular"};
  return names;
}

TetPhantom make_tet_phantom(std::string_view name, const TetPhantomParams& params, std::string_view what) {
  const std::string where(what);
  if (name == "structured") return structured(params, where);
  if (name == "delaunay-ball") return delaunay_ball(params, where);
  if (name == "irregular") return irregular(params, where);
  std::string list;
  for (auto n : tet_phantom_names()) list += (list.empty() ? "" : ", ") + std::string(n);
  throw InputError(where + ": unknown mesh phantom \"" + std::string(name) + "\" (known: " + list + ")");
}

}  // namespace hvr::phantoms
