// slice3d on a spherical shell: proxy polygons are planes perpendicular to the view axis on the
// lattice t = k * step from the eye plane (slice3d's and the ray caster's), each cut as a polygon
// circumscribing the plane's disc of the outer sphere, drawn back to front with "over" on
// associated colours. The per-pixel texture coordinates (004 §2's pixel-texture step) are computed
// in shaders/spherical.frag. World space on the CPU.
#include "gl/spherical_slicer.h"

#include <chrono>
#include <cmath>
#include <numbers>

#include "core/errors.h"
#include "gl/compositing.h"
#include "gl/errors.h"

namespace hvr::gl {

namespace {

// Sides of the polygon around each slice's disc: its corners stick out by 1/cos(pi/N) - 1 = 0.5%.
constexpr int kPolygonSides = 32;

// The polygon around the disc where the plane dot(x, forward) = c cuts the sphere (centre, radius),
// grown by `margin` so that the shader's shell test, not a rasterised edge, decides coverage; a
// triangle fan as world xyz floats appended to `out`. Nothing when the plane misses the sphere.
void append_disc_polygon(const glm::dvec3& centre, double radius, double margin, const View& view, double c,
                         std::vector<float>& out) {
  const double d = c - glm::dot(centre, view.forward);
  if (std::abs(d) >= radius) return;
  const glm::dvec3 q = centre + d * view.forward;
  const double rho = (std::sqrt(radius * radius - d * d) + margin) / std::cos(std::numbers::pi / kPolygonSides);
  glm::dvec3 corners[kPolygonSides];
  for (int i = 0; i < kPolygonSides; ++i) {
    const double a = 2.0 * std::numbers::pi * i / kPolygonSides;
    corners[i] = q + rho * (std::cos(a) * view.right + std::sin(a) * view.up);
  }
  for (int i = 1; i + 1 < kPolygonSides; ++i)
    for (const glm::dvec3& p : {corners[0], corners[i], corners[i + 1]})
      out.insert(out.end(), {static_cast<float>(p.x), static_cast<float>(p.y), static_cast<float>(p.z)});
}

}  // namespace

SphericalSlicer::SphericalSlicer(Context& context, const Slice3dOptions& options)
    : context_(context), options_(options) {}

SphericalSlicer::~SphericalSlicer() { context_.make_current(); }

void SphericalSlicer::prepare(const Scene& scene) {
  context_.make_current();
  const std::string what = " is not drawn on a spherical domain (slice3d renders dvr and mip there)";
  if (scene.mode != Mode::kDvr && scene.mode != Mode::kMip)
    throw InputError(scene.file + ": mode: " + std::string(to_string(scene.mode)) + what);
  if (scene.shading.enabled) throw InputError(scene.file + ": shading: shading" + what);
  if (scene.clip) throw InputError(scene.file + ": clip: clipping" + what);
  if (options_.preclassified) throw InputError(scene.file + ": method.classification: pre-classification" + what);
  const Volume& volume = *scene.volume;
  const glm::ivec3 d = volume.dims();
  const int driver_limit = context_.info().max_3d_texture_size;
  const int limit = options_.max_texture_size > 0 ? std::min(options_.max_texture_size, driver_limit) : driver_limit;
  if (glm::any(glm::greaterThan(d, glm::ivec3(limit))))
    throw InputError(scene.file + ": volume: " + std::to_string(d.x) + "x" + std::to_string(d.y) + "x" +
                     std::to_string(d.z) + " exceeds the 3D texture limit of " + std::to_string(limit) +
                     " per axis, and slice3d does not brick spherical volumes");
  scene_ = &scene;
  mapping_ = make_spherical_mapping(*scene.spherical, d);
  // Normalised on the CPU under the NaN/Inf policy (docs/optical-model.md), so that the texels are
  // the ray caster's samples exactly.
  const std::vector<float> normalised = normalised_samples(volume, scene.window);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, volume_.id());
  glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, d.x, d.y, d.z, 0, GL_RED, GL_FLOAT, normalised.data());
  set_texture_parameters(GL_TEXTURE_3D, GL_LINEAR);
  // The full circle is periodic: GL_REPEAT interpolates the seam cell between columns nx - 1 and 0.
  if (mapping_.periodic) glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_S, GL_REPEAT);
  check("slice3d (spherical): upload volume");
  upload_transfer_function(transfer_function_, scene.transfer_function, options_.tf_size);
  corrected_k_ = -1.0f;
}

