// Legacy VTK DATASET UNSTRUCTURED_GRID (.vtk), ASCII or BINARY (big-endian, as "VTK File
// Formats" specifies): POINTS, CELLS in the classic "n size" layout and in VTK 5.1's
// OFFSETS/CONNECTIVITY layout, CELL_TYPES, and one POINT_DATA scalar; coordinates are the file's.
#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <optional>
#include <sstream>

#include "core/io/readers.h"
#include "core/io/tet_readers.h"
#include "core/memory_budget.h"

namespace hvr::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr std::uint64_t kMaxPoints = std::numeric_limits<std::uint32_t>::max();

enum class VtkType { kBit, kUint8, kInt8, kUint16, kInt16, kUint32, kInt32, kUint64, kInt64, kFloat32, kFloat64 };

std::optional<VtkType> vtk_type(std::string_view name) {
  const std::string n = to_lower(name);
  if (n == "bit") return VtkType::kBit;
  if (n == "unsigned_char") return VtkType::kUint8;
  if (n == "char" || n == "signed_char") return VtkType::kInt8;
  if (n == "unsigned_short") return VtkType::kUint16;
  if (n == "short") return VtkType::kInt16;
  if (n == "unsigned_int") return VtkType::kUint32;
  if (n == "int") return VtkType::kInt32;
  // vtkDataWriter writes a long with sizeof(long) bytes: 8 on the LP64 systems hvr runs on.
  if (n == "unsigned_long" || n == "vtktypeuint64") return VtkType::kUint64;
  if (n == "long" || n == "vtktypeint64" || n == "vtkidtype") return VtkType::kInt64;
  if (n == "float") return VtkType::kFloat32;
  if (n == "double") return VtkType::kFloat64;
  return std::nullopt;
}

std::size_t size_of(VtkType type) {
  switch (type) {
    case VtkType::kBit: return 0;  // packed, see skip()
    case VtkType::kUint8:
    case VtkType::kInt8: return 1;
    case VtkType::kUint16:
    case VtkType::kInt16: return 2;
    case VtkType::kUint32:
    case VtkType::kInt32:
    case VtkType::kFloat32: return 4;
    case VtkType::kUint64:
    case VtkType::kInt64:
    case VtkType::kFloat64: return 8;
  }
  return 0;
}

bool is_real(VtkType type) { return type == VtkType::kFloat32 || type == VtkType::kFloat64; }

std::string upper(std::string_view text) {
  std::string out(text);
  for (char& ch : out) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
  return out;
}

template <class T>
T load_big_endian(const char* p) {
  std::array<unsigned char, sizeof(T)> bytes;
  std::memcpy(bytes.data(), p, sizeof(T));
  if constexpr (std::endian::native == std::endian::little) std::reverse(bytes.begin(), bytes.end());
  return std::bit_cast<T>(bytes);
}

double real_at(VtkType type, const char* p) {
  switch (type) {
    case VtkType::kUint8: return static_cast<double>(static_cast<unsigned char>(*p));
    case VtkType::kInt8: return static_cast<double>(static_cast<signed char>(*p));
    case VtkType::kUint16: return static_cast<double>(load_big_endian<std::uint16_t>(p));
    case VtkType::kInt16: return static_cast<double>(load_big_endian<std::int16_t>(p));
    case VtkType::kUint32: return static_cast<double>(load_big_endian<std::uint32_t>(p));
    case VtkType::kInt32: return static_cast<double>(load_big_endian<std::int32_t>(p));
    case VtkType::kUint64: return static_cast<double>(load_big_endian<std::uint64_t>(p));
    case VtkType::kInt64: return static_cast<double>(load_big_endian<std::int64_t>(p));
    case VtkType::kFloat32: return static_cast<double>(load_big_endian<float>(p));
    case VtkType::kFloat64: return load_big_endian<double>(p);
    case VtkType::kBit: break;
  }
  return 0.0;
}

