// Stencil clipping (gl/stencil_clip.h, 004 §2.1) in slice3d against the reference ray caster's
// analytic clip (a sample counts only where the clip geometry keeps it), and the reference clip's
// own rules (docs/stencil-clip.md).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include <gtest/gtest.h>

#include "core/metrics.h"
#include "gl/context.h"
#include "gl/errors.h"
#include "gl/framebuffer.h"
#include "gl/stencil_clip.h"
#include "tests/support/expect.h"
#include "tests/support/gl.h"

namespace hvr {
namespace {

using test::context_missing;
using test::render_gl;

std::filesystem::path tmp_dir() {
  const std::filesystem::path dir = std::filesystem::path(HVR_TEST_TMP) / "clip";
  std::filesystem::create_directories(dir);
  return dir;
}

// An OBJ of the mesh in the test's temporary folder (1-based indices).
std::string write_obj(const std::string& name, const TriangleMesh& mesh) {
  const std::filesystem::path path = tmp_dir() / name;
  std::ofstream out(path);
  out.precision(17);
  for (const auto& v : mesh.vertices) out << "v " << v.x << ' ' << v.y << ' ' << v.z << '\n';
  for (const auto& t : mesh.triangles) out << "f " << t.x + 1 << ' ' << t.y + 1 << ' ' << t.z + 1 << '\n';
  return path.string();
}

// A U-shaped prism: the U in the xy plane (outer square 1.4 wide, notch 0.6 wide and 0.8 deep,
// opening toward +y), extruded over z in [-0.6, 0.6]. Seen along z (the axis view), every slice's
// cross-section is the U: non-convex. The caps use only the U's 8 corners (no T-junctions).
TriangleMesh u_prism() {
  const glm::dvec2 u[8] = {{-0.7, -0.7}, {0.7, -0.7}, {0.7, 0.7}, {0.3, 0.7},
                           {0.3, -0.1},  {-0.3, -0.1}, {-0.3, 0.7}, {-0.7, 0.7}};
  TriangleMesh m;
  for (double z : {-0.6, 0.6})
    for (const auto& p : u) m.vertices.push_back({p.x, p.y, z});
  const int cap[6][3] = {{0, 1, 4}, {1, 2, 4}, {2, 3, 4}, {0, 4, 5}, {0, 5, 7}, {5, 6, 7}};
  for (const auto& t : cap) {
    m.triangles.push_back({t[0], t[2], t[1]});              // bottom, facing -z
    m.triangles.push_back({8 + t[0], 8 + t[1], 8 + t[2]});  // top, facing +z
  }
  for (int i = 0; i < 8; ++i) {
    const int j = (i + 1) % 8;
    m.triangles.push_back({i, j, 8 + j});
    m.triangles.push_back({i, 8 + j, 8 + i});
  }
  return m;
}

// A torus around the z axis (radii 0.55 and 0.25): the axis view's slices cut it into annuli,
// cross-sections with a hole.
TriangleMesh torus(int around = 48, int tube = 24) {
  const double big = 0.55, small = 0.25, pi = std::numbers::pi;
  TriangleMesh m;
  for (int i = 0; i < around; ++i)
    for (int j = 0; j < tube; ++j) {
      const double u = 2 * pi * i / around, v = 2 * pi * j / tube;
      const double rho = big + small * std::cos(v);
      m.vertices.push_back({rho * std::cos(u), rho * std::sin(u), small * std::sin(v)});
    }
  auto at = [&](int i, int j) { return (i % around) * tube + (j % tube); };
  for (int i = 0; i < around; ++i)
    for (int j = 0; j < tube; ++j) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  return m;
}

// The "clip" key of a named test case.
nlohmann::json clip_json(const std::string& shape, bool keep_inside) {
  nlohmann::json c;
  if (shape == "box") c["box"] = {{"min", {-0.53, -0.41, -0.37}}, {"max", {0.47, 0.61, 0.43}}};
  else if (shape == "sphere") c["sphere"] = {{"center", {0.1, -0.05, 0.08}}, {"radius", 0.62}};
  // Large ones, for MIP kept outside: the small ones leave most rays' maxima in place.
  else if (shape == "big box") c["box"] = {{"min", {-1.3, -1.2, -1.25}}, {"max", {0.3, 0.35, 1.2}}};
  else if (shape == "big sphere") c["sphere"] = {{"center", {-0.3, -0.2, 0.05}}, {"radius", 0.95}};
  else if (shape == "u") c["mesh"] = write_obj("u.obj", u_prism());
  else if (shape == "torus") c["mesh"] = write_obj("torus.obj", torus());
  else ADD_FAILURE() << "no clip case " << shape;
  c["keep"] = keep_inside ? "inside" : "outside";
  return c;
}

// The clip geometry as the scene parser reads it (so the tests also go through read_clip).
ClipGeometry parse_clip(const nlohmann::json& clip) {
  nlohmann::json doc = default_scene_json(4);
  doc["clip"] = clip;
  return *parse_scene(doc, "<test>", ".").clip;
}

// Marschner–Lobb on 33^3 over [-1, 1]^3, faded to 0 (transparent, and never a maximum) within
// 0.2 of the domain's faces. Slicing weights each chord's partial first and last segment as a
// whole slice where the ray caster weights it by its length (docs/slice3d.md); with the faces
// transparent that difference vanishes, and what remains between the two methods is the clip's.
Scene tapered_scene(const nlohmann::json& clip, const std::string& mode, double azimuth, double elevation,
                    int image = 64) {
  Volume v = test::marschner_lobb_grid(glm::ivec3(33));
  for (int k = 0; k < 33; ++k)
    for (int j = 0; j < 33; ++j)
      for (int i = 0; i < 33; ++i) {
        const glm::dvec3 p = glm::dvec3(-1.0) + glm::dvec3(i, j, k) * (2.0 / 32);
        const double edge = 1.0 - std::max({std::abs(p.x), std::abs(p.y), std::abs(p.z)});
        const double taper = std::clamp((edge - 0.05) / 0.15, 0.0, 1.0);
        v.set_value(v.index(i, j, k), v.value(v.index(i, j, k)) * taper);
      }
  Scene scene = test::scene_for(std::move(v), image, image);
  scene.window = ValueWindow{0.0, 1.0};
  scene.transfer_function = test::phantom_scene("marschner-lobb", 9, 8).transfer_function;
  scene.mode = mode == "mip" ? Mode::kMip : Mode::kDvr;
  scene.camera.azimuth_deg = azimuth;
  scene.camera.elevation_deg = elevation;
  if (!clip.is_null()) scene.clip = parse_clip(clip);
  return scene;
}

// Pixels whose largest channel difference exceeds `lsb`, as a fraction of all pixels.
double fraction_above(const Image& a, const Image& b, double lsb) {
  std::size_t n = 0;
  for (std::size_t i = 0; i < a.pixels().size(); ++i) {
    double d = 0.0;
    for (int c = 0; c < 4; ++c)
      d = std::max(d, 255.0 * std::abs(static_cast<double>(a.pixels()[i][c]) - b.pixels()[i][c]));
    n += d > lsb;
  }
  return static_cast<double>(n) / static_cast<double>(a.pixels().size());
}

struct ClipCase {
  const char* shape;
  bool keep_inside;
  const char* mode;
  double azimuth, elevation;
  int max_texture_size;  // 0: one brick
};

std::string describe(const ClipCase& c) {
  return std::string(c.shape) + (c.keep_inside ? " inside " : " outside ") + c.mode + " at " +
         std::to_string(static_cast<int>(c.azimuth)) + "/" + std::to_string(static_cast<int>(c.elevation)) +
         (c.max_texture_size > 0 ? " in bricks of " + std::to_string(c.max_texture_size) : "");
}

class StencilClipCases : public ::testing::TestWithParam<ClipCase> {};

TEST_P(StencilClipCases, Slice3dMatchesTheAnalyticClip) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const ClipCase c = GetParam();
  const Scene plain = tapered_scene(nullptr, c.mode, c.azimuth, c.elevation);
  const Scene clipped = tapered_scene(clip_json(c.shape, c.keep_inside), c.mode, c.azimuth, c.elevation);
  nlohmann::json options = {{"step", 0.5}, {"precision", "rgba32f"}};
  if (c.max_texture_size > 0) options["max_texture_size"] = c.max_texture_size;
  const Image reference = test::render(clipped, "raycast", {{"step", 0.5}});
  const Image slices = render_gl(clipped, options);
  const Image reference_plain = test::render(plain, "raycast", {{"step", 0.5}});
  const ImageError e = compare_images(slices, reference);
  const double above = fraction_above(slices, reference, 4.0);
  const std::string where = describe(c);
  EXPECT_EQ(slices.non_finite_count(), 0u) << where;
  // The clip must change the image, or the case tests nothing.
  EXPECT_GE(compare_images(reference, reference_plain).rmse_lsb, 5.0) << where;
  // Both take the same samples (slices on the ray caster's lattice); they differ only at samples
  // that the stencil keeps and the point test does not, or the other way round. Sources: (1) the
  // sphere is drawn as its 64-segment tessellation, whose faces lie inside the sphere by up to
  // r (1 - cos(pi / 64)) = 7.5e-4 (0.014 pixel); (2) the rasterizer snaps the mesh's vertices, and
  // the vertices the slice plane's clip distance creates along the cross-section's outline, to its
  // sub-pixel grid, moving the outline by up to ~1/256 pixel; (3) float world coordinates in the
  // stencil passes against double in the point test. Each mismatched sample changes its pixel by
  // one slice's contribution (up to ~25 LSB where Marschner–Lobb is dense; MIP: the difference of
  // two maxima). Measured (64^2, step 0.5): box and meshes RMSE <= 0.14 LSB with at most 1 pixel
  // (0.024%) over 4 LSB; the spheres RMSE <= 1.05 LSB with <= 0.78% over 4 LSB, nearly all of it
  // their tessellation (with 1024 segments the worst case measures 0.19 LSB and 0.07%). Gates:
  // about twice the measured values.
  const bool sphere = std::string(c.shape).find("sphere") != std::string::npos;
  EXPECT_LE(e.rmse_lsb, sphere ? 2.0 : 0.3) << where;
  EXPECT_LE(above, sphere ? 0.015 : 0.001) << where;
}

const ClipCase kCases[] = {
    {"box", false, "dvr", 0, 0, 0},        {"box", true, "dvr", 0, 0, 0},         {"box", false, "dvr", 30, 20, 0},
    {"box", true, "dvr", 30, 20, 0},       {"box", true, "mip", 0, 0, 0},         {"box", true, "mip", 30, 20, 0},
    {"big box", false, "mip", 30, 20, 0},  {"sphere", false, "dvr", 0, 0, 0},     {"sphere", true, "dvr", 0, 0, 0},
    {"sphere", false, "dvr", 30, 20, 0},   {"sphere", true, "dvr", 30, 20, 0},    {"sphere", true, "mip", 0, 0, 0},
    {"sphere", true, "mip", 30, 20, 0},    {"big sphere", false, "mip", 30, 20, 0}, {"u", false, "dvr", 0, 0, 0},
    {"u", true, "dvr", 30, 20, 0},         {"u", true, "mip", 0, 0, 0},           {"u", true, "mip", 30, 20, 0},
    {"torus", false, "dvr", 0, 0, 0},      {"torus", true, "dvr", 30, 20, 0},     {"torus", true, "mip", 0, 0, 0},
    {"torus", true, "mip", 30, 20, 0},
    // Bricks: 12 voxels per axis make 3 x 3 x 3 bricks, each slice's stencil marked per brick.
    {"box", false, "dvr", 30, 20, 12},     {"sphere", true, "dvr", 30, 20, 12},
    {"big sphere", false, "mip", 30, 20, 12},
    {"u", true, "dvr", 0, 0, 12},          {"torus", false, "dvr", 30, 20, 12},
};
INSTANTIATE_TEST_SUITE_P(Cases, StencilClipCases, ::testing::ValuesIn(kCases),
                         [](const ::testing::TestParamInfo<ClipCase>& param_info) {
                           std::string name = describe(param_info.param);
                           for (char& ch : name)
                             if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
                           return name;
                         });

// A clip that removes nothing draws every slice fragment that the unclipped frame draws, in the
// same order, so the image is the same to the bit: a box around the whole domain kept inside
// (every slice point inside: the stencil passes run and mark everything), and a box far away
// kept outside (no slice meets it), for DVR and MIP, one brick and several.
TEST(StencilClip, AClipThatRemovesNothingChangesNoBit) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const nlohmann::json around = {{"box", {{"min", {-1.5, -1.6, -1.7}}, {"max", {1.5, 1.6, 1.7}}}}, {"keep", "inside"}};
  const nlohmann::json away = {{"box", {{"min", {3.0, 3.0, 3.0}}, {"max", {4.0, 4.0, 4.0}}}}, {"keep", "outside"}};
  for (const char* mode : {"dvr", "mip"})
    for (int bricks : {0, 12}) {
      nlohmann::json options = {{"step", 0.5}};
      if (bricks > 0) options["max_texture_size"] = bricks;
      const Image plain = render_gl(tapered_scene(nullptr, mode, 30, 20), options);
      for (const auto& clip : {around, away})
        EXPECT_TRUE(test::bit_identical(render_gl(tapered_scene(clip, mode, 30, 20), options), plain))
            << mode << " bricks " << bricks << " " << clip.dump();
    }
}

