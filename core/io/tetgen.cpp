// TetGen's .node and .ele files (TetGen 1.5 manual, section 5.2: "#" comments, first index 0
// or 1, point attributes, 4 or 10 nodes per tetrahedron); coordinates are the file's.
#include <cmath>
#include <limits>

#include "core/io/readers.h"
#include "core/io/tet_readers.h"
#include "core/memory_budget.h"

namespace hvr::io::detail {

namespace fs = std::filesystem;

namespace {

constexpr std::uint64_t kMaxPoints = std::numeric_limits<std::uint32_t>::max();

// The lines of a text with "#" comments removed, split into tokens; blank lines are skipped.
class CommentedLines {
 public:
  explicit CommentedLines(std::string_view text) : cursor_(text) {}
  bool next(std::vector<std::string_view>& tokens) {
    while (cursor_.remaining() > 0) {
      std::string_view line = cursor_.rest_of_line();
      line = line.substr(0, line.find('#'));
      const auto t = split_whitespace(line);
      if (t.empty()) continue;
      tokens.assign(t.begin(), t.end());
      return true;
    }
    return false;
  }
  std::size_t line() const { return cursor_.line(); }

 private:
  TextCursor cursor_;
};

std::uint64_t count_at(const fs::path& path, std::size_t line, std::string_view token, std::string_view role) {
  std::uint64_t n = 0;
  if (!parse_uint(token, n)) fail_line(path, line, role, " ", printable(token), " is not a count");
  return n;
}

double real_at(const fs::path& path, std::size_t line, std::string_view token, std::string_view role) {
  double v = 0.0;
  if (!parse_real(token, v)) fail_line(path, line, role, " ", printable(token), " is not a number");
  if (!std::isfinite(v)) fail_line(path, line, role, " ", printable(token), " is not finite");
  return v;
}

// The 1-based attribute `array` names ("" is the first); TetGen attributes have no names.
std::size_t attribute_index(const fs::path& path, const std::string& array, std::uint64_t attributes) {
  if (attributes == 0) fail(path, "the points have no attributes: the mesh has no scalar");
  if (array.empty()) return 0;
  std::uint64_t k = 0;
  if (!parse_uint(array, k) || k < 1 || k > attributes) {
    fail(path, "array ", printable(array), ": TetGen attributes have no names; give the attribute's number, 1 to ",
         attributes);
  }
  return static_cast<std::size_t>(k - 1);
}

}  // namespace

TetMesh read_tetgen(const fs::path& path, const std::string& array, TetMeshReport* report) {
  fs::path node_path = path, ele_path = path;
  const bool given_node = to_lower(path.extension().string()) == ".node";
  (given_node ? ele_path : node_path).replace_extension(given_node ? ".ele" : ".node");
  require_file(path, given_node ? ele_path : node_path, given_node ? "element " : "node ");

  // .node: "<points> <dimension> <attributes> <boundary markers>", then one point per line.
  std::vector<glm::dvec3> points;
  std::vector<double> values;
  std::uint64_t base = 0;
  {
    const std::string text = read_whole_file(node_path);
    CommentedLines lines(text);
    std::vector<std::string_view> t;
    if (!lines.next(t)) fail(node_path, "the file holds no header line");
    const std::size_t header_line = lines.line();
    if (t.size() != 4) {
      fail_line(node_path, header_line, "the header is \"<points> <dimension> <attributes> <boundary markers>\"; this one has ",
                t.size(), " values");
    }
    const std::uint64_t n = count_at(node_path, header_line, t[0], "point count");
    const std::uint64_t dimension = count_at(node_path, header_line, t[1], "dimension");
    const std::uint64_t attributes = count_at(node_path, header_line, t[2], "attribute count");
    const std::uint64_t markers = count_at(node_path, header_line, t[3], "boundary marker flag");
    if (dimension != 3) fail_line(node_path, header_line, "dimension ", dimension, ": only 3D meshes are read");
    if (markers > 1) fail_line(node_path, header_line, "the boundary marker flag is ", markers, ", not 0 or 1");
    if (n == 0) fail_line(node_path, header_line, "the mesh has no points");
    if (n > kMaxPoints) fail_line(node_path, header_line, n, " points are more than the ", kMaxPoints, " 32-bit indices reach");
    if (attributes > text.size()) fail_line(node_path, header_line, attributes, " attributes per point cannot fit in the file");
    const std::size_t chosen = attribute_index(node_path, array, attributes);
    check_memory(n * (sizeof(glm::dvec3) + sizeof(double)), node_path.string() + ": " + std::to_string(n) + " points");
    // A point line holds at least 8 bytes ("0 0 0 0\n"); reserve no more than the file can hold.
    const auto reserve = static_cast<std::size_t>(std::min<std::uint64_t>(n, text.size() / 8 + 1));
    points.reserve(reserve);
    values.reserve(reserve);
    const std::size_t width = static_cast<std::size_t>(4 + attributes + markers);
    for (std::uint64_t i = 0; i < n; ++i) {
      if (!lines.next(t)) fail(node_path, "the file ends after ", i, " of ", n, " points");
      const std::size_t line = lines.line();
      if (t.size() != width) {
        fail_line(node_path, line, "a point line is \"<index> <x> <y> <z>\" with ", attributes, " attributes and ", markers,
                  " boundary markers: ", width, " values; this one has ", t.size());
      }
      std::uint64_t index = 0;
      if (!parse_uint(t[0], index)) fail_line(node_path, line, "point index ", printable(t[0]), " is not an integer");
      if (i == 0) {
        if (index > 1) fail_line(node_path, line, "the first point is number ", index, "; TetGen numbers from 0 or 1");
        base = index;
      } else if (index != base + i) {
        fail_line(node_path, line, "point number ", index, " is out of sequence (expected ", base + i, ")");
      }
      const glm::dvec3 p(real_at(node_path, line, t[1], "coordinate"), real_at(node_path, line, t[2], "coordinate"),
                         real_at(node_path, line, t[3], "coordinate"));
      points.push_back(p);
      for (std::size_t k = 0; k < attributes; ++k) {
        const double v = real_at(node_path, line, t[4 + k], "attribute");
        if (k == chosen) values.push_back(v);
      }
    }
    if (lines.next(t)) fail_line(node_path, lines.line(), "unexpected text after the ", n, " points");
  }

  // .ele: "<tetrahedra> <nodes per tetrahedron> <attributes>", then one tetrahedron per line.
  CellList cells;
  {
    const std::string text = read_whole_file(ele_path);
    CommentedLines lines(text);
    std::vector<std::string_view> t;
    if (!lines.next(t)) fail(ele_path, "the file holds no header line");
    const std::size_t header_line = lines.line();
    if (t.size() != 3) {
      fail_line(ele_path, header_line, "the header is \"<tetrahedra> <nodes per tetrahedron> <attributes>\"; this one has ",
                t.size(), " values");
    }
    const std::uint64_t m = count_at(ele_path, header_line, t[0], "tetrahedron count");
    const std::uint64_t corners = count_at(ele_path, header_line, t[1], "nodes per tetrahedron");
    const std::uint64_t attributes = count_at(ele_path, header_line, t[2], "attribute count");
    if (corners != 4 && corners != 10) fail_line(ele_path, header_line, corners, " nodes per tetrahedron: TetGen writes 4 or 10");
    if (attributes > text.size()) fail_line(ele_path, header_line, attributes, " attributes per tetrahedron cannot fit in the file");
    if (m > kMaxPoints) fail_line(ele_path, header_line, m, " tetrahedra are more than hvr reads");
    check_memory(m * (sizeof(std::uint64_t) + sizeof(CellShape) + 4 * sizeof(std::uint32_t)),
                 ele_path.string() + ": " + std::to_string(m) + " tetrahedra");
    const auto reserve = static_cast<std::size_t>(std::min<std::uint64_t>(m, text.size() / 10 + 1));  // "0 0 0 0 0\n"
    cells.shapes.reserve(reserve);
    cells.offsets.reserve(reserve + 1);
    cells.vertices.reserve(4 * reserve);
    const std::size_t width = static_cast<std::size_t>(1 + corners + attributes);
    std::uint64_t first = 0;
    for (std::uint64_t i = 0; i < m; ++i) {
      if (!lines.next(t)) fail(ele_path, "the file ends after ", i, " of ", m, " tetrahedra");
      const std::size_t line = lines.line();
      if (t.size() != width) {
        fail_line(ele_path, line, "a tetrahedron line is \"<index>\", ", corners, " nodes and ", attributes,
                  " attributes: ", width, " values; this one has ", t.size());
      }
      std::uint64_t index = 0;
      if (!parse_uint(t[0], index)) fail_line(ele_path, line, "tetrahedron index ", printable(t[0]), " is not an integer");
      if (i == 0) {
        if (index > 1) fail_line(ele_path, line, "the first tetrahedron is number ", index, "; TetGen numbers from 0 or 1");
        first = index;
      } else if (index != first + i) {
        fail_line(ele_path, line, "tetrahedron number ", index, " is out of sequence (expected ", first + i, ")");
      }
      // A 10-node tetrahedron lists its corners first, then the edge midpoints: the corners span
      // the same linear cell.
      for (std::size_t k = 1; k <= 4; ++k) {
        std::uint64_t v = 0;
        if (!parse_uint(t[k], v) || v < base || v - base >= points.size()) {
          fail_line(ele_path, line, "tetrahedron ", index, ": node ", printable(t[k]), " is out of range (the points are numbered ",
                    base, " to ", base + points.size() - 1, ")");
        }
        cells.vertices.push_back(static_cast<std::uint32_t>(v - base));
      }
      for (std::size_t k = 5; k < width; ++k) {
        if (k <= corners) {
          std::uint64_t v = 0;
          if (!parse_uint(t[k], v) || v < base || v - base >= points.size()) {
            fail_line(ele_path, line, "tetrahedron ", index, ": node ", printable(t[k]), " is out of range");
          }
        } else {
          real_at(ele_path, line, t[k], "attribute");
        }
      }
      cells.shapes.push_back(CellShape::kTetrahedron);
      cells.offsets.push_back(cells.vertices.size());
    }
    if (lines.next(t)) fail_line(ele_path, lines.line(), "unexpected text after the ", m, " tetrahedra");
  }
  return assemble(node_path, std::move(points), std::move(values), cells, report);
}

}  // namespace hvr::io::detail
