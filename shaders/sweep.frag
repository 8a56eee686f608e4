#version 330 core
// A sweep-plane fragment is one ray-caster sample: the texture unit's trilinear interpolation at
// the sample's position, read back and composited in software (002 §2.2). The texture holds the
// normalised scalar (R32F), or gradient and scalar (RGBA32F, the gradient-texture variant).
#if HVR_NOPERSPECTIVE
noperspective in vec3 v_world;
#else
in vec3 v_world;
#endif
uniform sampler3D u_volume;
uniform vec3 u_texture_from_world_scale;
uniform vec3 u_texture_from_world_offset;
out vec4 o_sample;
void main() {
  o_sample = texture(u_volume, v_world * u_texture_from_world_scale + u_texture_from_world_offset);
}
