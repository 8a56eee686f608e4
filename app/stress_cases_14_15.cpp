// Hard cases 14 and 15 of shared/HARD-CASES.md: sliver and non-convex tetrahedral meshes.
//
// Both cases compare every mesh method against tet-raycast, the double-precision reference for
// meshes (HARD-CASES §1: the reference ray caster of the scene's kind). It integrates each ray's
// stretches through the cells in closed form (1e-9 per piece), finds cells through a BVH rather
// than a topology walk, and restarts after gaps, so it needs neither convexity nor conforming
// faces: the right truth for slivers, duplicated points and cavities alike. The piecewise-linear
// field of the mesh is the truth, not the function its vertices sample: the cases test
// integration and visibility, not reconstruction.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <unistd.h>

#define TETLIBRARY
#include <tetgen.h>

#include "app/stress.h"
#include "app/stress_cases_1_9.h"
#include "core/errors.h"
#include "core/io/tet_mesh_io.h"
#include "core/phantoms/phantoms.h"
#include "core/phantoms/tet_phantoms.h"
#include "core/renderer.h"

namespace hvr::app::stress {

namespace {

using c19::covered;
using c19::masked_error;
using c19::MaskedError;
using c19::silhouette;

// A double in [0, 1) from the generator's top 53 bits: the same sequence with every standard
// library (std::uniform_real_distribution's is implementation-defined).
double unit_random(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

// Every registered method that draws meshes, less the reference.
std::vector<std::string> mesh_methods() {
  std::vector<std::string> out;
  for (const std::string& m : registered_methods())
    if (method_renders_meshes(m) && m != "tet-raycast") out.push_back(m);
  return out;
}

// The demo transfer function (transparent below s = 0.3, opacity up to 0.5 per reference length),
// read from the built-in scene so it stays the one every other method is measured with.
TransferFunction demo_transfer_function() {
  nlohmann::json doc = default_scene_json(9);
  return scene_from(doc, "demo transfer function").transfer_function;
}

// A scene around an in-memory (cleaned) mesh. The reference length is core/scene.cpp's default
// for meshes: the side of a cube of six mean cells' volume.
Scene mesh_scene(const TetMesh& mesh, const TetMeshReport& report, const std::string& name, ValueWindow window,
                 int image) {
  Scene s;
  s.file = "<stress " + name + ">";
  s.window = window;
  double total = 0.0;
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) total += std::abs(signed_volume(mesh, c));
  s.reference_length = std::cbrt(6.0 * total / static_cast<double>(mesh.tets.size()));
  s.mesh = std::make_shared<TetMesh>(mesh);
  s.mesh_report = report;
  s.volume_name = name;
  s.width = s.height = image;
  s.transfer_function = demo_transfer_function();
  return s;
}

// The iso scene of both cases: the level |p| = 0.6 of the distance from the centre (window
// [0, 1.2], so normalised iso 0.5), Phong-shaded (the shading interpolation is measured) or
// unlit (coverage only).
void make_sphere_iso(Scene& scene, bool shaded) {
  scene.mode = Mode::kIso;
  scene.iso_value = 0.5f;
  scene.shading.enabled = shaded;
}

// What one method's image against the reference gives (HARD-CASES §2.1: max over pixels off the
// reference's silhouette, RMSE over all).
struct Measured {
  MaskedError error;
  std::size_t cracks = 0;
};

// A crack pixel: one the reference covers clearly (alpha > 0.1, 25 LSB: a DVR ray through a few
// reference lengths of visible material, or any iso hit) where the method leaves the background
// (alpha below 0.5 LSB; the backgrounds here are transparent black), and which is not within one
// pixel of the reference's coverage edge (coverage: alpha above 0.5 LSB), where a pixel centre may
// fall on either side of an edge by rounding alone. A crack is a ray that passes between cells
// which should share a face: on a conforming mesh seen from outside there is none.
Measured measure(const Image& actual, const Image& reference) {
  Measured m;
  const std::vector<char> edge = silhouette(covered(reference, 0.5f / 255.0f), reference.width(), reference.height());
  m.error = masked_error(actual, reference, edge);
  for (std::size_t i = 0; i < reference.pixels().size(); ++i)
    if (!edge[i] && reference.pixels()[i].a > 0.1f && !(actual.pixels()[i].a >= 0.5f / 255.0f)) ++m.cracks;
  return m;
}

// The settings each mesh method runs at: its defaults, and for tet-slice also half the default
// step (the gate is the same; the pair shows how much of an error is the step's).
std::vector<std::pair<std::string, nlohmann::json>> method_settings(const std::string& method) {
  std::vector<std::pair<std::string, nlohmann::json>> out = {{"", nlohmann::json::object()}};
  if (method == "tet-slice") out.emplace_back("step 0.25", nlohmann::json{{"step", 0.25}});
  return out;
}

// A row whose value must equal `expected` exactly (counts).
Row exactly(std::string method, std::string setting, std::string measure_name, double value, double expected) {
  Row r = at_most(std::move(method), std::move(setting), std::move(measure_name), value, expected);
  char buf[64];
  std::snprintf(buf, sizeof buf, "== %.6g", expected);
  r.gate = buf;
  r.pass = value == expected;
  return r;
}

// ---------------------------------------------------------------------------------------------
// Case 14

// |6V| / l^3 of a cell (l its longest edge): 0.707 for a regular cell, clean()'s quality measure.
double quality(const TetMesh& mesh, std::size_t c) {
  const auto& t = mesh.tets[c];
  double longest = 0.0;
  for (int i = 0; i < 4; ++i)
    for (int j = i + 1; j < 4; ++j) longest = std::max(longest, glm::length(mesh.points[t[i]] - mesh.points[t[j]]));
  return std::abs(6.0 * signed_volume(mesh, c)) / (longest * longest * longest);
}

// TetGen's Delaunay tetrahedralisation of an n^3 lattice on [-1, 1]^3, every coordinate jittered
// by up to 1e-3 of the spacing. A lattice's cubes have eight cospherical corners; the jitter
// decides every tie, so the Delaunay cells include flat slivers of about the jitter's size, both
// inside (from the cubes' cospherical corners) and on the hull (from its almost coplanar faces).
TetMesh jittered_delaunay(int n, std::uint64_t seed) {
  const double h = 2.0 / (n - 1), jitter = 1e-3 * h;
  const auto total = static_cast<std::size_t>(n) * static_cast<std::size_t>(n) * static_cast<std::size_t>(n);
  tetgenio in, out;
  in.firstnumber = 0;
  in.numberofpoints = static_cast<int>(total);
  in.pointlist = new REAL[3 * total];  // tetgenio's destructor frees it
  std::mt19937_64 rng(seed);
  std::size_t p = 0;
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i, ++p) {
        // One draw per statement (the order of a call's arguments is unspecified).
        const double dx = (2.0 * unit_random(rng) - 1.0) * jitter;
        const double dy = (2.0 * unit_random(rng) - 1.0) * jitter;
        const double dz = (2.0 * unit_random(rng) - 1.0) * jitter;
        in.pointlist[3 * p] = -1.0 + i * h + dx;
        in.pointlist[3 * p + 1] = -1.0 + j * h + dy;
        in.pointlist[3 * p + 2] = -1.0 + k * h + dz;
      }
  try {
    char switches[] = "Qz";  // quiet, zero-based; no refinement, so the points are exactly ours
    tetrahedralize(switches, &in, &out);
  } catch (int code) {
    throw RuntimeError("stress 14: TetGen failed (error " + std::to_string(code) + ")");
  }
  TetMesh mesh;
  mesh.name = "jittered delaunay";
  mesh.points.resize(static_cast<std::size_t>(out.numberofpoints));
  for (std::size_t i = 0; i < mesh.points.size(); ++i)
    mesh.points[i] = {out.pointlist[3 * i], out.pointlist[3 * i + 1], out.pointlist[3 * i + 2]};
  HVR_CHECK_EQ(out.numberofcorners, 4);
  mesh.tets.resize(static_cast<std::size_t>(out.numberoftetrahedra));
  for (std::size_t c = 0; c < mesh.tets.size(); ++c)
    for (int v = 0; v < 4; ++v) mesh.tets[c][v] = static_cast<std::uint32_t>(out.tetrahedronlist[4 * c + v]);
  return mesh;
}

// What was injected into the Delaunay mesh.
struct Injected {
  std::size_t slivers = 0;        // kept by clean(): |6V| / l^3 = 6e-12 >= kDegenerateVolume
  std::size_t degenerate = 0;     // removed by clean(): exactly zero volume or a repeated index
  std::size_t duplicated = 0;     // points duplicated, some of their cells moved to the copy
};

// Injects, into a cleaned conforming mesh:
//  - on every 7th boundary face (a, b, c), a cap cell (a, b, c, p) with p just outside the face's
//    centroid so that its volume is 1e-12 l^3 (l the face's longest edge): a sliver clean() keeps
//    (6V / l^3 = 6e-12), conforming with the cell below; p takes the field's value;
//  - on some other boundary faces a cap (a, b, c, a'), a' a new point at exactly a's position
//    (exactly zero volume, a duplicated vertex), and a cell (a, a, b, c) with a repeated index;
//  - duplicated points (near the centre and under the visible iso-surface): a copy of a point
//    with its value, and every other cell around the point moved to the copy. Geometrically the
//    mesh is unchanged, topologically it now has inner boundary faces (clean() does not merge
//    points).
Injected inject(TetMesh& mesh, const std::function<double(glm::dvec3)>& value) {
  Injected what;
  const TetTopology topo = build_topology(mesh, "stress 14");
  std::size_t boundary = 0;
  const std::size_t cells = mesh.tets.size(), cells_points = mesh.points.size();
  for (std::size_t c = 0; c < cells; ++c)
    for (int i = 0; i < 4; ++i) {
      if (topo.neighbour[c][i] >= 0) continue;
      ++boundary;
      const auto f = face_vertices(mesh.tets[c], i);
      const glm::dvec3 a = mesh.points[f[0]], b = mesh.points[f[1]], cc = mesh.points[f[2]];
      const glm::dvec3 cross = glm::cross(b - a, cc - a);
      const double area = 0.5 * glm::length(cross);
      const glm::dvec3 normal = cross / (2.0 * area);  // outward: face_vertices' winding
      const double l = std::max({glm::length(b - a), glm::length(cc - b), glm::length(a - cc)});
      if (boundary % 7 == 0) {
        const double height = 3.0 * 1e-12 * l * l * l / area;  // V = area * height / 3
        const glm::dvec3 p = (a + b + cc) / 3.0 + height * normal;
        mesh.points.push_back(p);
        mesh.values.push_back(value(p));
        mesh.tets.push_back({f[0], f[1], f[2], static_cast<std::uint32_t>(mesh.points.size() - 1)});
        ++what.slivers;
      } else if (boundary % 97 == 3) {
        mesh.points.push_back(a);
        mesh.values.push_back(mesh.values[f[0]]);
        mesh.tets.push_back({f[0], f[1], f[2], static_cast<std::uint32_t>(mesh.points.size() - 1)});
        mesh.tets.push_back({f[0], f[0], f[1], f[2]});
        what.degenerate += 2;
      }
    }
  // Three points nearest the centre and three nearest q, a point of the sphere iso-surface that
  // both views see (ties by index), so that both the DVR chords and the iso-surface meet them.
  const glm::dvec3 q = 0.6 * glm::normalize(glm::dvec3(0.15, 0.15, 1.0));
  for (const glm::dvec3& target : {glm::dvec3(0.0), q}) {
    std::vector<std::uint32_t> order(cells_points);
    for (std::uint32_t i = 0; i < order.size(); ++i) order[i] = i;
    std::partial_sort(order.begin(), order.begin() + 3, order.end(), [&](std::uint32_t x, std::uint32_t y) {
      const double dx = glm::length(mesh.points[x] - target), dy = glm::length(mesh.points[y] - target);
      return dx < dy || (dx == dy && x < y);
    });
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t original = order[static_cast<std::size_t>(k)];
      const auto copy = static_cast<std::uint32_t>(mesh.points.size());
      mesh.points.push_back(mesh.points[original]);
      mesh.values.push_back(mesh.values[original]);
      std::size_t seen = 0;
      for (std::size_t c = 0; c < cells; ++c)
        for (auto& v : mesh.tets[c])
          if (v == original && (seen++ % 2 == 1)) v = copy;
      ++what.duplicated;
    }
  }
  return what;
}

