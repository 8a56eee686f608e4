// bench/peers/volpack_peer.cpp — see volpack_peer.h for the conventions.
//
// How the scene maps onto VolPack (Debian's 1.0b3; read from VolPack's sources, vp_view.c,
// vp_shade.c, vp_context.c, vp_check.c, and each point checked by volpack_smoke):
//
// Matrices. VolPack's screen transform is viewport · VP_PROJECT · VP_VIEW · VP_MODEL · prematrix,
// where prematrix maps voxel index coordinates onto its unit cube, (idx − n/2) / max(n), with voxel
// i at idx = i. Its shading (vpShadeTable) uses VP_MODEL alone: it takes the viewer to be on +z in
// *world* coordinates (VP_VIEW is ignored) and solves VP_MODEL · x = (0, 0, 1, 1) for the viewer
// direction and VP_MODEL · x = (l, 1) for the light — points, not vectors, and not normalised
// afterwards. So VP_MODEL must be a pure rotation for the lighting to be right: any translation
// bends the viewer and light directions, any scale scales n·l. The adapter therefore factors
//     view_from_object · object_from_volpack = VP_VIEW · VP_MODEL
// with VP_MODEL = R (the rotation of view_from_object) and VP_VIEW = uniform scale + translation
// (no rotation, so world +z is still toward the viewer).
//
// Depth order. vpWindow(VP_PARALLEL, l, r, b, t, near, far) takes near and far as eye-space z with
// near < far, and VolPack composites from the near (smallest z) side: the viewer is on −z, the
// opposite of what its shading assumes (and of its man page). VP_PROJECT is therefore
// vpWindow(...) · vpScale(1, 1, −1): viewer on +z, looking down −z, as in OpenGL. Without the flip
// the back of the volume is drawn, lit as if it were the front.
//
// Pixel centres. VolPack samples image pixel (u, v) at viewport coordinate (u, v), not at its
// centre; the window is moved by half a pixel to compensate. Its image row 0 is the bottom row.
//
// Light. vpSetLight(VP_DIRECTION) multiplies the vector by the VP_MODEL current at the time of the
// call, and the vector points *toward* the light (n·l > 0 lights a face; the man page says the
// opposite). The adapter sets −light_dir_view while VP_MODEL is still the identity, so the light
// stays fixed in view space.
//
// Voxels. VolPack's lookup shader needs its colour index in a 2-byte field and its weight index in
// a 1-byte field (vp_check.c), and the only 2-byte field vpClassifyScalars writes is the encoded
// normal. So both paths use field 0 = normal (2 bytes, max VP_NORM_MAX = 7923, code 0 = zero
// gradient), field 1 = scalar (1 byte), padded to 4 bytes; both are shading fields (they come
// first) and the scalar is the one classification field. The colour table is indexed by the
// normal, the material weights by the scalar:
// - constant transfer-function colour c: one material; shaded: ambient c·ka, diffuse c·kd,
//   specular ks (white); unshaded: every normal's entry is 255·c;
// - otherwise one material per channel (weights r, g, b), plus a white specular material
//   (weight 1) when shaded: 3 or 4 materials, and about twice the frame time.
// Unshaded, the table is filled once by the adapter and vpShadeTable is never called.
#include "volpack_peer.h"

#include <volpack.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>

namespace hvr::peers {
namespace {

// Where VolPack puts voxel centres in its index coordinates: voxel i at idx = i + kVoxelCentre.
// Measured by volpack_smoke (the sphere's centroid under a view and the same view turned by 180°).
constexpr double kVoxelCentre = 0.0;

void check(vpResult code, const char* what) {
  if (code != VP_OK) {
    const char* message = vpGetErrorString(code);  // NULL for a code it does not know
    throw std::runtime_error(std::string("VolPack: ") + what + ": " +
                             (message != nullptr ? message : "error " + std::to_string(code)));
  }
}

class Context {
 public:
  Context() : vpc_(vpCreateContext()) {
    if (vpc_ == nullptr) throw std::runtime_error("VolPack: vpCreateContext failed");
  }
  ~Context() { vpDestroyContext(vpc_); }
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
  vpContext* get() const { return vpc_; }

 private:
  vpContext* vpc_;
};

struct Voxel {           // the layout vpClassifyScalars fills
  std::uint16_t normal;  // field 0: vpNormalIndex code, 0..VP_NORM_MAX (0 = no gradient)
  std::uint8_t scalar;   // field 1
  std::uint8_t padding;  // keeps the next voxel's normal 2-byte aligned
};
static_assert(sizeof(Voxel) == 4);

void load_matrix(vpContext* vpc, int which, const glm::dmat4& m) {
  vpMatrix4 rows;  // VolPack: rows[row][column], column vectors; GLM: m[column][row]
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) rows[r][c] = m[c][r];
  }
  check(vpCurrentMatrix(vpc, which), "vpCurrentMatrix");
  check(vpSetMatrix(vpc, rows), "vpSetMatrix");
}