// Integers wider than int64 saturate; every caller range-checks the result.
std::int64_t integer_at(VtkType type, const char* p) {
  switch (type) {
    case VtkType::kUint64: {
      const std::uint64_t v = load_big_endian<std::uint64_t>(p);
      return v > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())
                 ? std::numeric_limits<std::int64_t>::max()
                 : static_cast<std::int64_t>(v);
    }
    case VtkType::kInt64: return load_big_endian<std::int64_t>(p);
    case VtkType::kUint32: return load_big_endian<std::uint32_t>(p);
    case VtkType::kInt32: return load_big_endian<std::int32_t>(p);
    case VtkType::kUint16: return load_big_endian<std::uint16_t>(p);
    case VtkType::kInt16: return load_big_endian<std::int16_t>(p);
    case VtkType::kUint8: return static_cast<unsigned char>(*p);
    case VtkType::kInt8: return static_cast<signed char>(*p);
    default: break;
  }
  return 0;
}

// Which element of an array a value belongs to, for messages: "POINTS: point 3".
struct ArraySpec {
  std::string_view section;  // "POINTS", "CELLS", "SCALARS pressure"
  std::string_view element;  // "point", "cell", "value"
  std::uint64_t components = 1;
};

class LegacyReader {
 public:
  LegacyReader(const fs::path& path, std::string_view text) : path_(path), c_(text) {}

  TetMesh read(const std::string& array, TetMeshReport* report);

 private:
  // One header line: its keyword (lower case), its arguments, its line number.
  struct Header {
    std::string keyword;   // lower case
    std::string_view word; // as written
    std::vector<std::string_view> args;
    std::size_t line = 0;
  };
  Header header();
  template <class... Args>
  [[noreturn]] void fail_at(std::size_t line, const Args&... args) const {
    fail_line(path_, line, args...);
  }
  VtkType type_arg(const Header& h, std::size_t i) const;
  std::uint64_t count_arg(const Header& h, std::size_t i) const;
  void check_binary_size(const ArraySpec& spec, VtkType type, std::uint64_t count) const;
  template <class F>
  void read_reals(VtkType type, std::uint64_t count, const ArraySpec& spec, F&& f);
  template <class F>
  void read_integers(VtkType type, std::uint64_t count, const ArraySpec& spec, F&& f);
  void skip(VtkType type, std::uint64_t count, const ArraySpec& spec);
  void skip_metadata();
  void read_points(const Header& h);
  void read_cells(const Header& h);
  void read_cell_types(const Header& h);
  void read_field(const Header& h, bool point_data, std::uint64_t tuples);
  void read_attribute(const Header& h, bool point_data, std::uint64_t tuples);
  void check_index(std::int64_t index, std::size_t cell, std::size_t line) const;
  void check_raw_index(std::int64_t index, std::size_t cell, std::size_t line) const;

  const fs::path& path_;
  TextCursor c_;
  bool binary_ = false;
  std::string array_;  // the requested scalar, or empty for the first SCALARS
  bool have_points_ = false, have_cells_ = false, have_types_ = false;
  std::vector<glm::dvec3> points_;
  CellList cells_;
  bool indices_checked_ = false;  // against points_ as they were read (POINTS came first)
  std::optional<std::vector<double>> values_;
  std::string value_name_;
  std::vector<std::string> point_arrays_;  // names, for "no array named ..."
};

LegacyReader::Header LegacyReader::header() {
  Header h;
  const std::string_view keyword = c_.token();
  h.keyword = to_lower(keyword);
  h.word = keyword;
  h.line = c_.line();
  if (!keyword.empty()) {
    const auto args = split_whitespace(c_.rest_of_line());
    h.args.assign(args.begin(), args.end());
  }
  return h;
}

VtkType LegacyReader::type_arg(const Header& h, std::size_t i) const {
  const std::optional<VtkType> type = vtk_type(h.args[i]);
  if (!type) {
    fail_at(h.line, upper(h.keyword), ": data type ", printable(h.args[i]),
            " is not a VTK type (unsigned_char, char, unsigned_short, short, unsigned_int, int, unsigned_long, long, "
            "vtktypeint64, vtktypeuint64, float, double)");
  }
  return *type;
}

