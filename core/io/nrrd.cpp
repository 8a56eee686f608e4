// NRRD volumes (.nrrd attached, .nhdr detached; raw or gzip encoding), parsed by hand from the
// NRRD0001-0005 format (teem.sourceforge.net/nrrd/format.html), and the gzip .nrrd writer.
#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <map>

#include <zlib.h>

#include "core/io/readers.h"

namespace hvr::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr std::size_t kMaxHeaderBytes = std::size_t{1} << 20;

// Every field of the NRRD0005 specification, under its canonical name; the spec allows a few
// alternative spellings, mapped here too.
const std::map<std::string, std::string, std::less<>>& field_names() {
  static const std::map<std::string, std::string, std::less<>> names = {
      {"dimension", "dimension"}, {"type", "type"}, {"block size", "block size"},
      {"blocksize", "block size"}, {"encoding", "encoding"}, {"endian", "endian"},
      {"content", "content"}, {"min", "min"}, {"max", "max"}, {"old min", "old min"},
      {"oldmin", "old min"}, {"old max", "old max"}, {"oldmax", "old max"},
      {"data file", "data file"}, {"datafile", "data file"}, {"line skip", "line skip"},
      {"lineskip", "line skip"}, {"byte skip", "byte skip"}, {"byteskip", "byte skip"},
      {"space", "space"}, {"space dimension", "space dimension"}, {"space units", "space units"},
      {"space origin", "space origin"}, {"space directions", "space directions"},
      {"measurement frame", "measurement frame"}, {"sample units", "sample units"},
      {"sampleunits", "sample units"}, {"number", "number"}, {"sizes", "sizes"},
      {"spacings", "spacings"}, {"thicknesses", "thicknesses"}, {"axis mins", "axis mins"},
      {"axismins", "axis mins"}, {"axis maxs", "axis maxs"}, {"axismaxs", "axis maxs"},
      {"centers", "centers"}, {"centerings", "centers"}, {"kinds", "kinds"},
      {"labels", "labels"}, {"units", "units"},
  };
  return names;
}

std::optional<FileType> nrrd_type(std::string_view name) {
  static const std::map<std::string, FileType, std::less<>> types = {
      {"signed char", FileType::kInt8}, {"int8", FileType::kInt8}, {"int8_t", FileType::kInt8},
      {"uchar", FileType::kUint8}, {"unsigned char", FileType::kUint8}, {"uint8", FileType::kUint8},
      {"uint8_t", FileType::kUint8}, {"short", FileType::kInt16}, {"short int", FileType::kInt16},
      {"signed short", FileType::kInt16}, {"signed short int", FileType::kInt16},
      {"int16", FileType::kInt16}, {"int16_t", FileType::kInt16}, {"ushort", FileType::kUint16},
      {"unsigned short", FileType::kUint16}, {"unsigned short int", FileType::kUint16},
      {"uint16", FileType::kUint16}, {"uint16_t", FileType::kUint16},
      {"float", FileType::kFloat32},
  };
  const auto it = types.find(name);
  if (it == types.end()) return std::nullopt;
  return it->second;
}

std::string_view nrrd_type_name(ScalarType type) {
  switch (type) {
    case ScalarType::kUint8: return "uint8";
    case ScalarType::kUint16: return "uint16";
    case ScalarType::kFloat32: return "float";
  }
  return "?";
}

// Header text may be garbage; quote it only when it is printable and short.
std::string quoted(std::string_view text) {
  for (char c : text) {
    if (!std::isprint(static_cast<unsigned char>(c))) return "(unprintable)";
  }
  if (text.size() > 60) return "\"" + std::string(text.substr(0, 60)) + "...\"";
  // Appending, not "\"" + std::string(...): GCC 12 reports a false -Wrestrict for that at -O2.
  std::string out = "\"";
  out.append(text).append("\"");
  return out;
}

std::string collapse_spaces(std::string_view text) {
  std::string out;
  for (std::string_view token : split_whitespace(text)) {
    if (!out.empty()) out += ' ';
    out += token;
  }
  return out;
}

std::array<std::int64_t, 3> parse_sizes(const fs::path& path, std::string_view value) {
  const auto tokens = split_whitespace(value);
  if (tokens.size() != 3) fail(path, "sizes: expected 3 values, got ", tokens.size());
  std::array<std::int64_t, 3> sizes{};
  for (int a = 0; a < 3; ++a) {
    if (!parse_int(tokens[a], sizes[a])) fail(path, "sizes: ", quoted(tokens[a]), " is not an integer");
  }
  return sizes;
}

