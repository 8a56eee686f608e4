#version 330 core
// gl-iso's multi-pass method, first pass (004 §3, Figure 7): the depth buffer initialised right
// behind the first intersection with the volume's box, exactly one slice spacing behind it along
// the view axis, so that of the slices only the first one behind the entry point passes GL_LESS.
in vec3 v_world;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform float u_behind;           // slice spacing along the view axis, world units
uniform mat4 u_clip_from_view;
out vec4 o_color;
void main() {
  // Window depth is a function of the view depth alone, in both projections.
  float depth = dot(v_world - u_eye, u_forward) + u_behind;
  vec4 c = u_clip_from_view * vec4(0.0, 0.0, -depth, 1.0);
  gl_FragDepth = clamp(0.5 * (c.z / c.w) + 0.5, 0.0, 1.0);
  o_color = vec4(0.0);
}
