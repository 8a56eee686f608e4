#version 330 core
// tet-slice: one corner of a cell's section by a slice, already in NDC (cut and projected on the
// CPU, gl/tet_slice_renderer.cpp), with its normalised scalar. Slices are parallel to the image
// plane, so w is constant on each and affine interpolation is exact.
layout(location = 0) in vec3 a_corner;   // NDC x, y; normalised scalar (not clamped)
out float v_s;
void main() {
  v_s = a_corner.z;
  gl_Position = vec4(a_corner.xy, 0.0, 1.0);
}
