// The compressed boundary representation and .hvrl files: lossless round trips of positions and
// every channel (random sets, edge cases, phantoms), sizes against the thesis's figures, refusal of
// bad files, the preview from positions alone, images of decoded lists against extracted ones,
// and the hvr pack / hvr render FILE.hvrl command line.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include <sys/wait.h>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/metrics.h"
#include "tests/support/cli.h"
#include "tests/support/expect.h"
#include "tests/support/files.h"
#include "tests/support/scenes.h"
#include "voxellist/codec.h"
#include "voxellist/extract.h"
#include "voxellist/shear_warp.h"

namespace hvr {
namespace {

using ::testing::HasSubstr;
using voxellist::CodedVoxel;
using voxellist::Hvrl;
using voxellist::HvrlObject;
namespace codec = voxellist::codec;
namespace channel = voxellist::channel;

bool by_position(const CodedVoxel& a, const CodedVoxel& b) {
  return std::tie(a.z, a.y, a.x) < std::tie(b.z, b.y, b.x);
}

codec::Box box_of(const std::vector<CodedVoxel>& v) {
  codec::Box b{v[0].x, v[0].y, v[0].z, v[0].x, v[0].y, v[0].z};
  for (const CodedVoxel& c : v) {
    b.x0 = std::min<int>(b.x0, c.x), b.x1 = std::max<int>(b.x1, c.x);
    b.y0 = std::min<int>(b.y0, c.y), b.y1 = std::max<int>(b.y1, c.y);
    b.z0 = std::min<int>(b.z0, c.z), b.z1 = std::max<int>(b.z1, c.z);
  }
  return b;
}

// Positions decode to the encoded set, in the order the encoder reported.
void expect_positions_round_trip(std::vector<CodedVoxel> voxels, const std::string& what) {
  std::sort(voxels.begin(), voxels.end(), by_position);
  const codec::Box box = box_of(voxels);
  std::vector<std::uint32_t> order;
  const std::string bytes = codec::encode_positions(voxels, box, order);
  const std::vector<CodedVoxel> decoded = codec::decode_positions(bytes, box, voxels.size());
  ASSERT_EQ(decoded.size(), voxels.size()) << what;
  ASSERT_EQ(order.size(), voxels.size()) << what;
  for (std::size_t i = 0; i < decoded.size(); ++i) {
    const CodedVoxel& want = voxels[order[i]];
    ASSERT_TRUE(decoded[i].x == want.x && decoded[i].y == want.y && decoded[i].z == want.z)
        << what << ": voxel " << i << " decoded at " << decoded[i].x << " " << decoded[i].y << " " << decoded[i].z;
  }
  std::vector<std::uint32_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < sorted.size(); ++i) ASSERT_EQ(sorted[i], i) << what << ": the order is not a permutation";
}

CodedVoxel at(int x, int y, int z) {
  CodedVoxel v;
  v.x = static_cast<std::uint16_t>(x);
  v.y = static_cast<std::uint16_t>(y);
  v.z = static_cast<std::uint16_t>(z);
  return v;
}

TEST(Codec, PositionsRoundTripForRandomSets) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 60; ++trial) {
    const int w = 1 + static_cast<int>(rng() % 40), h = 1 + static_cast<int>(rng() % 40), d = 1 + static_cast<int>(rng() % 6);
    const double density = std::uniform_real_distribution<double>(0.02, 1.0)(rng);
    std::vector<CodedVoxel> v;
    for (int z = 0; z < d; ++z)
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
          if (std::uniform_real_distribution<double>(0.0, 1.0)(rng) < density) v.push_back(at(x + 100, y + 7, z + 3));
    if (v.empty()) v.push_back(at(100, 7, 3));
    expect_positions_round_trip(v, "trial " + std::to_string(trial));
  }
}

TEST(Codec, PositionsRoundTripForEdgeCases) {
  expect_positions_round_trip({at(0, 0, 0)}, "one voxel at the origin");
  expect_positions_round_trip({at(65534, 65534, 65534)}, "one voxel at the largest coordinates");
  std::vector<CodedVoxel> corner;
  for (int z = 65530; z <= 65534; ++z)
    for (int y = 65520; y <= 65534; ++y)
      for (int x = 65520; x <= 65534; ++x)
        if ((x + y + z) % 3 != 0) corner.push_back(at(x, y, z));
  expect_positions_round_trip(corner, "big coordinates");
  std::vector<CodedVoxel> full;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) full.push_back(at(x, y, 5));
  expect_positions_round_trip(full, "a full slice");
  // Slices without voxels between two with some; a checkerboard (no two voxels 4-connected).
  expect_positions_round_trip({at(3, 3, 0), at(4, 3, 9)}, "empty slices between");
  std::vector<CodedVoxel> checker;
  for (int y = 0; y < 20; ++y)
    for (int x = 0; x < 20; ++x)
      if ((x + y) % 2 == 0) checker.push_back(at(x, y, 0));
  expect_positions_round_trip(checker, "a checkerboard");
  // Circles: closed contours walked as one chain of restarting sequences.
  std::vector<CodedVoxel> rings;
  for (int y = 0; y < 60; ++y)
    for (int x = 0; x < 60; ++x) {
      const double r = std::hypot(x - 29.5, y - 29.5);
      if (std::abs(r - 20.0) < 0.8 || std::abs(r - 9.0) < 1.2) rings.push_back(at(x, y, 1));
    }
  expect_positions_round_trip(rings, "rings");
}

