// Tests for core/io: volume round trips per format, every bad-input case per loader, images.
#include "core/io/volume_io.h"
#include "core/memory_budget.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include "core/errors.h"
#include "tests/support/expect.h"
#include "tests/support/files.h"

namespace hvr::io {
namespace {

namespace fs = std::filesystem;
using testing::HasSubstr;

fs::path test_dir() { return test::fresh_test_dir("io"); }
using test::write_file;

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// The bytes of `values` in the given byte order.
template <class T>
std::string bytes_of(const std::vector<T>& values, bool big_endian = false) {
  std::string out(values.size() * sizeof(T), '\0');
  std::memcpy(out.data(), values.data(), out.size());
  if (big_endian != (std::endian::native == std::endian::big)) {
    for (std::size_t i = 0; i < values.size(); ++i) {
      std::reverse(out.begin() + static_cast<std::ptrdiff_t>(i * sizeof(T)),
                   out.begin() + static_cast<std::ptrdiff_t>((i + 1) * sizeof(T)));
    }
  }
  return out;
}

std::string gzip(const std::string& data) {
  z_stream z{};
  EXPECT_EQ(deflateInit2(&z, 6, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY), Z_OK);
  std::string out(deflateBound(&z, static_cast<uLong>(data.size())) + 64, '\0');
  z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(data.data()));
  z.avail_in = static_cast<uInt>(data.size());
  z.next_out = reinterpret_cast<Bytef*>(out.data());
  z.avail_out = static_cast<uInt>(out.size());
  EXPECT_EQ(deflate(&z, Z_FINISH), Z_STREAM_END);
  out.resize(z.total_out);
  deflateEnd(&z);
  return out;
}

using test::input_error;
using test::ScopedBudget;

// read_volume(path) must fail with one line that starts with the file's name (or its sidecar's,
// which extends it) and holds `phrase`.
void expect_rejected(const fs::path& path, const std::string& phrase) {
  SCOPED_TRACE(path.string());
  const std::string message = input_error([&] { read_volume(path); });
  EXPECT_THAT(message, testing::StartsWith(path.string()));
  EXPECT_THAT(message, HasSubstr(phrase));
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
}

// Values that exercise the whole range of each stored type.
Volume patterned(glm::ivec3 dims, ScalarType type, glm::dvec3 spacing, glm::dvec3 origin) {
  Volume v(dims, type, spacing, origin);
  for (std::size_t i = 0; i < v.voxel_count(); ++i) {
    switch (type) {
      case ScalarType::kUint8: v.set_value(i, static_cast<double>((i * 37 + 11) % 256)); break;
      case ScalarType::kUint16: v.set_value(i, static_cast<double>((i * 7919 + 65535) % 65536)); break;
      case ScalarType::kFloat32: v.set_value(i, (static_cast<double>(i) - 7.0) * 0.3712); break;
    }
  }
  return v;
}

// Exact equality: a round trip must restore every bit (NaN payloads included).
void expect_identical(const Volume& actual, const Volume& expected) {
  EXPECT_EQ(actual.dims(), expected.dims());
  EXPECT_EQ(actual.type(), expected.type());
  EXPECT_EQ(actual.spacing(), expected.spacing());
  EXPECT_EQ(actual.origin(), expected.origin());
  ASSERT_EQ(actual.size_bytes(), expected.size_bytes());
  EXPECT_EQ(std::memcmp(actual.data(), expected.data(), actual.size_bytes()), 0);
}

// "<prefix><n><suffix>". Built by appending: GCC 12 at -O2 reports a false -Wrestrict for
// "literal" + std::to_string(n).
std::string numbered(std::string prefix, long long n, std::string_view suffix) {
  prefix += std::to_string(n);
  prefix += suffix;
  return prefix;
}

const glm::dvec3 kSpacing(0.1, 1.0 / 3.0, 2.5e-3);
const glm::dvec3 kOrigin(-12.345, 0.0, 1e6 / 7.0);

// ------------------------------------------------------------------------------------------
// NIfTI-1, written by hand (the 348-byte header of nifti1.h) so that every field can be broken.

struct NiftiFile {
  std::array<std::int16_t, 8> dim{3, 2, 3, 4, 1, 1, 1, 1};
  std::int16_t datatype = 2;  // DT_UINT8
  std::int16_t bitpix = 8;
  std::array<float, 8> pixdim{1, 0.5f, 0.75f, 2.0f, 1, 1, 1, 1};
  float vox_offset = 352;
  float scl_slope = 0, scl_inter = 0;
  std::int16_t qform_code = 1;
  std::array<float, 3> qoffset{-10.5f, 20.25f, 3.0f};
  std::string magic = "n+1";
  bool big_endian = false;
  std::string data;

  template <class T>
  void put(std::string& h, std::size_t offset, T value) const {
    std::string b = bytes_of(std::vector<T>{value}, big_endian);
    h.replace(offset, sizeof(T), b);
  }
  std::string bytes() const {
    std::string h(352, '\0');  // header plus the 4-byte extension flag (no extensions)
    put<std::int32_t>(h, 0, 348);
    for (int i = 0; i < 8; ++i) put<std::int16_t>(h, 40 + 2 * i, dim[i]);
    put<std::int16_t>(h, 70, datatype);
    put<std::int16_t>(h, 72, bitpix);
    for (int i = 0; i < 8; ++i) put<float>(h, 76 + 4 * i, pixdim[i]);
    put<float>(h, 108, vox_offset);
    put<float>(h, 112, scl_slope);
    put<float>(h, 116, scl_inter);
    put<std::int16_t>(h, 252, qform_code);
    for (int i = 0; i < 3; ++i) put<float>(h, 268 + 4 * i, qoffset[i]);
    h.replace(344, magic.size(), magic);
    return h + data;
  }
};

std::vector<std::uint8_t> iota_u8(std::size_t n) {
  std::vector<std::uint8_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint8_t>(i * 37 + 5);
  return v;
}

TEST(VolumeIo, ReadsNiftiOfEachType) {
  const fs::path dir = test_dir();
  const std::size_t n = 2 * 3 * 4;
  struct Case { std::int16_t datatype, bitpix; std::string data; std::vector<double> expected; ScalarType type; };
  std::vector<std::int8_t> s8(n);
  std::vector<std::int16_t> s16(n);
  std::vector<std::uint16_t> u16(n);
  std::vector<float> f32(n);
  std::vector<double> e8, es8, e16, es16, ef;
  for (std::size_t i = 0; i < n; ++i) {
    s8[i] = static_cast<std::int8_t>(i == 0 ? -128 : i == 1 ? 127 : static_cast<int>(i) * 9 - 100);
    s16[i] = static_cast<std::int16_t>(i == 0 ? -32768 : i == 1 ? 32767 : static_cast<int>(i) * 1001 - 12000);
    u16[i] = static_cast<std::uint16_t>(i == 0 ? 65535 : i * 2711);
    f32[i] = static_cast<float>(i) * 0.1f - 1.0f;
    es8.push_back(s8[i]);
    es16.push_back(s16[i]);
    e16.push_back(u16[i]);
    ef.push_back(f32[i]);
    e8.push_back(iota_u8(n)[i]);
  }
  const std::vector<Case> cases = {
      {2, 8, bytes_of(iota_u8(n)), e8, ScalarType::kUint8},
      {512, 16, bytes_of(u16), e16, ScalarType::kUint16},
      {16, 32, bytes_of(f32), ef, ScalarType::kFloat32},
      {256, 8, bytes_of(s8), es8, ScalarType::kFloat32},    // int8 widened exactly
      {4, 16, bytes_of(s16), es16, ScalarType::kFloat32},   // int16 widened exactly
  };
  for (const Case& c : cases) {
    for (const bool gz : {false, true}) {
      NiftiFile file;
      file.datatype = c.datatype;
      file.bitpix = c.bitpix;
      file.data = c.data;
      const fs::path path = dir / numbered("t", c.datatype, gz ? ".nii.gz" : ".nii");
      write_file(path, gz ? gzip(file.bytes()) : file.bytes());
      SCOPED_TRACE(path.string());
      const Volume v = read_volume(path);
      EXPECT_EQ(v.dims(), glm::ivec3(2, 3, 4));
      EXPECT_EQ(v.type(), c.type);
      EXPECT_EQ(v.spacing(), glm::dvec3(0.5, 0.75, 2.0));
      EXPECT_EQ(v.origin(), glm::dvec3(-10.5, 20.25, 3.0));
      for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(v.value(i), c.expected[i]) << "voxel " << i;
    }
  }
}

TEST(VolumeIo, ReadsBigEndianNifti) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.big_endian = true;
  file.datatype = 4;  // DT_INT16
  file.bitpix = 16;
  std::vector<std::int16_t> values(24);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = static_cast<std::int16_t>(1000 - 300 * static_cast<int>(i));
  file.data = bytes_of(values, true);
  write_file(dir / "be.nii", file.bytes());
  const Volume v = read_volume(dir / "be.nii");
  EXPECT_EQ(v.spacing(), glm::dvec3(0.5, 0.75, 2.0));
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(v.value(i), values[i]);
}

