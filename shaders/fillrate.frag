#version 330 core
// The fill-rate limit of slicing (bench/slice3d_bench.cpp): per fragment one 3D-texture fetch,
// one transfer-function fetch and the blend, nothing else.
in vec3 v_world;
uniform sampler3D u_volume;
uniform sampler2D u_transfer_function;
out vec4 o_color;
void main() {
  float s = texture(u_volume, v_world * 0.5 + 0.5).r;
  vec4 c = texture(u_transfer_function, vec2(s, 0.5));
  o_color = vec4(c.rgb * c.a, c.a);
}
