// tet-slice (004 §4.2–4.3): slices are planes perpendicular to the view axis at view depth
// t_k = k * step (slice3d's lattice); each is the planar iso-surface of the vertices' view depth,
// cut from every cell it crosses as a triangle or quad on the CPU (view space: x, y along the
// view's right and up, depth along its axis from the eye plane), projected to NDC, the scalar
// interpolated per pixel by the rasteriser, classified and blended back to front. A first pass
// draws the mesh's boundary faces to find where each pixel's ray enters and leaves the mesh.
#include "gl/tet_slice_renderer.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <string>

#include "core/errors.h"
#include "core/json_reader.h"
#include "core/memory_budget.h"
#include "gl/compositing.h"
#include "gl/errors.h"

namespace hvr::gl {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// Cell sections per vertex-buffer upload (few uploads, so few parallel regions, per frame); each
// is one or two triangles of x, y (NDC), s per vertex.
constexpr std::size_t kChunkCells = std::size_t{1} << 19;
constexpr std::size_t kFloatsPerVertex = 3;
constexpr std::size_t kFloatsPerCell = 6 * kFloatsPerVertex;
// Triangles per vertex-buffer upload (2.4 MB), always the whole size.
constexpr std::size_t kUploadTriangles = std::size_t{1} << 16;
// Chunk masks: bits 0-3 the vertices beyond the slice; bit 4 marks a section near a chord end,
// bit 5 one whose scalars all classify as transparent (not drawn).
constexpr int kNearEnd = 16;
constexpr int kTransparent = 32;
// Screen tiles, pixels per side, over which the chord ends' extremes are kept.
constexpr int kTile = 8;
// More slices than this is a step far too small for the mesh (the lattice is walked per frame).
constexpr double kMaxSlices = 1 << 22;

// The polygon a slice cuts from a cell, by which vertices lie beyond it (bit i: vertex i's depth
// > t): the edges (front vertex, beyond vertex) it crosses, in order around the polygon. Three
// edges give a triangle, four a convex quad. Masks 0 and 15 are not cut.
struct CutEdges {
  int count = 0;
  std::array<std::array<std::uint8_t, 2>, 4> edge{};
};
constexpr std::array<CutEdges, 16> make_cut_table() {
  std::array<CutEdges, 16> table{};
  for (int mask = 1; mask < 15; ++mask) {
    std::array<std::uint8_t, 4> front{}, beyond{};
    int nf = 0, nb = 0;
    for (std::uint8_t i = 0; i < 4; ++i) {
      if (mask & (1 << i)) beyond[nb++] = i;
      else front[nf++] = i;
    }
    CutEdges& e = table[mask];
    if (nb == 1 || nf == 1) {  // a triangle: the three edges at the lone vertex
      e.count = 3;
      for (int i = 0; i < 3; ++i) e.edge[i] = nb == 1 ? std::array<std::uint8_t, 2>{front[i], beyond[0]}
                                                     : std::array<std::uint8_t, 2>{front[0], beyond[i]};
    } else {  // a quad: going round it, consecutive edges share a vertex
      e.count = 4;
      e.edge[0] = {front[0], beyond[0]};
      e.edge[1] = {front[0], beyond[1]};
      e.edge[2] = {front[1], beyond[1]};
      e.edge[3] = {front[1], beyond[0]};
    }
  }
  return table;
}
constexpr std::array<CutEdges, 16> kCutTable = make_cut_table();

}  // namespace

TetSliceOptions parse_tet_slice_options(const MethodOptions& options) {
  TetSliceOptions o;
  JsonReader r(options.json, options.file, "method");
  o.step = r.number("step", o.step, 1e-3, 16.0);
  o.slices = r.integer("slices", 0, 0, 100000);
  o.accumulation = parse_precision(r.string("precision", std::string(to_string(o.accumulation))), r.where("precision"));
  o.lists = r.choice("lists", "active", {"active", "naive"}) == "naive" ? CellLists::kNaive : CellLists::kActive;
  o.tf_size = r.integer("tf_size", o.tf_size, 2, 65536);
  o.skip_transparent = r.boolean("skip_transparent", o.skip_transparent);
  o.exact_chord_ends = r.choice("chord_ends", "exact", {"exact", "slices"}) == "exact";
  r.finish();
  o.threads = options.threads;
  o.context = parse_context_kind(options.gl, "--gl");
  return o;
}

TetSliceRenderer::TetSliceRenderer(const TetSliceOptions& options)
    : context_(shared_context(options.context)), options_(options) {}