// A clip that removes everything leaves the background, exactly, in slice3d and the ray caster.
TEST(StencilClip, AClipThatRemovesEverythingLeavesTheBackground) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const nlohmann::json around = {{"box", {{"min", {-1.5, -1.6, -1.7}}, {"max", {1.5, 1.6, 1.7}}}}, {"keep", "outside"}};
  const nlohmann::json away = {{"sphere", {{"center", {3.0, 0.0, 0.0}}, {"radius", 0.5}}}, {"keep", "inside"}};
  for (const char* mode : {"dvr", "mip"})
    for (const auto& clip : {around, away}) {
      Scene scene = tapered_scene(clip, mode, 30, 20);
      scene.background = glm::vec4(0.1f, 0.2f, 0.3f, 1.0f);
      const Image background(scene.width, scene.height, scene.background);
      EXPECT_TRUE(test::bit_identical(render_gl(scene, {{"step", 0.5}}), background)) << mode << " " << clip.dump();
      EXPECT_TRUE(test::bit_identical(test::render(scene, "raycast"), background)) << mode << " " << clip.dump();
    }
}

// A renderer that drew a clipped scene and is then prepared for one without a clip draws that
// scene exactly as a fresh renderer does: no stencil state and no clip survives prepare().
TEST(StencilClip, NothingOfTheClipSurvivesTheNextPrepare) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  gl::register_methods();
  const Scene clipped = tapered_scene(clip_json("torus", false), "dvr", 30, 20);
  const Scene plain = tapered_scene(nullptr, "dvr", 30, 20);
  MethodOptions mo;
  mo.json = {{"step", 0.5}};
  auto renderer = make_renderer("slice3d", mo);
  FrameStats stats;
  renderer->prepare(clipped);
  const Image first = renderer->render(clipped.view(), stats);
  renderer->prepare(plain);
  const Image second = renderer->render(plain.view(), stats);
  EXPECT_TRUE(test::bit_identical(second, render_gl(plain, {{"step", 0.5}})));
  EXPECT_FALSE(test::bit_identical(first, second));
  // And the clipped frame is reproducible (same build, same driver).
  renderer->prepare(clipped);
  EXPECT_TRUE(test::bit_identical(renderer->render(clipped.view(), stats), first));
}

