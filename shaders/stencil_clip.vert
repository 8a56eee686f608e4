#version 330 core
// The clip geometry's triangles for the stencil passes (gl/stencil_clip.cpp): world space in, clip
// space out. Clip distance 0 keeps only what lies behind the slice plane (positive side).
layout(location = 0) in vec3 a_world;
uniform mat4 u_clip_from_world;
uniform vec4 u_slice_plane;  // dot(xyz, world) + w = 0; positive away from the eye
out float gl_ClipDistance[1];
void main() {
  gl_ClipDistance[0] = dot(u_slice_plane.xyz, a_world) + u_slice_plane.w;
  gl_Position = u_clip_from_world * vec4(a_world, 1.0);
}
