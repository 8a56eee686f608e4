// Fuzz target for raw volumes with a JSON sidecar: the input is the sidecar, a line "--", then
// the raw bytes.
#include <string_view>

#include "core/io/volume_io.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hvr::fuzz::limit_memory();
  const std::string_view all(reinterpret_cast<const char*>(data), size);
  const std::size_t cut = all.find("\n--\n");
  const std::string_view sidecar = all.substr(0, cut);
  const std::string_view raw = cut == std::string_view::npos ? std::string_view() : all.substr(cut + 4);
  hvr::fuzz::write("input.raw.json", reinterpret_cast<const std::uint8_t*>(sidecar.data()), sidecar.size());
  const auto path = hvr::fuzz::write("input.raw", reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size());
  return hvr::fuzz::expect_input_errors_only([&] { hvr::io::read_volume(path); });
}
