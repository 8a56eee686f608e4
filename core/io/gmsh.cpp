// Gmsh .msh files, ASCII format 2.2 and 4.1 (Gmsh reference manual, "MSH file format"): $Nodes,
// $Elements (linear tetrahedra, hexahedra, prisms, pyramids; lower-dimensional elements are
// skipped), the first $NodeData view as the scalar. Coordinates are the file's.
#include <algorithm>
#include <cmath>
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

struct GmshElementType {
  int dimension = -1;  // -1: not a type this reader knows
  std::size_t nodes = 0;
  std::string_view name;
};

// Gmsh's element type numbers (the manual's list, up to the 125-node hexahedron).
GmshElementType gmsh_element_type(std::int64_t type) {
  switch (type) {
    case 1: return {1, 2, "2-node line"};
    case 2: return {2, 3, "3-node triangle"};
    case 3: return {2, 4, "4-node quadrangle"};
    case 4: return {3, 4, "4-node tetrahedron"};
    case 5: return {3, 8, "8-node hexahedron"};
    case 6: return {3, 6, "6-node prism"};
    case 7: return {3, 5, "5-node pyramid"};
    case 8: return {1, 3, "3-node line"};
    case 9: return {2, 6, "6-node triangle"};
    case 10: return {2, 9, "9-node quadrangle"};
    case 11: return {3, 10, "10-node tetrahedron"};
    case 12: return {3, 27, "27-node hexahedron"};
    case 13: return {3, 18, "18-node prism"};
    case 14: return {3, 14, "14-node pyramid"};
    case 15: return {0, 1, "1-node point"};
    case 16: return {2, 8, "8-node quadrangle"};
    case 17: return {3, 20, "20-node hexahedron"};
    case 18: return {3, 15, "15-node prism"};
    case 19: return {3, 13, "13-node pyramid"};
    case 20: return {2, 9, "9-node triangle"};
    case 21: return {2, 10, "10-node triangle"};
    case 22: return {2, 12, "12-node triangle"};
    case 23: return {2, 15, "15-node triangle"};
    case 24: return {2, 15, "15-node triangle"};
    case 25: return {2, 21, "21-node triangle"};
    case 26: return {1, 4, "4-node line"};
    case 27: return {1, 5, "5-node line"};
    case 28: return {1, 6, "6-node line"};
    case 29: return {3, 20, "20-node tetrahedron"};
    case 30: return {3, 35, "35-node tetrahedron"};
    case 31: return {3, 56, "56-node tetrahedron"};
    case 92: return {3, 64, "64-node hexahedron"};
    case 93: return {3, 125, "125-node hexahedron"};
    default: return {};
  }
}

// Gmsh's linear hexahedron and pyramid list their nodes as VTK does. Its prism's first triangle
// (0, 1, 2) winds counter-clockwise seen from the second (3, 4, 5), VTK's wedge clockwise
// (vtkWedge: "(0,1,2) ... forms a triangle whose normal points outward"), so 1<->2 and 4<->5 swap.
constexpr std::array<std::size_t, 6> kGmshPrismToVtkWedge = {0, 2, 1, 3, 5, 4};

