// Scene files: defaults, overrides, and one clear message naming the key for each bad input.
#include <filesystem>
#include <fstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/json_reader.h"
#include "core/scene.h"
#include "tests/support/expect.h"
#include "tests/support/scenes.h"

namespace hvr {
namespace {

using ::testing::HasSubstr;

std::string error_of(const std::string& text) {
  try {
    parse_scene(nlohmann::json::parse(text), "scene.json", ".");
  } catch (const InputError& e) {
    return e.what();
  }
  return "<accepted>";
}

TEST(Scene, DefaultsForAMinimalScene) {
  const Scene s = parse_scene(nlohmann::json::parse(R"({"volume": {"phantom": "blob", "size": 9}})"), "scene.json", ".");
  EXPECT_EQ(s.mode, Mode::kDvr);
  EXPECT_FALSE(s.shading.enabled);
  EXPECT_EQ(s.width, 256);
  EXPECT_EQ(s.camera.projection, Projection::kOrthographic);
  EXPECT_EQ(s.method_name, "raycast");
  EXPECT_DOUBLE_EQ(s.reference_length, 0.25);  // smallest spacing of the 9^3 phantom on [-1, 1]
  EXPECT_TRUE(s.analytic != nullptr);
}

TEST(Scene, RejectsEachBadInputNamingTheKey) {
  EXPECT_THAT(error_of(R"({})"), HasSubstr("scene.json: volume: required"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "camrea": {}})"),
              HasSubstr("scene.json: unknown key \"camrea\" (did you mean \"camera\"?)"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "camera": {"azimut": 3}})"),
              HasSubstr("scene.json: camera: unknown key \"azimut\" (did you mean \"azimuth\"?)"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "camera": {"zoom": "big"}})"),
              HasSubstr("scene.json: camera.zoom: expected a number, found string"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "camera": {"elevation": 120}})"),
              HasSubstr("scene.json: camera.elevation: 120 is outside [-90, 90]"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "image": {"width": 0}})"),
              HasSubstr("scene.json: image.width: 0 is outside [1, 16384]"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "image": {"width": 12.5}})"),
              HasSubstr("scene.json: image.width: expected an integer"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "mode": "volume"})"),
              HasSubstr("scene.json: mode: \"volume\" is not one of \"dvr\", \"mip\", \"iso\""));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob", "file": "x.nrrd"}})"),
              HasSubstr("scene.json: volume: give exactly one of"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob", "size": 1}})"),
              HasSubstr("scene.json: volume.size: 1 is outside [2, 1024]"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "transfer_function": {"points": [[0, 0, 0, 0, 0], [0.5, 1, 1, 1, 1.2]]}})"),
              HasSubstr("scene.json: transfer_function.points[1]: a 1.2 is outside [0, 1]"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "transfer_function": {"points": [[0, 0, 0]]}})"),
              HasSubstr("scene.json: transfer_function.points[0]: expected [s, r, g, b, a]"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "iso": {"value": 1.5}})"),
              HasSubstr("scene.json: iso.value: 1.5 is outside [0, 1]"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "shading": {"model": "gouraud"}})"),
              HasSubstr("scene.json: shading.model: \"gouraud\" is not one of \"phong\""));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "shading": {"light_direction": [0, 0, 0]}})"),
              HasSubstr("scene.json: shading.light_direction: must not be the zero vector"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "image": {"background": [1, 0, 0, 0.5]}})"),
              HasSubstr("scene.json: image.background: is associated RGBA"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "camera": {"target": [0, 0, 0]}})"),
              HasSubstr("scene.json: camera.target: needs camera.eye as well"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "method": 3})"),
              HasSubstr("scene.json: method: expected an object, found number"));
  EXPECT_THAT(error_of(R"({"volume": {"file": "does-not-exist.nrrd"}})"), HasSubstr("does-not-exist.nrrd"));
}

