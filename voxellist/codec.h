// The compressed boundary representation of 000 ch. 5 and its file, .hvrl (docs/hvrl.md). An
// object's extracted voxels are coded slice by slice (z) as connected sequences with stepping
// directions (four streams: position, length, step, control), gradient codes as differences with
// two switching schemes, the other channels as Huffman-coded differences, each block deflated on
// top. Coordinates are the extraction grid's (Grid, voxellist/extract.h).
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>
#include <nlohmann/json.hpp>

#include "voxellist/extract.h"
#include "voxellist/gradient_codes.h"

namespace hvr::voxellist {

// One voxel of an object with every channel its RenderList copies hold.
struct CodedVoxel {
  std::uint16_t x = 0, y = 0, z = 0;
  std::uint16_t value = 0, gradient = 0;  // Attributes::value, Attributes::gradient
  float magnitude = 0.0f;                 // Attributes::magnitude
  std::uint32_t hidden = 0;               // Attributes::hidden of copy a in bits 8a .. 8a + 7
  bool operator==(const CodedVoxel&) const = default;
};

// The channels stored besides the positions (a bit set).
namespace channel {
inline constexpr unsigned kValue = 1, kGradient = 2, kMagnitude = 4, kHidden = 8, kAll = 15;
}
// "value,gradient" for a set; parse_channels reads the same (and "all", "none"); InputError naming `what`.
std::string channel_names(unsigned channels);
unsigned parse_channels(std::string_view text, std::string_view what);

// The voxels of an extracted object, every channel gathered from its three copies, sorted by (z, y, x).
std::vector<CodedVoxel> object_voxels(const ExtractedObject& object);
// The three copies extract() builds for these voxels (any order), entries naming object `index`.
ExtractedObject object_from_voxels(std::vector<CodedVoxel> voxels, const Grid& grid, std::uint16_t index,
                                   float max_magnitude, bool cluster_culling);

// Gradient codes for a preview before the gradient blocks arrive (000 §5.4): the normal of the
// plane fitted to the object's voxel positions within 2 voxels (two-sided, as the shading tables
// are), kZero where the neighbourhood has no dominant plane. `voxels` sorted by (z, y, x).
std::vector<std::uint16_t> estimate_gradient_codes(const std::vector<CodedVoxel>& voxels, const GradientCodec& codec,
                                                   int threads = 0);

struct HvrlObject {
  std::string name;
  std::string criterion = "all";  // "iso", "all" or "gradient" (what was extracted; informative)
  unsigned channels = 0;        // stored besides positions
  float max_magnitude = 0.0f;   // ExtractedObject::max_magnitude
  bool cluster_culling = false; // ExtractedObject::cluster_culling (only with the hidden channel)
  std::vector<CodedVoxel> voxels;  // sorted by (z, y, x); absent channels are 0
};

// Everything a .hvrl holds.
struct Hvrl {
  nlohmann::json scene = nlohmann::json::object();  // a scene document less "volume"; method: shearwarp's
  glm::dvec3 domain_lo{0.0}, domain_hi{0.0};  // the packed volume's box (the camera frames it)
  Grid grid;
  int gradient_bits = 12;
  std::vector<HvrlObject> objects;
  bool gradients_estimated = false;  // read as a preview: the codes are estimate_gradient_codes'
};

struct HvrlWriteOptions {
  std::size_t block_voxels = 16384;  // a block holds whole slices, at least this many voxels (the last: the rest)
  int threads = 0;
};

// Bytes of each part of an encoded file (the payloads as stored, deflated or not).
struct HvrlSizes {
  std::uint64_t header = 0, block_headers = 0;
  std::uint64_t position_stream = 0, length_stream = 0, step_stream = 0, control_stream = 0;  // before deflate
  std::uint64_t positions = 0, value = 0, gradient = 0, magnitude = 0, hidden = 0;            // as stored
  std::uint64_t total = 0, voxels = 0, blocks = 0;
};

std::string encode_hvrl(const Hvrl& file, const HvrlWriteOptions& options = {}, HvrlSizes* sizes = nullptr);

struct HvrlReadOptions {
  bool preview = false;  // stop before the gradient blocks and estimate the codes from the positions
  int threads = 0;
};
// InputError "<file>: <what is wrong>" for anything but a complete, consistent file of this version.
Hvrl decode_hvrl(std::string_view bytes, const std::string& file, const HvrlReadOptions& options = {});
Hvrl read_hvrl(const std::filesystem::path& path, const HvrlReadOptions& options = {});
// Written to a temporary name and renamed: complete or absent.
void write_hvrl(const std::filesystem::path& path, const std::string& bytes);

// The lists to render: every object's copies rebuilt from its voxels.
Extraction hvrl_extraction(const Hvrl& file, int threads = 0);

inline constexpr std::uint32_t kHvrlVersion = 1;

// The per-block coders, for tests and the bench. Every decoder throws InputError (a short reason)
// on data an encoder cannot have written.
namespace codec {

// Little-endian 32-bit words, the file's byte order; get_u32 reads in[at, at + 4).
inline void put_u32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFFu));
}
inline std::uint32_t get_u32(std::string_view in, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(static_cast<unsigned char>(in[at + static_cast<std::size_t>(i)])) << (8 * i);
  return v;
}