void TetSliceRenderer::prepare(const Scene& scene) {
  require_input(scene, "tet-slice", true);
  require_support(scene, "tet-slice", {});
  if (scene.mode == Mode::kIso)
    throw InputError(scene.file + ": mode: tet-slice renders dvr and mip (iso-surfaces of meshes are tet-iso's)");
  if (scene.shading.enabled)
    throw InputError(scene.file + ": shading: tet-slice renders unshaded dvr and mip (shaded iso-surfaces are tet-iso's)");
  context_->make_current();
  scene_ = &scene;
  const TetMesh& mesh = *scene.mesh;
  // What every frame allocates, checked once here: view vertices, cell ranges, lists, one chunk.
  const std::size_t frame_bytes = mesh.points.size() * sizeof(ViewVertex) +
                                  mesh.tets.size() * (sizeof(CellSlices) + 3 * sizeof(std::uint32_t)) +
                                  kChunkCells * kFloatsPerCell * sizeof(float);
  check_memory(mesh.points.size() * sizeof(float) + frame_bytes, "tet-slice: " + scene.volume_name);
  values_.resize(mesh.points.size());
  for (std::size_t i = 0; i < values_.size(); ++i) values_[i] = static_cast<float>(scene.window.normalise(mesh.values[i]));
  // The cells that can contribute. In DVR a cell whose scalars all classify as transparent
  // cannot: its fragments have opacity 0 and are discarded. The test is against the table the
  // shader reads (transparent()), so skipping such cells leaves the image bit for bit as it was
  // (tested); the same test drops single sections whose corners all classify as transparent.
  candidates_.clear();
  skip_ = options_.skip_transparent && scene.mode == Mode::kDvr;
  opaque_before_.clear();
  if (skip_) {
    const auto lut = scene.transfer_function.lut(options_.tf_size);
    opaque_before_.assign(lut.size() + 1, 0);
    for (std::size_t i = 0; i < lut.size(); ++i) opaque_before_[i + 1] = opaque_before_[i] + (lut[i].a > 0.0f ? 1u : 0u);
  }
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) {
    if (skip_) {
      const auto& t = mesh.tets[c];
      if (transparent(std::min({values_[t[0]], values_[t[1]], values_[t[2]], values_[t[3]]}),
                      std::max({values_[t[0]], values_[t[1]], values_[t[2]], values_[t[3]]})))
        continue;
    }
    candidates_.push_back(static_cast<std::uint32_t>(c));
  }
  // Unused points (clean() keeps them) must not widen the depth range the lattice covers. Points
  // of skipped cells do count: the depth origin (below) must not depend on what is skipped, or
  // the float depths, and so the image, would change with it.
  used_.assign(mesh.points.size(), 0);
  for (const auto& t : mesh.tets)
    for (const std::uint32_t v : t) used_[v] = 1;
  cell_slices_.assign(mesh.tets.size(), CellSlices{});  // the candidates' are rewritten every frame
  // The boundary faces: their depths give each ray's chord ends (DVR), their scalars the values
  // at the ends (MIP, and DVR's chords too short for a slice).
  boundary_faces_.clear();
  if (options_.exact_chord_ends) {
    const TetTopology topology = build_topology(mesh, scene.volume_name);
    boundary_faces_.reserve(topology.boundary_faces);
    for (std::size_t c = 0; c < mesh.tets.size(); ++c)
      for (int i = 0; i < 4; ++i)
        if (topology.neighbour[c][i] < 0) boundary_faces_.push_back(face_vertices(mesh.tets[c], i));
  }
  upload_transfer_function(transfer_function_, scene.transfer_function, options_.tf_size);
  corrected_k_ = -1.0f;
  glm::dvec3 lo, hi;
  scene.domain(lo, hi);
  diagonal_ = glm::length(hi - lo);
  prepared_bytes_ = values_.size() * sizeof(float) + used_.size() + candidates_.size() * sizeof(std::uint32_t) +
                    cell_slices_.size() * sizeof(CellSlices) + boundary_faces_.size() * sizeof(boundary_faces_[0]) +
                    static_cast<std::size_t>(options_.tf_size) * 16;
}

bool TetSliceRenderer::transparent(float lo, float hi) const {
  // A fragment interpolates table entries floor(s (n - 1)) and the next; one more entry on each
  // side covers float rounding in the interpolated s.
  const float last_entry = static_cast<float>(options_.tf_size - 1);
  lo = std::clamp(lo, 0.0f, 1.0f);
  hi = std::clamp(hi, 0.0f, 1.0f);
  const auto i0 = static_cast<std::size_t>(std::max(0.0f, std::floor(lo * last_entry) - 1.0f));
  const auto i1 = std::min(static_cast<std::size_t>(std::floor(hi * last_entry)) + 3, opaque_before_.size() - 1);
  return opaque_before_[i1] == opaque_before_[i0];  // entries i0 .. i1 - 1 all transparent
}

std::vector<std::pair<std::string, double>> TetSliceRenderer::prepare_stats() const {
  return {{"prepared bytes", static_cast<double>(prepared_bytes_)}};
}

