#version 330 core
// Gradient shading in image space (004 §3): the framebuffer of gradients copied onto itself
// through the colour matrix, then the post-colour-matrix scale and bias. The 4x4 matrix decodes
// 0.5 n + 0.5 to n, rotates it into view space, flips it toward the viewer for this side's pixels
// and dots it with the light in each colour row (docs/gl-iso.md derives it).
uniform sampler2D u_framebuffer;   // the surface pass's colours: 0.5 n + 0.5, value
uniform mat4 u_color_matrix;
uniform vec4 u_scale;              // kd * colour, 0
uniform vec4 u_bias;               // ka * colour, 1
out vec4 o_color;
void main() {
  vec4 p = texelFetch(u_framebuffer, ivec2(gl_FragCoord.xy), 0);
  // max(0, L.N) is Lambert's; a fixed-point framebuffer's clamp to [0, 1] did it in the paper.
  vec4 lit = max(u_color_matrix * p, vec4(0.0));
  o_color = clamp(u_bias + u_scale * lit, 0.0, 1.0);
}