TEST(VolumeIo, ReadsTwoDimensionalNiftiAsOneSlice) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.dim = {2, 4, 3, 0, 0, 0, 0, 0};
  file.pixdim = {1, 0.5f, 0.25f, 0, 0, 0, 0, 0};  // pixdim[3] is meaningless for a 2-D file
  file.data = bytes_of(iota_u8(12));
  write_file(dir / "slice.nii", file.bytes());
  const Volume v = read_volume(dir / "slice.nii");
  EXPECT_EQ(v.dims(), glm::ivec3(4, 3, 1));
  EXPECT_EQ(v.spacing(), glm::dvec3(0.5, 0.25, 1.0));
}

TEST(VolumeIo, ReadsNiftiWithOneTimePoint) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.dim = {4, 2, 3, 4, 1, 1, 1, 1};
  file.data = bytes_of(iota_u8(24));
  write_file(dir / "t1.nii", file.bytes());
  EXPECT_EQ(read_volume(dir / "t1.nii").dims(), glm::ivec3(2, 3, 4));
}

TEST(VolumeIo, IgnoresNiftiQoffsetWithoutQform) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.qform_code = 0;
  file.data = bytes_of(iota_u8(24));
  write_file(dir / "noq.nii", file.bytes());
  EXPECT_EQ(read_volume(dir / "noq.nii").origin(), glm::dvec3(0.0));
}

TEST(VolumeIo, AppliesNiftiScalingAsFloat32) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.scl_slope = 0.5f;
  file.scl_inter = -3.0f;
  file.data = bytes_of(iota_u8(24));
  write_file(dir / "scaled.nii", file.bytes());
  const Volume v = read_volume(dir / "scaled.nii");
  EXPECT_EQ(v.type(), ScalarType::kFloat32);
  const auto raw = iota_u8(24);
  for (std::size_t i = 0; i < raw.size(); ++i) EXPECT_EQ(v.value(i), raw[i] * 0.5 - 3.0);

  file.scl_slope = 1.0f;  // identity scaling keeps the stored type
  file.scl_inter = 0.0f;
  write_file(dir / "identity.nii", file.bytes());
  EXPECT_EQ(read_volume(dir / "identity.nii").type(), ScalarType::kUint8);
}

TEST(VolumeIo, RejectsMissingNifti) {
  const fs::path dir = test_dir();
  expect_rejected(dir / "absent.nii", "not found");
  expect_rejected(dir / "absent.nii.gz", "not found");
}

TEST(VolumeIo, RejectsTruncatedNifti) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.datatype = 4;
  file.bitpix = 16;
  file.data = std::string(40, '\1');  // 2x3x4 int16 needs 48
  write_file(dir / "short.nii", file.bytes());
  expect_rejected(dir / "short.nii", "header says 2x3x4 int16 = 48 bytes, file holds 40");
  // Shorter than the header itself.
  write_file(dir / "short.nii", file.bytes().substr(0, 200));
  expect_rejected(dir / "short.nii", "not a NIfTI-1 file");
}

TEST(VolumeIo, RejectsTruncatedNiftiGz) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.dim = {3, 8, 8, 8, 1, 1, 1, 1};
  file.datatype = 16;
  file.bitpix = 32;
  // Incompressible values, so that half the stream still holds the whole header.
  std::vector<float> values(512);
  std::uint32_t state = 12345;
  for (float& v : values) {
    state = state * 1664525u + 1013904223u;
    v = static_cast<float>(state >> 8) / 16777216.0f;
  }
  // Decompresses fine, but to too few bytes.
  file.data = bytes_of(values).substr(0, 2000);
  write_file(dir / "short.nii.gz", gzip(file.bytes()));
  expect_rejected(dir / "short.nii.gz", "header says 8x8x8 float32 = 2048 bytes, gzip data holds 2000");
  // The gzip stream itself is cut off: inside the data, then just before the CRC trailer.
  file.data = bytes_of(values);
  const std::string whole = gzip(file.bytes());
  write_file(dir / "cut.nii.gz", whole.substr(0, whole.size() / 2));
  expect_rejected(dir / "cut.nii.gz", "truncated");
  write_file(dir / "nocrc.nii.gz", whole.substr(0, whole.size() - 8));
  expect_rejected(dir / "nocrc.nii.gz", "gzip stream is truncated");
  // Not gzip at all.
  write_file(dir / "plain.nii.gz", std::string(400, 'x'));
  expect_rejected(dir / "plain.nii.gz", "not a NIfTI-1 file");
}

TEST(VolumeIo, RejectsNiftiLongerThanHeader) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.data = bytes_of(iota_u8(30));
  write_file(dir / "long.nii", file.bytes());
  expect_rejected(dir / "long.nii", "header says 2x3x4 uint8 = 24 bytes, file holds 30");
  write_file(dir / "long.nii.gz", gzip(file.bytes()));
  expect_rejected(dir / "long.nii.gz", "gzip data holds more");
}

TEST(VolumeIo, RejectsNiftiBadDimensions) {
  const fs::path dir = test_dir();
  NiftiFile file;
  file.dim[3] = 0;
  write_file(dir / "zero.nii", file.bytes());
  expect_rejected(dir / "zero.nii", "dimension z = 0 is outside [1, 65535]");
  file.dim[3] = -4;
  write_file(dir / "negative.nii", file.bytes());
  expect_rejected(dir / "negative.nii", "dimension z = -4");
  file.dim = {4, 2, 3, 4, 2, 1, 1, 1};
  write_file(dir / "time.nii", file.bytes());
  expect_rejected(dir / "time.nii", "dim[4] = 2");
  file.dim = {5, 2, 3, 4, 1, 1, 1, 1};
  write_file(dir / "rank5.nii", file.bytes());
  expect_rejected(dir / "rank5.nii", "dim[0] = 5");
  // NIfTI-1 extents are 16-bit signed, so > 65535 cannot be written; the byte limit can.
}

TEST(VolumeIo, RejectsNiftiOverVolumeLimit) {
  const ScopedBudget budget(std::uint64_t{1} << 34);  // 16 GiB whatever this machine has
  const fs::path dir = test_dir();
  NiftiFile file;
  file.dim = {3, 32767, 32767, 17, 1, 1, 1, 1};  // 18.3e9 bytes of uint8 > the 2^34 limit
  const fs::path path = dir / "huge.nii";
  write_file(path, file.bytes());
  // A sparse file of the right size: the size check passes and Volume's limit must refuse it.
  fs::resize_file(path, 352 + std::uint64_t{32767} * 32767 * 17);
  expect_rejected(path, "more than the memory budget");
  fs::remove(path);
}