std::vector<Row> case14_slivers(const Context& context) {
  std::vector<Row> rows;
  const int n = context.quick ? 9 : 17;
  const int image = context.quick ? 64 : 128;
  const phantoms::Phantom ml = phantoms::make_phantom("marschner-lobb", 2, "stress 14");
  const std::shared_ptr<const phantoms::AnalyticField> ml_field = ml.field;

  // Meshes on the same points: ML values for DVR, the distance from the centre for the sphere
  // iso-surface, which runs twice: unlit (coverage only: the colour is iso.color) and shaded.
  struct Variant {
    std::string name;
    std::function<double(glm::dvec3)> value;
    ValueWindow window;
    bool iso, shaded;
  };
  const auto sphere = [](glm::dvec3 p) { return glm::length(p); };
  const std::vector<Variant> variants = {
      {"dvr ml", [&](glm::dvec3 p) { return ml_field->value(p); }, ValueWindow{0.0, 1.0}, false, false},
      {"iso sphere unlit", sphere, ValueWindow{0.0, 1.2}, true, false},
      {"iso sphere", sphere, ValueWindow{0.0, 1.2}, true, true}};

  TetMesh base = jittered_delaunay(n, 14);
  base.values.assign(base.points.size(), 0.0);
  const TetMeshReport base_report = clean(base, "stress 14 delaunay");
  double worst_quality = 1.0;
  for (std::size_t c = 0; c < base.tets.size(); ++c) worst_quality = std::min(worst_quality, quality(base, c));
  rows.push_back(report("-", "delaunay", "cells", static_cast<double>(base.tets.size())));
  rows.push_back(report("-", "delaunay", "delaunay_degenerate_removed",
                        static_cast<double>(base_report.degenerate_removed)));
  rows.push_back(report("-", "delaunay", "min_6V_over_l3", worst_quality));

  bool checked_loading = false;
  for (const Variant& variant : variants) {
    TetMesh mesh = base;
    for (std::size_t i = 0; i < mesh.points.size(); ++i) mesh.values[i] = variant.value(mesh.points[i]);
    const Injected injected = inject(mesh, variant.value);
    TetMesh raw = mesh;  // as a file would hold it, before cleaning
    const TetMeshReport rep = clean(mesh, "stress 14 mesh");
    if (!checked_loading) {
      checked_loading = true;
      // clean(): the degenerate cells removed and counted, the slivers kept.
      rows.push_back(exactly("-", "clean", "degenerate_removed", static_cast<double>(rep.degenerate_removed),
                             static_cast<double>(injected.degenerate)));
      rows.push_back(exactly("-", "clean", "cells_kept", static_cast<double>(mesh.tets.size()),
                             static_cast<double>(raw.tets.size() - injected.degenerate)));
      rows.push_back(report("-", "clean", "slivers_injected", static_cast<double>(injected.slivers)));
      rows.push_back(report("-", "clean", "inverted_reoriented", static_cast<double>(rep.inverted_reoriented)));
      rows.push_back(report("-", "clean", "points_duplicated", static_cast<double>(injected.duplicated)));
      // Loading: the raw mesh through a legacy VTK file and the reader, which must report the
      // same and not throw.
      const std::filesystem::path file =
          std::filesystem::temp_directory_path() / ("hvr-stress-14-" + std::to_string(::getpid()) + ".vtk");
      double loaded_removed = -1.0, loaded_cells = -1.0;
      std::string why;
      try {
        io::write_tet_mesh_vtk(raw, file);
        TetMeshReport loaded_report;
        const TetMesh loaded = io::read_tet_mesh(file, &loaded_report);
        loaded_removed = static_cast<double>(loaded_report.degenerate_removed);
        loaded_cells = static_cast<double>(loaded.tets.size());
      } catch (const std::exception& e) {
        why = e.what();
      }
      std::error_code ignored;
      std::filesystem::remove(file, ignored);
      Row removed =
          exactly("-", "load vtk", "degenerate_removed", loaded_removed, static_cast<double>(injected.degenerate));
      removed.note = why;
      rows.push_back(removed);
      rows.push_back(exactly("-", "load vtk", "cells_kept", loaded_cells, static_cast<double>(mesh.tets.size())));
      // A mesh of degenerate cells only: one InputError line naming the mesh, no crash.
      TetMesh bad;
      bad.points = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}};
      bad.values = {0, 0, 0, 0};
      bad.tets = {{0, 1, 2, 3}, {0, 0, 1, 2}};
      double one_line = 0.0;
      std::string message;
      try {
        clean(bad, "flat.vtk");
      } catch (const InputError& e) {
        message = e.what();
        one_line = message.find('\n') == std::string::npos && message.find("flat.vtk") != std::string::npos ? 1.0 : 0.0;
      }
      Row refused = exactly("-", "all degenerate", "one_line_input_error", one_line, 1.0);
      refused.note = message;
      rows.push_back(refused);
    }

    // The same scene on the Delaunay mesh without the injections: report rows only, so that an
    // error can be told apart from the method's ordinary error on this mesh.
    TetMesh plain = base;
    for (std::size_t i = 0; i < plain.points.size(); ++i) plain.values[i] = variant.value(plain.points[i]);
    const double control_reference_length =
        mesh_scene(plain, base_report, "14 control", variant.window, image).reference_length;
    for (const bool injected_mesh : {true, false}) {
      Scene scene = mesh_scene(injected_mesh ? mesh : plain, injected_mesh ? rep : base_report,
                               "14 " + variant.name, variant.window, image);
      // The control's reference length for both: the injected cells change the mean cell volume
      // (by 0.01%), which would move tet-slice's slice lattice and with it the sampling error.
      scene.reference_length = control_reference_length;
      if (variant.iso) make_sphere_iso(scene, variant.shaded);
      // An oblique view and an exact axis view: the latter puts rays on the lattice's planes,
      // where the jittered slivers stand edge-on.
      const std::vector<std::pair<double, double>> views = {{30.0, 20.0}, {0.0, 0.0}};
      for (const auto& [azimuth, elevation] : views) {
        scene.camera.azimuth_deg = azimuth;
        scene.camera.elevation_deg = elevation;
        const std::string setting = variant.name + " view " + c19::key_number(azimuth) + "/" +
                                    c19::key_number(elevation) + (injected_mesh ? "" : " control");
        std::string why;
        const std::optional<Image> reference = try_render(scene, "tet-raycast", nlohmann::json::object(), context, why);
        if (!reference) {
          Row r = at_most("tet-raycast", setting, "reference_refused", 1.0, 0.0);
          r.note = why;
          rows.push_back(r);
          continue;
        }
        if (injected_mesh)
          rows.push_back(
              at_most("tet-raycast", setting, "nan_pixels", static_cast<double>(non_finite_pixels(*reference)), 0.0));
        for (const std::string& method : mesh_methods())
          for (const auto& [label, options] : method_settings(method)) {
            const std::string where = setting + (label.empty() ? "" : " " + label);
            std::vector<Row> refused;
            const std::optional<Image> out = c19::render_or_refuse(refused, scene, method, options, where, context);
            if (!out) {
              if (injected_mesh) rows.insert(rows.end(), refused.begin(), refused.end());
              break;  // a method that refuses the scene refuses it at every setting
            }
            const Measured m = measure(*out, *reference);
            if (injected_mesh) {
              rows.push_back(at_most(method, where, "nan_pixels", static_cast<double>(m.error.non_finite), 0.0));
              rows.push_back(at_most(method, where, "crack_pixels", static_cast<double>(m.cracks), 0.0));
              c19::add_tight_rows(rows, method, where, m.error);
            } else {
              rows.push_back(report(method, where, "crack_pixels", static_cast<double>(m.cracks)));
              rows.push_back(report(method, where, "rmse_lsb", m.error.rmse_lsb));
              rows.push_back(report(method, where, "max_lsb_off_silhouette", m.error.max_lsb));
            }
          }
      }
    }
  }
  return rows;
}

