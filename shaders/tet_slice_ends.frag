#version 330 core
// tet-slice chord ends (gl/tet_slice_renderer.cpp). Default: a boundary face's depth and scalar
// at the pixel, depth-tested (LESS for the nearest crossing into r, g; GREATER for the farthest
// into b, a; the colour mask picks the pair). HVR_SHORT: a chord that holds no lattice point more
// than tol inside it, which no slice sample stands for (tet_slice.frag), gets the one sample the
// ray caster gives it: at its middle, for its whole length, the scalar the mean of the two ends'
// (exact when the chord lies in one cell). HVR_SHORT with HVR_MIP: the larger of the scalars
// where the ray enters and leaves the mesh, for GL_MAX blending with the slices' (the maximum of
// a linear stretch lies at an end, so this is exact on a chord in one cell).
in float v_depth;
in float v_s;
uniform vec3 u_depth_range;              // window depth = (relative depth - x) * y, in [0, 1]
#if HVR_SHORT
uniform sampler2D u_ends;
uniform sampler2D u_transfer_function;
uniform int u_tf_size;
uniform float u_step;
uniform float u_inv_reference;
uniform float u_eye_depth;
uniform int u_perspective;
uniform vec4 u_ray_from_pixel;
#endif
out vec4 o_color;

void main() {
#if HVR_SHORT
  vec4 ends = texelFetch(u_ends, ivec2(gl_FragCoord.xy), 0);
  if (!(ends.b > -1e37)) discard;  // no exit: the ray misses the mesh
  bool entered = ends.r < 1e37;    // else it starts inside, at the eye
#if HVR_MIP
  o_color = vec4(clamp(entered ? max(ends.g, ends.a) : ends.a, 0.0, 1.0), 0.0, 0.0, 1.0);
  return;
#endif
  float t_in = entered ? ends.r : u_eye_depth, t_out = ends.b, tol = u_step / 32.0;
  if (!entered || t_out <= t_in) discard;  // from the eye the exit's scalar alone is no midpoint
  // The first lattice depth beyond t_in + tol; if it lies before t_out - tol, slices cover the chord.
  if ((floor((t_in + tol) / u_step) + 1.0) * u_step < t_out - tol) discard;
  float s = clamp(0.5 * (ends.g + ends.a), 0.0, 1.0);
  float f = s * float(u_tf_size - 1);
  int i0 = min(int(f), u_tf_size - 2);
  vec4 c = mix(texelFetch(u_transfer_function, ivec2(i0, 0), 0), texelFetch(u_transfer_function, ivec2(i0 + 1, 0), 0),
               f - float(i0));
  float k = (t_out - t_in) * u_inv_reference;
  if (u_perspective == 1) {
    vec2 ndc = gl_FragCoord.xy * u_ray_from_pixel.xy - 1.0;
    k *= length(vec3(ndc * u_ray_from_pixel.zw, 1.0));
  }
  float alpha = c.a >= 1.0 ? 1.0 : 1.0 - exp2(k * log2(1.0 - c.a));
  if (alpha <= 0.0) discard;
  o_color = vec4(c.rgb * alpha, alpha);
#else
  gl_FragDepth = clamp((v_depth - u_depth_range.x) * u_depth_range.y, 0.0, 1.0);
  o_color = vec4(v_depth, v_s, v_depth, v_s);
#endif
}
