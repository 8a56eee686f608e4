// Built-in phantoms on [-1, 1]^3 (world units); each grid samples its analytic function at the
// voxel centres origin + i * spacing with origin -1 and spacing 2 / (size - 1).
#include "core/phantoms/phantoms.h"

#include <array>
#include <cmath>
#include <numbers>

#include "core/errors.h"

namespace hvr::phantoms {

double marschner_lobb(const glm::dvec3& p, double f_m, double alpha) {
  const double pi = std::numbers::pi;
  const double r = std::sqrt(p.x * p.x + p.y * p.y);
  const double rho_r = std::cos(2.0 * pi * f_m * std::cos(pi * r / 2.0));
  return (1.0 - std::sin(pi * p.z / 2.0) + alpha * (1.0 + rho_r)) / (2.0 * (1.0 + alpha));
}

namespace {

class MarschnerLobb final : public AnalyticField {
 public:
  double value(const glm::dvec3& p) const override { return marschner_lobb(p); }
  std::string_view name() const override { return "marschner-lobb"; }
};

// Distance from the centre; the 0.6 sphere is the level |p| = 0.6.
class SphereDistance final : public AnalyticField {
 public:
  double value(const glm::dvec3& p) const override { return glm::length(p); }
  std::string_view name() const override { return "sphere"; }
};

// Gaussian blob of width 0.3 at the centre, peak 1.
class GaussianBlob final : public AnalyticField {
 public:
  static constexpr double kWidth = 0.3;
  double value(const glm::dvec3& p) const override {
    return std::exp(-glm::dot(p, p) / (2.0 * kWidth * kWidth));
  }
  std::string_view name() const override { return "blob"; }
};

// Linear ramp along x, 0 at x = -1 and 1 at x = +1 (trilinear interpolation reproduces it exactly).
class LinearRamp final : public AnalyticField {
 public:
  double value(const glm::dvec3& p) const override { return 0.5 * (p.x + 1.0); }
  std::string_view name() const override { return "ramp"; }
};

// The modified 3-D Shepp–Logan head (Toft's contrasts): intensity A added inside each ellipsoid
// with semi-axes (a, b, c) centred at (x0, y0, z0), rotated by phi about z (theta = psi-free
// rows here, so the z-x-z Euler rotation reduces to one rotation about z by phi + psi).
struct Ellipsoid {
  double intensity, a, b, c, x0, y0, z0, rot_z_deg;
};
constexpr std::array<Ellipsoid, 10> kSheppLogan = {{
    {1.0, 0.6900, 0.920, 0.810, 0.00, 0.0000, 0.00, 0.0},
    {-0.8, 0.6624, 0.874, 0.780, 0.00, -0.0184, 0.00, 0.0},
    {-0.2, 0.1100, 0.310, 0.220, 0.22, 0.0000, 0.00, -18.0 + 10.0},
    {-0.2, 0.1600, 0.410, 0.280, -0.22, 0.0000, 0.00, 18.0 + 10.0},
    {0.1, 0.2100, 0.250, 0.410, 0.00, 0.3500, -0.15, 0.0},
    {0.1, 0.0460, 0.046, 0.050, 0.00, 0.1000, 0.25, 0.0},
    {0.1, 0.0460, 0.046, 0.050, 0.00, -0.1000, 0.25, 0.0},
    {0.1, 0.0460, 0.023, 0.050, -0.08, -0.6050, 0.00, 0.0},
    {0.1, 0.0230, 0.023, 0.020, 0.00, -0.6060, 0.00, 0.0},
    {0.1, 0.0230, 0.046, 0.020, 0.06, -0.6050, 0.00, 0.0},
}};

bool inside(const Ellipsoid& e, const glm::dvec3& p) {
  const double phi = e.rot_z_deg * std::numbers::pi / 180.0;
  const double dx = p.x - e.x0, dy = p.y - e.y0, dz = p.z - e.z0;
  const double u = std::cos(phi) * dx + std::sin(phi) * dy;
  const double v = -std::sin(phi) * dx + std::cos(phi) * dy;
  return (u * u) / (e.a * e.a) + (v * v) / (e.b * e.b) + (dz * dz) / (e.c * e.c) <= 1.0;
}

class SheppLogan final : public AnalyticField {
 public:
  double value(const glm::dvec3& p) const override {
    double s = 0.0;
    for (const auto& e : kSheppLogan)
      if (inside(e, p)) s += e.intensity;
    return s;
  }
  std::string_view name() const override { return "shepp-logan"; }
  // The innermost ellipsoid (highest index) that contains p, 1-based; 0 outside the head.
  static int label(const glm::dvec3& p) {
    int label = 0;
    for (std::size_t i = 0; i < kSheppLogan.size(); ++i)
      if (inside(kSheppLogan[i], p)) label = static_cast<int>(i) + 1;
    return label;
  }
};

// An atmosphere on a spherical shell: density falling off with height above the inner radius, and
// Gaussian storms placed in shell coordinates (so that it fills any shell it is given), one across
// the longitude seam (lon 180) and one near the north pole. Zero outside the shell.
class Atmosphere final : public AnalyticField {
 public:
  explicit Atmosphere(const SphericalDomain& shell) : shell_(make_spherical_mapping(shell, glm::ivec3(2))) {
    struct Spec {
      double lon_deg, lat_deg, height, sigma, amplitude;  // height in [0, 1] of the shell; sigma * outer radius
    };
    constexpr std::array<Spec, kStorms> specs = {{{180.0, 10.0, 0.5, 0.14, 0.8},
                                                  {-60.0, 35.0, 0.4, 0.12, 0.7},
                                                  {60.0, -40.0, 0.5, 0.16, 0.6},
                                                  {20.0, 78.0, 0.6, 0.12, 0.8},
                                                  {-130.0, -15.0, 0.3, 0.10, 0.7}}};
    const double deg = std::numbers::pi / 180.0;
    for (int i = 0; i < kStorms; ++i) {
      const Spec& sp = specs[i];
      const double r = shell.radius.x + sp.height * (shell.radius.y - shell.radius.x);
      const double sigma = sp.sigma * shell.radius.y;
      storms_[i] = {world_from_spherical(shell_, {sp.lon_deg * deg, sp.lat_deg * deg, r}), 0.5 / (sigma * sigma),
                    sp.amplitude};
    }
  }
  double value(const glm::dvec3& p) const override {
    const glm::dvec3 s = spherical_from_world(shell_, p);
    if (!inside_shell(shell_, s)) return 0.0;
    const double height = (s.z - shell_.lo.z) / (shell_.hi.z - shell_.lo.z);
    double v = 0.3 * std::exp(-3.0 * height);
    for (const Storm& storm : storms_) {
      const glm::dvec3 d = p - storm.centre;
      v += storm.amplitude * std::exp(-glm::dot(d, d) * storm.inv_two_sigma2);
    }
    return v;
  }
  std::string_view name() const override { return "atmosphere"; }
  // The default shell: the whole sphere between radii 0.5 and 1.
  static SphericalDomain default_shell() { return SphericalDomain{}; }

