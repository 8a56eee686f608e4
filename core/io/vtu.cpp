// VTK XML UnstructuredGrid files (.vtu, "VTK File Formats", XML section) read with pugixml:
// DataArrays in ascii, binary (base64) and appended (raw or base64) formats, uncompressed or
// zlib-compressed, headers UInt32 or UInt64, either byte order. Coordinates are the file's.
#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>

#include <pugixml.hpp>
#include <zlib.h>

#include "core/io/readers.h"
#include "core/io/tet_readers.h"
#include "core/memory_budget.h"

namespace hvr::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr std::uint64_t kMaxPoints = std::numeric_limits<std::uint32_t>::max();

enum class XmlType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kInt64, kUint64, kFloat32, kFloat64 };

std::optional<XmlType> xml_type(std::string_view name) {
  if (name == "Int8" || name == "Char") return XmlType::kInt8;
  if (name == "UInt8" || name == "UChar") return XmlType::kUint8;
  if (name == "Int16") return XmlType::kInt16;
  if (name == "UInt16") return XmlType::kUint16;
  if (name == "Int32") return XmlType::kInt32;
  if (name == "UInt32") return XmlType::kUint32;
  if (name == "Int64") return XmlType::kInt64;
  if (name == "UInt64") return XmlType::kUint64;
  if (name == "Float32") return XmlType::kFloat32;
  if (name == "Float64") return XmlType::kFloat64;
  return std::nullopt;
}

std::size_t size_of(XmlType type) {
  switch (type) {
    case XmlType::kInt8:
    case XmlType::kUint8: return 1;
    case XmlType::kInt16:
    case XmlType::kUint16: return 2;
    case XmlType::kInt32:
    case XmlType::kUint32:
    case XmlType::kFloat32: return 4;
    case XmlType::kInt64:
    case XmlType::kUint64:
    case XmlType::kFloat64: return 8;
  }
  return 1;
}

template <class T>
T load(const char* p, bool big_endian) {
  std::array<unsigned char, sizeof(T)> bytes;
  std::memcpy(bytes.data(), p, sizeof(T));
  if (big_endian != (std::endian::native == std::endian::big)) std::reverse(bytes.begin(), bytes.end());
  return std::bit_cast<T>(bytes);
}

// The stored value as T (double, or int64 with uint64 saturating: callers range-check it).
template <class T>
T value_at(XmlType type, const char* p, bool big_endian) {
  switch (type) {
    case XmlType::kInt8: return static_cast<T>(static_cast<signed char>(*p));
    case XmlType::kUint8: return static_cast<T>(static_cast<unsigned char>(*p));
    case XmlType::kInt16: return static_cast<T>(load<std::int16_t>(p, big_endian));
    case XmlType::kUint16: return static_cast<T>(load<std::uint16_t>(p, big_endian));
    case XmlType::kInt32: return static_cast<T>(load<std::int32_t>(p, big_endian));
    case XmlType::kUint32: return static_cast<T>(load<std::uint32_t>(p, big_endian));
    case XmlType::kInt64: return static_cast<T>(load<std::int64_t>(p, big_endian));
    case XmlType::kUint64: {
      const std::uint64_t v = load<std::uint64_t>(p, big_endian);
      if constexpr (std::is_integral_v<T>) {
        return v > static_cast<std::uint64_t>(std::numeric_limits<T>::max()) ? std::numeric_limits<T>::max()
                                                                              : static_cast<T>(v);
      } else {
        return static_cast<T>(v);
      }
    }
    case XmlType::kFloat32: return static_cast<T>(load<float>(p, big_endian));
    case XmlType::kFloat64: return static_cast<T>(load<double>(p, big_endian));
  }
  return T{};
}

// Bytes from the appended section as they are.
class RawSource {
 public:
  explicit RawSource(std::string_view data) : data_(data) {}
  bool read(std::uint64_t n, std::string& out) {
    if (n > data_.size() - position_) return false;
    out.append(data_.substr(position_, static_cast<std::size_t>(n)));
    position_ += static_cast<std::size_t>(n);
    return true;
  }

 private:
  std::string_view data_;
  std::size_t position_ = 0;
};