TEST(Codec, ChannelsRoundTripBitForBit) {
  std::mt19937 rng(11);
  for (const std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{1000}}) {
    std::vector<std::uint16_t> values(n), smooth(n), codes12(n), codes14(n);
    std::vector<float> magnitudes(n);
    std::vector<std::uint32_t> hidden(n);
    std::vector<std::int32_t> predictors(n);  // any voxel coded before, or none
    int walk = 2000;
    for (std::size_t i = 0; i < n; ++i) {
      values[i] = static_cast<std::uint16_t>(rng());
      walk += static_cast<int>(rng() % 7) - 3;
      smooth[i] = static_cast<std::uint16_t>(walk);
      codes12[i] = static_cast<std::uint16_t>(i % 3 == 0 ? rng() % 4096 : (i * 5) % 4096);
      codes14[i] = static_cast<std::uint16_t>(rng() % 16384);
      const std::uint32_t bits = static_cast<std::uint32_t>(rng());
      std::memcpy(&magnitudes[i], &bits, 4);  // every pattern, NaNs included: the channel is bits
      hidden[i] = rng() % 5 == 0 ? static_cast<std::uint32_t>(rng() % (1u << 24)) : 0x00FF00u;
      predictors[i] = static_cast<std::int32_t>(rng() % (i + 1)) - 1;
    }
    const std::vector<std::int32_t>& p = predictors;
    EXPECT_EQ(codec::decode_values(codec::encode_values(values, p), p), values) << n;
    EXPECT_EQ(codec::decode_values(codec::encode_values(smooth, p), p), smooth) << n;
    EXPECT_EQ(codec::decode_gradients(codec::encode_gradients(codes12, p, 12), p, 12), codes12) << n;
    EXPECT_EQ(codec::decode_gradients(codec::encode_gradients(codes14, p, 14), p, 14), codes14) << n;
    const std::vector<float> m = codec::decode_magnitudes(codec::encode_magnitudes(magnitudes, p), p);
    ASSERT_EQ(m.size(), n);
    if (n > 0) {  // data() may be null when empty, and memcmp must not be given null
      EXPECT_EQ(std::memcmp(m.data(), magnitudes.data(), 4 * n), 0) << n;
    }
    EXPECT_EQ(codec::decode_hidden(codec::encode_hidden(hidden, p), p), hidden) << n;
  }
  // Fibonacci frequencies give a Huffman tree deeper than the 24-bit limit: the limited code
  // must still decode. (Hidden bytes against no predictor: the bytes themselves are the symbols.)
  std::vector<std::uint32_t> skewed;
  std::uint64_t a = 1, b = 1;
  for (std::uint32_t s = 0; s < 28; ++s) {
    skewed.insert(skewed.end(), a, s);
    const std::uint64_t c = a + b;
    a = b, b = c;
  }
  const std::vector<std::int32_t> none(skewed.size(), -1);
  EXPECT_EQ(codec::decode_hidden(codec::encode_hidden(skewed, none), none), skewed);
}

// ---------------------------------------------------------------------------------------------

voxellist::Extraction extract_scene(const Scene& scene, const std::vector<voxellist::ObjectRule>& rules, int bits = 12) {
  return voxellist::extract(*scene.volume, scene.labels.get(), scene.window, rules, voxellist::GradientCodec(bits), 0);
}

Hvrl hvrl_of(const voxellist::Extraction& ex, const Scene& scene, unsigned channels, int bits = 12) {
  Hvrl h;
  h.scene = {{"mode", "iso"}};
  scene.domain(h.domain_lo, h.domain_hi);
  h.grid = ex.grid;
  h.gradient_bits = bits;
  for (std::size_t i = 0; i < ex.objects.size(); ++i) {
    HvrlObject o;
    o.name = "object " + std::to_string(i);
    o.criterion = "iso";
    o.channels = channels;
    o.max_magnitude = ex.objects[i].max_magnitude;
    o.cluster_culling = ex.objects[i].cluster_culling && (channels & channel::kHidden);
    o.voxels = voxellist::object_voxels(ex.objects[i]);
    h.objects.push_back(std::move(o));
  }
  return h;
}

void expect_same_lists(const voxellist::ExtractedObject& a, const voxellist::ExtractedObject& b, const std::string& what) {
  EXPECT_EQ(a.voxels, b.voxels) << what;
  EXPECT_EQ(a.max_magnitude, b.max_magnitude) << what;
  EXPECT_EQ(a.cluster_culling, b.cluster_culling) << what;
  for (int axis = 0; axis < 3; ++axis) {
    const voxellist::RenderList& x = a.copies[static_cast<std::size_t>(axis)];
    const voxellist::RenderList& y = b.copies[static_cast<std::size_t>(axis)];
    ASSERT_EQ(x.entries.size(), y.entries.size()) << what << " axis " << axis;
    for (std::size_t e = 0; e < x.entries.size(); ++e) {
      const voxellist::RenderListEntry& p = x.entries[e];
      const voxellist::RenderListEntry& q = y.entries[e];
      EXPECT_TRUE(p.slice == q.slice && p.offset_u == q.offset_u && p.offset_v == q.offset_v && p.first == q.first &&
                  p.last == q.last && p.first_clipped == q.first_clipped && p.last_clipped == q.last_clipped &&
                  p.last_in_slice == q.last_in_slice && p.object == q.object && p.u_min == q.u_min && p.u_max == q.u_max &&
                  p.v_min == q.v_min && p.v_max == q.v_max)
          << what << " axis " << axis << " entry " << e;
    }
    EXPECT_EQ(x.words, y.words) << what << " axis " << axis;
    EXPECT_EQ(x.attributes.value, y.attributes.value) << what << " axis " << axis;
    EXPECT_EQ(x.attributes.gradient, y.attributes.gradient) << what << " axis " << axis;
    EXPECT_EQ(x.attributes.magnitude, y.attributes.magnitude) << what << " axis " << axis;
    EXPECT_EQ(x.attributes.hidden, y.attributes.hidden) << what << " axis " << axis;
  }
}

