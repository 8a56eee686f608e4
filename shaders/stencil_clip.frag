#version 330 core
// The stencil passes write no colour (the colour mask is off); the stencil op does the work.
out vec4 o_color;
void main() { o_color = vec4(0.0); }
