#version 330 core
// One triangle covering the viewport (clip space), for the clip-plane passes: every fragment of the
// target is one pixel of the plane's image, row y of the image on GL row y.
void main() {
  vec2 p = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
  gl_Position = vec4(p, 0.0, 1.0);
}
