// Fuzz target for scene files and --set overrides: the input is the scene JSON, then optionally
// a line "#set" and one override (key.path=value) per line, applied as `hvr render --set` does.
#include <sstream>
#include <string_view>
#include <vector>

#include "core/scene.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hvr::fuzz::limit_memory();
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  const std::size_t cut = all.find("\n#set\n");
  const std::string_view scene = all.substr(0, cut);
  std::vector<std::string> overrides;
  if (cut != std::string_view::npos) {
    std::istringstream lines(std::string(all.substr(cut + 6)));
    for (std::string line; std::getline(lines, line);) overrides.push_back(line);
  }
  const auto path = hvr::fuzz::write("scene.json", reinterpret_cast<const std::uint8_t*>(scene.data()), scene.size());
  return hvr::fuzz::expect_input_errors_only([&] {
    const hvr::Scene s = hvr::load_scene(path, overrides);
    (void)s.view();  // the camera placement validates too
  });
}
