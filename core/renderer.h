// The interface every method implements, and the method registry behind make_renderer.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/camera.h"
#include "core/image.h"
#include "core/scene.h"

namespace hvr {

// What one frame cost, by phase, and how much work it did.
struct FrameStats {
  std::vector<std::pair<std::string, double>> phases_ms;  // e.g. {"rays", 3.1}
  std::uint64_t samples = 0, voxels = 0, fragments = 0;
  std::uint64_t rays = 0;    // rays that entered the volume (ray casters): samples / rays per ray
  std::uint64_t slices = 0;  // proxy slices drawn (slicing passes)
  double total_ms() const;
};

class Renderer {
 public:
  virtual ~Renderer() = default;
  virtual std::string_view name() const = 0;
  virtual void prepare(const Scene& scene) = 0;                   // preprocessing, timed apart
  virtual Image render(const View& view, FrameStats& stats) = 0;  // one frame for one view
  // What prepare() built, by name (e.g. {"extracted voxels", 1.2e6}); empty for most methods.
  virtual std::vector<std::pair<std::string, double>> prepare_stats() const { return {}; }
  // Bytes of what the method built for the scene and holds (textures, RenderLists, grid copies,
  // indices), as `hvr bench` reports it; 0 where a method does not count it.
  virtual std::uint64_t memory_bytes() const { return 0; }
};

// A method's own options: the scene's "method" object less "name", plus the run's settings.
struct MethodOptions {
  nlohmann::json json = nlohmann::json::object();
  std::string file = "<options>";   // names the scene file in messages
  int threads = 0;                  // 0: all hardware threads
  std::string gl = "auto";          // GL methods: "auto" | "egl" | "osmesa"
};

using RendererFactory = std::function<std::unique_ptr<Renderer>(const MethodOptions&)>;

// Registers a method under its stable name (DESIGN.md's table). Each module has a
// register_methods() that app/ and the tests call once.
// `renders_meshes`: the method draws a scene's tetrahedral mesh, not its volume (tet-*).
void register_method(std::string name, std::string help, RendererFactory factory, bool renders_meshes = false);
std::vector<std::string> registered_methods();
// Whether the method draws meshes; InputError for an unknown method, as make_renderer.
bool method_renders_meshes(std::string_view method);
std::string method_help(std::string_view method);
// Throws InputError naming `method.name` in options.file for an unknown method, and whatever
// the factory throws for a bad option.
std::unique_ptr<Renderer> make_renderer(std::string_view method, const MethodOptions& options);

}  // namespace hvr