Image TetSliceRenderer::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  context_->make_current();
  const Scene& scene = *scene_;
  const TetMesh& mesh = *scene.mesh;
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  const bool mip = scene.mode == Mode::kMip;
  const bool perspective = view.projection == Projection::kPerspective;
  const auto start = Clock::now();

  // ---- lists: vertices to view space, each cell's slices, the per-slice lists ----
  const std::size_t n_points = mesh.points.size();
  double near_abs = INFINITY, far_abs = -INFINITY;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(min : near_abs) reduction(max : far_abs)
  for (std::size_t i = 0; i < n_points; ++i)
    if (used_[i]) {
      const double depth = glm::dot(mesh.points[i] - view.eye, view.forward);
      near_abs = std::min(near_abs, depth);
      far_abs = std::max(far_abs, depth);
    }
  const double step = options_.slices > 0 ? diagonal_ / options_.slices : options_.step * scene.reference_length;
  const bool any = !candidates_.empty() && near_abs <= far_abs;
  if (!(step > 0.0) || (any && ((far_abs - near_abs) / step > kMaxSlices || std::abs(near_abs) / step > 1e15)))
    throw InputError(scene.file + ": method.step: " + std::to_string(step) + " world units is too small for " +
                     scene.volume_name + " seen from this camera (over " +
                     std::to_string(static_cast<long>(kMaxSlices)) + " slices, or the eye too far)");
  // Depths are kept relative to the lattice point k_origin * step just in front of the mesh,
  // subtracted in double, so that float depths resolve the slices wherever the eye is.
  const std::int64_t k_origin = any ? static_cast<std::int64_t>(std::floor(near_abs / step)) : 0;
  const double origin = static_cast<double>(k_origin) * step;
  vertices_.resize(n_points);
  float near_depth = INFINITY, far_depth = -INFINITY;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(min : near_depth) reduction(max : far_depth)
  for (std::size_t i = 0; i < n_points; ++i) {
    const glm::dvec3 q = mesh.points[i] - view.eye;
    const float depth = static_cast<float>(glm::dot(q, view.forward) - origin);
    vertices_[i] = {static_cast<float>(glm::dot(q, view.right)), static_cast<float>(glm::dot(q, view.up)), depth, values_[i]};
    if (used_[i]) {
      near_depth = std::min(near_depth, depth);
      far_depth = std::max(far_depth, depth);
    }
  }
  // Slices at absolute lattice index >= 1: none on or behind the eye plane.
  const SliceLattice lattice = any ? make_slice_lattice(step, near_depth, far_depth, 1 - k_origin) : SliceLattice{step, 0, 0};
  const std::size_t n_candidates = candidates_.size();
