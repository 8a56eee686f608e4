# What the subcommands share, and the stress cases, as a library the tests link too.
add_library(hvr_app STATIC common.cpp sheet.cpp stress.cpp stress_cases.cpp stress_cases_1_9.cpp stress_cases_1_9_iso.cpp stress_cases_1_9_views.cpp stress_cases_10_18.cpp
            stress_cases_10_11_18.cpp stress_cases_12_13_16.cpp stress_cases_14_15.cpp bench_suite.cpp)
target_link_libraries(hvr_app PUBLIC hvr_sweep hvr_gl hvr_raycast hvr_voxellist hvr_core CLI11::CLI11
                      PRIVATE OpenMP::OpenMP_CXX)
add_executable(hvr main.cpp render.cpp compare.cpp info.cpp demo.cpp slice.cpp pack.cpp bench.cpp)
target_link_libraries(hvr PRIVATE hvr_app OpenMP::OpenMP_CXX)
set_source_files_properties(bench_suite.cpp PROPERTIES COMPILE_DEFINITIONS "HVR_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\";HVR_BUILD_TYPE=\"${CMAKE_BUILD_TYPE}\";HVR_VERSION=\"${PROJECT_VERSION}\"")