TEST(VolumeIo, RejectsNiftiUnsupportedDatatypes) {
  const fs::path dir = test_dir();
  const std::vector<std::pair<std::int16_t, std::string>> types = {
      {8, "int32"}, {64, "float64"}, {128, "rgb24"}, {768, "uint32"}, {1234, "unknown (1234)"}};
  for (const auto& [datatype, name] : types) {
    NiftiFile file;
    file.datatype = datatype;
    file.data = std::string(24 * 8, '\0');
    const fs::path path = dir / numbered("dt", datatype, ".nii");
    write_file(path, file.bytes());
    expect_rejected(path, "datatype " + name);
  }
}

TEST(VolumeIo, RejectsNiftiBadSpacing) {
  const fs::path dir = test_dir();
  const std::vector<std::pair<float, std::string>> spacings = {
      {0.0f, "spacing y = 0"}, {-1.0f, "spacing y = -1"},
      {std::numeric_limits<float>::quiet_NaN(), "spacing y = nan"},
      {std::numeric_limits<float>::infinity(), "spacing y = inf"}};
  int n = 0;
  for (const auto& [value, phrase] : spacings) {
    NiftiFile file;
    file.pixdim[2] = value;
    file.data = bytes_of(iota_u8(24));
    const fs::path path = dir / numbered("s", n++, ".nii");
    write_file(path, file.bytes());
    expect_rejected(path, phrase);
  }
}

TEST(VolumeIo, RejectsMalformedNifti) {
  const fs::path dir = test_dir();
  std::string garbage(1000, '\0');
  for (std::size_t i = 0; i < garbage.size(); ++i) garbage[i] = static_cast<char>((i * 7919) % 251);
  write_file(dir / "garbage.nii", garbage);
  expect_rejected(dir / "garbage.nii", "not a NIfTI-1 file");
  write_file(dir / "empty.nii", "");
  expect_rejected(dir / "empty.nii", "not a NIfTI-1 file");

  NiftiFile file;
  file.data = bytes_of(iota_u8(24));
  file.magic = "ni1";
  write_file(dir / "pair.nii", file.bytes());
  expect_rejected(dir / "pair.nii", ".hdr/.img pair");
  file.magic = "xx1";
  write_file(dir / "magic.nii", file.bytes());
  expect_rejected(dir / "magic.nii", "magic");
  file.magic = "n+1";
  file.vox_offset = 100;
  write_file(dir / "offset.nii", file.bytes());
  expect_rejected(dir / "offset.nii", "vox_offset 100");
  file.vox_offset = 352;
  file.scl_slope = std::numeric_limits<float>::quiet_NaN();
  write_file(dir / "slope.nii", file.bytes());
  expect_rejected(dir / "slope.nii", "scl_slope nan");
}

// ------------------------------------------------------------------------------------------
// NRRD

TEST(VolumeIo, RoundTripsNrrd) {
  const fs::path dir = test_dir();
  for (ScalarType type : {ScalarType::kUint8, ScalarType::kUint16, ScalarType::kFloat32}) {
    SCOPED_TRACE(std::string(to_string(type)));
    const Volume expected = patterned({5, 4, 3}, type, kSpacing, kOrigin);
    const fs::path path = dir / (std::string(to_string(type)) + ".nrrd");
    write_volume(expected, path);
    expect_identical(read_volume(path), expected);
  }
}

TEST(VolumeIo, RoundTripsNonFiniteVoxels) {
  const fs::path dir = test_dir();
  Volume expected({3, 2, 2}, ScalarType::kFloat32, kSpacing, kOrigin);
  expected.set_value(0, std::numeric_limits<double>::quiet_NaN());
  expected.set_value(1, std::numeric_limits<double>::infinity());
  expected.set_value(2, -std::numeric_limits<double>::infinity());
  expected.set_value(3, 4.5);
  for (const char* name : {"nonfinite.nrrd", "nonfinite.raw"}) {
    SCOPED_TRACE(name);
    write_volume(expected, dir / name);
    const Volume actual = read_volume(dir / name);
    expect_identical(actual, expected);
    EXPECT_EQ(actual.range().nan_count, 1u);
    EXPECT_EQ(actual.range().pos_inf_count, 1u);
    EXPECT_EQ(actual.range().neg_inf_count, 1u);
    EXPECT_EQ(actual.range().max, 4.5);
  }
}

TEST(VolumeIo, WritesNrrdThatOtherReadersUnderstand) {
  const fs::path dir = test_dir();
  write_volume(patterned({2, 2, 2}, ScalarType::kUint16, glm::dvec3(0.5, 1.0, 2.0), glm::dvec3(1, 2, 3)),
               dir / "v.nrrd");
  const std::string text = read_file(dir / "v.nrrd");
  EXPECT_THAT(text, HasSubstr("NRRD0004\n"));
  EXPECT_THAT(text, HasSubstr("type: uint16\n"));
  EXPECT_THAT(text, HasSubstr("sizes: 2 2 2\n"));
  EXPECT_THAT(text, HasSubstr("space directions: (0.5,0,0) (0,1,0) (0,0,2)\n"));
  EXPECT_THAT(text, HasSubstr("space origin: (1,2,3)\n"));
  EXPECT_THAT(text, HasSubstr("encoding: gzip\n\n\x1f\x8b"));
}

TEST(VolumeIo, ReadsAttachedRawNrrd) {
  const fs::path dir = test_dir();
  const std::vector<std::int8_t> values = {-128, -1, 0, 1, 2, 3, 4, 127};
  write_file(dir / "a.nrrd",
             "NRRD0005\n# a comment\ntype: signed char\ndimension: 3\nsizes: 2 2 2\n"
             "spacings: 0.25 0.5 4\nspace origin: (1.5, -2, 0.125)\ncenterings: node node node\n"
             "encoding: raw\nmy key:=value: with colon\n\n" +
                 bytes_of(values));
  const Volume v = read_volume(dir / "a.nrrd");
  EXPECT_EQ(v.type(), ScalarType::kFloat32);  // int8 widened
  EXPECT_EQ(v.spacing(), glm::dvec3(0.25, 0.5, 4.0));
  EXPECT_EQ(v.origin(), glm::dvec3(1.5, -2.0, 0.125));
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(v.value(i), values[i]);
}

TEST(VolumeIo, ReadsDetachedNrrd) {
  const fs::path dir = test_dir();
  fs::create_directories(dir / "data");
  std::vector<std::int16_t> values(2 * 3 * 2);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = static_cast<std::int16_t>(-32768 + 5000 * static_cast<int>(i));
  write_file(dir / "data" / "v.raw", bytes_of(values, true));
  // Windows line endings must parse too.
  write_file(dir / "v.nhdr",
             "NRRD0004\r\ntype: short\r\ndimension: 3\r\nsizes: 2 3 2\r\n"
             "space: left-posterior-superior\r\n"
             "space directions: (0.5,0,0) (0,-0.75,0) (0,0,3)\r\nendian: big\r\n"
             "encoding: raw\r\ndata file: data/v.raw\r\n");
  const Volume v = read_volume(dir / "v.nhdr");
  EXPECT_EQ(v.dims(), glm::ivec3(2, 3, 2));
  EXPECT_EQ(v.spacing(), glm::dvec3(0.5, 0.75, 3.0));  // vector lengths
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(v.value(i), values[i]);
}

TEST(VolumeIo, ReadsDetachedGzipNrrd) {
  const fs::path dir = test_dir();
  std::vector<float> values(8);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = static_cast<float>(i) / 3.0f;
  write_file(dir / "v.raw.gz", gzip(bytes_of(values, true)));
  write_file(dir / "v.nhdr",
             "NRRD0004\ntype: float\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: gz\n"
             "data file: v.raw.gz\n");
  const Volume v = read_volume(dir / "v.nhdr");
  EXPECT_EQ(v.spacing(), glm::dvec3(1.0));  // no spacing given: unit spacing
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(v.value(i), values[i]);
}

// A header with data of exactly the right size, with one line replaced or added.
std::string nrrd_text(const std::string& fields) {
  return "NRRD0004\n" + fields + "\n";
}
const std::string kGoodFields = "type: uint8\ndimension: 3\nsizes: 2 2 2\nencoding: raw\n";

