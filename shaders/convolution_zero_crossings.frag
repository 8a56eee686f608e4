#version 330 core
// Zero crossings of a second-derivative response (Marr–Hildreth): 1 where the sign (L >= 0 is
// positive) changes toward a 4-neighbour by at least u_threshold and this pixel is the crossing's
// nearer side (|L| smaller; ties to the non-negative side), else 0. The CPU's zero_crossings.
uniform sampler2D u_image;
uniform float u_threshold;
out float o_value;

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  ivec2 last = textureSize(u_image, 0) - 1;
  float l = texelFetch(u_image, p, 0).r;
  bool marked = false;
  ivec2 offsets[4] = ivec2[4](ivec2(1, 0), ivec2(-1, 0), ivec2(0, 1), ivec2(0, -1));
  for (int i = 0; i < 4; ++i) {
    float q = texelFetch(u_image, clamp(p + offsets[i], ivec2(0), last), 0).r;
    if ((l >= 0.0) == (q >= 0.0) || !(abs(l - q) >= u_threshold)) continue;
    marked = marked || abs(l) < abs(q) || (abs(l) == abs(q) && l >= 0.0);
  }
  o_value = marked ? 1.0 : 0.0;
}
