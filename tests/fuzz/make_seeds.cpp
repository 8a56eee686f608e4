// Writes each fuzz target's seed corpus: small valid files of every kind and encoding the
// readers accept. Usage: hvr_fuzz_seeds DIR (makes DIR/<target>/...).
#include <algorithm>
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <utility>
#include <vector>

#include <zlib.h>

#include "core/io/tet_mesh_io.h"
#include "core/io/volume_io.h"
#include "core/phantoms/phantoms.h"
#include "core/phantoms/tet_phantoms.h"
#include "core/scene.h"

namespace fs = std::filesystem;

namespace {

void put(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}


// A NIfTI-1 single file (.nii): 348-byte header, 4 extension bytes, then the voxels.
std::string nifti(int datatype, int bitpix, const std::vector<std::uint8_t>& voxels, int n) {
  std::string h(352, '\0');
  auto i32 = [&](std::size_t at, std::int32_t v) { std::memcpy(&h[at], &v, 4); };
  auto i16 = [&](std::size_t at, std::int16_t v) { std::memcpy(&h[at], &v, 2); };
  auto f32 = [&](std::size_t at, float v) { std::memcpy(&h[at], &v, 4); };
  i32(0, 348);
  const std::int16_t dim[8] = {3, static_cast<std::int16_t>(n), static_cast<std::int16_t>(n), static_cast<std::int16_t>(n), 1, 1, 1, 1};
  for (int k = 0; k < 8; ++k) i16(40 + 2 * k, dim[k]);
  i16(70, static_cast<std::int16_t>(datatype));
  i16(72, static_cast<std::int16_t>(bitpix));
  for (int k = 0; k < 8; ++k) f32(76 + 4 * k, 1.0f);
  f32(108, 352.0f);  // vox_offset
  f32(112, 1.0f);    // scl_slope
  std::memcpy(&h[344], "n+1\0", 4);
  return h + std::string(voxels.begin(), voxels.end());
}

// The unit cube as 6 quads (outward, counter-clockwise) over 8 corners.
const float kCube[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
const int kCubeQuads[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4}, {2, 3, 7, 6}, {1, 2, 6, 5}, {0, 4, 7, 3}};

// Binary STL of the cube's 12 triangles (little-endian, as the format says).
std::string cube_binary_stl(std::string header) {
  header.resize(80, ' ');
  std::string out = header;
  auto u32 = [&](std::uint32_t v) {
    for (int b = 0; b < 4; ++b) out.push_back(static_cast<char>((v >> (8 * b)) & 0xffu));
  };
  auto f32 = [&](float v) { u32(std::bit_cast<std::uint32_t>(v)); };
  u32(12);
  for (const auto& q : kCubeQuads) {
    for (const std::array<int, 3> tri : {std::array<int, 3>{q[0], q[1], q[2]}, std::array<int, 3>{q[0], q[2], q[3]}}) {
      for (int a = 0; a < 3; ++a) f32(0.0f);  // normal
      for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a) f32(kCube[tri[static_cast<std::size_t>(k)]][a]);
      out.append(2, '\0');
    }
  }
  return out;
}

std::string cube_ascii_stl() {
  std::string out = "solid cube\n";
  for (const auto& q : kCubeQuads) {
    for (const std::array<int, 3> tri : {std::array<int, 3>{q[0], q[1], q[2]}, std::array<int, 3>{q[0], q[2], q[3]}}) {
      out += " facet normal 0 0 0\n  outer loop\n";
      for (int k : tri) {
        out += "   vertex " + std::to_string(static_cast<int>(kCube[k][0])) + " " +
               std::to_string(static_cast<int>(kCube[k][1])) + " " + std::to_string(static_cast<int>(kCube[k][2])) + "\n";
      }
      out += "  endloop\n endfacet\n";
    }
  }
  return out + "endsolid cube\n";
}

// ---------------------------------------------------------------------------------------------
// Unstructured grids (tetmesh_fuzz: the first byte picks the format, '0' .vtk to '3' .vtu)

// A hexahedron, a wedge and a pyramid in VTK order; values x + 2y + 3z.
const double kMixed[19][3] = {{0, 0, 0}, {2, 0, 0}, {2, 3, 0}, {0, 3, 0}, {0, 0, 4}, {2, 0, 4}, {2, 3, 4},
                              {0, 3, 4}, {3, 0, 0}, {3, 1, 0}, {4, 0, 0}, {3, 0, 2}, {3, 1, 2}, {4, 0, 2},
                              {5, 0, 0}, {7, 0, 0}, {7, 2, 0}, {5, 2, 0}, {6, 1, 3}};