// Node tags, which may be sparse, to point indices: a table when the tags are dense enough, else
// a sorted list.
class TagMap {
 public:
  // False (and `duplicate` set) when a tag appears twice.
  bool build(const std::vector<std::uint64_t>& tags, const std::string& what, std::uint64_t& duplicate) {
    const std::uint64_t max_tag = tags.empty() ? 0 : *std::max_element(tags.begin(), tags.end());
    if (max_tag <= 2 * tags.size() + 1024) {
      check_memory((max_tag + 1) * sizeof(std::uint32_t), what);
      dense_.assign(static_cast<std::size_t>(max_tag + 1), kAbsent);
      for (std::size_t i = 0; i < tags.size(); ++i) {
        std::uint32_t& slot = dense_[static_cast<std::size_t>(tags[i])];
        if (slot != kAbsent) {
          duplicate = tags[i];
          return false;
        }
        slot = static_cast<std::uint32_t>(i);
      }
      return true;
    }
    check_memory(tags.size() * sizeof(sorted_[0]), what);
    sorted_.reserve(tags.size());
    for (std::size_t i = 0; i < tags.size(); ++i) sorted_.emplace_back(tags[i], static_cast<std::uint32_t>(i));
    std::sort(sorted_.begin(), sorted_.end());
    for (std::size_t i = 1; i < sorted_.size(); ++i) {
      if (sorted_[i].first == sorted_[i - 1].first) {
        duplicate = sorted_[i].first;
        return false;
      }
    }
    return true;
  }
  std::optional<std::uint32_t> find(std::uint64_t tag) const {
    if (!dense_.empty() || sorted_.empty()) {
      if (tag >= dense_.size() || dense_[static_cast<std::size_t>(tag)] == kAbsent) return std::nullopt;
      return dense_[static_cast<std::size_t>(tag)];
    }
    const auto it = std::lower_bound(sorted_.begin(), sorted_.end(), std::make_pair(tag, std::uint32_t{0}));
    if (it == sorted_.end() || it->first != tag) return std::nullopt;
    return it->second;
  }

 private:
  static constexpr std::uint32_t kAbsent = std::numeric_limits<std::uint32_t>::max();
  std::vector<std::uint32_t> dense_;
  std::vector<std::pair<std::uint64_t, std::uint32_t>> sorted_;
};

class GmshReader {
 public:
  GmshReader(const fs::path& path, std::string_view text) : path_(path), c_(text) {}
  TetMesh read(const std::string& array, TetMeshReport* report);

 private:
  template <class... Args>
  [[noreturn]] void fail_at(const Args&... args) const {
    fail_line(path_, c_.line(), args...);
  }
  std::string_view next(std::string_view what);
  std::uint64_t count(std::string_view what);
  std::int64_t integer(std::string_view what);
  double real(std::string_view what);
  void expect(std::string_view end_tag);
  void read_nodes();
  void read_elements();
  void read_node_data(const std::string& array);
  void skip_section(std::string_view tag);
  void add_element(std::uint64_t tag, std::int64_t type, std::span<const std::uint64_t> nodes);

  const fs::path& path_;
  TextCursor c_;
  bool version4_ = false;
  bool have_nodes_ = false, have_elements_ = false;
  std::vector<glm::dvec3> points_;
  std::vector<std::uint64_t> tags_;
  TagMap map_;
  CellList cells_;
  std::optional<std::vector<double>> values_;
  std::vector<std::string> views_;  // $NodeData names, for "no view named ..."
};

std::string_view GmshReader::next(std::string_view what) {
  const std::string_view t = c_.token();
  if (t.empty()) fail_at("the file ends where ", what, " should be");
  return t;
}

std::uint64_t GmshReader::count(std::string_view what) {
  const std::string_view t = next(what);
  std::uint64_t n = 0;
  if (!parse_uint(t, n)) fail_at(what, " ", printable(t), " is not a count");
  return n;
}

std::int64_t GmshReader::integer(std::string_view what) {
  const std::string_view t = next(what);
  std::int64_t n = 0;
  if (!parse_int(t, n)) fail_at(what, " ", printable(t), " is not an integer");
  return n;
}

double GmshReader::real(std::string_view what) {
  const std::string_view t = next(what);
  double v = 0.0;
  if (!parse_real(t, v)) fail_at(what, " ", printable(t), " is not a number");
  if (!std::isfinite(v)) fail_at(what, " ", printable(t), " is not finite");
  return v;
}

void GmshReader::expect(std::string_view end_tag) {
  const std::string_view t = c_.token();
  if (t != end_tag) {
    fail_at("expected ", end_tag, ", got ", t.empty() ? "the end of the file" : printable(t),
            " (a count in the section does not match what follows)");
  }
}

void GmshReader::skip_section(std::string_view tag) {
  const std::string end = "$End" + std::string(tag.substr(1));
  const std::size_t line = c_.line();
  for (std::string_view t = c_.token(); t != end; t = c_.token()) {
    if (t.empty()) fail_line(path_, line, "section ", printable(tag), " has no ", printable(end));
  }
}

