#version 330 core
// One fragment of one proxy slice across a spherical shell (004 §2, docs/spherical.md). The
// pixel-texture step: the paper drew the shell with (lon, lat, r) coded in colour, read it back and
// drew it again through a pixel texture; here each fragment computes its own (lon, lat, r) from its
// world position and samples the 3D texture there (x longitude, y latitude, z radius). Then
// slice3d's classification, opacity correction and associated colour. Variants (gl/shaders.h):
// HVR_MIP writes the scalar for GL_MAX blending; HVR_CORRECTED_TABLE means the table holds
// 1 - (1 - a)^k for this frame (orthographic); HVR_ALPHA_TEST discards at or below u_alpha_test.
in vec3 v_world;
uniform sampler3D u_volume;              // normalised scalar, R32F; S repeats on a full circle
uniform sampler2D u_transfer_function;   // size x 1 table over s in [0, 1]
uniform vec3 u_center;
uniform vec3 u_shell_lo;                 // (lon, lat, r) at the range ends: radians, world units
uniform vec3 u_shell_hi;
uniform vec3 u_index_scale;              // index = (spherical - lo) * scale; voxel centres at integers
uniform vec3 u_dims;
uniform int u_periodic;                  // full longitude circle: no longitude test, index x wraps
uniform float u_tf_size;
uniform float u_step_over_reference;
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform float u_alpha_test;
out vec4 o_color;

void main() {
  vec3 p = v_world - u_center;
  float r = length(p);
  // Outside the shell the field is empty: no fragment, whatever the table says about s = 0.
  if (r < u_shell_lo.z || r > u_shell_hi.z) discard;
  float rxy = length(p.xy);
  // atan(y, x) is undefined at (0, 0): the polar axis has lon 0 and the centre lat 0, as on the CPU.
  float lon = rxy > 0.0 ? atan(p.y, p.x) : 0.0;
  float lat = r > 0.0 ? atan(p.z, rxy) : 0.0;
  if (lat < u_shell_lo.y || lat > u_shell_hi.y) discard;
  if (u_periodic == 0 && (lon < u_shell_lo.x || lon > u_shell_hi.x)) discard;
  vec3 index = (vec3(lon, lat, r) - u_shell_lo) * u_index_scale;
  // Voxel centres on texel centres; on a full circle GL_REPEAT joins column nx - 1 to column 0.
  float s = texture(u_volume, (index + 0.5) / u_dims).r;
#if HVR_MIP
  o_color = vec4(s, 0.0, 0.0, 1.0);
  return;
#endif
  vec4 c = texture(u_transfer_function, vec2((s * (u_tf_size - 1.0) + 0.5) / u_tf_size, 0.5));
#if HVR_ALPHA_TEST
  if (c.a <= u_alpha_test) discard;
#endif
#if HVR_CORRECTED_TABLE
  float alpha = c.a;
#else
  // Planes are perpendicular to the view axis: a ray at angle theta to it crosses them 1/cos apart.
  vec3 to_viewer = u_perspective == 1 ? normalize(u_eye - v_world) : -u_forward;
  float k = u_step_over_reference / max(dot(-to_viewer, u_forward), 1e-6);
  float alpha = c.a >= 1.0 ? 1.0 : 1.0 - pow(1.0 - c.a, k);
#endif
  o_color = vec4(c.rgb * alpha, alpha);
}
