// bench/peers/volpack_smoke.cpp — checks the VolPack peer on a sphere: coverage against the disc
// it should project to, centring and orientation, shading direction, a rotated view, and the
// four-material colour path against the one-material path. Writes volpack_smoke.ppm
// (unshaded | shaded | shaded, turned 30° about y; associated colour over black).
//   g++ -std=c++20 -O2 -Wall -Wextra bench/peers/volpack_peer.cpp bench/peers/volpack_smoke.cpp
//       -lvolpack -o volpack_smoke && ./volpack_smoke [frames]
// Exit status 1 when a check fails.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>
#include <string>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "volpack_peer.h"

namespace {

using hvr::peers::VolpackResult;
using hvr::peers::VolpackScene;

constexpr int kN = 64;
constexpr int kImage = 256;
constexpr double kRadius = 0.35;

int failures = 0;

void expect(bool ok, const std::string& what) {
  std::printf("  [%s] %s\n", ok ? " ok " : "FAIL", what.c_str());
  if (!ok) ++failures;
}

// A ball of radius `radius` around `centre` (object space: voxel centres span [-0.5, 0.5]),
// 255 inside, 0 outside, a linear ramp 3 voxels wide with 127.5 at the radius.
std::vector<std::uint8_t> ball(glm::dvec3 centre, double radius) {
  std::vector<std::uint8_t> v(static_cast<std::size_t>(kN) * kN * kN);
  const double h = 1.0 / (kN - 1), half_ramp = 1.5 * h;
  for (int z = 0; z < kN; ++z) {
    for (int y = 0; y < kN; ++y) {
      for (int x = 0; x < kN; ++x) {
        const glm::dvec3 p = (glm::dvec3(x, y, z) - 0.5 * (kN - 1)) * h;
        const double r = glm::length(p - centre);
        const double t = std::clamp((radius + half_ramp - r) / (2.0 * half_ramp), 0.0, 1.0);
        v[(static_cast<std::size_t>(z) * kN + y) * kN + x] =
            static_cast<std::uint8_t>(std::lround(255.0 * t));
      }
    }
  }
  return v;
}

VolpackScene step_scene(const std::vector<std::uint8_t>& voxels, bool shaded, const glm::mat4& view) {
  VolpackScene s;
  s.voxels = voxels.data();
  s.nx = s.ny = s.nz = kN;
  for (int i = 0; i < 256; ++i) {
    s.opacity[i] = i >= 128 ? 1.0f : 0.0f;
    s.rgb[i] = {1.0f, 1.0f, 1.0f};
  }
  s.shaded = shaded;
  s.view_from_object = view;
  s.width = s.height = kImage;
  return s;
}

struct Stats {
  double coverage = 0.0;      // fraction of pixels with alpha >= 128
  double cx = 0.0, cy = 0.0;  // alpha-weighted centroid, pixels, (0, 0) = top-left corner
  double quadrant[4] = {};    // mean red in covered pixels: upper-left, upper-right, lower-left, lower-right
};

Stats stats(const VolpackResult& r) {
  Stats s;
  double weight = 0.0;
  double sum[4] = {}, count[4] = {};
  for (int y = 0; y < kImage; ++y) {
    for (int x = 0; x < kImage; ++x) {
      const std::uint8_t* p = &r.rgba[(static_cast<std::size_t>(y) * kImage + x) * 4];
      const double a = p[3];
      weight += a;
      s.cx += a * (x + 0.5);
      s.cy += a * (y + 0.5);
      if (p[3] >= 128) {
        s.coverage += 1.0;
        const int q = (y >= kImage / 2 ? 2 : 0) + (x >= kImage / 2 ? 1 : 0);
        sum[q] += p[0];
        count[q] += 1.0;
      }
    }
  }
  s.coverage /= double(kImage) * kImage;
  if (weight > 0) {
    s.cx /= weight;
    s.cy /= weight;
  }
  for (int q = 0; q < 4; ++q) s.quadrant[q] = count[q] > 0 ? sum[q] / count[q] : 0.0;
  return s;
}

void thumbnail(const VolpackResult& r, bool brightness) {
  const char* ramp = " .:-=+*#%@";
  for (int ty = 0; ty < 16; ++ty) {
    std::string line = "    |";
    for (int tx = 0; tx < 32; ++tx) {
      double sum = 0.0;
      const int y0 = ty * kImage / 16, x0 = tx * kImage / 32;
      for (int y = y0; y < y0 + kImage / 16; ++y) {
        for (int x = x0; x < x0 + kImage / 32; ++x) {
          sum += r.rgba[(static_cast<std::size_t>(y) * kImage + x) * 4 + (brightness ? 0 : 3)];
        }
      }
      const double mean = sum / ((kImage / 16) * (kImage / 32) * 255.0);
      line += ramp[std::clamp(static_cast<int>(mean * 9.999), 0, 9)];
    }
    std::puts((line + "|").c_str());
  }
}

void print_timings(const char* name, const VolpackResult& r) {
  std::printf("  %-34s classify %7.1f ms   frame %7.2f ms (median)\n", name, 1e3 * r.timings.classify_s,
              r.timings.frame_ms);
}

glm::mat4 rotate_y(float degrees) {
  return glm::rotate(glm::mat4(1.0f), glm::radians(degrees), glm::vec3(0, 1, 0));
}
glm::mat4 rotate_x(float degrees) {
  return glm::rotate(glm::mat4(1.0f), glm::radians(degrees), glm::vec3(1, 0, 0));
}

void write_ppm(const char* path, const std::vector<const VolpackResult*>& images) {
  FILE* f = std::fopen(path, "wb");
  if (f == nullptr) {
    std::perror(path);
    ++failures;
    return;
  }
  const int w = kImage * static_cast<int>(images.size());
  std::fprintf(f, "P6\n%d %d\n255\n", w, kImage);
  for (int y = 0; y < kImage; ++y) {
    for (const VolpackResult* r : images) {
      for (int x = 0; x < kImage; ++x)
        std::fwrite(&r->rgba[(static_cast<std::size_t>(y) * kImage + x) * 4], 1, 3, f);
    }
  }
  std::fclose(f);
}

}  // namespace