std::uint64_t LegacyReader::count_arg(const Header& h, std::size_t i) const {
  std::uint64_t n = 0;
  if (!parse_uint(h.args[i], n)) {
    fail_at(h.line, upper(h.keyword), ": ", printable(h.args[i]), " is not a count");
  }
  return n;
}

void LegacyReader::check_binary_size(const ArraySpec& spec, VtkType type, std::uint64_t count) const {
  const std::uint64_t size = type == VtkType::kBit ? 1 : size_of(type);
  const std::uint64_t needed_elements = type == VtkType::kBit ? (count + 7) / 8 : count;
  if (needed_elements > c_.remaining() / size) {
    fail(path_, spec.section, ": the file ends inside the binary data (", count, " values of ", size,
         " bytes need more than the ", c_.remaining(), " bytes left)");
  }
}

template <class F>
void LegacyReader::read_reals(VtkType type, std::uint64_t count, const ArraySpec& spec, F&& f) {
  if (type == VtkType::kBit) fail(path_, spec.section, ": bit arrays are not read as numbers");
  if (binary_) {
    check_binary_size(spec, type, count);
    const std::size_t size = size_of(type);
    std::string_view data;
    c_.bytes(static_cast<std::size_t>(count * size), data);
    for (std::uint64_t i = 0; i < count; ++i) f(i, real_at(type, data.data() + i * size), std::size_t{0});
    return;
  }
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::string_view token = c_.token();
    if (token.empty()) {
      fail_at(c_.line(), spec.section, ": the file ends after ", i / spec.components, " of ", count / spec.components,
              " ", spec.element, "s");
    }
    double value = 0.0;
    if (!parse_real(token, value)) {
      fail_at(c_.line(), spec.section, ": ", spec.element, " ", i / spec.components, ": ", printable(token),
              " is not a number");
    }
    f(i, value, c_.line());
  }
}

template <class F>
void LegacyReader::read_integers(VtkType type, std::uint64_t count, const ArraySpec& spec, F&& f) {
  if (is_real(type) || type == VtkType::kBit) {
    fail(path_, spec.section, ": needs an integer type, not ", type == VtkType::kBit ? "bit" : "a floating-point one");
  }
  if (binary_) {
    check_binary_size(spec, type, count);
    const std::size_t size = size_of(type);
    std::string_view data;
    c_.bytes(static_cast<std::size_t>(count * size), data);
    for (std::uint64_t i = 0; i < count; ++i) f(i, integer_at(type, data.data() + i * size), std::size_t{0});
    return;
  }
  for (std::uint64_t i = 0; i < count; ++i) {
    const std::string_view token = c_.token();
    if (token.empty()) fail_at(c_.line(), spec.section, ": the file ends after ", i, " of ", count, " integers");
    std::int64_t value = 0;
    if (!parse_int(token, value)) fail_at(c_.line(), spec.section, ": ", printable(token), " is not an integer");
    f(i, value, c_.line());
  }
}

void LegacyReader::skip(VtkType type, std::uint64_t count, const ArraySpec& spec) {
  if (binary_) {
    check_binary_size(spec, type, count);
    std::string_view data;
    c_.bytes(static_cast<std::size_t>(type == VtkType::kBit ? (count + 7) / 8 : count * size_of(type)), data);
    return;
  }
  for (std::uint64_t i = 0; i < count; ++i) {
    if (c_.token().empty()) fail_at(c_.line(), spec.section, ": the file ends after ", i, " of ", count, " values");
  }
}

// VTK 9 writes "METADATA", then INFORMATION / COMPONENT_NAMES lines, then a blank line.
void LegacyReader::skip_metadata() {
  while (c_.remaining() > 0 && !trim(c_.rest_of_line()).empty()) {
  }
}

void LegacyReader::check_index(std::int64_t index, std::size_t cell, std::size_t line) const {
  if (index < 0 || static_cast<std::uint64_t>(index) >= points_.size()) {
    std::ostringstream what;
    what << "CELLS: cell " << cell << ": point index " << index << " is out of range (the file has "
         << points_.size() << " points)";
    if (binary_ || line == 0) fail(path_, what.str());
    fail_at(line, what.str());
  }
}

