#version 330 core
// Proxy slices of a spherical shell (gl/spherical_slicer.cpp), world space in, clip space out.
layout(location = 0) in vec3 a_world;
uniform mat4 u_clip_from_world;
out vec3 v_world;
void main() {
  v_world = a_world;
  gl_Position = u_clip_from_world * vec4(a_world, 1.0);
}