std::string with_field(std::string fields, const std::string& name, const std::string& line) {
  const std::size_t start = fields.find(name + ":");
  if (start == std::string::npos) return fields + line + (line.empty() ? "" : "\n");
  const std::size_t end = fields.find('\n', start);
  fields.replace(start, end - start + 1, line.empty() ? "" : line + "\n");
  return fields;
}

void expect_nrrd_rejected(const fs::path& dir, const std::string& name, const std::string& fields,
                          const std::string& data, const std::string& phrase) {
  write_file(dir / name, nrrd_text(fields) + data);
  expect_rejected(dir / name, phrase);
}

TEST(VolumeIo, RejectsNonAxisAlignedNrrd) {
  const fs::path dir = test_dir();
  const std::string data(8, '\0');
  expect_nrrd_rejected(dir, "oblique.nrrd",
                       kGoodFields + "space dimension: 3\nspace directions: (0.7,0.7,0) (0,1,0) (0,0,1)\n", data,
                       "space directions: axis 0 is (0.7,0.7,0), not along x");
  expect_nrrd_rejected(dir, "permuted.nrrd",
                       kGoodFields + "space dimension: 3\nspace directions: (0,1,0) (1,0,0) (0,0,1)\n", data,
                       "not along x");
  expect_nrrd_rejected(dir, "none.nrrd", kGoodFields + "space directions: none (0,1,0) (0,0,1)\n", data,
                       "axis 0 is \"none\"");
  expect_nrrd_rejected(dir, "short.nrrd", kGoodFields + "space directions: (1,0) (0,1,0) (0,0,1)\n", data,
                       "is not a vector of 3 numbers");
  expect_nrrd_rejected(dir, "disagree.nrrd",
                       kGoodFields + "spacings: 1 1 2\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n", data,
                       "spacings and space directions disagree");
}

TEST(VolumeIo, RejectsNrrdEncodings) {
  const fs::path dir = test_dir();
  for (const std::string encoding : {"ascii", "text", "bzip2", "bz2", "hex"}) {
    expect_nrrd_rejected(dir, encoding + ".nrrd", with_field(kGoodFields, "encoding", "encoding: " + encoding),
                         "0 1 2 3 4 5 6 7\n", "encoding \"" + encoding + "\" is not supported");
  }
}

TEST(VolumeIo, NrrdByteSkip) {
  const fs::path dir = test_dir();
  const std::string voxels = "\x01\x02\x03\x04\x05\x06\x07\x08";
  const auto expect_voxels = [&](const fs::path& path) {
    const Volume v = io::read_volume(path);
    ASSERT_EQ(v.dims(), glm::ivec3(2));
    for (int i = 0; i < 8; ++i) EXPECT_EQ(v.value(static_cast<std::size_t>(i)), i + 1) << path;
  };
  // Attached: 4 bytes skipped after the header; -1: the voxels are the file's last 8 bytes.
  write_file(dir / "skip4.nrrd", nrrd_text(kGoodFields + "byte skip: 4\n") + "abcd" + voxels);
  expect_voxels(dir / "skip4.nrrd");
  write_file(dir / "end.nrrd", nrrd_text(kGoodFields + "byte skip: -1\n") + "a header of another format" + voxels);
  expect_voxels(dir / "end.nrrd");
  // Detached: a foreign file with a 62-byte header (VolPack's .den, for one).
  write_file(dir / "foreign.den", std::string(62, 'h') + voxels);
  write_file(dir / "foreign.nhdr", "NRRD0004\n" + kGoodFields + "byte skip: 62\ndata file: foreign.den\n");
  expect_voxels(dir / "foreign.nhdr");
  // gzip: the skip is in the decoded stream.
  write_file(dir / "skipgz.nrrd", nrrd_text(with_field(kGoodFields, "encoding", "encoding: gzip") + "byte skip: 3\n") +
                                      gzip("xyz" + voxels));
  expect_voxels(dir / "skipgz.nrrd");
}

TEST(VolumeIo, RejectsNrrdSkips) {
  const fs::path dir = test_dir();
  expect_nrrd_rejected(dir, "short.nrrd", kGoodFields + "byte skip: 4\n", std::string(8, '\0'), "short.nrrd");
  expect_nrrd_rejected(dir, "minus2.nrrd", kGoodFields + "byte skip: -2\n", std::string(8, '\0'),
                       "byte skip -2 is not supported");
  expect_nrrd_rejected(dir, "endshort.nrrd", kGoodFields + "byte skip: -1\n", std::string(7, '\0'),
                       "fewer than the 8 the header describes");
  expect_nrrd_rejected(dir, "endgz.nrrd", with_field(kGoodFields, "encoding", "encoding: gzip") + "byte skip: -1\n",
                       gzip(std::string(8, '\0')), "byte skip -1 (the voxels end the file) needs raw encoding");
  expect_nrrd_rejected(dir, "line.nrrd", kGoodFields + "line skip: 1\n", std::string(8, '\0'),
                       "line skip 1 is not supported");
}

TEST(VolumeIo, RejectsNrrdUnsupportedTypesAndDimensions) {
  const fs::path dir = test_dir();
  const std::string data(64, '\0');
  for (const std::string type : {"double", "int", "uint32", "long long", "block"}) {
    expect_nrrd_rejected(dir, "t.nrrd", with_field(kGoodFields, "type", "type: " + type + "\nendian: little"), data,
                         "type \"" + type + "\" is not supported");
  }
  expect_nrrd_rejected(dir, "d2.nrrd",
                       with_field(with_field(kGoodFields, "dimension", "dimension: 2"), "sizes", "sizes: 2 4"), data,
                       "dimension 2: only 3-D volumes are supported");
  expect_nrrd_rejected(dir, "d4.nrrd",
                       with_field(with_field(kGoodFields, "dimension", "dimension: 4"), "sizes", "sizes: 1 2 2 2"),
                       data, "dimension 4: only 3-D volumes are supported");
  expect_nrrd_rejected(dir, "rgb.nrrd", kGoodFields + "kinds: RGB-color domain domain\n", std::string(8, '\0'),
                       "kinds: \"RGB-color\" is not a spatial axis");
}

TEST(VolumeIo, RejectsTruncatedNrrd) {
  const fs::path dir = test_dir();
  expect_nrrd_rejected(dir, "raw.nrrd", kGoodFields, std::string(5, '\0'),
                       "header says 2x2x2 uint8 = 8 bytes, file holds 5");
  const std::string gz = gzip(std::string(8, '\3'));
  expect_nrrd_rejected(dir, "gz.nrrd", with_field(kGoodFields, "encoding", "encoding: gzip"),
                       gz.substr(0, gz.size() - 8), "gzip stream is truncated");
  expect_nrrd_rejected(dir, "gzshort.nrrd", with_field(kGoodFields, "encoding", "encoding: gzip"),
                       gzip(std::string(7, '\3')), "header says 2x2x2 uint8 = 8 bytes, gzip data holds 7");
  expect_nrrd_rejected(dir, "gzbad.nrrd", with_field(kGoodFields, "encoding", "encoding: gzip"),
                       "this is not gzip", "gzip data is corrupt");
  write_file(dir / "d.raw", std::string(6, '\0'));
  expect_nrrd_rejected(dir, "d.nhdr", kGoodFields + "data file: d.raw\n", "",
                       "header says 2x2x2 uint8 = 8 bytes, data file \"" + (dir / "d.raw").string() + "\" holds 6");
}

TEST(VolumeIo, RejectsNrrdLongerThanHeader) {
  const fs::path dir = test_dir();
  expect_nrrd_rejected(dir, "long.nrrd", kGoodFields, std::string(9, '\0'),
                       "header says 2x2x2 uint8 = 8 bytes, file holds 9");
  expect_nrrd_rejected(dir, "gzlong.nrrd", with_field(kGoodFields, "encoding", "encoding: gzip"),
                       gzip(std::string(9, '\0')), "gzip data holds more");
}

