// The .hvrl file (docs/hvrl.md): header, blocks, checksums and limits; RenderList copies to coded
// voxels and back; gradients estimated from positions. Coordinates are extraction-grid voxels.
#include "voxellist/codec.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <mutex>

#include <omp.h>
#include <zlib.h>

#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/json_reader.h"
#include "core/memory_budget.h"

namespace hvr::voxellist {

namespace {

using codec::get_u32;
using codec::put_u32;

// Channel ids in block headers, and the order of the body after the positions: what a preview
// needs first, the gradients (most of the bytes, 000 §5.4) last.
enum BlockId : std::uint8_t { kPositionsId = 0, kValueId = 1, kGradientId = 2, kMagnitudeId = 3, kHiddenId = 4, kEndId = 255 };
struct ChannelInfo {
  unsigned bit;
  BlockId id;
  const char* name;
};
constexpr std::array<ChannelInfo, 4> kChannelOrder{{{channel::kValue, kValueId, "value"},
                                                    {channel::kMagnitude, kMagnitudeId, "magnitude"},
                                                    {channel::kHidden, kHiddenId, "hidden"},
                                                    {channel::kGradient, kGradientId, "gradient"}}};

const char* id_name(std::uint8_t id) {
  if (id == kPositionsId) return "positions";
  for (const ChannelInfo& c : kChannelOrder)
    if (c.id == id) return c.name;
  return "end";
}

constexpr char kMagic[8] = {'\x89', 'H', 'V', 'R', 'L', '\r', '\n', '\x1a'};
constexpr std::size_t kFileHeadBytes = 20;    // magic, version, header size, header checksum
constexpr std::size_t kBlockHeaderBytes = 44;  // 40 bytes of fields, then their and the payload's crc32
constexpr std::uint8_t kDeflated = 1;
constexpr std::size_t kMaxHeaderBytes = 16u << 20;
constexpr std::size_t kMaxObjects = 4096;  // shearwarp's limit
// Decoded bytes per voxel: the coded voxels, the three copies (word, value, gradient, magnitude,
// hidden) and the decoders' temporaries.
constexpr std::uint64_t kDecodedBytesPerVoxel = 2 * sizeof(CodedVoxel) + 3 * 13 + 16;

std::uint32_t crc_of(std::string_view a, std::string_view b = {}) {
  uLong crc = crc32(0L, Z_NULL, 0);
  crc = crc32(crc, reinterpret_cast<const Bytef*>(a.data()), static_cast<uInt>(a.size()));
  if (!b.empty()) crc = crc32(crc, reinterpret_cast<const Bytef*>(b.data()), static_cast<uInt>(b.size()));
  return static_cast<std::uint32_t>(crc);
}

struct BlockHeader {
  std::uint8_t id = 0, flags = 0;
  std::uint16_t object = 0;
  codec::Box box;
  std::uint32_t voxels = 0, raw_size = 0, stored_size = 0, crc = 0;
};

std::string block_fields(const BlockHeader& h) {
  std::string out;
  out.push_back(static_cast<char>(h.id));
  out.push_back(static_cast<char>(h.flags));
  out.push_back(static_cast<char>(h.object & 0xFFu));
  out.push_back(static_cast<char>(h.object >> 8));
  for (const int v : {h.box.x0, h.box.y0, h.box.z0, h.box.x1, h.box.y1, h.box.z1}) put_u32(out, static_cast<std::uint32_t>(v));
  put_u32(out, h.voxels);
  put_u32(out, h.raw_size);
  put_u32(out, h.stored_size);
  return out;
}

BlockHeader parse_block(std::string_view in, std::size_t at) {
  BlockHeader h;
  h.id = static_cast<std::uint8_t>(in[at]);
  h.flags = static_cast<std::uint8_t>(in[at + 1]);
  h.object = static_cast<std::uint16_t>(static_cast<unsigned char>(in[at + 2]) | (static_cast<unsigned char>(in[at + 3]) << 8));
  std::array<std::uint32_t, 6> b{};
  for (std::size_t i = 0; i < 6; ++i) b[i] = get_u32(in, at + 4 + 4 * i);
  // Coordinates beyond int are caught as beyond the grid.
  const auto as_int = [](std::uint32_t v) { return v > 0x7FFFFFFFu ? -1 : static_cast<int>(v); };
  h.box = {as_int(b[0]), as_int(b[1]), as_int(b[2]), as_int(b[3]), as_int(b[4]), as_int(b[5])};
  h.voxels = get_u32(in, at + 28);
  h.raw_size = get_u32(in, at + 32);
  h.stored_size = get_u32(in, at + 36);
  h.crc = get_u32(in, at + 40);
  return h;
}

std::uint64_t key_of(const CodedVoxel& v) { return (static_cast<std::uint64_t>(v.z) << 32) | (static_cast<std::uint64_t>(v.y) << 16) | v.x; }
bool by_position(const CodedVoxel& a, const CodedVoxel& b) { return key_of(a) < key_of(b); }

// The bucket table object_from_voxels builds per object: slices x tiles of each copy.
std::uint64_t entry_table_bytes(const Grid& grid) {
  std::uint64_t bytes = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const std::array<int, 3> axes = copy_axes(axis);
    const auto tiles = [](int n) { return static_cast<std::uint64_t>((n + kTile - 1) / kTile); };
    bytes += 4 * (static_cast<std::uint64_t>(grid.dims[axes[2]]) * tiles(grid.dims[axes[0]]) * tiles(grid.dims[axes[1]]) + 1);
  }
  return bytes;
}

int thread_count(int threads) { return threads > 0 ? threads : omp_get_max_threads(); }

// Runs body(i) for i in [0, n) in parallel; the exception of the lowest failing i is rethrown, so
// the message does not depend on the thread count.
template <class F>
void parallel_for(std::size_t n, int threads, F&& body) {
  std::vector<std::exception_ptr> failures(n);
#pragma omp parallel for schedule(dynamic, 1) num_threads(thread_count(threads))
  for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(n); ++i) {
    try {
      body(static_cast<std::size_t>(i));
    } catch (...) {
      failures[static_cast<std::size_t>(i)] = std::current_exception();
    }
  }
  for (const auto& f : failures)
    if (f) std::rethrow_exception(f);
}

}  // namespace

