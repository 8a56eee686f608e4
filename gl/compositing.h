// What the slicing methods share: blending set-up for "over" and MIP, the light in world space,
// uploading a voxel block as a texture, and classifying a read-back MIP image.
#pragma once

#include <chrono>
#include <string>

#include <glm/glm.hpp>

#include "core/camera.h"
#include "core/image.h"
#include "core/scene.h"
#include "core/renderer.h"
#include "gl/framebuffer.h"
#include "gl/objects.h"

namespace hvr::gl {

// Clears the bound target to transparent black and sets blending: MIP -> GL_MAX of the scalar;
// otherwise back-to-front "over" on associated colour. The background is added after the
// read-back: classify_mip, or composite_background for DVR.
void begin_compositing(bool mip);
void end_compositing();

// Ends a slicing frame: stops the fragment query, waits for the draw, checks for GL errors
// (naming `operation`), reads the target back, classifies a MIP or puts the background under a
// DVR image, and records fragments and the
// "slices" / "readback" phases in `stats`.
Image finish_frame(const Query& fragments, const OffscreenTarget& target, const Scene& scene,
                   std::chrono::steady_clock::time_point start, const std::string& operation, FrameStats& stats);

// The scene's background under a read-back DVR image: px + (1 - px.a) * background, in float.
void composite_background(Image& image, const glm::vec4& background);

// Read-back MIP (r = max scalar, a = coverage) classified once as the ray caster does it.
void classify_mip(Image& image, const Scene& scene);

// Scalar normalisation in the shader: s = texel * scale + offset (integer textures hold raw
// values as unsigned-normalised; float textures hold s already).
struct ValueMapping {
  float scale = 1.0f, offset = 0.0f;
};
ValueMapping value_mapping(const Volume& volume, const ValueWindow& window);

// Linear or nearest filtering, clamp to edge on every axis.
void set_texture_parameters(GLenum target, GLint filter);

// The transfer function as a size x 1 RGBA32F table, linearly filtered.
void upload_transfer_function(const Texture& texture, const TransferFunction& tf, int size);

// The same table with alpha replaced by 1 - (1 - a)^k: the opacity correction of a segment k
// reference lengths long, for views where every fragment's segment has that length.
void upload_corrected_transfer_function(const Texture& texture, const TransferFunction& tf, int size, float k);

// The uniforms every slicing shader shares: matrices, eye, mode, shading, value mapping, table size.
// `alpha_test`: fragments whose opacity is at or below it are discarded.
void set_common_uniforms(GLuint program, const View& view, const Scene& scene, const ValueMapping& mapping,
                         int tf_size, float alpha_test);

}  // namespace hvr::gl
