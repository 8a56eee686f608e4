// Legacy VTK STRUCTURED_POINTS volumes (.vtk), ASCII or BINARY (big-endian, as the legacy
// format specifies), with one scalar point-data array.
#include <cctype>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <type_traits>
#include <utility>

#include "core/io/readers.h"

namespace hvr::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kMaxHeaderBytes = std::size_t{1} << 20;

std::optional<FileType> vtk_type(std::string_view name) {
  if (name == "unsigned_char") return FileType::kUint8;
  if (name == "char" || name == "signed_char") return FileType::kInt8;  // VTK_CHAR is signed
  if (name == "unsigned_short") return FileType::kUint16;
  if (name == "short") return FileType::kInt16;
  if (name == "float") return FileType::kFloat32;
  return std::nullopt;
}

// The next line that is not blank, split into tokens; empty at the end of the file.
std::vector<std::string> next_tokens(LineReader& lines) {
  std::string line;
  while (lines.next(line)) {
    const auto tokens = split_whitespace(line);
    if (!tokens.empty()) return {tokens.begin(), tokens.end()};
  }
  return {};
}

template <class T>
void parse_triple(const fs::path& path, const std::vector<std::string>& tokens, T& out) {
  if (tokens.size() != 4) fail(path, tokens[0], ": expected 3 values, got ", tokens.size() - 1);
  for (int a = 0; a < 3; ++a) {
    bool ok;
    if constexpr (std::is_same_v<T, std::array<std::int64_t, 3>>) {
      ok = parse_int(tokens[a + 1], out[a]);
    } else {
      ok = parse_double(tokens[a + 1], out[a]);
    }
    if (!ok) fail(path, tokens[0], ": ", printable(tokens[a + 1]), " is not a number");
  }
}

// ASCII scalars: exactly `count` numbers of `type`, then nothing. The values are gathered before
// the volume is allocated, so memory grows with what the file really holds.
std::vector<float> read_ascii_values(const fs::path& path, std::istream& in, const VolumeHeader& header,
                                     std::uint64_t count) {
  std::vector<float> values;
  std::string token;
  const FileType type = header.type;
  auto limits = [&]() -> std::pair<std::int64_t, std::int64_t> {
    switch (type) {
      case FileType::kUint8: return {0, 255};
      case FileType::kInt8: return {-128, 127};
      case FileType::kUint16: return {0, 65535};
      case FileType::kInt16: return {-32768, 32767};
      case FileType::kFloat32: break;
    }
    return {0, 0};
  };
  while (values.size() < count && in >> token) {
    float value = 0.0f;
    if (type == FileType::kFloat32) {
      // NaN and Inf ("nan", "inf") are kept: the renderer sanitises them by its documented rule.
      if (!parse_float(token, value)) {
        fail(path, "value ", printable(token), " (voxel ", values.size(), ") is not a float32 number");
      }
    } else {
      std::int64_t integer = 0;
      const auto [lo, hi] = limits();
      if (!parse_int(token, integer) || integer < lo || integer > hi) {
        fail(path, "value ", printable(token), " (voxel ", values.size(), ") is not a ", to_string(type),
             " integer");
      }
      value = static_cast<float>(integer);  // exact: |integer| <= 65535
    }
    values.push_back(value);
  }
  if (values.size() < count) {
    fail(path, "header says ", describe(header), " = ", count, " values, file holds ", values.size());
  }
  if (in >> token) {
    fail(path, "unexpected ", printable(token), " after the ", count,
         " scalar values (only one SCALARS array is supported)");
  }
  return values;
}

}  // namespace