// A scene holds a mesh instead of a volume: the view frames the mesh, the reference length is the
// cube side of six mean cells, and each kind of method refuses the other kind of scene.
TEST(Scene, MeshScenesFrameTheMeshAndNameTheirErrors) {
  const Scene s = parse_scene(
      nlohmann::json::parse(R"({"mesh": {"phantom": "structured", "size": 5, "split": 6, "field": "linear"}})"),
      "scene.json", ".");
  ASSERT_TRUE(s.mesh != nullptr);
  EXPECT_TRUE(s.volume == nullptr);
  EXPECT_EQ(s.mesh->tets.size(), 6u * 4 * 4 * 4);
  // Six tetrahedra per cube of side 0.5: the reference length is the grid spacing, to rounding.
  EXPECT_NEAR(s.reference_length, 0.5, 1e-12);
  EXPECT_DOUBLE_EQ(s.window.lo, -6.0);  // the linear field's nominal range
  EXPECT_DOUBLE_EQ(s.window.hi, 6.0);
  glm::dvec3 lo, hi;
  s.domain(lo, hi);
  EXPECT_EQ(lo, glm::dvec3(-1.0));
  EXPECT_EQ(hi, glm::dvec3(1.0));
  EXPECT_THROW(require_input(s, "raycast", false), InputError);
  EXPECT_NO_THROW(require_input(s, "tet-raycast", true));
  try {
    require_input(s, "raycast", false);
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("scene.json: method raycast renders volumes, and the scene has a mesh"));
  }
  const Scene v = parse_scene(nlohmann::json::parse(R"({"volume": {"phantom": "blob", "size": 9}})"), "scene.json", ".");
  EXPECT_THROW(require_input(v, "tet-slice", true), InputError);

  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "mesh": {"phantom": "structured"}})"),
              HasSubstr("scene.json: give one of volume and mesh, not both"));
  EXPECT_THAT(error_of(R"({"mesh": {"phantom": "structured", "file": "a.vtk"}})"),
              HasSubstr("scene.json: mesh: give exactly one of"));
  EXPECT_THAT(error_of(R"({"mesh": {"phantom": "structured", "split": 4}})"),
              HasSubstr("scene.json: mesh.split: 4 is outside [5, 6]"));
  EXPECT_THAT(error_of(R"({"mesh": {"phantom": "structured", "sise": 4}})"),
              HasSubstr("scene.json: mesh: unknown key \"sise\""));
  EXPECT_THAT(error_of(R"({"mesh": {"phantom": "cube"}})"), HasSubstr("scene.json: mesh.phantom"));
  EXPECT_THAT(error_of(R"({"mesh": {"file": "does-not-exist.vtk"}})"), HasSubstr("does-not-exist.vtk"));
}

TEST(Scene, LocalMipClipAndSphericalKeys) {
  const Scene lmip = parse_scene(
      nlohmann::json::parse(R"({"volume": {"phantom": "blob", "size": 9}, "mode": "lmip", "lmip": {"threshold": 0.3}})"),
      "scene.json", ".");
  EXPECT_EQ(lmip.mode, Mode::kLmip);
  EXPECT_FLOAT_EQ(lmip.lmip.threshold, 0.3f);
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "lmip": {"treshold": 0.3}})"),
              HasSubstr("scene.json: lmip: unknown key \"treshold\" (did you mean \"threshold\"?)"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "dmip": {"back": 1.5}})"),
              HasSubstr("scene.json: dmip.back: 1.5 is outside [0, 1]"));

  const Scene box = parse_scene(nlohmann::json::parse(R"({"volume": {"phantom": "blob", "size": 9},
      "clip": {"box": {"min": [-0.5, -0.5, -0.5], "max": [0.5, 0.5, 0.5]}, "keep": "inside"}})"),
                                "scene.json", ".");
  ASSERT_TRUE(box.clip.has_value());
  EXPECT_EQ(box.clip->shape, ClipGeometry::Shape::kBox);
  EXPECT_TRUE(box.clip->keeps({0.0, 0.0, 0.0}));
  EXPECT_FALSE(box.clip->keeps({0.9, 0.0, 0.0}));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "clip": {"keep": "inside"}})"),
              HasSubstr("scene.json: clip: give exactly one of \"box\", \"sphere\" and \"mesh\""));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "clip": {"box": {"min": [0, 0, 0], "max": [1, 0, 1]}}})"),
              HasSubstr("scene.json: clip.box.max: must exceed min on every axis"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "clip": {"sphere": {"center": [0, 0, 0]}}})"),
              HasSubstr("scene.json: clip.sphere.radius: required"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "clip": {"sphere": {"radius": 1, "segments": 33}}})"),
              HasSubstr("scene.json: clip.sphere.segments: must be even"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob"}, "clip": {"mesh": "no-such.obj"}})"), HasSubstr("no-such.obj"));

  const Scene shell = parse_scene(nlohmann::json::parse(R"({"volume": {"phantom": "blob", "size": 9,
      "spherical": {"latitude": [-60, 60], "radius": [1, 2], "center": [0, 0, 1]}}})"),
                                  "scene.json", ".");
  ASSERT_TRUE(shell.spherical.has_value());
  glm::dvec3 lo, hi;
  shell.domain(lo, hi);  // the shell's bounding box, not the grid's
  EXPECT_EQ(lo, glm::dvec3(-2.0, -2.0, -1.0));
  EXPECT_EQ(hi, glm::dvec3(2.0, 2.0, 3.0));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob", "spherical": {"radius": [2, 1]}}})"),
              HasSubstr("scene.json: volume.spherical.radius: needs inner < outer"));
  EXPECT_THAT(error_of(R"({"volume": {"phantom": "blob", "spherical": {"latitude": [-100, 0]}}})"),
              HasSubstr("scene.json: volume.spherical.latitude: element 0 = -100 is outside [-90, 90]"));

  // A method that lacks a feature refuses the scene naming the key, never ignores it.
  EXPECT_THAT(test::input_error([&] { require_support(lmip, "slice3d", {}); }),
              HasSubstr("scene.json: mode: method slice3d does not render lmip"));
  EXPECT_THAT(test::input_error([&] { require_support(box, "hybrid", {.local_mip = true}); }),
              HasSubstr("scene.json: clip: method hybrid does not clip"));
  EXPECT_THAT(test::input_error([&] { require_support(shell, "sweep", {.clip = true}); }),
              HasSubstr("scene.json: volume.spherical: method sweep does not render spherical domains"));
  EXPECT_NO_THROW(require_support(box, "raycast", {.clip = true}));
}