#pragma omp parallel for schedule(static) num_threads(threads)
  for (std::size_t i = 0; i < n_candidates; ++i) {
    const std::uint32_t c = candidates_[i];
    const auto& t = mesh.tets[c];
    const float d0 = vertices_[t[0]].depth, d1 = vertices_[t[1]].depth, d2 = vertices_[t[2]].depth,
                d3 = vertices_[t[3]].depth;
    cell_slices_[c] = cell_slices(lattice, std::min({d0, d1, d2, d3}), std::max({d0, d1, d2, d3}));
  }
  const bool naive = options_.lists == CellLists::kNaive;
  if (!naive) lists_.build(cell_slices_, lattice.count);
  active_.clear();
  double lists_ms = ms_since(start), polygons_ms = 0.0, draw_ms = 0.0;

  // ---- GL state for the frame ----
  auto phase = Clock::now();
  const double tan_y = view.tan_half_fov_y, tan_x = tan_y * view.aspect();
  const bool chord_ends = !boundary_faces_.empty() && any;
  // DVR sections are drawn by two programs, by whether they lie near a chord end (see below).
  const bool classify = chord_ends && !mip;
  if (chord_ends) draw_chord_ends(view, static_cast<float>(origin));
  if (classify) read_chord_end_tiles(view, static_cast<float>(-origin));
  const double ends_ms = ms_since(phase);
  phase = Clock::now();
  OffscreenTarget& target = targets_.get(view.width, view.height, mip ? Precision::kRgba32f : options_.accumulation);
  target.bind();
  begin_compositing(mip);
  // Orthographic: every ray crosses the slices `step` apart, so the opacity correction of a step
  // goes into the table once per frame; perspective corrects per fragment for the ray's angle.
  const bool corrected = !perspective && !mip;
  if (corrected && static_cast<float>(step / scene.reference_length) != corrected_k_) {
    corrected_k_ = static_cast<float>(step / scene.reference_length);
    upload_corrected_transfer_function(corrected_transfer_function_, scene.transfer_function, options_.tf_size, corrected_k_);
  }
  // Two programs: sections far from every chord end need no chord-end texture (most of them),
  // the others weigh their samples by it.
  GLuint program = 0, near_program = 0;
  for (const bool near : {false, true}) {
    const GLuint p =
        programs_.get({{"HVR_MIP", mip}, {"HVR_CORRECTED_TABLE", corrected}, {"HVR_CHORD_ENDS", near && chord_ends}}).id();
    (near ? near_program : program) = p;
    glUseProgram(p);
    glUniform1i(glGetUniformLocation(p, "u_transfer_function"), 0);
    glUniform1i(glGetUniformLocation(p, "u_ends"), 1);
    glUniform1i(glGetUniformLocation(p, "u_tf_size"), options_.tf_size);
    glUniform1f(glGetUniformLocation(p, "u_step"), static_cast<float>(step));
    glUniform1f(glGetUniformLocation(p, "u_inv_reference"), static_cast<float>(1.0 / scene.reference_length));
    glUniform1f(glGetUniformLocation(p, "u_eye_depth"), static_cast<float>(-origin));
    glUniform1i(glGetUniformLocation(p, "u_perspective"), perspective ? 1 : 0);
    glUniform4f(glGetUniformLocation(p, "u_ray_from_pixel"), 2.0f / float(view.width), 2.0f / float(view.height),
                float(tan_x), float(tan_y));
  }
  const GLint slice_depth_location = glGetUniformLocation(near_program, "u_slice_depth");
  glUseProgram(program);
  bool near_bound = false;
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, ends_texture_.id());
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, corrected ? corrected_transfer_function_.id() : transfer_function_.id());
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertex_buffer_.id());
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, kFloatsPerVertex * sizeof(float), nullptr);
  Query fragments;
  glBeginQuery(GL_SAMPLES_PASSED, fragments.id());
  draw_ms += ms_since(phase);

  // ---- slices, back to front ----
  slice_params_.resize(static_cast<std::size_t>(lattice.count));
  for (int j = 0; j < lattice.count; ++j) {
    // NDC of a view-space point on slice j: x and y scaled (both projections are centred).
    const double t_abs = static_cast<double>(k_origin + lattice.k_far - j) * step;
    const double half_w = perspective ? t_abs * tan_x : view.half_height * view.aspect();
    const double half_h = perspective ? t_abs * tan_y : view.half_height;
    slice_params_[static_cast<std::size_t>(j)] = {lattice.depth(j), static_cast<float>(1.0 / half_w),
                                                  static_cast<float>(1.0 / half_h)};
  }
  chunk_cells_.clear();
  chunk_slices_.clear();
  const std::size_t upload_floats = kUploadTriangles * 3 * kFloatsPerVertex;
  triangles_.resize((2 * kChunkCells * 3 * kFloatsPerVertex + upload_floats - 1) / upload_floats * upload_floats);
  std::size_t cut_total = 0, visited = 0, draws = 0, triangles_total = 0;
  const ViewVertex* vv = vertices_.data();
  const auto* tets = mesh.tets.data();
  // Whether a cell's section by a slice may hold a sample within step + tol of a chord end, by
  // the tiles its box at that depth covers (conservative: the box holds the section).
  const float near_depth_gap = static_cast<float>(step * (1.0 + 1.0 / 32.0) * (1.0 + 1e-3));
  auto near_chord_end = [&](const std::array<std::uint32_t, 4>& tet, const SliceParams& sp) {
    float x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
    for (const std::uint32_t v : tet) {
      x0 = std::min(x0, vertices_[v].x);
      x1 = std::max(x1, vertices_[v].x);
      y0 = std::min(y0, vertices_[v].y);
      y1 = std::max(y1, vertices_[v].y);
    }
    // View x, y to pixels at this slice, then to tiles (clamped: off-screen parts draw nothing).
    const float half_w = 0.5f * static_cast<float>(view.width), half_h = 0.5f * static_cast<float>(view.height);
    auto tile = [](float pixel, int tiles) {
      return std::clamp(static_cast<int>(std::floor(pixel)) / kTile, 0, tiles - 1);
    };
    const int tx0 = tile((x0 * sp.sx + 1.0f) * half_w - 1.0f, tiles_x_), tx1 = tile((x1 * sp.sx + 1.0f) * half_w + 1.0f, tiles_x_);
    const int ty0 = tile((y0 * sp.sy + 1.0f) * half_h - 1.0f, tiles_y_), ty1 = tile((y1 * sp.sy + 1.0f) * half_h + 1.0f, tiles_y_);
    for (int ty = ty0; ty <= ty1; ++ty)
      for (int tx = tx0; tx <= tx1; ++tx) {
        const std::size_t k = static_cast<std::size_t>(ty) * static_cast<std::size_t>(tiles_x_) + static_cast<std::size_t>(tx);
        if (!(sp.depth - tile_entry_max_[k] > near_depth_gap && tile_exit_min_[k] - sp.depth > near_depth_gap)) return true;
      }
    return false;
  };
  struct Run {
    std::uint32_t slice;
    std::size_t begin, split, end;  // cells [begin, split) far from chord ends, [split, end) near
  };
  struct Range {
    std::uint32_t slice;
    std::size_t a, b;  // triangles
    bool near;
  };
  std::vector<Run> runs;
  std::vector<Range> ranges;
  // Cuts the chunk's cells (in parallel: a chunk holds many slices, so few parallel regions per
  // frame) and draws them with one upload; cells stay in slice order, so blending does too.
  auto cut_and_draw = [&] {
    const std::size_t n = chunk_cells_.size();
    if (n == 0) return;
    phase = Clock::now();
    chunk_masks_.resize(n);
    chunk_first_.resize(n + 1);
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads)
    for (std::size_t i = 0; i < n; ++i) {
      const auto& tet = tets[chunk_cells_[i]];
      const SliceParams& sp = slice_params_[chunk_slices_[i]];
      const float t = sp.depth;
      int mask = (vv[tet[0]].depth > t) | (vv[tet[1]].depth > t) << 1 | (vv[tet[2]].depth > t) << 2 |
                 (vv[tet[3]].depth > t) << 3;
      if (skip_) {
        // The section's scalars lie between its corners' (the scalar is linear on it).
        const CutEdges& e = kCutTable[mask];
        float lo = INFINITY, hi = -INFINITY;
        for (int k = 0; k < e.count; ++k) {
          const ViewVertex& f = vv[tet[e.edge[k][0]]];
          const ViewVertex& b = vv[tet[e.edge[k][1]]];
          const float s = f.s + (t - f.depth) / (b.depth - f.depth) * (b.s - f.s);
          lo = std::min(lo, s);
          hi = std::max(hi, s);
        }
        if (transparent(lo, hi)) mask |= kTransparent;
      }
      if (classify && !(mask & kTransparent) && near_chord_end(tet, sp)) mask |= kNearEnd;
      chunk_masks_[i] = static_cast<std::uint8_t>(mask);
    }
    // Each slice's run of cells: those far from every chord end first (drawn with the shader
    // that needs no chord ends), then the others. Order within a slice does not matter.
    runs.clear();
    for (std::size_t i = 0; i < n;) {
      std::size_t end = i;
      while (end < n && chunk_slices_[end] == chunk_slices_[i]) ++end;
      std::size_t split = i;
      for (std::size_t k = i; k < end; ++k)
        if (!(chunk_masks_[k] & kNearEnd)) {
          std::swap(chunk_cells_[k], chunk_cells_[split]);
          std::swap(chunk_masks_[k], chunk_masks_[split]);
          ++split;
        }
      runs.push_back({chunk_slices_[i], i, split, end});
      i = end;
    }
    // A triangle is one output triangle, a quad two: output offsets by a prefix sum.
    chunk_first_[0] = 0;
    for (std::size_t i = 0; i < n; ++i)
      chunk_first_[i + 1] = chunk_first_[i] + (chunk_masks_[i] & kTransparent ? 0 : kCutTable[chunk_masks_[i] & 15].count - 2);
    const std::size_t tris = chunk_first_[n];
    float* out = triangles_.data();  // sized once for the largest chunk, whole uploads included
