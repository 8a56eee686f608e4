#version 330 core
// Sobel gradient magnitude per pixel, clamped to edge; the CPU's sobel_magnitude, term for term.
uniform sampler2D u_image;
out float o_value;

float f(ivec2 p, int dx, int dy) {
  ivec2 last = textureSize(u_image, 0) - 1;
  return texelFetch(u_image, clamp(p + ivec2(dx, dy), ivec2(0), last), 0).r;
}

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  float gx = ((f(p, 1, -1) - f(p, -1, -1)) + 2.0 * (f(p, 1, 0) - f(p, -1, 0)) + (f(p, 1, 1) - f(p, -1, 1))) * 0.125;
  float gy = ((f(p, -1, 1) - f(p, -1, -1)) + 2.0 * (f(p, 0, 1) - f(p, 0, -1)) + (f(p, 1, 1) - f(p, 1, -1))) * 0.125;
  o_value = sqrt(gx * gx + gy * gy);
}
