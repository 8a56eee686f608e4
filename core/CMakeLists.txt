add_library(hvr_core STATIC
  volume.cpp image.cpp transfer_function.cpp camera.cpp metrics.cpp scene.cpp renderer.cpp
  json_reader.cpp memory_budget.cpp triangle_mesh.cpp
  io/volume_io.cpp io/nifti.cpp io/nrrd.cpp io/raw.cpp io/vtk_legacy.cpp io/image_io.cpp io/mesh_io.cpp
  phantoms/phantoms.cpp)
target_include_directories(hvr_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(hvr_core
  PUBLIC glm::glm nlohmann_json::nlohmann_json
  PRIVATE PkgConfig::OIIO hvr_niftiio ZLIB::ZLIB)
