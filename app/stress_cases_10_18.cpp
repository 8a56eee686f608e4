// Hard cases 10-18 of shared/HARD-CASES.md.
#include <cmath>

#include "app/stress.h"
#include "core/errors.h"

namespace hvr::app::stress {

namespace {

// Case 17: empty and tiny volumes. Division by zero when min = max, no cells in 1x1x1, degenerate
// extents. Every path must neither crash nor write NaN; an all-zero volume and a constant one
// under a transparent transfer function give exactly the background; 1x1x1 and 1x64x64 (no
// cells) give the documented result, the background, on every path (docs/optical-model.md).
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
    Volume v(shape.dims, ScalarType::kFloat32);
    for (std::size_t i = 0; i < v.voxel_count(); ++i) v.set_value(i, shape.value);
    Scene scene = volume_scene(std::move(v), shape.name, image);
    scene.background = background;
    // Transparent everywhere: whatever a path makes of the degenerate window, nothing may show.
    scene.transfer_function = TransferFunction({{0.0, {1, 1, 1, 0}}, {1.0, {1, 1, 1, 0}}});
    const Image expected(image, image, background);
    for (const std::string& method : volume_methods()) {
      std::string why;
      const std::optional<Image> out = try_render(scene, method, nlohmann::json::object(), context, why);
      if (!out) {
        Row r = report(method, shape.name, "refused", 1.0);
        r.note = why;
        rows.push_back(r);
        continue;
      }
      rows.push_back(at_most(method, shape.name, "nan_pixels", static_cast<double>(non_finite_pixels(*out)), 0.0));
      rows.push_back(at_most(method, shape.name, "max_lsb_vs_background", compare_images(*out, expected).max_abs_lsb, 0.0));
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