void GmshReader::read_nodes() {
  if (have_nodes_) fail_at("a second $Nodes section");
  std::uint64_t blocks = 1, n = 0;
  if (version4_) {
    blocks = count("the number of entity blocks");
    n = count("the number of nodes");
    count("the minimum node tag");
    count("the maximum node tag");
  } else {
    n = count("the number of nodes");
  }
  if (n > kMaxPoints) fail_at(n, " nodes are more than the ", kMaxPoints, " 32-bit indices reach");
  check_memory(n * (sizeof(glm::dvec3) + sizeof(double) + sizeof(std::uint64_t)),
               path_.string() + ": $Nodes: " + std::to_string(n) + " nodes");
  // A node takes at least 8 bytes of text ("1 0 0 0\n"): reserve no more than the file can hold.
  const auto reserve = static_cast<std::size_t>(std::min<std::uint64_t>(n, c_.remaining() / 8 + 1));
  points_.reserve(reserve);
  tags_.reserve(reserve);
  if (!version4_) {
    for (std::uint64_t i = 0; i < n; ++i) {
      tags_.push_back(count("a node tag"));
      glm::dvec3 p;
      for (int a = 0; a < 3; ++a) p[a] = real("a coordinate");
      points_.push_back(p);
    }
  } else {
    for (std::uint64_t b = 0; b < blocks; ++b) {
      const std::uint64_t dimension = count("an entity dimension");
      count("an entity tag");
      const std::uint64_t parametric = count("the parametric flag");
      const std::uint64_t in_block = count("the number of nodes in a block");
      if (dimension > 3) fail_at("entity dimension ", dimension, " is not 0 to 3");
      if (parametric > 1) fail_at("the parametric flag is ", parametric, ", not 0 or 1");
      if (in_block > n - tags_.size()) fail_at("node block ", b, " holds more nodes than the ", n, " the section declares");
      const std::size_t start = tags_.size();
      for (std::uint64_t i = 0; i < in_block; ++i) tags_.push_back(count("a node tag"));
      for (std::uint64_t i = 0; i < in_block; ++i) {
        glm::dvec3 p;
        for (int a = 0; a < 3; ++a) p[a] = real("a coordinate");
        for (std::uint64_t k = 0; k < parametric * dimension; ++k) real("a parametric coordinate");
        points_.push_back(p);
      }
      HVR_CHECK_EQ(points_.size(), start + in_block);
    }
    if (tags_.size() != n) fail_at("the node blocks hold ", tags_.size(), " nodes, the section declares ", n);
  }
  expect("$EndNodes");
  std::uint64_t duplicate = 0;
  if (!map_.build(tags_, path_.string() + ": $Nodes: node tags", duplicate)) {
    fail(path_, "$Nodes: node tag ", duplicate, " appears twice");
  }
  have_nodes_ = true;
}

void GmshReader::add_element(std::uint64_t tag, std::int64_t type, std::span<const std::uint64_t> nodes) {
  const GmshElementType info = gmsh_element_type(type);
  if (info.dimension < 3) return;  // points, lines and surfaces: boundaries and groups, not cells
  CellShape shape = CellShape::kTetrahedron;
  switch (type) {
    case 4: shape = CellShape::kTetrahedron; break;
    case 5: shape = CellShape::kHexahedron; break;
    case 6: shape = CellShape::kWedge; break;
    case 7: shape = CellShape::kPyramid; break;
    default:
      fail_at("element ", tag, " is a ", info.name, " (type ", type,
              "); only linear 3D elements are read: 4 (tetrahedron), 5 (hexahedron), 6 (prism), 7 (pyramid)");
  }
  std::array<std::uint32_t, 8> vertices{};
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    const std::optional<std::uint32_t> index = map_.find(nodes[k]);
    if (!index) fail_at("element ", tag, ": node ", nodes[k], " is not in $Nodes");
    vertices[k] = *index;
  }
  if (shape == CellShape::kWedge) {
    const std::array<std::uint32_t, 8> gmsh = vertices;
    for (std::size_t k = 0; k < 6; ++k) vertices[k] = gmsh[kGmshPrismToVtkWedge[k]];
  }
  cells_.shapes.push_back(shape);
  cells_.vertices.insert(cells_.vertices.end(), vertices.begin(), vertices.begin() + static_cast<std::ptrdiff_t>(nodes.size()));
  cells_.offsets.push_back(cells_.vertices.size());
}

