#version 330 core
// One fragment of an axis-aligned slice of one of the three 2D-texture stacks (003 §2). Between two
// stored slices the value is interpolated from both neighbours (the multi-texture trick), so
// intermediate slices keep the sampling distance along the rays constant for every view.
// Variants as in slice3d.frag: HVR_MIP, HVR_SHADING, HVR_CORRECTED_TABLE (orthographic: the table
// already holds 1 - (1 - a)^k for this frame's constant k).
in vec3 v_world;
uniform sampler2DArray u_stack;          // layers along u_axis
uniform sampler2DArray u_gradient_stack;
uniform sampler2D u_transfer_function;
uniform vec3 u_index_from_world_scale;   // index-space position = world * scale + offset
uniform vec3 u_index_from_world_offset;
uniform vec3 u_dims;
uniform int u_axis;
uniform float u_value_scale;
uniform float u_value_offset;
uniform float u_tf_size;
uniform float u_spacing_over_reference;  // plane spacing along u_axis / reference length
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform int u_mode;                      // 0 dvr, 1 mip
uniform int u_shading;
uniform vec3 u_light_to_world;
uniform vec4 u_phong;
uniform float u_alpha_test;
uniform vec3 u_brick_lo;                 // this brick's share of the domain (gl/bricks.h):
uniform vec3 u_brick_hi;                 // [lo, hi), closed at the domain's far faces
uniform vec3 u_brick_closed;
out vec4 o_color;

vec4 stack_sample(sampler2DArray stack, vec3 p) {
  vec2 uv = u_axis == 0 ? p.yz : (u_axis == 1 ? p.xz : p.xy);
  vec2 size = u_axis == 0 ? u_dims.yz : (u_axis == 1 ? u_dims.xz : u_dims.xy);
  float layers = u_dims[u_axis];
  float layer = clamp(p[u_axis], 0.0, layers - 1.0);
  float l0 = min(floor(layer), layers - 2.0);
  vec2 tc = (uv + 0.5) / size;
  return mix(texture(stack, vec3(tc, l0)), texture(stack, vec3(tc, l0 + 1.0)), layer - l0);
}

void main() {
  // The same position test as slice3d.frag: every fragment belongs to exactly one brick.
  bvec3 below_hi = bvec3(v_world.x < u_brick_hi.x || (u_brick_closed.x > 0.5 && v_world.x <= u_brick_hi.x),
                         v_world.y < u_brick_hi.y || (u_brick_closed.y > 0.5 && v_world.y <= u_brick_hi.y),
                         v_world.z < u_brick_hi.z || (u_brick_closed.z > 0.5 && v_world.z <= u_brick_hi.z));
  if (!all(greaterThanEqual(v_world, u_brick_lo)) || !all(below_hi)) discard;
  vec3 p = v_world * u_index_from_world_scale + u_index_from_world_offset;  // this brick's index space
  float s = clamp(stack_sample(u_stack, p).r * u_value_scale + u_value_offset, 0.0, 1.0);
#if HVR_MIP
  o_color = vec4(s, 0.0, 0.0, 1.0);
  return;
#endif
  vec4 c = texture(u_transfer_function, vec2((s * (u_tf_size - 1.0) + 0.5) / u_tf_size, 0.5));
  if (c.a <= u_alpha_test) discard;  // alpha-test culling (0: only transparent)
#if HVR_SHADING || !HVR_CORRECTED_TABLE
  vec3 to_viewer = u_perspective == 1 ? normalize(u_eye - v_world) : -u_forward;
#endif
#if HVR_SHADING
  {
    vec3 g = stack_sample(u_gradient_stack, p).xyz;
    float len = length(g);
    vec3 n = len > 1e-12 ? g / len : to_viewer;
    if (dot(n, to_viewer) < 0.0) n = -n;
    float diffuse = max(0.0, dot(n, u_light_to_world));
    vec3 h = normalize(u_light_to_world + to_viewer);
    float spec = diffuse > 0.0 ? pow(max(0.0, dot(n, h)), u_phong.w) : 0.0;
    c.rgb = min(c.rgb * (u_phong.x + u_phong.y * diffuse) + vec3(u_phong.z * spec), vec3(1.0));  // optical-model.md
  }
#endif
#if HVR_CORRECTED_TABLE
  float alpha = c.a;
#else
  // Planes perpendicular to u_axis, u_spacing apart: a ray crosses them spacing / |cos| apart.
  float k = u_spacing_over_reference / max(abs(to_viewer[u_axis]), 1e-6);
  float alpha = c.a >= 1.0 ? 1.0 : 1.0 - pow(1.0 - c.a, k);
#endif
  o_color = vec4(c.rgb * alpha, alpha);
}
