// Hard cases 10-18 of shared/HARD-CASES.md: the registration, and case 17.
#include <array>
#include <cmath>

#include "app/stress.h"
#include "app/stress_cases_1_9.h"
#include "core/errors.h"

namespace hvr::app::stress {

namespace {

// Case 17: empty and tiny volumes. Division by zero when min = max, no cells in 1x1x1, degenerate
// extents. Every path must neither crash nor write NaN; in every mode a method draws (dvr, mip,
// iso), an all-zero volume and a constant one give exactly the background (transparent transfer
// function; the iso-value above the normalised 0 a constant volume has under its window), and so
// do 1x1x1 and 1x64x64, which have no cells: the documented result (docs/optical-model.md).
// A 2x2x2 volume, one cell, is an iso-surface of the trilinear interpolant: Tight against it.
std::vector<Row> empty_and_tiny(const Context& context) {
  std::vector<Row> rows;
  const int image = context.quick ? 32 : 64;
  struct Shape {
    std::string name;
    glm::ivec3 dims;
    double value;
  };
  const std::vector<Shape> shapes = {{"all zero 16^3", {16, 16, 16}, 0.0},
                                     {"constant 16^3", {16, 16, 16}, 7.0},
                                     {"1x1x1", {1, 1, 1}, 1.0},
                                     {"1x64x64", {1, 64, 64}, 1.0}};
  const glm::vec4 background{0.1f, 0.2f, 0.3f, 0.5f};
  for (const Shape& shape : shapes) {
    for (const Mode mode : {Mode::kDvr, Mode::kMip, Mode::kIso}) {
      Volume v(shape.dims, ScalarType::kFloat32);
      for (std::size_t i = 0; i < v.voxel_count(); ++i) v.set_value(i, shape.value);
      Scene scene = volume_scene(std::move(v), shape.name, image);
      scene.background = background;
      scene.mode = mode;
      scene.iso_value = 0.5f;
      // Transparent everywhere: whatever a path makes of the degenerate window, nothing may show.
      scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0}}, {1.0, {1, 1, 1, 0}}});
      // The first DVR rows kept their keys from before the other modes were added.
      const std::string setting = mode == Mode::kDvr ? shape.name : shape.name + " " + std::string(to_string(mode));
      const Image expected(image, image, background);
      for (const std::string& method : volume_methods()) {
        std::string why;
        const std::optional<Image> out = try_render(scene, method, nlohmann::json::object(), context, why);
        if (!out) {
          Row r = report(method, setting, "refused", 1.0);
          r.note = why;
          rows.push_back(r);
          continue;
        }
        rows.push_back(at_most(method, setting, "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
        rows.push_back(at_most(method, setting, "max_lsb_vs_background", compare_images(*out, expected).max_abs_lsb, 0.0));
      }
    }
  }

  // One cell. Corner values (x fastest) chosen so that the surface s = 0.5 is curved, meets four
  // faces of the cell and leaves two corners on each side; unshaded, so the image is the coverage
  // in the iso colour over the background. Reference: the trilinear interpolant along each ray
  // clipped to the voxel-centre box, covered where it crosses the iso-value (sampled 4000 times
  // per ray: along a ray the interpolant is a cubic, whose crossings lie far more than 1/4000 of
  // the chord apart here); the same rule as case 4's, no hit for a ray that enters inside and
  // never crosses.
  {
    const std::array<double, 8> c = {0.0, 0.9, 0.2, 0.7, 0.3, 1.0, 0.1, 0.4};
    Volume v(glm::ivec3(2), ScalarType::kFloat32);
    for (std::size_t i = 0; i < 8; ++i) v.set_value(i, c[i]);
    Scene scene = volume_scene(std::move(v), "2x2x2", image);
    scene.window = {0.0, 1.0};
    scene.background = background;
    scene.mode = Mode::kIso;
    scene.iso_value = 0.5f;
    scene.shading.enabled = false;
    scene.camera.azimuth_deg = 30.0;
    scene.camera.elevation_deg = 25.0;
    glm::dvec3 lo, hi;
    scene.domain(lo, hi);
    const Volume& grid = *scene.volume;
    const auto trilinear = [&](const glm::dvec3& world) {
      const glm::dvec3 u = glm::clamp((world - grid.origin()) / grid.spacing(), glm::dvec3(0.0), glm::dvec3(1.0));
      double s = 0.0;
      for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 2; ++j)
          for (int i = 0; i < 2; ++i)
            s += c[static_cast<std::size_t>(i + 2 * j + 4 * k)] * (i ? u.x : 1.0 - u.x) * (j ? u.y : 1.0 - u.y) *
                 (k ? u.z : 1.0 - u.z);
      return s;
    };
    const glm::dvec4 surface(glm::dvec3(scene.iso_color), 1.0);
    const glm::dvec4 back(background);
    const Image reference = c19::per_ray_image(scene, [&](const Ray& ray) {
      const auto span = c19::clip_box(ray, lo, hi);
      if (!span) return back;
      const auto inside = [&](double t) { return trilinear(ray.origin + t * ray.direction) >= 0.5; };
      const bool first = inside(span->first);
      constexpr int kSteps = 4000;
      for (int i = 1; i <= kSteps; ++i)
        if (inside(span->first + (span->second - span->first) * i / kSteps) != first) return surface;
      return back;
    });
    const std::vector<char> edge = c19::silhouette(c19::covered(reference, 0.75f), image, image);
    for (const std::string& method : volume_methods()) {
      const std::optional<Image> out = c19::render_or_refuse(rows, scene, method, nlohmann::json::object(), "2x2x2 iso",
                                                             context);
      if (!out) continue;
      rows.push_back(at_most(method, "2x2x2 iso", "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
      c19::add_tight_rows(rows, method, "2x2x2 iso", c19::masked_error(*out, reference, edge));
    }
  }
  return rows;
}

}  // namespace

void register_cases_10_11_18();
void register_cases_12_13_16();
void register_cases_14_15();

void register_cases_10_to_18() {
  register_cases_10_11_18();
  register_cases_12_13_16();
  register_cases_14_15();
  register_case(17, "empty and tiny volumes", empty_and_tiny);
}

}  // namespace hvr::app::stress
