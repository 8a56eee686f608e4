#version 330 core
// Gradient-less shading (004 §3), the pixel-texture step: the framebuffer's colours are texture
// coordinates of the surface points; the material is sampled there, or there shifted toward the
// light (u_shift, the paper's pixel bias) or toward the viewer (for the sign of the two-sided
// rule), and blended into the difference target with add or reverse subtract. One draw per
// brick: the position test gives every point to one brick.
uniform sampler2D u_coordinates;   // the first pass's colours: whole-volume texture coordinates
uniform sampler3D u_volume;        // this brick
uniform vec3 u_shift;              // texture-space shift toward the light
uniform float u_viewer_shift;      // > 0: shift this far (world) toward the viewer instead
uniform vec3 u_world_from_index_scale;   // the spacing
uniform vec3 u_world_from_index_offset;  // the origin
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_dims;               // the volume's voxels per axis
uniform vec3 u_brick_lo;           // this brick's voxels, index space, half-open [lo, hi), closed
uniform vec3 u_brick_hi;           // where u_brick_closed is 1
uniform vec3 u_brick_closed;
uniform float u_value_scale;
uniform float u_value_offset;
out vec4 o_color;
void main() {
  vec3 tc = texelFetch(u_coordinates, ivec2(gl_FragCoord.xy), 0).xyz + u_shift;
  if (u_viewer_shift > 0.0) {
    vec3 world = (tc * u_dims - 0.5) * u_world_from_index_scale + u_world_from_index_offset;
    vec3 to_viewer = u_perspective == 1 ? normalize(u_eye - world) : -u_forward;
    tc += u_viewer_shift * to_viewer / (u_world_from_index_scale * u_dims);
  }
  // Index space, held inside the domain: the same value clamp-to-edge would give.
  vec3 q = clamp(tc * u_dims - 0.5, vec3(0.0), u_dims - 1.0);
  bvec3 below_hi = bvec3(q.x < u_brick_hi.x || (u_brick_closed.x > 0.5 && q.x <= u_brick_hi.x),
                         q.y < u_brick_hi.y || (u_brick_closed.y > 0.5 && q.y <= u_brick_hi.y),
                         q.z < u_brick_hi.z || (u_brick_closed.z > 0.5 && q.z <= u_brick_hi.z));
  if (!all(greaterThanEqual(q, u_brick_lo)) || !all(below_hi)) discard;
  vec3 brick_tc = (q - u_brick_lo + 0.5) / (u_brick_hi - u_brick_lo + 1.0);
  float s = clamp(texture(u_volume, brick_tc).r * u_value_scale + u_value_offset, 0.0, 1.0);
  o_color = vec4(s);
}
