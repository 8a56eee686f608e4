// GL state saved on entry to a scope and restored on every exit path (STYLE.md: a scope restores
// exactly what it saved). Methods share one context, and each sets only the state it needs, so a
// pass that changes depth, stencil, blending, culling or bindings wraps itself in a StateScope.
#pragma once

#include <array>

#include "gl/loader.h"

namespace hvr::gl {

class StateScope {
 public:
  StateScope() {
    for (std::size_t i = 0; i < kCaps.size(); ++i) enabled_[i] = glIsEnabled(kCaps[i]);
    glGetIntegerv(GL_DEPTH_FUNC, &depth_func_);
    glGetIntegerv(GL_DEPTH_WRITEMASK, &depth_mask_);
    glGetIntegerv(GL_COLOR_WRITEMASK, color_mask_);
    glGetIntegerv(GL_STENCIL_FUNC, &stencil_func_);
    glGetIntegerv(GL_STENCIL_REF, &stencil_ref_);
    glGetIntegerv(GL_STENCIL_VALUE_MASK, &stencil_value_mask_);
    glGetIntegerv(GL_STENCIL_FAIL, &stencil_ops_[0]);
    glGetIntegerv(GL_STENCIL_PASS_DEPTH_FAIL, &stencil_ops_[1]);
    glGetIntegerv(GL_STENCIL_PASS_DEPTH_PASS, &stencil_ops_[2]);
    glGetIntegerv(GL_STENCIL_WRITEMASK, &stencil_write_mask_);
    glGetIntegerv(GL_CULL_FACE_MODE, &cull_face_);
    glGetIntegerv(GL_BLEND_SRC_RGB, &blend_src_);
    glGetIntegerv(GL_BLEND_DST_RGB, &blend_dst_);
    glGetIntegerv(GL_BLEND_EQUATION_RGB, &blend_equation_);
    glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &framebuffer_);
    glGetIntegerv(GL_VIEWPORT, viewport_);
    glGetIntegerv(GL_SCISSOR_BOX, scissor_);
    glGetIntegerv(GL_CURRENT_PROGRAM, &program_);
    glGetIntegerv(GL_VERTEX_ARRAY_BINDING, &vertex_array_);
    glGetIntegerv(GL_ARRAY_BUFFER_BINDING, &array_buffer_);
    glGetIntegerv(GL_ACTIVE_TEXTURE, &active_texture_);
  }
  ~StateScope() {
    for (std::size_t i = 0; i < kCaps.size(); ++i) enabled_[i] ? glEnable(kCaps[i]) : glDisable(kCaps[i]);
    glDepthFunc(static_cast<GLenum>(depth_func_));
    glDepthMask(static_cast<GLboolean>(depth_mask_));
    glColorMask(static_cast<GLboolean>(color_mask_[0]), static_cast<GLboolean>(color_mask_[1]),
                static_cast<GLboolean>(color_mask_[2]), static_cast<GLboolean>(color_mask_[3]));
    glStencilFunc(static_cast<GLenum>(stencil_func_), stencil_ref_, static_cast<GLuint>(stencil_value_mask_));
    glStencilOp(static_cast<GLenum>(stencil_ops_[0]), static_cast<GLenum>(stencil_ops_[1]),
                static_cast<GLenum>(stencil_ops_[2]));
    glStencilMask(static_cast<GLuint>(stencil_write_mask_));
    glCullFace(static_cast<GLenum>(cull_face_));
    glBlendFunc(static_cast<GLenum>(blend_src_), static_cast<GLenum>(blend_dst_));
    glBlendEquation(static_cast<GLenum>(blend_equation_));
    glBindFramebuffer(GL_FRAMEBUFFER, static_cast<GLuint>(framebuffer_));
    glViewport(viewport_[0], viewport_[1], viewport_[2], viewport_[3]);
    glScissor(scissor_[0], scissor_[1], scissor_[2], scissor_[3]);
    // A program deleted while current lives only until it is replaced, which the passes did: then
    // ours stays current, as any method's does after its last draw.
    const GLuint program = static_cast<GLuint>(program_);
    if (program == 0 || glIsProgram(program)) glUseProgram(program);
    glBindVertexArray(static_cast<GLuint>(vertex_array_));
    glBindBuffer(GL_ARRAY_BUFFER, static_cast<GLuint>(array_buffer_));
    glActiveTexture(static_cast<GLenum>(active_texture_));
  }
  StateScope(const StateScope&) = delete;
  StateScope& operator=(const StateScope&) = delete;

 private:
  static constexpr std::array<GLenum, 7> kCaps = {GL_DEPTH_TEST,   GL_STENCIL_TEST, GL_CULL_FACE,     GL_BLEND,
                                                  GL_SCISSOR_TEST, GL_DEPTH_CLAMP,  GL_CLIP_DISTANCE0};
  std::array<GLboolean, kCaps.size()> enabled_{};
  GLint depth_func_ = 0, depth_mask_ = 0, color_mask_[4] = {}, stencil_func_ = 0, stencil_ref_ = 0,
        stencil_value_mask_ = 0, stencil_ops_[3] = {}, stencil_write_mask_ = 0, cull_face_ = 0, blend_src_ = 0,
        blend_dst_ = 0, blend_equation_ = 0, framebuffer_ = 0, viewport_[4] = {}, scissor_[4] = {}, program_ = 0,
        vertex_array_ = 0, array_buffer_ = 0, active_texture_ = 0;
};

}  // namespace hvr::gl