 private:
  static constexpr int kStorms = 5;
  struct Storm {
    glm::dvec3 centre;
    double inv_two_sigma2, amplitude;
  };
  SphericalMapping shell_;
  std::array<Storm, kStorms> storms_;
};

// A spherical phantom: 2 * size columns of longitude (about the same angular step as latitude on
// the full sphere), size rows of latitude and size shells of radius, each voxel the function at
// its centre. The Volume's own box is set to the shell's bounding box, Scene::domain().
Phantom make_spherical_phantom(int size, const SphericalDomain& shell, std::string_view what) {
  const glm::ivec3 dims(2 * size, size, size);
  check_spherical_grid(shell, dims, std::string(what));
  const SphericalMapping m = make_spherical_mapping(shell, dims);
  const double outer = shell.radius.y;
  Phantom ph;
  ph.volume = Volume(dims, ScalarType::kFloat32, 2.0 * outer / glm::dvec3(dims - 1), shell.center - outer, what);
  auto field = std::make_shared<Atmosphere>(shell);
  auto& data = ph.volume.values<float>();
  for (int k = 0; k < dims.z; ++k)
    for (int j = 0; j < dims.y; ++j)
      for (int i = 0; i < dims.x; ++i)
        data[ph.volume.index(i, j, k)] = static_cast<float>(field->value(world_from_index(m, glm::dvec3(i, j, k))));
  ph.field = std::move(field);
  ph.window = {0.0, 1.0};
  ph.spherical = shell;
  return ph;
}

}  // namespace

const std::vector<std::string_view>& spherical_phantom_names() {
  static const std::vector<std::string_view> names = {"atmosphere"};
  return names;
}

const std::vector<std::string_view>& phantom_names() {
  static const std::vector<std::string_view> names = {"marschner-lobb", "shepp-logan", "sphere",
                                                      "blob", "ramp"};
  return names;
}

Phantom make_phantom(std::string_view name, int size, std::string_view what,
                     const std::optional<SphericalDomain>& shell) {
  if (size < 2 || size > 1024)
    throw InputError(std::string(what) + ": size " + std::to_string(size) + " is outside [2, 1024]");
  if (name == "atmosphere") return make_spherical_phantom(size, shell.value_or(Atmosphere::default_shell()), what);
  std::shared_ptr<const AnalyticField> field;
  ValueWindow window{0.0, 1.0};
  if (name == "marschner-lobb") field = std::make_shared<MarschnerLobb>();
  else if (name == "shepp-logan") field = std::make_shared<SheppLogan>();
  else if (name == "sphere") { field = std::make_shared<SphereDistance>(); window = {0.0, std::sqrt(3.0)}; }
  else if (name == "blob") field = std::make_shared<GaussianBlob>();
  else if (name == "ramp") field = std::make_shared<LinearRamp>();
  else {
    std::string list;
    for (auto n : phantom_names()) list += (list.empty() ? "" : ", ") + std::string(n);
    for (auto n : spherical_phantom_names()) list += ", " + std::string(n);
    throw InputError(std::string(what) + ": unknown phantom \"" + std::string(name) + "\" (known: " + list + ")");
  }
  const double spacing = 2.0 / (size - 1);
  Phantom ph;
  ph.volume = Volume(glm::ivec3(size), ScalarType::kFloat32, glm::dvec3(spacing), glm::dvec3(-1.0), what);
  ph.field = field;
  ph.window = window;
  const bool labelled = name == "shepp-logan";
  if (labelled) ph.labels = Volume(glm::ivec3(size), ScalarType::kUint8, glm::dvec3(spacing), glm::dvec3(-1.0), what);
  auto& data = ph.volume.values<float>();
  for (int k = 0; k < size; ++k)
    for (int j = 0; j < size; ++j)
      for (int i = 0; i < size; ++i) {
        const glm::dvec3 p = glm::dvec3(-1.0) + glm::dvec3(i, j, k) * spacing;
        const std::size_t idx = ph.volume.index(i, j, k);
        data[idx] = static_cast<float>(field->value(p));
        if (labelled) ph.labels->values<std::uint8_t>()[idx] = static_cast<std::uint8_t>(SheppLogan::label(p));
      }
  return ph;
}

}  // namespace hvr::phantoms
