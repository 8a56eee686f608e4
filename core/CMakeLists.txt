add_library(hvr_core STATIC
  volume.cpp image.cpp transfer_function.cpp camera.cpp metrics.cpp scene.cpp renderer.cpp
  json_reader.cpp memory_budget.cpp triangle_mesh.cpp clip_geometry.cpp spherical_domain.cpp tet_mesh.cpp
  io/volume_io.cpp io/nifti.cpp io/nrrd.cpp io/raw.cpp io/vtk_legacy.cpp io/image_io.cpp io/mesh_io.cpp io/tet_mesh_io.cpp
  io/vtk_unstructured.cpp io/tetgen.cpp io/gmsh.cpp io/vtu.cpp image_filters.cpp
  phantoms/phantoms.cpp phantoms/tet_phantoms.cpp)
target_include_directories(hvr_core PUBLIC ${PROJECT_SOURCE_DIR})
# TetGen (libtet1.5-dev) makes the delaunay-ball mesh phantom; only core/phantoms/tet_phantoms.cpp
# includes it.
find_library(HVR_TET_LIBRARY tet REQUIRED)
find_path(HVR_TET_INCLUDE_DIR tetgen.h REQUIRED)
target_include_directories(hvr_core SYSTEM PRIVATE ${HVR_TET_INCLUDE_DIR})
# pugixml (libpugixml-dev) parses .vtu meshes; only core/io/vtu.cpp includes it.
find_package(pugixml 1.11 REQUIRED)
target_link_libraries(hvr_core
  PUBLIC glm::glm nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::OIIO hvr_niftiio ZLIB::ZLIB ${HVR_TET_LIBRARY} pugixml::pugixml)
