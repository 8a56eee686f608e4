// Helpers shared by hard cases 1-9 (app/stress_cases_1_9*.cpp): the analytic references (world
// space, double precision), coverage and silhouette masks, the gate classes of HARD-CASES.md §2.2,
// and rendering with refusals turned into report rows.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "app/stress.h"

namespace hvr::app::stress::c19 {

// The method's option for its sampling distance in reference lengths (step), or nullopt for a
// method whose sampling is fixed by the grid (shearwarp: one sample per voxel slice).
std::optional<nlohmann::json> step_options(const std::string& method, double step);

// Renders, or records the refusal as a report row {method, setting, "refused"} with the reason.
std::optional<Image> render_or_refuse(std::vector<Row>& rows, const Scene& scene, const std::string& method,
                                      const nlohmann::json& options, const std::string& setting, const Context& context);

// World-space clip of a ray to the box [lo, hi]: the parametric range, or nullopt when it misses
// (or only touches) the box. A zero direction component never divides.
std::optional<std::pair<double, double>> clip_box(const Ray& ray, const glm::dvec3& lo, const glm::dvec3& hi);

// An image computed per pixel-centre ray of the scene's view (OpenMP over rows; deterministic).
Image per_ray_image(const Scene& scene, const std::function<glm::dvec4(const Ray&)>& pixel);

// Emission-absorption along a segment of `length` world units over which the normalised scalar
// is linear from s_in to s_out (the ramp scenes and the homogeneous cube), exact to ~1e-10:
// split at the transfer function's breakpoints; per piece the extinction
// sigma = -ln(1 - a) / reference has a closed-form integral, and the emission integral
// int c sigma T = [-c T] + c' int T is integrated by parts, int T by Gauss-Legendre.
// Returns associated (r, g, b, alpha) over a transparent black background.
glm::dvec4 linear_segment(const TransferFunction& tf, double reference_length, double s_in, double s_out,
                          double length);

// Pixels with alpha above `threshold` (row-major).
std::vector<char> covered(const Image& image, float threshold);
// Pixels within one pixel of a coverage edge (their 3x3 neighbourhood holds both states):
// HARD-CASES §2.1 leaves them out of max-error gates.
std::vector<char> silhouette(const std::vector<char>& coverage, int width, int height);
// The mask grown by `radius` pixels each way (a square neighbourhood).
std::vector<char> dilate(const std::vector<char>& mask, int width, int height, int radius);
// Number of marked pixels.
std::size_t count(const std::vector<char>& mask);

// HARD-CASES §2.1 on associated RGBA in LSB: RMSE over every pixel; max and the fraction of
// pixels above 4 LSB over the pixels `skip` does not mark (silhouettes).
struct MaskedError {
  double rmse_lsb = 0.0, max_lsb = 0.0, fraction_above_4 = 0.0;
  std::size_t non_finite = 0;
};
MaskedError masked_error(const Image& actual, const Image& reference, const std::vector<char>& skip);

// Gate classes (HARD-CASES §2.2).
bool meets_tight(const MaskedError& e);   // RMSE <= 1, max <= 3
bool meets_approx(const MaskedError& e);  // RMSE <= 2, max <= 8, <= 0.1% of pixels above 4 LSB
void add_tight_rows(std::vector<Row>& rows, const std::string& method, const std::string& setting,
                    const MaskedError& e);
void add_error_reports(std::vector<Row>& rows, const std::string& method, const std::string& setting,
                       const MaskedError& e);

// "0.5", "0.25", "1": a number as it appears in a stable row key (at most 4 significant digits).
std::string key_number(double v);

// Case bodies (one file each group).
std::vector<Row> case1_high_frequency_tf(const Context& context);
std::vector<Row> case2_opacity_correction(const Context& context);
std::vector<Row> case3_many_slices(const Context& context);
std::vector<Row> case4_iso_boundary(const Context& context);
std::vector<Row> case5_plateaus(const Context& context);
std::vector<Row> case6_thin_features(const Context& context);
std::vector<Row> case7_special_views(const Context& context);
std::vector<Row> case8_anisotropic(const Context& context);
std::vector<Row> case9_bricking(const Context& context);

}  // namespace hvr::app::stress::c19