voxellist::ObjectRule iso_rule(float iso, std::vector<int> labels = {}) {
  voxellist::ObjectRule r;
  r.criterion = voxellist::Criterion::kIso;
  r.iso = iso;
  r.labels = std::move(labels);
  return r;
}

voxellist::ObjectRule range_rule(float lo, float hi) {
  voxellist::ObjectRule r;
  r.has_range = true;
  r.range_lo = lo;
  r.range_hi = hi;
  return r;
}

// Small blocks, so that objects span several.
voxellist::HvrlWriteOptions small_blocks() {
  voxellist::HvrlWriteOptions o;
  o.block_voxels = 1500;
  return o;
}

TEST(Hvrl, FileRoundTripRebuildsTheExtractedListsExactly) {
  const Scene shepp = test::phantom_scene("shepp-logan", 48, 32);
  const Scene ml = test::phantom_scene("marschner-lobb", 40, 32);
  struct Case {
    const Scene* scene;
    std::vector<voxellist::ObjectRule> rules;
    int bits;
    const char* what;
  };
  const std::vector<Case> cases = {
      {&shepp, {iso_rule(0.15f)}, 12, "shepp-logan iso"},
      {&shepp, {iso_rule(0.1f, {1, 2}), range_rule(0.2f, 1.0f)}, 14, "shepp-logan labels + range, 14-bit codes"},
      {&ml, {range_rule(0.3f, 1.0f)}, 12, "marschner-lobb solid"},
      {&ml, {range_rule(2.0f, 2.0f)}, 12, "an empty object"},
  };
  for (const Case& c : cases) {
    const voxellist::Extraction ex = extract_scene(*c.scene, c.rules, c.bits);
    const Hvrl h = hvrl_of(ex, *c.scene, channel::kAll, c.bits);
    const std::string bytes = voxellist::encode_hvrl(h, small_blocks());
    const Hvrl back = voxellist::decode_hvrl(bytes, "test.hvrl");
    EXPECT_EQ(back.grid.dims, ex.grid.dims) << c.what;
    EXPECT_EQ(back.grid.spacing, ex.grid.spacing) << c.what;
    EXPECT_EQ(back.grid.origin, ex.grid.origin) << c.what;
    EXPECT_EQ(back.domain_lo, h.domain_lo) << c.what;
    EXPECT_EQ(back.domain_hi, h.domain_hi) << c.what;
    EXPECT_EQ(back.scene, h.scene) << c.what;
    EXPECT_FALSE(back.gradients_estimated);
    ASSERT_EQ(back.objects.size(), h.objects.size()) << c.what;
    for (std::size_t o = 0; o < h.objects.size(); ++o) {
      EXPECT_EQ(back.objects[o].name, h.objects[o].name);
      EXPECT_EQ(back.objects[o].channels, h.objects[o].channels);
      EXPECT_TRUE(back.objects[o].voxels == h.objects[o].voxels) << c.what << " object " << o;
    }
    const voxellist::Extraction rebuilt = voxellist::hvrl_extraction(back);
    for (std::size_t o = 0; o < ex.objects.size(); ++o) expect_same_lists(rebuilt.objects[o], ex.objects[o], c.what);
  }
}

TEST(Hvrl, FileRoundTripOfTinyGridsAndBigCoordinates) {
  for (const glm::ivec3 dims : {glm::ivec3(1), glm::ivec3(65535, 2, 2), glm::ivec3(2, 65535, 2), glm::ivec3(2, 2, 65535)}) {
    Hvrl h;
    h.grid.dims = dims;
    for (int variant = 0; variant < 3; ++variant) {
      HvrlObject o;
      o.name = "object ";  // appending: GCC 12 reports a false -Wrestrict for "o" + to_string
      o.name += std::to_string(variant);
      o.channels = channel::kAll;
      if (variant == 1) {
        CodedVoxel v = at(dims.x - 1, dims.y - 1, dims.z - 1);
        v.value = 65535;
        v.gradient = 4095;
        v.magnitude = 3.5f;
        v.hidden = 0xABCDEF;
        o.voxels.push_back(v);
      } else if (variant == 2) {
        for (int z = 0; z < std::min(dims.z, 2); ++z)
          for (int y = 0; y < std::min(dims.y, 2); ++y)
            for (int x = 0; x < std::min(dims.x, 2); ++x) o.voxels.push_back(at(dims.x - 1 - x, dims.y - 1 - y, dims.z - 1 - z));
        std::sort(o.voxels.begin(), o.voxels.end(), by_position);
      }
      h.objects.push_back(o);
    }
    const Hvrl back = voxellist::decode_hvrl(voxellist::encode_hvrl(h), "tiny.hvrl");
    ASSERT_EQ(back.objects.size(), 3u);
    for (std::size_t o = 0; o < 3; ++o) EXPECT_TRUE(back.objects[o].voxels == h.objects[o].voxels) << dims.x << " " << o;
    const voxellist::Extraction ex = voxellist::hvrl_extraction(back);
    EXPECT_EQ(ex.objects[1].copies[0].size(), 1u);
  }
}

TEST(Hvrl, EncodingDoesNotDependOnTheThreadCount) {
  const Scene scene = test::phantom_scene("shepp-logan", 40, 32);
  const Hvrl h = hvrl_of(extract_scene(scene, {iso_rule(0.15f)}), scene, channel::kAll);
  voxellist::HvrlWriteOptions one = small_blocks(), two = small_blocks();
  one.threads = 1;
  two.threads = 2;
  EXPECT_EQ(voxellist::encode_hvrl(h, one), voxellist::encode_hvrl(h, two));
}