std::string number(double v) {
  std::string s = std::to_string(v);
  while (s.size() > 1 && s.back() == '0') s.pop_back();
  if (s.back() == '.') s.pop_back();
  return s;
}

std::string mixed_points(const char* separator) {
  std::string s;
  for (const auto& p : kMixed) s += number(p[0]) + " " + number(p[1]) + " " + number(p[2]) + separator;
  return s;
}

std::string mixed_values(const char* separator) {
  std::string s;
  for (const auto& p : kMixed) s += number(p[0] + 2 * p[1] + 3 * p[2]) + separator;
  return s;
}

std::string base64(const std::string& bytes) {
  static constexpr char kDigits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 3) {
    const std::size_t n = std::min<std::size_t>(3, bytes.size() - i);
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 3; ++k) v = v << 8 | (k < n ? static_cast<unsigned char>(bytes[i + k]) : 0u);
    for (std::size_t k = 0; k < 4; ++k) out.push_back(k <= n ? kDigits[(v >> (18 - 6 * k)) & 63] : '=');
  }
  return out;
}

template <class T>
std::string little_endian(const std::vector<T>& values) {
  std::string out(values.size() * sizeof(T), '\0');
  if (!values.empty()) std::memcpy(out.data(), values.data(), out.size());  // x86-64 and arm64: little-endian
  return out;
}

// One zlib-compressed DataArray body: the UInt32 header (blocks of 64 bytes) and the blocks.
std::pair<std::string, std::string> zlib_blocks(const std::string& data) {
  constexpr std::size_t kBlock = 64;
  std::vector<std::uint32_t> header = {static_cast<std::uint32_t>((data.size() + kBlock - 1) / kBlock), kBlock,
                                       static_cast<std::uint32_t>(data.size() % kBlock)};
  std::string blocks;
  for (std::size_t at = 0; at < data.size(); at += kBlock) {
    const std::size_t n = std::min(kBlock, data.size() - at);
    uLongf size = compressBound(static_cast<uLong>(n));
    std::string block(size, '\0');
    compress2(reinterpret_cast<Bytef*>(block.data()), &size, reinterpret_cast<const Bytef*>(data.data() + at),
              static_cast<uLong>(n), 9);
    header.push_back(static_cast<std::uint32_t>(size));
    blocks += block.substr(0, size);
  }
  return {little_endian(header), blocks};
}

// The mixed cells as .vtu: "ascii", "binary" (base64, zlib) or "appended" (raw, uncompressed).
std::string mixed_vtu(const std::string& format) {
  std::vector<double> xyz, f;
  for (const auto& p : kMixed) {
    xyz.insert(xyz.end(), {p[0], p[1], p[2]});
    f.push_back(p[0] + 2 * p[1] + 3 * p[2]);
  }
  std::vector<std::int64_t> connectivity(19);
  for (std::size_t i = 0; i < 19; ++i) connectivity[i] = static_cast<std::int64_t>(i);
  const std::vector<std::int64_t> offsets = {8, 14, 19};
  const std::vector<std::uint8_t> types = {12, 13, 14};
  std::string appended;
  auto array = [&](const std::string& type, const std::string& name, int components, const std::string& ascii,
                   const std::string& bytes) {
    std::string head = "<DataArray type=\"" + type + "\" Name=\"" + name + "\" NumberOfComponents=\"" +
                       std::to_string(components) + "\" format=\"" + format + "\"";
    if (format == "ascii") return head + ">" + ascii + "</DataArray>\n";
    if (format == "binary") {
      const auto [header, blocks] = zlib_blocks(bytes);
      return head + ">" + base64(header) + base64(blocks) + "</DataArray>\n";
    }
    head += " offset=\"" + std::to_string(appended.size()) + "\"/>\n";
    appended += little_endian(std::vector<std::uint32_t>{static_cast<std::uint32_t>(bytes.size())}) + bytes;
    return head;
  };
  std::string piece = "<Piece NumberOfPoints=\"19\" NumberOfCells=\"3\">\n<PointData Scalars=\"f\">\n" +
                      array("Float64", "f", 1, mixed_values(" "), little_endian(f)) + "</PointData>\n<Points>\n" +
                      array("Float64", "Points", 3, mixed_points(" "), little_endian(xyz)) + "</Points>\n<Cells>\n" +
                      array("Int64", "connectivity", 1, "0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18",
                            little_endian(connectivity)) +
                      array("Int64", "offsets", 1, "8 14 19", little_endian(offsets)) +
                      array("UInt8", "types", 1, "12 13 14", little_endian(types)) + "</Cells>\n</Piece>\n";
  std::string file = "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" "
                     "byte_order=\"LittleEndian\" header_type=\"UInt32\"" +
                     std::string(format == "binary" ? " compressor=\"vtkZLibDataCompressor\"" : "") +
                     ">\n<UnstructuredGrid>\n" + piece + "</UnstructuredGrid>\n";
  if (format == "appended") file += "<AppendedData encoding=\"raw\">\n_" + appended + "\n</AppendedData>\n";
  return file + "</VTKFile>\n";
}

