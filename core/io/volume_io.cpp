// read_volume / write_volume dispatch by extension, write_text_atomic, and the helpers every
// format shares: the size-checked voxel reader (raw or gzip), text parsing, atomic writes.
#include "core/io/volume_io.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <csignal>
#include <cstring>
#include <fstream>
#include <limits>

#include <zlib.h>

#include "core/io/readers.h"
#include "core/memory_budget.h"

namespace hvr::io {
namespace detail {

namespace fs = std::filesystem;

std::string printable(std::string_view text) {
  for (char c : text) {
    if (!std::isprint(static_cast<unsigned char>(c))) return "(unprintable)";
  }
  // Appending, not "\"" + std::string(...): GCC 12 reports a false -Wrestrict for that at -O2.
  std::string out = "\"";
  out.append(text.substr(0, 60)).append(text.size() > 60 ? "...\"" : "\"");
  return out;
}

std::string_view to_string(FileType type) {
  switch (type) {
    case FileType::kUint8: return "uint8";
    case FileType::kUint16: return "uint16";
    case FileType::kFloat32: return "float32";
    case FileType::kInt8: return "int8";
    case FileType::kInt16: return "int16";
  }
  return "?";
}

std::size_t bytes_per_element(FileType type) {
  switch (type) {
    case FileType::kUint8: case FileType::kInt8: return 1;
    case FileType::kUint16: case FileType::kInt16: return 2;
    case FileType::kFloat32: return 4;
  }
  return 0;
}

ScalarType stored_type(FileType type) {
  switch (type) {
    case FileType::kUint8: return ScalarType::kUint8;
    case FileType::kUint16: return ScalarType::kUint16;
    case FileType::kFloat32: case FileType::kInt8: case FileType::kInt16: return ScalarType::kFloat32;
  }
  return ScalarType::kFloat32;
}

FileType file_type_of(ScalarType type) {
  switch (type) {
    case ScalarType::kUint8: return FileType::kUint8;
    case ScalarType::kUint16: return FileType::kUint16;
    case ScalarType::kFloat32: return FileType::kFloat32;
  }
  return FileType::kFloat32;
}

std::optional<FileType> file_type_from_name(std::string_view name) {
  for (FileType t : {FileType::kUint8, FileType::kUint16, FileType::kFloat32, FileType::kInt8,
                     FileType::kInt16}) {
    if (name == to_string(t)) return t;
  }
  return std::nullopt;
}

Endian native_endian() {
  static_assert(std::endian::native == std::endian::little || std::endian::native == std::endian::big,
                "mixed-endian hosts are not supported");
  return std::endian::native == std::endian::little ? Endian::kLittle : Endian::kBig;
}

std::string_view to_string(Endian endian) { return endian == Endian::kLittle ? "little" : "big"; }

std::string describe(const VolumeHeader& header) {
  std::ostringstream out;
  out << header.dims[0] << "x" << header.dims[1] << "x" << header.dims[2] << " "
      << to_string(header.type);
  return out.str();
}

void check_extents(const fs::path& path, const std::array<std::int64_t, 3>& dims) {
  const char* axes = "xyz";
  for (int a = 0; a < 3; ++a) {
    if (dims[a] < 1 || dims[a] > kMaxVolumeExtent) {
      fail(path, "dimension ", axes[a], " = ", dims[a], " is outside [1, ", kMaxVolumeExtent, "]");
    }
  }
}

void require_file(const fs::path& path, const fs::path& file, std::string_view role) {
  std::error_code ec;
  const fs::file_status status = fs::status(file, ec);
  const std::string name = file == path ? std::string() : " \"" + file.string() + "\"";
  if (!fs::exists(status)) fail(path, role, "file", name, " not found");
  if (!fs::is_regular_file(status)) fail(path, role, "file", name, " is not a regular file");
}

std::uint64_t file_size(const fs::path& path, const fs::path& file) {
  std::error_code ec;
  const std::uintmax_t size = fs::file_size(file, ec);
  if (ec) fail(path, "cannot get the size of \"", file.string(), "\": ", ec.message());
  return size;
}

namespace {

constexpr std::size_t kChunkBytes = std::size_t{1} << 20;  // a multiple of every element size

// A stream of bytes: a region of a plain file, or the decoded content of a gzip stream.
class ByteReader {
 public:
  virtual ~ByteReader() = default;
  // Up to n bytes; fewer only at the end of the data.
  virtual std::size_t read(unsigned char* dst, std::size_t n) = 0;
};

class FileReader final : public ByteReader {
 public:
  FileReader(const fs::path& path, const fs::path& file, std::uint64_t offset)
      : in_(file, std::ios::binary) {
    if (!in_) fail(path, "cannot open \"", file.string(), "\": ", std::strerror(errno));
    in_.seekg(static_cast<std::streamoff>(offset));
    if (!in_) fail(path, "cannot seek to byte ", offset, " of \"", file.string(), "\"");
  }
  std::size_t read(unsigned char* dst, std::size_t n) override {
    in_.read(reinterpret_cast<char*>(dst), static_cast<std::streamsize>(n));
    return static_cast<std::size_t>(in_.gcount());
  }

