#version 330 core
// tet-iso (004 §4.1): one fragment of a cell face; the passes are variants (gl/shaders.h defines).
// The paper's alpha test, gone from the core profile, is the `discard` on the value: a face passes
// when its inside-ness (clamp(s) >= iso, docs/optical-model.md) is u_back_inside, the inverted test
// when it is not. u_back_inside = 1 finds the surface from outside (back face inside, front face
// outside: the paper's run), 0 from inside.
//   neither flag  back faces: the alpha test; the depth test keeps the nearest; out R = value
//   HVR_FRONT     front faces: the inverted test, in front of the stored back face (u_back_depth),
//                 the depth test keeps the farthest: the face the stencil lock of the paper keeps;
//                 out G = value, B = window depth, A = 1 (a bracket was found)
//   HVR_LIT       the faces lit (Phong on the interpolated vertex gradient) times this pixel's
//                 weight (u_weights), added into the float target that stands in for the
//                 accumulation buffer; u_lit_back says which of the two bracketing faces is drawn,
//                 the depth test (equal) selects the stored one
in float v_value;
in vec3 v_gradient;
in vec3 v_world;
uniform float u_iso;
uniform int u_back_inside;
#if HVR_FRONT
uniform sampler2D u_back_depth;          // this run's back-face depth (the depth attachment of pass 1)
#endif
#if HVR_LIT
uniform sampler2D u_weights;             // per pixel: front, back weight of run 1; the same of run 2
uniform int u_run;                       // 0: from outside, 1: from inside
uniform int u_lit_back;
uniform vec3 u_iso_color;
uniform int u_shading;
uniform int u_perspective;
uniform vec3 u_eye;
uniform vec3 u_forward;
uniform vec3 u_light_to_world;
uniform vec4 u_phong;                    // ambient, diffuse, specular, shininess
#endif
out vec4 o_color;

bool passes_alpha_test(float value) {
  bool inside = clamp(value, 0.0, 1.0) >= u_iso;
  return inside == (u_back_inside == 1);
}

void main() {
#if HVR_LIT
  // No discard: the depth test (equal to the stored face's depth) and the stencil then run before
  // the shader, so only the stored face is shaded; a pixel this run did not choose adds weight 0.
  vec4 w = texelFetch(u_weights, ivec2(gl_FragCoord.xy), 0);
  vec2 run = u_run == 0 ? w.xy : w.zw;
  float weight = u_lit_back == 1 ? run.y : run.x;
  vec3 c = u_iso_color;
  if (u_shading == 1) {
    // Phong with the documented rules (docs/optical-model.md, raycast/ray_march.h shade()).
    vec3 to_viewer = u_perspective == 1 ? normalize(u_eye - v_world) : -u_forward;
    float len = length(v_gradient);
    vec3 n = len > 1e-12 ? v_gradient / len : to_viewer;
    if (dot(n, to_viewer) < 0.0) n = -n;
    float diffuse = max(0.0, dot(n, u_light_to_world));
    vec3 h = normalize(u_light_to_world + to_viewer);
    float spec = diffuse > 0.0 ? pow(max(0.0, dot(n, h)), u_phong.w) : 0.0;
    c = min(c * (u_phong.x + u_phong.y * diffuse) + vec3(u_phong.z * spec), vec3(1.0));
  }
  o_color = vec4(c * weight, weight);
#elif HVR_FRONT
  if (passes_alpha_test(v_value)) discard;  // the inverted alpha test
  float back = texelFetch(u_back_depth, ivec2(gl_FragCoord.xy), 0).r;
  // No back face stored (the cleared far depth), or not in front of it.
  if (back >= 1.0 || gl_FragCoord.z >= back) discard;
  o_color = vec4(0.0, v_value, gl_FragCoord.z, 1.0);
#else
  if (!passes_alpha_test(v_value)) discard;  // the alpha test
  o_color = vec4(v_value, 0.0, 0.0, 0.0);
#endif
}
