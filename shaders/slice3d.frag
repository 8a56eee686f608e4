#version 330 core
// One fragment of one proxy slice: post-classified, opacity-corrected, associated colour
// (docs/optical-model.md). Compiled in variants (gl/shaders.h defines): HVR_MIP writes the
// normalised scalar for GL_MAX blending; HVR_PRE samples pre-classified colour; HVR_SHADING adds
// Phong; HVR_CORRECTED_TABLE means the table already holds 1 - (1 - a)^k for this frame's
// constant k (orthographic views), so no pow() per fragment; HVR_ALPHA_TEST discards fragments at
// or below u_alpha_test (a transparent fragment blends to no change anyway).
in vec3 v_world;
uniform sampler3D u_volume;
uniform sampler3D u_gradient;
uniform sampler3D u_classified;          // pre-classification: associated RGBA per voxel
uniform sampler2D u_transfer_function;   // size x 1 table over s in [0, 1]
uniform vec3 u_texture_from_world_scale;
uniform vec3 u_texture_from_world_offset;
uniform float u_value_scale;             // s = clamp(texel * scale + offset, 0, 1)
uniform float u_value_offset;
uniform float u_tf_size;
uniform float u_step_over_reference;     // slice spacing along the view axis / reference length
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_light_to_world;
uniform vec4 u_phong;                    // ambient, diffuse, specular, shininess
uniform float u_alpha_test;
uniform vec3 u_brick_lo;                 // this brick's share of the domain, world: half-open
uniform vec3 u_brick_hi;                 // [lo, hi), closed where u_brick_closed is 1 (the
uniform vec3 u_brick_closed;             // domain's far faces)
out vec4 o_color;

void main() {
  // Slice polygons are cut a little larger than their brick, so that no rasterised polygon edge
  // decides coverage; this test does, from the fragment's position: every fragment of the domain
  // belongs to exactly one brick, and bricked and unbricked images cover the same pixels.
  bvec3 below_hi = bvec3(v_world.x < u_brick_hi.x || (u_brick_closed.x > 0.5 && v_world.x <= u_brick_hi.x),
                         v_world.y < u_brick_hi.y || (u_brick_closed.y > 0.5 && v_world.y <= u_brick_hi.y),
                         v_world.z < u_brick_hi.z || (u_brick_closed.z > 0.5 && v_world.z <= u_brick_hi.z));
  if (!all(greaterThanEqual(v_world, u_brick_lo)) || !all(below_hi)) discard;
  vec3 tc = v_world * u_texture_from_world_scale + u_texture_from_world_offset;
#if HVR_PRE
  // Classified per voxel, then interpolated as associated colour (opacity-weighted, 003 §3.2).
  vec4 c = texture(u_classified, tc);
  c.rgb = c.a > 0.0 ? c.rgb / c.a : vec3(0.0);
#else
  float s = clamp(texture(u_volume, tc).r * u_value_scale + u_value_offset, 0.0, 1.0);
#if HVR_MIP
  o_color = vec4(s, 0.0, 0.0, 1.0);
  return;
#endif
  vec4 c = texture(u_transfer_function, vec2((s * (u_tf_size - 1.0) + 0.5) / u_tf_size, 0.5));
#endif
#if HVR_ALPHA_TEST
  if (c.a <= u_alpha_test) discard;  // alpha-test culling
#endif
#if HVR_SHADING || !HVR_CORRECTED_TABLE
  vec3 to_viewer = u_perspective == 1 ? normalize(u_eye - v_world) : -u_forward;
#endif
#if HVR_SHADING
  vec3 g = texture(u_gradient, tc).xyz;
  float len = length(g);
  vec3 n = len > 1e-12 ? g / len : to_viewer;
  if (dot(n, to_viewer) < 0.0) n = -n;
  float diffuse = max(0.0, dot(n, u_light_to_world));
  vec3 h = normalize(u_light_to_world + to_viewer);
  float spec = diffuse > 0.0 ? pow(max(0.0, dot(n, h)), u_phong.w) : 0.0;
  c.rgb = min(c.rgb * (u_phong.x + u_phong.y * diffuse) + vec3(u_phong.z * spec), vec3(1.0));  // optical-model.md
#endif
#if HVR_CORRECTED_TABLE
  float alpha = c.a;
#else
  // Planes are perpendicular to the view axis: a ray at angle theta to it crosses them 1/cos apart.
  float k = u_step_over_reference / max(dot(-to_viewer, u_forward), 1e-6);
  float alpha = c.a >= 1.0 ? 1.0 : 1.0 - pow(1.0 - c.a, k);
#endif
  o_color = vec4(c.rgb * alpha, alpha);
}