// Bits per voxel on iso-surfaces of the phantoms (64^3; docs/hvrl.md has 128^3 and 256^3). The
// thesis reports about 2 bits per position and 3-8 per gradient on CT surfaces (Table 5.1).
TEST(Hvrl, SizesMeetTheThesisFiguresOnPhantomSurfaces) {
  struct Case {
    const char* phantom;
    float iso;
    double positions_gate, gradient_gate;
  };
  // Measured (12-bit codes): shepp-logan 0.15: positions 1.623, gradient 7.630; marschner-lobb 0.5:
  // 1.673, 3.483 bits per voxel. The coders are deterministic: the gates are those plus 5%.
  for (const Case& c : {Case{"shepp-logan", 0.15f, 1.70, 8.0}, Case{"marschner-lobb", 0.5f, 1.76, 3.66}}) {
    const Scene scene = test::phantom_scene(c.phantom, 64, 32);
    const Hvrl h = hvrl_of(extract_scene(scene, {iso_rule(c.iso)}), scene, channel::kGradient);
    voxellist::HvrlSizes sizes;
    voxellist::encode_hvrl(h, {}, &sizes);
    const double n = static_cast<double>(sizes.voxels);
    const double positions = 8.0 * static_cast<double>(sizes.positions) / n, gradient = 8.0 * static_cast<double>(sizes.gradient) / n;
    std::printf("%s: %.0f voxels, positions %.3f bits/voxel, gradient %.3f bits/voxel\n", c.phantom, n, positions, gradient);
    EXPECT_LT(positions, c.positions_gate) << c.phantom;
    EXPECT_LT(gradient, c.gradient_gate) << c.phantom;
  }
}

// ---------------------------------------------------------------------------------------------
// Bad files: one InputError naming the file and what is wrong, never a crash.

struct Packed {
  Hvrl file;
  std::string bytes;
};

Packed packed_shepp() {
  const Scene scene = test::phantom_scene("shepp-logan", 32, 32);
  Packed p;
  p.file = hvrl_of(extract_scene(scene, {iso_rule(0.15f), range_rule(0.5f, 1.0f)}), scene, channel::kAll);
  voxellist::HvrlWriteOptions o;
  o.block_voxels = 800;
  p.bytes = voxellist::encode_hvrl(p.file, o);
  return p;
}

std::string decode_error(const std::string& bytes) {
  return test::input_error([&] { voxellist::decode_hvrl(bytes, "bad.hvrl"); });
}

void put_u32(std::string& bytes, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) bytes[at + static_cast<std::size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xFFu);
}

TEST(Hvrl, RefusesTruncatedFiles) {
  const Packed p = packed_shepp();
  EXPECT_THAT(decode_error(""), HasSubstr("bad.hvrl: not a .hvrl file"));
  for (std::size_t cut = 1; cut < p.bytes.size(); cut += std::max<std::size_t>(1, p.bytes.size() / 97)) {
    const std::string message = decode_error(p.bytes.substr(0, cut));
    EXPECT_THAT(message, HasSubstr("bad.hvrl: ")) << cut;
    EXPECT_TRUE(message.find("truncated") != std::string::npos || message.find("not a .hvrl") != std::string::npos) << message;
  }
  EXPECT_THAT(decode_error(p.bytes.substr(0, p.bytes.size() - 1)), HasSubstr("truncated: block"));
  EXPECT_THAT(decode_error(p.bytes + "x"), HasSubstr("1 bytes after the end block"));
}

TEST(Hvrl, DetectsEveryBitFlipByChecksum) {
  const Packed p = packed_shepp();
  std::mt19937 rng(3);
  for (int trial = 0; trial < 300; ++trial) {
    std::string bad = p.bytes;
    const std::size_t byte = rng() % bad.size();
    bad[byte] = static_cast<char>(bad[byte] ^ (1 << (rng() % 8)));
    const std::string message = decode_error(bad);
    EXPECT_THAT(message, HasSubstr("bad.hvrl: ")) << byte;
  }
}

// With the checksums rewritten to match, corruption reaches the decoders: still only InputError
// or a file that decodes.
TEST(Hvrl, CorruptionBehindValidChecksumsIsAnInputError) {
  const Packed p = packed_shepp();
  std::mt19937 rng(5);
  int refused = 0;
  for (int trial = 0; trial < 150; ++trial) {
    std::string bad = p.bytes;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int f = 0; f < flips; ++f) {
      const std::size_t byte = 20 + rng() % (bad.size() - 20);
      bad[byte] = static_cast<char>(rng());
    }
    codec::repair_checksums(bad);
    try {
      voxellist::decode_hvrl(bad, "bad.hvrl");
    } catch (const InputError& e) {
      ++refused;
      EXPECT_THAT(std::string(e.what()), HasSubstr("bad.hvrl: "));
    }
  }
  std::printf("%d of 150 corrupted files refused\n", refused);
  EXPECT_GT(refused, 100);  // measured 140: most changes of a stream break its own consistency
}

