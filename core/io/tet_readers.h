// Internal to core/io/: what the unstructured-grid readers share (tet_mesh_io.cpp, tetgen.cpp,
// gmsh.cpp, vtu.cpp): a text cursor that knows its line, whole-token numbers, the cell list every
// reader fills and the assembly into a cleaned TetMesh. Coordinates are the file's (world).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <glm/glm.hpp>

#include "core/errors.h"
#include "core/tet_mesh.h"

namespace hvr::io::detail {

// Throws InputError("<path>:<line>: <args...>"): the form of every error in a text file.
template <class... Args>
[[noreturn]] void fail_line(const std::filesystem::path& path, std::size_t line, const Args&... args) {
  std::ostringstream out;
  out << path.string() << ":" << line << ": ";
  (out << ... << args);
  throw InputError(out.str());
}

// The whole file, its size checked against the memory budget first; `extra` is the capacity
// beyond the size the caller needs (pugixml's terminating zero).
std::string read_whole_file(const std::filesystem::path& path, std::size_t extra = 0);

// Whitespace-separated tokens of a text, with the 1-based line each starts on. Legacy VTK mixes
// text and binary blocks, so the cursor can also hand out raw bytes.
class TextCursor {
 public:
  explicit TextCursor(std::string_view text) : text_(text) {}

  // The next token, empty at the end of the text; line() is then its line.
  std::string_view token();
  // The next token without consuming it.
  std::string_view peek();
  // The line of the last token (or of the position, before any token).
  std::size_t line() const { return token_line_; }
  // Skips to the start of the next line; false when anything but blanks comes first.
  bool end_line();
  // The rest of the current line (after the last token, without the newline), consumed.
  std::string_view rest_of_line();
  // The next `n` bytes, verbatim; false (and nothing consumed) when fewer remain.
  bool bytes(std::size_t n, std::string_view& out);
  std::size_t remaining() const { return text_.size() - position_; }
  bool at_end();  // nothing but whitespace is left

 private:
  void skip_space();
  std::string_view text_;
  std::size_t position_ = 0;
  std::size_t line_ = 1;        // the line of position_
  std::size_t token_line_ = 1;  // the line of the last token
};

// Whole-token parses (the readers.h ones, plus unsigned and 64-bit ranges).
bool parse_uint(std::string_view token, std::uint64_t& value);
bool parse_real(std::string_view token, double& value);  // any double, "nan" and "inf" included

// The cells as a file lists them, before splitting: shape per cell, then its vertices in VTK
// order, as point indices (0-based) already checked against the point count.
struct CellList {
  std::vector<CellShape> shapes;
  std::vector<std::uint64_t> offsets{0};  // cell i's vertices are [offsets[i], offsets[i + 1])
  std::vector<std::uint32_t> vertices;
  std::size_t size() const { return shapes.size(); }
};

// VTK cell type codes: VTK_TETRA 10, VTK_HEXAHEDRON 12, VTK_WEDGE 13, VTK_PYRAMID 14.
bool vtk_cell_shape(std::int64_t type, CellShape& shape);
std::size_t vertex_count(CellShape shape);
std::string_view vtk_cell_name(std::int64_t type);  // "triangle", "voxel", ... or "unknown"
inline constexpr std::string_view kVtkCellTypes = "10 (tetra), 12 (hexahedron), 13 (wedge), 14 (pyramid)";

// Splits each cell into tetrahedra (append_cell), then cleans the mesh (clean): the last step
// of every reader. `points`, `values` and `cells` must already be consistent (checked).
TetMesh assemble(const std::filesystem::path& path, std::vector<glm::dvec3> points, std::vector<double> values,
                 const CellList& cells, TetMeshReport* report);

// The format readers, dispatched by read_tet_mesh (tet_mesh_io.cpp).
TetMesh read_vtk_unstructured(const std::filesystem::path& path, const std::string& array, TetMeshReport* report);
TetMesh read_tetgen(const std::filesystem::path& path, const std::string& array, TetMeshReport* report);
TetMesh read_gmsh(const std::filesystem::path& path, const std::string& array, TetMeshReport* report);
TetMesh read_vtu(const std::filesystem::path& path, const std::string& array, TetMeshReport* report);

}  // namespace hvr::io::detail
