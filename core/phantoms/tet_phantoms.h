// Built-in tetrahedral phantoms on the domain [-1, 1]^3, with the continuous function their
// vertices sample where one exists (the ground truth for tet-raycast).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/phantoms/phantoms.h"
#include "core/tet_mesh.h"

namespace hvr::phantoms {

struct TetPhantom {
  TetMesh mesh;
  std::shared_ptr<const AnalyticField> field;  // what the vertices sample; null when none
  ValueWindow window;                          // the nominal range
};

// Parameters a scene's "mesh": {"phantom": NAME, ...} may give; each phantom reads those it uses.
struct TetPhantomParams {
  int size = 9;              // grid points per axis (structured and irregular phantoms), 2..257
  int split = 6;             // structured: 5 or 6 tetrahedra per cube
  int points = 2000;         // delaunay-ball: random points in the ball
  std::uint64_t seed = 1;    // delaunay-ball
  std::string field = "marschner-lobb";  // structured, delaunay-ball: a phantom name with a field
                                         // (phantom_names()) or "linear" (x + 2y + 3z, range [-6, 6])
};

// Names accepted by make_tet_phantom, in the order `hvr info` lists them:
//  "structured"   a size^3 grid of points on [-1, 1]^3, each cube split into `split` tetrahedra
//                 (5: alternating orientation so faces conform; 6: around the main diagonal),
//                 values = `field` at the points
//  "delaunay-ball" TetGen's Delaunay tetrahedralisation of `points` seeded random points in the
//                 unit ball plus its surface, values = `field`
//  "irregular"    the paper's irregular-topology test: (size-1)^3 cells each split into 12
//                 tetrahedra sharing the cell centre (two per face), value 1 at the centres and 0
//                 at the grid points; no field
const std::vector<std::string_view>& tet_phantom_names();

// Throws InputError naming `what` for an unknown name or a parameter out of range.
TetPhantom make_tet_phantom(std::string_view name, const TetPhantomParams& params,
                            std::string_view what = "mesh.phantom");

}  // namespace hvr::phantoms