// The eye inside the clip geometry: orthographic, a sphere around the whole domain and the eye
// (radius 10; the eye is 2 * sqrt(3) from the centre). Only the part behind each slice counts, so
// every slice point is inside: kept inside, the image is the unclipped one; kept outside, the
// background. Perspective, with a box "tunnel" from beyond the eye into the volume: the box
// crosses the near plane and holds the eye, and must match the ray caster as well as the
// unclipped perspective frame does.
TEST(StencilClip, EyeInsideTheGeometryAndGeometryAcrossTheNearPlane) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  const nlohmann::json big_in = {{"sphere", {{"center", {0.0, 0.0, 0.0}}, {"radius", 10.0}}}, {"keep", "inside"}};
  const nlohmann::json big_out = {{"sphere", {{"center", {0.0, 0.0, 0.0}}, {"radius", 10.0}}}, {"keep", "outside"}};
  const Image plain = render_gl(tapered_scene(nullptr, "dvr", 0, 0), {{"step", 0.5}});
  // Sphere tessellation: the far half's polygon lies inside the sphere by at most 10 (1 -
  // cos(pi / 64)) = 0.012, far behind the domain, so no sample is affected: exact equality.
  EXPECT_TRUE(test::bit_identical(render_gl(tapered_scene(big_in, "dvr", 0, 0), {{"step", 0.5}}), plain));
  const Scene out = tapered_scene(big_out, "dvr", 0, 0);
  EXPECT_TRUE(test::bit_identical(render_gl(out, {{"step", 0.5}}), Image(out.width, out.height, out.background)));

  const nlohmann::json tunnel = {{"box", {{"min", {-0.35, -0.3, -0.2}}, {"max", {0.3, 0.25, 20.0}}}},
                                 {"keep", "outside"}};
  Scene clipped = tapered_scene(tunnel, "dvr", 0, 0);
  Scene plain_persp = tapered_scene(nullptr, "dvr", 0, 0);
  for (Scene* s : {&clipped, &plain_persp}) s->camera.projection = Projection::kPerspective;
  const View view = clipped.view();
  ASSERT_LT(view.eye.z, 20.0);  // the eye is inside the tunnel
  ASSERT_GT(view.eye.z, 0.0);
  const ImageError e = compare_images(render_gl(clipped, {{"step", 0.5}, {"precision", "rgba32f"}}),
                                      test::render(clipped, "raycast", {{"step", 0.5}}));
  const ImageError base = compare_images(render_gl(plain_persp, {{"step", 0.5}, {"precision", "rgba32f"}}),
                                         test::render(plain_persp, "raycast", {{"step", 0.5}}));
  // Perspective slices are planes and the ray caster's samples lie on spheres around the eye, so
  // even unclipped the two differ (measured RMSE 0.025 LSB here); clipped, the samples on the
  // tunnel's walls add to that (measured 0.11 LSB). Gate: the unclipped error plus 0.2 LSB.
  EXPECT_LE(e.rmse_lsb, base.rmse_lsb + 0.2);
}