std::string channel_names(unsigned channels) {
  std::string out;
  for (const ChannelInfo& c : kChannelOrder)
    if (channels & c.bit) {
      // Appending, not "," + name: GCC 12 reports a false -Wrestrict for that at -O2.
      if (!out.empty()) out += ',';
      out += c.name;
    }
  return out.empty() ? "none" : out;
}

unsigned parse_channels(std::string_view text, std::string_view what) {
  unsigned out = 0;
  std::size_t at = 0;
  while (at <= text.size()) {
    const std::size_t comma = std::min(text.find(',', at), text.size());
    const std::string_view name = text.substr(at, comma - at);
    bool known = false;
    if (name == "all") out |= channel::kAll, known = true;
    if (name == "none") known = true;
    for (const ChannelInfo& c : kChannelOrder)
      if (name == c.name) out |= c.bit, known = true;
    if (!known)
      throw InputError(std::string(what) + ": unknown channel \"" + std::string(name) +
                       "\" (known: value, gradient, magnitude, hidden, all, none)");
    at = comma + 1;
  }
  return out;
}

// ------------------------------------------------------------------------------------------------

std::vector<CodedVoxel> object_voxels(const ExtractedObject& object) {
  std::vector<CodedVoxel> out;
  // Copy 2 (w = z, u = x, v = y) gives every channel but the other copies' occlusion bytes.
  const RenderList& z_copy = object.copies[2];
  out.reserve(z_copy.size());
  for (const RenderListEntry& e : z_copy.entries)
    for (std::uint32_t n = e.first; n < e.last_in_slice; ++n) {
      CodedVoxel v;
      v.x = static_cast<std::uint16_t>(e.offset_u + Packed::u(z_copy.words[n]));
      v.y = static_cast<std::uint16_t>(e.offset_v + Packed::v(z_copy.words[n]));
      v.z = static_cast<std::uint16_t>(e.slice);
      v.value = z_copy.attributes.value[n];
      v.gradient = z_copy.attributes.gradient[n];
      v.magnitude = z_copy.attributes.magnitude[n];
      v.hidden = static_cast<std::uint32_t>(z_copy.attributes.hidden[n]) << 16;
      out.push_back(v);
    }
  std::sort(out.begin(), out.end(), by_position);
  for (int axis = 0; axis < 2; ++axis) {
    const RenderList& copy = object.copies[static_cast<std::size_t>(axis)];
    const std::array<int, 3> axes = copy_axes(axis);
    std::vector<std::pair<std::uint64_t, std::uint8_t>> bytes;
    bytes.reserve(copy.size());
    for (const RenderListEntry& e : copy.entries)
      for (std::uint32_t n = e.first; n < e.last_in_slice; ++n) {
        std::array<int, 3> p{};
        p[static_cast<std::size_t>(axes[0])] = e.offset_u + static_cast<int>(Packed::u(copy.words[n]));
        p[static_cast<std::size_t>(axes[1])] = e.offset_v + static_cast<int>(Packed::v(copy.words[n]));
        p[static_cast<std::size_t>(axes[2])] = e.slice;
        CodedVoxel at;
        at.x = static_cast<std::uint16_t>(p[0]);
        at.y = static_cast<std::uint16_t>(p[1]);
        at.z = static_cast<std::uint16_t>(p[2]);
        bytes.push_back({key_of(at), copy.attributes.hidden[n]});
      }
    std::sort(bytes.begin(), bytes.end());
    HVR_CHECK_EQ(bytes.size(), out.size());
    for (std::size_t i = 0; i < out.size(); ++i) {
      HVR_CHECK_EQ(bytes[i].first, key_of(out[i]));
      out[i].hidden |= static_cast<std::uint32_t>(bytes[i].second) << (8 * axis);
    }
  }
  return out;
}

