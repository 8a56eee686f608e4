#version 330 core
// A full-screen triangle on the far plane (window depth 1) from gl_VertexID alone: with
// GL_GREATER it covers exactly the pixels whose depth buffer holds a surface point.
void main() {
  vec2 p = vec2(float((gl_VertexID & 1) * 4 - 1), float((gl_VertexID >> 1) * 4 - 1));
  gl_Position = vec4(p, 1.0, 1.0);
}