Volume read_vtk(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open: ", std::strerror(errno));
  LineReader lines(in, path, kMaxHeaderBytes);
  std::string line;
  if (!lines.next(line) || !to_lower(line).starts_with("# vtk datafile version")) {
    fail(path, "not a legacy VTK file (the first line is not \"# vtk DataFile Version x.y\")");
  }
  if (!lines.next(line)) fail(path, "file ends after the first line");  // the title: free text
  if (!lines.next(line)) fail(path, "file ends after the title line");
  const std::string mode = to_lower(trim(line));
  if (mode != "ascii" && mode != "binary") fail(path, "third line must be ASCII or BINARY, not ", printable(line));
  const bool binary = mode == "binary";

  std::vector<std::string> tokens = next_tokens(lines);
  if (tokens.empty() || to_lower(tokens[0]) != "dataset") fail(path, "expected a DATASET line");
  if (tokens.size() != 2 || to_lower(tokens[1]) != "structured_points") {
    fail(path, "dataset type ", tokens.size() > 1 ? printable(tokens[1]) : "(none)",
         " is not supported (only STRUCTURED_POINTS)");
  }

  VolumeHeader header;
  bool have_dims = false;
  std::int64_t point_count = -1;
  while (point_count < 0) {
    tokens = next_tokens(lines);
    if (tokens.empty()) fail(path, "file ends before POINT_DATA");
    const std::string keyword = to_lower(tokens[0]);
    if (keyword == "dimensions") {
      parse_triple(path, tokens, header.dims);
      have_dims = true;
    } else if (keyword == "spacing" || keyword == "aspect_ratio") {
      std::array<double, 3> s{};
      parse_triple(path, tokens, s);
      header.spacing = glm::dvec3(s[0], s[1], s[2]);
    } else if (keyword == "origin") {
      std::array<double, 3> o{};
      parse_triple(path, tokens, o);
      header.origin = glm::dvec3(o[0], o[1], o[2]);
    } else if (keyword == "point_data") {
      if (tokens.size() != 2 || !parse_int(tokens[1], point_count) || point_count < 0) {
        fail(path, "POINT_DATA: expected one non-negative count");
      }
    } else {
      fail(path, "unsupported keyword ", printable(tokens[0]),
           " (expected DIMENSIONS, SPACING, ORIGIN, then POINT_DATA with one SCALARS array)");
    }
  }
  if (!have_dims) fail(path, "DIMENSIONS is missing");
  check_extents(path, header.dims);
  const std::uint64_t count = static_cast<std::uint64_t>(header.dims[0]) * header.dims[1] * header.dims[2];
  if (static_cast<std::uint64_t>(point_count) != count) {
    fail(path, "POINT_DATA ", point_count, " does not match DIMENSIONS ", header.dims[0], "x",
         header.dims[1], "x", header.dims[2], " = ", count);
  }

  tokens = next_tokens(lines);
  if (tokens.empty() || to_lower(tokens[0]) != "scalars") {
    fail(path, "expected SCALARS after POINT_DATA, got ", tokens.empty() ? "the end of the file" : printable(tokens[0]),
         " (only scalar point data is supported)");
  }
  if (tokens.size() < 3 || tokens.size() > 4) fail(path, "SCALARS: expected \"SCALARS name type [components]\"");
  const std::optional<FileType> type = vtk_type(to_lower(tokens[2]));
  if (!type) {
    fail(path, "SCALARS type ", printable(tokens[2]),
         " is not supported (unsigned_char, unsigned_short, float, char, short are)");
  }
  header.type = *type;
  if (tokens.size() == 4) {
    std::int64_t components = 0;
    if (!parse_int(tokens[3], components) || components != 1) {
      fail(path, "SCALARS with ", printable(tokens[3]), " components: only 1 is supported");
    }
  }

  if (binary) {
    // LOOKUP_TABLE is optional in files from newer VTK; look for it without consuming data bytes.
    const std::uint64_t before = lines.offset();
    char peek[12] = {};
    in.read(peek, sizeof peek);
    const bool has_table = in.gcount() == sizeof peek && to_lower(std::string_view(peek, sizeof peek)) == "lookup_table";
    in.clear();
    in.seekg(static_cast<std::streamoff>(before));
    if (has_table) lines.next(line);
    DataLayout layout;
    layout.file = path;
    layout.offset = lines.offset();
    layout.endian = Endian::kBig;
    layout.trailing = Trailing::kWhitespace;
    return read_voxels(path, header, layout);
  }

  std::string token;
  const std::streampos data_start = in.tellg();
  if (in >> token && to_lower(token) == "lookup_table") {
    in >> token;  // the table's name; "default" is the grey ramp, which is not used
  } else {
    in.clear();
    in.seekg(data_start);
  }
  const std::vector<float> values = read_ascii_values(path, in, header, count);
  Volume volume(glm::ivec3(static_cast<int>(header.dims[0]), static_cast<int>(header.dims[1]),
                           static_cast<int>(header.dims[2])),
                stored_type(header.type), header.spacing, header.origin, path.string());
  for (std::size_t i = 0; i < values.size(); ++i) volume.set_value(i, values[i]);
  return volume;
}

}  // namespace hvr::io::detail
