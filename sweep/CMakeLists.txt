# sweep/: textured sweep-planes. GL resamples (gl/), the CPU composites with the ray caster's
# optical model and field (raycast/, which gl/ already links).
add_library(hvr_sweep STATIC sweep_renderer.cpp)
target_link_libraries(hvr_sweep PUBLIC hvr_gl hvr_raycast hvr_core PRIVATE OpenMP::OpenMP_CXX)
