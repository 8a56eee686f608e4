include(GoogleTest)
function(hvr_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE hvr_raycast hvr_core GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE HVR_TEST_TMP="${CMAKE_CURRENT_BINARY_DIR}/tmp"
                                             HVR_BINARY="$<TARGET_FILE:hvr>")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
endfunction()
hvr_test(core_tests core/volume_test.cpp core/memory_budget_test.cpp core/atomic_write_test.cpp core/transfer_function_test.cpp core/camera_test.cpp
         core/metrics_test.cpp core/scene_test.cpp core/io_test.cpp core/phantoms_test.cpp core/mesh_test.cpp
         core/tet_mesh_test.cpp core/tet_io_test.cpp)
hvr_test(raycast_tests raycast/cell_intersection_test.cpp raycast/raycaster_test.cpp raycast/tet_raycast_test.cpp)
hvr_test(app_tests app/cli_test.cpp)
add_dependencies(app_tests hvr)
hvr_test(gl_tests gl/slice3d_test.cpp gl/slice2d_test.cpp gl/hybrid_test.cpp gl/resources_test.cpp
         gl/tet_iso_test.cpp gl/tet_slice_test.cpp)
target_link_libraries(gl_tests PRIVATE hvr_gl hvr_sweep)
hvr_test(voxellist_tests voxellist/shear_warp_test.cpp)
target_link_libraries(voxellist_tests PRIVATE hvr_voxellist)
hvr_test(sweep_tests sweep/sweep_test.cpp)
target_link_libraries(sweep_tests PRIVATE hvr_sweep)
add_subdirectory(fuzz)
hvr_test(property_tests property/random_scenes_test.cpp property/random_meshes_test.cpp)
target_link_libraries(property_tests PRIVATE hvr_sweep hvr_voxellist)