// The copies as extract.cpp's build_copy makes them: the voxels bucketed by (slice, tile) in
// (z, y, x) order, so each entry is sorted by (v, u); the word carries the 12-bit value until a
// LUT mode rewrites it.
ExtractedObject object_from_voxels(std::vector<CodedVoxel> voxels, const Grid& grid, std::uint16_t index,
                                   float max_magnitude, bool cluster_culling) {
  check_memory(entry_table_bytes(grid), "hvrl: the RenderList tables of the grid");
  std::sort(voxels.begin(), voxels.end(), by_position);
  ExtractedObject object;
  object.voxels = voxels.size();
  object.max_magnitude = max_magnitude;
  object.cluster_culling = cluster_culling;
  for (int axis = 0; axis < 3; ++axis) {
    RenderList& list = object.copies[static_cast<std::size_t>(axis)];
    list.axis = axis;
    const std::array<int, 3> axes = copy_axes(axis);
    list.u_axis = axes[0];
    list.v_axis = axes[1];
    const int nu = grid.dims[axes[0]], nv = grid.dims[axes[1]], nw = grid.dims[axes[2]];
    const int tiles_u = (nu + kTile - 1) / kTile, tiles_v = (nv + kTile - 1) / kTile;
    const std::size_t keys = static_cast<std::size_t>(nw) * static_cast<std::size_t>(tiles_u) * static_cast<std::size_t>(tiles_v);
    const auto key_for = [&](const std::array<int, 3>& p) {
      return (static_cast<std::size_t>(p[static_cast<std::size_t>(axes[2])]) * static_cast<std::size_t>(tiles_v) +
              static_cast<std::size_t>(p[static_cast<std::size_t>(axes[1])] / kTile)) * static_cast<std::size_t>(tiles_u) +
             static_cast<std::size_t>(p[static_cast<std::size_t>(axes[0])] / kTile);
    };
    std::vector<std::uint32_t> start(keys + 1, 0);
    for (const CodedVoxel& v : voxels) ++start[key_for({v.x, v.y, v.z}) + 1];
    for (std::size_t n = 0; n < keys; ++n) start[n + 1] += start[n];
    list.resize(voxels.size());
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (const CodedVoxel& v : voxels) {
      const std::array<int, 3> p{v.x, v.y, v.z};
      list.store(fill[key_for(p)]++, static_cast<unsigned>(p[static_cast<std::size_t>(axes[0])]),
                 static_cast<unsigned>(p[static_cast<std::size_t>(axes[1])]), v.value, v.gradient, v.magnitude, v.hidden);
    }
    append_tile_entries(list, start, nw, tiles_u, tiles_v, index);
  }
  return object;
}

// ------------------------------------------------------------------------------------------------

namespace {

// Eigenvector of the smallest eigenvalue of a symmetric 3 x 3 matrix (cyclic Jacobi), and the
// eigenvalues in increasing order.
glm::dvec3 smallest_eigenvector(glm::dmat3 a, glm::dvec3& eigenvalues) {
  glm::dmat3 v(1.0);
  for (int sweep = 0; sweep < 32; ++sweep) {
    const double off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    if (off < 1e-24) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (std::abs(a[p][q]) < 1e-300) continue;
        const double theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        // a <- J^T a J, v <- v J, J the rotation in the (p, q) plane.
        for (int k = 0; k < 3; ++k) {
          const double akp = a[k][p], akq = a[k][q];
          a[k][p] = c * akp - s * akq;
          a[k][q] = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {
          const double apk = a[p][k], aqk = a[q][k];
          a[p][k] = c * apk - s * aqk;
          a[q][k] = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {
          const double vkp = v[k][p], vkq = v[k][q];
          v[k][p] = c * vkp - s * vkq;
          v[k][q] = s * vkp + c * vkq;
        }
      }
  }
  std::array<int, 3> order{0, 1, 2};
  std::sort(order.begin(), order.end(), [&](int i, int j) { return a[i][i] < a[j][j]; });
  eigenvalues = glm::dvec3(a[order[0]][order[0]], a[order[1]][order[1]], a[order[2]][order[2]]);
  return glm::dvec3(v[0][order[0]], v[1][order[0]], v[2][order[0]]);
}

}  // namespace

std::vector<std::uint16_t> estimate_gradient_codes(const std::vector<CodedVoxel>& voxels, const GradientCodec& codec,
                                                   int threads) {
  std::vector<std::uint16_t> codes(voxels.size(), GradientCodec::kZero);
  if (voxels.empty()) return codes;
  constexpr int kRadius = 2;  // the thesis's filter size 5
  glm::ivec3 lo(65535), hi(0);
  for (const CodedVoxel& v : voxels) {
    lo = glm::min(lo, glm::ivec3(v.x, v.y, v.z));
    hi = glm::max(hi, glm::ivec3(v.x, v.y, v.z));
  }
  const std::int64_t nx = hi.x - lo.x + 2 * kRadius + 1, ny = hi.y - lo.y + 2 * kRadius + 1, nz = hi.z - lo.z + 2 * kRadius + 1;
  const std::uint64_t cells = static_cast<std::uint64_t>(nx * ny * nz);
  check_memory(cells / 8 + 8, "hvrl preview: the occupancy of an object's box");
  std::vector<std::uint64_t> bits(static_cast<std::size_t>(cells / 64 + 1), 0);
  const auto cell = [&](std::int64_t x, std::int64_t y, std::int64_t z) {
    return static_cast<std::uint64_t>(((z - lo.z + kRadius) * ny + (y - lo.y + kRadius)) * nx + (x - lo.x + kRadius));
  };
  for (const CodedVoxel& v : voxels) {
    const std::uint64_t c = cell(v.x, v.y, v.z);
    bits[c / 64] |= std::uint64_t{1} << (c % 64);
  }
#pragma omp parallel for schedule(static) num_threads(thread_count(threads))
  for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(voxels.size()); ++i) {
    const CodedVoxel& v = voxels[static_cast<std::size_t>(i)];
    double n = 0.0;
    glm::dvec3 sum(0.0);
    glm::dmat3 outer(0.0);
    for (int dz = -kRadius; dz <= kRadius; ++dz)
      for (int dy = -kRadius; dy <= kRadius; ++dy)
        for (int dx = -kRadius; dx <= kRadius; ++dx) {
          const std::uint64_t c = cell(v.x + dx, v.y + dy, v.z + dz);
          if (!((bits[c / 64] >> (c % 64)) & 1u)) continue;
          const glm::dvec3 d(dx, dy, dz);
          n += 1.0;
          sum += d;
          outer += glm::outerProduct(d, d);
        }
    if (n < 4.0) continue;  // too few to fit a plane
    const glm::dvec3 centroid = sum / n;
    const glm::dmat3 covariance = outer / n - glm::outerProduct(centroid, centroid);
    glm::dvec3 lambda;
    glm::dvec3 normal = smallest_eigenvector(covariance, lambda);
    // No dominant plane (a full neighbourhood inside a solid object, or a line): no direction.
    if (!(lambda.z > 1e-9) || lambda.x > 0.6 * lambda.y) continue;
    if (glm::dot(normal, centroid) < 0.0) normal = -normal;  // toward the object, as a gradient into it
    codes[static_cast<std::size_t>(i)] = codec.encode(glm::vec3(normal));
  }
  return codes;
}