TEST(Hvrl, RefusesWrongVersionsLengthsAndCounts) {
  const Packed p = packed_shepp();
  std::string bad = p.bytes;
  put_u32(bad, 8, 2);
  EXPECT_THAT(decode_error(bad), HasSubstr("bad.hvrl: format version 2; this hvr reads version 1"));
  bad = p.bytes;
  put_u32(bad, 12, 0xFFFFFFF0u);
  EXPECT_THAT(decode_error(bad), HasSubstr("bad.hvrl: the header claims"));
  bad = p.bytes;
  bad[1] = 'X';
  EXPECT_THAT(decode_error(bad), HasSubstr("wrong signature"));
  // A header edited to claim a huge object, with a valid checksum: the memory budget refuses it
  // before anything is allocated.
  const auto with_header = [&](const std::function<void(nlohmann::json&)>& edit) {
    const std::uint32_t header_size = static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[12])) |
                                      static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[13])) << 8 |
                                      static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[14])) << 16 |
                                      static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[15])) << 24;
    nlohmann::json header = nlohmann::json::parse(p.bytes.substr(20, header_size));
    edit(header);
    const std::string text = header.dump();
    std::string out = p.bytes.substr(0, 20) + text + p.bytes.substr(20 + header_size);
    put_u32(out, 12, static_cast<std::uint32_t>(text.size()));
    codec::repair_checksums(out);
    return out;
  };
  {
    test::ScopedBudget budget(64u << 20);
    EXPECT_THAT(decode_error(with_header([](nlohmann::json& h) {
                  h["grid"]["dims"] = {65535, 65535, 65535};
                  h["objects"][0]["voxels"] = 4000000000u;
                })),
                HasSubstr("more than the memory budget"));
    EXPECT_THAT(decode_error(with_header([](nlohmann::json& h) { h["grid"]["dims"] = {65535, 65535, 65535}; })),
                HasSubstr("bad.hvrl: the RenderList tables of the grid"));
  }
  EXPECT_THAT(decode_error(with_header([](nlohmann::json& h) { h["objects"][0]["voxels"] = 12; })),
              HasSubstr("the blocks hold more voxels than the header says"));
  EXPECT_THAT(decode_error(with_header([](nlohmann::json& h) { h["objects"][0]["blocks"] = 1000; })),
              HasSubstr("block 4 (positions of object \"object 0\"): found a block of value of object 0 instead"));
  EXPECT_THAT(decode_error(with_header([](nlohmann::json& h) { h["objects"][0]["colour"] = 1; })),
              HasSubstr("bad.hvrl: header.objects[0]: unknown key \"colour\""));
  EXPECT_THAT(decode_error(with_header([](nlohmann::json& h) { h["grid"]["dims"] = {0, 4, 4}; })),
              HasSubstr("bad.hvrl: header.grid.dims"));
  EXPECT_THAT(decode_error(with_header([](nlohmann::json& h) { h["objects"][1]["channels"] = {"value", "value"}; })),
              HasSubstr("header.objects[1].channels"));
  // A block's stored size beyond the file, with its checksum rewritten.
  bad = p.bytes;
  const std::uint32_t header_size = static_cast<std::uint32_t>(static_cast<unsigned char>(bad[12])) |
                                    static_cast<std::uint32_t>(static_cast<unsigned char>(bad[13])) << 8;
  put_u32(bad, 20 + header_size + 36, 0x7FFFFFFFu);
  codec::repair_checksums(bad);
  EXPECT_THAT(decode_error(bad), HasSubstr("ends early"));
  bad = p.bytes;
  put_u32(bad, 20 + header_size + 32, 0x7FFFFFFFu);  // raw size: far more than the voxels can need
  codec::repair_checksums(bad);
  EXPECT_THAT(decode_error(bad), HasSubstr("bytes for"));
}

// ---------------------------------------------------------------------------------------------
// The preview: positions (and the small channels) first, gradients estimated until theirs arrive.

TEST(Hvrl, PreviewReadsNoGradientBlocks) {
  const Packed p = packed_shepp();
  // The gradient blocks are the last before the end block: cut the file where the first starts
  // (block headers begin with the channel id, 2 for gradients, and hold the stored size at +36).
  std::size_t cut = p.bytes.size();
  {
    std::size_t at = 20 + (static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[12])) |
                           static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[13])) << 8);
    while (at < p.bytes.size()) {
      if (p.bytes[at] == 2) {
        cut = at;
        break;
      }
      const std::uint32_t stored = static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[at + 36])) |
                                   static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[at + 37])) << 8 |
                                   static_cast<std::uint32_t>(static_cast<unsigned char>(p.bytes[at + 38])) << 16;
      at += 44 + stored;
    }
  }
  const std::string head = p.bytes.substr(0, cut);
  EXPECT_THAT(decode_error(head), HasSubstr("truncated: block"));
  voxellist::HvrlReadOptions preview;
  preview.preview = true;
  const Hvrl full = voxellist::decode_hvrl(p.bytes, "full.hvrl");
  const Hvrl early = voxellist::decode_hvrl(head, "head.hvrl", preview);
  EXPECT_TRUE(early.gradients_estimated);
  ASSERT_EQ(early.objects.size(), full.objects.size());
  for (std::size_t o = 0; o < full.objects.size(); ++o) {
    ASSERT_EQ(early.objects[o].voxels.size(), full.objects[o].voxels.size());
    for (std::size_t i = 0; i < full.objects[o].voxels.size(); ++i) {
      CodedVoxel a = early.objects[o].voxels[i], b = full.objects[o].voxels[i];
      a.gradient = b.gradient = 0;
      ASSERT_TRUE(a == b) << "object " << o << " voxel " << i;
    }
  }
  // The preview of the complete file is the same as of its head.
  const Hvrl again = voxellist::decode_hvrl(p.bytes, "full.hvrl", preview);
  for (std::size_t o = 0; o < full.objects.size(); ++o) EXPECT_TRUE(again.objects[o].voxels == early.objects[o].voxels);
}