double median_of(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  return n % 2 == 1 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
}

void validate(const VolpackScene& scene, int frames) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("volpack peer: " + what); };
  if (scene.voxels == nullptr) fail("no voxels");
  for (int n : {scene.nx, scene.ny, scene.nz}) {
    if (n < 2 || n > VP_MAX_VOLUME_DIM)
      fail("each dimension must be 2.." + std::to_string(VP_MAX_VOLUME_DIM));
  }
  if (scene.width < 1 || scene.height < 1) fail("image size must be positive");
  if (frames < 1) fail("frames must be >= 1");
  auto unit = [](float v) { return v >= 0.0f && v <= 1.0f; };
  for (int s = 0; s < 256; ++s) {
    if (!unit(scene.opacity[s])) fail("opacity out of [0, 1] at " + std::to_string(s));
    for (float c : scene.rgb[s]) {
      if (!unit(c)) fail("colour out of [0, 1] at " + std::to_string(s));
    }
  }
  if (!unit(scene.min_opacity) || !unit(scene.max_ray_opacity)) fail("opacity thresholds must be in [0, 1]");
  if (scene.shaded) {
    if (!unit(scene.ambient) || !unit(scene.diffuse) || !unit(scene.specular)) {
      fail("ambient, diffuse and specular must be in [0, 1]");
    }
    if (!(scene.shininess >= 0.0f)) fail("shininess must be >= 0");
    if (!(glm::length(scene.light_dir_view) > 0.0f)) fail("zero light direction");
  }
}

}  // namespace

