add_executable(hvr main.cpp render.cpp compare.cpp info.cpp demo.cpp common.cpp)
target_link_libraries(hvr PRIVATE hvr_sweep hvr_gl hvr_raycast hvr_voxellist hvr_core CLI11::CLI11 OpenMP::OpenMP_CXX)
