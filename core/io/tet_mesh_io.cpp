// read_tet_mesh's dispatch by extension, the legacy VTK writer, and what the unstructured-grid
// readers share (tet_readers.h): the text cursor, the VTK cell codes, the final assembly.
// Coordinates are the file's, taken as world coordinates.
#include "core/io/tet_mesh_io.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <limits>

#include "core/io/readers.h"
#include "core/io/tet_readers.h"
#include "core/memory_budget.h"

namespace hvr::io {

namespace fs = std::filesystem;

namespace detail {

std::string read_whole_file(const fs::path& path, std::size_t extra) {
  require_file(path, path, "");
  const std::uint64_t size = file_size(path, path);
  check_memory(size + extra, path.string() + ": file contents");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open: ", std::strerror(errno));
  std::string bytes;
  bytes.reserve(static_cast<std::size_t>(size + extra));
  bytes.resize(static_cast<std::size_t>(size));
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uint64_t>(in.gcount()) != size) fail(path, "the file changed while it was read");
  return bytes;
}

namespace {
bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f'; }
}  // namespace

void TextCursor::skip_space() {
  while (position_ < text_.size() && is_space(text_[position_])) {
    if (text_[position_] == '\n') ++line_;
    ++position_;
  }
}

std::string_view TextCursor::token() {
  skip_space();
  token_line_ = line_;
  const std::size_t start = position_;
  while (position_ < text_.size() && !is_space(text_[position_])) ++position_;
  return text_.substr(start, position_ - start);
}

std::string_view TextCursor::peek() {
  const std::size_t position = position_, line = line_, token_line = token_line_;
  const std::string_view t = token();
  position_ = position;
  line_ = line;
  token_line_ = token_line;
  return t;
}

bool TextCursor::end_line() {
  while (position_ < text_.size() && (text_[position_] == ' ' || text_[position_] == '\t' || text_[position_] == '\r'))
    ++position_;
  if (position_ == text_.size()) return true;
  if (text_[position_] != '\n') return false;
  ++position_;
  ++line_;
  return true;
}

std::string_view TextCursor::rest_of_line() {
  token_line_ = line_;
  const std::size_t end = std::min(text_.find('\n', position_), text_.size());
  std::string_view line = text_.substr(position_, end - position_);
  position_ = end;
  if (position_ < text_.size()) {
    ++position_;
    ++line_;
  }
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  return line;
}

bool TextCursor::bytes(std::size_t n, std::string_view& out) {
  if (n > remaining()) return false;
  out = text_.substr(position_, n);
  line_ += static_cast<std::size_t>(std::count(out.begin(), out.end(), '\n'));
  position_ += n;
  return true;
}

bool TextCursor::at_end() {
  skip_space();
  return position_ == text_.size();
}

bool parse_uint(std::string_view token, std::uint64_t& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  return !token.empty() && ec == std::errc() && end == token.data() + token.size();
}

bool parse_real(std::string_view token, double& value) {
  if (!token.empty() && token.front() == '+') token.remove_prefix(1);
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  // Out of range ("1e999") is a parse failure here, so that the caller names the token.
  return !token.empty() && ec == std::errc() && end == token.data() + token.size();
}

bool vtk_cell_shape(std::int64_t type, CellShape& shape) {
  switch (type) {
    case 10: shape = CellShape::kTetrahedron; return true;
    case 12: shape = CellShape::kHexahedron; return true;
    case 13: shape = CellShape::kWedge; return true;
    case 14: shape = CellShape::kPyramid; return true;
    default: return false;
  }
}

std::size_t vertex_count(CellShape shape) {
  switch (shape) {
    case CellShape::kTetrahedron: return 4;
    case CellShape::kHexahedron: return 8;
    case CellShape::kWedge: return 6;
    case CellShape::kPyramid: return 5;
  }
  return 0;
}

std::string_view vtk_cell_name(std::int64_t type) {
  switch (type) {
    case 1: return "vertex";
    case 2: return "poly_vertex";
    case 3: return "line";
    case 4: return "poly_line";
    case 5: return "triangle";
    case 6: return "triangle_strip";
    case 7: return "polygon";
    case 8: return "pixel";
    case 9: return "quad";
    case 10: return "tetra";
    case 11: return "voxel";
    case 12: return "hexahedron";
    case 13: return "wedge";
    case 14: return "pyramid";
    case 15: return "pentagonal_prism";
    case 16: return "hexagonal_prism";
    case 21: return "quadratic_edge";
    case 22: return "quadratic_triangle";
    case 23: return "quadratic_quad";
    case 24: return "quadratic_tetra";
    case 25: return "quadratic_hexahedron";
    case 26: return "quadratic_wedge";
    case 27: return "quadratic_pyramid";
    case 42: return "polyhedron";
    default: return "unknown";
  }
}

TetMesh assemble(const fs::path& path, std::vector<glm::dvec3> points, std::vector<double> values,
                 const CellList& cells, TetMeshReport* report) {
  HVR_CHECK_EQ(points.size(), values.size());
  HVR_CHECK_EQ(cells.offsets.size(), cells.size() + 1);
  // At most 6 tetrahedra per hexahedron, 3 per wedge, 2 per pyramid (append_cell's splits).
  std::uint64_t tets = 0;
  for (const CellShape shape : cells.shapes) {
    tets += shape == CellShape::kHexahedron ? 6 : shape == CellShape::kWedge ? 3 : shape == CellShape::kPyramid ? 2 : 1;
  }
  check_memory(tets * sizeof(std::array<std::uint32_t, 4>), path.string() + ": tetrahedra");
  TetMesh mesh;
  mesh.name = path.string();
  mesh.points = std::move(points);
  mesh.values = std::move(values);
  mesh.tets.reserve(static_cast<std::size_t>(tets));
  for (std::size_t c = 0; c < cells.size(); ++c) {
    const std::span<const std::uint32_t> vertices(cells.vertices.data() + cells.offsets[c],
                                                  cells.offsets[c + 1] - cells.offsets[c]);
    append_cell(mesh, cells.shapes[c], vertices, mesh.name);
  }
  const std::size_t read = mesh.tets.size();
  TetMeshReport r = clean(mesh, mesh.name);
  r.cells_read = read;
  if (report != nullptr) *report = r;
  return mesh;
}

}  // namespace detail