void GmshReader::read_elements() {
  if (!have_nodes_) fail_at("$Elements before $Nodes");
  if (have_elements_) fail_at("a second $Elements section");
  std::uint64_t blocks = 1, n = 0;
  if (version4_) {
    blocks = count("the number of entity blocks");
    n = count("the number of elements");
    count("the minimum element tag");
    count("the maximum element tag");
  } else {
    n = count("the number of elements");
  }
  check_memory(n * (sizeof(std::uint64_t) + sizeof(CellShape) + 8 * sizeof(std::uint32_t)),
               path_.string() + ": $Elements: " + std::to_string(n) + " elements");
  const auto reserve = static_cast<std::size_t>(std::min<std::uint64_t>(n, c_.remaining() / 8 + 1));
  cells_.shapes.reserve(reserve);
  cells_.offsets.reserve(reserve + 1);
  std::array<std::uint64_t, 125> nodes{};
  std::uint64_t seen = 0;
  for (std::uint64_t b = 0; b < blocks; ++b) {
    std::uint64_t in_block = n;
    std::int64_t block_type = 0;
    if (version4_) {
      count("an entity dimension");
      count("an entity tag");
      block_type = integer("an element type");
      in_block = count("the number of elements in a block");
      if (in_block > n - seen) fail_at("element block ", b, " holds more elements than the ", n, " the section declares");
      if (gmsh_element_type(block_type).dimension < 0) fail_at("element type ", block_type, " is not a Gmsh element type");
    }
    for (std::uint64_t i = 0; i < in_block; ++i, ++seen) {
      const std::uint64_t tag = count("an element tag");
      std::int64_t type = block_type;
      if (!version4_) {
        type = integer("an element type");
        if (gmsh_element_type(type).dimension < 0) fail_at("element ", tag, ": type ", type, " is not a Gmsh element type");
        const std::uint64_t tags = count("the number of element tags");
        if (tags > c_.remaining()) fail_at("element ", tag, ": ", tags, " tags cannot fit in the file");
        for (std::uint64_t k = 0; k < tags; ++k) integer("an element tag");
      }
      const std::size_t k_nodes = gmsh_element_type(type).nodes;
      for (std::size_t k = 0; k < k_nodes; ++k) nodes[k] = count("a node tag");
      add_element(tag, type, std::span<const std::uint64_t>(nodes.data(), k_nodes));
    }
  }
  if (seen != n) fail_at("the element blocks hold ", seen, " elements, the section declares ", n);
  expect("$EndElements");
  have_elements_ = true;
}