// The box a position block's voxels lie in (inclusive).
struct Box {
  int x0 = 0, y0 = 0, z0 = 0, x1 = 0, y1 = 0, z1 = 0;
};
struct PositionStreams {
  std::uint64_t position = 0, length = 0, step = 0, control = 0;  // bytes
  std::uint64_t chains = 0, sequences = 0;
};
// `voxels` sorted by (z, y, x), inside `box`, no duplicates. `order` receives the index of each
// voxel in coding order: the order the other channels are coded in.
std::string encode_positions(std::span<const CodedVoxel> voxels, const Box& box, std::vector<std::uint32_t>& order,
                             PositionStreams* streams = nullptr);
// Exactly `count` positions in coding order (x, y, z set; channels 0).
std::vector<CodedVoxel> decode_positions(std::string_view bytes, const Box& box, std::size_t count);

// The other channels, in coding order, each voxel coded against a predictor voxel before it:
// for each voxel of `coded` (positions in coding order) the index of the voxel below it (z - 1),
// else of a 4-neighbour coded before it, else of the previous voxel (-1 for none).
std::vector<std::int32_t> spatial_predictors(std::span<const CodedVoxel> coded);
// Each encoder codes with these predictors and with the previous voxel, and keeps the smaller;
// a decoder gets the same predictors (their count is the voxel count). `predictors[i] < i`.
std::string encode_gradients(std::span<const std::uint16_t> codes, std::span<const std::int32_t> predictors, int gradient_bits);
std::vector<std::uint16_t> decode_gradients(std::string_view bytes, std::span<const std::int32_t> predictors, int gradient_bits);
std::string encode_values(std::span<const std::uint16_t> values, std::span<const std::int32_t> predictors);
std::vector<std::uint16_t> decode_values(std::string_view bytes, std::span<const std::int32_t> predictors);
std::string encode_magnitudes(std::span<const float> magnitudes, std::span<const std::int32_t> predictors);
std::vector<float> decode_magnitudes(std::string_view bytes, std::span<const std::int32_t> predictors);
std::string encode_hidden(std::span<const std::uint32_t> hidden, std::span<const std::int32_t> predictors);
std::vector<std::uint32_t> decode_hidden(std::string_view bytes, std::span<const std::int32_t> predictors);

// zlib at level 9, and its inverse for exactly `raw_size` bytes.
std::string deflate(std::string_view raw);
std::string inflate(std::string_view stored, std::size_t raw_size);

// Rewrites every checksum of a file whose structure reads (the fuzz target uses it to reach the
// decoders behind them); leaves other bytes alone.
void repair_checksums(std::string& bytes);

}  // namespace codec

}  // namespace hvr::voxellist