// Bytes decoded from base64 text as they are asked for. VTK encodes a compressed array's header
// and its blocks as separate base64 runs, each padded, so a padded quartet may be followed by
// more: decoding continues across the padding.
class Base64Source {
 public:
  explicit Base64Source(std::string_view text) : text_(text) {}
  // False when the text ends first; `bad` is set when it holds a character that is not base64.
  bool read(std::uint64_t n, std::string& out) {
    while (n > 0) {
      if (pending_size_ == 0 && !decode_quartet()) return false;
      const std::size_t take = static_cast<std::size_t>(std::min<std::uint64_t>(n, pending_size_));
      out.append(pending_ + pending_start_, take);
      pending_start_ += take;
      pending_size_ -= take;
      n -= take;
    }
    return true;
  }
  bool bad() const { return bad_; }

 private:
  static int sextet(char c) {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
  }
  bool decode_quartet() {
    char q[4];
    int got = 0;
    while (got < 4 && position_ < text_.size()) {
      const char c = text_[position_++];
      if (c == ' ' || c == '\n' || c == '\r' || c == '\t') continue;
      q[got++] = c;
    }
    if (got < 4) {
      bad_ = bad_ || got > 0;
      return false;
    }
    const int pad = q[3] == '=' ? (q[2] == '=' ? 2 : 1) : 0;
    int v[4] = {sextet(q[0]), sextet(q[1]), pad == 2 ? 0 : sextet(q[2]), pad >= 1 ? 0 : sextet(q[3])};
    if (v[0] < 0 || v[1] < 0 || v[2] < 0 || v[3] < 0) {
      bad_ = true;
      return false;
    }
    const std::uint32_t bits = static_cast<std::uint32_t>(v[0] << 18 | v[1] << 12 | v[2] << 6 | v[3]);
    pending_[0] = static_cast<char>(bits >> 16 & 0xff);
    pending_[1] = static_cast<char>(bits >> 8 & 0xff);
    pending_[2] = static_cast<char>(bits & 0xff);
    pending_start_ = 0;
    pending_size_ = static_cast<std::size_t>(3 - pad);
    return true;
  }

  std::string_view text_;
  std::size_t position_ = 0;
  char pending_[3] = {};
  std::size_t pending_start_ = 0, pending_size_ = 0;
  bool bad_ = false;
};

class VtuReader {
 public:
  VtuReader(const fs::path& path, std::string text) : path_(path), text_(std::move(text)) {}
  TetMesh read(const std::string& array, TetMeshReport* report);

 private:
  std::size_t line_at(const char* p) const {
    const std::size_t offset = static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(p - xml_.data(), 0, static_cast<std::ptrdiff_t>(xml_.size())));
    return 1 + static_cast<std::size_t>(std::count(xml_.begin(), xml_.begin() + static_cast<std::ptrdiff_t>(offset), '\n'));
  }
  std::size_t line_of(pugi::xml_node node) const {
    return node.offset_debug() < 0 ? 0 : line_at(xml_.data() + node.offset_debug());
  }
  template <class... Args>
  [[noreturn]] void fail_node(pugi::xml_node node, const Args&... args) const {
    fail_line(path_, line_of(node), args...);
  }
  void split_appended();
  std::uint64_t count_attribute(pugi::xml_node node, const char* name, std::string_view what) const;
  template <class T>
  std::vector<T> read_array(pugi::xml_node node, std::uint64_t tuples, std::uint64_t components, const std::string& what);
  template <class Source>
  void read_blocks(Source& source, pugi::xml_node node, std::uint64_t bytes, const std::string& what, std::string& out);
  pugi::xml_node named_array(pugi::xml_node parent, std::string_view name, const std::string& what) const;

  const fs::path& path_;
  std::string text_;   // the file
  std::string xml_;    // the file without its appended data, parsed in place
  std::string_view appended_;
  bool has_appended_ = false, appended_base64_ = false;
  bool big_endian_ = false, header64_ = false, zlib_ = false;
};