 private:
  std::ifstream in_;
};

// Inflates gzip (or zlib) data starting at `offset` of `file`; corrupt data is an InputError.
class GzipReader final : public ByteReader {
 public:
  GzipReader(const fs::path& path, const fs::path& file, std::uint64_t offset)
      : path_(path), in_(file, std::ios::binary), buffer_(kChunkBytes) {
    if (!in_) fail(path, "cannot open \"", file.string(), "\": ", std::strerror(errno));
    in_.seekg(static_cast<std::streamoff>(offset));
    if (!in_) fail(path, "cannot seek to byte ", offset, " of \"", file.string(), "\"");
    // 15 + 32: the largest window, and accept either a gzip or a zlib header.
    if (inflateInit2(&stream_, 15 + 32) != Z_OK) throw RuntimeError("zlib: inflateInit2 failed");
  }
  ~GzipReader() override { inflateEnd(&stream_); }
  GzipReader(const GzipReader&) = delete;
  GzipReader& operator=(const GzipReader&) = delete;

  std::size_t read(unsigned char* dst, std::size_t n) override {
    std::size_t produced = 0;
    while (produced < n && !finished_) {
      if (stream_.avail_in == 0) {
        in_.read(reinterpret_cast<char*>(buffer_.data()), static_cast<std::streamsize>(buffer_.size()));
        const auto got = static_cast<uInt>(in_.gcount());
        if (got == 0) {
          finished_ = true;
          truncated_ = true;
          break;
        }
        stream_.next_in = buffer_.data();
        stream_.avail_in = got;
      }
      const std::size_t want = std::min(n - produced, kChunkBytes);
      stream_.next_out = dst + produced;
      stream_.avail_out = static_cast<uInt>(want);
      const int status = inflate(&stream_, Z_NO_FLUSH);
      produced += want - stream_.avail_out;
      if (status == Z_STREAM_END) {
        // Concatenated gzip members are one stream (what `cat a.gz b.gz` makes).
        if (stream_.avail_in == 0 && in_.peek() == std::char_traits<char>::eof()) {
          finished_ = true;
        } else if (inflateReset(&stream_) != Z_OK) {
          throw RuntimeError("zlib: inflateReset failed");
        }
      } else if (status != Z_OK && status != Z_BUF_ERROR) {
        fail(path_, "gzip data is corrupt: ", stream_.msg != nullptr ? stream_.msg : "inflate failed");
      }
    }
    return produced;
  }
  // Whether the file ended inside the gzip stream (as opposed to at its end).
  bool truncated() const { return truncated_; }

