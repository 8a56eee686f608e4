include(GoogleTest)
function(hvr_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE hvr_raycast hvr_core GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE HVR_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
                                             HVR_BINARY="$<TARGET_FILE:hvr>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()
hvr_test(core_tests core/volume_test.cpp core/transfer_function_test.cpp core/camera_test.cpp
         core/metrics_test.cpp core/scene_test.cpp core/io_test.cpp core/phantoms_test.cpp)
hvr_test(raycast_tests raycast/cell_intersection_test.cpp raycast/raycaster_test.cpp)
hvr_test(app_tests app/cli_test.cpp)
add_dependencies(app_tests hvr)
