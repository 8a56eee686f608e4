// hvr info: what a volume file holds, and what this build offers (methods, phantoms).
#include <cstdio>
#include <iostream>

#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/io/tet_mesh_io.h"
#include "core/io/volume_io.h"
#include "core/phantoms/phantoms.h"
#include "core/phantoms/tet_phantoms.h"
#include "gl/context.h"

namespace hvr::app {

namespace {
// Cells, points, what cleaning did, the scalar range and the extent of a mesh file.
void describe_mesh(const std::string& file) {
  TetMeshReport report;
  const TetMesh mesh = io::read_tet_mesh(file, &report);
  const ValueRange r = value_range(mesh);
  glm::dvec3 lo, hi;
  bounds(mesh, lo, hi);
  std::printf("file:       %s\n", file.c_str());
  std::printf("cells:      %zu tetrahedra (%zu after splitting the file's cells)\n", mesh.tets.size(), report.cells_read);
  std::printf("points:     %zu (%zu used by no cell)\n", mesh.points.size(), report.unused_points);
  std::printf("degenerate: %zu cells of zero or near-zero volume removed\n", report.degenerate_removed);
  std::printf("inverted:   %zu cells reoriented\n", report.inverted_reoriented);
  std::printf("range:      %.9g .. %.9g (vertex scalars)\n", r.min, r.max);
  std::printf("bounds:     %g %g %g .. %g %g %g\n", lo.x, lo.y, lo.z, hi.x, hi.y, hi.z);
  std::printf("memory:     %zu bytes\n", mesh.memory_bytes());
}
}  // namespace

void add_info_command(CLI::App& app) {
  struct Args {
    std::string file;
    bool gl = false;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("info", "Describe a volume or mesh file (or, with no file, the methods and phantoms)");
  cmd->add_option("file", args->file,
                  "Volume file: .nii, .nii.gz, .nrrd, .nhdr, .raw (+ .json sidecar), .vtk; or mesh file: "
                  ".vtk (UNSTRUCTURED_GRID), .node/.ele (TetGen), .msh (Gmsh), .vtu");
  cmd->add_flag("--gl", args->gl, "Describe each OpenGL backend this machine offers");
  cmd->callback([args] {
    if (args->gl) {
      for (const auto& line : gl::describe_backends()) std::cout << line << "\n";
      return;
    }
    if (args->file.empty()) {
      std::cout << "methods:";
      for (const auto& m : registered_methods()) std::cout << " " << m;
      std::cout << "\nphantoms:";
      for (const auto& p : phantoms::phantom_names()) std::cout << " " << p;
      std::cout << "\nspherical phantoms:";
      for (const auto& p : phantoms::spherical_phantom_names()) std::cout << " " << p;
      std::cout << "\nmesh phantoms:";
      for (const auto& p : phantoms::tet_phantom_names()) std::cout << " " << p;
      std::cout << "\n";
      return;
    }
    if (io::is_tet_mesh_file(args->file)) {
      describe_mesh(args->file);
      return;
    }
    const Volume v = io::read_volume(args->file);
    const auto& r = v.range();
    std::printf("file:       %s\n", args->file.c_str());
    std::printf("dimensions: %d x %d x %d (%zu voxels)\n", v.dims().x, v.dims().y, v.dims().z, v.voxel_count());
    std::printf("type:       %s (%zu bytes in memory)\n", std::string(to_string(v.type())).c_str(), v.size_bytes());
    std::printf("spacing:    %g %g %g\n", v.spacing().x, v.spacing().y, v.spacing().z);
    std::printf("origin:     %g %g %g\n", v.origin().x, v.origin().y, v.origin().z);
    std::printf("extent:     %g x %g x %g (world units, voxel centre to voxel centre)\n",
                v.world_max().x - v.world_min().x, v.world_max().y - v.world_min().y, v.world_max().z - v.world_min().z);
    std::printf("range:      %.9g .. %.9g (finite values)\n", r.min, r.max);
    std::printf("non-finite: %zu NaN, %zu +Inf, %zu -Inf", r.nan_count, r.pos_inf_count, r.neg_inf_count);
    if (r.nan_count + r.pos_inf_count + r.neg_inf_count > 0)
      std::printf(" (rendered as: NaN and -Inf -> the window's low end s = 0, +Inf -> its high end s = 1)");
    std::printf("\n");
    if (glm::any(glm::lessThan(v.dims(), glm::ivec3(2))))
      std::printf("note:       an extent of 1 spans no cells; every method renders only the background\n");
  });
}

}  // namespace hvr::app