// Before POINTS is read: only that the index fits the 32-bit indices of a TetMesh.
void LegacyReader::check_raw_index(std::int64_t index, std::size_t cell, std::size_t line) const {
  if (indices_checked_) return check_index(index, cell, line);
  if (index < 0 || static_cast<std::uint64_t>(index) > kMaxPoints) {
    std::ostringstream what;
    what << "CELLS: cell " << cell << ": point index " << index << " is out of range";
    if (binary_ || line == 0) fail(path_, what.str());
    fail_at(line, what.str());
  }
}

void LegacyReader::read_points(const Header& h) {
  if (h.args.size() != 2) fail_at(h.line, "POINTS: expected \"POINTS n type\"");
  if (have_points_) fail_at(h.line, "a second POINTS section");
  const std::uint64_t n = count_arg(h, 0);
  const VtkType type = type_arg(h, 1);
  if (n > kMaxPoints) fail_at(h.line, "POINTS: ", n, " points are more than the ", kMaxPoints, " 32-bit indices reach");
  check_memory(n * (sizeof(glm::dvec3) + sizeof(double)), path_.string() + ": POINTS " + std::to_string(n));
  // Reserve no more than the file can hold: three numbers take at least six bytes of text.
  points_.reserve(static_cast<std::size_t>(binary_ ? std::min<std::uint64_t>(n, c_.remaining() / 3)
                                                   : std::min<std::uint64_t>(n, c_.remaining() / 6 + 1)));
  const ArraySpec spec{"POINTS", "point", 3};
  glm::dvec3 p(0.0);
  read_reals(type, 3 * n, spec, [&](std::uint64_t i, double v, std::size_t line) {
    if (!std::isfinite(v)) {
      if (line == 0) fail(path_, "POINTS: point ", i / 3, ": coordinate ", v, " is not finite");
      fail_at(line, "POINTS: point ", i / 3, ": coordinate ", v, " is not finite");
    }
    p[static_cast<int>(i % 3)] = v;
    if (i % 3 == 2) points_.push_back(p);
  });
  have_points_ = true;
}

