add_executable(hvr_bench raycast_bench.cpp slice3d_bench.cpp hybrid_bench.cpp sweep_bench.cpp shearwarp_bench.cpp mip_cells_bench.cpp spherical_bench.cpp convolution_bench.cpp
               stencil_clip_bench.cpp gl_iso_bench.cpp value_sorted_mip_bench.cpp mip_elimination_bench.cpp)
target_link_libraries(hvr_bench PRIVATE hvr_sweep hvr_gl hvr_raycast hvr_voxellist hvr_core benchmark::benchmark)
# The VolPack peer (libvolpack1-dev, installed by dev.sh): shearwarp and VolPack side by side.
find_library(VOLPACK_LIBRARY volpack)
find_path(VOLPACK_INCLUDE_DIR volpack.h)
if(VOLPACK_LIBRARY AND VOLPACK_INCLUDE_DIR)
  add_executable(hvr_volpack_bench volpack_bench.cpp peers/volpack_peer.cpp)
  target_include_directories(hvr_volpack_bench SYSTEM PRIVATE ${VOLPACK_INCLUDE_DIR})
  target_link_libraries(hvr_volpack_bench PRIVATE hvr_voxellist hvr_raycast hvr_core ${VOLPACK_LIBRARY})
else()
  message(STATUS "libvolpack not found: hvr_volpack_bench is not built (./dev.sh installs libvolpack1-dev)")
endif()
# The VTK tetrahedral peer's hvr side (bench/tet_peer.sh): mesh export for VTK, timed renders, scores.
add_executable(hvr_tet_peer_tool tet_peer_tool.cpp)
target_link_libraries(hvr_tet_peer_tool PRIVATE hvr_gl hvr_raycast hvr_core)