// ------------------------------------------------------------------------------------------------

std::string encode_hvrl(const Hvrl& file, const HvrlWriteOptions& options, HvrlSizes* sizes) {
  HVR_CHECK(file.gradient_bits == 12 || file.gradient_bits == 14);
  HVR_CHECK(file.objects.size() <= kMaxObjects);
  HVR_CHECK(options.block_voxels > 0);
  // The blocks: whole slices of one object, at least block_voxels voxels each.
  struct Plan {
    std::size_t object, begin, end;
    codec::Box box;
  };
  std::vector<Plan> plans;
  std::vector<std::size_t> blocks_of(file.objects.size(), 0);
  for (std::size_t o = 0; o < file.objects.size(); ++o) {
    const std::vector<CodedVoxel>& v = file.objects[o].voxels;
    for (std::size_t i = 0; i < v.size(); ++i) {
      HVR_CHECK(v[i].x < file.grid.dims.x && v[i].y < file.grid.dims.y && v[i].z < file.grid.dims.z);
      if (i > 0) HVR_CHECK(by_position(v[i - 1], v[i]));
    }
    std::size_t begin = 0;
    while (begin < v.size()) {
      std::size_t end = begin;
      while (end < v.size() && (end - begin < options.block_voxels || v[end].z == v[end - 1].z)) ++end;
      Plan p{o, begin, end, {}};
      p.box = {v[begin].x, v[begin].y, v[begin].z, v[begin].x, v[begin].y, v[end - 1].z};
      for (std::size_t i = begin; i < end; ++i) {
        p.box.x0 = std::min<int>(p.box.x0, v[i].x);
        p.box.x1 = std::max<int>(p.box.x1, v[i].x);
        p.box.y0 = std::min<int>(p.box.y0, v[i].y);
        p.box.y1 = std::max<int>(p.box.y1, v[i].y);
      }
      plans.push_back(p);
      ++blocks_of[o];
      begin = end;
    }
  }
  // Per plan: the payload of each block id, as stored, with its flags and raw size.
  struct Encoded {
    std::string stored;
    std::uint32_t raw_size = 0;
    std::uint8_t flags = 0;
  };
  std::vector<std::array<Encoded, 5>> encoded(plans.size());
  std::vector<codec::PositionStreams> streams(plans.size());
  parallel_for(plans.size(), options.threads, [&](std::size_t b) {
    const Plan& p = plans[b];
    const HvrlObject& object = file.objects[p.object];
    const std::span<const CodedVoxel> voxels(object.voxels.data() + p.begin, p.end - p.begin);
    std::vector<std::uint32_t> order;
    std::array<std::string, 5> raw;
    raw[kPositionsId] = codec::encode_positions(voxels, p.box, order, &streams[b]);
    std::vector<CodedVoxel> coded(order.size());
    for (std::size_t i = 0; i < order.size(); ++i) coded[i] = voxels[order[i]];
    const std::vector<std::int32_t> predictors = codec::spatial_predictors(coded);
    if (object.channels & channel::kValue) {
      std::vector<std::uint16_t> values(order.size());
      for (std::size_t i = 0; i < order.size(); ++i) values[i] = voxels[order[i]].value;
      raw[kValueId] = codec::encode_values(values, predictors);
    }
    if (object.channels & channel::kGradient) {
      std::vector<std::uint16_t> codes(order.size());
      for (std::size_t i = 0; i < order.size(); ++i) codes[i] = voxels[order[i]].gradient;
      raw[kGradientId] = codec::encode_gradients(codes, predictors, file.gradient_bits);
    }
    if (object.channels & channel::kMagnitude) {
      std::vector<float> m(order.size());
      for (std::size_t i = 0; i < order.size(); ++i) m[i] = voxels[order[i]].magnitude;
      raw[kMagnitudeId] = codec::encode_magnitudes(m, predictors);
    }
    if (object.channels & channel::kHidden) {
      std::vector<std::uint32_t> h(order.size());
      for (std::size_t i = 0; i < order.size(); ++i) h[i] = voxels[order[i]].hidden;
      raw[kHiddenId] = codec::encode_hidden(h, predictors);
    }
    for (std::size_t id = 0; id < raw.size(); ++id) {
      Encoded& e = encoded[b][id];
      e.raw_size = static_cast<std::uint32_t>(raw[id].size());
      std::string packed = codec::deflate(raw[id]);
      if (packed.size() < raw[id].size()) {
        e.stored = std::move(packed);
        e.flags = kDeflated;
      } else {
        e.stored = std::move(raw[id]);
      }
    }
  });

  nlohmann::json objects = nlohmann::json::array();
  for (std::size_t o = 0; o < file.objects.size(); ++o) {
    const HvrlObject& object = file.objects[o];
    HVR_CHECK(!object.cluster_culling || (object.channels & channel::kHidden));
    nlohmann::json names = nlohmann::json::array();
    for (const ChannelInfo& c : kChannelOrder)
      if (object.channels & c.bit) names.push_back(c.name);
    objects.push_back({{"name", object.name},
                       {"criterion", object.criterion},
                       {"voxels", object.voxels.size()},
                       {"blocks", blocks_of[o]},
                       {"channels", names},
                       {"max_magnitude", object.max_magnitude},
                       {"cluster_culling", object.cluster_culling}});
  }
  const Grid& g = file.grid;
  const nlohmann::json header = {
      {"scene", file.scene},
      {"domain", {{"lo", {file.domain_lo.x, file.domain_lo.y, file.domain_lo.z}}, {"hi", {file.domain_hi.x, file.domain_hi.y, file.domain_hi.z}}}},
      {"grid", {{"dims", {g.dims.x, g.dims.y, g.dims.z}}, {"spacing", g.spacing}, {"origin", {g.origin.x, g.origin.y, g.origin.z}},
                {"resampled", g.resampled}}},
      {"gradient_bits", file.gradient_bits},
      {"objects", objects}};
  const std::string text = header.dump();
  HVR_CHECK(text.size() <= kMaxHeaderBytes);

  std::string out(kMagic, sizeof kMagic);
  std::string head;
  put_u32(head, kHvrlVersion);
  put_u32(head, static_cast<std::uint32_t>(text.size()));
  out += head;
  put_u32(out, crc_of(head, text));
  out += text;
  HvrlSizes s;
  s.header = out.size();
  const auto append = [&](BlockHeader h, const std::string& payload) {
    h.stored_size = static_cast<std::uint32_t>(payload.size());
    const std::string fields = block_fields(h);
    out += fields;
    put_u32(out, crc_of(fields, payload));
    out += payload;
    s.block_headers += kBlockHeaderBytes;
    ++s.blocks;
  };
  const auto block_for = [&](std::size_t b, BlockId id) {
    const Plan& p = plans[b];
    const Encoded& e = encoded[b][id];
    BlockHeader h;
    h.id = id;
    h.flags = e.flags;
    h.object = static_cast<std::uint16_t>(p.object);
    h.box = p.box;
    h.voxels = static_cast<std::uint32_t>(p.end - p.begin);
    h.raw_size = e.raw_size;
    append(h, e.stored);
    std::uint64_t& bucket = id == kPositionsId ? s.positions : id == kValueId ? s.value : id == kGradientId ? s.gradient
                          : id == kMagnitudeId ? s.magnitude : s.hidden;
    bucket += e.stored.size();
  };
  for (std::size_t b = 0; b < plans.size(); ++b) block_for(b, kPositionsId);
  for (const ChannelInfo& c : kChannelOrder)
    for (std::size_t b = 0; b < plans.size(); ++b)
      if (file.objects[plans[b].object].channels & c.bit) block_for(b, c.id);
  BlockHeader end;
  end.id = kEndId;
  append(end, "");
  s.total = out.size();
  for (const HvrlObject& o : file.objects) s.voxels += o.voxels.size();
  for (const codec::PositionStreams& p : streams) {
    s.position_stream += p.position;
    s.length_stream += p.length;
    s.step_stream += p.step;
    s.control_stream += p.control;
  }
  if (sizes) *sizes = s;
  return out;
}

