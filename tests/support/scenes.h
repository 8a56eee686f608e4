// Test helpers: scenes around in-memory volumes, rendering one frame with a method.
#pragma once

#include <cstring>
#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/renderer.h"
#include "core/scene.h"
#include "raycast/structured_raycaster.h"

namespace hvr::test {

inline Scene scene_for(Volume volume, int width = 64, int height = 64) {
  Scene s;
  s.file = "<test>";
  const auto range = volume.range();
  s.window = ValueWindow{range.min, range.max};
  s.reference_length = volume.min_spacing();
  s.volume = std::make_shared<Volume>(std::move(volume));
  s.volume_name = "test";
  s.width = width;
  s.height = height;
  return s;
}

inline Scene phantom_scene(const std::string& phantom, int size, int image, const nlohmann::json& extra = {}) {
  nlohmann::json doc = default_scene_json(size);
  doc["volume"]["phantom"] = phantom;
  doc["image"] = {{"width", image}, {"height", image}};
  if (extra.is_object())
    for (auto it = extra.begin(); it != extra.end(); ++it) doc[it.key()] = it.value();
  return parse_scene(doc, "<test>", ".");
}

inline Image render(const Scene& scene, const std::string& method, const nlohmann::json& options = nlohmann::json::object(),
                    int threads = 0, FrameStats* stats_out = nullptr) {
  raycast::register_methods();
  MethodOptions mo;
  mo.json = options;
  mo.threads = threads;
  auto r = make_renderer(method, mo);
  r->prepare(scene);
  FrameStats stats;
  Image image = r->render(scene.view(), stats);
  if (stats_out) *stats_out = stats;
  return image;
}

inline bool bit_identical(const Image& a, const Image& b) {
  if (a.width() != b.width() || a.height() != b.height()) return false;
  for (std::size_t i = 0; i < a.pixels().size(); ++i)
    for (int c = 0; c < 4; ++c)
      if (std::memcmp(&a.pixels()[i][c], &b.pixels()[i][c], sizeof(float)) != 0) return false;
  return true;
}

}  // namespace hvr::test
