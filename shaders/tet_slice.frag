#version 330 core
// tet-slice: one pixel of one slice (004 §4.2): the scalar interpolated linearly in the cell's
// section, clamped, classified (post-interpolation), opacity-corrected for the length of ray the
// sample stands for, associated colour for back-to-front "over" (docs/optical-model.md).
// Variants (gl/shaders.h): HVR_MIP writes the scalar for GL_MAX blending; HVR_CHORD_ENDS weighs
// the first and last sample of a chord by the ray caster's lattice rule, from the pixel's
// boundary crossings (u_ends); HVR_CORRECTED_TABLE (orthographic) means the table already holds
// 1 - (1 - a)^k for one step, so no pow() per fragment but at a chord's ends.
in float v_s;
uniform float u_slice_depth;             // this slice's depth (relative to the frame's origin)
uniform sampler2D u_transfer_function;   // tf_size x 1 RGBA32F, entry i at s = i / (tf_size - 1)
uniform sampler2D u_ends;                // r: nearest entry's depth (>= 1e37: none), b: farthest exit's
uniform int u_tf_size;
uniform float u_step;                    // slice spacing along the view axis, world units
uniform float u_inv_reference;           // 1 / reference length
uniform float u_eye_depth;               // the eye plane's depth (a ray from inside starts there)
uniform int u_perspective;
uniform vec4 u_ray_from_pixel;           // 2 / width, 2 / height, tan(fov_x / 2), tan(fov_y / 2)
out vec4 o_color;

void main() {
  float s = clamp(v_s, 0.0, 1.0);
#if HVR_MIP
  o_color = vec4(s, 0.0, 0.0, 1.0);
#else
  // Linear interpolation between two texels in float, done here rather than by the sampler,
  // whose filtering weights may carry as few as 8 fractional bits on some hardware.
  float f = s * float(u_tf_size - 1);
  int i0 = min(int(f), u_tf_size - 2);
  vec4 c = mix(texelFetch(u_transfer_function, ivec2(i0, 0), 0), texelFetch(u_transfer_function, ivec2(i0 + 1, 0), 0),
               f - float(i0));
  // The depth interval this sample stands for: half a step to either side, except that the
  // chord's first sample reaches back to where the ray enters the mesh and its last on to where
  // it leaves (optical-model.md's lattice rule), so a homogeneous chord is integrated exactly.
  // Which samples exist near a crossing is decided by the rasteriser from snapped section
  // polygons, the crossing's depth by interpolation on the snapped boundary face: the two can
  // disagree for a sample within a hair of the crossing. Such a boundary sample (within
  // tol = step / 32 of it) therefore stands for nothing, drawn or not: exactly one lattice point
  // has tol < d_front <= step + tol, and it takes the whole piece from the crossing. A chord with
  // no lattice point more than tol inside is the short-chord pass's (tet_slice_ends.frag).
  float depth_length = u_step;
#if HVR_CHORD_ENDS
  vec4 ends = texelFetch(u_ends, ivec2(gl_FragCoord.xy), 0);
  if (ends.b > -1e37) {  // silhouette pixels the boundary faces missed keep a step
    float t_in = ends.r < 1e37 ? ends.r : u_eye_depth;
    float tol = u_step / 32.0, d_front = u_slice_depth - t_in, d_back = ends.b - u_slice_depth;
    depth_length = d_front <= tol || d_back <= tol ? 0.0
                   : (d_front <= u_step + tol ? d_front : 0.5 * u_step) + (d_back <= u_step + tol ? d_back : 0.5 * u_step);
  }
#endif
#if HVR_CORRECTED_TABLE
  // The table holds the opacity of one step; a sample standing for another length (only at a
  // chord's ends: 0.5 + 0.5 steps is exactly one) rescales it: 1 - (1 - a_step)^(length / step).
  float alpha = c.a;
#if HVR_CHORD_ENDS
  if (depth_length != u_step)
    alpha = alpha >= 1.0 ? 1.0 : 1.0 - exp2((depth_length / u_step) * log2(1.0 - alpha));
#endif
#else
  // Slices are perpendicular to the view axis: the pixel's ray crosses a depth interval over
  // 1 / cos(theta) times its length, with 1 / cos(theta) = |(x tan_x, y tan_y, 1)| at NDC (x, y).
  float k = depth_length * u_inv_reference;
  if (u_perspective == 1) {
    vec2 ndc = gl_FragCoord.xy * u_ray_from_pixel.xy - 1.0;
    k *= length(vec3(ndc * u_ray_from_pixel.zw, 1.0));
  }
  float alpha = c.a >= 1.0 ? 1.0 : 1.0 - exp2(k * log2(1.0 - c.a));
#endif
  // A transparent fragment blends to exactly no change; not discarding it is cheaper on llvmpipe.
  o_color = vec4(c.rgb * alpha, alpha);
#endif
}