void LegacyReader::read_cells(const Header& h) {
  if (h.args.size() != 2) fail_at(h.line, "CELLS: expected \"CELLS n size\"");
  if (have_cells_) fail_at(h.line, "a second CELLS section");
  const std::uint64_t a = count_arg(h, 0), b = count_arg(h, 1);
  indices_checked_ = have_points_;
  const bool offsets_layout = to_lower(c_.peek()) == "offsets";  // VTK 5.1
  const std::uint64_t cells = offsets_layout ? (a > 0 ? a - 1 : 0) : a;
  const std::uint64_t vertices = offsets_layout ? b : (b >= a ? b - a : 0);
  if (cells > kMaxPoints) fail_at(h.line, "CELLS: ", cells, " cells are more than hvr reads");
  check_memory(cells * (sizeof(std::uint64_t) + sizeof(CellShape)) + vertices * sizeof(std::uint32_t),
               path_.string() + ": CELLS " + std::to_string(a) + " " + std::to_string(b));
  const std::uint64_t bound = c_.remaining() / (binary_ ? 4 : 2) + 1;  // what the file can hold
  cells_.offsets.reserve(static_cast<std::size_t>(std::min(cells, bound) + 1));
  cells_.vertices.reserve(static_cast<std::size_t>(std::min(vertices, bound)));
  if (!offsets_layout) {
    // Each cell is its vertex count k, then k point indices: `b` integers in all.
    std::uint64_t left = 0;  // indices still to come in the current cell
    read_integers(VtkType::kInt32, b, ArraySpec{"CELLS", "integer", 1}, [&](std::uint64_t i, std::int64_t v, std::size_t line) {
      const std::size_t cell = cells_.offsets.size() - 1;
      if (left == 0) {
        if (cell == cells) {
          fail_at(line == 0 ? h.line : line, "CELLS ", a, " ", b, ": the size holds more than ", a,
                  " cells (or the count is wrong)");
        }
        if (v < 0 || static_cast<std::uint64_t>(v) > b - i - 1) {
          std::ostringstream what;
          what << "CELLS: cell " << cell << ": vertex count " << v << " is negative or runs past the size " << b;
          if (line == 0) fail(path_, what.str());
          fail_at(line, what.str());
        }
        left = static_cast<std::uint64_t>(v);
        if (left == 0) cells_.offsets.push_back(cells_.vertices.size());
        return;
      }
      check_raw_index(v, cell, line);
      cells_.vertices.push_back(static_cast<std::uint32_t>(v));
      if (--left == 0) cells_.offsets.push_back(cells_.vertices.size());
    });
    if (left != 0 || cells_.offsets.size() - 1 != cells) {
      fail_at(h.line, "CELLS ", a, " ", b, ": the size holds ", cells_.offsets.size() - 1, " complete cells, not ", a);
    }
  } else {
    Header o = header();
    if (o.keyword != "offsets" || o.args.size() != 1) fail_at(o.line, "CELLS: expected \"OFFSETS type\"");
    if (a == 0) fail_at(h.line, "CELLS 0 ", b, ": the OFFSETS layout has cells + 1 offsets");
    const VtkType offset_type = type_arg(o, 0);
    read_integers(offset_type, a, ArraySpec{"OFFSETS", "offset", 1}, [&](std::uint64_t i, std::int64_t v, std::size_t line) {
      const std::uint64_t previous = i == 0 ? 0 : cells_.offsets.back();
      const bool ok = i == 0 ? v == 0 : v >= static_cast<std::int64_t>(previous) && static_cast<std::uint64_t>(v) <= b;
      if (!ok) {
        std::ostringstream what;
        what << "OFFSETS: offset " << i << " is " << v << "; offsets start at 0, never decrease and end at the CONNECTIVITY size " << b;
        if (line == 0) fail(path_, what.str());
        fail_at(line, what.str());
      }
      if (i > 0) cells_.offsets.push_back(static_cast<std::uint64_t>(v));
    });
    if (cells_.offsets.back() != b) fail_at(o.line, "OFFSETS: the last offset is ", cells_.offsets.back(), ", not ", b);
    Header k = header();
    if (k.keyword != "connectivity" || k.args.size() != 1) fail_at(k.line, "CELLS: expected \"CONNECTIVITY type\"");
    const VtkType index_type = type_arg(k, 0);
    std::size_t cell = 0;
    read_integers(index_type, b, ArraySpec{"CONNECTIVITY", "index", 1}, [&](std::uint64_t i, std::int64_t v, std::size_t line) {
      while (cells_.offsets[cell + 1] <= i) ++cell;
      check_raw_index(v, cell, line);
      cells_.vertices.push_back(static_cast<std::uint32_t>(v));
    });
  }
  have_cells_ = true;
}

void LegacyReader::read_cell_types(const Header& h) {
  if (h.args.size() != 1) fail_at(h.line, "CELL_TYPES: expected \"CELL_TYPES n\"");
  if (!have_cells_) fail_at(h.line, "CELL_TYPES before CELLS");
  if (have_types_) fail_at(h.line, "a second CELL_TYPES section");
  const std::uint64_t n = count_arg(h, 0);
  if (n != cells_.offsets.size() - 1) fail_at(h.line, "CELL_TYPES ", n, " does not match the ", cells_.offsets.size() - 1, " CELLS");
  cells_.shapes.reserve(static_cast<std::size_t>(n));
  read_integers(VtkType::kInt32, n, ArraySpec{"CELL_TYPES", "cell", 1}, [&](std::uint64_t i, std::int64_t type, std::size_t line) {
    CellShape shape = CellShape::kTetrahedron;
    const std::uint64_t has = cells_.offsets[i + 1] - cells_.offsets[i];
    if (vtk_cell_shape(type, shape) && vertex_count(shape) == has) {
      cells_.shapes.push_back(shape);
      return;
    }
    std::ostringstream what;
    if (!vtk_cell_shape(type, shape)) {
      what << "CELL_TYPES: cell " << i << " has type " << type << " (" << vtk_cell_name(type) << "); only "
           << kVtkCellTypes << " are read";
    } else {
      what << "CELL_TYPES: cell " << i << " is a " << vtk_cell_name(type) << " (" << vertex_count(shape)
           << " points) but CELLS gives it " << has;
    }
    if (line == 0) fail(path_, what.str());
    fail_at(line, what.str());
  });
  have_types_ = true;
}