VolpackResult render_volpack(const VolpackScene& scene, int frames) {
  validate(scene, frames);
  const int nx = scene.nx, ny = scene.ny, nz = scene.nz;
  const int nmax = std::max({nx, ny, nz});
  const int voxel_count = nx * ny * nz;

  // Split view_from_object · object_from_volpack into VP_VIEW (scale + translation) · VP_MODEL
  // (rotation). object_from_volpack: p_object = k · p_volpack + c on every axis.
  const glm::dmat4 view_from_object(scene.view_from_object);
  const glm::dmat3 linear(view_from_object);
  const glm::dvec3 translation(view_from_object[3]);
  const double scale = std::sqrt(
      (glm::dot(linear[0], linear[0]) + glm::dot(linear[1], linear[1]) + glm::dot(linear[2], linear[2])) /
      3.0);
  if (!(scale > 0.0) || view_from_object[0][3] != 0.0 || view_from_object[1][3] != 0.0 ||
      view_from_object[2][3] != 0.0 || view_from_object[3][3] != 1.0) {
    throw std::invalid_argument("volpack peer: view_from_object must be affine and non-singular");
  }
  const glm::dmat3 rotation = linear / scale;
  if (glm::determinant(rotation) < 0.0) {
    throw std::invalid_argument("volpack peer: view_from_object must not be a reflection");
  }
  const glm::dmat3 gram = glm::transpose(rotation) * rotation;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (std::abs(gram[i][j] - (i == j ? 1.0 : 0.0)) > 1e-4) {
        throw std::invalid_argument(
            "volpack peer: view_from_object must be a similarity (rotation, uniform scale, translation)");
      }
    }
  }
  const double k = static_cast<double>(nmax) / (nmax - 1);
  const glm::dvec3 c((0.5 - kVoxelCentre) / (nmax - 1));
  glm::dmat4 model(1.0);
  for (int col = 0; col < 3; ++col) model[col] = glm::dvec4(rotation[col], 0.0);
  glm::dmat4 view(scale * k);
  view[3] = glm::dvec4(linear * c + translation, 1.0);

  // Depth range of the volume in view space (VolPack does not clip, but vpWindow wants near < far).
  double zmin = 0.0, zmax = 0.0;
  for (int corner = 0; corner < 8; ++corner) {
    const glm::dvec3 p(corner & 1 ? 0.5 : -0.5, corner & 2 ? 0.5 : -0.5, corner & 4 ? 0.5 : -0.5);
    const double z = (view * model * glm::dvec4(p, 1.0)).z;
    zmin = corner == 0 ? z : std::min(zmin, z);
    zmax = corner == 0 ? z : std::max(zmax, z);
  }
  // Window in view space. VolPack samples image pixel (u, v) at viewport coordinate (u, v), not at
  // its centre (u + ½, v + ½), so the window is moved by half a pixel to put the centres where the
  // header says.
  const double half_width = 0.5 * scene.width / scene.height;
  const double pixel = 1.0 / scene.height;  // square pixels
  const double left = -half_width + 0.5 * pixel, right = half_width + 0.5 * pixel;
  const double bottom = -0.5 + 0.5 * pixel, top = 0.5 + 0.5 * pixel;

  // Tables VolPack points at (it copies none of them); declared before the context so that they
  // outlive it.
  std::vector<float> opacity_table(scene.opacity.begin(), scene.opacity.end());
  std::vector<float> colour_table, weight_table;
  std::vector<std::uint8_t> image(static_cast<std::size_t>(scene.width) * scene.height * 4, 0);

  Context context;
  vpContext* vpc = context.get();

  // Volume layout and classification. The one layout vpClassifyScalars can fill that VolPack's
  // lookup shader accepts: the colour index must be a 2-byte field, and the only 2-byte field
  // vpClassifyScalars writes is the normal, so the normal is computed even when unshaded.
  check(vpSetVolumeSize(vpc, nx, ny, nz), "vpSetVolumeSize");
  constexpr int normal_field = 0, scalar_field = 1;
  check(vpSetVoxelSize(vpc, sizeof(Voxel), 2, 2, 1), "vpSetVoxelSize");
  check(vpSetVoxelField(vpc, normal_field, sizeof(std::uint16_t), offsetof(Voxel, normal), VP_NORM_MAX),
        "vpSetVoxelField(normal)");
  check(vpSetVoxelField(vpc, scalar_field, 1, offsetof(Voxel, scalar), VP_SCALAR_MAX),
        "vpSetVoxelField(scalar)");
  check(vpSetClassifierTable(vpc, 0, scalar_field, opacity_table.data(),
                             static_cast<int>(opacity_table.size() * sizeof(float))),
        "vpSetClassifierTable");
  check(vpSetd(vpc, VP_MIN_VOXEL_OPACITY, scene.min_opacity), "vpSetd(VP_MIN_VOXEL_OPACITY)");

  VolpackResult result;
  {
    const auto t0 = std::chrono::steady_clock::now();
    // VolPack only reads the scalars; its prototype lacks the const.
    check(vpClassifyScalars(vpc, const_cast<unsigned char*>(scene.voxels), voxel_count, scalar_field,
                            VP_SKIP_FIELD, normal_field),
          "vpClassifyScalars");
    result.timings.classify_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }

  // Shading. One material when every visible scalar has the same colour; otherwise one material
  // per colour channel (weights r, g, b by scalar), plus a white specular one when shaded.
  bool constant = true;
  std::array<float, 3> first{};
  bool seen = false;
  for (int s = 0; s < 256; ++s) {
    if (scene.opacity[s] <= 0.0f) continue;
    if (!seen) {
      first = scene.rgb[s];
      seen = true;
    } else if (scene.rgb[s] != first) {
      constant = false;
      break;
    }
  }
  const int materials = constant ? 1 : scene.shaded ? 4 : 3;
  const int normals = VP_NORM_MAX + 1;
  colour_table.assign(static_cast<std::size_t>(normals) * materials * 3, 0.0f);
  if (!constant) {
    weight_table.resize(static_cast<std::size_t>(256) * materials);
    for (int s = 0; s < 256; ++s) {
      for (int m = 0; m < materials; ++m) weight_table[s * materials + m] = m < 3 ? scene.rgb[s][m] : 1.0f;
    }
  }
  check(vpSetLookupShader(vpc, 3, materials, normal_field, colour_table.data(),
                          static_cast<int>(colour_table.size() * sizeof(float)), constant ? 0 : scalar_field,
                          constant ? nullptr : weight_table.data(),
                          static_cast<int>(weight_table.size() * sizeof(float))),
        "vpSetLookupShader");
  if (!scene.shaded) {
    // The table is ours (vpShadeTable is never called): the same colour for every normal code.
    for (int n = 0; n < normals; ++n) {
      for (int m = 0; m < materials; ++m) {
        for (int ch = 0; ch < 3; ++ch) {
          colour_table[(static_cast<std::size_t>(n) * materials + m) * 3 + ch] =
              constant ? 255.0f * first[ch] : (ch == m ? 255.0f : 0.0f);
        }
      }
    }
  } else {
    const double ka = scene.ambient, kd = scene.diffuse, ks = scene.specular;
    for (int m = 0; m < materials; ++m) {
      const int material = VP_MATERIAL0 + m;
      // Colour of this material: the constant colour, or one channel; the specular material is black.
      glm::dvec3 colour = constant ? glm::dvec3(first[0], first[1], first[2])
                                   : glm::dvec3(m == 0 ? 1.0 : 0.0, m == 1 ? 1.0 : 0.0, m == 2 ? 1.0 : 0.0);
      const double spec = constant || m == 3 ? ks : 0.0;
      check(vpSetMaterial(vpc, material, VP_AMBIENT, VP_BOTH_SIDES, ka * colour.r, ka * colour.g,
                          ka * colour.b),
            "vpSetMaterial(VP_AMBIENT)");
      check(vpSetMaterial(vpc, material, VP_DIFFUSE, VP_BOTH_SIDES, kd * colour.r, kd * colour.g,
                          kd * colour.b),
            "vpSetMaterial(VP_DIFFUSE)");
      check(vpSetMaterial(vpc, material, VP_SPECULAR, VP_BOTH_SIDES, spec, spec, spec),
            "vpSetMaterial(VP_SPECULAR)");
      check(vpSetMaterial(vpc, material, VP_SHINYNESS, VP_BOTH_SIDES, scene.shininess, 0.0, 0.0),
            "vpSetMaterial(VP_SHINYNESS)");
    }
    // VP_MODEL is still the identity here, so the light stays in view (= world) space.
    const glm::dvec3 toward_light = -glm::normalize(glm::dvec3(scene.light_dir_view));
    check(vpSetLight(vpc, VP_LIGHT0, VP_DIRECTION, toward_light.x, toward_light.y, toward_light.z),
          "vpSetLight(VP_DIRECTION)");
    check(vpSetLight(vpc, VP_LIGHT0, VP_COLOR, 1.0, 1.0, 1.0), "vpSetLight(VP_COLOR)");
    check(vpEnable(vpc, VP_LIGHT0, 1), "vpEnable(VP_LIGHT0)");
    // Not VP_LIGHT_BOTH_SIDES: that would take |n·l|. With materials on VP_BOTH_SIDES, VolPack
    // already flips n toward the viewer (interior side: max(−n·l, 0)), which is hvr's two-sided rule.
    check(vpEnable(vpc, VP_LIGHT_BOTH_SIDES, 0), "vpEnable(VP_LIGHT_BOTH_SIDES)");
  }
  check(vpEnable(vpc, VP_DEPTH_CUE, 0), "vpEnable(VP_DEPTH_CUE)");

  // View.
  load_matrix(vpc, VP_MODEL, model);
  load_matrix(vpc, VP_VIEW, view);
  check(vpCurrentMatrix(vpc, VP_PROJECT), "vpCurrentMatrix");
  check(vpIdentityMatrix(vpc), "vpIdentityMatrix");
  // vpWindow takes near and far as z coordinates with near < far, which puts the viewer on the −z
  // side: VolPack composites the slices of smallest eye z first. Its shading assumes the opposite
  // (viewer on +z). Flipping eye z before the window (right-concatenated) makes both agree with
  // OpenGL: viewer on +z, near and far are distances along −z, as in glOrtho.
  check(vpWindow(vpc, VP_PARALLEL, left, right, bottom, top, -zmax - 1.0, -zmin + 1.0), "vpWindow");
  check(vpScale(vpc, 1.0, 1.0, -1.0), "vpScale");
  check(vpCurrentMatrix(vpc, VP_MODEL), "vpCurrentMatrix");

  check(vpSetImage(vpc, image.data(), scene.width, scene.height, scene.width * 4, VP_RGBA), "vpSetImage");
  check(vpSetd(vpc, VP_MAX_RAY_OPACITY, scene.max_ray_opacity), "vpSetd(VP_MAX_RAY_OPACITY)");

  auto render_frame = [&] {
    if (scene.shaded) check(vpShadeTable(vpc), "vpShadeTable");
    check(vpRenderClassifiedVolume(vpc), "vpRenderClassifiedVolume");
  };
  render_frame();  // warm-up: factors the view, allocates the intermediate image
  std::vector<double> times_ms;
  times_ms.reserve(frames);
  for (int f = 0; f < frames; ++f) {
    const auto t0 = std::chrono::steady_clock::now();
    render_frame();
    times_ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  result.timings.frame_ms = median_of(std::move(times_ms));

  // VolPack's row 0 is the bottom of the image.
  const std::size_t row_bytes = static_cast<std::size_t>(scene.width) * 4;
  result.rgba.resize(image.size());
  for (int y = 0; y < scene.height; ++y) {
    std::copy_n(image.begin() + static_cast<std::ptrdiff_t>((scene.height - 1 - y) * row_bytes), row_bytes,
                result.rgba.begin() + static_cast<std::ptrdiff_t>(y * row_bytes));
  }
  return result;
}

}  // namespace hvr::peers