#pragma omp parallel for schedule(dynamic, 1024) num_threads(threads)
    for (std::size_t i = 0; i < n; ++i) {
      const auto& tet = tets[chunk_cells_[i]];
      const SliceParams sp = slice_params_[chunk_slices_[i]];
      if (chunk_masks_[i] & kTransparent) continue;
      const CutEdges& e = kCutTable[chunk_masks_[i] & 15];
      const ViewVertex v[4] = {vv[tet[0]], vv[tet[1]], vv[tet[2]], vv[tet[3]]};
      // Each corner on edge (front f, beyond b), interpolated from f toward b: the order is fixed
      // by the vertices' depths alone, so the cells sharing an edge compute the same corner bit
      // for bit and a slice's polygons meet without cracks or overlaps.
      float corner[4][3];
      for (int k = 0; k < e.count; ++k) {
        const ViewVertex& f = v[e.edge[k][0]];
        const ViewVertex& b = v[e.edge[k][1]];
        const float w = (sp.depth - f.depth) / (b.depth - f.depth);
        corner[k][0] = (f.x + w * (b.x - f.x)) * sp.sx;
        corner[k][1] = (f.y + w * (b.y - f.y)) * sp.sy;
        corner[k][2] = f.s + w * (b.s - f.s);
      }
      float* o = out + chunk_first_[i] * 3 * kFloatsPerVertex;
      static constexpr int kOrder[6] = {0, 1, 2, 0, 2, 3};  // a quad as two triangles
      for (int k = 0; k < 3 * (e.count - 2); ++k) {
        const float* c = corner[kOrder[k]];
        o[0] = c[0];
        o[1] = c[1];
        o[2] = c[2];
        o += kFloatsPerVertex;
      }
    }
    polygons_ms += ms_since(phase);
    phase = Clock::now();
    // Draw ranges, as triangles [a, b): per slice, the sections far from chord ends, then the
    // near ones (their own program). Each is one draw, the slice's depth a uniform (smaller
    // vertices than a depth in each). Uploads have one fixed size (2.4 MB), so that Mesa may keep
    // the buffer's storage instead of allocating anew; on llvmpipe that measured no different.
    ranges.clear();
    for (const Run& r : runs) {
      if (chunk_first_[r.split] > chunk_first_[r.begin])
        ranges.push_back({r.slice, chunk_first_[r.begin], chunk_first_[r.split], false});
      if (chunk_first_[r.end] > chunk_first_[r.split])
        ranges.push_back({r.slice, chunk_first_[r.split], chunk_first_[r.end], true});
    }
    std::size_t range = 0;
    for (std::size_t lo = 0; lo < tris; lo += kUploadTriangles) {
      const std::size_t hi = std::min(tris, lo + kUploadTriangles);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(kUploadTriangles * 3 * kFloatsPerVertex * sizeof(float)),
                   out + lo * 3 * kFloatsPerVertex, GL_STREAM_DRAW);
      for (; range < ranges.size() && ranges[range].a < hi; ++range) {
        const Range& r = ranges[range];
        const std::size_t a = std::max(r.a, lo), b = std::min(r.b, hi);
        if (r.near != near_bound) {
          glUseProgram(r.near ? near_program : program);
          near_bound = r.near;
        }
        if (r.near) glUniform1f(slice_depth_location, slice_params_[r.slice].depth);
        glDrawArrays(GL_TRIANGLES, static_cast<GLint>((a - lo) * 3), static_cast<GLsizei>((b - a) * 3));
        if (r.b > hi) break;  // the range goes on in the next upload
      }
      ++draws;
    }
    draw_ms += ms_since(phase);
    cut_total += n;
    triangles_total += tris;
    chunk_cells_.clear();
    chunk_slices_.clear();
  };
  // The naive path tests every cell against every slice, in fixed blocks of cells whose results
  // are joined in block order: the same list whatever the thread count.
  constexpr std::size_t kBlocks = 64;
  std::vector<std::vector<std::uint32_t>> block_cuts(naive ? kBlocks : 0);
  for (int j = 0; j < lattice.count; ++j) {
    phase = Clock::now();
    std::span<const std::uint32_t> cells;
    if (naive) {
      const float t = slice_params_[static_cast<std::size_t>(j)].depth;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads)
      for (std::size_t blk = 0; blk < kBlocks; ++blk) {
        std::vector<std::uint32_t>& part = block_cuts[blk];
        part.clear();
        for (std::size_t i = n_candidates * blk / kBlocks; i < n_candidates * (blk + 1) / kBlocks; ++i) {
          const auto& tet = tets[candidates_[i]];
          if (cuts({vv[tet[0]].depth, vv[tet[1]].depth, vv[tet[2]].depth, vv[tet[3]].depth}, t))
            part.push_back(candidates_[i]);
        }
      }
      cut_.clear();
      for (const auto& part : block_cuts) cut_.insert(cut_.end(), part.begin(), part.end());
      cells = cut_;
      visited += n_candidates;
    } else {
      active_.advance(j, lists_, cell_slices_);
      cells = active_.cells();
      visited += cells.size();
    }
    lists_ms += ms_since(phase);
    while (!cells.empty()) {
      const std::size_t n = std::min(cells.size(), kChunkCells - chunk_cells_.size());
      chunk_cells_.insert(chunk_cells_.end(), cells.begin(), cells.begin() + static_cast<std::ptrdiff_t>(n));
      chunk_slices_.insert(chunk_slices_.end(), n, static_cast<std::uint32_t>(j));
      cells = cells.subspan(n);
      if (chunk_cells_.size() == kChunkCells) cut_and_draw();
    }
  }
  cut_and_draw();
  phase = Clock::now();
  // DVR: chords too short to hold a slice sample get one sample each, drawn last (a convex
  // mesh's pixel with a short chord has no other sample, so the order does not matter). MIP: the
  // scalars where the ray enters and leaves count toward its maximum.
  if (chord_ends) draw_short_chords(view, scene, step, static_cast<float>(-origin));
  glEndQuery(GL_SAMPLES_PASSED);
  glFinish();
  GLuint64 fragment_count = 0;
  glGetQueryObjectui64v(fragments.id(), GL_QUERY_RESULT, &fragment_count);
  check("tet-slice: draw " + std::to_string(cut_total) + " cell sections in " + std::to_string(lattice.count) +
        " slices (" + std::to_string(triangles_total) + " triangles, " + std::to_string(draws) + " uploads)");
  draw_ms += ms_since(phase);
  phase = Clock::now();
  Image image = target.read();
  end_compositing();
  if (mip) classify_mip(image, scene);
  else composite_background(image, scene.background);
  stats.phases_ms.emplace_back("lists", lists_ms);
  stats.phases_ms.emplace_back("chord ends", ends_ms);
  stats.phases_ms.emplace_back("polygons", polygons_ms);
  stats.phases_ms.emplace_back("draw", draw_ms);
  stats.phases_ms.emplace_back("readback", ms_since(phase));
  stats.fragments += fragment_count;
  stats.slices += static_cast<std::uint64_t>(lattice.count);
  stats.samples += visited;   // cells visited: tested (naive) or taken from the active list
  stats.voxels += cut_total;  // cells sliced: one polygon each
  return image;
}

