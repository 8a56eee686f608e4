// Fuzz target for one volume reader, chosen at compile time by HVR_FUZZ_EXTENSION (".nii",
// ".nrrd", ".vtk"): the input is the whole file.
#include "core/io/volume_io.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hvr::fuzz::limit_memory();
  const auto path = hvr::fuzz::write(std::string("input") + HVR_FUZZ_EXTENSION, data, size);
  return hvr::fuzz::expect_input_errors_only([&] { hvr::io::read_volume(path); });
}