Image SphericalSlicer::render(const View& view, FrameStats& stats) {
  HVR_CHECK(scene_ != nullptr);
  context_.make_current();
  const Scene& scene = *scene_;
  const auto start = std::chrono::steady_clock::now();
  glm::dvec3 lo, hi;
  scene.domain(lo, hi);
  const double diameter = glm::length(hi - lo);  // as slice3d: `slices` counts across the box's sphere
  const double step = options_.slices > 0 ? diameter / options_.slices : options_.step * scene.reference_length;
  const bool mip = scene.mode == Mode::kMip;
  OffscreenTarget& target =
      targets_.get(view.width, view.height, mip ? Precision::kRgba32f : options_.accumulation);
  target.bind();
  begin_compositing(mip);  // the background goes under on the CPU (gl/compositing.h)

  // Orthographic: every fragment's segment is one step long, so the correction lives in the table.
  const bool corrected = view.projection == Projection::kOrthographic && !mip;
  const float k_frame = static_cast<float>(step / scene.reference_length);
  if (corrected && k_frame != corrected_k_) {
    upload_corrected_transfer_function(corrected_transfer_function_, scene.transfer_function, options_.tf_size,
                                       k_frame);
    corrected_k_ = k_frame;
  }
  const GLuint p =
      programs_.get({{"HVR_MIP", mip}, {"HVR_CORRECTED_TABLE", corrected}, {"HVR_ALPHA_TEST", options_.alpha_test > 0.0f}})
          .id();
  glUseProgram(p);
  set_common_uniforms(p, view, scene, ValueMapping{}, options_.tf_size, options_.alpha_test);
  glUniform1f(glGetUniformLocation(p, "u_step_over_reference"), k_frame);
  glUniform1i(glGetUniformLocation(p, "u_volume"), 0);
  glUniform1i(glGetUniformLocation(p, "u_transfer_function"), 1);
  const glm::vec3 centre(mapping_.center), shell_lo(mapping_.lo), shell_hi(mapping_.hi), scale(mapping_.scale);
  const glm::vec3 dims(mapping_.dims);
  glUniform3f(glGetUniformLocation(p, "u_center"), centre.x, centre.y, centre.z);
  glUniform3f(glGetUniformLocation(p, "u_shell_lo"), shell_lo.x, shell_lo.y, shell_lo.z);
  glUniform3f(glGetUniformLocation(p, "u_shell_hi"), shell_hi.x, shell_hi.y, shell_hi.z);
  glUniform3f(glGetUniformLocation(p, "u_index_scale"), scale.x, scale.y, scale.z);
  glUniform3f(glGetUniformLocation(p, "u_dims"), dims.x, dims.y, dims.z);
  glUniform1i(glGetUniformLocation(p, "u_periodic"), mapping_.periodic ? 1 : 0);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_3D, volume_.id());
  glActiveTexture(GL_TEXTURE1);
  glBindTexture(GL_TEXTURE_2D, corrected ? corrected_transfer_function_.id() : transfer_function_.id());

  // Planes at t = k * step from the eye plane that cut the outer sphere, back to front.
  const double radius = mapping_.hi.z;
  const double e0 = glm::dot(view.eye, view.forward), mid = glm::dot(mapping_.center - view.eye, view.forward);
  std::vector<float> vertices;
  std::uint64_t slices = 0;
  for (double k = std::floor((mid + radius) / step); k * step >= mid - radius; k -= 1.0) {
    const std::size_t before = vertices.size();
    append_disc_polygon(mapping_.center, radius, 1e-3 * radius, view, e0 + k * step, vertices);
    if (vertices.size() > before) ++slices;
  }
  stats.slices += slices;
  glBindVertexArray(vertex_array_.id());
  glBindBuffer(GL_ARRAY_BUFFER, vertices_.id());
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
  Query fragments;
  glBeginQuery(GL_SAMPLES_PASSED, fragments.id());
  if (!vertices.empty()) {
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)), vertices.data(),
                 GL_STREAM_DRAW);
    glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vertices.size() / 3));
  }
  return finish_frame(fragments, target, scene, start,
                      "slice3d (spherical): draw " + std::to_string(vertices.size() / 9) + " triangles", stats);
}

}  // namespace hvr::gl
