// tet-iso (004 §4.1, §4.3): the cells the interval index gives are drawn as faces, world space in,
// GL window space out; two weight passes find per pixel the faces bracketing the surface, the
// weights are computed on the CPU from the read-back values (the paper's Cmp), and two lit passes
// blend the faces with them into a float target. docs/tet-iso.md has the derivation and numbers.
#include "gl/tet_iso_renderer.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>

#include "core/errors.h"
#include "core/json_reader.h"
#include "core/memory_budget.h"
#include "gl/errors.h"
#include "gl/framebuffer.h"
#include "gl/state_scope.h"

namespace hvr::gl {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

// The outward faces of a positively oriented cell (a, b, c, d), counter-clockwise seen from
// outside (GL's front faces): opposite d, c, b and a. Each is an odd permutation of the cell
// with the opposite vertex last, so the opposite vertex lies behind it.
constexpr int kFaces[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
constexpr int kFloatsPerPoint = 7;  // x, y, z, s, gradient x, y, z

// Two runs of the weight passes: 0 finds the surface from outside (back face inside, front face
// outside: the paper's), 1 from inside (rays that enter the domain inside the surface).
constexpr int kRuns = 2;

void set_nearest(GLenum target) {
  glTexParameteri(target, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(target, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(target, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(target, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

void allocate_rgba32f(const Texture& t, int w, int h) {
  glBindTexture(GL_TEXTURE_2D, t.id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, w, h, 0, GL_RGBA, GL_FLOAT, nullptr);
  set_nearest(GL_TEXTURE_2D);
}

void allocate_depth_stencil(const Texture& t, int w, int h) {
  glBindTexture(GL_TEXTURE_2D, t.id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_DEPTH32F_STENCIL8, w, h, 0, GL_DEPTH_STENCIL, GL_FLOAT_32_UNSIGNED_INT_24_8_REV,
               nullptr);
  set_nearest(GL_TEXTURE_2D);
}

void attach(const Framebuffer& f, const Texture& color, const Texture& depth_stencil) {
  attach_color_and_depth_stencil(f, color, depth_stencil, "tet-iso");
}

std::vector<float> read_rgba(const Framebuffer& f, int w, int h, const std::string& what) {
  glBindFramebuffer(GL_FRAMEBUFFER, f.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> rgba(static_cast<std::size_t>(w) * h * 4);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_FLOAT, rgba.data());
  check("tet-iso: read back " + what);
  return rgba;
}

// Per-phase wall time of one frame, summed over the phase's segments (the phases interleave).
struct Phases {
  double cells = 0.0, framebuffer = 0.0, faces = 0.0, weights = 0.0;
  Clock::time_point mark = Clock::now();
  // Waits for the GL, then books the time since the last mark to `phase`.
  void book(double& phase, bool finish = true) {
    if (finish) glFinish();
    phase += ms_since(mark);
    mark = Clock::now();
  }
};

}  // namespace

// The frame's targets, made anew when the image size changes. Per run: the values (R: back-face
// value, G: front-face value, B: front-face window depth, A: 1 where a bracket was found), the
// back faces' depth/stencil and the front faces'. Shared: the weights and the accumulation.
struct TetIsoRenderer::Targets {
  int width = 0, height = 0;
  Texture values[kRuns], back_depth[kRuns], front_depth[kRuns];
  Texture weights, accumulation;
  Framebuffer back[kRuns], front[kRuns], lit_back[kRuns], lit_front[kRuns];

  Targets(int w, int h) : width(w), height(h) {
    glActiveTexture(GL_TEXTURE0);
    allocate_rgba32f(weights, w, h);
    allocate_rgba32f(accumulation, w, h);
    for (int r = 0; r < kRuns; ++r) {
      allocate_rgba32f(values[r], w, h);
      allocate_depth_stencil(back_depth[r], w, h);
      allocate_depth_stencil(front_depth[r], w, h);
      attach(back[r], values[r], back_depth[r]);
      attach(front[r], values[r], front_depth[r]);
      attach(lit_back[r], accumulation, back_depth[r]);
      attach(lit_front[r], accumulation, front_depth[r]);
    }
    check("tet-iso: create the " + std::to_string(w) + "x" + std::to_string(h) + " targets");
  }
};

TetIsoOptions parse_tet_iso_options(const MethodOptions& options) {
  TetIsoOptions o;
  JsonReader r(options.json, options.file, "method");
  const std::string index = r.choice("index", "interval", {"interval", "naive", "all"});
  o.index = index == "interval" ? TetCellSelection::kInterval
            : index == "naive"  ? TetCellSelection::kNaive
                                : TetCellSelection::kAll;
  o.intervals = r.integer("intervals", o.intervals, 1, 65536);
  if (r.has("intervals") && o.index != TetCellSelection::kInterval)
    r.fail("intervals", "is used only with index = \"interval\"");
  o.weights = r.choice("weights", "interpolated", {"interpolated", "equal"}) == "equal" ? TetIsoWeights::kEqual
                                                                                        : TetIsoWeights::kInterpolated;
  o.from_inside = r.boolean("from_inside", o.from_inside);
  r.finish();
  o.threads = options.threads;
  o.context = parse_context_kind(options.gl, "--gl");
  return o;
}

TetIsoRenderer::TetIsoRenderer(const TetIsoOptions& options)
    : context_(shared_context(options.context)), options_(options) {}

TetIsoRenderer::~TetIsoRenderer() = default;  // here, where Targets is complete

void TetIsoRenderer::prepare(const Scene& scene) {
  require_input(scene, "tet-iso", true);
  require_support(scene, "tet-iso", {});
  if (scene.mode != Mode::kIso)
    throw InputError(scene.file + ": mode: tet-iso renders iso-surfaces (mode \"iso\"); dvr and mip of meshes are tet-slice's");
  context_->make_current();
  scene_ = nullptr;  // until this prepare has succeeded
  const TetMesh& mesh = *scene.mesh;
  const std::size_t n_points = mesh.points.size(), n_cells = mesh.tets.size();
  // Vertices with their gradients, the oriented cells, and the index's streams at their raw size
  // (run-length encoding keeps them at or below it on every mesh measured, docs/tet-iso.md).
  const std::size_t index_bytes =
      options_.index == TetCellSelection::kInterval ? static_cast<std::size_t>(options_.intervals) * ((n_cells + 7) / 8) : 0;
  check_memory(n_points * (kFloatsPerPoint * sizeof(float) + sizeof(glm::dvec3)) + n_cells * sizeof(cells_[0]) + index_bytes,
               "tet-iso: " + scene.volume_name);

  // Values normalised by the window but not clamped: the crossing between two face points is
  // where the linear s reaches iso, and clamping follows interpolation (docs/optical-model.md).
  values_.resize(n_points);
  for (std::size_t i = 0; i < n_points; ++i) values_[i] = static_cast<float>(scene.window.normalise(mesh.values[i]));
  // Vertex gradients (004 §4: the cells' constant gradients averaged at the vertices), in
  // normalised units per world length like every shaded method's.
  const std::vector<glm::dvec3> gradients = vertex_gradients(mesh);
  const double width = scene.window.hi - scene.window.lo;
  const double to_normalised = width > 0.0 ? 1.0 / width : 0.0;
  std::vector<float> vertices(n_points * kFloatsPerPoint);
  for (std::size_t i = 0; i < n_points; ++i) {
    float* v = &vertices[i * kFloatsPerPoint];
    const glm::vec3 p(mesh.points[i]), g(gradients[i] * to_normalised);
    v[0] = p.x, v[1] = p.y, v[2] = p.z, v[3] = values_[i], v[4] = g.x, v[5] = g.y, v[6] = g.z;
  }
  // Positive orientation, so that kFaces are outward. A cell without volume (clean() removes
  // them; a hand-made mesh may not) has no inside to cross and would put coplanar front and back
  // faces at one depth: it becomes one repeated vertex, whose faces cover no pixel and whose
  // range is empty, so neither the index nor the scan selects it.
  cells_.clear();
  cells_.reserve(n_cells);
  for (const auto& t : mesh.tets) {
    const glm::dvec3 p0 = mesh.points[t[0]];
    const double six_v = glm::dot(mesh.points[t[1]] - p0, glm::cross(mesh.points[t[2]] - p0, mesh.points[t[3]] - p0));
    std::array<std::uint32_t, 4> c = t;
    if (six_v < 0.0) std::swap(c[2], c[3]);
    cells_.push_back(six_v == 0.0 ? std::array<std::uint32_t, 4>{t[0], t[0], t[0], t[0]} : c);
  }

  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertex_buffer_.id());
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(), GL_STATIC_DRAW);
  const GLsizei stride = kFloatsPerPoint * sizeof(float);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride, nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 1, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<const void*>(3 * sizeof(float)));
  glEnableVertexAttribArray(2);
  glVertexAttribPointer(2, 3, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<const void*>(4 * sizeof(float)));
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, element_buffer_.id());  // VAO state: the per-frame faces
  glBindVertexArray(0);
  check("tet-iso: upload " + std::to_string(n_points) + " vertices");
  vertex_bytes_ = vertices.size() * sizeof(float);

  // The clamped values on the boundary, where rays enter (render() skips a run none can start).
  boundary_lo_ = 0.0f;
  boundary_hi_ = 1.0f;
  try {
    const TetTopology topology = build_topology(mesh, scene.volume_name);
    boundary_lo_ = 1.0f;
    boundary_hi_ = 0.0f;
    for (std::size_t c = 0; c < n_cells; ++c)
      for (int i = 0; i < 4; ++i) {
        if (topology.neighbour[c][static_cast<std::size_t>(i)] >= 0) continue;
        for (int j = 0; j < 4; ++j) {
          if (j == i) continue;
          const float v = std::clamp(values_[mesh.tets[c][static_cast<std::size_t>(j)]], 0.0f, 1.0f);
          boundary_lo_ = std::min(boundary_lo_, v);
          boundary_hi_ = std::max(boundary_hi_, v);
        }
      }
  } catch (const InputError&) {
    // A face of three cells has no inside and outside to tell: both runs, every frame.
    boundary_lo_ = 0.0f;
    boundary_hi_ = 1.0f;
  }

  index_.reset();
  if (options_.index == TetCellSelection::kInterval) index_.emplace(values_, cells_, options_.intervals);
  scene_ = &scene;
}

std::uint64_t TetIsoRenderer::memory_bytes() const {
  return vertex_bytes_ + values_.size() * sizeof(float) + cells_.size() * sizeof(cells_[0]) +
         (index_ ? index_->encoded_bytes() : 0) +
         (selected_.size() + back_faces_.size() + front_faces_.size()) * sizeof(std::uint32_t);
}

std::vector<std::pair<std::string, double>> TetIsoRenderer::prepare_stats() const {
  std::vector<std::pair<std::string, double>> s = {{"cells", static_cast<double>(cells_.size())},
                                                   {"vertex buffer bytes", static_cast<double>(vertex_bytes_)}};
  if (index_) {
    s.emplace_back("index bytes", static_cast<double>(index_->encoded_bytes()));
    s.emplace_back("index raw bytes", static_cast<double>(index_->raw_bytes()));
    s.emplace_back("index intervals", static_cast<double>(index_->intervals()));
  }
  return s;
}

Image TetIsoRenderer::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  context_->make_current();
  const Scene& scene = *scene_;
  // The passes bracket each crossing between a ray's faces, so every ray must meet the mesh at a
  // boundary face first: a near plane that cuts the mesh (the eye inside it, or too close) leaves
  // the eye's cell without its front face and shows the wrong surface (a review measured RMSE 117
  // LSB against tet-raycast). The mesh's nearest point is a vertex, so checking them is exact.
  double nearest = std::numeric_limits<double>::infinity();
  for (const glm::dvec3& p : scene.mesh->points) nearest = std::min(nearest, glm::dot(p - view.eye, view.forward));
  if (!(nearest > view.near))
    throw InputError(scene.file + ": camera: tet-iso needs the whole mesh in front of the near plane, and the eye is "
                     "inside the mesh or too close to it (tet-raycast renders such views)");
  const float iso = scene.iso_value;
  const int w = view.width, h = view.height;
  Image image(w, h, scene.background);
  Phases phases;

  // ---- cells (004 §4.3): the ones the iso-surface passes through ----
  std::size_t tested = 0;
  if (options_.index == TetCellSelection::kAll) {
    selected_.resize(cells_.size());
    for (std::uint32_t c = 0; c < cells_.size(); ++c) selected_[c] = c;
  } else if (index_) {
    TetIntervalIndex::Query q = index_->query(values_, cells_, iso);
    tested = q.candidates;
    selected_ = std::move(q.cells);
  } else {
    selected_ = crossing_cells_naive(values_, cells_, iso, options_.threads);
    tested = cells_.size();
  }
  const std::size_t drawn = selected_.size();
  // Their faces, split by facing on the CPU: each pass draws only the half it keeps (culling in
  // the GL would still transform and set up the other half). The GL's culling stays on and decides;
  // a face within rounding of edge-on goes into both lists, so none is lost.
  back_faces_.clear();
  front_faces_.clear();
  const std::vector<glm::dvec3>& points = scene.mesh->points;
  const bool perspective = view.projection == Projection::kPerspective;
  for (const std::uint32_t c : selected_)
    for (const auto& f : kFaces) {
      const std::uint32_t a = cells_[c][static_cast<std::size_t>(f[0])], b = cells_[c][static_cast<std::size_t>(f[1])],
                          d = cells_[c][static_cast<std::size_t>(f[2])];
      const glm::dvec3 n = glm::cross(points[b] - points[a], points[d] - points[a]);  // outward
      const glm::dvec3 to_eye = perspective ? view.eye - points[a] : -view.forward;
      const double facing = glm::dot(n, to_eye), margin = 1e-4 * glm::length(n) * glm::length(to_eye);
      if (facing <= margin) back_faces_.insert(back_faces_.end(), {a, b, d});
      if (facing >= -margin) front_faces_.insert(front_faces_.end(), {a, b, d});
    }
  stats.samples += tested;
  stats.voxels += drawn;
  auto book_phases = [&] {
    stats.phases_ms.emplace_back("cells", phases.cells);
    stats.phases_ms.emplace_back("framebuffer", phases.framebuffer);
    stats.phases_ms.emplace_back("faces", phases.faces);
    stats.phases_ms.emplace_back("weights", phases.weights);
  };
  if (drawn == 0) {
    phases.book(phases.cells, false);
    book_phases();
    return image;
  }
  check_memory(static_cast<std::size_t>(w) * h * 4 * sizeof(float) * 4, "tet-iso: one frame");
  StateScope state;
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, element_buffer_.id());
  // One buffer: the back faces, then the front faces.
  const GLsizei back_count = static_cast<GLsizei>(back_faces_.size()), front_count = static_cast<GLsizei>(front_faces_.size());
  const std::size_t back_bytes = back_faces_.size() * sizeof(std::uint32_t);
  back_faces_.insert(back_faces_.end(), front_faces_.begin(), front_faces_.end());
  glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(back_faces_.size() * sizeof(std::uint32_t)),
               back_faces_.data(), GL_STREAM_DRAW);
  check("tet-iso: upload the faces of " + std::to_string(drawn) + " cells");
  phases.book(phases.cells);

  // ---- framebuffer: targets and clears ----
  if (!targets_ || targets_->width != w || targets_->height != h) {
    targets_.reset();
    targets_ = std::make_unique<Targets>(w, h);
  }
  Targets& t = *targets_;
  // A run finds brackets only on rays that enter the mesh in its starting state, and rays enter
  // through boundary faces, whose values lie between their vertices': a run no boundary vertex
  // can start is skipped (with a margin for the rasteriser's float interpolation).
  constexpr float kMargin = 1e-5f;
  const bool active[kRuns] = {boundary_lo_ < iso + kMargin, options_.from_inside && boundary_hi_ >= iso - kMargin};
  const GLfloat zeros[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthMask(GL_TRUE);
  glStencilMask(0xff);
  glDisable(GL_BLEND);
  for (int r = 0; r < kRuns; ++r) {
    if (!active[r]) continue;
    glBindFramebuffer(GL_FRAMEBUFFER, t.back[r].id());
    glClearBufferfv(GL_COLOR, 0, zeros);
    glClearBufferfi(GL_DEPTH_STENCIL, 0, 1.0f, 0);  // nearest back face: from the far end
    glBindFramebuffer(GL_FRAMEBUFFER, t.front[r].id());
    glClearBufferfi(GL_DEPTH_STENCIL, 0, 0.0f, 0);  // farthest front face: from the near end
  }
  glBindFramebuffer(GL_FRAMEBUFFER, t.lit_back[0].id());
  glClearBufferfv(GL_COLOR, 0, zeros);
  glViewport(0, 0, w, h);
  phases.book(phases.framebuffer);

  const glm::mat4 clip_from_world(view.clip_from_view * view.view_from_world);
  auto count = [&](bool back) { return back ? back_count : front_count; };
  auto use = [&](bool front, bool lit, int run) {
    const GLuint p = programs_.get({{"HVR_FRONT", front}, {"HVR_LIT", lit}}).id();
    glUseProgram(p);
    glUniformMatrix4fv(glGetUniformLocation(p, "u_clip_from_world"), 1, GL_FALSE, &clip_from_world[0][0]);
    glUniform1f(glGetUniformLocation(p, "u_iso"), iso);
    glUniform1i(glGetUniformLocation(p, "u_back_inside"), run == 0 ? 1 : 0);
    return p;
  };
  std::uint64_t fragments = 0;
  auto draw = [&](bool back, const std::string& what) {
    Query query;
    glBeginQuery(GL_SAMPLES_PASSED, query.id());
    const void* offset = back ? nullptr : reinterpret_cast<const void*>(back_bytes);
    glDrawElements(GL_TRIANGLES, count(back), GL_UNSIGNED_INT, offset);
    glEndQuery(GL_SAMPLES_PASSED);
    GLuint64 n = 0;
    glGetQueryObjectui64v(query.id(), GL_QUERY_RESULT, &n);
    fragments += n;
    check("tet-iso: " + what + ", " + std::to_string(drawn) + " cells");
  };

  // ---- faces, weight passes (the paper's step a) ----
  glEnable(GL_DEPTH_TEST);
  glEnable(GL_STENCIL_TEST);
  glEnable(GL_CULL_FACE);
  for (int r = 0; r < kRuns; ++r) {
    if (!active[r]) continue;
    // Back faces with the alpha test; the depth test keeps the nearest, the stencil marks it.
    glBindFramebuffer(GL_FRAMEBUFFER, t.back[r].id());
    glColorMask(GL_TRUE, GL_FALSE, GL_FALSE, GL_FALSE);
    glDepthFunc(GL_LESS);
    glDepthMask(GL_TRUE);
    glStencilFunc(GL_ALWAYS, 1, 0xff);
    glStencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
    glCullFace(GL_FRONT);
    use(false, false, r);
    draw(true, "back faces, run " + std::to_string(r));
    // Front faces with the inverted test, in front of the stored back face; the depth test keeps
    // the farthest, which is the bracketing cell's own front face (004 §4.1's stencil lock gives
    // the same face when the faces are drawn cell by cell; this needs no order).
    glBindFramebuffer(GL_FRAMEBUFFER, t.front[r].id());
    glColorMask(GL_FALSE, GL_TRUE, GL_TRUE, GL_TRUE);
    glDepthFunc(GL_GREATER);
    glCullFace(GL_BACK);
    const GLuint p = use(true, false, r);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, t.back_depth[r].id());
    glUniform1i(glGetUniformLocation(p, "u_back_depth"), 0);
    draw(false, "front faces, run " + std::to_string(r));
  }
  glBindTexture(GL_TEXTURE_2D, 0);  // a depth texture the lit passes attach: never left sampled
  phases.book(phases.faces);

  // ---- framebuffer: the values to main memory ----
  std::vector<float> values[kRuns];
  for (int r = 0; r < kRuns; ++r)
    if (active[r]) values[r] = read_rgba(t.back[r], w, h, "the values of run " + std::to_string(r));
  phases.book(phases.framebuffer, false);

  // ---- weights (the paper's Cmp): q = (iso - front) / (back - front), docs/tet-iso.md ----
  const std::size_t pixels = static_cast<std::size_t>(w) * h;
  weights_.assign(pixels * 4, 0.0f);
  const bool equal = options_.weights == TetIsoWeights::kEqual;
  const int threads = options_.threads > 0 ? options_.threads : omp_get_max_threads();
  std::uint64_t chosen[kRuns] = {0, 0};
  std::uint64_t chosen0 = 0, chosen1 = 0;