// FIELD name n, then n arrays "name components tuples type" with their data. A point-data array
// of one component may be the scalar, when `array` names it.
void LegacyReader::read_field(const Header& h, bool point_data, std::uint64_t tuples) {
  if (h.args.size() != 2) fail_at(h.line, "FIELD: expected \"FIELD name arrays\"");
  const std::uint64_t n = count_arg(h, 1);
  for (std::uint64_t k = 0; k < n; ++k) {
    Header a = header();
    if (a.keyword.empty()) fail_at(a.line, "FIELD: the file ends after ", k, " of ", n, " arrays");
    if (a.keyword == "metadata") {
      skip_metadata();
      --k;
      continue;
    }
    if (a.keyword == "null_array" && a.args.empty()) continue;
    if (a.args.size() != 3) fail_at(a.line, "FIELD array: expected \"name components tuples type\"");
    const std::uint64_t components = count_arg(a, 0), count = count_arg(a, 1);
    if (to_lower(a.args[2]) == "string" || to_lower(a.args[2]) == "utf8_string") {
      fail_at(a.line, "FIELD array: string arrays are not read");
    }
    const VtkType type = type_arg(a, 2);
    if (components != 0 && count > std::numeric_limits<std::uint64_t>::max() / components) {
      fail_at(a.line, "FIELD array: ", components, " x ", count, " values is too many");
    }
    const std::string array_name(a.word);
    if (point_data) point_arrays_.push_back(array_name);
    const std::string section = "FIELD array " + array_name;
    const bool wanted = point_data && !array_.empty() && !values_ && array_ == array_name;
    if (!wanted) {
      skip(type, components * count, ArraySpec{section, "value", 1});
      continue;
    }
    if (components != 1) fail_at(a.line, section, ": has ", components, " components; the scalar needs 1");
    if (count != tuples) fail_at(a.line, section, ": has ", count, " tuples, POINT_DATA says ", tuples);
    check_memory(count * sizeof(double), path_.string() + ": " + section);
    std::vector<double> values;
    values.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(count, c_.remaining() + 1)));
    read_reals(type, count, ArraySpec{section, "value", 1}, [&](std::uint64_t i, double v, std::size_t line) {
      if (!std::isfinite(v)) {
        if (line == 0) fail(path_, section, ": value ", i, " is ", v, " (mesh values must be finite)");
        fail_at(line, section, ": value ", i, " is ", v, " (mesh values must be finite)");
      }
      values.push_back(v);
    });
    values_ = std::move(values);
    value_name_ = array_name;
  }
}