TEST(VolumeIo, RejectsNrrdBadSizes) {
  const fs::path dir = test_dir();
  const std::string data(8, '\0');
  expect_nrrd_rejected(dir, "zero.nrrd", with_field(kGoodFields, "sizes", "sizes: 2 0 2"), data,
                       "dimension y = 0 is outside [1, 65535]");
  expect_nrrd_rejected(dir, "big.nrrd", with_field(kGoodFields, "sizes", "sizes: 65536 1 1"), data,
                       "dimension x = 65536 is outside [1, 65535]");
  // The product of these would overflow 64 bits; each extent is refused first.
  expect_nrrd_rejected(dir, "overflow.nrrd", with_field(kGoodFields, "sizes", "sizes: 4294967296 4294967296 4294967296"),
                       data, "dimension x = 4294967296 is outside [1, 65535]");
  expect_nrrd_rejected(dir, "huge.nrrd", with_field(kGoodFields, "sizes", "sizes: 99999999999999999999999 1 1"),
                       data, "is outside [1, 65535]");
  expect_nrrd_rejected(dir, "two.nrrd", with_field(kGoodFields, "sizes", "sizes: 2 2"), data,
                       "sizes: expected 3 values, got 2");
  expect_nrrd_rejected(dir, "word.nrrd", with_field(kGoodFields, "sizes", "sizes: 2 two 2"), data,
                       "sizes: \"two\" is not an integer");
}

TEST(VolumeIo, RejectsNrrdOverVolumeLimit) {
  const ScopedBudget budget(std::uint64_t{1} << 34);  // 16 GiB whatever this machine has
  const fs::path dir = test_dir();
  const fs::path data = dir / "huge.raw";
  write_file(data, "");
  fs::resize_file(data, std::uint64_t{65535} * 65535 * 5);  // sparse; over the 2^34-byte limit
  expect_nrrd_rejected(dir, "huge.nhdr", with_field(kGoodFields, "sizes", "sizes: 65535 65535 5") + "data file: huge.raw\n",
                       "", "more than the memory budget");
  fs::remove(data);
}

TEST(VolumeIo, RejectsNrrdBadSpacing) {
  const fs::path dir = test_dir();
  const std::string data(8, '\0');
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"spacings: 1 0 1", "spacing y = 0 is not a positive finite number"},
      {"spacings: 1 -2 1", "spacing y = -2"},
      {"spacings: 1 1 nan", "spacing z = nan"},
      {"spacings: inf 1 1", "spacing x = inf"},
      {"space directions: (1,0,0) (0,0,0) (0,0,1)", "spacing y = 0"},
      {"spacings: 1 1", "spacings: expected 3 values"},
      {"space origin: (1,nan,0)", "origin y = nan is not finite"},
  };
  int n = 0;
  for (const auto& [line, phrase] : cases) {
    expect_nrrd_rejected(dir, numbered("s", n++, ".nrrd"), kGoodFields + line + "\n", data, phrase);
  }
}

TEST(VolumeIo, RejectsMalformedNrrd) {
  const fs::path dir = test_dir();
  const std::string data(8, '\0');
  write_file(dir / "garbage.nrrd", std::string("\x89PNG\r\n\x1a\n") + std::string(100, '\xff'));
  expect_rejected(dir / "garbage.nrrd", "not a NRRD file");
  write_file(dir / "empty.nrrd", "");
  expect_rejected(dir / "empty.nrrd", "not a NRRD file");
  write_file(dir / "noline.nrrd", "NRRD0004\n" + std::string(2 << 20, 'x'));
  expect_rejected(dir / "noline.nrrd", "header is longer than");
  expect_nrrd_rejected(dir, "nosizes.nrrd", with_field(kGoodFields, "sizes", ""), data,
                       "required field \"sizes\" is missing");
  expect_nrrd_rejected(dir, "notype.nrrd", with_field(kGoodFields, "type", ""), data,
                       "required field \"type\" is missing");
  expect_nrrd_rejected(dir, "noencoding.nrrd", with_field(kGoodFields, "encoding", ""), data,
                       "required field \"encoding\" is missing");
  expect_nrrd_rejected(dir, "noendian.nrrd", with_field(kGoodFields, "type", "type: uint16"), data + data,
                       "required field \"endian\" is missing");
  expect_nrrd_rejected(dir, "unknown.nrrd", kGoodFields + "colour: blue\n", data, "unknown field \"colour\"");
  expect_nrrd_rejected(dir, "twice.nrrd", kGoodFields + "sizes: 2 2 2\n", data, "\"sizes\" appears twice");
  expect_nrrd_rejected(dir, "nocolon.nrrd", kGoodFields + "just words\n", data, "is not \"field: value\"");
  write_file(dir / "nodata.nrrd", "NRRD0004\n" + kGoodFields);
  expect_rejected(dir / "nodata.nrrd", "no data follows the header");
  expect_nrrd_rejected(dir, "list.nrrd", kGoodFields + "data file: LIST\n", "a.raw\n", "names several files");
  expect_nrrd_rejected(dir, "format.nrrd", kGoodFields + "data file: s%03d.raw 1 4 1\n", "", "names several files");
}

TEST(VolumeIo, RejectsMissingNrrd) {
  const fs::path dir = test_dir();
  expect_rejected(dir / "absent.nrrd", "not found");
  expect_rejected(dir / "absent.nhdr", "not found");
  expect_nrrd_rejected(dir, "d.nhdr", kGoodFields + "data file: gone.raw\n", "", "data file \"");
  expect_rejected(dir / "d.nhdr", "gone.raw\" not found");
}

// ------------------------------------------------------------------------------------------
// .raw with a JSON sidecar

TEST(VolumeIo, RoundTripsRaw) {
  const fs::path dir = test_dir();
  for (ScalarType type : {ScalarType::kUint8, ScalarType::kUint16, ScalarType::kFloat32}) {
    SCOPED_TRACE(std::string(to_string(type)));
    const Volume expected = patterned({3, 5, 2}, type, kSpacing, kOrigin);
    const fs::path path = dir / (std::string(to_string(type)) + ".raw");
    write_volume(expected, path);
    EXPECT_TRUE(fs::exists(dir / (std::string(to_string(type)) + ".raw.json")));
    expect_identical(read_volume(path), expected);
  }
}

TEST(VolumeIo, ReadsRawWithSidecar) {
  const fs::path dir = test_dir();
  const std::vector<std::int16_t> values = {-32768, -2, -1, 0, 1, 2, 300, 32767};
  write_file(dir / "v.raw", bytes_of(values, true));
  write_file(dir / "v.raw.json",
             R"({"dims": [2, 2, 2], "type": "int16", "spacing": [0.5, 1, 2], "origin": [1, 2, 3], "endian": "big"})");
  const Volume v = read_volume(dir / "v.raw");
  EXPECT_EQ(v.type(), ScalarType::kFloat32);
  EXPECT_EQ(v.spacing(), glm::dvec3(0.5, 1.0, 2.0));
  EXPECT_EQ(v.origin(), glm::dvec3(1.0, 2.0, 3.0));
  for (std::size_t i = 0; i < values.size(); ++i) EXPECT_EQ(v.value(i), values[i]);

  // Only dims and type are required: unit spacing, zero origin, little-endian.
  const std::vector<std::uint16_t> u = {1, 2, 3, 4, 5, 6, 7, 65535};
  write_file(dir / "m.raw", bytes_of(u, false));
  write_file(dir / "m.raw.json", R"({"dims": [2, 2, 2], "type": "uint16"})");
  const Volume m = read_volume(dir / "m.raw");
  EXPECT_EQ(m.spacing(), glm::dvec3(1.0));
  EXPECT_EQ(m.origin(), glm::dvec3(0.0));
  EXPECT_EQ(m.value(7), 65535.0);
}

void expect_raw_rejected(const fs::path& dir, const std::string& name, const std::string& sidecar,
                         std::size_t data_bytes, const std::string& phrase) {
  write_file(dir / (name + ".raw"), std::string(data_bytes, '\0'));
  write_file(dir / (name + ".raw.json"), sidecar);
  expect_rejected(dir / (name + ".raw"), phrase);
}

