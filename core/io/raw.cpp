// Headerless .raw volumes described by a "<file>.json" sidecar (dims, type, spacing, origin,
// endian), read and written.
#include <cerrno>
#include <cstring>
#include <fstream>
#include <limits>

#include <nlohmann/json.hpp>

#include "core/io/readers.h"

namespace hvr::io::detail {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

fs::path sidecar_path(const fs::path& path) { return fs::path(path.string() + ".json"); }

std::array<double, 3> number_triple(const fs::path& sidecar, const json& doc, const char* key) {
  const json& value = doc.at(key);
  if (!value.is_array() || value.size() != 3) fail(sidecar, key, ": expected an array of 3 numbers");
  std::array<double, 3> out{};
  for (std::size_t a = 0; a < 3; ++a) {
    if (!value[a].is_number()) fail(sidecar, key, "[", a, "]: expected a number");
    out[a] = value[a].get<double>();
  }
  return out;
}

}  // namespace

Volume read_raw(const fs::path& path) {
  const fs::path sidecar = sidecar_path(path);
  require_file(path, sidecar, "sidecar ");
  json doc;
  {
    std::ifstream in(sidecar, std::ios::binary);
    if (!in) fail(sidecar, "cannot open: ", std::strerror(errno));
    try {
      doc = json::parse(in);
    } catch (const json::exception& e) {
      // One line, e.g. "[json.exception.parse_error.101] parse error at line 1, column 5: ...";
      // a number too large for a double ("1e400") is out_of_range.406.
      fail(sidecar, "invalid JSON: ", e.what());
    }
  }
  if (!doc.is_object()) fail(sidecar, "expected a JSON object");
  for (const auto& [key, value] : doc.items()) {
    if (key != "dims" && key != "type" && key != "spacing" && key != "origin" && key != "endian") {
      fail(sidecar, "unknown key \"", key, "\" (dims, type, spacing, origin, endian are allowed)");
    }
  }
  if (!doc.contains("dims")) fail(sidecar, "required key \"dims\" is missing");
  if (!doc.contains("type")) fail(sidecar, "required key \"type\" is missing");

  VolumeHeader header;
  const json& dims = doc.at("dims");
  if (!dims.is_array() || dims.size() != 3) fail(sidecar, "dims: expected an array of 3 integers");
  for (std::size_t a = 0; a < 3; ++a) {
    constexpr std::int64_t kMax = std::numeric_limits<std::int64_t>::max();
    if (dims[a].is_number_unsigned() && dims[a].get<std::uint64_t>() > static_cast<std::uint64_t>(kMax)) {
      header.dims[a] = kMax;  // still rejected, by the extent check, with the rule's message
    } else if (dims[a].is_number_integer()) {
      header.dims[a] = dims[a].get<std::int64_t>();
    } else {
      fail(sidecar, "dims[", a, "]: expected an integer");
    }
  }
  const json& type = doc.at("type");
  const std::optional<FileType> file_type =
      type.is_string() ? file_type_from_name(type.get<std::string>()) : std::nullopt;
  if (!file_type) fail(sidecar, "type ", type.dump(), " is not supported (", kSupportedTypes, " are)");
  header.type = *file_type;
  if (doc.contains("spacing")) {
    const auto s = number_triple(sidecar, doc, "spacing");
    header.spacing = glm::dvec3(s[0], s[1], s[2]);
  }
  if (doc.contains("origin")) {
    const auto o = number_triple(sidecar, doc, "origin");
    header.origin = glm::dvec3(o[0], o[1], o[2]);
  }
  DataLayout layout;
  layout.file = path;
  // No "endian" means little-endian: what every current host writes.
  if (doc.contains("endian")) {
    const json& endian = doc.at("endian");
    if (endian != "little" && endian != "big") fail(sidecar, "endian ", endian.dump(), " is neither \"little\" nor \"big\"");
    layout.endian = endian == "little" ? Endian::kLittle : Endian::kBig;
  }
  return read_voxels(path, header, layout);
}

void write_raw(const Volume& volume, const fs::path& path) {
  const glm::ivec3 d = volume.dims();
  const glm::dvec3 s = volume.spacing(), o = volume.origin();
  // nlohmann writes doubles with enough digits to read back exactly.
  const json doc = {{"dims", {d.x, d.y, d.z}},
                    {"type", std::string(to_string(file_type_of(volume.type())))},
                    {"spacing", {s.x, s.y, s.z}},
                    {"origin", {o.x, o.y, o.z}},
                    {"endian", std::string(to_string(native_endian()))}};
  // Data first, then the sidecar that makes it readable.
  write_atomically(path, false, [&](const fs::path& temp) {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) write_failed(path, std::strerror(errno));
    out.write(static_cast<const char*>(volume.data()), static_cast<std::streamsize>(volume.size_bytes()));
    out.close();
    if (!out) write_failed(path, std::strerror(errno));
  });
  const fs::path sidecar = sidecar_path(path);
  write_atomically(sidecar, false, [&](const fs::path& temp) {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) write_failed(sidecar, std::strerror(errno));
    out << doc.dump(2) << "\n";
    out.close();
    if (!out) write_failed(sidecar, std::strerror(errno));
  });
}

}  // namespace hvr::io::detail