void LegacyReader::read_attribute(const Header& h, bool point_data, std::uint64_t tuples) {
  std::string section = upper(h.keyword);
  if (!h.args.empty()) section.append(" ").append(h.args[0]);
  auto need_args = [&](std::size_t lo, std::size_t hi, std::string_view form) {
    if (h.args.size() < lo || h.args.size() > hi) fail_at(h.line, upper(h.keyword), ": expected \"", form, "\"");
  };
  auto checked_product = [&](std::uint64_t k) {
    if (k != 0 && tuples > std::numeric_limits<std::uint64_t>::max() / k) fail_at(h.line, section, ": too many values");
    return tuples * k;
  };
  const ArraySpec spec{section, "value", 1};
  if (h.keyword == "scalars") {
    need_args(2, 3, "SCALARS name type [components]");
    const VtkType type = type_arg(h, 1);
    const std::uint64_t components = h.args.size() == 3 ? count_arg(h, 2) : 1;
    if (components < 1 || components > 4) fail_at(h.line, section, ": ", components, " components (VTK allows 1 to 4)");
    if (to_lower(c_.peek()) == "lookup_table") {
      c_.token();
      c_.rest_of_line();
    }
    if (point_data) point_arrays_.emplace_back(h.args[0]);
    const bool wanted = point_data && !values_ && (array_.empty() ? components == 1 : array_ == h.args[0]);
    if (!wanted) {
      skip(type, checked_product(components), spec);
      return;
    }
    if (components != 1) fail_at(h.line, section, ": has ", components, " components; the scalar needs 1");
    check_memory(tuples * sizeof(double), path_.string() + ": " + section);
    std::vector<double> values;
    values.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(tuples, c_.remaining() + 1)));
    read_reals(type, tuples, spec, [&](std::uint64_t i, double v, std::size_t line) {
      if (!std::isfinite(v)) {
        if (line == 0) fail(path_, section, ": value ", i, " is ", v, " (mesh values must be finite)");
        fail_at(line, section, ": value ", i, " is ", v, " (mesh values must be finite)");
      }
      values.push_back(v);
    });
    values_ = std::move(values);
    value_name_ = std::string(h.args[0]);
  } else if (h.keyword == "color_scalars") {
    need_args(2, 2, "COLOR_SCALARS name components");
    skip(binary_ ? VtkType::kUint8 : VtkType::kFloat32, checked_product(count_arg(h, 1)), spec);
  } else if (h.keyword == "lookup_table") {
    need_args(2, 2, "LOOKUP_TABLE name size");
    const std::uint64_t size = count_arg(h, 1);
    if (size > std::numeric_limits<std::uint64_t>::max() / 4) fail_at(h.line, section, ": too many values");
    skip(binary_ ? VtkType::kUint8 : VtkType::kFloat32, 4 * size, spec);
  } else if (h.keyword == "vectors" || h.keyword == "normals") {
    need_args(2, 2, upper(h.keyword) + " name type");
    skip(type_arg(h, 1), checked_product(3), spec);
  } else if (h.keyword == "texture_coordinates") {
    need_args(3, 3, "TEXTURE_COORDINATES name dimension type");
    const std::uint64_t dimension = count_arg(h, 1);
    if (dimension < 1 || dimension > 3) fail_at(h.line, section, ": dimension ", dimension, " is not 1, 2 or 3");
    skip(type_arg(h, 2), checked_product(dimension), spec);
  } else if (h.keyword == "tensors" || h.keyword == "tensors6") {
    need_args(2, 2, upper(h.keyword) + " name type");
    skip(type_arg(h, 1), checked_product(h.keyword == "tensors" ? 9 : 6), spec);
  } else if (h.keyword == "global_ids" || h.keyword == "pedigree_ids" || h.keyword == "edge_flags") {
    need_args(2, 2, upper(h.keyword) + " name type");
    skip(type_arg(h, 1), tuples, spec);
  } else if (h.keyword == "field") {
    read_field(h, point_data, tuples);
  }
}

