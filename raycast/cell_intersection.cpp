// Ray / trilinear-cell iso-surface intersection (cell-local coordinates, double precision).
#include "raycast/cell_intersection.h"

#include <algorithm>
#include <cmath>

namespace hvr::raycast {

Cubic ray_cubic(const CellCorners& v, const glm::dvec3& o, const glm::dvec3& d) {
  // s(x, y, z) = a0 + a1 x + a2 y + a3 z + a4 xy + a5 xz + a6 yz + a7 xyz
  const double a0 = v[0];
  const double a1 = v[1] - v[0];
  const double a2 = v[2] - v[0];
  const double a3 = v[4] - v[0];
  const double a4 = v[3] - v[1] - v[2] + v[0];
  const double a5 = v[5] - v[1] - v[4] + v[0];
  const double a6 = v[6] - v[2] - v[4] + v[0];
  const double a7 = v[7] - v[3] - v[5] - v[6] + v[1] + v[2] + v[4] - v[0];
  Cubic c;
  c.c0 = a0 + a1 * o.x + a2 * o.y + a3 * o.z + a4 * o.x * o.y + a5 * o.x * o.z + a6 * o.y * o.z +
         a7 * o.x * o.y * o.z;
  c.c1 = a1 * d.x + a2 * d.y + a3 * d.z + a4 * (o.x * d.y + o.y * d.x) + a5 * (o.x * d.z + o.z * d.x) +
         a6 * (o.y * d.z + o.z * d.y) + a7 * (o.x * o.y * d.z + o.x * o.z * d.y + o.y * o.z * d.x);
  c.c2 = a4 * d.x * d.y + a5 * d.x * d.z + a6 * d.y * d.z +
         a7 * (o.x * d.y * d.z + o.y * d.x * d.z + o.z * d.x * d.y);
  c.c3 = a7 * d.x * d.y * d.z;
  return c;
}

namespace {

// Real roots of a t^2 + b t + c in (lo, hi), ascending; stable in both the quadratic and the
// nearly linear case (no cancellation in the -b +- sqrt(disc) step).
int quadratic_roots(double a, double b, double c, double lo, double hi, double out[2]) {
  int n = 0;
  auto keep = [&](double t) {
    if (t > lo && t < hi && std::isfinite(t)) out[n++] = t;
  };
  const double scale = std::max({std::abs(a), std::abs(b), std::abs(c)});
  if (scale == 0.0) return 0;
  if (std::abs(a) <= 1e-14 * scale) {
    if (b != 0.0) keep(-c / b);
    return n;
  }
  const double disc = b * b - 4.0 * a * c;
  if (disc < 0.0) return 0;
  const double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
  double r1 = q / a;
  double r2 = q != 0.0 ? c / q : r1;
  if (r1 > r2) std::swap(r1, r2);
  keep(r1);
  if (r2 != r1) keep(r2);
  return n;
}

}  // namespace

std::optional<double> first_state_change(const Cubic& f, double tau_end, bool start_inside) {
  if (!(tau_end >= 0.0)) return std::nullopt;
  double splits[4];
  int n = 0;
  splits[n++] = 0.0;
  double roots[2];
  const int r = quadratic_roots(3.0 * f.c3, 2.0 * f.c2, f.c1, 0.0, tau_end, roots);
  for (int i = 0; i < r; ++i) splits[n++] = roots[i];
  splits[n++] = tau_end;
  auto inside = [&](double t) { return f(t) >= 0.0; };
  for (int i = 0; i + 1 < n; ++i) {
    double a = splits[i], b = splits[i + 1];
    if (inside(a) != start_inside) return a;  // (only at a split: the state changed at an extremum)
    if (inside(b) == start_inside) continue;
    // f is monotone on [a, b]: the state changes exactly once. Bisect to adjacent doubles.
    for (int it = 0; it < 200 && b - a > 0.0; ++it) {
      const double m = 0.5 * (a + b);
      if (m <= a || m >= b) break;
      if (inside(m) == start_inside) a = m; else b = m;
    }
    return b;
  }
  return std::nullopt;
}

double cubic_maximum(const Cubic& f, double tau_end) {
  double m = std::max(f(0.0), f(tau_end));
  double roots[2];
  const int r = quadratic_roots(3.0 * f.c3, 2.0 * f.c2, f.c1, 0.0, tau_end, roots);
  for (int i = 0; i < r; ++i) m = std::max(m, f(roots[i]));
  return m;
}

}  // namespace hvr::raycast