// An open mesh is refused when the scene is read, in one line naming the mesh file and what is
// wrong (core's check_closed), both from JSON and from a scene file with a relative path.
TEST(StencilClip, AnOpenMeshIsRefusedWhenTheSceneIsRead) {
  TriangleMesh open = parse_clip({{"box", {{"min", {0, 0, 0}}, {"max", {1, 1, 1}}}}}).triangles();
  open.triangles.pop_back();
  open.triangles.pop_back();  // the box's last face: four edges are used once
  const std::string path = write_obj("open.obj", open);
  const std::string from_json = test::input_error([&] { parse_clip({{"mesh", path}}); });
  EXPECT_NE(from_json.find(path + ": the edge between vertices"), std::string::npos) << from_json;
  EXPECT_NE(from_json.find("is used by 1 triangle, not 2"), std::string::npos) << from_json;
  EXPECT_EQ(from_json.find('\n'), std::string::npos) << from_json;
  const std::filesystem::path scene_file = tmp_dir() / "open-clip.json";
  std::ofstream(scene_file) << R"({"volume": {"phantom": "blob", "size": 8}, "clip": {"mesh": "open.obj"}})";
  const std::string from_file = test::input_error([&] { load_scene(scene_file); });
  EXPECT_NE(from_file.find("open.obj: the edge between vertices"), std::string::npos) << from_file;
  EXPECT_EQ(from_file.find('\n'), std::string::npos) << from_file;
}

