// Exact first crossing of a ray with the iso-level of the trilinear interpolant inside one cell.
// Cell-local coordinates u in [0, 1]^3; along the ray u(tau) = origin + tau * direction the
// interpolant is a cubic in tau (derivation: docs/raycast.md).
#pragma once

#include <array>
#include <optional>

#include <glm/glm.hpp>

namespace hvr::raycast {

// Corner values v[i + 2j + 4k] at corner (i, j, k).
using CellCorners = std::array<double, 8>;

struct Cubic {
  double c3 = 0, c2 = 0, c1 = 0, c0 = 0;
  double operator()(double t) const { return ((c3 * t + c2) * t + c1) * t + c0; }
};

// The cubic s(tau) of the trilinear interpolant along u(tau) = origin + tau * direction.
Cubic ray_cubic(const CellCorners& v, const glm::dvec3& origin, const glm::dvec3& direction);

// Inside-ness convention used everywhere: a point is inside the iso-surface when s >= iso.
inline bool inside_iso(double s, double iso) { return s >= iso; }

// The first tau in [0, tau_end] where inside_iso(f(tau) + iso, iso) differs from `start_inside`,
// i.e. where f = s - iso changes that state. Splits the interval at the roots of f' so each piece
// is monotone, then bisects the state change to full double precision. Returns nothing when the
// state holds over the whole interval.
std::optional<double> first_state_change(const Cubic& f, double tau_end, bool start_inside);

// The largest value of f on [0, tau_end]: at an end or at a root of f' (exact for the cubic).
double cubic_maximum(const Cubic& f, double tau_end);

}  // namespace hvr::raycast