namespace {

using detail::fail;

bool legacy_vtk_holds_unstructured_grid(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  // The DATASET line is the fourth; 4 KiB holds it unless the title is far over VTK's 256 bytes.
  std::string head(4096, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  std::string_view rest = head;
  for (int line = 0; line < 8 && !rest.empty(); ++line) {
    const std::size_t end = std::min(rest.find('\n'), rest.size());
    const std::string_view text = rest.substr(0, end);
    rest.remove_prefix(std::min(end + 1, rest.size()));
    if (line < 3) continue;  // version, title, ASCII/BINARY: the title may say anything
    const auto tokens = detail::split_whitespace(text);
    if (tokens.empty()) continue;
    return tokens.size() >= 2 && detail::to_lower(tokens[0]) == "dataset" &&
           detail::to_lower(tokens[1]) == "unstructured_grid";
  }
  return false;
}

// Big-endian bytes of `value`, appended (legacy VTK binary is big-endian whatever the machine).
template <class T>
void put_big_endian(std::string& out, T value) {
  using U = std::conditional_t<sizeof(T) == 8, std::uint64_t, std::uint32_t>;
  const U bits = std::bit_cast<U>(value);
  for (int b = static_cast<int>(sizeof(T)) - 1; b >= 0; --b) out.push_back(static_cast<char>((bits >> (8 * b)) & 0xffu));
}

// The mesh name as a title line: printable ASCII only, at most 200 bytes (VTK reads 256).
std::string title_of(const TetMesh& mesh) {
  std::string title = "hvr tetrahedral mesh";
  if (!mesh.name.empty()) title += " " + mesh.name;
  for (char& c : title)
    if (!std::isprint(static_cast<unsigned char>(c))) c = '_';
  if (title.size() > 200) title.resize(200);
  return title;
}

}  // namespace

bool is_tet_mesh_file(const fs::path& path) {
  const std::string ext = detail::to_lower(path.extension().string());
  if (ext == ".node" || ext == ".ele" || ext == ".msh" || ext == ".vtu") return true;
  return ext == ".vtk" && legacy_vtk_holds_unstructured_grid(path);
}

TetMesh read_tet_mesh(const fs::path& path, TetMeshReport* report, const std::string& array) {
  const std::string ext = detail::to_lower(path.extension().string());
  if (ext == ".vtk") return detail::read_vtk_unstructured(path, array, report);
  if (ext == ".node" || ext == ".ele") return detail::read_tetgen(path, array, report);
  if (ext == ".msh") return detail::read_gmsh(path, array, report);
  if (ext == ".vtu") return detail::read_vtu(path, array, report);
  fail(path, "unknown mesh file extension \"", path.extension().string(),
       "\" (meshes are read from .vtk, .node/.ele, .msh and .vtu files)");
}

void write_tet_mesh_vtk(const TetMesh& mesh, const fs::path& path) {
  HVR_CHECK_EQ(mesh.points.size(), mesh.values.size());
  constexpr std::uint64_t kMaxInt32 = static_cast<std::uint64_t>(std::numeric_limits<std::int32_t>::max());
  // Legacy CELLS counts and indices are 32-bit ints: 5 per tetrahedron (the count, 4 indices).
  if (mesh.points.size() > kMaxInt32 || std::uint64_t{5} * mesh.tets.size() > kMaxInt32) {
    detail::write_failed(path, std::to_string(mesh.points.size()) + " points and " + std::to_string(mesh.tets.size()) +
                                   " tetrahedra exceed the legacy VTK format's 32-bit counts");
  }
  detail::write_atomically(path, false, [&](const fs::path& temp) {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) detail::write_failed(path, std::strerror(errno));
    std::string buffer;
    auto flush = [&](bool force) {
      if (!force && buffer.size() < (std::size_t{1} << 20)) return;
      out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      buffer.clear();
    };
    const std::size_t n = mesh.points.size(), m = mesh.tets.size();
    buffer += "# vtk DataFile Version 3.0\n" + title_of(mesh) + "\nBINARY\nDATASET UNSTRUCTURED_GRID\n";
    buffer += "POINTS " + std::to_string(n) + " double\n";
    for (const glm::dvec3& p : mesh.points) {
      for (int a = 0; a < 3; ++a) put_big_endian(buffer, p[a]);
      flush(false);
    }
    buffer += "\nCELLS " + std::to_string(m) + " " + std::to_string(5 * m) + "\n";
    for (const auto& t : mesh.tets) {
      put_big_endian(buffer, std::int32_t{4});
      for (const std::uint32_t v : t) put_big_endian(buffer, static_cast<std::int32_t>(v));
      flush(false);
    }
    buffer += "\nCELL_TYPES " + std::to_string(m) + "\n";
    for (std::size_t c = 0; c < m; ++c) {
      put_big_endian(buffer, std::int32_t{10});  // VTK_TETRA
      flush(false);
    }
    buffer += "\nPOINT_DATA " + std::to_string(n) + "\nSCALARS value double 1\nLOOKUP_TABLE default\n";
    for (const double v : mesh.values) {
      put_big_endian(buffer, v);
      flush(false);
    }
    buffer += "\n";
    flush(true);
    out.close();
    if (!out) detail::write_failed(path, std::strerror(errno));
  });
}

}  // namespace hvr::io