void TetSliceRenderer::draw_chord_ends(const View& view, float depth_origin) {
  // An RGBA32F target of the view's size with a float depth buffer, made anew only when the
  // size changes.
  if (ends_width_ != view.width || ends_height_ != view.height) {
    ends_texture_ = Texture();
    ends_depth_ = Renderbuffer();
    ends_framebuffer_ = Framebuffer();
    glBindTexture(GL_TEXTURE_2D, ends_texture_.id());
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, view.width, view.height, 0, GL_RGBA, GL_FLOAT, nullptr);
    set_texture_parameters(GL_TEXTURE_2D, GL_NEAREST);
    glBindRenderbuffer(GL_RENDERBUFFER, ends_depth_.id());
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT32F, view.width, view.height);
    glBindFramebuffer(GL_FRAMEBUFFER, ends_framebuffer_.id());
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, ends_texture_.id(), 0);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, ends_depth_.id());
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw GlError("tet-slice: the " + std::to_string(view.width) + "x" + std::to_string(view.height) +
                    " chord-end target is incomplete");
    check("tet-slice: chord-end target");
    ends_width_ = view.width;
    ends_height_ = view.height;
  }
  const bool perspective = view.projection == Projection::kPerspective;
  // Each face twice: as it is (outward normal by the right-hand rule, so counter-clockwise on
  // screen where it faces the viewer) for the entries, and with two corners swapped for the exits;
  // back-face culling keeps the ones each pass wants.
  const std::size_t n_faces = boundary_faces_.size();
  face_corners_.resize(n_faces * 24);
  float lo = INFINITY, hi = -INFINITY;
  for (std::size_t f = 0; f < n_faces; ++f)
    for (int k = 0; k < 3; ++k) {
      const ViewVertex& v = vertices_[boundary_faces_[f][k]];
      for (const std::size_t at : {(f * 3 + k) * 4, ((n_faces + f) * 3 + (k == 0 ? 0 : 3 - k)) * 4}) {
        face_corners_[at] = v.x;
        face_corners_[at + 1] = v.y;
        face_corners_[at + 2] = v.depth;
        face_corners_[at + 3] = v.s;
      }
      lo = std::min(lo, v.depth);
      hi = std::max(hi, v.depth);
    }
  glBindFramebuffer(GL_FRAMEBUFFER, ends_framebuffer_.id());
  glViewport(0, 0, view.width, view.height);
  glDisable(GL_BLEND);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glClearColor(3e38f, 0.0f, -3e38f, 0.0f);  // r >= 1e37: no crossing (the ray misses the mesh)
  glClear(GL_COLOR_BUFFER_BIT);
  const GLuint p = ends_program_.get({{"HVR_SHORT", false}, {"HVR_MIP", false}}).id();
  glUseProgram(p);
  const double sx = perspective ? 1.0 / (view.tan_half_fov_y * view.aspect()) : 1.0 / (view.half_height * view.aspect());
  const double sy = perspective ? 1.0 / view.tan_half_fov_y : 1.0 / view.half_height;
  glUniform3f(glGetUniformLocation(p, "u_ndc_scale_depth"), static_cast<float>(sx), static_cast<float>(sy), depth_origin);
  glUniform1i(glGetUniformLocation(p, "u_perspective"), perspective ? 1 : 0);
  glUniform3f(glGetUniformLocation(p, "u_depth_range"), lo, hi > lo ? 1.0f / (hi - lo) : 1.0f, 0.0f);
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertex_buffer_.id());
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, 4 * sizeof(float), nullptr);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(face_corners_.size() * sizeof(float)), face_corners_.data(),
               GL_STREAM_DRAW);
  // The nearest entry (depth and scalar) into r, g; the farthest exit into b, a. A ray from an
  // eye inside the mesh has no entry in front of the eye: r stays "none", and the slices take
  // the chord from the eye (u_eye_depth).
  glEnable(GL_DEPTH_TEST);
  glDepthMask(GL_TRUE);
  glEnable(GL_CULL_FACE);  // GL_BACK, counter-clockwise front: GL's defaults, never changed here
  for (const bool nearest : {true, false}) {
    glClearDepth(nearest ? 1.0 : 0.0);
    glClear(GL_DEPTH_BUFFER_BIT);
    glDepthFunc(nearest ? GL_LESS : GL_GREATER);
    glColorMask(nearest, nearest, !nearest, !nearest);
    glDrawArrays(GL_TRIANGLES, nearest ? 0 : static_cast<GLint>(n_faces * 3), static_cast<GLsizei>(n_faces * 3));
  }
  glDisable(GL_CULL_FACE);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthFunc(GL_LESS);
  glClearDepth(1.0);
  glDisable(GL_DEPTH_TEST);
  check("tet-slice: draw " + std::to_string(n_faces) + " boundary faces");
}

