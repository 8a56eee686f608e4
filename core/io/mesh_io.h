// Triangle meshes (clipping geometry) from Wavefront OBJ and STL files, in the file's own
// coordinates (taken as world coordinates). Every error is an InputError of one line:
// "<file>:<line>: ..." for text, "<file>: ..." for binary STL and whole-file problems.
#pragma once

#include <filesystem>

#include "core/triangle_mesh.h"

namespace hvr::io {

// By extension, case-insensitive:
// .obj: "v x y z [w]" (or "v x y z r g b", the colours ignored) and "f" with 3 or more vertex
//   references "i", "i/t", "i//n" or "i/t/n", negative ones counting back from the last vertex
//   defined; polygons are fan-triangulated (v0 vi vi+1). vt, vn, vp, o, g, s, usemtl, mtllib, l,
//   p and the other display statements are ignored; free-form geometry (curv, surf, ...) is
//   refused. "#" starts a comment, a trailing "\" continues a line.
// .stl: binary when the size is exactly 84 + 50 * (the header's triangle count), even when the
//   header starts with "solid"; ASCII otherwise ("solid ... facet normal ... outer loop vertex x y z
//   (x3) endloop endfacet ... endsolid", keywords case-insensitive, several solids allowed).
//   Corners are welded into shared vertices by exact coordinate equality (-0 equals +0).
// Coordinates must be finite; the mesh is not checked for closedness (see check_closed).
TriangleMesh read_mesh(const std::filesystem::path& path);

}  // namespace hvr::io
