// Wavefront OBJ and STL (binary and ASCII) triangle meshes, parsed by hand: OBJ after the
// Wavefront "Object Files (.obj)" specification (polygonal geometry only), STL after 3D Systems'
// "StereoLithography Interface Specification" (1988). Coordinates are the file's.
#include "core/io/mesh_io.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <numeric>
#include <string>
#include <string_view>
#include <vector>

#include "core/io/readers.h"
#include "core/memory_budget.h"

namespace hvr::io {

namespace {

namespace fs = std::filesystem;
using detail::fail;
using detail::printable;

constexpr std::int64_t kMaxVertices = std::numeric_limits<int>::max();
constexpr std::size_t kMaxTriangles = std::numeric_limits<int>::max();

// Throws InputError("<path>:<line>: <args...>").
template <class... Args>
[[noreturn]] void fail_at(const fs::path& path, std::size_t line, const Args&... args) {
  std::ostringstream out;
  out << path.string() << ":" << line << ": ";
  (out << ... << args);
  throw InputError(out.str());
}


bool equals_ignoring_case(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
         });
}

bool is_space(char c) { return std::isspace(static_cast<unsigned char>(c)) != 0; }

// Appends x, checking every growth of the capacity against the memory budget first.
template <class T>
void push(std::vector<T>& v, const T& x, const fs::path& path, std::string_view what) {
  if (v.size() == v.capacity()) {
    const std::size_t capacity = std::max<std::size_t>(256, v.capacity() * 2);
    check_memory(std::uint64_t{capacity} * sizeof(T), path.string() + ": " + std::string(what));
    v.reserve(capacity);
  }
  v.push_back(x);
}