glm::dvec3 parse_spacings(const fs::path& path, std::string_view value) {
  const auto tokens = split_whitespace(value);
  if (tokens.size() != 3) fail(path, "spacings: expected 3 values, got ", tokens.size());
  glm::dvec3 spacing;
  for (int a = 0; a < 3; ++a) {
    // "nan" (unknown spacing) parses, and the Volume constructor rejects it by name.
    if (!parse_double(tokens[a], spacing[a])) fail(path, "spacings: ", quoted(tokens[a]), " is not a number");
  }
  return spacing;
}

// "(x,y,z)" vectors separated by spaces; "none" for a non-spatial axis.
std::vector<std::optional<glm::dvec3>> parse_vectors(const fs::path& path, std::string_view field,
                                                     std::string_view value) {
  std::vector<std::optional<glm::dvec3>> vectors;
  value = trim(value);
  while (!value.empty()) {
    if (value.starts_with("none")) {
      vectors.emplace_back();
      value = trim(value.substr(4));
      continue;
    }
    const std::size_t close = value.find(')');
    if (value.front() != '(' || close == std::string_view::npos) {
      fail(path, field, ": expected vectors like (1,0,0), got ", quoted(value));
    }
    std::string_view inside = value.substr(1, close - 1);
    glm::dvec3 v;
    int n = 0;
    while (true) {
      const std::size_t comma = inside.find(',');
      const std::string_view part = trim(inside.substr(0, comma));
      if (n == 3 || !parse_double(part, v[n])) {
        fail(path, field, ": ", quoted(value.substr(0, close + 1)), " is not a vector of 3 numbers");
      }
      ++n;
      if (comma == std::string_view::npos) break;
      inside.remove_prefix(comma + 1);
    }
    if (n != 3) fail(path, field, ": ", quoted(value.substr(0, close + 1)), " is not a vector of 3 numbers");
    vectors.emplace_back(v);
    value = trim(value.substr(close + 1));
  }
  return vectors;
}

// The grid must be axis-aligned with axis i along world axis i: only then is a voxel's position
// origin + index * spacing, which is all a Volume can say. A permuted or oblique grid is refused
// rather than silently resampled; the vector lengths become the spacing.
glm::dvec3 spacing_from_directions(const fs::path& path, std::string_view value) {
  const auto vectors = parse_vectors(path, "space directions", value);
  if (vectors.size() != 3) fail(path, "space directions: expected 3 vectors, got ", vectors.size());
  const char* axes = "xyz";
  glm::dvec3 spacing;
  for (int a = 0; a < 3; ++a) {
    if (!vectors[a]) fail(path, "space directions: axis ", a, " is \"none\"; all 3 axes must be spatial");
    const glm::dvec3 v = *vectors[a];
    for (int b = 0; b < 3; ++b) {
      if (b != a && v[b] != 0.0) {
        fail(path, "space directions: axis ", a, " is (", format_double(v.x), ",", format_double(v.y),
             ",", format_double(v.z), "), not along ", axes[a],
             " (only axis-aligned grids with axis i along world axis i are supported)");
      }
    }
    spacing[a] = std::abs(v[a]);  // the length of a vector with one non-zero component
  }
  return spacing;
}

glm::dvec3 parse_origin(const fs::path& path, std::string_view value) {
  const auto vectors = parse_vectors(path, "space origin", value);
  if (vectors.size() != 1 || !vectors[0]) fail(path, "space origin: expected one vector like (0,0,0)");
  return *vectors[0];
}

std::int64_t parse_skip(const fs::path& path, std::string_view field, std::string_view value, std::int64_t lowest) {
  std::int64_t skip = 0;
  if (!parse_int(trim(value), skip)) fail(path, field, ": ", quoted(value), " is not an integer");
  if (lowest == 0 ? skip != 0 : skip < lowest || skip > (std::int64_t{1} << 40))
    fail(path, field, " ", skip, lowest == 0 ? " is not supported (only 0)" : " is not supported (-1 or 0 .. 2^40)");
  return skip;
}

}  // namespace