 private:
  fs::path path_;
  std::ifstream in_;
  std::vector<unsigned char> buffer_;
  z_stream stream_{};
  bool finished_ = false;
  bool truncated_ = false;
};

// Reads and discards up to n bytes; returns how many there were.
std::uint64_t skip(ByteReader& reader, std::uint64_t n) {
  std::vector<unsigned char> scratch(static_cast<std::size_t>(std::min<std::uint64_t>(n, kChunkBytes)));
  std::uint64_t done = 0;
  while (done < n) {
    const std::size_t want = static_cast<std::size_t>(std::min<std::uint64_t>(n - done, scratch.size()));
    const std::size_t got = reader.read(scratch.data(), want);
    done += got;
    if (got < want) break;
  }
  return done;
}

void swap_bytes(unsigned char* data, std::size_t count, std::size_t size) {
  for (std::size_t i = 0; i < count; ++i) std::reverse(data + i * size, data + (i + 1) * size);
}

// Decodes exactly voxel_count() elements of `type` from `reader` into `volume`.
void decode(const fs::path& path, ByteReader& reader, FileType type, bool swap, Volume& volume) {
  const std::size_t size = bytes_per_element(type);
  const std::size_t count = volume.voxel_count();
  std::vector<unsigned char> chunk(std::min(count * size, kChunkBytes));
  auto* out = static_cast<unsigned char*>(volume.data());
  for (std::size_t first = 0; first < count;) {
    const std::size_t n = std::min(count - first, chunk.size() / size);
    if (reader.read(chunk.data(), n * size) != n * size) {
      fail(path, "data ended while reading (the file changed or is truncated)");
    }
    if (swap && size > 1) swap_bytes(chunk.data(), n, size);
    if (type == FileType::kInt8 || type == FileType::kInt16) {
      float* dst = volume.values<float>().data() + first;
      for (std::size_t i = 0; i < n; ++i) {
        if (type == FileType::kInt8) {
          dst[i] = static_cast<float>(static_cast<std::int8_t>(chunk[i]));
        } else {
          std::int16_t v;
          std::memcpy(&v, chunk.data() + 2 * i, 2);
          dst[i] = static_cast<float>(v);
        }
      }
    } else {
      std::memcpy(out + first * size, chunk.data(), n * size);
    }
    first += n;
  }
}

bool all_whitespace(const std::vector<unsigned char>& bytes) {
  return std::all_of(bytes.begin(), bytes.end(), [](unsigned char c) { return std::isspace(c) != 0; });
}

}  // namespace

Volume read_voxels(const fs::path& path, const VolumeHeader& header, const DataLayout& layout) {
  check_extents(path, header.dims);
  // Extents are at most 65535, so this product is below 2^50: no overflow.
  const std::uint64_t expected = static_cast<std::uint64_t>(header.dims[0]) *
                                 static_cast<std::uint64_t>(header.dims[1]) *
                                 static_cast<std::uint64_t>(header.dims[2]) *
                                 bytes_per_element(header.type);
  // The budget first: before the file-size comparison and before a gzip stream is counted.
  check_memory(expected, path.string() + ": " + describe(header));
  const std::string source =
      layout.file == path ? std::string("file") : "data file \"" + layout.file.string() + "\"";
  auto mismatch = [&](const std::string& holds) {
    fail(path, "header says ", describe(header), " = ", expected, " bytes, ", holds);
  };
  // Volume's constructor checks spacing, origin and its byte limit, naming the file.
  auto allocate = [&] {
    return Volume(glm::ivec3(static_cast<int>(header.dims[0]), static_cast<int>(header.dims[1]),
                             static_cast<int>(header.dims[2])),
                  stored_type(header.type), header.spacing, header.origin, path.string());
  };

  if (!layout.gzip) {
    const std::uint64_t size = file_size(path, layout.file);
    const std::uint64_t available = size > layout.offset ? size - layout.offset : 0;
    const std::string after =
        layout.offset > 0 ? " after its " + std::to_string(layout.offset) + "-byte header" : "";
    if (available < expected) mismatch(source + " holds " + std::to_string(available) + after);
    if (available > expected) {
      const std::uint64_t extra = available - expected;
      // Only a small whitespace tail (a final newline) is tolerated where the format allows it.
      bool tolerated = false;
      if (layout.trailing == Trailing::kWhitespace && extra <= 4096) {
        FileReader tail(path, layout.file, layout.offset + expected);
        std::vector<unsigned char> bytes(static_cast<std::size_t>(extra));
        tolerated = tail.read(bytes.data(), bytes.size()) == bytes.size() && all_whitespace(bytes);
      }
      if (!tolerated) {
        mismatch(source + " holds " + std::to_string(available) + after +
                 (layout.trailing == Trailing::kWhitespace ? " (only one data array is supported)" : ""));
      }
    }
    Volume volume = allocate();
    FileReader reader(path, layout.file, layout.offset);
    decode(path, reader, header.type, layout.endian != native_endian(), volume);
    return volume;
  }

  // A gzip stream's decoded length is only known by decoding it, so count first (in bounded
  // memory, stopping one byte past the expected size), then allocate and decode again.
  {
    GzipReader counter(path, layout.file, layout.offset);
    const std::uint64_t before = skip(counter, layout.decoded_offset);
    const std::uint64_t available = before < layout.decoded_offset ? 0 : skip(counter, expected + 1);
    const std::string gzip_source = layout.file == path ? std::string("gzip data")
                                                         : "gzip data file \"" + layout.file.string() + "\"";
    const std::string ended = counter.truncated() ? " (the gzip stream is truncated)" : "";
    if (before < layout.decoded_offset) {
      fail(path, gzip_source, " ends after ", before, " bytes, inside the ", layout.decoded_offset,
           "-byte header", ended);
    }
    if (available < expected) mismatch(gzip_source + " holds " + std::to_string(available) + ended);
    if (available > expected) mismatch(gzip_source + " holds more");
    // All voxels decoded but the stream stops before its CRC: the data cannot be trusted.
    if (counter.truncated()) fail(path, "the gzip stream is truncated (its end and checksum are missing)");
  }
  Volume volume = allocate();
  GzipReader reader(path, layout.file, layout.offset);
  skip(reader, layout.decoded_offset);
  decode(path, reader, header.type, layout.endian != native_endian(), volume);
  return volume;
}

std::string_view trim(std::string_view text) {
  const auto is_space = [](char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; };
  while (!text.empty() && is_space(text.front())) text.remove_prefix(1);
  while (!text.empty() && is_space(text.back())) text.remove_suffix(1);
  return text;
}

std::vector<std::string_view> split_whitespace(std::string_view text) {
  std::vector<std::string_view> tokens;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    const std::size_t start = i;
    while (i < text.size() && !std::isspace(static_cast<unsigned char>(text[i]))) ++i;
    if (i > start) tokens.push_back(text.substr(start, i - start));
  }
  return tokens;
}

std::string to_lower(std::string_view text) {
  std::string out(text);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool parse_int(std::string_view token, std::int64_t& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec == std::errc::result_out_of_range && end == token.data() + token.size()) {
    // Keep the sign so that the extent check reports "outside [1, 65535]".
    value = !token.empty() && token.front() == '-' ? std::numeric_limits<std::int64_t>::min()
                                                    : std::numeric_limits<std::int64_t>::max();
    return true;
  }
  return !token.empty() && ec == std::errc() && end == token.data() + token.size();
}

bool parse_double(std::string_view token, double& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  return !token.empty() && ec == std::errc() && end == token.data() + token.size();
}

bool parse_float(std::string_view token, float& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  return !token.empty() && ec == std::errc() && end == token.data() + token.size();
}

std::string format_double(double value) {
  char text[64];
  const auto [end, ec] = std::to_chars(text, text + sizeof text, value);
  HVR_CHECK(ec == std::errc());
  return std::string(text, end);
}

bool LineReader::next(std::string& line) {
  line.clear();
  std::streambuf* buffer = in_.rdbuf();
  for (;;) {
    const int c = buffer->sbumpc();
    if (c == std::char_traits<char>::eof()) {
      if (line.empty()) return false;
      break;
    }
    ++offset_;
    if (offset_ > max_bytes_) fail(path_, "header is longer than ", max_bytes_, " bytes (not a text header?)");
    if (c == '\n') break;
    line.push_back(static_cast<char>(c));
  }
  if (!line.empty() && line.back() == '\r') line.pop_back();
  return true;
}

namespace {
std::atomic<unsigned> temp_counter{0};
}  // namespace

fs::path temp_path_for(const fs::path& target, bool keep_extension) {
  // Appending, not "." + string: GCC 12 reports a false -Wrestrict for that at -O2.
  std::string name = ".";
  name += target.filename().string();
  name += ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(temp_counter.fetch_add(1));
  if (keep_extension) name += target.extension().string();
  return target.parent_path() / name;
}

void write_failed(const fs::path& target, std::string_view reason) {
  throw RuntimeError(target.string() + ": cannot write: " + std::string(reason));
}

namespace {

// Temporary files being written, for the signal handler: fixed slots of plain bytes, because a
// handler may only use async-signal-safe calls (unlink, signal, raise) and lock-free atomics.
constexpr int kTempSlots = 64;
constexpr std::size_t kTempPathBytes = 4096;
std::atomic<bool> g_slot_used[kTempSlots];
char g_slot_path[kTempSlots][kTempPathBytes];

int claim_slot(const fs::path& temp) {
  const std::string s = temp.string();
  if (s.size() >= kTempPathBytes) return -1;
  for (int i = 0; i < kTempSlots; ++i) {
    bool expected = false;
    if (g_slot_used[i].load() || !g_slot_used[i].compare_exchange_strong(expected, true)) continue;
    // Mark busy with an empty path first, so the handler never reads a half-copied one.
    g_slot_path[i][0] = '\0';
    std::memcpy(&g_slot_path[i][1], s.c_str() + 1, s.size());  // all but the first byte
    std::atomic_signal_fence(std::memory_order_seq_cst);
    g_slot_path[i][0] = s[0];
    return i;
  }
  return -1;  // more than 64 at once: still written atomically, just not cleaned up on a signal
}

void release_slot(int i) {
  if (i < 0) return;
  g_slot_path[i][0] = '\0';
  std::atomic_signal_fence(std::memory_order_seq_cst);
  g_slot_used[i].store(false);
}

extern "C" void remove_temp_files_and_reraise(int sig) {
  for (int i = 0; i < kTempSlots; ++i)
    if (g_slot_used[i].load() && g_slot_path[i][0] != '\0') ::unlink(g_slot_path[i]);
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

void write_atomically(const fs::path& target, bool keep_extension,
                      const std::function<void(const fs::path& temp)>& write) {
  const fs::path temp = temp_path_for(target, keep_extension);
  const int slot = claim_slot(temp);
  try {
    write(temp);
    std::error_code ec;
    fs::rename(temp, target, ec);
    if (ec) write_failed(target, "rename from " + temp.filename().string() + ": " + ec.message());
  } catch (...) {
    std::error_code ignored;
    fs::remove(temp, ignored);
    release_slot(slot);
    throw;
  }
  release_slot(slot);
}

}  // namespace detail

namespace {

enum class VolumeFormat { kNifti, kNrrd, kRaw, kVtk, kUnknown };

VolumeFormat volume_format(const std::filesystem::path& path) {
  const std::string name = detail::to_lower(path.filename().string());
  auto ends_with = [&](std::string_view suffix) { return name.ends_with(suffix); };
  if (ends_with(".nii") || ends_with(".nii.gz")) return VolumeFormat::kNifti;
  if (ends_with(".nrrd") || ends_with(".nhdr")) return VolumeFormat::kNrrd;
  if (ends_with(".raw")) return VolumeFormat::kRaw;
  if (ends_with(".vtk")) return VolumeFormat::kVtk;
  return VolumeFormat::kUnknown;
}

}  // namespace

Volume read_volume(const std::filesystem::path& path) {
  const VolumeFormat format = volume_format(path);
  if (format == VolumeFormat::kUnknown) {
    detail::fail(path, "unknown volume format (expected .nii, .nii.gz, .nrrd, .nhdr, .raw or .vtk)");
  }
  detail::require_file(path, path, "");
  switch (format) {
    case VolumeFormat::kNifti: return detail::read_nifti(path);
    case VolumeFormat::kNrrd: return detail::read_nrrd(path);
    case VolumeFormat::kRaw: return detail::read_raw(path);
    case VolumeFormat::kVtk: return detail::read_vtk(path);
    case VolumeFormat::kUnknown: break;
  }
  HVR_CHECK(false);
  return {};
}

void write_volume(const Volume& volume, const std::filesystem::path& path) {
  HVR_CHECK(volume.voxel_count() > 0);  // a default-constructed Volume is not a volume
  switch (volume_format(path)) {
    case VolumeFormat::kNrrd:
      if (detail::to_lower(path.extension().string()) != ".nrrd") break;
      detail::write_nrrd(volume, path);
      return;
    case VolumeFormat::kRaw: detail::write_raw(volume, path); return;
    default: break;
  }
  detail::fail(path, "cannot write a volume in this format (use .nrrd or .raw)");
}

void write_text_atomic(const std::filesystem::path& path, const std::string& text) {
  detail::write_atomically(path, false, [&](const std::filesystem::path& temp) {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) detail::write_failed(path, std::strerror(errno));
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out) detail::write_failed(path, std::strerror(errno));
  });
}

void remove_partial_files_on_signals() {
  for (const int sig : {SIGINT, SIGTERM, SIGHUP}) std::signal(sig, detail::remove_temp_files_and_reraise);
}

}  // namespace hvr::io
