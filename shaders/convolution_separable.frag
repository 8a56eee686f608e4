#version 330 core
// One direction of a separable kernel (Gaussian, box): the weighted sum over taps k = -R..R, in
// that order, of the clamped neighbours along the row (or, with HVR_COLUMNS, the column); the
// CPU's convolve_rows / convolve_columns (core/image_filters.h).
uniform sampler2D u_image;
uniform float u_weights[97];  // 2 kMaxFilterRadius + 1
uniform int u_radius;
out float o_value;

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  ivec2 last = textureSize(u_image, 0) - 1;
  float sum = 0.0;
  for (int k = -u_radius; k <= u_radius; ++k) {
#if HVR_COLUMNS
    ivec2 at = ivec2(p.x, clamp(p.y + k, 0, last.y));
#else
    ivec2 at = ivec2(clamp(p.x + k, 0, last.x), p.y);
#endif
    sum += u_weights[k + u_radius] * texelFetch(u_image, at, 0).r;
  }
  o_value = sum;
}