int main(int argc, char** argv) {
  const int frames = argc > 1 ? std::max(1, std::atoi(argv[1])) : 20;
  const double centre_px = 0.5 * kImage;
  const double expected = std::numbers::pi * kRadius * kRadius;  // the window is 1 × 1
  const auto sphere = ball(glm::dvec3(0.0), kRadius);

  std::printf("VolPack peer smoke test: %d^3 ball r = %.2f, step TF at 128, %dx%d, %d timed frames\n\n", kN,
              kRadius, kImage, kImage, frames);

  // 1. Unshaded, identity view.
  const VolpackResult unshaded =
      hvr::peers::render_volpack(step_scene(sphere, false, glm::mat4(1.0f)), frames);
  const Stats su = stats(unshaded);
  std::printf("unshaded, identity view\n");
  print_timings("unshaded", unshaded);
  std::printf("  coverage %.4f, expected disc pi*0.35^2 = %.4f (ratio %.4f)\n", su.coverage, expected,
              su.coverage / expected);
  std::printf("  centroid (%.3f, %.3f) px, image centre (%.1f, %.1f)\n", su.cx, su.cy, centre_px, centre_px);
  expect(std::abs(su.coverage / expected - 1.0) < 0.02, "coverage within 2% of the disc");
  expect(std::abs(su.cx - centre_px) < 0.25 && std::abs(su.cy - centre_px) < 0.25,
         "centred within 1/4 pixel");
  thumbnail(unshaded, false);

  // 2. Half-voxel conventions: the centroid under a view and under the same view turned by 180°.
  //    An object-space offset flips with the view, an image-space (pixel-centre) offset does not.
  {
    const Stats s0 = stats(hvr::peers::render_volpack(step_scene(sphere, false, rotate_y(0.0f)), 1));
    const Stats sy = stats(hvr::peers::render_volpack(step_scene(sphere, false, rotate_y(180.0f)), 1));
    const Stats sx = stats(hvr::peers::render_volpack(step_scene(sphere, false, rotate_x(180.0f)), 1));
    std::printf(
        "\ncentring: object-space offset x %.3f px, y %.3f px; image-space offset x %.3f px, y %.3f px\n",
        0.5 * (s0.cx - sy.cx), 0.5 * (s0.cy - sx.cy), 0.5 * (s0.cx + sy.cx) - centre_px,
        0.5 * (s0.cy + sx.cy) - centre_px);
    expect(std::abs(0.5 * (s0.cx - sy.cx)) < 0.1 && std::abs(0.5 * (s0.cy - sx.cy)) < 0.1,
           "no object-space offset (voxel centres where the header says)");
    expect(std::abs(0.5 * (s0.cx + sy.cx) - centre_px) < 0.1 &&
               std::abs(0.5 * (s0.cy + sx.cy) - centre_px) < 0.1,
           "no image-space offset (pixel centres at x + 0.5)");
  }

  // 3. Orientation: a small ball at object (+0.25, +0.25, 0) is up and to the right (row 0 = top);
  //    turned 30° about +y it moves to x = 0.25·cos 30°.
  {
    const auto blob = ball(glm::dvec3(0.25, 0.25, 0.0), 0.1);
    const Stats s = stats(hvr::peers::render_volpack(step_scene(blob, false, glm::mat4(1.0f)), 1));
    const Stats r = stats(hvr::peers::render_volpack(step_scene(blob, false, rotate_y(30.0f)), 1));
    const double want_x = centre_px + 0.25 * kImage, want_y = centre_px - 0.25 * kImage;
    const double want_rx = centre_px + 0.25 * std::cos(std::numbers::pi / 6) * kImage;
    std::printf(
        "\norientation: blob at (%.2f, %.2f) px, want (%.2f, %.2f); turned 30 deg: (%.2f, %.2f), want (%.2f, "
        "%.2f)\n",
        s.cx, s.cy, want_x, want_y, r.cx, r.cy, want_rx, want_y);
    expect(std::abs(s.cx - want_x) < 0.5 && std::abs(s.cy - want_y) < 0.5,
           "+x right, +y up, row 0 at the top");
    expect(std::abs(r.cx - want_rx) < 0.5 && std::abs(r.cy - want_y) < 0.5,
           "rotation about y moves the blob as expected");
    // Uniform scale and translation in view_from_object (zoom 1.5, shifted by (-0.1, -0.1, -3)).
    const glm::mat4 zoom = glm::translate(glm::mat4(1.0f), glm::vec3(-0.1f, -0.1f, -3.0f)) *
                           glm::scale(glm::mat4(1.0f), glm::vec3(1.5f));
    const Stats z = stats(hvr::peers::render_volpack(step_scene(blob, false, zoom), 1));
    const double want_zx = centre_px + (1.5 * 0.25 - 0.1) * kImage,
                 want_zy = centre_px - (1.5 * 0.25 - 0.1) * kImage;
    std::printf("  zoom 1.5, shift (-0.1, -0.1): blob at (%.2f, %.2f) px, want (%.2f, %.2f)\n", z.cx, z.cy,
                want_zx, want_zy);
    expect(std::abs(z.cx - want_zx) < 0.5 && std::abs(z.cy - want_zy) < 0.5, "scale and translation");
  }

  // 4. Shaded: light travelling toward +x, -y, -z (from the upper left, in front).
  VolpackScene lit = step_scene(sphere, true, glm::mat4(1.0f));
  lit.light_dir_view = glm::normalize(glm::vec3(1.0f, -1.0f, -1.0f));
  const VolpackResult shaded = hvr::peers::render_volpack(lit, frames);
  const Stats ss = stats(shaded);
  std::printf("\nshaded, identity view, light from the upper left\n");
  print_timings("shaded (1 material)", shaded);
  std::printf("  coverage %.4f; mean red by quadrant UL %.1f UR %.1f LL %.1f LR %.1f\n", ss.coverage,
              ss.quadrant[0], ss.quadrant[1], ss.quadrant[2], ss.quadrant[3]);
  expect(ss.quadrant[0] > ss.quadrant[1] + 20 && ss.quadrant[0] > ss.quadrant[2] + 20 &&
             ss.quadrant[3] < ss.quadrant[1] && ss.quadrant[3] < ss.quadrant[2],
         "upper left brightest, lower right darkest");
  expect(std::abs(ss.coverage - su.coverage) < 1e-3, "shading does not change coverage");
  thumbnail(shaded, true);

  // 5. The four-material path (a colour table that is not constant) must match the one-material
  //    path when the extra colour sits on voxels below the classification threshold. They differ
  //    where a lit colour exceeds 1 (one material clamps the sum, four clamp each term), so the
  //    exact comparison uses coefficients that cannot exceed 1 (0.2 + 0.6 + 0.2).
  {
    VolpackScene four = lit;
    four.opacity[0] = 0.001f;  // below min_opacity: dropped by classification, but not constant colour
    four.rgb[0] = {0.0f, 0.0f, 0.0f};
    const VolpackResult r = hvr::peers::render_volpack(four, frames);
    print_timings("shaded (4 materials)", r);
    auto max_diff = [](const VolpackResult& a, const VolpackResult& b) {
      int d = 0;
      for (std::size_t i = 0; i < a.rgba.size(); ++i) d = std::max(d, std::abs(a.rgba[i] - b.rgba[i]));
      return d;
    };
    VolpackScene one_dim = lit, four_dim = four;
    for (VolpackScene* s : {&one_dim, &four_dim}) {
      s->ambient = 0.2f;
      s->diffuse = 0.6f;
      s->specular = 0.2f;
    }
    const int clamped = max_diff(r, shaded);
    const int exact =
        max_diff(hvr::peers::render_volpack(four_dim, 1), hvr::peers::render_volpack(one_dim, 1));
    std::printf("  4 materials vs 1 material: max difference %d LSB (0.25/0.75/0.25), %d LSB (0.2/0.6/0.2)\n",
                clamped, exact);
    expect(exact <= 1, "four-material colour path matches the one-material path");
  }

  // 6. Shaded, turned 30° about y (light fixed in view space), and a colour ramp.
  VolpackScene turned = lit;
  turned.view_from_object = rotate_y(30.0f);
  const VolpackResult rotated = hvr::peers::render_volpack(turned, frames);
  const Stats sr = stats(rotated);
  std::printf("\nshaded, turned 30 deg about y\n");
  print_timings("shaded, 30 deg", rotated);
  std::printf("  coverage %.4f (identity view %.4f); mean red UL %.1f UR %.1f LL %.1f LR %.1f\n", sr.coverage,
              ss.coverage, sr.quadrant[0], sr.quadrant[1], sr.quadrant[2], sr.quadrant[3]);
  expect(std::abs(sr.coverage / expected - 1.0) < 0.02, "coverage within 2% of the disc when turned");
  expect(sr.quadrant[0] > sr.quadrant[3] + 20, "light stays in view space");
  thumbnail(rotated, true);
  {
    VolpackScene ramp = turned;
    for (int i = 0; i < 256; ++i)
      ramp.rgb[i] = {static_cast<float>(i) / 255.0f, 0.2f, 1.0f - static_cast<float>(i) / 255.0f};
    const VolpackResult r = hvr::peers::render_volpack(ramp, frames);
    print_timings("shaded, 30 deg, colour ramp", r);
    const std::uint8_t* p = &r.rgba[(static_cast<std::size_t>(kImage / 2) * kImage + kImage / 2) * 4];
    std::printf("  centre pixel rgba (%d, %d, %d, %d)\n", p[0], p[1], p[2], p[3]);
    expect(p[3] == 255 && p[0] > p[2], "colour ramp: the surface (s >= 128) is more red than blue");
  }

  write_ppm("volpack_smoke.ppm", {&unshaded, &shaded, &rotated});
  std::printf("\nwrote volpack_smoke.ppm (unshaded | shaded | shaded, 30 deg)\n%s\n",
              failures == 0 ? "all checks passed" : "SOME CHECKS FAILED");
  return failures == 0 ? 0 : 1;
}
