# gl/: headless contexts, the loader, RAII objects and the GPU methods. EGL is linked; OSMesa is
# opened at run time (gl/context_osmesa.cpp), so neither its library nor its header is needed here.
find_library(HVR_EGL_LIBRARY EGL REQUIRED)
find_path(HVR_GL_INCLUDE_DIR GL/glcorearb.h REQUIRED)

set(HVR_SHADERS slice3d.vert slice3d.frag slice2d.frag fillrate.frag cull.frag sweep.vert sweep.frag spherical.vert spherical.frag
    tet_iso.vert tet_iso.frag tet_slice.vert tet_slice.frag tet_slice_ends.vert tet_slice_ends.frag
    stencil_clip.vert stencil_clip.frag
    convolution.vert convolution_plane.frag convolution_separable.frag convolution_sobel.frag convolution_laplacian.frag convolution_median.frag convolution_zero_crossings.frag
    gl_iso.vert gl_iso_slice.frag gl_iso_boundary.frag gl_iso_screen.vert gl_iso_color_matrix.frag
    gl_iso_pixel_texture.frag gl_iso_difference.frag)
set(embedded ${CMAKE_CURRENT_BINARY_DIR}/embedded_shaders.cpp)
list(TRANSFORM HVR_SHADERS PREPEND ${PROJECT_SOURCE_DIR}/shaders/ OUTPUT_VARIABLE shader_paths)
list(JOIN HVR_SHADERS ":" shader_list)  # a ";" would end the shell command
add_custom_command(
  OUTPUT ${embedded}
  COMMAND ${CMAKE_COMMAND} -DOUT=${embedded} -DDIR=${PROJECT_SOURCE_DIR}/shaders
          -DFILES=${shader_list} -P ${PROJECT_SOURCE_DIR}/shaders/embed.cmake
  DEPENDS ${shader_paths} ${PROJECT_SOURCE_DIR}/shaders/embed.cmake
  COMMENT "Embedding shaders" VERBATIM)

add_library(hvr_gl STATIC loader.cpp debug.cpp context.cpp context_egl.cpp context_osmesa.cpp
            framebuffer.cpp shaders.cpp compositing.cpp bricks.cpp slice3d_renderer.cpp slice2d_renderer.cpp
            hybrid_renderer.cpp tet_iso_renderer.cpp tet_interval_index.cpp tet_slice_renderer.cpp tet_slice_lists.cpp
            gl_iso_renderer.cpp stencil_clip.cpp spherical_slicer.cpp convolution.cpp
            ${embedded})
target_include_directories(hvr_gl SYSTEM PUBLIC ${HVR_GL_INCLUDE_DIR})
# raycast/ only for the hybrid method's ray-casting pass (DESIGN.md).
target_link_libraries(hvr_gl PUBLIC hvr_core hvr_raycast PRIVATE OpenMP::OpenMP_CXX ${HVR_EGL_LIBRARY} ${CMAKE_DL_LIBS})