// ------------------------------------------------------------------------------------------------

namespace {

glm::dvec3 read_vec3(JsonReader& r, std::string_view key) {
  const nlohmann::json& j = r.raw(key);
  if (!j.is_array() || j.size() != 3) r.fail(key, "expected [x, y, z]");
  glm::dvec3 v;
  for (int i = 0; i < 3; ++i) {
    const nlohmann::json& e = j[static_cast<std::size_t>(i)];
    if (!e.is_number() || !std::isfinite(e.get<double>())) r.fail(key, "expected three finite numbers");
    v[i] = e.get<double>();
  }
  return v;
}

std::uint64_t read_count(JsonReader& r, std::string_view key, std::uint64_t limit) {
  const nlohmann::json& j = r.raw(key);
  if (!j.is_number_unsigned()) r.fail(key, "expected a non-negative integer");
  const std::uint64_t v = j.get<std::uint64_t>();
  if (v > limit) r.fail(key, std::to_string(v) + " is more than " + std::to_string(limit));
  return v;
}

struct ObjectPlan {
  std::uint64_t voxels = 0, blocks = 0;
};

Hvrl read_header(const nlohmann::json& doc, const std::string& file, std::vector<ObjectPlan>& plans) {
  Hvrl out;
  JsonReader root(doc, file, "header");
  const nlohmann::json& scene = root.raw("scene");
  if (!scene.is_object()) root.fail("scene", "expected the scene settings (an object)");
  out.scene = scene;
  {
    JsonReader d = root.object("domain");
    out.domain_lo = read_vec3(d, "lo");
    out.domain_hi = read_vec3(d, "hi");
    if (glm::any(glm::greaterThan(out.domain_lo, out.domain_hi))) d.fail("hi", "is below lo");
    d.finish();
  }
  {
    JsonReader g = root.object("grid");
    const nlohmann::json& dims = g.raw("dims");
    if (!dims.is_array() || dims.size() != 3) g.fail("dims", "expected [x, y, z]");
    for (int i = 0; i < 3; ++i) {
      const nlohmann::json& e = dims[static_cast<std::size_t>(i)];
      if (!e.is_number_unsigned() || e.get<std::uint64_t>() < 1 || e.get<std::uint64_t>() > 65535)
        g.fail("dims", "expected three integers in [1, 65535]");
      out.grid.dims[i] = static_cast<int>(e.get<std::uint64_t>());
    }
    out.grid.spacing = g.number("spacing", 0.0, 1e-300, 1e300);
    if (!(out.grid.spacing > 0.0)) g.fail("spacing", "must be positive");
    out.grid.origin = read_vec3(g, "origin");
    out.grid.resampled = g.boolean("resampled", false);
    g.finish();
  }
  out.gradient_bits = root.integer("gradient_bits", 12, 12, 14);
  if (out.gradient_bits != 12 && out.gradient_bits != 14) root.fail("gradient_bits", "must be 12 or 14");
  const nlohmann::json& objects = root.raw("objects");
  if (!objects.is_array()) root.fail("objects", "expected an array");
  if (objects.size() > kMaxObjects) root.fail("objects", "more than 4096 objects");
  const std::uint64_t cells = static_cast<std::uint64_t>(out.grid.dims.x) * static_cast<std::uint64_t>(out.grid.dims.y) *
                              static_cast<std::uint64_t>(out.grid.dims.z);
  for (std::size_t i = 0; i < objects.size(); ++i) {
    JsonReader o(objects[i], file, "header.objects[" + std::to_string(i) + "]");
    HvrlObject object;
    object.name = o.string("name", "");
    object.criterion = o.choice("criterion", "all", {"all", "iso", "gradient"});
    ObjectPlan plan;
    plan.voxels = read_count(o, "voxels", std::min<std::uint64_t>(cells, 0xFFFFFFFFu));
    plan.blocks = read_count(o, "blocks", plan.voxels);
    if ((plan.voxels == 0) != (plan.blocks == 0)) o.fail("blocks", "must be 0 exactly when the object has no voxels");
    const nlohmann::json& names = o.raw("channels");
    if (!names.is_array()) o.fail("channels", "expected an array of channel names");
    for (const nlohmann::json& n : names) {
      if (!n.is_string()) o.fail("channels", "expected an array of channel names");
      const unsigned bit = parse_channels(n.get<std::string>(), file + ": header.objects[" + std::to_string(i) + "].channels");
      if (bit == 0 || bit == channel::kAll || (object.channels & bit)) o.fail("channels", "lists \"" + n.get<std::string>() + "\" wrongly");
      object.channels |= bit;
    }
    object.max_magnitude = static_cast<float>(o.number("max_magnitude", 0.0, 0.0, 3.0e38));
    object.cluster_culling = o.boolean("cluster_culling", false);
    if (object.cluster_culling && !(object.channels & channel::kHidden))
      o.fail("cluster_culling", "needs the hidden channel");
    o.finish();
    out.objects.push_back(std::move(object));
    plans.push_back(plan);
  }
  root.finish();
  return out;
}

}  // namespace