void TetSliceRenderer::read_chord_end_tiles(const View& view, float eye_depth) {
  const std::size_t w = static_cast<std::size_t>(view.width), h = static_cast<std::size_t>(view.height);
  ends_pixels_.resize(w * h * 4);
  glBindFramebuffer(GL_FRAMEBUFFER, ends_framebuffer_.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, view.width, view.height, GL_RGBA, GL_FLOAT, ends_pixels_.data());
  check("tet-slice: read the chord ends");
  tiles_x_ = (view.width + kTile - 1) / kTile;
  tiles_y_ = (view.height + kTile - 1) / kTile;
  tile_entry_max_.assign(static_cast<std::size_t>(tiles_x_) * static_cast<std::size_t>(tiles_y_), -INFINITY);
  tile_exit_min_.assign(tile_entry_max_.size(), INFINITY);
  // Pixels no boundary face covered keep a whole step in both programs, so only covered ones
  // count; a ray from an eye inside the mesh enters at the eye, as in the shader.
  for (std::size_t y = 0; y < h; ++y)
    for (std::size_t x = 0; x < w; ++x) {
      const float* px = &ends_pixels_[(y * w + x) * 4];
      if (!(px[2] > -1e37f)) continue;
      const std::size_t k = (y / kTile) * static_cast<std::size_t>(tiles_x_) + x / kTile;
      tile_entry_max_[k] = std::max(tile_entry_max_[k], px[0] < 1e37f ? px[0] : eye_depth);
      tile_exit_min_[k] = std::min(tile_exit_min_[k], px[2]);
    }
}