// Raw appended data is not XML: cut it out (the bytes after "_" up to </AppendedData>) and parse
// what is left.
void VtuReader::split_appended() {
  const std::size_t tag = text_.find("<AppendedData");
  if (tag == std::string::npos) {
    xml_ = std::move(text_);
    text_.clear();
    return;
  }
  const std::size_t close = text_.find('>', tag);
  const std::size_t underscore = close == std::string::npos ? close : text_.find('_', close);
  const std::size_t end = text_.rfind("</AppendedData>");
  if (underscore == std::string::npos || end == std::string::npos || end < underscore) {
    fail(path_, "AppendedData: expected \"_\", the data, then </AppendedData>");
  }
  check_memory(underscore + (text_.size() - end) + 1, path_.string() + ": XML");
  xml_ = text_.substr(0, underscore);
  xml_ += text_.substr(end);
  appended_ = std::string_view(text_).substr(underscore + 1, end - underscore - 1);
  has_appended_ = true;
}

std::uint64_t VtuReader::count_attribute(pugi::xml_node node, const char* name, std::string_view what) const {
  const pugi::xml_attribute a = node.attribute(name);
  if (!a) fail_node(node, what, ": no ", name, " attribute");
  std::uint64_t n = 0;
  if (!parse_uint(trim(a.value()), n)) fail_node(node, what, ": ", name, " ", printable(a.value()), " is not a count");
  return n;
}

// One data block or a run of zlib blocks (header: block count, block size, last block's size,
// then each block's compressed size) from `source`, `bytes` decoded bytes exactly, into `out`.
template <class Source>
void VtuReader::read_blocks(Source& source, pugi::xml_node node, std::uint64_t bytes, const std::string& what,
                            std::string& out) {
  const std::size_t word = header64_ ? 8 : 4;
  std::string header;
  auto next_word = [&](std::string_view role) {
    header.clear();
    if (!source.read(word, header)) fail_node(node, what, ": the data ends inside the header (", role, ")");
    return header64_ ? load<std::uint64_t>(header.data(), big_endian_) : load<std::uint32_t>(header.data(), big_endian_);
  };
  // Checked, not reserved: `out` grows only with data the file really holds.
  check_memory(bytes, path_.string() + ": " + what);
  if (!zlib_) {
    const std::uint64_t stated = next_word("the byte count");
    if (stated != bytes) fail_node(node, what, ": the header says ", stated, " bytes, the array needs ", bytes);
    if (!source.read(bytes, out)) fail_node(node, what, ": the data ends before its ", bytes, " bytes");
    return;
  }
  const std::uint64_t blocks = next_word("the block count");
  const std::uint64_t block_size = next_word("the block size");
  const std::uint64_t last_size = next_word("the last block's size");
  const std::uint64_t last = last_size == 0 ? block_size : last_size;
  const bool consistent = blocks == 0 ? bytes == 0
                                      : last <= block_size && block_size > 0 && blocks - 1 <= bytes / block_size &&
                                            (blocks - 1) * block_size + last == bytes;
  if (!consistent) {
    fail_node(node, what, ": the compression header (", blocks, " blocks of ", block_size, " bytes, the last ", last_size,
              ") does not hold the ", bytes, " bytes the array needs");
  }
  std::vector<std::uint64_t> sizes;
  sizes.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(blocks, 1u << 16)));
  for (std::uint64_t b = 0; b < blocks; ++b) sizes.push_back(next_word("the compressed sizes"));
  std::string compressed;
  for (std::uint64_t b = 0; b < blocks; ++b) {
    compressed.clear();
    if (!source.read(sizes[b], compressed)) fail_node(node, what, ": the data ends inside compressed block ", b);
    const std::uint64_t expected = b + 1 == blocks ? last : block_size;
    const std::size_t at = out.size();
    out.resize(at + static_cast<std::size_t>(expected));
    uLongf produced = static_cast<uLongf>(expected);
    const int rc = uncompress(reinterpret_cast<Bytef*>(out.data() + at), &produced,
                              reinterpret_cast<const Bytef*>(compressed.data()), static_cast<uLong>(compressed.size()));
    if (rc != Z_OK || produced != expected) {
      fail_node(node, what, ": compressed block ", b, " does not inflate to ", expected, " bytes (zlib: ",
                rc == Z_OK ? "too short" : zError(rc), ")");
    }
  }
}