// Methods that do not clip refuse a clip scene in one line; hybrid (which calls the ray caster's
// trace_ray) among them. The ray caster clips dvr, mip and iso, and refuses the local MIP modes.
TEST(StencilClip, MethodsThatDoNotClipRefuseClipScenes) {
  gl::register_methods();
  raycast::register_methods();
  Scene scene = tapered_scene(clip_json("box", false), "dvr", 30, 20, 16);
  for (const char* method : {"hybrid", "slice2d"}) {
    if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
    auto renderer = make_renderer(method, MethodOptions{});
    const std::string message = test::input_error([&] { renderer->prepare(scene); });
    EXPECT_EQ(message,
              "<test>: clip: method " + std::string(method) + " does not clip (raycast, slice3d and gl-iso do)");
  }
  scene.mode = Mode::kLmip;
  auto raycaster = make_renderer("raycast", MethodOptions{});
  EXPECT_EQ(test::input_error([&] { raycaster->prepare(scene); }),
            "<test>: clip: raycast clips modes dvr, mip and iso, not lmip");
  // Volumes on a spherical shell are drawn by other code paths (docs/spherical.md), which refuse a
  // clip rather than ignore it.
  const Scene shell = test::phantom_scene("atmosphere", 8, 16, {{"clip", clip_json("box", false)}});
  EXPECT_EQ(test::input_error([&] { raycaster->prepare(shell); }).rfind("<test>: clip: ", 0), 0u);
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  auto slicer = make_renderer("slice3d", MethodOptions{});
  EXPECT_EQ(test::input_error([&] { slicer->prepare(shell); }).rfind("<test>: clip: ", 0), 0u);
}