Hvrl decode_hvrl(std::string_view bytes, const std::string& file, const HvrlReadOptions& options) {
  const auto fail = [&](const std::string& what) { throw InputError(file + ": " + what); };
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    fail("not a .hvrl file (wrong signature)");
  if (bytes.size() < kFileHeadBytes) fail("truncated: the file head ends early");
  const std::uint32_t version = get_u32(bytes, 8);
  if (version != kHvrlVersion)
    fail("format version " + std::to_string(version) + "; this hvr reads version " + std::to_string(kHvrlVersion));
  const std::uint32_t header_size = get_u32(bytes, 12);
  if (header_size > kMaxHeaderBytes) fail("the header claims " + std::to_string(header_size) + " bytes (at most 16 MiB)");
  if (header_size > bytes.size() - kFileHeadBytes)
    fail("truncated: the header claims " + std::to_string(header_size) + " bytes, " +
         std::to_string(bytes.size() - kFileHeadBytes) + " follow");
  const std::string_view text = bytes.substr(kFileHeadBytes, header_size);
  if (crc_of(bytes.substr(8, 8), text) != get_u32(bytes, 16)) fail("the header's checksum does not match (corrupt file)");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    fail(std::string("the header is not valid JSON: ") + e.what());
  }
  std::vector<ObjectPlan> plans;
  Hvrl out = read_header(doc, file, plans);
  std::uint64_t total = 0;
  for (const ObjectPlan& p : plans) total += p.voxels;
  check_memory(total * kDecodedBytesPerVoxel, file + ": the voxel lists of " + std::to_string(total) + " voxels");
  check_memory(entry_table_bytes(out.grid) * out.objects.size(), file + ": the RenderList tables of the grid");

  // The blocks, in the file's order: every object's positions, then each channel.
  struct Block {
    BlockHeader h;
    std::string_view payload;
    std::size_t index;  // in the file, for messages
  };
  std::vector<std::vector<Block>> positions(out.objects.size());
  std::vector<std::array<std::vector<Block>, 5>> attributes(out.objects.size());
  std::size_t at = kFileHeadBytes + header_size, index = 0;
  const auto describe = [&](std::size_t i, std::uint8_t id, std::size_t object) {
    return "block " + std::to_string(i) + " (" + id_name(id) + (id == kEndId ? "" : " of object \"" + out.objects[object].name + "\"") + ")";
  };
  const auto next_block = [&](std::uint8_t id, std::size_t object) {
    const std::string what = describe(index, id, object);
    if (bytes.size() - at < kBlockHeaderBytes) fail("truncated: " + what + " is missing or ends early");
    const BlockHeader h = parse_block(bytes, at);
    if (h.stored_size > bytes.size() - at - kBlockHeaderBytes) fail("truncated: " + what + " ends early");
    const std::string_view payload = bytes.substr(at + kBlockHeaderBytes, h.stored_size);
    if (crc_of(bytes.substr(at, kBlockHeaderBytes - 4), payload) != h.crc) fail(what + ": checksum does not match (corrupt file)");
    if (h.id != id || (id != kEndId && h.object != object))
      fail(what + ": found a block of " + id_name(h.id) + " of object " + std::to_string(h.object) + " instead");
    if ((h.flags & ~kDeflated) != 0) fail(what + ": unknown flags " + std::to_string(h.flags));
    // What an encoder can write for the block's voxels: a few dozen bytes each at worst, plus the
    // code tables and a chain count per slice.
    const std::uint64_t slices = h.box.z0 >= 0 && h.box.z1 >= h.box.z0 ? static_cast<std::uint64_t>(h.box.z1 - h.box.z0) + 1 : 0;
    if (h.raw_size > 64 * std::uint64_t{h.voxels} + 16 * slices + 65536)
      fail(what + ": claims " + std::to_string(h.raw_size) + " bytes for " + std::to_string(h.voxels) + " voxels");
    if (!(h.flags & kDeflated) && h.stored_size != h.raw_size) fail(what + ": stored and raw sizes differ in an undeflated block");
    at += kBlockHeaderBytes + h.stored_size;
    return Block{h, payload, index++};
  };
  for (std::size_t o = 0; o < out.objects.size(); ++o) {
    std::uint64_t voxels = 0;
    int previous_z = -1;
    for (std::uint64_t k = 0; k < plans[o].blocks; ++k) {
      const Block b = next_block(kPositionsId, o);
      const codec::Box& x = b.h.box;
      const std::string what = describe(b.index, kPositionsId, o);
      if (x.x0 < 0 || x.y0 < 0 || x.z0 < 0 || x.x0 > x.x1 || x.y0 > x.y1 || x.z0 > x.z1 || x.x1 >= out.grid.dims.x ||
          x.y1 >= out.grid.dims.y || x.z1 >= out.grid.dims.z)
        fail(what + ": its box is empty or outside the grid");
      if (x.z0 <= previous_z) fail(what + ": its slices overlap the previous block's");
      previous_z = x.z1;
      const std::uint64_t cells = static_cast<std::uint64_t>(x.x1 - x.x0 + 1) * static_cast<std::uint64_t>(x.y1 - x.y0 + 1) *
                                  static_cast<std::uint64_t>(x.z1 - x.z0 + 1);
      if (b.h.voxels == 0 || b.h.voxels > cells) fail(what + ": " + std::to_string(b.h.voxels) + " voxels do not fit its box");
      voxels += b.h.voxels;
      if (voxels > plans[o].voxels) fail(what + ": the blocks hold more voxels than the header says");
      positions[o].push_back(b);
    }
    if (voxels != plans[o].voxels)
      fail("object \"" + out.objects[o].name + "\": its blocks hold " + std::to_string(voxels) + " voxels, the header says " +
           std::to_string(plans[o].voxels));
  }
  for (const ChannelInfo& c : kChannelOrder) {
    if (options.preview && c.id == kGradientId) break;
    for (std::size_t o = 0; o < out.objects.size(); ++o) {
      if (!(out.objects[o].channels & c.bit)) continue;
      for (const Block& p : positions[o]) {
        const Block b = next_block(c.id, o);
        const codec::Box& x = b.h.box;
        const codec::Box& y = p.h.box;
        if (x.x0 != y.x0 || x.y0 != y.y0 || x.z0 != y.z0 || x.x1 != y.x1 || x.y1 != y.y1 || x.z1 != y.z1 || b.h.voxels != p.h.voxels)
          fail(describe(b.index, c.id, o) + ": does not match the slices of position block " + std::to_string(p.index));
        attributes[o][c.id].push_back(b);
      }
    }
  }
  if (!options.preview) {
    next_block(kEndId, 0);
    if (at != bytes.size()) fail(std::to_string(bytes.size() - at) + " bytes after the end block");
  }

  // Decoding, a position block and its channels at a time.
  struct Job {
    std::size_t object, block;
  };
  std::vector<Job> jobs;
  for (std::size_t o = 0; o < out.objects.size(); ++o)
    for (std::size_t k = 0; k < positions[o].size(); ++k) jobs.push_back({o, k});
  std::vector<std::vector<CodedVoxel>> decoded(jobs.size());
  parallel_for(jobs.size(), options.threads, [&](std::size_t j) {
    const std::size_t o = jobs[j].object, k = jobs[j].block;
    const auto payload_of = [&](const Block& b) {
      try {
        return (b.h.flags & kDeflated) ? codec::inflate(b.payload, b.h.raw_size) : std::string(b.payload);
      } catch (const InputError& e) {
        fail(describe(b.index, b.h.id, o) + ": " + e.what());
      }
      return std::string();
    };
    const auto decode = [&](const Block& b, auto&& f) {
      const std::string raw = payload_of(b);
      try {
        f(std::string_view(raw), static_cast<std::size_t>(b.h.voxels));
      } catch (const InputError& e) {
        fail(describe(b.index, b.h.id, o) + ": " + e.what());
      }
    };
    const Block& p = positions[o][k];
    std::vector<CodedVoxel>& v = decoded[j];
    decode(p, [&](std::string_view raw, std::size_t n) { v = codec::decode_positions(raw, p.h.box, n); });
    const std::vector<std::int32_t> predictors = codec::spatial_predictors(v);
    const auto channel_block = [&](BlockId id) -> const Block* {
      return attributes[o][id].empty() ? nullptr : &attributes[o][id][k];
    };
    if (const Block* b = channel_block(kValueId))
      decode(*b, [&](std::string_view raw, std::size_t n) {
        const std::vector<std::uint16_t> a = codec::decode_values(raw, predictors);
        for (std::size_t i = 0; i < n; ++i) v[i].value = a[i];
      });
    if (const Block* b = channel_block(kMagnitudeId))
      decode(*b, [&](std::string_view raw, std::size_t n) {
        const std::vector<float> a = codec::decode_magnitudes(raw, predictors);
        for (std::size_t i = 0; i < n; ++i) v[i].magnitude = a[i];
      });
    if (const Block* b = channel_block(kHiddenId))
      decode(*b, [&](std::string_view raw, std::size_t n) {
        const std::vector<std::uint32_t> a = codec::decode_hidden(raw, predictors);
        for (std::size_t i = 0; i < n; ++i) v[i].hidden = a[i];
      });
    if (const Block* b = channel_block(kGradientId))
      decode(*b, [&](std::string_view raw, std::size_t n) {
        const std::vector<std::uint16_t> a = codec::decode_gradients(raw, predictors, out.gradient_bits);
        for (std::size_t i = 0; i < n; ++i) v[i].gradient = a[i];
      });
    std::sort(v.begin(), v.end(), by_position);
  });
  for (std::size_t j = 0; j < jobs.size(); ++j) {
    std::vector<CodedVoxel>& dst = out.objects[jobs[j].object].voxels;
    dst.insert(dst.end(), decoded[j].begin(), decoded[j].end());
    std::vector<CodedVoxel>().swap(decoded[j]);
  }
  if (options.preview) {
    const GradientCodec codec(out.gradient_bits);
    for (HvrlObject& o : out.objects) {
      const std::vector<std::uint16_t> codes = estimate_gradient_codes(o.voxels, codec, options.threads);
      for (std::size_t i = 0; i < codes.size(); ++i) o.voxels[i].gradient = codes[i];
    }
    out.gradients_estimated = true;
  }
  return out;
}