Volume read_nrrd(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open: ", std::strerror(errno));
  LineReader lines(in, path, kMaxHeaderBytes);
  std::string line;
  if (!lines.next(line) || line.size() != 8 || !line.starts_with("NRRD000") || line[7] < '1' ||
      line[7] > '5') {
    fail(path, "not a NRRD file (the first line is not NRRD0001 to NRRD0005)");
  }

  std::map<std::string, std::string, std::less<>> fields;
  bool ended_by_blank_line = false;
  for (int number = 2; lines.next(line); ++number) {
    if (trim(line).empty()) {
      ended_by_blank_line = true;
      break;
    }
    if (line.front() == '#') continue;
    const std::size_t pair = line.find(":=");
    const std::size_t colon = line.find(": ");
    if (pair != std::string::npos && (colon == std::string::npos || pair < colon)) continue;  // key/value metadata
    if (colon == std::string::npos) fail(path, "line ", number, " is not \"field: value\"");
    const std::string_view key = std::string_view(line).substr(0, colon);
    const auto name = field_names().find(key);
    if (name == field_names().end()) fail(path, "line ", number, ": unknown field ", quoted(key));
    if (!fields.emplace(name->second, std::string(trim(std::string_view(line).substr(colon + 2)))).second) {
      fail(path, "field \"", name->second, "\" appears twice");
    }
  }
  const std::uint64_t data_offset = lines.offset();
  auto field = [&](std::string_view name) -> const std::string* {
    const auto it = fields.find(name);
    return it == fields.end() ? nullptr : &it->second;
  };
  auto required = [&](std::string_view name) -> const std::string& {
    const std::string* value = field(name);
    if (value == nullptr) fail(path, "required field \"", name, "\" is missing");
    return *value;
  };

  VolumeHeader header;
  const std::string type_name = collapse_spaces(to_lower(required("type")));
  const std::optional<FileType> type = nrrd_type(type_name);
  if (!type) fail(path, "type ", quoted(type_name), " is not supported (", kSupportedTypes, " are)");
  header.type = *type;

  std::int64_t dimension = 0;
  if (!parse_int(trim(required("dimension")), dimension)) fail(path, "dimension is not an integer");
  if (dimension != 3) fail(path, "dimension ", dimension, ": only 3-D volumes are supported");
  header.dims = parse_sizes(path, required("sizes"));

  if (const std::string* value = field("space dimension")) {
    std::int64_t space_dimension = 0;
    if (!parse_int(*value, space_dimension) || space_dimension != 3) {
      fail(path, "space dimension ", quoted(*value), ": only 3 is supported");
    }
  }
  if (const std::string* value = field("kinds")) {
    for (std::string_view kind : split_whitespace(*value)) {
      const std::string k = to_lower(kind);
      if (k != "domain" && k != "space" && k != "???" && k != "none") {
        fail(path, "kinds: ", quoted(kind), " is not a spatial axis; only scalar 3-D volumes are supported");
      }
    }
  }

  const std::string* spacings = field("spacings");
  const std::string* directions = field("space directions");
  if (spacings != nullptr) header.spacing = parse_spacings(path, *spacings);
  if (directions != nullptr) {
    const glm::dvec3 from_directions = spacing_from_directions(path, *directions);
    if (spacings != nullptr && from_directions != header.spacing) {
      fail(path, "spacings and space directions disagree");
    }
    header.spacing = from_directions;
  }
  if (const std::string* value = field("space origin")) header.origin = parse_origin(path, *value);

  DataLayout layout;
  const std::string encoding = to_lower(required("encoding"));
  if (encoding == "gzip" || encoding == "gz") {
    layout.gzip = true;
  } else if (encoding != "raw") {
    fail(path, "encoding ", quoted(encoding), " is not supported (raw and gzip are)");
  }
  if (bytes_per_element(header.type) > 1) {
    const std::string* endian = field("endian");
    if (endian == nullptr) fail(path, "required field \"endian\" is missing (", to_string(header.type), " data)");
    const std::string e = to_lower(*endian);
    if (e != "little" && e != "big") fail(path, "endian ", quoted(*endian), " is neither little nor big");
    layout.endian = e == "little" ? Endian::kLittle : Endian::kBig;
  }
  // byte skip: bytes before the voxels in the (decoded) data; -1 (raw only): the voxels end the file.
  std::int64_t byte_skip = 0;
  if (const std::string* value = field("byte skip")) byte_skip = parse_skip(path, "byte skip", *value, -1);
  if (byte_skip == -1 && layout.gzip) fail(path, "byte skip -1 (the voxels end the file) needs raw encoding");
  if (const std::string* value = field("line skip")) parse_skip(path, "line skip", *value, 0);

  if (const std::string* value = field("data file")) {
    const auto tokens = split_whitespace(*value);
    if (tokens.size() != 1 || tokens[0] == "LIST") {
      fail(path, "data file ", quoted(*value), " names several files, which is not supported");
    }
    const fs::path data = fs::path(std::string(tokens[0]));
    layout.file = data.is_absolute() ? data : path.parent_path() / data;
    require_file(path, layout.file, "data ");
  } else {
    if (!ended_by_blank_line) {
      fail(path, "no data follows the header (no blank line ends it and there is no \"data file\")");
    }
    layout.file = path;
    layout.offset = data_offset;
  }
  if (byte_skip > 0) {
    if (layout.gzip) layout.decoded_offset = static_cast<std::uint64_t>(byte_skip);
    else layout.offset += static_cast<std::uint64_t>(byte_skip);
  } else if (byte_skip == -1) {
    std::error_code ec;
    const std::uint64_t size = fs::file_size(layout.file, ec);
    if (ec) fail(layout.file, "cannot read its size: ", ec.message());
    const std::uint64_t bytes = static_cast<std::uint64_t>(header.dims[0]) * static_cast<std::uint64_t>(header.dims[1]) *
                                static_cast<std::uint64_t>(header.dims[2]) * bytes_per_element(header.type);
    if (size < layout.offset + bytes)
      fail(layout.file, "holds ", size - std::min(size, layout.offset), " bytes of data, fewer than the ", bytes,
           " the header describes");
    layout.offset = size - bytes;
  }
  return read_voxels(path, header, layout);
}

