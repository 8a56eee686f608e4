#version 330 core
// One sweep plane in the adjusted projection (002 §2.1): world space in, the plane's own
// framebuffer out (columns: the scanline's pixels, rows: samples along the rays).
// HVR_NOPERSPECTIVE interpolates linearly in screen space: the hardware without perspective
// correction that 002 §5 warns about, kept to test that caveat.
layout(location = 0) in vec3 a_world;
uniform mat4 u_clip_from_world;
#if HVR_NOPERSPECTIVE
noperspective out vec3 v_world;
#else
out vec3 v_world;
#endif
void main() {
  v_world = a_world;
  gl_Position = u_clip_from_world * vec4(a_world, 1.0);
}