// Plane fits to the positions of a sphere's iso-surface against the codes of the gradients.
TEST(Hvrl, GradientsEstimatedFromPositionsFollowTheSurface) {
  const Scene scene = test::phantom_scene("sphere", 64, 32);
  const voxellist::Extraction ex = extract_scene(scene, {iso_rule(0.6f / std::sqrt(3.0f))});
  const std::vector<CodedVoxel> voxels = voxellist::object_voxels(ex.objects[0]);
  const voxellist::GradientCodec codec(12);
  const std::vector<std::uint16_t> estimated = voxellist::estimate_gradient_codes(voxels, codec);
  double sum = 0.0;
  std::size_t zero = 0;
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    if (estimated[i] == voxellist::GradientCodec::kZero) {
      ++zero;
      continue;
    }
    const double c = std::abs(glm::dot(codec.direction(estimated[i]), codec.direction(voxels[i].gradient)));
    sum += std::acos(std::min(1.0, c)) * 180.0 / 3.14159265358979;
  }
  const double mean = sum / static_cast<double>(voxels.size() - zero);
  std::printf("sphere: %zu voxels, %zu without a plane, mean angle %.2f degrees\n", voxels.size(), zero, mean);
  // Measured 2.42 degrees, every voxel with a plane; the 12-bit codes themselves are about 1 degree apart.
  EXPECT_LT(mean, 3.0);
  EXPECT_LT(zero, voxels.size() / 100);
}

// ---------------------------------------------------------------------------------------------
// Images: decoded lists through shearwarp are the extracted ones, so the images are equal.

using voxellist::ShearWarpOptions;
using voxellist::ShearWarpRenderer;

ShearWarpOptions options_from(const nlohmann::json& json) {
  MethodOptions mo;
  mo.json = json;
  return voxellist::parse_shear_warp_options(mo);
}

Image direct_render(const Scene& scene, const nlohmann::json& options) {
  ShearWarpRenderer r(options_from(options));
  r.prepare(scene);
  FrameStats stats;
  return r.render(scene.view(), stats);
}

Image render_file(const Scene& scene, const ShearWarpOptions& o, const Hvrl& file) {
  voxellist::Extraction lists = voxellist::hvrl_extraction(file);
  ShearWarpRenderer r(o);
  r.prepare_extracted(scene, [&](const std::vector<voxellist::ObjectSpec>&) { return std::move(lists); });
  FrameStats stats;
  return r.render(scene.view(), stats);
}

// Packs what the renderer would extract (through prepare_extracted, as hvr pack does), decodes
// it, and renders the decoded lists.
Image packed_render(const Scene& scene, const nlohmann::json& options, bool preview, unsigned channels = channel::kAll,
                    Hvrl* decoded = nullptr) {
  const ShearWarpOptions o = options_from(options);
  Hvrl h;
  {
    ShearWarpRenderer packer(o);
    packer.prepare_extracted(scene, [&](const std::vector<voxellist::ObjectSpec>& specs) {
      std::vector<voxellist::ObjectRule> rules;
      for (const auto& s : specs) rules.push_back(s.rule);
      voxellist::Extraction ex = extract_scene(scene, rules, o.gradient_bits);
      h = hvrl_of(ex, scene, channels, o.gradient_bits);
      return ex;
    });
  }
  const std::string file = voxellist::encode_hvrl(h, small_blocks());
  voxellist::HvrlReadOptions read;
  read.preview = preview;
  const Hvrl back = voxellist::decode_hvrl(file, "test.hvrl", read);
  if (decoded) *decoded = back;
  return render_file(scene, o, back);
}

TEST(Hvrl, DecodedListsRenderTheSameImage) {
  const nlohmann::json tf = {{"points", {{0, 0, 0, 0, 0}, {0.15, 0, 0, 0, 0}, {0.2, 0.9, 0.7, 0.5, 0.05}, {1, 1, 1, 1, 0.9}}}};
  struct Case {
    nlohmann::json extra, options;
    const char* what;
  };
  const std::vector<Case> cases = {
      {{{"mode", "iso"}, {"iso", {{"value", 0.15}}}, {"shading", {{"model", "phong"}}}}, nlohmann::json::object(), "iso, culled"},
      {{{"transfer_function", tf}, {"shading", {{"model", "phong"}}}}, nlohmann::json::object(), "shaded dvr"},
      {{{"transfer_function", tf}, {"mode", "mip"}}, {{"mip", "composite"}}, "mip, object path"},
      {{{"transfer_function", tf}, {"shading", {{"model", "phong"}}}},
       {{"objects", {{{"labels", {1, 2}}, {"extract", "iso"}, {"iso", 0.1}, {"lut", "contour"}, {"opacity", 0.5}},
                     {{"range", {0.2, 1.0}}, {"lut", "gradient_opacity"}}}},
        {"clip_planes", {{{"normal", {0, 1, 0}}, {"offset", 0.2}}}}},
       "labelled objects, gradient opacity, clipped"},
  };
  for (const Case& c : cases) {
    for (const double azimuth : {30.0, 200.0}) {
      nlohmann::json extra = c.extra;
      extra["camera"] = {{"azimuth", azimuth}, {"elevation", 25}};
      const Scene scene = test::phantom_scene("shepp-logan", 40, 48, extra);
      const Image direct = direct_render(scene, c.options);
      EXPECT_TRUE(test::bit_identical(packed_render(scene, c.options, false), direct)) << c.what << " at azimuth " << azimuth;
      // Without the occlusion bits no voxel is culled, and culling never changes the image.
      EXPECT_TRUE(test::bit_identical(packed_render(scene, c.options, false, channel::kAll & ~channel::kHidden), direct))
          << c.what << " at azimuth " << azimuth << ", no occlusion bits";
    }
  }
}

