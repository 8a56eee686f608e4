add_executable(hvr_bench raycast_bench.cpp)
target_link_libraries(hvr_bench PRIVATE hvr_raycast hvr_core benchmark::benchmark)