TEST(VolumeIo, RejectsRawSizeMismatch) {
  const fs::path dir = test_dir();
  const std::string sidecar = R"({"dims": [4, 3, 2], "type": "uint16"})";
  expect_raw_rejected(dir, "short", sidecar, 47, "header says 4x3x2 uint16 = 48 bytes, file holds 47");
  expect_raw_rejected(dir, "long", sidecar, 49, "header says 4x3x2 uint16 = 48 bytes, file holds 49");
}

TEST(VolumeIo, RejectsRawBadDims) {
  const fs::path dir = test_dir();
  expect_raw_rejected(dir, "zero", R"({"dims": [4, 0, 2], "type": "uint8"})", 0, "dimension y = 0 is outside");
  expect_raw_rejected(dir, "big", R"({"dims": [1, 1, 65536], "type": "uint8"})", 65536, "dimension z = 65536 is outside");
  expect_raw_rejected(dir, "negative", R"({"dims": [-1, 1, 1], "type": "uint8"})", 1, "dimension x = -1");
  expect_raw_rejected(dir, "overflow", R"({"dims": [4294967296, 4294967296, 4294967296], "type": "uint8"})", 1,
                      "dimension x = 4294967296 is outside");
  expect_raw_rejected(dir, "u64", R"({"dims": [18446744073709551615, 1, 1], "type": "uint8"})", 1, "is outside");
  expect_raw_rejected(dir, "float", R"({"dims": [2.5, 1, 1], "type": "uint8"})", 1, "dims[0]: expected an integer");
  expect_raw_rejected(dir, "two", R"({"dims": [2, 1], "type": "uint8"})", 2, "dims: expected an array of 3 integers");
}

TEST(VolumeIo, RejectsRawOverVolumeLimit) {
  const ScopedBudget budget(std::uint64_t{1} << 34);  // 16 GiB whatever this machine has
  const fs::path dir = test_dir();
  write_file(dir / "huge.raw.json", R"({"dims": [65535, 65535, 5], "type": "uint8"})");
  write_file(dir / "huge.raw", "");
  fs::resize_file(dir / "huge.raw", std::uint64_t{65535} * 65535 * 5);  // sparse
  expect_rejected(dir / "huge.raw", "more than the memory budget");
  fs::remove(dir / "huge.raw");
}

TEST(VolumeIo, RejectsRawBadSidecar) {
  const fs::path dir = test_dir();
  expect_raw_rejected(dir, "key", R"({"dims": [1, 1, 1], "type": "uint8", "spacnig": [1, 1, 1]})", 1,
                      "unknown key \"spacnig\"");
  expect_raw_rejected(dir, "nodims", R"({"type": "uint8"})", 1, "required key \"dims\" is missing");
  expect_raw_rejected(dir, "notype", R"({"dims": [1, 1, 1]})", 1, "required key \"type\" is missing");
  expect_raw_rejected(dir, "json", R"({"dims": [1, 1, 1], "type": )", 1, "invalid JSON");
  expect_raw_rejected(dir, "array", R"([1, 2, 3])", 1, "expected a JSON object");
  expect_raw_rejected(dir, "endian", R"({"dims": [1, 1, 1], "type": "uint8", "endian": "middle"})", 1,
                      "endian \"middle\" is neither");
  expect_raw_rejected(dir, "spacing", R"({"dims": [1, 1, 1], "type": "uint8", "spacing": [1, "a", 1]})", 1,
                      "spacing[1]: expected a number");
  for (const std::string type : {"int32", "float64", "double", "rgb"}) {
    expect_raw_rejected(dir, type, R"({"dims": [1, 1, 1], "type": ")" + type + "\"}", 8,
                        "type \"" + type + "\" is not supported");
  }
}

TEST(VolumeIo, RejectsRawBadSpacing) {
  const fs::path dir = test_dir();
  expect_raw_rejected(dir, "zero", R"({"dims": [1, 1, 1], "type": "uint8", "spacing": [1, 1, 0]})", 1,
                      "spacing z = 0 is not a positive finite number");
  write_file(dir / "neg.raw", std::string(1, '\0'));
  write_file(dir / "neg.raw.json", R"({"dims": [1, 1, 1], "type": "uint8", "spacing": [-0.5, 1, 1]})");
  expect_rejected(dir / "neg.raw", "spacing x = -0.5");
  write_file(dir / "inf.raw", std::string(1, '\0'));
  write_file(dir / "inf.raw.json", R"({"dims": [1, 1, 1], "type": "uint8", "spacing": [1e400, 1, 1]})");
  expect_rejected(dir / "inf.raw", "invalid JSON");  // JSON has no infinity
}

TEST(VolumeIo, RejectsMissingRaw) {
  const fs::path dir = test_dir();
  expect_rejected(dir / "absent.raw", "file not found");
  write_file(dir / "alone.raw", std::string(8, '\0'));
  expect_rejected(dir / "alone.raw", "sidecar file \"" + (dir / "alone.raw.json").string() + "\" not found");
}

// ------------------------------------------------------------------------------------------
// Legacy VTK

std::string vtk_header(const std::string& mode, const std::string& dims, const std::string& type,
                       const std::string& extra = "SPACING 0.5 0.25 2\nORIGIN -1 2.5 3\n") {
  std::uint64_t count = 1;  // unsigned: the overflow test's product wraps rather than being UB
  std::istringstream in(dims);
  for (std::uint64_t d; in >> d;) count *= d;
  return "# vtk DataFile Version 3.0\nhvr test volume\n" + mode + "\nDATASET STRUCTURED_POINTS\nDIMENSIONS " + dims +
         "\n" + extra + "POINT_DATA " + std::to_string(count) + "\nSCALARS scalars " + type +
         "\nLOOKUP_TABLE default\n";
}

TEST(VolumeIo, ReadsAsciiVtk) {
  const fs::path dir = test_dir();
  write_file(dir / "f.vtk", vtk_header("ASCII", "3 2 1", "float") + "0 1.5 -2.25\n1e-3 nan inf\n");
  const Volume f = read_volume(dir / "f.vtk");
  EXPECT_EQ(f.dims(), glm::ivec3(3, 2, 1));
  EXPECT_EQ(f.type(), ScalarType::kFloat32);
  EXPECT_EQ(f.spacing(), glm::dvec3(0.5, 0.25, 2.0));
  EXPECT_EQ(f.origin(), glm::dvec3(-1.0, 2.5, 3.0));
  EXPECT_EQ(f.value(2), -2.25);
  EXPECT_EQ(f.value(3), static_cast<double>(1e-3f));
  EXPECT_TRUE(std::isnan(f.value(4)));
  EXPECT_EQ(f.value(5), std::numeric_limits<double>::infinity());

  write_file(dir / "c.vtk", vtk_header("ASCII", "2 2 1", "char 1") + "-128 127\n0 5");
  const Volume c = read_volume(dir / "c.vtk");
  EXPECT_EQ(c.type(), ScalarType::kFloat32);
  EXPECT_EQ(c.value(0), -128.0);
  EXPECT_EQ(c.value(1), 127.0);

  write_file(dir / "u.vtk", vtk_header("ascii", "2 1 1", "unsigned_short", "ASPECT_RATIO 2 3 4\n") + "65535 7\n");
  const Volume u = read_volume(dir / "u.vtk");
  EXPECT_EQ(u.type(), ScalarType::kUint16);
  EXPECT_EQ(u.spacing(), glm::dvec3(2.0, 3.0, 4.0));
  EXPECT_EQ(u.value(0), 65535.0);
}