// ---------------------------------------------------------------------------------------------
// Case 15

// A C-shaped mesh with an enclosed cavity: the structured n^3 grid of cubes on [-1, 1]^3 (six
// tetrahedra per cube around the main diagonal, conforming), less whole cubes. In units of
// u = (n - 1) / 8 cubes: a notch open toward +x (cube i >= 3u, 3u <= j < 5u, every k) makes the C;
// a cavity (u <= i < 6u, 6u <= j < 7u, 2u <= k < 6u) lies closed inside the upper arm. Rays can
// leave the mesh and enter it again through the notch, the cavity, or both.
TetMesh c_shaped(int n, const std::string& field) {
  phantoms::TetPhantomParams params;
  params.size = n;
  params.split = 6;
  params.field = field;
  const phantoms::TetPhantom ph = phantoms::make_tet_phantom("structured", params, "stress 15");
  const int u = (n - 1) / 8;
  const double h = 2.0 / (n - 1);
  TetMesh c = ph.mesh;
  c.tets.clear();
  for (const auto& t : ph.mesh.tets) {
    glm::dvec3 centre(0.0);
    for (const auto v : t) centre += 0.25 * ph.mesh.points[v];
    // A cell's centroid lies strictly inside its cube.
    const int i = static_cast<int>(std::floor((centre.x + 1.0) / h));
    const int j = static_cast<int>(std::floor((centre.y + 1.0) / h));
    const int k = static_cast<int>(std::floor((centre.z + 1.0) / h));
    const bool notch = i >= 3 * u && j >= 3 * u && j < 5 * u;
    const bool cavity = i >= u && i < 6 * u && j >= 6 * u && j < 7 * u && k >= 2 * u && k < 6 * u;
    if (!notch && !cavity) c.tets.push_back(t);
  }
  clean(c, "stress 15");
  return c;
}