void TetSliceRenderer::draw_short_chords(const View& view, const Scene& scene, double step, float eye_depth) {
  const bool perspective = view.projection == Projection::kPerspective;
  const GLuint p = ends_program_.get({{"HVR_SHORT", true}, {"HVR_MIP", scene.mode == Mode::kMip}}).id();
  glUseProgram(p);
  glUniform1i(glGetUniformLocation(p, "u_ends"), 1);
  glUniform1i(glGetUniformLocation(p, "u_transfer_function"), 0);
  glUniform1i(glGetUniformLocation(p, "u_tf_size"), options_.tf_size);
  glUniform1f(glGetUniformLocation(p, "u_step"), static_cast<float>(step));
  glUniform1f(glGetUniformLocation(p, "u_inv_reference"), static_cast<float>(1.0 / scene.reference_length));
  glUniform1f(glGetUniformLocation(p, "u_eye_depth"), eye_depth);
  glUniform1i(glGetUniformLocation(p, "u_perspective"), perspective ? 1 : 0);
  const double tan_y = view.tan_half_fov_y, tan_x = tan_y * view.aspect();
  glUniform4f(glGetUniformLocation(p, "u_ray_from_pixel"), 2.0f / float(view.width), 2.0f / float(view.height),
              float(tan_x), float(tan_y));
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, ends_texture_.id());
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, transfer_function_.id());
  glBindVertexArray(empty_vertex_array_.id());  // the triangle comes from gl_VertexID alone
  glDrawArrays(GL_TRIANGLES, 0, 3);
}

void register_tet_slice_method() {
  register_method("tet-slice",
                  "Direct volume rendering of tetrahedral meshes by slicing (OpenGL; 004 section 4.2).\n"
                  "Each slice is the planar iso-surface of the vertices' view depth, cut from every cell\n"
                  "it crosses; dvr and mip, unshaded.\n"
                  "  step       slice spacing in reference lengths (default 0.5)\n"
                  "  slices     number of slices across the mesh bounds' diagonal (overrides step)\n"
                  "  precision  accumulation: rgba8, rgba16f, rgba32f (default)\n"
                  "  lists      active (default: per-slice cell lists and an active cell list) or naive\n"
                  "             (every cell tested for every slice; the baseline)\n"
                  "  tf_size    transfer-function table entries (default 4096)\n"
                  "  skip_transparent  leave out cells whose scalars all classify as transparent (dvr;\n"
                  "             default true; the image is the same bit for bit)\n"
                  "  chord_ends exact (default: a chord's first and last sample stand for the ray from the\n"
                  "             boundary crossing, found by drawing the boundary faces; dvr) or slices\n"
                  "             (every sample stands for one step, as in slice3d)\n"
                  "Stats: samples = cells visited, voxels = cell sections drawn.\n",
                  [](const MethodOptions& o) { return std::make_unique<TetSliceRenderer>(parse_tet_slice_options(o)); },
                  /*renders_meshes=*/true);
}

}  // namespace hvr::gl