// The reference clip is per pixel and reads only const state (InsideTest), so the image does not
// depend on the thread count, in every clipped mode.
TEST(RaycastClip, ImagesDoNotDependOnTheThreadCount) {
  for (const char* mode : {"dvr", "mip", "iso"}) {
    Scene scene = tapered_scene(clip_json("torus", false), mode == std::string("iso") ? "dvr" : mode, 30, 20);
    if (mode == std::string("iso")) {
      scene.mode = Mode::kIso;
      scene.iso_value = 0.4f;
      scene.shading.enabled = true;
    }
    for (const char* method : {"raycast", "raycast-analytic"}) {
      if (method == std::string("raycast-analytic")) {
        scene = test::phantom_scene("marschner-lobb", 17, 48,
                                    {{"mode", mode}, {"clip", clip_json("torus", false)}, {"iso", {{"value", 0.4}}}});
      }
      const Image one = test::render(scene, method, {{"step", 0.5}}, 1);
      const Image two = test::render(scene, method, {{"step", 0.5}}, 2);
      EXPECT_TRUE(test::bit_identical(one, two)) << method << " " << mode;
    }
  }
}

// The iso rule under a clip (docs/stencil-clip.md), on the Gaussian blob (iso 0.5: a sphere of
// radius ~0.35) clipped by keeping what lies outside the half-space z >= z0 = 0.1, with rays
// oblique to that plane (direction (0.8, 0, -0.6)) so that all three cases occur:
// - the surface's front lies below z0 (kept): the hit is the unclipped one;
// - the front was cut away and the ray is inside the surface at z0: the hit is the clip
//   boundary (the cap), where z = z0;
// - the ray crossed the whole surface in the cut-away part: no hit.
// Rays whose crossings lie within one step of z0 are left out (there kept-ness is decided at
// the lattice samples, and the test's classification would need the lattice too).
TEST(RaycastClip, IsoRuleFindsSurfacesCapsAndNothing) {
  const auto ph = phantoms::make_phantom("blob", 33);
  const raycast::GridField field(ph.volume, ValueWindow{0.0, 1.0}, false);
  const double z0 = 0.1;
  const ClipGeometry clip = parse_clip({{"box", {{"min", {-5, -5, z0}}, {"max", {5, 5, 5}}}}});
  raycast::MarchSettings s;
  s.step = 0.5 * ph.volume.spacing().x;
  s.iso_value = 0.5f;
  s.clip = &clip;
  s.world_origin = ph.volume.origin();
  s.world_spacing = ph.volume.spacing();
  const glm::dvec3 d(0.8, 0.0, -0.6), e1(0.0, 1.0, 0.0), e2(0.6, 0.0, 0.8);  // orthonormal
  int surfaces = 0, caps = 0, misses = 0;
  for (int j = 0; j <= 40; ++j)
    for (int i = 0; i <= 40; ++i) {
      const Ray world{-3.0 * d + (-0.5 + i / 40.0) * e1 + (-0.5 + j / 40.0) * e2, d};
      const raycast::IndexRay ray = raycast::index_ray(world, ph.volume.origin(), ph.volume.spacing());
      const raycast::Span span = raycast::clip_to_box(ray, field.upper(), 0.0);
      std::uint64_t work = 0;
      const bool start = raycast::inside_iso(field.sample(ray.origin + span.t_in * ray.direction), s.iso_value);
      const auto plain = raycast::first_hit_grid(field, ray, span, s.iso_value, work, start);
      const auto clipped = raycast::first_hit_clipped(
          field, ray, span, s, start,
          [&](raycast::Span segment) { return raycast::first_hit_grid(field, ray, segment, s.iso_value, work, start); },
          work);
      const std::string where = "ray " + std::to_string(i) + ", " + std::to_string(j);
      auto z_at = [&](double t) { return world.origin.z + t * d.z; };
      const double step_z = s.step * std::abs(d.z);
      if (!plain) {
        EXPECT_FALSE(clipped) << where;
        continue;
      }
      if (std::abs(z_at(*plain) - z0) < step_z) continue;
      if (z_at(*plain) < z0) {
        ++surfaces;
        ASSERT_TRUE(clipped) << where;
        EXPECT_NEAR(*clipped, *plain, 1e-9) << where;
        continue;
      }
      // Where the ray leaves the surface again.
      const auto back =
          raycast::first_hit_grid(field, ray, raycast::Span{*plain + 1e-9, span.t_out}, s.iso_value, work, !start);
      ASSERT_TRUE(back) << where;
      if (std::abs(z_at(*back) - z0) < step_z) continue;
      if (z_at(*back) < z0) {
        ++caps;
        ASSERT_TRUE(clipped) << where;
        EXPECT_NEAR(*clipped, (z0 - world.origin.z) / d.z, 1e-12) << where;
      } else {
        ++misses;
        EXPECT_FALSE(clipped) << where;
      }
    }
  // Each kind must occur, or the test proves less than it says.
  // Measured: 205 surfaces, 309 caps, 37 misses.
  EXPECT_GE(surfaces, 20);
  EXPECT_GE(caps, 20);
  EXPECT_GE(misses, 20);
}