// The preview has the image's shape exactly: opaque Phong voxels cover a pixel whatever their
// gradient, so alpha is equal; the colour differs by the estimated shading.
TEST(Hvrl, PreviewHasTheExactShapeAndCloseShading) {
  const Scene scene = test::phantom_scene("shepp-logan", 48, 64,
                                          {{"mode", "iso"}, {"iso", {{"value", 0.15}}}, {"shading", {{"model", "phong"}}},
                                           {"camera", {{"azimuth", 30}, {"elevation", 20}}}});
  const Image full = direct_render(scene, nlohmann::json::object());
  Hvrl file;
  const Image preview = packed_render(scene, nlohmann::json::object(), true, channel::kAll, &file);
  double alpha_diff = 0.0;
  for (int y = 0; y < full.height(); ++y)
    for (int x = 0; x < full.width(); ++x) alpha_diff = std::max(alpha_diff, static_cast<double>(std::abs(full.at(x, y).a - preview.at(x, y).a)));
  EXPECT_EQ(alpha_diff, 0.0);
  // Against lighting every voxel as facing the viewer (the zero-gradient rule) until the gradients arrive.
  for (HvrlObject& o : file.objects)
    for (CodedVoxel& v : o.voxels) v.gradient = voxellist::GradientCodec::kZero;
  const Image flat = render_file(scene, options_from(nlohmann::json::object()), file);
  const ImageError e = compare_images(preview, full), e0 = compare_images(flat, full);
  std::printf("preview against the full image: %.2f LSB RMSE, %.1f LSB max; unshaded %.2f, %.1f\n", e.rmse_lsb,
              e.max_abs_lsb, e0.rmse_lsb, e0.max_abs_lsb);
  // Measured 16.1 LSB RMSE (unshaded: 39.3): the plane fits are smooth where the central
  // differences of this piecewise-constant phantom are not, so the shading differs visibly.
  EXPECT_LT(e.rmse_lsb, 18.0);
  EXPECT_LT(e.rmse_lsb, e0.rmse_lsb / 2);
}

// ---------------------------------------------------------------------------------------------
// The command line.

using Result = test::CliResult;


using test::lines;
using test::slurp;

Result run(const std::string& args, const std::filesystem::path& dir) { return test::run_hvr(args, dir); }


const char* kIsoScene = R"({"volume": {"phantom": "shepp-logan", "size": 32}, "mode": "iso", "iso": {"value": 0.15},
  "shading": {"model": "phong"}, "camera": {"azimuth": 30, "elevation": 20}, "image": {"width": 48, "height": 40},
  "method": {"name": "shearwarp"}})";

// Packs `text` as a scene, renders it and its .hvrl; the float images must be equal bit for bit:
// the same lists (lossless), the same settings, the same camera around the same domain box, and
// a deterministic renderer.
void expect_packed_scene_renders_the_same(const std::filesystem::path& dir, const std::string& text) {
  const std::string scene = (dir / "scene.json").string(), hvrl = (dir / "scene.hvrl").string();
  std::ofstream(scene) << text;
  const Result pack = run("pack " + scene + " -o " + hvrl + " --stats", dir);
  ASSERT_EQ(pack.code, 0) << pack.err;
  EXPECT_THAT(pack.out, HasSubstr("\"bits_per_voxel\""));
  const std::string a = (dir / "scene.exr").string(), b = (dir / "hvrl.exr").string();
  const Result direct = run("render " + scene + " -o " + a, dir);
  ASSERT_EQ(direct.code, 0) << direct.err;
  const Result packed = run("render " + hvrl + " -o " + b, dir);
  ASSERT_EQ(packed.code, 0) << packed.err;
  EXPECT_TRUE(test::bit_identical(io::read_image(a), io::read_image(b)));
  // No temporary files beside the outputs.
  for (const auto& e : std::filesystem::directory_iterator(dir))
    EXPECT_FALSE(e.path().filename().string().starts_with(".")) << e.path();
}

TEST(HvrlCli, PackedIsoSceneRendersTheSameImage) {
  const auto dir = test::fresh_test_dir("codec");
  expect_packed_scene_renders_the_same(dir, kIsoScene);
  // Settings can change at the client: another view of the same file.
  const Result turned = run("render " + (dir / "scene.hvrl").string() + " --set camera.azimuth=80 -o " + (dir / "turned.png").string(), dir);
  EXPECT_EQ(turned.code, 0) << turned.err;
}

TEST(HvrlCli, PackedLabelledObjectsRenderTheSameImage) {
  const char* labelled = R"({"volume": {"phantom": "shepp-logan", "size": 32},
    "transfer_function": {"points": [[0, 0, 0, 0, 0], [0.15, 0, 0, 0, 0], [0.2, 0.9, 0.7, 0.5, 0.05], [1, 1, 1, 1, 0.9]]},
    "shading": {"model": "phong"}, "camera": {"azimuth": 120, "elevation": -15}, "image": {"width": 40, "height": 48},
    "method": {"name": "shearwarp", "objects": [{"labels": [1, 2], "extract": "iso", "iso": 0.1, "lut": "phong"},
                                                {"range": [0.2, 1.0], "lut": "shaded"}],
               "clip_planes": [{"normal": [1, 0, 0], "offset": 0.1}]}})";
  expect_packed_scene_renders_the_same(test::fresh_test_dir("codec"), labelled);
}