namespace {

// Deflates into `out` as a single gzip member.
void write_gzip(const fs::path& target, std::ofstream& out, const unsigned char* data, std::size_t size) {
  z_stream z{};
  // 15 + 16: the largest window, with a gzip (not zlib) wrapper as NRRD's "gzip" encoding means.
  if (deflateInit2(&z, Z_DEFAULT_COMPRESSION, Z_DEFLATED, 15 + 16, 8, Z_DEFAULT_STRATEGY) != Z_OK) {
    write_failed(target, "zlib: deflateInit2 failed");
  }
  std::vector<unsigned char> buffer(std::size_t{1} << 18);
  std::size_t consumed = 0;
  int status = Z_OK;
  do {
    if (z.avail_in == 0 && consumed < size) {
      const std::size_t n = std::min<std::size_t>(size - consumed, std::size_t{1} << 30);
      z.next_in = const_cast<unsigned char*>(data + consumed);  // zlib's API is not const
      z.avail_in = static_cast<uInt>(n);
      consumed += n;
    }
    z.next_out = buffer.data();
    z.avail_out = static_cast<uInt>(buffer.size());
    status = deflate(&z, consumed == size ? Z_FINISH : Z_NO_FLUSH);
    out.write(reinterpret_cast<const char*>(buffer.data()),
              static_cast<std::streamsize>(buffer.size() - z.avail_out));
  } while (status == Z_OK || status == Z_BUF_ERROR);
  deflateEnd(&z);
  if (status != Z_STREAM_END) write_failed(target, "zlib: deflate failed");
}

}  // namespace

void write_nrrd(const Volume& volume, const fs::path& path) {
  const glm::ivec3 dims = volume.dims();
  const glm::dvec3 s = volume.spacing(), o = volume.origin();
  std::ostringstream header;
  // Spacing goes in "space directions" (not "spacings"): the spec forbids "spacings" alongside
  // "space origin", and an axis-aligned direction of length s reads back as exactly s.
  header << "NRRD0004\n"
         << "# hvr volume\n"
         << "type: " << nrrd_type_name(volume.type()) << "\n"
         << "dimension: 3\n"
         << "space dimension: 3\n"
         << "sizes: " << dims.x << " " << dims.y << " " << dims.z << "\n"
         << "space directions: (" << format_double(s.x) << ",0,0) (0," << format_double(s.y)
         << ",0) (0,0," << format_double(s.z) << ")\n"
         << "kinds: domain domain domain\n"
         << "space origin: (" << format_double(o.x) << "," << format_double(o.y) << ","
         << format_double(o.z) << ")\n"
         << "endian: " << to_string(native_endian()) << "\n"
         << "encoding: gzip\n\n";
  const std::string text = header.str();
  write_atomically(path, false, [&](const fs::path& temp) {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) write_failed(path, std::strerror(errno));
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    write_gzip(path, out, static_cast<const unsigned char*>(volume.data()), volume.size_bytes());
    out.close();
    if (!out) write_failed(path, std::strerror(errno));
  });
}

}  // namespace hvr::io::detail
