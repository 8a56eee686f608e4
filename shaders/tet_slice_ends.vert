#version 330 core
// tet-slice chord ends (gl/tet_slice_renderer.cpp). Default: one corner of a boundary face of the
// mesh in view space (x, y along the view's right and up; depth from the frame's depth origin)
// to clip space, its depth and scalar on as varyings, interpolated perspective-correctly: exact
// on the face. HVR_SHORT: a triangle covering the viewport, for the short-chord pass.
layout(location = 0) in vec4 a_corner;   // view x, y; relative depth; normalised scalar
uniform vec3 u_ndc_scale_depth;          // x, y: NDC = (x, y) * scale (perspective: / absolute
                                         // depth too, by w); z: absolute depth of relative 0
uniform int u_perspective;
out float v_depth;
out float v_s;
void main() {
#if HVR_SHORT
  vec2 corner = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
  v_depth = 0.0;
  v_s = 0.0;
  gl_Position = vec4(corner, 0.0, 1.0);
#else
  v_depth = a_corner.z;
  v_s = a_corner.w;
  float w = u_perspective == 1 ? a_corner.z + u_ndc_scale_depth.z : 1.0;
  gl_Position = vec4(a_corner.xy * u_ndc_scale_depth.xy, 0.0, w);
#endif
}