// mark() leaves the state a caller set as it was (gl-iso interleaves it with its own passes).
TEST(StencilClip, MarkRestoresTheStateItChanges) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  auto context = gl::shared_context(gl::ContextKind::kAuto);
  context->make_current();
  gl::OffscreenTarget target(32, 32, gl::Precision::kRgba8);
  target.bind();
  glUseProgram(0);  // a program deleted by an earlier renderer may still be current
  gl::StencilClip clip;
  clip.prepare(parse_clip(clip_json("torus", true)));
  EXPECT_EQ(clip.triangle_count(), 48u * 24u * 2u);
  // A caller's state, none of it GL's default.
  glEnable(GL_DEPTH_TEST);
  glDepthMask(GL_TRUE);
  glColorMask(GL_TRUE, GL_FALSE, GL_TRUE, GL_FALSE);
  glEnable(GL_STENCIL_TEST);
  glStencilFunc(GL_LEQUAL, 3, 0x0f);
  glStencilOp(GL_REPLACE, GL_INCR, GL_DECR);
  glStencilMask(0x3f);
  glCullFace(GL_FRONT_AND_BACK);
  glEnable(GL_SCISSOR_TEST);
  glScissor(1, 2, 3, 4);
  auto snapshot = [] {
    std::vector<GLint> v;
    for (GLenum cap :
         {GL_DEPTH_TEST, GL_STENCIL_TEST, GL_CULL_FACE, GL_SCISSOR_TEST, GL_DEPTH_CLAMP, GL_CLIP_DISTANCE0})
      v.push_back(glIsEnabled(cap));
    for (GLenum e : {GL_DEPTH_WRITEMASK, GL_STENCIL_FUNC, GL_STENCIL_REF, GL_STENCIL_VALUE_MASK, GL_STENCIL_FAIL,
                     GL_STENCIL_PASS_DEPTH_FAIL, GL_STENCIL_PASS_DEPTH_PASS, GL_STENCIL_WRITEMASK, GL_CULL_FACE_MODE,
                     GL_CURRENT_PROGRAM, GL_VERTEX_ARRAY_BINDING, GL_ARRAY_BUFFER_BINDING}) {
      GLint x = 0;
      glGetIntegerv(e, &x);
      v.push_back(x);
    }
    GLint four[4];
    for (GLenum e : {GL_COLOR_WRITEMASK, GL_SCISSOR_BOX, GL_VIEWPORT}) {
      glGetIntegerv(e, four);
      v.insert(v.end(), four, four + 4);
    }
    return v;
  };
  const std::vector<GLint> before = snapshot();
  clip.begin_frame(glm::mat4(1.0f));
  clip.mark(glm::dvec4(0.0, 0.0, -1.0, 0.0));
  clip.mark(glm::dvec4(0.0, 0.0, -1.0, 0.1), glm::ivec4(4, 4, 10, 10));
  EXPECT_EQ(snapshot(), before);
  gl::check("stencil clip state test");
  // The context is shared with the other tests: back to GL's defaults.
  glDisable(GL_DEPTH_TEST);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  clip.end();
  glCullFace(GL_BACK);
  glDisable(GL_SCISSOR_TEST);
}

