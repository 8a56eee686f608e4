// Writes each fuzz target's seed corpus: small valid files of every kind and encoding the
// readers accept. Usage: hvr_fuzz_seeds DIR (makes DIR/<target>/...).
#include <array>
#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "core/io/volume_io.h"
#include "core/phantoms/phantoms.h"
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
  return 0;
}
