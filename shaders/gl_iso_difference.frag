#version 330 core
// Gradient-less shading's last step: the forward difference X(p0 + d L) - X(p0) toward the light,
// its sign turned by that of X(p0 + d V) - X(p0) toward the viewer (two-sided: the normal faces the
// viewer), scaled by the gain into the diffuse term, then ambient + diffuse times the colour.
uniform sampler2D u_difference;    // R: toward the light, G: toward the viewer
uniform float u_gain;              // 1 / (d |grad s|): the difference per unit of N.L
uniform vec3 u_scale;              // kd * colour
uniform vec3 u_bias;               // ka * colour
out vec4 o_color;
void main() {
  vec2 d = texelFetch(u_difference, ivec2(gl_FragCoord.xy), 0).rg;
  float diffuse = clamp(u_gain * (d.g < 0.0 ? -d.r : d.r), 0.0, 1.0);
  o_color = vec4(clamp(u_bias + u_scale * diffuse, 0.0, 1.0), 1.0);
}