// What mark() writes, read back from the stencil buffer: a sphere (radius 0.5, 64 segments) in a
// frame whose clip space is world space (x, y over the 64^2 viewport, "behind" = larger z).
// Planes z = 0 and z = 0.3 give discs of radius 0.5 and 0.4; z = 0.7 misses the sphere (nothing
// set, and what the last mark set is cleared); a mark restricted to a region leaves the rest; the
// other seven bits keep what they held.
TEST(StencilClip, MarkWritesTheCrossSectionIntoItsBit) {
  if (auto why = context_missing("auto"); !why.empty()) GTEST_SKIP() << why;
  auto context = gl::shared_context(gl::ContextKind::kAuto);
  context->make_current();
  constexpr int n = 64;
  gl::OffscreenTarget target(n, n, gl::Precision::kRgba8);
  target.bind();
  glStencilMask(0xff);
  const GLint others = 0x15;
  glClearBufferiv(GL_STENCIL, 0, &others);
  gl::StencilClip clip;
  clip.prepare(parse_clip({{"sphere", {{"center", {0, 0, 0}}, {"radius", 0.5}}}}));
  clip.begin_frame(glm::mat4(1.0f));
  auto read = [&] {
    std::vector<std::uint8_t> s(n * n);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, n, n, GL_STENCIL_INDEX, GL_UNSIGNED_BYTE, s.data());
    return s;
  };
  // Pixel centres farther than 1.5 pixels (0.047) from the circle must match; the tessellation
  // moves it inward by 0.5 (1 - cos(pi / 64)) = 6e-4 only.
  auto expect_disc = [&](const std::vector<std::uint8_t>& s, double radius, int x_begin, int x_end,
                         const std::string& what) {
    int checked = 0;
    for (int y = 0; y < n; ++y)
      for (int x = x_begin; x < x_end; ++x) {
        const double px = -1.0 + (x + 0.5) * 2.0 / n, py = -1.0 + (y + 0.5) * 2.0 / n;
        const double r = std::hypot(px, py);
        EXPECT_EQ(s[std::size_t(y) * n + x] & 0x7f, others) << what;
        if (std::abs(r - radius) < 1.5 * 2.0 / n) continue;
        ++checked;
        EXPECT_EQ((s[std::size_t(y) * n + x] & 0x80) != 0, r < radius) << what << " at " << x << ", " << y;
      }
    EXPECT_GT(checked, (x_end - x_begin) * n / 2) << what;
  };
  clip.mark(glm::dvec4(0.0, 0.0, 1.0, 0.0));
  expect_disc(read(), 0.5, 0, n, "z = 0");
  clip.mark(glm::dvec4(0.0, 0.0, 1.0, -0.3));
  expect_disc(read(), 0.4, 0, n, "z = 0.3");
  EXPECT_FALSE(clip.crosses(glm::dvec4(0.0, 0.0, 1.0, -0.7)));
  clip.mark(glm::dvec4(0.0, 0.0, 1.0, -0.7));
  expect_disc(read(), 0.0, 0, n, "z = 0.7");
  clip.mark(glm::dvec4(0.0, 0.0, 1.0, -0.3));
  clip.mark(glm::dvec4(0.0, 0.0, 1.0, 0.0), glm::ivec4(0, 0, n / 2, n));  // left half only
  const auto halves = read();
  expect_disc(halves, 0.5, 0, n / 2, "z = 0, left half");
  expect_disc(halves, 0.4, n / 2, n, "z = 0.3 left in the right half");
  glStencilMask(~0u);
  gl::check("stencil clip readback test");
}

}  // namespace
}  // namespace hvr
