add_library(hvr_raycast STATIC structured_raycaster.cpp cell_intersection.cpp tet_raycaster.cpp spherical_field.cpp)
target_link_libraries(hvr_raycast PUBLIC hvr_core PRIVATE OpenMP::OpenMP_CXX)
