// A scene: the volume, its classification, the camera and image, and the method with its
// options, read from JSON with documented defaults and strict validation.
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "core/camera.h"
#include "core/clip_geometry.h"
#include "core/phantoms/phantoms.h"
#include "core/spherical_domain.h"
#include "core/tet_mesh.h"
#include "core/transfer_function.h"
#include "core/volume.h"

namespace hvr {

class JsonReader;

// lmip: the closest local maximum above a threshold along each ray (000 §4.1.4); dmip: MIP of the
// values scaled by a depth weight (depth-shaded MIP).
enum class Mode { kDvr, kMip, kIso, kLmip, kDmip };

// LMIP: along the ray, the first sample at or above `threshold` starts a climb; the ray's value is
// the value where the climb first stops rising (a local maximum), or the ray's maximum when no
// sample reaches the threshold (docs/scene-format.md).
struct LocalMip {
  float threshold = 0.5f;  // normalised like iso.value
};

// DMIP: the maximum over the ray of value * weight(depth), the weight linear from `front` at the
// near side of the domain's bounding sphere to `back` at its far side (along the view axis).
struct DepthShadedMip {
  float front = 1.0f, back = 0.25f;
};

// Phong on the normalised gradient, light fixed in view space (a headlight by default).
struct Shading {
  bool enabled = false;
  float ambient = 0.25f, diffuse = 0.75f, specular = 0.25f, shininess = 32.0f;
  glm::vec3 light_direction_view{0.0f, 0.0f, -1.0f};  // direction the light travels, view space
};

struct Scene {
  std::string file = "<built-in>";               // for messages
  // Exactly one of volume and mesh is set: a scene renders a regular grid or an unstructured one.
  std::shared_ptr<const Volume> volume;
  std::shared_ptr<const TetMesh> mesh;
  TetMeshReport mesh_report;                      // what reading and cleaning the mesh found
  std::shared_ptr<const Volume> labels;           // optional
  std::shared_ptr<const phantoms::AnalyticField> analytic;  // phantoms only (volume or mesh)
  std::string volume_name;                        // file name or phantom name (volume or mesh)
  ValueWindow window;                             // scalar normalisation
  TransferFunction transfer_function;
  double reference_length = 1.0;                  // world units; default: smallest spacing, or for a
                                                  // mesh the side of a cube of six mean cells' volume
  Mode mode = Mode::kDvr;
  float iso_value = 0.5f;                         // normalised
  glm::vec3 iso_color{0.9f, 0.9f, 0.9f};
  LocalMip lmip;
  DepthShadedMip dmip;
  Shading shading;
  // Optional clipping geometry (scene key "clip"); methods that cannot clip refuse the scene.
  std::optional<ClipGeometry> clip;
  // Set when the volume lies on a spherical shell (volume.spherical, or a spherical phantom);
  // the domain is then the shell's bounding box.
  std::optional<SphericalDomain> spherical;
  CameraSpec camera;
  int width = 256, height = 256;
  glm::vec4 background{0.0f};                     // associated RGBA behind the volume
  std::string method_name = "raycast";
  nlohmann::json method_options = nlohmann::json::object();  // the method object less "name"

  View view() const;  // the camera placed around the volume's domain (or the mesh's bounds)
  // The domain box: the volume's voxel-centre box, or the mesh's bounds.
  void domain(glm::dvec3& lo, glm::dvec3& hi) const;
};

// InputError "<scene file>: method NAME renders volumes, and the scene has a mesh" (or the other
// way round) unless `renders_meshes` matches what the scene holds.
void require_input(const Scene& scene, std::string_view method, bool renders_meshes);

// What a method can draw besides a plain volume or mesh scene. Every prepare() calls
// require_support, so a method never silently ignores a scene key it does not implement.
struct Supports {
  bool local_mip = false;   // modes lmip and dmip
  bool clip = false;        // the scene's "clip" geometry
  bool spherical = false;   // volumes on a spherical shell
};
// InputError "<scene file>: <key>: method NAME does not ..." for the first scene feature the
// method does not support.
void require_support(const Scene& scene, std::string_view method, Supports supports);

// A scene file's JSON (comments allowed), unvalidated; InputError naming the file when it cannot be
// opened or is not valid JSON.
nlohmann::json read_scene_json(const std::filesystem::path& path);

// Reads a scene file; `overrides` are --set assignments applied before validation.
// Relative volume paths are resolved against the scene file's folder.
Scene load_scene(const std::filesystem::path& path, const std::vector<std::string>& overrides = {});
// Validates an already parsed document; `file` names it in messages, `base` resolves paths.
Scene parse_scene(const nlohmann::json& doc, const std::string& file, const std::filesystem::path& base);
// The built-in demo scene: the Marschner–Lobb phantom, a two-peak transfer function.
nlohmann::json default_scene_json(int size = 41);

std::string_view to_string(Mode mode);

// A transfer-function object ({"points": [[s, r, g, b, a], ...]}) read with `reader`; errors name
// its key path. Scenes use it for "transfer_function", methods for their own tables.
TransferFunction read_transfer_function(JsonReader& reader);

// The unit direction toward the light in world space, for a light fixed in view space.
glm::vec3 light_to_world(const View& view, const Shading& shading);

}  // namespace hvr