TetMesh LegacyReader::read(const std::string& array, TetMeshReport* report) {
  array_ = array;
  std::string_view line = c_.rest_of_line();
  if (!to_lower(line).starts_with("# vtk datafile version")) {
    fail_at(1, "not a legacy VTK file (the first line is not \"# vtk DataFile Version x.y\")");
  }
  if (c_.remaining() == 0) fail_at(1, "the file ends after the first line");
  c_.rest_of_line();  // the title: free text
  if (c_.remaining() == 0) fail_at(2, "the file ends after the title line");
  line = c_.rest_of_line();
  const std::string mode = to_lower(trim(line));
  if (mode != "ascii" && mode != "binary") fail_at(3, "the third line must be ASCII or BINARY, not ", printable(line));
  binary_ = mode == "binary";
  const Header dataset = header();
  if (dataset.keyword != "dataset") fail_at(dataset.line, "expected a DATASET line");
  if (dataset.args.size() != 1 || to_lower(dataset.args[0]) != "unstructured_grid") {
    fail_at(dataset.line, "dataset type ", dataset.args.empty() ? "(none)" : printable(dataset.args[0]),
            " is not read as a mesh (only UNSTRUCTURED_GRID; STRUCTURED_POINTS files are volumes)");
  }

  enum class Section { kNone, kPoint, kCell } section = Section::kNone;
  std::uint64_t tuples = 0;
  std::uint64_t point_data = 0;
  std::size_t point_data_line = 0;
  for (;;) {
    const Header h = header();
    if (h.keyword.empty()) break;
    if (h.keyword == "points") {
      read_points(h);
    } else if (h.keyword == "cells") {
      read_cells(h);
    } else if (h.keyword == "cell_types") {
      read_cell_types(h);
    } else if (h.keyword == "metadata") {
      skip_metadata();
    } else if (h.keyword == "point_data" || h.keyword == "cell_data") {
      if (h.args.size() != 1) fail_at(h.line, upper(h.keyword), ": expected one count");
      tuples = count_arg(h, 0);
      if (h.keyword == "point_data") {
        if (point_data_line != 0) fail_at(h.line, "a second POINT_DATA section");
        if (have_points_ && tuples != points_.size()) {
          fail_at(h.line, "POINT_DATA ", tuples, " does not match the ", points_.size(), " POINTS");
        }
        section = Section::kPoint;
        point_data = tuples;
        point_data_line = h.line;
      } else {
        if (have_cells_ && tuples != cells_.offsets.size() - 1) {
          fail_at(h.line, "CELL_DATA ", tuples, " does not match the ", cells_.offsets.size() - 1, " CELLS");
        }
        section = Section::kCell;
      }
    } else if (h.keyword == "field" && section == Section::kNone) {
      read_field(h, false, 0);  // dataset field data (TIME, CYCLE, ...): not per point
    } else if (h.keyword == "scalars" || h.keyword == "color_scalars" || h.keyword == "lookup_table" ||
               h.keyword == "vectors" || h.keyword == "normals" || h.keyword == "texture_coordinates" ||
               h.keyword == "tensors" || h.keyword == "tensors6" || h.keyword == "global_ids" ||
               h.keyword == "pedigree_ids" || h.keyword == "edge_flags" || h.keyword == "field") {
      if (section == Section::kNone) fail_at(h.line, upper(h.keyword), " outside POINT_DATA or CELL_DATA");
      read_attribute(h, section == Section::kPoint, tuples);
    } else {
      fail_at(h.line, "unexpected keyword ", printable(h.keyword),
              " (an unstructured grid has POINTS, CELLS, CELL_TYPES, POINT_DATA, CELL_DATA)");
    }
  }

  if (!have_points_) fail(path_, "no POINTS section");
  if (!have_cells_) fail(path_, "no CELLS section");
  if (!have_types_) fail(path_, "no CELL_TYPES section");
  if (point_data_line != 0 && point_data != points_.size()) {
    fail_at(point_data_line, "POINT_DATA ", point_data, " does not match the ", points_.size(), " POINTS");
  }
  if (!values_) {
    if (!array_.empty()) {
      std::string names;
      for (const auto& n : point_arrays_) names += (names.empty() ? "" : ", ") + printable(n);
      fail(path_, "no point array named ", printable(array_), " (the file has ", names.empty() ? "none" : names, ")");
    }
    fail(path_, "no POINT_DATA SCALARS array of one component: the mesh has no scalar");
  }
  if (!indices_checked_) {
    for (std::size_t cell = 0; cell + 1 < cells_.offsets.size(); ++cell)
      for (std::uint64_t k = cells_.offsets[cell]; k < cells_.offsets[cell + 1]; ++k) check_index(cells_.vertices[k], cell, 0);
  }
  return assemble(path_, std::move(points_), std::move(*values_), cells_, report);
}

}  // namespace

TetMesh read_vtk_unstructured(const fs::path& path, const std::string& array, TetMeshReport* report) {
  const std::string text = read_whole_file(path);
  LegacyReader reader(path, text);
  return reader.read(array, report);
}

}  // namespace hvr::io::detail