TEST(Scene, MethodOptionsAreValidatedByTheMethod) {
  raycast::register_methods();
  MethodOptions o;
  o.file = "scene.json";
  o.json = nlohmann::json::parse(R"({"stpe": 0.5})");
  try {
    make_renderer("raycast", o);
    FAIL() << "accepted a misspelled option";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("scene.json: method: unknown key \"stpe\" (did you mean \"step\"?)"));
  }
  o.json = nlohmann::json::parse(R"({"step": -1})");
  EXPECT_THROW(make_renderer("raycast", o), InputError);
  o.json = nlohmann::json::object();
  try {
    make_renderer("slise3d", o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("scene.json: method.name: unknown method \"slise3d\""));
  }
}

TEST(Scene, OverridesApplyBeforeValidation) {
  nlohmann::json doc = default_scene_json(9);
  apply_override(doc, "camera.azimuth=45");
  apply_override(doc, "mode=mip");
  apply_override(doc, "method.step=0.5");
  const Scene s = parse_scene(doc, "scene.json", ".");
  EXPECT_EQ(s.camera.azimuth_deg, 45.0);
  EXPECT_EQ(s.mode, Mode::kMip);
  EXPECT_EQ(s.method_options["step"], 0.5);
  apply_override(doc, "camera.zoom=-1");
  EXPECT_THROW(parse_scene(doc, "scene.json", "."), InputError);
  EXPECT_THROW(apply_override(doc, "novalue"), InputError);
  EXPECT_THROW(apply_override(doc, "mode.x=1"), InputError);  // "mode" is a string, not an object
}

TEST(Scene, LoadsFromFileAndRejectsBadJson) {
  const std::filesystem::path dir = std::filesystem::path(HVR_TEST_TMP) / "scene";
  std::filesystem::create_directories(dir);
  {
    std::ofstream(dir / "ok.json") << R"({"volume": {"phantom": "ramp", "size": 5}, "mode": "iso"})";
    std::ofstream(dir / "bad.json") << R"({"volume": {"phantom": "ramp",}})";
  }
  EXPECT_EQ(load_scene(dir / "ok.json").mode, Mode::kIso);
  try {
    load_scene(dir / "bad.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("bad.json: not valid JSON"));
  }
  EXPECT_THROW(load_scene(dir / "missing.json"), InputError);
  // A number no double holds is nlohmann's out_of_range, not parse_error (found by fuzz_scene).
  std::ofstream(dir / "huge.json") << R"({"image": {"width": 2e400}})";
  try {
    load_scene(dir / "huge.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("huge.json: not valid JSON"));
    EXPECT_THAT(e.what(), HasSubstr("number overflow"));
  }
}

}  // namespace
}  // namespace hvr
