# voxellist/: RenderList extraction and the shear/warp renderer (000, 001). Depends on core only.
add_library(hvr_voxellist STATIC gradient_codes.cpp extract.cpp shear_warp.cpp mip_elimination.cpp value_sorted_mip.cpp
            mip_cells.cpp codec.cpp codec_streams.cpp)
target_link_libraries(hvr_voxellist PUBLIC hvr_core PRIVATE OpenMP::OpenMP_CXX ZLIB::ZLIB)
