#version 330 core
// The hybrid method's texture pass (003 §2.2, §3.1): one fragment of one proxy slice, kept or
// discarded by the culling test, its depth left to the depth test (nearest material with GL_LESS,
// farthest with GL_GREATER). The colour is the cheap preview: the shading transfer function on
// the 8-bit texture, opacity-corrected for the slice spacing, unshaded.
//
// HVR_RANGE (conservative culling): the test looks up the range of the trilinear field over the
// 3x3x3 cells around the fragment's cell (a texture built once from the volume, independent of the
// transfer function) in a 256 x 256 table that says whether the shading transfer function makes
// anything in that range visible (or, for iso-surfaces, whether the range holds the iso-value).
// Otherwise (the paper's culling): the culling transfer function's 8-bit alpha at the fragment's
// 8-bit value, against the alpha-test threshold.
// HVR_PREVIEW: write the preview colour (otherwise colour writes are masked); HVR_ISO: the preview
// is the flat iso colour.
in vec3 v_world;
uniform sampler3D u_volume;              // 8-bit quantised normalised scalar, linear
uniform sampler3D u_range;               // RG8 (lo, hi) per cell, nearest
uniform sampler2D u_range_table;         // R8, texel (lo, hi): 1 = keep
uniform sampler2D u_culling_table;       // R8, 256 x 1: culling alpha per 8-bit value
uniform sampler2D u_transfer_function;   // preview colour, size x 1 over s in [0, 1]
uniform float u_tf_size;
uniform vec3 u_index_from_world_scale;   // index = world * scale + offset (voxel centres at integers)
uniform vec3 u_index_from_world_offset;
uniform vec3 u_dims;
uniform float u_alpha_threshold;
uniform vec3 u_slice_normal;             // unit, world
uniform float u_spacing_over_reference;  // plane spacing along the normal / reference length
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_iso_color;
out vec4 o_color;

void main() {
  vec3 index = v_world * u_index_from_world_scale + u_index_from_world_offset;
#if HVR_RANGE
  ivec3 cell = clamp(ivec3(floor(index)), ivec3(0), ivec3(u_dims) - 2);
  ivec2 range = ivec2(round(texelFetch(u_range, cell, 0).rg * 255.0));
  if (texelFetch(u_range_table, range, 0).r < 0.5) discard;
#endif
#if !HVR_RANGE || HVR_PREVIEW
  float s = texture(u_volume, (index + 0.5) / u_dims).r;
#endif
#if !HVR_RANGE
  if (texelFetch(u_culling_table, ivec2(int(round(s * 255.0)), 0), 0).r <= u_alpha_threshold) discard;
#endif
#if !HVR_PREVIEW
  o_color = vec4(0.0);  // depth only: colour writes are masked
#elif HVR_ISO
  bool inside = all(greaterThanEqual(index, vec3(0.0))) && all(lessThanEqual(index, u_dims - 1.0));
  o_color = inside ? vec4(u_iso_color, 1.0) : vec4(0.0);
#else
  // Slices reach a voxel beyond the box (for the depth); the image shows only the box.
  if (any(lessThan(index, vec3(0.0))) || any(greaterThan(index, u_dims - 1.0))) {
    o_color = vec4(0.0);
    return;
  }
  vec4 c = texture(u_transfer_function, vec2((s * (u_tf_size - 1.0) + 0.5) / u_tf_size, 0.5));
  vec3 ray = u_perspective == 1 ? normalize(v_world - u_eye) : u_forward;
  float k = u_spacing_over_reference / max(abs(dot(ray, u_slice_normal)), 1e-6);
  float alpha = c.a >= 1.0 ? 1.0 : 1.0 - pow(1.0 - c.a, k);
  o_color = vec4(c.rgb * alpha, alpha);
#endif
}
