#version 330 core
// One fragment of one proxy slice in an alpha-test pass of gl-iso (004 §3): the fragment survives
// only if its material value passes the test against the iso-value, and the depth test (GL_LESS)
// then keeps the first survivor per pixel. Variants (gl/shaders.h defines): HVR_REVERSED is the
// reversed test (s < iso: the interior pass of the multi-pass method); HVR_GRADIENT: the texture
// is RGBA (0.5 n + 0.5, value in alpha) and the fragment writes the encoded normal, so the
// framebuffer holds the gradients at the surface; HVR_COORDS: the fragment writes its texture coordinates in
// the whole volume (gradient-less shading's first pass); neither: the iso colour (unshaded).
in vec3 v_world;
uniform sampler3D u_volume;              // this brick
uniform vec3 u_texture_from_world_scale; // this brick's texture coordinates
uniform vec3 u_texture_from_world_offset;
uniform vec3 u_volume_from_world_scale;  // the whole volume's texture coordinates
uniform vec3 u_volume_from_world_offset;
uniform float u_value_scale;             // s = clamp(texel * scale + offset, 0, 1)
uniform float u_value_offset;
uniform float u_iso;
uniform vec3 u_iso_color;
uniform vec3 u_brick_lo;                 // this brick's share of the domain, world: half-open
uniform vec3 u_brick_hi;                 // [lo, hi), closed where u_brick_closed is 1
uniform vec3 u_brick_closed;
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_forward;
out vec4 o_color;

void main() {
  // Slices are cut a little larger than their brick; this position test gives every fragment of
  // the domain to exactly one brick (as slice3d.frag).
  bvec3 below_hi = bvec3(v_world.x < u_brick_hi.x || (u_brick_closed.x > 0.5 && v_world.x <= u_brick_hi.x),
                         v_world.y < u_brick_hi.y || (u_brick_closed.y > 0.5 && v_world.y <= u_brick_hi.y),
                         v_world.z < u_brick_hi.z || (u_brick_closed.z > 0.5 && v_world.z <= u_brick_hi.z));
  if (!all(greaterThanEqual(v_world, u_brick_lo)) || !all(below_hi)) discard;
  vec4 texel = texture(u_volume, v_world * u_texture_from_world_scale + u_texture_from_world_offset);
#if HVR_GRADIENT
  float s = clamp(texel.a * u_value_scale + u_value_offset, 0.0, 1.0);
#else
  float s = clamp(texel.r * u_value_scale + u_value_offset, 0.0, 1.0);
#endif
  // The alpha test (glAlphaFunc(GL_GEQUAL, iso) in the paper); inside means s >= iso everywhere
  // (raycast/cell_intersection.h, inside_iso).
#if HVR_REVERSED
  if (s >= u_iso) discard;
#else
  if (s < u_iso) discard;
#endif
#if HVR_GRADIENT
  // Two-sided lighting: the normal turned toward the viewer, which in the encoding 0.5 n + 0.5 is
  // e -> 1 - e. The value has done its work in the test; alpha 1 is the homogeneous coordinate the
  // colour matrix's decode column (-1, -1, -1, 1) multiplies.
  vec3 to_viewer = u_perspective == 1 ? u_eye - v_world : -u_forward;
  vec3 e = dot(2.0 * texel.rgb - 1.0, to_viewer) < 0.0 ? 1.0 - texel.rgb : texel.rgb;
  o_color = vec4(e, 1.0);
#elif HVR_COORDS
  o_color = vec4(v_world * u_volume_from_world_scale + u_volume_from_world_offset, 1.0);
#else
  o_color = vec4(u_iso_color, 1.0);
#endif
}