// Pixels whose ray meets c_shaped()'s solid in more than one stretch (it leaves the mesh through
// the notch or the cavity and enters again), grown by a pixel so that rays grazing a removed box
// count too. Computed from the boxes, in double: `unit` is u cubes in world units.
std::vector<char> gap_rays(const Scene& scene, double unit) {
  const View view = scene.view();
  const glm::dvec3 lo(-1.0), hi(1.0);
  // The notch reaches past the domain on the open side and in z, so that it cuts whole chords.
  const std::array<std::pair<glm::dvec3, glm::dvec3>, 2> holes = {
      std::pair{glm::dvec3(-1.0 + 3 * unit, -1.0 + 3 * unit, -1.5), glm::dvec3(1.5, -1.0 + 5 * unit, 1.5)},
      std::pair{glm::dvec3(-1.0 + unit, -1.0 + 6 * unit, -1.0 + 2 * unit),
                glm::dvec3(-1.0 + 6 * unit, -1.0 + 7 * unit, -1.0 + 6 * unit)}};
  std::vector<char> gap(static_cast<std::size_t>(view.width) * static_cast<std::size_t>(view.height), 0);
  for (int y = 0; y < view.height; ++y)
    for (int x = 0; x < view.width; ++x) {
      const Ray ray = view.pixel_ray(x + 0.5, y + 0.5);
      const auto chord = c19::clip_box(ray, lo, hi);
      if (!chord) continue;
      std::vector<std::pair<double, double>> cut;
      for (const auto& [a, b] : holes)
        if (const auto h = c19::clip_box(ray, a, b)) cut.push_back(*h);
      std::sort(cut.begin(), cut.end());
      int pieces = 0;
      double at = chord->first;
      for (const auto& [t0, t1] : cut) {
        if (t1 <= at || t0 >= chord->second) continue;
        if (t0 > at + 1e-9) ++pieces;
        at = std::max(at, t1);
      }
      if (chord->second > at + 1e-9) ++pieces;
      const auto row = static_cast<std::size_t>(y) * static_cast<std::size_t>(view.width);
      gap[row + static_cast<std::size_t>(x)] = pieces > 1;
    }
  return c19::dilate(gap, view.width, view.height, 1);
}