TEST(VolumeIo, ReadsBinaryVtk) {
  const fs::path dir = test_dir();
  std::vector<float> f(24);
  std::vector<std::int16_t> s(24);
  std::vector<std::uint16_t> u(24);
  for (std::size_t i = 0; i < 24; ++i) {
    f[i] = static_cast<float>(i) * 0.125f - 1.0f;
    s[i] = static_cast<std::int16_t>(static_cast<int>(i) * 2000 - 30000);
    u[i] = static_cast<std::uint16_t>(i * 2801);
  }
  f[3] = std::numeric_limits<float>::quiet_NaN();
  // BINARY legacy VTK is big-endian whatever the host.
  write_file(dir / "f.vtk", vtk_header("BINARY", "4 3 2", "float 1") + bytes_of(f, true) + "\n");
  write_file(dir / "s.vtk", vtk_header("BINARY", "4 3 2", "short") + bytes_of(s, true));
  write_file(dir / "u.vtk", vtk_header("BINARY", "4 3 2", "unsigned_short") + bytes_of(u, true) + "\n\n");
  const Volume vf = read_volume(dir / "f.vtk");
  const Volume vs = read_volume(dir / "s.vtk");
  const Volume vu = read_volume(dir / "u.vtk");
  EXPECT_EQ(vf.dims(), glm::ivec3(4, 3, 2));
  EXPECT_EQ(vs.type(), ScalarType::kFloat32);
  EXPECT_EQ(vu.type(), ScalarType::kUint16);
  EXPECT_EQ(vf.origin(), glm::dvec3(-1.0, 2.5, 3.0));
  for (std::size_t i = 0; i < 24; ++i) {
    if (i == 3) {
      EXPECT_TRUE(std::isnan(vf.value(i)));
    } else {
      EXPECT_EQ(vf.value(i), f[i]);
    }
    EXPECT_EQ(vs.value(i), s[i]);
    EXPECT_EQ(vu.value(i), u[i]);
  }

  // No LOOKUP_TABLE line (accepted by newer VTK): data follows SCALARS directly.
  std::string header = vtk_header("BINARY", "4 3 2", "unsigned_char");
  header.erase(header.find("LOOKUP_TABLE"));
  write_file(dir / "b.vtk", header + bytes_of(iota_u8(24)));
  EXPECT_EQ(read_volume(dir / "b.vtk").value(1), iota_u8(24)[1]);
}

TEST(VolumeIo, RejectsTruncatedVtk) {
  const fs::path dir = test_dir();
  write_file(dir / "bin.vtk", vtk_header("BINARY", "4 3 2", "float") + std::string(95, '\0'));
  expect_rejected(dir / "bin.vtk", "header says 4x3x2 float32 = 96 bytes, file holds 95");
  write_file(dir / "ascii.vtk", vtk_header("ASCII", "2 2 2", "unsigned_char") + "1 2 3 4 5 6 7");
  expect_rejected(dir / "ascii.vtk", "header says 2x2x2 uint8 = 8 values, file holds 7");
}

TEST(VolumeIo, RejectsVtkTrailingData) {
  const fs::path dir = test_dir();
  write_file(dir / "bin.vtk", vtk_header("BINARY", "2 2 2", "unsigned_char") + std::string(8, '\0') +
                                  "\nSCALARS second float\nLOOKUP_TABLE default\n" + std::string(32, '\0'));
  expect_rejected(dir / "bin.vtk", "only one data array is supported");
  write_file(dir / "ascii.vtk", vtk_header("ASCII", "2 2 1", "unsigned_char") + "1 2 3 4 5\n");
  expect_rejected(dir / "ascii.vtk", "unexpected \"5\" after the 4 scalar values");
}

TEST(VolumeIo, RejectsVtkUnsupportedContent) {
  const fs::path dir = test_dir();
  write_file(dir / "vec.vtk", vtk_header("ASCII", "2 1 1", "float 3") + "1 2 3 4 5 6\n");
  expect_rejected(dir / "vec.vtk", "SCALARS with \"3\" components: only 1 is supported");
  for (const std::string type : {"double", "int", "unsigned_int", "long", "bit"}) {
    write_file(dir / (type + ".vtk"), vtk_header("ASCII", "2 1 1", type) + "1 2\n");
    expect_rejected(dir / (type + ".vtk"), "SCALARS type \"" + type + "\" is not supported");
  }
  write_file(dir / "grid.vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_GRID\n");
  expect_rejected(dir / "grid.vtk", "dataset type \"STRUCTURED_GRID\" is not supported");
  write_file(dir / "cells.vtk", "# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_POINTS\n"
                                "DIMENSIONS 1 1 1\nCELL_DATA 1\n");
  expect_rejected(dir / "cells.vtk", "unsupported keyword \"CELL_DATA\"");
  std::string vectors = vtk_header("ASCII", "2 1 1", "float");
  vectors.replace(vectors.find("SCALARS scalars float"), 21, "VECTORS v float");
  write_file(dir / "vectors.vtk", vectors + "1 2 3 4 5 6\n");
  expect_rejected(dir / "vectors.vtk", "expected SCALARS after POINT_DATA");
}

TEST(VolumeIo, RejectsVtkBadGeometry) {
  const fs::path dir = test_dir();
  write_file(dir / "zero.vtk", vtk_header("ASCII", "2 0 2", "float"));
  expect_rejected(dir / "zero.vtk", "dimension y = 0 is outside [1, 65535]");
  write_file(dir / "big.vtk", vtk_header("BINARY", "70000 1 1", "unsigned_char") + std::string(70000, '\0'));
  expect_rejected(dir / "big.vtk", "dimension x = 70000 is outside [1, 65535]");
  write_file(dir / "overflow.vtk", vtk_header("BINARY", "4294967296 4294967296 4294967296", "unsigned_char"));
  expect_rejected(dir / "overflow.vtk", "dimension x = 4294967296 is outside");
  write_file(dir / "spacing.vtk", vtk_header("ASCII", "2 1 1", "float", "SPACING 1 0 1\n") + "1 2\n");
  expect_rejected(dir / "spacing.vtk", "spacing y = 0 is not a positive finite number");
  write_file(dir / "negative.vtk", vtk_header("ASCII", "2 1 1", "float", "SPACING 1 1 -3\n") + "1 2\n");
  expect_rejected(dir / "negative.vtk", "spacing z = -3");
  write_file(dir / "nan.vtk", vtk_header("BINARY", "2 1 1", "unsigned_char", "SPACING nan 1 1\n") + "ab");
  expect_rejected(dir / "nan.vtk", "spacing x = nan");
  std::string mismatch = vtk_header("ASCII", "2 2 2", "unsigned_char");
  mismatch.replace(mismatch.find("POINT_DATA 8"), 12, "POINT_DATA 9");
  write_file(dir / "count.vtk", mismatch + "1 2 3 4 5 6 7 8 9\n");
  expect_rejected(dir / "count.vtk", "POINT_DATA 9 does not match DIMENSIONS 2x2x2 = 8");
}

TEST(VolumeIo, RejectsVtkOverVolumeLimit) {
  const ScopedBudget budget(std::uint64_t{1} << 34);  // 16 GiB whatever this machine has
  const fs::path dir = test_dir();
  const std::string header = vtk_header("BINARY", "65535 65535 5", "unsigned_char");
  write_file(dir / "huge.vtk", header);
  fs::resize_file(dir / "huge.vtk", header.size() + std::uint64_t{65535} * 65535 * 5);  // sparse
  expect_rejected(dir / "huge.vtk", "more than the memory budget");
  fs::remove(dir / "huge.vtk");
}

