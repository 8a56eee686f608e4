// Unstructured-grid files read into a TetMesh (core/tet_mesh.h). Every reader throws InputError
// with one line naming the file and the line, cell or key that is wrong.
#pragma once

#include <filesystem>
#include <string>

#include "core/tet_mesh.h"

namespace hvr::io {

// True when the extension names a mesh format read_tet_mesh accepts (.vtk files can hold either a
// volume or a mesh: true for .vtk whose header says DATASET UNSTRUCTURED_GRID).
bool is_tet_mesh_file(const std::filesystem::path& path);

// By extension:
//  .vtk  legacy DATASET UNSTRUCTURED_GRID, ASCII or BINARY; cell types 10 (tetra), 12 (hexahedron),
//        13 (wedge), 14 (pyramid); the scalar is the first POINT_DATA SCALARS array (or the one
//        named by `array`, when not empty)
//  .node with its .ele beside it (TetGen), or .ele with its .node; the scalar is the first
//        point attribute
//  .msh  Gmsh, format 2.2 and 4.1 ASCII; element types 4 (tet), 5 (hex), 6 (prism), 7 (pyramid);
//        the scalar is the first $NodeData view
//  .vtu  VTK XML UnstructuredGrid (pugixml): ascii, binary and appended arrays, zlib or none
// Cells are split into tetrahedra (append_cell) and the mesh cleaned (clean()); `report` receives
// what cleaning found. The memory budget is checked before every allocation sized by the file.
TetMesh read_tet_mesh(const std::filesystem::path& path, TetMeshReport* report = nullptr,
                      const std::string& array = "");

// Writes a legacy VTK UNSTRUCTURED_GRID (BINARY) file through a temporary name and a rename.
void write_tet_mesh_vtk(const TetMesh& mesh, const std::filesystem::path& path);

}  // namespace hvr::io