void tet_mesh_seeds(const fs::path& dir) {
  std::string vectors;
  for (int i = 0; i < 19; ++i) vectors += "1 0 0\n";
  put(dir / "vtk-ascii-mixed", "0# vtk DataFile Version 3.0\nmixed\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                               "FIELD FieldData 1\nTIME 1 1 double\n0.5\nPOINTS 19 float\n" + mixed_points("\n") +
                               "METADATA\nINFORMATION 0\n\nCELLS 3 22\n8 0 1 2 3 4 5 6 7\n6 8 9 10 11 12 13\n"
                               "5 14 15 16 17 18\nCELL_TYPES 3\n12\n13\n14\nCELL_DATA 3\nSCALARS id int 1\n"
                               "LOOKUP_TABLE default\n0 1 2\nPOINT_DATA 19\nVECTORS v float\n" + vectors +
                               "SCALARS f float 1\nLOOKUP_TABLE default\n" + mixed_values(" ") + "\n");
  put(dir / "vtk-ascii-offsets", "0# vtk DataFile Version 5.1\nvtk output\nASCII\nDATASET UNSTRUCTURED_GRID\n"
                                 "POINTS 19 double\n" + mixed_points("\n") +
                                 "CELLS 4 19\nOFFSETS vtktypeint64\n0 8 14 19\nCONNECTIVITY vtktypeint64\n"
                                 "0 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18\nCELL_TYPES 3\n12 13 14\n\n"
                                 "POINT_DATA 19\nSCALARS f double\nLOOKUP_TABLE default\n" + mixed_values(" ") + "\n");
  // Binary legacy VTK, as the writer makes it.
  hvr::phantoms::TetPhantomParams params;
  params.size = 2;
  params.field = "linear";
  const hvr::TetMesh cube = hvr::phantoms::make_tet_phantom("structured", params).mesh;
  const fs::path written = dir / "written.vtk.tmp";
  hvr::io::write_tet_mesh_vtk(cube, written);
  std::ifstream in(written, std::ios::binary);
  const std::string binary((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  fs::remove(written);
  put(dir / "vtk-binary-written", "0" + binary);
  // TetGen, numbered from 1, with an attribute, boundary markers and comments.
  put(dir / "tetgen", "1# two tetrahedra\n5 3 1 1\n1 0 0 0 0.5 0\n2 1 0 0 1 1\n3 0 1 0 2 1\n4 0 0 1 3 1\n"
                      "5 1 1 1 6 0 # last\n\n--\n2 4 1\n1 1 2 3 4 7\n2 2 3 4 5 7\n");
  // Gmsh 2.2 and 4.1, sparse tags, a skipped triangle, a prism in Gmsh's own order.
  std::string nodes22 = "$Nodes\n19\n", data = "$NodeData\n1\n\"f\"\n1\n0\n3\n0\n1\n19\n";
  for (int i = 0; i < 19; ++i) {
    const std::string tag = std::to_string(10 * i + 3);
    nodes22 += tag + " " + number(kMixed[i][0]) + " " + number(kMixed[i][1]) + " " + number(kMixed[i][2]) + "\n";
    data += tag + " " + number(kMixed[i][0] + 2 * kMixed[i][1] + 3 * kMixed[i][2]) + "\n";
  }
  data += "$EndNodeData\n";
  put(dir / "gmsh22", "2$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"v\"\n$EndPhysicalNames\n" +
                      nodes22 + "$EndNodes\n$Elements\n4\n1 2 2 0 1 3 13 23\n2 5 2 1 1 3 13 23 33 43 53 63 73\n"
                      "3 6 2 1 1 83 103 93 113 133 123\n4 7 2 1 1 143 153 163 173 183\n$EndElements\n" + data);
  std::string nodes41 = "$Nodes\n1 19 3 183\n3 1 0 19\n";
  for (int i = 0; i < 19; ++i) nodes41 += std::to_string(10 * i + 3) + "\n";
  nodes41 += mixed_points("\n");
  put(dir / "gmsh41", "2$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Entities\n0 0 0 1\n1 0 0 0 7 4 4 0 0\n$EndEntities\n" +
                      nodes41 + "$EndNodes\n$Elements\n3 3 1 3\n3 1 5 1\n1 3 13 23 33 43 53 63 73\n3 1 6 1\n"
                      "2 83 103 93 113 133 123\n3 1 7 1\n3 143 153 163 173 183\n$EndElements\n" + data);
  put(dir / "vtu-ascii", "3" + mixed_vtu("ascii"));
  put(dir / "vtu-binary-zlib", "3" + mixed_vtu("binary"));
  put(dir / "vtu-appended-raw", "3" + mixed_vtu("appended"));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const fs::path dir = argv[1];
  const hvr::phantoms::Phantom ml = hvr::phantoms::make_phantom("marschner-lobb", 5, "seed");
  // NRRD: gzip attached (the writer's), raw attached, detached header with its data file.
  fs::create_directories(dir / "nrrd");
  hvr::io::write_volume(ml.volume, dir / "nrrd" / "gzip.nrrd");
  std::string raw_data(27, '\x40');
  put(dir / "nrrd" / "raw.nrrd",
      "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 3 3\nspacings: 1 1 2\nencoding: raw\n\n" + raw_data);
  put(dir / "nrrd" / "short.nrrd",
      "NRRD0005\ntype: short\ndimension: 3\nsizes: 2 2 2\nendian: big\nencoding: raw\n\n" + std::string(16, '\x01'));
  // Raw + sidecar, joined by a "--" line (raw_fuzz's format).
  put(dir / "raw" / "uint8", "{\"dims\": [3, 3, 3], \"type\": \"uint8\"}\n--\n" + raw_data);
  put(dir / "raw" / "float", "{\"dims\": [2, 2, 2], \"type\": \"float32\", \"spacing\": [1, 1, 0.5], \"endian\": \"big\"}\n--\n" +
                                 std::string(32, '\x3f'));
  // VTK legacy structured points, ASCII and binary.
  put(dir / "vtk" / "ascii.vtk",
      "# vtk DataFile Version 3.0\nseed\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 2 2 2\nORIGIN 0 0 0\n"
      "SPACING 1 1 1\nPOINT_DATA 8\nSCALARS v float 1\nLOOKUP_TABLE default\n0 1 2 3 4 5 6 7\n");
  put(dir / "vtk" / "binary.vtk",
      "# vtk DataFile Version 3.0\nseed\nBINARY\nDATASET STRUCTURED_POINTS\nDIMENSIONS 3 3 3\nORIGIN 0 0 0\n"
      "SPACING 1 1 1\nPOINT_DATA 27\nSCALARS v unsigned_char 1\nLOOKUP_TABLE default\n" + raw_data + "\n");
  // NIfTI-1: uint8 and int16.
  put(dir / "nifti" / "uint8.nii", nifti(2, 8, std::vector<std::uint8_t>(27, 7), 3));
  put(dir / "nifti" / "int16.nii", nifti(4, 16, std::vector<std::uint8_t>(16, 1), 2));
  // Scenes: the built-in one, and one with overrides.
  put(dir / "scene" / "default.json", hvr::default_scene_json(6).dump(2));
  put(dir / "scene" / "overrides.json",
      hvr::default_scene_json(6).dump() + "\n#set\ncamera.azimuth=45\nmode=\"iso\"\nshading.model=\"phong\"\n");
  // Meshes (mesh_fuzz picks .stl by the first byte): the cube as an OBJ with quads in every
  // reference form, as binary STL (one header starting with "solid"), as ASCII STL.
  put(dir / "mesh" / "cube.obj",
      "# cube\nmtllib cube.mtl\no cube\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1 1\n"
      "vt 0 0\nvn 0 0 1\ng sides\ns off\nusemtl grey\n"
      "f 1 4 3 2\nf 5/1 6/1 7/1 8/1\nf 1//1 2//1 6//1 5//1\nf 3/1/1 4/1/1 8/1/1 7/1/1\nf -7 -6 -2 -3\nf -8/1/1 -4/1/1 -1/1/1 -5/1/1\n");
  put(dir / "mesh" / "solid-header-binary.stl", cube_binary_stl("solid cube, but binary"));
  put(dir / "mesh" / "binary.stl", cube_binary_stl(std::string(80, '\0')));
  put(dir / "mesh" / "ascii.stl", cube_ascii_stl());
  tet_mesh_seeds(dir / "tetmesh");
  return 0;
}