TEST(VolumeIo, RejectsMalformedVtk) {
  const fs::path dir = test_dir();
  write_file(dir / "garbage.vtk", std::string(300, '\x01'));
  expect_rejected(dir / "garbage.vtk", "not a legacy VTK file");
  write_file(dir / "mode.vtk", "# vtk DataFile Version 2.0\nt\nXML\n");
  expect_rejected(dir / "mode.vtk", "third line must be ASCII or BINARY");
  write_file(dir / "nodims.vtk", "# vtk DataFile Version 2.0\nt\nASCII\nDATASET STRUCTURED_POINTS\nPOINT_DATA 1\n");
  expect_rejected(dir / "nodims.vtk", "DIMENSIONS is missing");
  write_file(dir / "ends.vtk", "# vtk DataFile Version 2.0\nt\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 1 1 1\n");
  expect_rejected(dir / "ends.vtk", "file ends before POINT_DATA");
  write_file(dir / "word.vtk", vtk_header("ASCII", "2 1 1", "unsigned_char") + "1 x\n");
  expect_rejected(dir / "word.vtk", "value \"x\" (voxel 1) is not a uint8 integer");
  write_file(dir / "range.vtk", vtk_header("ASCII", "2 1 1", "unsigned_char") + "1 256\n");
  expect_rejected(dir / "range.vtk", "value \"256\" (voxel 1) is not a uint8 integer");
  write_file(dir / "dims.vtk", vtk_header("ASCII", "2 1", "unsigned_char") + "1 2\n");
  expect_rejected(dir / "dims.vtk", "DIMENSIONS: expected 3 values, got 2");
  expect_rejected(dir / "absent.vtk", "file not found");
}

// ------------------------------------------------------------------------------------------
// Dispatch and atomic writes

TEST(VolumeIo, RejectsUnknownVolumeFormat) {
  const fs::path dir = test_dir();
  write_file(dir / "v.mha", "whatever");
  expect_rejected(dir / "v.mha", "unknown volume format");
  const std::string message = input_error([&] { write_volume(Volume({1, 1, 1}, ScalarType::kUint8), dir / "v.vtk"); });
  EXPECT_THAT(message, HasSubstr((dir / "v.vtk").string() + ": cannot write a volume in this format"));
  EXPECT_FALSE(fs::exists(dir / "v.vtk"));
}

TEST(VolumeIo, WritesLeaveNoTemporaryFiles) {
  const fs::path dir = test_dir();
  write_volume(patterned({2, 2, 2}, ScalarType::kUint8, kSpacing, kOrigin), dir / "a.nrrd");
  write_volume(patterned({2, 2, 2}, ScalarType::kUint8, kSpacing, kOrigin), dir / "a.nrrd");  // replaces
  write_volume(patterned({2, 2, 2}, ScalarType::kUint8, kSpacing, kOrigin), dir / "b.raw");
  write_text_atomic(dir / "c.txt", "hello\n");
  std::vector<std::string> names;
  for (const auto& entry : fs::directory_iterator(dir)) names.push_back(entry.path().filename().string());
  EXPECT_THAT(names, testing::UnorderedElementsAre("a.nrrd", "b.raw", "b.raw.json", "c.txt"));
}

TEST(VolumeIo, WriteTextAtomicReplacesContent) {
  const fs::path dir = test_dir();
  write_text_atomic(dir / "t.json", "{\"a\": 1}\n");
  write_text_atomic(dir / "t.json", "short");
  EXPECT_EQ(read_file(dir / "t.json"), "short");
}

TEST(VolumeIo, WriteIntoMissingFolderIsRuntimeError) {
  const fs::path dir = test_dir();
  EXPECT_THROW(write_text_atomic(dir / "no" / "t.txt", "x"), RuntimeError);
  EXPECT_THROW(write_volume(Volume({1, 1, 1}, ScalarType::kUint8), dir / "no" / "v.nrrd"), RuntimeError);
  EXPECT_THROW(write_image(Image(2, 2), dir / "no" / "i.png"), RuntimeError);
  EXPECT_FALSE(fs::exists(dir / "no"));
}

// ------------------------------------------------------------------------------------------
// Images

// Associated colours with a range of alphas, including 0 and 1.
Image test_image() {
  Image image(5, 3);
  for (int y = 0; y < image.height(); ++y) {
    for (int x = 0; x < image.width(); ++x) {
      const float a = static_cast<float>(x) / 4.0f * (y == 2 ? 0.37f : 1.0f);
      const glm::vec3 straight(0.9f - 0.2f * static_cast<float>(y), 0.1f * static_cast<float>(x), 0.333f);
      image.at(x, y) = glm::vec4(straight * a, a);
    }
  }
  image.at(0, 0) = glm::vec4(0.0f);
  return image;
}

float max_abs_difference(const Image& a, const Image& b) {
  float worst = 0.0f;
  for (std::size_t i = 0; i < a.pixels().size(); ++i) {
    for (int c = 0; c < 4; ++c) worst = std::max(worst, std::abs(a.pixels()[i][c] - b.pixels()[i][c]));
  }
  return worst;
}

// Quantised files store straight colour s and alpha a, each rounded to the nearest code (error
// <= half a step, q/2). Associated colour read back is s' * a' with |s' a' - s a| <= (s + a) q/2
// + (q/2)^2 <= q + (q/2)^2 since s, a <= 1; alpha itself is within q/2.
void expect_round_trip(const fs::path& path, float step) {
  const Image expected = test_image();
  write_image(expected, path);
  const Image actual = read_image(path);
  ASSERT_EQ(actual.width(), expected.width());
  ASSERT_EQ(actual.height(), expected.height());
  const float half = step / 2.0f;
  for (std::size_t i = 0; i < expected.pixels().size(); ++i) {
    const glm::vec4 e = expected.pixels()[i], a = actual.pixels()[i];
    EXPECT_NEAR(a.a, e.a, half * 1.0001f) << "pixel " << i;
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(a[c], e[c], step + half * half + 1e-6f) << "pixel " << i << " channel " << c;
    EXPECT_LE(a.r, a.a + 1e-6f) << "associated colour never exceeds alpha; pixel " << i;
  }
}

TEST(ImageIo, RoundTripsPng) {
  const fs::path dir = test_dir();
  expect_round_trip(dir / "i.png", 1.0f / 255.0f);  // 8-bit codes
}

TEST(ImageIo, RoundTripsTiff) {
  const fs::path dir = test_dir();
  expect_round_trip(dir / "i.tif", 1.0f / 65535.0f);  // 16-bit codes
  expect_round_trip(dir / "i.tiff", 1.0f / 65535.0f);
}

TEST(ImageIo, RoundTripsExrExactly) {
  const fs::path dir = test_dir();
  Image expected = test_image();
  expected.at(1, 1) = glm::vec4(2.5f, 0.0f, 0.25f, 0.5f);  // float EXR keeps HDR, associated colour
  write_image(expected, dir / "i.exr");
  EXPECT_EQ(max_abs_difference(read_image(dir / "i.exr"), expected), 0.0f);  // 32-bit float, no conversion
}

TEST(ImageIo, PngStoresStraightAlpha) {
  const fs::path dir = test_dir();
  Image image(1, 1, glm::vec4(0.25f, 0.125f, 0.0f, 0.5f));  // straight (0.5, 0.25, 0)
  write_image(image, dir / "s.png");
  const Image png = read_image(dir / "s.png");
  // 8-bit: straight 0.5 -> code 128, alpha 0.5 -> 128, read back 128/255 * 128/255.
  EXPECT_NEAR(png.at(0, 0).r, (128.0f / 255) * (128.0f / 255), 1e-6f);
  EXPECT_NEAR(png.at(0, 0).a, 128.0f / 255, 1e-6f);
}

TEST(ImageIo, RejectsBadImagePaths) {
  const fs::path dir = test_dir();
  std::string message = input_error([&] { write_image(Image(1, 1), dir / "i.bmp"); });
  EXPECT_THAT(message, HasSubstr((dir / "i.bmp").string() + ": unknown image format"));
  message = input_error([&] { read_image(dir / "i.jpg"); });
  EXPECT_THAT(message, HasSubstr((dir / "i.jpg").string() + ": unknown image format"));
  message = input_error([&] { read_image(dir / "absent.png"); });
  EXPECT_THAT(message, HasSubstr((dir / "absent.png").string() + ": file not found"));
  write_file(dir / "garbage.png", std::string(100, 'x'));
  message = input_error([&] { read_image(dir / "garbage.png"); });
  EXPECT_THAT(message, HasSubstr((dir / "garbage.png").string() + ": cannot read image"));
  EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  EXPECT_FALSE(fs::exists(dir / "i.bmp"));
}

}  // namespace
}  // namespace hvr::io