template <class T>
std::vector<T> VtuReader::read_array(pugi::xml_node node, std::uint64_t tuples, std::uint64_t components,
                                     const std::string& what) {
  const char* type_name = node.attribute("type").value();
  const std::optional<XmlType> type = xml_type(type_name);
  if (!type) {
    fail_node(node, what, ": type ", printable(type_name), " is not a VTK XML type (Int8 ... UInt64, Float32, Float64)");
  }
  if (std::is_integral_v<T> && (*type == XmlType::kFloat32 || *type == XmlType::kFloat64)) {
    fail_node(node, what, ": needs an integer type, not ", type_name);
  }
  const pugi::xml_attribute nc = node.attribute("NumberOfComponents");
  std::uint64_t stated_components = 1;
  if (nc && !parse_uint(trim(nc.value()), stated_components)) {
    fail_node(node, what, ": NumberOfComponents ", printable(nc.value()), " is not a count");
  }
  if (stated_components != components) {
    fail_node(node, what, ": has ", stated_components, " components, ", components, " are needed");
  }
  if (tuples > kMaxPoints * std::uint64_t{8}) fail_node(node, what, ": ", tuples, " tuples are more than hvr reads");
  const std::uint64_t count = tuples * components;
  check_memory(count * sizeof(T), path_.string() + ": " + what);
  std::vector<T> values;
  const std::string format = node.attribute("format").value();
  if (format == "ascii") {
    TextCursor cursor(node.text().get());
    const char* base = node.text().get();
    values.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(count, std::strlen(base) / 2 + 1)));
    for (std::uint64_t i = 0; i < count; ++i) {
      const std::string_view token = cursor.token();
      if (token.empty()) fail_node(node, what, ": holds ", i, " values, ", count, " are needed");
      T v{};
      bool ok;
      if constexpr (std::is_integral_v<T>) {
        ok = parse_int(token, v);
      } else {
        ok = parse_real(token, v);
      }
      if (!ok) fail_line(path_, line_at(token.data()), what, ": value ", i, ": ", printable(token), " is not a number");
      values.push_back(v);
    }
    if (!cursor.at_end()) fail_node(node, what, ": holds more than the ", count, " values needed");
    return values;
  }
  const std::uint64_t bytes = count * size_of(*type);
  std::string decoded;
  if (format == "binary") {
    Base64Source source(node.text().get());
    read_blocks(source, node, bytes, what, decoded);
    if (source.bad()) fail_node(node, what, ": the base64 text holds a character that is not base64");
  } else if (format == "appended") {
    if (!has_appended_) fail_node(node, what, ": format \"appended\" but the file has no AppendedData");
    std::uint64_t offset = 0;
    if (!parse_uint(trim(node.attribute("offset").value()), offset)) {
      fail_node(node, what, ": offset ", printable(node.attribute("offset").value()), " is not a byte offset");
    }
    if (offset > appended_.size()) fail_node(node, what, ": offset ", offset, " is past the end of the appended data");
    const std::string_view data = appended_.substr(static_cast<std::size_t>(offset));
    if (appended_base64_) {
      Base64Source source(data);
      read_blocks(source, node, bytes, what, decoded);
      if (source.bad()) fail_node(node, what, ": the appended base64 text holds a character that is not base64");
    } else {
      RawSource source(data);
      read_blocks(source, node, bytes, what, decoded);
    }
  } else {
    fail_node(node, what, ": format ", printable(format), " is not ascii, binary or appended");
  }
  HVR_CHECK_EQ(decoded.size(), bytes);
  values.resize(static_cast<std::size_t>(count));
  const std::size_t size = size_of(*type);
  for (std::size_t i = 0; i < values.size(); ++i) values[i] = value_at<T>(*type, decoded.data() + i * size, big_endian_);
  return values;
}

pugi::xml_node VtuReader::named_array(pugi::xml_node parent, std::string_view name, const std::string& what) const {
  for (pugi::xml_node a = parent.child("DataArray"); a; a = a.next_sibling("DataArray")) {
    if (name == a.attribute("Name").value()) return a;
  }
  fail_node(parent, what, ": no DataArray named \"", name, "\"");
}