Hvrl read_hvrl(const std::filesystem::path& path, const HvrlReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open the file");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw InputError(path.string() + ": cannot read the file");
  check_memory(static_cast<std::uint64_t>(size), path.string() + ": the file's bytes");
  in.seekg(0);
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), size);
  if (!in) throw InputError(path.string() + ": cannot read the file");
  return decode_hvrl(bytes, path.string(), options);
}

void write_hvrl(const std::filesystem::path& path, const std::string& bytes) { io::write_text_atomic(path, bytes); }

Extraction hvrl_extraction(const Hvrl& file, int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  Extraction ex;
  ex.grid = file.grid;
  ex.objects.resize(file.objects.size());
  parallel_for(file.objects.size(), threads, [&](std::size_t o) {
    const HvrlObject& object = file.objects[o];
    ex.objects[o] = object_from_voxels(object.voxels, file.grid, static_cast<std::uint16_t>(o), object.max_magnitude,
                                       object.cluster_culling && (object.channels & channel::kHidden));
  });
  ex.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return ex;
}

void codec::repair_checksums(std::string& bytes) {
  if (bytes.size() < kFileHeadBytes || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0) return;
  const std::uint32_t header_size = get_u32(bytes, 12);
  if (header_size > bytes.size() - kFileHeadBytes) return;
  const auto overwrite = [&](std::size_t at, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) bytes[at + static_cast<std::size_t>(i)] = static_cast<char>((v >> (8 * i)) & 0xFFu);
  };
  const std::string_view all(bytes);
  overwrite(16, crc_of(all.substr(8, 8), all.substr(kFileHeadBytes, header_size)));
  std::size_t at = kFileHeadBytes + header_size;
  while (bytes.size() - at >= kBlockHeaderBytes) {
    const BlockHeader h = parse_block(bytes, at);
    if (h.stored_size > bytes.size() - at - kBlockHeaderBytes) return;
    const std::string_view view(bytes);
    overwrite(at + 40, crc_of(view.substr(at, kBlockHeaderBytes - 4), view.substr(at + kBlockHeaderBytes, h.stored_size)));
    at += kBlockHeaderBytes + h.stored_size;
    if (h.id == kEndId) return;
  }
}

}  // namespace hvr::voxellist
