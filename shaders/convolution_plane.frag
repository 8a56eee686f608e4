#version 330 core
// Pass 1 (002 §4: the plane polygon textured with the 3D volume, drawn orthogonally): the
// normalised volume trilinearly interpolated at the pixel centre's index-space position, clamped to
// the box (a point outside reads the nearest point of the box, as GL_CLAMP_TO_EDGE would give).
// The interpolation is the shader's, from texelFetch, with the reference ray caster's cell choice
// and lerp order (raycast/ray_march.h): a texture unit's filter weights have 8 fractional bits on
// many GPUs, which would differ from the CPU by up to 3/512 of a cell's range.
uniform sampler3D u_volume;
uniform vec3 u_index_first;   // index coordinates (voxel centres at integers) of pixel (0, 0)
uniform vec3 u_index_step_x;  // per pixel to the right
uniform vec3 u_index_step_y;  // per pixel down the image
uniform vec3 u_dims;
out float o_value;

float voxel(ivec3 at) { return texelFetch(u_volume, at, 0).r; }

void main() {
  vec2 pixel = gl_FragCoord.xy - 0.5;
  vec3 q = clamp(u_index_first + pixel.x * u_index_step_x + pixel.y * u_index_step_y, vec3(0.0), u_dims - 1.0);
  ivec3 dims = ivec3(u_dims);
  ivec3 i = min(ivec3(q), max(dims - 2, ivec3(0)));  // the last cell takes q = dims - 1
  vec3 f = q - vec3(i);
  ivec3 d = ivec3(greaterThan(dims, ivec3(1)));      // an axis of one voxel has no neighbour
  float c00 = voxel(i) + (voxel(i + ivec3(d.x, 0, 0)) - voxel(i)) * f.x;
  float c10 = voxel(i + ivec3(0, d.y, 0)) + (voxel(i + ivec3(d.x, d.y, 0)) - voxel(i + ivec3(0, d.y, 0))) * f.x;
  float c01 = voxel(i + ivec3(0, 0, d.z)) + (voxel(i + ivec3(d.x, 0, d.z)) - voxel(i + ivec3(0, 0, d.z))) * f.x;
  float c11 = voxel(i + ivec3(0, d.y, d.z)) + (voxel(i + d) - voxel(i + ivec3(0, d.y, d.z))) * f.x;
  float c0 = c00 + (c10 - c00) * f.y;
  float c1 = c01 + (c11 - c01) * f.y;
  o_value = c0 + (c1 - c0) * f.z;
}