// $NodeData: string tags (the view's name first), real tags (the time), integer tags (time step,
// components, node count[, partition]), then "tag value..." per node.
void GmshReader::read_node_data(const std::string& array) {
  if (!have_nodes_) fail_at("$NodeData before $Nodes");
  const std::uint64_t strings = count("the number of string tags");
  if (strings > c_.remaining()) fail_at(strings, " string tags cannot fit in the file");
  std::string name;
  if (!c_.end_line()) fail_at("the string tags start on the line after their count");
  for (std::uint64_t k = 0; k < strings; ++k) {
    std::string_view s = trim(c_.rest_of_line());
    if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = s.substr(1, s.size() - 2);
    if (k == 0) name = std::string(s);
  }
  const std::uint64_t reals = count("the number of real tags");
  if (reals > c_.remaining()) fail_at(reals, " real tags cannot fit in the file");
  for (std::uint64_t k = 0; k < reals; ++k) real("a real tag");
  const std::uint64_t integers = count("the number of integer tags");
  if (integers < 3) fail_at("$NodeData needs 3 integer tags (time step, components, nodes), has ", integers);
  if (integers > c_.remaining()) fail_at(integers, " integer tags cannot fit in the file");
  integer("the time step");
  const std::uint64_t components = count("the number of components");
  const std::uint64_t n = count("the number of nodes with data");
  for (std::uint64_t k = 3; k < integers; ++k) integer("an integer tag");
  if (components < 1 || components > 9) fail_at("$NodeData: ", components, " components (Gmsh writes 1, 3 or 9)");
  if (n > points_.size()) fail_at("$NodeData: ", n, " values for ", points_.size(), " nodes");
  views_.push_back(name);
  const bool wanted = !values_ && (array.empty() || array == name);
  std::vector<double> values;
  std::vector<char> set;
  if (wanted) {
    check_memory(points_.size() * (sizeof(double) + 1), path_.string() + ": $NodeData " + printable(name));
    values.assign(points_.size(), 0.0);
    set.assign(points_.size(), 0);
  }
  for (std::uint64_t i = 0; i < n; ++i) {
    const std::uint64_t tag = count("a node tag");
    const std::optional<std::uint32_t> index = map_.find(tag);
    if (!index) fail_at("$NodeData: node ", tag, " is not in $Nodes");
    const double v = real("a value");
    for (std::uint64_t k = 1; k < components; ++k) real("a value");
    if (!wanted) continue;
    if (set[*index]) fail_at("$NodeData: node ", tag, " has a second value");
    values[*index] = v;
    set[*index] = 1;
  }
  expect("$EndNodeData");
  if (!wanted) return;
  const auto missing = std::find(set.begin(), set.end(), 0);
  if (missing != set.end()) {
    fail(path_, "$NodeData ", printable(name), ": node ", tags_[static_cast<std::size_t>(missing - set.begin())],
         " has no value (", n, " of ", points_.size(), " nodes have one)");
  }
  values_ = std::move(values);
}

TetMesh GmshReader::read(const std::string& array, TetMeshReport* report) {
  const std::string_view first = c_.token();
  if (first != "$MeshFormat") fail_at("not a Gmsh file (the first line is not $MeshFormat)");
  const std::string_view version = next("the format version");
  const std::string_view file_type = next("the file type");
  next("the data size");
  if (version == "4.1") {
    version4_ = true;
  } else if (version != "2" && version != "2.0" && version != "2.1" && version != "2.2") {
    fail_at("format version ", printable(version), " is not read (2.2 and 4.1 are; Gmsh writes 4.1 by default)");
  }
  if (file_type != "0") {
    fail_at("a binary .msh file (file type ", printable(file_type),
            "); only ASCII .msh files are read (save with Mesh.Binary = 0)");
  }
  // A 4.1 file of type 0 has nothing more here; 2.x neither.
  expect("$EndMeshFormat");
  for (std::string_view tag = c_.token(); !tag.empty(); tag = c_.token()) {
    if (tag.front() != '$' || tag.starts_with("$End")) fail_at("expected a section ($Nodes, ...), got ", printable(tag));
    if (tag == "$Nodes") {
      read_nodes();
    } else if (tag == "$Elements") {
      read_elements();
    } else if (tag == "$NodeData") {
      read_node_data(array);
    } else if (tag == "$MeshFormat") {
      fail_at("a second $MeshFormat section");
    } else {
      skip_section(tag);  // $PhysicalNames, $Entities, $ElementData, ...
    }
  }
  if (!have_nodes_) fail(path_, "no $Nodes section");
  if (!have_elements_) fail(path_, "no $Elements section");
  if (!values_) {
    if (!array.empty()) {
      std::string names;
      for (const auto& v : views_) names += (names.empty() ? "" : ", ") + printable(v);
      fail(path_, "no $NodeData view named ", printable(array), " (the file has ", names.empty() ? "none" : names, ")");
    }
    fail(path_, "no $NodeData section: the mesh has no scalar");
  }
  return assemble(path_, std::move(points_), std::move(*values_), cells_, report);
}

}  // namespace

TetMesh read_gmsh(const fs::path& path, const std::string& array, TetMeshReport* report) {
  const std::string text = read_whole_file(path);
  GmshReader reader(path, text);
  return reader.read(array, report);
}

}  // namespace hvr::io::detail
