// Test helpers for the GL methods: context availability, one frame through a GL method, and
// errors split into silhouette and interior.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>

#include "gl/context.h"
#include "gl/slice3d_renderer.h"
#include "tests/support/scenes.h"

namespace hvr::test {

// A context of `kind`, or the reason there is none (the test then skips, saying so).
inline std::string context_missing(const std::string& kind) {
  try {
    gl::shared_context(gl::parse_context_kind(kind));
    return "";
  } catch (const std::exception& e) {
    return e.what();
  }
}

inline Image render_gl(const Scene& scene, const nlohmann::json& options, const std::string& kind = "auto",
                const std::string& method = "slice3d") {
  gl::register_methods();
  MethodOptions mo;
  mo.json = options;
  mo.gl = kind;
  auto r = make_renderer(method, mo);
  r->prepare(scene);
  FrameStats stats;
  return r->render(scene.view(), stats);
}

// Errors away from the silhouette: pixels whose 3x3 neighbourhood is all covered (alpha > 0) in
// the reference. Slicing cannot weight a chord's partial first and last segment as the ray caster
// does, so grazing rays at the domain's edge differ by up to one slice's opacity; HARD-CASES §2.1
// leaves silhouette pixels out of max-error gates.
struct Split {
  double rmse_lsb, interior_max_lsb;
};
inline Split split_error(const Image& a, const Image& ref) {
  double sum = 0.0, worst = 0.0;
  for (int y = 0; y < ref.height(); ++y)
    for (int x = 0; x < ref.width(); ++x) {
      bool interior = true;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = std::clamp(x + dx, 0, ref.width() - 1), yy = std::clamp(y + dy, 0, ref.height() - 1);
          interior = interior && ref.at(xx, yy).a > 0.0f;
        }
      for (int c = 0; c < 4; ++c) {
        const double d = 255.0 * std::abs(a.at(x, y)[c] - ref.at(x, y)[c]);
        sum += d * d;
        if (interior) worst = std::max(worst, d);
      }
    }
  return {std::sqrt(sum / (4.0 * ref.width() * ref.height())), worst};
}

// Marschner–Lobb sampled on a non-cubic grid spanning [-1, 1]^3 (anisotropic spacing): the
// HARD-CASES #9 bricking volume.
inline Volume marschner_lobb_grid(glm::ivec3 dims) {
  const glm::dvec3 spacing = 2.0 / glm::dvec3(dims - 1);
  Volume v(dims, ScalarType::kFloat32, spacing, glm::dvec3(-1.0));
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i)
        v.set_value(v.index(i, j, k), phantoms::marschner_lobb(glm::dvec3(-1.0) + glm::dvec3(i, j, k) * spacing));
  return v;
}

}  // namespace hvr::test