TEST(HvrlCli, PreviewRendersATruncatedFile) {
  const auto dir = test::fresh_test_dir("codec");
  const std::string scene = (dir / "iso.json").string(), hvrl = (dir / "iso.hvrl").string();
  std::ofstream(scene) << kIsoScene;
  const Result pack = run("pack " + scene + " -o " + hvrl + " --stats", dir);
  ASSERT_EQ(pack.code, 0) << pack.err;
  // Cut in the middle of the gradient blocks, the last before the end block.
  const std::uint64_t gradient = nlohmann::json::parse(pack.out)["bytes"]["gradient"].get<std::uint64_t>();
  const std::string bytes = slurp(hvrl);
  ASSERT_GT(gradient, 1000u);
  test::write_file(dir / "cut.hvrl", bytes.substr(0, bytes.size() - gradient / 2));
  const Result full = run("render " + (dir / "cut.hvrl").string() + " -o " + (dir / "cut.png").string(), dir);
  EXPECT_EQ(full.code, 2);
  EXPECT_THAT(full.err, HasSubstr("cut.hvrl: truncated"));
  EXPECT_EQ(lines(full.err), 1) << full.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "cut.png"));
  const Result preview = run("render " + (dir / "cut.hvrl").string() + " --preview -o " + (dir / "preview.png").string(), dir);
  EXPECT_EQ(preview.code, 0) << preview.err;
  EXPECT_TRUE(std::filesystem::exists(dir / "preview.png"));
}

TEST(HvrlCli, BadFilesExitTwoWithOneLineAndNoImage) {
  const auto dir = test::fresh_test_dir("codec");
  const std::string scene = (dir / "iso.json").string(), hvrl = (dir / "iso.hvrl").string();
  std::ofstream(scene) << kIsoScene;
  ASSERT_EQ(run("pack " + scene + " -o " + hvrl + " --channels none", dir).code, 0);
  std::string bytes = slurp(hvrl);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x10);
  test::write_file(dir / "flipped.hvrl", bytes);
  struct Case {
    std::string args, message;
  };
  const std::vector<Case> cases = {
      {"render " + (dir / "flipped.hvrl").string(), "flipped.hvrl: block"},
      {"render " + hvrl, "iso.hvrl: object \"volume\" was packed without its gradient channel"},
      {"render " + (dir / "absent.hvrl").string(), "absent.hvrl: cannot open"},
  };
  for (const Case& c : cases) {
    std::filesystem::remove(dir / "x.png");
    const Result r = run(c.args + " -o " + (dir / "x.png").string(), dir);
    EXPECT_EQ(r.code, 2) << c.args << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.message)) << c.args;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_FALSE(std::filesystem::exists(dir / "x.png")) << c.args;
  }
  // Without gradients, the preview still renders it.
  EXPECT_EQ(run("render " + hvrl + " --preview -o " + (dir / "x.png").string(), dir).code, 0);
}

TEST(HvrlCli, BadSettingsExitTwoWithOneLine) {
  const auto dir = test::fresh_test_dir("codec");
  const std::string scene = (dir / "iso.json").string(), hvrl = (dir / "iso.hvrl").string();
  std::ofstream(scene) << kIsoScene;
  ASSERT_EQ(run("pack " + scene + " -o " + hvrl, dir).code, 0);
  for (const auto& [args, message] : {std::pair{" --method raycast", "renders with shearwarp, not raycast"},
                                      std::pair{" --set camera.zoom=0", "iso.hvrl: camera.zoom"},
                                      std::pair{" --set method.gradient_bits=14", "iso.hvrl: method.gradient_bits"}}) {
    const Result r = run("render " + hvrl + args + " -o " + (dir / "x.png").string(), dir);
    EXPECT_EQ(r.code, 2) << args << ": " << r.err;
    EXPECT_THAT(r.err, HasSubstr(message)) << args;
    EXPECT_EQ(lines(r.err), 1) << r.err;
  }
  const Result preview = run("render " + scene + " --preview -o " + (dir / "x.png").string(), dir);
  EXPECT_EQ(preview.code, 2);
  EXPECT_THAT(preview.err, HasSubstr("--preview is for .hvrl files"));
  EXPECT_FALSE(std::filesystem::exists(dir / "x.png"));
}

TEST(HvrlCli, PackWritesCompleteFilesOrNone) {
  const auto dir = test::fresh_test_dir("codec");
  const std::string scene = (dir / "iso.json").string();
  std::ofstream(scene) << kIsoScene;
  const Result bad = run("pack " + scene + " --set method.slises=3 -o " + (dir / "x.hvrl").string(), dir);
  EXPECT_EQ(bad.code, 2);
  EXPECT_THAT(bad.err, HasSubstr("unknown key \"slises\""));
  EXPECT_FALSE(std::filesystem::exists(dir / "x.hvrl"));
  std::ofstream(dir / "mesh.json") << R"({"mesh": {"phantom": "structured", "size": 4}})";
  const Result mesh = run("pack " + (dir / "mesh.json").string() + " -o " + (dir / "y.hvrl").string(), dir);
  EXPECT_EQ(mesh.code, 2) << mesh.err;
  EXPECT_THAT(mesh.err, HasSubstr("mesh.json: mesh: hvr pack stores the voxel lists of a volume"));
  const Result unwritable = run("pack " + scene + " -o " + (dir / "no" / "such" / "z.hvrl").string(), dir);
  EXPECT_EQ(unwritable.code, 1) << unwritable.err;
  EXPECT_THAT(unwritable.err, HasSubstr("cannot write"));
  // LMIP exists only on shearwarp's value-sorted path, whose lists are not RenderLists.
  const Result lmip = run("pack " + scene + " --set mode=lmip -o " + (dir / "l.hvrl").string(), dir);
  EXPECT_EQ(lmip.code, 2) << lmip.err;
  EXPECT_THAT(lmip.err, HasSubstr("iso.json: mode lmip: the value-sorted path builds lists of its own"));
  const Result extension = run("pack " + scene + " -o " + (dir / "z.png").string(), dir);
  EXPECT_EQ(extension.code, 2);
  EXPECT_THAT(extension.err, HasSubstr("must end in .hvrl"));
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) files += e.path().extension() == ".hvrl";
  EXPECT_EQ(files, 0);
}

}  // namespace
}  // namespace hvr