TetMesh VtuReader::read(const std::string& array, TetMeshReport* report) {
  split_appended();
  pugi::xml_document doc;
  const pugi::xml_parse_result parsed =
      doc.load_buffer_inplace(xml_.data(), xml_.size(), pugi::parse_default & ~pugi::parse_eol, pugi::encoding_utf8);
  if (!parsed) {
    fail_line(path_, line_at(xml_.data() + std::clamp<std::ptrdiff_t>(parsed.offset, 0, static_cast<std::ptrdiff_t>(xml_.size()))),
              "not well-formed XML: ", parsed.description());
  }
  const pugi::xml_node file = doc.child("VTKFile");
  if (!file) fail(path_, "no VTKFile element (not a VTK XML file)");
  if (std::string_view(file.attribute("type").value()) != "UnstructuredGrid") {
    fail_node(file, "VTKFile type ", printable(file.attribute("type").value()), " is not UnstructuredGrid");
  }
  const std::string_view order = file.attribute("byte_order").value();
  if (order != "LittleEndian" && order != "BigEndian" && !order.empty()) {
    fail_node(file, "byte_order ", printable(order), " is not LittleEndian or BigEndian");
  }
  big_endian_ = order == "BigEndian";
  const std::string_view header_type = file.attribute("header_type").value();
  if (header_type != "UInt32" && header_type != "UInt64" && !header_type.empty()) {
    fail_node(file, "header_type ", printable(header_type), " is not UInt32 or UInt64");
  }
  header64_ = header_type == "UInt64";
  const std::string_view compressor = file.attribute("compressor").value();
  if (compressor == "vtkZLibDataCompressor") {
    zlib_ = true;
  } else if (!compressor.empty()) {
    fail_node(file, "compressor ", printable(compressor), " is not read (only vtkZLibDataCompressor)");
  }
  if (has_appended_) {
    const pugi::xml_node a = file.child("AppendedData");
    if (!a) fail(path_, "AppendedData is not inside VTKFile");
    const std::string_view encoding = a.attribute("encoding").value();
    if (encoding != "raw" && encoding != "base64") fail_node(a, "AppendedData encoding ", printable(encoding), " is not raw or base64");
    appended_base64_ = encoding == "base64";
  }
  const pugi::xml_node grid = file.child("UnstructuredGrid");
  if (!grid) fail_node(file, "no UnstructuredGrid element");

  std::vector<glm::dvec3> points;
  std::vector<double> values;
  CellList cells;
  std::string scalar = array;
  std::size_t piece_index = 0;
  for (pugi::xml_node piece = grid.child("Piece"); piece; piece = piece.next_sibling("Piece"), ++piece_index) {
    const std::string where = "Piece " + std::to_string(piece_index);
    const std::uint64_t n = count_attribute(piece, "NumberOfPoints", where);
    const std::uint64_t m = count_attribute(piece, "NumberOfCells", where);
    const std::uint64_t base = points.size();
    if (n > kMaxPoints - base) fail_node(piece, where, ": more than ", kMaxPoints, " points in all");
    if (m > kMaxPoints) fail_node(piece, where, ": ", m, " cells are more than hvr reads");

    const pugi::xml_node points_node = piece.child("Points").child("DataArray");
    if (!points_node) fail_node(piece, where, ": no Points DataArray");
    const std::vector<double> xyz = read_array<double>(points_node, n, 3, where + ": Points");
    check_memory((base + n) * (sizeof(glm::dvec3) + sizeof(double)), path_.string() + ": points");
    points.reserve(static_cast<std::size_t>(base + n));
    values.reserve(static_cast<std::size_t>(base + n));
    for (std::size_t i = 0; i < n; ++i) {
      const glm::dvec3 p(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) {
        fail_node(points_node, where, ": Points: point ", i, " has a non-finite coordinate (", p.x, " ", p.y, " ", p.z, ")");
      }
      points.push_back(p);
    }

    const pugi::xml_node cells_node = piece.child("Cells");
    if (!cells_node) fail_node(piece, where, ": no Cells element");
    const pugi::xml_node types_node = named_array(cells_node, "types", where + ": Cells");
    const pugi::xml_node offsets_node = named_array(cells_node, "offsets", where + ": Cells");
    const pugi::xml_node connectivity_node = named_array(cells_node, "connectivity", where + ": Cells");
    const std::vector<std::int64_t> types = read_array<std::int64_t>(types_node, m, 1, where + ": Cells: types");
    const std::vector<std::int64_t> offsets = read_array<std::int64_t>(offsets_node, m, 1, where + ": Cells: offsets");
    // The connectivity's length is the last offset; check the offsets first.
    std::int64_t previous = 0;
    for (std::size_t c = 0; c < m; ++c) {
      if (offsets[c] < previous) {
        fail_node(offsets_node, where, ": Cells: offsets: cell ", c, " ends at ", offsets[c], ", before its start ", previous);
      }
      previous = offsets[c];
    }
    const std::vector<std::int64_t> connectivity = read_array<std::int64_t>(
        connectivity_node, static_cast<std::uint64_t>(previous), 1, where + ": Cells: connectivity");
    check_memory((cells.vertices.size() + connectivity.size()) * sizeof(std::uint32_t), path_.string() + ": cells");
    std::int64_t start = 0;
    for (std::size_t c = 0; c < m; ++c) {
      CellShape shape = CellShape::kTetrahedron;
      const std::uint64_t has = static_cast<std::uint64_t>(offsets[c] - start);
      if (!vtk_cell_shape(types[c], shape)) {
        fail_node(types_node, where, ": Cells: cell ", c, " has type ", types[c], " (", vtk_cell_name(types[c]), "); only ",
                  kVtkCellTypes, " are read");
      }
      if (vertex_count(shape) != has) {
        fail_node(offsets_node, where, ": Cells: cell ", c, " is a ", vtk_cell_name(types[c]), " (", vertex_count(shape),
                  " points) but its offsets give it ", has);
      }
      for (std::int64_t k = start; k < offsets[c]; ++k) {
        const std::int64_t v = connectivity[static_cast<std::size_t>(k)];
        if (v < 0 || static_cast<std::uint64_t>(v) >= n) {
          fail_node(connectivity_node, where, ": Cells: cell ", c, ": point index ", v, " is out of range (the piece has ", n,
                    " points)");
        }
        cells.vertices.push_back(static_cast<std::uint32_t>(base + static_cast<std::uint64_t>(v)));
      }
      cells.shapes.push_back(shape);
      cells.offsets.push_back(cells.vertices.size());
      start = offsets[c];
    }

    const pugi::xml_node point_data = piece.child("PointData");
    if (piece_index == 0 && scalar.empty()) {
      scalar = point_data.attribute("Scalars").value();
      for (pugi::xml_node a = point_data.child("DataArray"); a && scalar.empty(); a = a.next_sibling("DataArray")) {
        const std::string_view components = a.attribute("NumberOfComponents").value();
        if (components.empty() || trim(components) == "1") scalar = a.attribute("Name").value();
      }
      if (scalar.empty()) fail_node(piece, where, ": no PointData array of one component: the mesh has no scalar");
    }
    pugi::xml_node values_node;
    std::string names;
    for (pugi::xml_node a = point_data.child("DataArray"); a; a = a.next_sibling("DataArray")) {
      if (!values_node && scalar == a.attribute("Name").value()) values_node = a;
      // Names from the file go through printable(): an XML "&#10;" would split the error line.
      names += (names.empty() ? "" : ", ") + printable(a.attribute("Name").value());
    }
    if (!values_node) {
      fail_node(point_data ? point_data : piece, where, ": no PointData array named ", printable(scalar), " (the piece has ",
                names.empty() ? "none" : names, ")");
    }
    const std::string section = where + ": PointData " + printable(scalar);
    const std::vector<double> v = read_array<double>(values_node, n, 1, section);
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(v[i])) fail_node(values_node, section, ": value ", i, " is ", v[i], " (mesh values must be finite)");
    }
    values.insert(values.end(), v.begin(), v.end());
  }
  if (piece_index == 0) fail_node(grid, "UnstructuredGrid holds no Piece");
  return assemble(path_, std::move(points), std::move(values), cells, report);
}

}  // namespace

TetMesh read_vtu(const fs::path& path, const std::string& array, TetMeshReport* report) {
  VtuReader reader(path, read_whole_file(path));
  return reader.read(array, report);
}

}  // namespace hvr::io::detail
