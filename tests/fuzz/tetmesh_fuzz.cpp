// Fuzz target for the unstructured-grid readers (core/io/tet_mesh_io.h). The first byte picks the
// format, modulo 4 (the seeds use '0' to '3'): 0 legacy .vtk, 1 TetGen (the .node text, a line
// "--", then the .ele text), 2 Gmsh .msh, 3 VTK XML .vtu; the rest is the file. A mesh that reads
// must be clean (indices in range, finite, positively oriented), and must come back exactly
// through write_tet_mesh_vtk and read_tet_mesh.
#include <cmath>
#include <string_view>

#include "core/io/tet_mesh_io.h"
#include "core/tet_mesh.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

void check_clean(const hvr::TetMesh& mesh) {
  HVR_CHECK_EQ(mesh.points.size(), mesh.values.size());
  HVR_CHECK(!mesh.tets.empty());
  for (std::size_t i = 0; i < mesh.points.size(); ++i) {
    HVR_CHECK(std::isfinite(mesh.points[i].x) && std::isfinite(mesh.points[i].y) && std::isfinite(mesh.points[i].z));
    HVR_CHECK(std::isfinite(mesh.values[i]));
  }
  for (std::size_t c = 0; c < mesh.tets.size(); ++c) {
    for (const std::uint32_t v : mesh.tets[c]) HVR_CHECK(v < mesh.points.size());
    HVR_CHECK(hvr::signed_volume(mesh, c) > 0.0);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  hvr::fuzz::limit_memory();
  if (size == 0) return 0;
  const int format = data[0] % 4;
  const std::string_view all(reinterpret_cast<const char*>(data) + 1, size - 1);
  auto write = [](const char* name, std::string_view bytes) {
    return hvr::fuzz::write(name, reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  };
  std::filesystem::path path;
  switch (format) {
    case 0: path = write("input.vtk", all); break;
    case 1: {
      const std::size_t cut = all.find("\n--\n");
      path = write("input.node", all.substr(0, cut));
      write("input.ele", cut == std::string_view::npos ? std::string_view() : all.substr(cut + 4));
      break;
    }
    case 2: path = write("input.msh", all); break;
    default: path = write("input.vtu", all); break;
  }
  return hvr::fuzz::expect_input_errors_only([&] {
    hvr::TetMeshReport report;
    const hvr::TetMesh mesh = hvr::io::read_tet_mesh(path, &report);
    check_clean(mesh);
    HVR_CHECK_EQ(report.cells_read, mesh.tets.size() + report.degenerate_removed);
    const auto back_path = hvr::fuzz::scratch() / "back.vtk";
    hvr::io::write_tet_mesh_vtk(mesh, back_path);
    const hvr::TetMesh back = hvr::io::read_tet_mesh(back_path);
    HVR_CHECK(back.points == mesh.points);
    HVR_CHECK(back.values == mesh.values);
    HVR_CHECK(back.tets == mesh.tets);
  });
}
