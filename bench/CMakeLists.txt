add_executable(hvr_bench raycast_bench.cpp slice3d_bench.cpp hybrid_bench.cpp sweep_bench.cpp)
target_link_libraries(hvr_bench PRIVATE hvr_sweep hvr_gl hvr_raycast hvr_core benchmark::benchmark)
