#version 330 core
// Median of the 3x3 window (5x5 with HVR_MEDIAN5), clamped to edge: the middle of the sorted
// window. Only comparisons, so it equals the CPU's median exactly.
uniform sampler2D u_image;
out float o_value;
#if HVR_MEDIAN5
const int kRadius = 2;
#else
const int kRadius = 1;
#endif
const int kCount = (2 * kRadius + 1) * (2 * kRadius + 1);

void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  ivec2 last = textureSize(u_image, 0) - 1;
  float v[kCount];
  int n = 0;
  for (int dy = -kRadius; dy <= kRadius; ++dy)
    for (int dx = -kRadius; dx <= kRadius; ++dx)
      v[n++] = texelFetch(u_image, clamp(p + ivec2(dx, dy), ivec2(0), last), 0).r;
  // A sorting network (every pair compared, no data-dependent branch, so SIMD lanes never diverge):
  // insertion sort with fixed loop bounds, 36 (3x3) or 300 (5x5) compare-exchanges.
  for (int i = 1; i < kCount; ++i)
    for (int j = i; j > 0; --j) {
      float a = v[j - 1], b = v[j];
      v[j - 1] = min(a, b);
      v[j] = max(a, b);
    }
  o_value = v[kCount / 2];
}