// The whole file, its size checked against the memory budget first.
std::string read_file(const fs::path& path) {
  detail::require_file(path, path, "");
  const std::uint64_t size = detail::file_size(path, path);
  check_memory(size, path.string() + ": file contents");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open: ", std::strerror(errno));
  std::string bytes(static_cast<std::size_t>(size), '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uint64_t>(in.gcount()) != size) fail(path, "the file changed while it was read");
  return bytes;
}

// A whole-token decimal number; `role` names it in errors ("coordinate").
double parse_number(const fs::path& path, std::size_t line, std::string_view token, std::string_view role,
                    bool require_finite) {
  std::string_view digits = token;
  if (digits.size() > 1 && digits.front() == '+' && digits[1] != '-' && digits[1] != '+') digits.remove_prefix(1);
  double value = 0.0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  const bool whole = end == digits.data() + digits.size();
  if (ec == std::errc::result_out_of_range && whole) {
    fail_at(path, line, role, " ", printable(token), " is outside the range of a double");
  }
  if (digits.empty() || ec != std::errc() || !whole) fail_at(path, line, role, " ", printable(token), " is not a number");
  if (require_finite && !std::isfinite(value)) fail_at(path, line, role, " ", printable(token), " is not finite");
  return value;
}

// The next whitespace-separated token of `rest`, which loses it; empty when none is left.
std::string_view next_token(std::string_view& rest) {
  std::size_t i = 0;
  while (i < rest.size() && is_space(rest[i])) ++i;
  const std::size_t start = i;
  while (i < rest.size() && !is_space(rest[i])) ++i;
  const std::string_view token = rest.substr(start, i - start);
  rest.remove_prefix(i);
  return token;
}

// "\n"-separated lines of a text, without the "\n" and a "\r" before it; numbered from 1.
class Lines {
 public:
  explicit Lines(std::string_view text) : text_(text) {}
  bool next(std::string_view& line) {
    if (position_ >= text_.size()) return false;
    const std::size_t end = std::min(text_.find('\n', position_), text_.size());
    line = text_.substr(position_, end - position_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    position_ = end + 1;
    ++number_;
    return true;
  }
  std::size_t number() const { return number_; }

 private:
  std::string_view text_;
  std::size_t position_ = 0;
  std::size_t number_ = 0;
};

// ---------------------------------------------------------------------------------------------
// OBJ

bool obj_ignored(std::string_view keyword) {
  // Texture and normal data, grouping, display and rendering attributes, points and lines.
  static constexpr std::array<std::string_view, 21> kIgnored = {
      "vt", "vn", "vp", "o", "g", "s", "mg", "usemtl", "mtllib", "usemap", "maplib", "l", "p",
      "lod", "bevel", "c_interp", "d_interp", "shadow_obj", "trace_obj", "ctech", "stech"};
  return std::find(kIgnored.begin(), kIgnored.end(), keyword) != kIgnored.end();
}

bool obj_free_form(std::string_view keyword) {
  static constexpr std::array<std::string_view, 14> kFreeForm = {
      "cstype", "deg", "bmat", "step", "curv", "curv2", "surf", "parm", "trim", "hole", "scrv", "sp",
      "end", "con"};
  return std::find(kFreeForm.begin(), kFreeForm.end(), keyword) != kFreeForm.end();
}

// The vertex of one "f" reference: i, i/t, i//n or i/t/n; i counts from 1, or back from -1 (the
// last vertex defined so far). A positive i may name a vertex defined later; `forward` keeps the
// largest such i, checked once the file has been read.
int obj_vertex_reference(const fs::path& path, std::size_t line, std::string_view reference, std::int64_t defined,
                         std::int64_t& forward, std::size_t& forward_line) {
  std::array<std::string_view, 3> parts;
  std::size_t count = 0;
  bool malformed = false;
  for (std::size_t start = 0;;) {
    const std::size_t slash = reference.find('/', start);
    if (count == parts.size()) {
      malformed = true;
      break;
    }
    parts[count++] = reference.substr(start, slash == std::string_view::npos ? std::string_view::npos : slash - start);
    if (slash == std::string_view::npos) break;
    start = slash + 1;
  }
  std::int64_t index = 0, other = 0;
  malformed = malformed || !detail::parse_int(parts[0], index) ||
              (count == 2 && (!detail::parse_int(parts[1], other) || other == 0)) ||
              (count == 3 && ((!parts[1].empty() && (!detail::parse_int(parts[1], other) || other == 0)) ||
                              !detail::parse_int(parts[2], other) || other == 0));
  if (malformed) {
    fail_at(path, line, "vertex reference ", printable(reference), " is not i, i/t, i//n or i/t/n (non-zero integers)");
  }
  if (index == 0) {
    fail_at(path, line, "vertex index 0 in ", printable(reference),
            " (indices count from 1, or back from -1 for the last vertex)");
  }
  // parse_int saturates, so errors quote the index as written.
  if (index < 0) {
    if (index < -defined) {
      fail_at(path, line, "vertex index ", parts[0], " reaches before the first vertex (", defined,
              defined == 1 ? " is" : " are", " defined so far)");
    }
    return static_cast<int>(defined + index);
  }
  if (index > kMaxVertices) fail_at(path, line, "vertex index ", parts[0], " is out of range");
  if (index > defined && index > forward) {
    forward = index;
    forward_line = line;
  }
  return static_cast<int>(index - 1);
}

// Text after a UTF-8 byte order mark, which some Windows exporters write.
std::string_view without_bom(std::string_view text) {
  if (text.starts_with("\xEF\xBB\xBF")) text.remove_prefix(3);
  return text;
}

TriangleMesh read_obj(const fs::path& path) {
  const std::string bytes = read_file(path);
  const std::string_view text = without_bom(bytes);
  TriangleMesh mesh;
  std::vector<int> face;
  std::int64_t forward = 0;  // the largest positive index beyond the vertices defined before it
  std::size_t forward_line = 0;
  Lines lines(text);
  std::string joined;
  std::string_view statement;
  while (lines.next(statement)) {
    const std::size_t line = lines.number();  // errors name a continued statement's first line
    if (statement.ends_with('\\')) {
      joined.clear();
      while (statement.ends_with('\\')) {
        joined.append(statement.substr(0, statement.size() - 1)).push_back(' ');
        if (!lines.next(statement)) statement = {};
      }
      joined.append(statement);
      statement = joined;
    }
    std::string_view rest = statement.substr(0, statement.find('#'));
    const std::string_view keyword = next_token(rest);
    if (keyword.empty()) continue;
    if (keyword == "v") {
      std::array<std::string_view, 6> values;
      std::size_t count = 0;
      for (std::string_view token = next_token(rest); !token.empty(); token = next_token(rest)) {
        if (count < values.size()) values[count] = token;
        ++count;
      }
      if (count != 3 && count != 4 && count != 6) {
        fail_at(path, line, "a vertex is \"v x y z\", optionally followed by w or by r g b; this one has ", count,
                count == 1 ? " value" : " values");
      }
      glm::dvec3 v;
      for (int a = 0; a < 3; ++a) v[a] = parse_number(path, line, values[static_cast<std::size_t>(a)], "coordinate", true);
      for (std::size_t k = 3; k < count; ++k) parse_number(path, line, values[k], count == 4 ? "weight" : "colour", true);
      if (static_cast<std::int64_t>(mesh.vertices.size()) >= kMaxVertices) {
        fail_at(path, line, "more than ", kMaxVertices, " vertices");
      }
      push(mesh.vertices, v, path, "vertices");
    } else if (keyword == "f" || keyword == "fo") {  // "fo" is the old name of "f"
      face.clear();
      const auto defined = static_cast<std::int64_t>(mesh.vertices.size());
      for (std::string_view token = next_token(rest); !token.empty(); token = next_token(rest)) {
        push(face, obj_vertex_reference(path, line, token, defined, forward, forward_line), path, "face");
      }
      if (face.size() < 3) {
        fail_at(path, line, "a face needs at least 3 vertices, this one has ", face.size());
      }
      if (mesh.triangles.size() + face.size() - 2 > kMaxTriangles) {
        fail_at(path, line, "more than ", kMaxTriangles, " triangles");
      }
      for (std::size_t k = 1; k + 1 < face.size(); ++k) {
        push(mesh.triangles, glm::ivec3(face[0], face[k], face[k + 1]), path, "triangles");
      }
    } else if (obj_free_form(keyword)) {
      fail_at(path, line, "free-form geometry (", printable(keyword), ") is not supported, only polygons (f)");
    } else if (!obj_ignored(keyword)) {
      fail_at(path, line, "unknown statement ", printable(keyword));
    }
  }
  if (forward > static_cast<std::int64_t>(mesh.vertices.size())) {
    fail_at(path, forward_line, "vertex index ", forward, " is out of range (the file defines ",
            mesh.vertices.size(), mesh.vertices.size() == 1 ? " vertex)" : " vertices)");
  }
  if (mesh.triangles.empty()) fail(path, "no triangles (the file has no \"f\" statements)");
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// STL

// One vertex per distinct position, in order of first appearance; -0 and +0 are one position.
TriangleMesh weld(const fs::path& path, std::vector<glm::dvec3>& corners) {
  if (corners.empty()) fail(path, "no triangles");
  if (corners.size() > static_cast<std::size_t>(kMaxVertices)) fail(path, "more than ", kMaxVertices / 3, " triangles");
  const std::size_t n = corners.size();
  check_memory(std::uint64_t{n} * (2 * sizeof(std::uint32_t) + sizeof(glm::dvec3)) + n / 3 * sizeof(glm::ivec3),
               path.string() + ": welding " + std::to_string(n / 3) + " triangles");
  for (glm::dvec3& c : corners) c += glm::dvec3(0.0);  // -0 + 0 is +0
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  std::sort(order.begin(), order.end(), [&](std::uint32_t i, std::uint32_t j) {
    const glm::dvec3 &a = corners[i], &b = corners[j];
    if (a.x != b.x) return a.x < b.x;
    if (a.y != b.y) return a.y < b.y;
    if (a.z != b.z) return a.z < b.z;
    return i < j;
  });
  // vertex[i]: first the first corner at corner i's position (sorted runs start with it), then,
  // in file order, the vertex index of that position.
  std::vector<std::uint32_t> vertex(n);
  for (std::size_t k = 0; k < n;) {
    std::size_t end = k;
    while (end < n && corners[order[end]] == corners[order[k]]) vertex[order[end++]] = order[k];
    k = end;
  }
  TriangleMesh mesh;
  for (std::size_t i = 0; i < n; ++i) {
    if (vertex[i] == i) {
      vertex[i] = static_cast<std::uint32_t>(mesh.vertices.size());
      mesh.vertices.push_back(corners[i]);
    } else {
      vertex[i] = vertex[vertex[i]];  // an earlier corner, already numbered
    }
  }
  mesh.triangles.resize(n / 3);
  for (std::size_t t = 0; t < n / 3; ++t) {
    mesh.triangles[t] = glm::ivec3(static_cast<int>(vertex[3 * t]), static_cast<int>(vertex[3 * t + 1]),
                                   static_cast<int>(vertex[3 * t + 2]));
  }
  return mesh;
}

std::uint32_t little_endian_u32(const std::string& bytes, std::size_t at) {
  std::uint32_t v;
  std::memcpy(&v, bytes.data() + at, 4);
  if constexpr (std::endian::native == std::endian::big) {
    v = (v >> 24) | ((v >> 8) & 0xff00u) | ((v << 8) & 0xff0000u) | (v << 24);
  }
  return v;
}

// 80 header bytes, the triangle count (uint32), then per triangle the normal and 3 vertices
// (12 float32) and a 2-byte attribute, all little-endian. The normal and attribute are ignored.
TriangleMesh read_binary_stl(const fs::path& path, const std::string& bytes, std::uint32_t count) {
  if (count == 0) fail(path, "binary STL with no triangles");
  if (std::uint64_t{count} * 3 > static_cast<std::uint64_t>(kMaxVertices)) fail(path, "more than ", kMaxVertices / 3, " triangles");
  check_memory(std::uint64_t{count} * 3 * sizeof(glm::dvec3), path.string() + ": " + std::to_string(count) + " triangles");
  std::vector<glm::dvec3> corners(std::size_t{count} * 3);
  for (std::size_t t = 0; t < count; ++t) {
    for (std::size_t k = 0; k < 3; ++k) {
      for (int a = 0; a < 3; ++a) {
        const std::size_t at = 84 + 50 * t + 12 + 12 * k + 4 * static_cast<std::size_t>(a);
        const float v = std::bit_cast<float>(little_endian_u32(bytes, at));
        if (!std::isfinite(v)) {
          fail(path, "triangle ", t + 1, " of ", count, " (byte ", at, "): vertex ", k + 1, " has the non-finite coordinate ", v);
        }
        corners[3 * t + k][a] = v;
      }
    }
  }
  return weld(path, corners);
}

// Whitespace-separated tokens with the line each is on.
class Tokens {
 public:
  explicit Tokens(std::string_view text) : text_(text) {}
  // The next token; empty at the end of the text.
  std::string_view next() {
    while (position_ < text_.size() && is_space(text_[position_])) {
      if (text_[position_] == '\n') ++line_;
      ++position_;
    }
    if (position_ == text_.size()) return {};
    token_line_ = line_;
    const std::size_t start = position_;
    while (position_ < text_.size() && !is_space(text_[position_])) ++position_;
    return text_.substr(start, position_ - start);
  }
  // Skips the rest of the line (a solid's name).
  void skip_line() {
    while (position_ < text_.size() && text_[position_] != '\n') ++position_;
  }
  // The line of the token last returned (at the end of the text, of the last one).
  std::size_t line() const { return token_line_; }

 private:
  std::string_view text_;
  std::size_t position_ = 0;
  std::size_t line_ = 1;
  std::size_t token_line_ = 1;
};

TriangleMesh read_ascii_stl(const fs::path& path, std::string_view text) {
  Tokens tokens(text);
  std::vector<glm::dvec3> corners;
  auto expect = [&](std::string_view keyword) {
    const std::string_view token = tokens.next();
    if (token.empty()) fail_at(path, tokens.line(), "the file ends where \"", keyword, "\" should follow");
    if (!equals_ignoring_case(token, keyword)) fail_at(path, tokens.line(), "expected \"", keyword, "\", got ", printable(token));
  };
  auto number = [&](std::string_view role, bool require_finite) {
    const std::string_view token = tokens.next();
    if (token.empty()) fail_at(path, tokens.line(), "the file ends where a ", role, " should follow");
    return parse_number(path, tokens.line(), token, role, require_finite);
  };
  std::string_view token = tokens.next();
  while (!token.empty()) {
    if (!equals_ignoring_case(token, "solid")) {
      fail_at(path, tokens.line(), "expected \"solid\" or the end of the file after \"endsolid\", got ", printable(token));
    }
    tokens.skip_line();  // the name
    for (;;) {
      token = tokens.next();
      if (token.empty()) fail_at(path, tokens.line(), "the file ends inside a solid (no \"endsolid\")");
      if (equals_ignoring_case(token, "endsolid")) {
        tokens.skip_line();
        break;
      }
      if (!equals_ignoring_case(token, "facet")) {
        fail_at(path, tokens.line(), "expected \"facet\" or \"endsolid\", got ", printable(token));
      }
      expect("normal");
      for (int a = 0; a < 3; ++a) number("normal component", false);  // ignored, as in binary STL
      expect("outer");
      expect("loop");
      for (int k = 0; k < 3; ++k) {
        expect("vertex");
        glm::dvec3 v;
        for (int a = 0; a < 3; ++a) v[a] = number("vertex coordinate", true);
        push(corners, v, path, "vertices");
      }
      token = tokens.next();
      if (equals_ignoring_case(token, "vertex")) {
        fail_at(path, tokens.line(), "a facet has exactly 3 vertices, this one has more");
      }
      if (!equals_ignoring_case(token, "endloop")) {
        fail_at(path, tokens.line(), token.empty() ? "the file ends where \"endloop\" should follow"
                                                   : "expected \"endloop\", got " + printable(token));
      }
      expect("endfacet");
    }
    token = tokens.next();
  }
  return weld(path, corners);
}

bool is_text_byte(char c) {
  const auto u = static_cast<unsigned char>(c);
  return (u >= 0x20 && u != 0x7f) || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f';
}

TriangleMesh read_stl(const fs::path& path) {
  const std::string bytes = read_file(path);
  // The first token is "solid": an ASCII file, or a binary one whose free-form header says so.
  const std::string_view text_part = without_bom(bytes);
  const std::size_t start = std::min(text_part.find_first_not_of(" \t\r\n\v\f"), text_part.size());
  const std::string_view head = text_part.substr(start, 6);
  const bool says_solid = equals_ignoring_case(head.substr(0, 5), "solid") && (head.size() == 5 || is_space(head[5]));
  const bool text = says_solid && std::all_of(bytes.begin(), bytes.end(), is_text_byte);
  if (bytes.size() >= 84) {
    const std::uint32_t count = little_endian_u32(bytes, 80);
    const std::uint64_t expected = 84 + 50 * std::uint64_t{count};
    if (expected == bytes.size()) return read_binary_stl(path, bytes, count);
    if (!text) {
      fail(path, says_solid ? "starts with \"solid\" but holds bytes that are not text, and as binary STL"
                            : "is not ASCII STL (it does not start with \"solid\"), and as binary STL",
           " its header says ", count, " triangles = ", expected, " bytes, the file holds ", bytes.size());
    }
  } else if (!text) {
    fail(path, "is not STL: ", bytes.size(), " bytes are fewer than a binary STL header (84), and ",
         says_solid ? "it holds bytes that are not text" : "it does not start with \"solid\"");
  }
  return read_ascii_stl(path, text_part);
}

}  // namespace

TriangleMesh read_mesh(const fs::path& path) {
  const std::string extension = detail::to_lower(path.extension().string());
  if (extension == ".obj") return read_obj(path);
  if (extension == ".stl") return read_stl(path);
  fail(path, extension.empty() ? std::string("no file extension") : "unknown mesh file extension " + printable(extension),
       " (.obj and .stl are read)");
}

}  // namespace hvr::io
