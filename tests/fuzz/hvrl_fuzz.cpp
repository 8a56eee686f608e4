// Fuzz target for .hvrl files (voxellist/codec.h). The first byte holds options: bit 0 rewrites
// every checksum before reading (so mutations reach the decoders behind them), bit 1 reads as a
// preview; the rest is the file. A file that reads must rebuild its RenderLists, and encode and
// read back to the same voxels.
#include <string>

#include "tests/fuzz/fuzz_support.h"
#include "voxellist/codec.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hvr::fuzz::limit_memory();
  if (size == 0) return 0;
  std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  if (data[0] & 1u) hvr::voxellist::codec::repair_checksums(bytes);
  hvr::voxellist::HvrlReadOptions options;
  options.preview = (data[0] & 2u) != 0;
  options.threads = 1;
  return hvr::fuzz::expect_input_errors_only([&] {
    const hvr::voxellist::Hvrl file = hvr::voxellist::decode_hvrl(bytes, "input.hvrl", options);
    (void)hvr::voxellist::hvrl_extraction(file, 1);
    hvr::voxellist::HvrlWriteOptions write;
    write.threads = 1;
    const hvr::voxellist::Hvrl back = hvr::voxellist::decode_hvrl(hvr::voxellist::encode_hvrl(file, write), "again.hvrl");
    HVR_CHECK_EQ(back.objects.size(), file.objects.size());
    for (std::size_t o = 0; o < file.objects.size(); ++o) HVR_CHECK(back.objects[o].voxels == file.objects[o].voxels);
  });
}
