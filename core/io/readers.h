// Internal to core/io/: the pieces the volume readers and writers share (errors, element types,
// the size-checked voxel reader, text parsing, atomic writes). Not included outside core/io/.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <istream>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "core/errors.h"
#include "core/volume.h"

namespace hvr::io::detail {

// Throws InputError("<path>: <args...>"), the one-line form of every reader error.
template <class... Args>
[[noreturn]] void fail(const std::filesystem::path& path, const Args&... args) {
  std::ostringstream out;
  out << path.string() << ": ";
  (out << ... << args);
  throw InputError(out.str());
}

// Element types a file may hold; int8 and int16 are widened to float32 on load.
enum class FileType { kUint8, kUint16, kFloat32, kInt8, kInt16 };
std::string_view to_string(FileType type);
std::size_t bytes_per_element(FileType type);
ScalarType stored_type(FileType type);
FileType file_type_of(ScalarType type);
// "uint8", "uint16", "float32", "int8", "int16"; nothing for any other name.
std::optional<FileType> file_type_from_name(std::string_view name);
inline constexpr std::string_view kSupportedTypes = "uint8, uint16, float32, int8, int16";

enum class Endian { kLittle, kBig };
Endian native_endian();
std::string_view to_string(Endian endian);

// A volume file's geometry as its header states it, before anything is validated.
struct VolumeHeader {
  std::array<std::int64_t, 3> dims{};
  FileType type = FileType::kUint8;
  glm::dvec3 spacing{1.0};
  glm::dvec3 origin{0.0};
};
std::string describe(const VolumeHeader& header);  // "256x256x113 int16"

// What may follow the voxels: nothing (raw, NRRD, NIfTI) or whitespace (VTK's final newline).
enum class Trailing { kNothing, kWhitespace };

// Where the voxels are and how they are encoded.
struct DataLayout {
  std::filesystem::path file;  // the header file itself when the data is attached
  std::uint64_t offset = 0;    // bytes before the voxels; for gzip, offset of the gzip stream
  std::uint64_t decoded_offset = 0;  // gzip only: bytes of the decoded stream before the voxels
  bool gzip = false;
  Endian endian = Endian::kLittle;
  Trailing trailing = Trailing::kNothing;
};

// Rejects extents outside [1, kMaxVolumeExtent] (the Volume rule), so that the byte count
// computed from them cannot overflow.
void check_extents(const std::filesystem::path& path, const std::array<std::int64_t, 3>& dims);

// Checks the extents, then that the data holds exactly the bytes the header promises, and
// only then allocates (through Volume's constructor, which names `path` in its errors) and
// decodes: byte order, int8/int16 widening. Never reads past what it checked.
Volume read_voxels(const std::filesystem::path& path, const VolumeHeader& header,
                   const DataLayout& layout);

// InputError unless `file` is an existing regular file; `role` prefixes the message
// ("data file ", "sidecar ") and `path` is the file the user named.
void require_file(const std::filesystem::path& path, const std::filesystem::path& file,
                  std::string_view role);
std::uint64_t file_size(const std::filesystem::path& path, const std::filesystem::path& file);

// Text parsing for the header formats. Whole-token parses: "12x" is not an integer.
std::string_view trim(std::string_view text);
std::vector<std::string_view> split_whitespace(std::string_view text);
std::string to_lower(std::string_view text);
bool parse_int(std::string_view token, std::int64_t& value);
bool parse_double(std::string_view token, double& value);
bool parse_float(std::string_view token, float& value);
// Shortest text that parses back to exactly `value`.
std::string format_double(double value);

// Reads "\n"-terminated lines (a trailing "\r" is dropped) from a binary stream, refusing
// headers longer than `max_bytes` so that a binary file is not slurped as one line.
class LineReader {
 public:
  LineReader(std::istream& in, const std::filesystem::path& path, std::size_t max_bytes)
      : in_(in), path_(path), max_bytes_(max_bytes) {}
  // The next line; false at the end of the input.
  bool next(std::string& line);
  // Bytes consumed so far: the offset of the data that follows the last line read.
  std::uint64_t offset() const { return offset_; }

 private:
  std::istream& in_;
  std::filesystem::path path_;
  std::size_t max_bytes_;
  std::uint64_t offset_ = 0;
};

// File text may be garbage: `text` quoted when it is printable (cut at 60 characters), else
// "(unprintable)". For error messages.
std::string printable(std::string_view text);

// The format readers and writers, dispatched by volume_io.cpp. Each takes an existing file.
Volume read_nifti(const std::filesystem::path& path);
Volume read_nrrd(const std::filesystem::path& path);
Volume read_raw(const std::filesystem::path& path);
Volume read_vtk(const std::filesystem::path& path);
void write_nrrd(const Volume& volume, const std::filesystem::path& path);
void write_raw(const Volume& volume, const std::filesystem::path& path);

// "<dir>/.<name>.tmp-<pid>-<n>", plus the real extension again when `keep_extension` (libraries
// that pick the format from the name, like OpenImageIO, then still see ".png").
std::filesystem::path temp_path_for(const std::filesystem::path& target, bool keep_extension);
// Calls `write(temp)` and renames temp onto `target`; on any failure the temporary is removed
// and the error passes on, so `target` is either complete or untouched.
void write_atomically(const std::filesystem::path& target, bool keep_extension,
                      const std::function<void(const std::filesystem::path& temp)>& write);
// RuntimeError("<path>: cannot write: <reason>") for a failed write of a temporary file.
[[noreturn]] void write_failed(const std::filesystem::path& target, std::string_view reason);

}  // namespace hvr::io::detail