#pragma omp parallel for schedule(static) num_threads(threads) reduction(+ : chosen0, chosen1)
  for (std::size_t i = 0; i < pixels; ++i) {
    // Each run's bracket, if any; the nearer front face is the first crossing along the ray.
    int best = -1;
    float best_depth = 2.0f;
    for (int r = 0; r < kRuns; ++r) {
      if (!active[r]) continue;
      const float* v = &values[r][i * 4];
      if (v[3] > 0.5f && v[2] < best_depth) {
        best = r;
        best_depth = v[2];
      }
    }
    if (best < 0) continue;
    const float* v = &values[best][i * 4];
    const double back = v[0], front = v[1];
    // A bracket has front and back on opposite sides of iso, so the denominator is not zero.
    const double q = equal ? 0.5 : std::clamp((static_cast<double>(iso) - front) / (back - front), 0.0, 1.0);
    weights_[i * 4 + 2 * static_cast<std::size_t>(best)] = static_cast<float>(1.0 - q);
    weights_[i * 4 + 2 * static_cast<std::size_t>(best) + 1] = static_cast<float>(q);
    (best == 0 ? chosen0 : chosen1) += 1;
  }
  chosen[0] = chosen0;
  chosen[1] = chosen1;
  phases.book(phases.weights, false);

  // ---- framebuffer: the weights back to the GL (the paper's pixel images I1, I2) ----
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, t.weights.id());
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, w, h, 0, GL_RGBA, GL_FLOAT, weights_.data());
  check("tet-iso: upload the weights");
  phases.book(phases.framebuffer);

  // ---- faces, lit passes (steps b and c): each bracketing face once, times its weight ----
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glDepthMask(GL_FALSE);
  glDepthFunc(GL_EQUAL);
  glEnable(GL_BLEND);
  glBlendEquation(GL_FUNC_ADD);
  glBlendFunc(GL_ONE, GL_ONE);
  // The stencil holds 1 where a pass stored a face; the first lit fragment there locks it (2), so
  // a second face at the same depth (a ray through an edge) is not added twice.
  glStencilFunc(GL_EQUAL, 1, 0xff);
  glStencilOp(GL_KEEP, GL_KEEP, GL_INCR);
  const glm::vec3 light = light_to_world(view, scene.shading);
  const glm::vec3 eye(view.eye), forward(view.forward);
  for (int r = 0; r < kRuns; ++r) {
    if (chosen[r] == 0) continue;
    for (const bool back : {true, false}) {
      glBindFramebuffer(GL_FRAMEBUFFER, back ? t.lit_back[r].id() : t.lit_front[r].id());
      glCullFace(back ? GL_FRONT : GL_BACK);
      const GLuint p = use(false, true, r);
      glUniform1i(glGetUniformLocation(p, "u_weights"), 1);
      glUniform1i(glGetUniformLocation(p, "u_run"), r);
      glUniform1i(glGetUniformLocation(p, "u_lit_back"), back ? 1 : 0);
      glUniform3f(glGetUniformLocation(p, "u_iso_color"), scene.iso_color.r, scene.iso_color.g, scene.iso_color.b);
      glUniform1i(glGetUniformLocation(p, "u_shading"), scene.shading.enabled ? 1 : 0);
      glUniform1i(glGetUniformLocation(p, "u_perspective"), view.projection == Projection::kPerspective ? 1 : 0);
      glUniform3f(glGetUniformLocation(p, "u_eye"), eye.x, eye.y, eye.z);
      glUniform3f(glGetUniformLocation(p, "u_forward"), forward.x, forward.y, forward.z);
      glUniform3f(glGetUniformLocation(p, "u_light_to_world"), light.x, light.y, light.z);
      glUniform4f(glGetUniformLocation(p, "u_phong"), scene.shading.ambient, scene.shading.diffuse,
                  scene.shading.specular, scene.shading.shininess);
      draw(back, std::string(back ? "lit back" : "lit front") + " faces, run " + std::to_string(r));
    }
  }
  phases.book(phases.faces);

  // ---- framebuffer: the accumulated surface, over the background ----
  const std::vector<float> surface = read_rgba(t.lit_back[0], w, h, "the surface");
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const float* p = &surface[(static_cast<std::size_t>(h - 1 - y) * w + x) * 4];  // GL rows from the bottom
      const float a = std::min(p[3], 1.0f);
      image.at(x, y) = glm::vec4(p[0], p[1], p[2], a) + (1.0f - a) * scene.background;
    }
  phases.book(phases.framebuffer, false);
  stats.fragments += fragments;
  book_phases();
  return image;
}

void register_tet_iso_method() {
  register_method(
      "tet-iso",
      "Shaded iso-surface of a tetrahedral mesh from its rendered cell faces (OpenGL, 004 §4.1): the\n"
      "bracketing back and front faces per pixel, the crossing's weight between them, the lit faces\n"
      "blended with it. mode iso; shading and iso.color as for every method.\n"
      "  index        interval (default: the interval bit-streams find the cells the surface passes\n"
      "               through), naive (every cell's range tested: the same cells) or all (every cell\n"
      "               drawn, no selection)\n"
      "  intervals    interval index: number of value intervals (default 64)\n"
      "  weights      interpolated (default: the crossing's weight between the two faces) or equal\n"
      "               (one half each: the paper's cheap variant)\n"
      "  from_inside  also find the surface where a ray enters the mesh inside it (default true;\n"
      "               false: the paper's single run, such rays show the background, or a surface\n"
      "               behind a gap of a non-convex mesh)\n",
      [](const MethodOptions& o) { return std::make_unique<TetIsoRenderer>(parse_tet_iso_options(o)); },
      /*renders_meshes=*/true);
}

}  // namespace hvr::gl