std::vector<Row> case15_non_convex(const Context& context) {
  std::vector<Row> rows;
  const int n = context.quick ? 9 : 17;
  const int image = context.quick ? 64 : 96;
  const int view_count = context.quick ? 6 : 20;
  // Seeded views, uniform on the sphere of directions.
  std::vector<std::pair<double, double>> views;
  std::mt19937_64 rng(15);
  for (int v = 0; v < view_count; ++v) {
    const double azimuth = 360.0 * unit_random(rng);
    const double elevation = std::asin(2.0 * unit_random(rng) - 1.0) * 180.0 / 3.14159265358979323846;
    views.emplace_back(azimuth, elevation);
  }
  struct Variant {
    std::string name;
    std::string field;
    bool iso, shaded;
  };
  // DVR of the ML field through the demo transfer function; the sphere iso-surface (|p| = 0.6
  // crosses both the notch and the cavity), unlit (coverage) and shaded.
  const std::vector<Variant> variants = {{"dvr ml", "marschner-lobb", false, false},
                                         {"iso sphere unlit", "sphere", true, false},
                                         {"iso sphere", "sphere", true, true}};
  struct Run {
    std::string method, setting;
    nlohmann::json options;
    bool is_default = true;
    // Worst over the views.
    double rmse = 0.0, max = 0.0, max_no_gap = 0.0;
    std::size_t nan = 0, failing = 0, cracks = 0;
    int worst_view = -1;
    bool refused = false;
    std::string why;
  };
  for (const Variant& variant : variants) {
    TetMesh mesh = c_shaped(n, variant.field);
    TetMeshReport rep;
    Scene scene = mesh_scene(mesh, rep, "15 " + variant.name,
                             variant.iso ? ValueWindow{0.0, 1.2} : ValueWindow{0.0, 1.0}, image);
    if (variant.iso) make_sphere_iso(scene, variant.shaded);
    std::vector<Run> runs;
    for (const std::string& method : mesh_methods())
      for (const auto& [label, options] : method_settings(method)) {
        Run r;
        r.method = method;
        r.setting = variant.name + (label.empty() ? "" : " " + label);
        r.options = options;
        r.is_default = label.empty();
        runs.push_back(std::move(r));
      }
    std::size_t gap_count = 0, pixel_count = 0;
    for (std::size_t v = 0; v < views.size(); ++v) {
      scene.camera.azimuth_deg = views[v].first;
      scene.camera.elevation_deg = views[v].second;
      std::string why;
      const std::optional<Image> reference = try_render(scene, "tet-raycast", nlohmann::json::object(), context, why);
      if (!reference) throw RuntimeError("stress 15: the reference tet-raycast refused its scene: " + why);
      const std::vector<char> edge =
          silhouette(covered(*reference, 0.5f / 255.0f), reference->width(), reference->height());
      std::vector<char> gap_or_edge = gap_rays(scene, 0.25);
      gap_count += c19::count(gap_or_edge);
      pixel_count += gap_or_edge.size();
      for (std::size_t i = 0; i < edge.size(); ++i) gap_or_edge[i] = gap_or_edge[i] || edge[i];
      for (Run& run : runs) {
        if (run.refused) continue;
        const std::optional<Image> out = try_render(scene, run.method, run.options, context, why);
        if (!out) {
          run.refused = true;
          run.why = why;
          continue;
        }
        const Measured e = measure(*out, *reference);
        run.nan += e.error.non_finite;
        run.cracks += e.cracks;
        const bool fails = e.error.non_finite > 0 || e.error.rmse_lsb > 1.0 || e.error.max_lsb > 3.0;
        run.failing += fails ? 1 : 0;
        const double score = std::max(e.error.rmse_lsb, e.error.max_lsb / 3.0);
        const double worst_score = std::max(run.rmse, run.max / 3.0);
        if (run.worst_view < 0 || score > worst_score) run.worst_view = static_cast<int>(v);
        run.rmse = std::max(run.rmse, e.error.rmse_lsb);
        run.max = std::max(run.max, e.error.max_lsb);
        run.max_no_gap = std::max(run.max_no_gap, masked_error(*out, *reference, gap_or_edge).max_lsb);
      }
    }
    // Worst over the views rather than rows per view: the quick run has fewer views, and per-view
    // keys would exist in one mode only; the count of failing views keeps how widespread a failure
    // is, and the worst view's index (a value, not a key) says which to look at.
    for (const Run& w : runs) {
      if (w.refused) {
        if (!w.is_default) continue;  // the default's refusal says it
        Row r = report(w.method, w.setting, "refused", 1.0);
        r.note = w.why;
        rows.push_back(r);
        continue;
      }
      rows.push_back(at_most(w.method, w.setting, "nan_pixels_all_views", static_cast<double>(w.nan), 0.0));
      rows.push_back(at_most(w.method, w.setting, "worst_rmse_lsb", w.rmse, 1.0));
      rows.push_back(at_most(w.method, w.setting, "worst_max_lsb_off_silhouette", w.max, 3.0));
      rows.push_back(at_most(w.method, w.setting, "views_failing_tight", static_cast<double>(w.failing), 0.0));
      rows.push_back(report(w.method, w.setting, "crack_pixels_all_views", static_cast<double>(w.cracks)));
      rows.push_back(report(w.method, w.setting, "worst_view", static_cast<double>(w.worst_view)));
      // Where the error lives: the same maximum on the rays that meet the mesh in one stretch.
      rows.push_back(report(w.method, w.setting, "worst_max_lsb_rays_without_gap", w.max_no_gap));
    }
    rows.push_back(report("-", variant.name, "gap_rays_%", 100.0 * static_cast<double>(gap_count) /
                                                              static_cast<double>(pixel_count)));
  }
  return rows;
}

}  // namespace

void register_cases_14_15() {
  register_case(14, "sliver and degenerate tetrahedra", case14_slivers);
  register_case(15, "non-convex meshes", case15_non_convex);
}

}  // namespace hvr::app::stress
