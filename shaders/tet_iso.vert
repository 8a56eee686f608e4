#version 330 core
// tet-iso: one vertex of a cell face, world space in, clip space out, with the vertex's normalised
// value (the paper's vertex colour) and its normalised gradient (the paper's vertex normal).
layout(location = 0) in vec3 a_world;
layout(location = 1) in float a_value;
layout(location = 2) in vec3 a_gradient;
uniform mat4 u_clip_from_world;
// Every pass draws the same faces and later passes test depth for equality with earlier ones, so
// the position must come out bit-identical in every program that includes this shader.
invariant gl_Position;
out float v_value;
out vec3 v_gradient;
out vec3 v_world;
void main() {
  v_value = a_value;
  v_gradient = a_gradient;
  v_world = a_world;
  gl_Position = u_clip_from_world * vec4(a_world, 1.0);
}
