// Ray / trilinear-cell intersection against dense sampling (HARD-CASES #13).
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "raycast/cell_intersection.h"

namespace hvr::raycast {
namespace {

// Trilinear interpolation evaluated directly (long double), independent of ray_cubic.
long double trilinear(const CellCorners& v, long double x, long double y, long double z) {
  long double s = 0;
  for (int n = 0; n < 8; ++n) {
    const long double wx = (n & 1) ? x : 1 - x, wy = (n & 2) ? y : 1 - y, wz = (n & 4) ? z : 1 - z;
    s += wx * wy * wz * v[n];
  }
  return s;
}

TEST(CellIntersection, CubicEqualsTrilinearAlongTheRay) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0), p(0.0, 1.0);
  for (int n = 0; n < 1000; ++n) {
    CellCorners v;
    for (double& c : v) c = u(rng);
    const glm::dvec3 o(p(rng), p(rng), p(rng)), d(u(rng), u(rng), u(rng));
    const Cubic f = ray_cubic(v, o, d);
    for (double t : {0.0, 0.3, 0.7, 1.0}) {
      const glm::dvec3 q = o + t * d;
      EXPECT_NEAR(f(t), static_cast<double>(trilinear(v, q.x, q.y, q.z)), 1e-12);
    }
  }
}

// Random cells and rays: the first state change found must be the first one dense sampling
// finds (to within its 1/4096 bracket), or, when it is earlier, a genuine zero of f that the
// samples stepped over (a narrow feature). No first root is missed.
TEST(CellIntersection, NeverMissesTheFirstRootOfRandomCells) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0), p(0.0, 1.0);
  constexpr int kSamples = 4096;
  int hits = 0;
  for (int n = 0; n < 20000; ++n) {
    CellCorners v;
    for (double& c : v) c = u(rng);
    const glm::dvec3 o(p(rng), p(rng), p(rng));
    glm::dvec3 d(u(rng), u(rng), u(rng));
    d = glm::normalize(d);
    const double tau_end = 1.0;
    const Cubic f = ray_cubic(v, o, d);
    const bool start = f(0.0) >= 0.0;
    double reference = -1.0;
    for (int i = 1; i <= kSamples; ++i) {
      const double t = tau_end * i / kSamples;
      if ((f(t) >= 0.0) != start) { reference = t; break; }
    }
    const auto got = first_state_change(f, tau_end, start);
    if (reference >= 0.0) {
      ASSERT_TRUE(got.has_value()) << "missed a root near " << reference << " in cell " << n;
      ++hits;
      if (*got < reference - tau_end / kSamples) {
        EXPECT_LE(std::abs(f(*got)), 1e-9) << "cell " << n;
      } else {
        EXPECT_LE(*got, reference + 1e-12) << "cell " << n;
      }
    }
    if (got) {
      EXPECT_NE((f(*got) >= 0.0), start) << "cell " << n;
    }
  }
  EXPECT_GT(hits, 2000);
}

// Constructed traps: a zero leading coefficient (axis-aligned ray: linear), a double root
// (tangent touch), a root exactly at the cell face, a corner equal to the iso-value.
TEST(CellIntersection, HandlesConstructedTraps) {
  // Linear along x: f = x - 0.25.
  {
    const CellCorners v = {-0.25, 0.75, -0.25, 0.75, -0.25, 0.75, -0.25, 0.75};
    const Cubic f = ray_cubic(v, {0.0, 0.5, 0.5}, {1.0, 0.0, 0.0});
    EXPECT_EQ(f.c3, 0.0);
    EXPECT_NEAR(first_state_change(f, 1.0, false).value(), 0.25, 1e-15);
  }
  // Tangent: f(t) = -(t - 0.5)^2 + 1e-8 touches zero from below around 0.5: two roots 1e-4 apart.
  {
    Cubic f{0.0, -1.0, 1.0, -0.25 + 1e-8};
    const auto t = first_state_change(f, 1.0, false);
    ASSERT_TRUE(t.has_value());
    EXPECT_NEAR(*t, 0.5 - 1e-4, 1e-9);
  }
  // Root exactly at the far face: f = t - 1 on [0, 1] reaches 0 at the end (inside includes =).
  {
    Cubic f{0.0, 0.0, 1.0, -1.0};
    EXPECT_DOUBLE_EQ(first_state_change(f, 1.0, false).value(), 1.0);
  }
  // Corner equal to iso at the start: inside from the first point; the change is where f < 0.
  {
    Cubic f{0.0, 0.0, -1.0, 0.0};
    EXPECT_FALSE(first_state_change(f, 0.0, true).has_value());
    const auto t = first_state_change(f, 1.0, true);
    ASSERT_TRUE(t.has_value());
    EXPECT_LE(*t, 1e-15);  // bisection converges onto the start
  }
  // Flat: f == 0 everywhere stays inside; f == -1 never enters.
  EXPECT_FALSE(first_state_change(Cubic{0, 0, 0, 0}, 1.0, true).has_value());
  EXPECT_FALSE(first_state_change(Cubic{0, 0, 0, -1}, 1.0, false).has_value());
}

}  // namespace
}  // namespace hvr::raycast

namespace hvr::raycast {
namespace {

// The exact cubic maximum is never below dense sampling and never above the true maximum by more
// than rounding.
TEST(CellIntersection, CubicMaximumMatchesDenseSampling) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 0; n < 20000; ++n) {
    const Cubic f{u(rng), u(rng), u(rng), u(rng)};
    const double end = 0.5 + 0.5 * (u(rng) + 1.0);
    double sampled = -1e300;
    for (int i = 0; i <= 4096; ++i) sampled = std::max(sampled, f(end * i / 4096.0));
    const double exact = cubic_maximum(f, end);
    EXPECT_GE(exact, sampled - 1e-12) << n;
    EXPECT_LE(exact, sampled + 1e-5) << n;  // dense sampling misses the peak by O(h^2)
  }
}

}  // namespace
}  // namespace hvr::raycast
