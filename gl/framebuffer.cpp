// Offscreen targets (framebuffer objects) and readback.
#include "gl/framebuffer.h"

#include <algorithm>
#include <string>
#include <vector>

#include "core/errors.h"
#include "gl/errors.h"

namespace hvr::gl {

Precision parse_precision(std::string_view text, std::string_view what) {
  if (text == "rgba8") return Precision::kRgba8;
  if (text == "rgba16f") return Precision::kRgba16f;
  if (text == "rgba32f") return Precision::kRgba32f;
  throw InputError(std::string(what) + ": \"" + std::string(text) + "\" is not one of rgba8, rgba16f, rgba32f");
}

std::string_view to_string(Precision p) {
  switch (p) {
    case Precision::kRgba8: return "rgba8";
    case Precision::kRgba16f: return "rgba16f";
    case Precision::kRgba32f: return "rgba32f";
  }
  return "?";
}

void attach_color_and_depth_stencil(const Framebuffer& f, const Texture& color, const Texture& depth_stencil,
                                    std::string_view who) {
  glBindFramebuffer(GL_FRAMEBUFFER, f.id());
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, color.id(), 0);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_TEXTURE_2D, depth_stencil.id(), 0);
  const GLenum buffers[] = {GL_COLOR_ATTACHMENT0};
  glDrawBuffers(1, buffers);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw GlError(std::string(who) + ": framebuffer is incomplete (status 0x" + std::to_string(status) + ")");
}

OffscreenTarget::OffscreenTarget(int width, int height, Precision precision, DepthFormat depth)
    : width_(width), height_(height), precision_(precision), depth_(depth) {
  const GLint internal = precision == Precision::kRgba8 ? GL_RGBA8 : precision == Precision::kRgba16f ? GL_RGBA16F : GL_RGBA32F;
  glBindTexture(GL_TEXTURE_2D, color_.id());
  glTexImage2D(GL_TEXTURE_2D, 0, internal, width, height, 0, GL_RGBA, GL_FLOAT, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_stencil_.id());
  glRenderbufferStorage(GL_RENDERBUFFER, depth == DepthFormat::kDepth32f ? GL_DEPTH32F_STENCIL8 : GL_DEPTH24_STENCIL8,
                        width, height);
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_.id());
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, color_.id(), 0);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, depth_stencil_.id());
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  check("create " + std::string(to_string(precision)) + " target " + std::to_string(width) + "x" + std::to_string(height));
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw GlError("framebuffer " + std::string(to_string(precision)) + " is incomplete (status 0x" +
                  std::to_string(status) + ")");
}

void OffscreenTarget::bind() const {
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_.id());
  const GLenum buffers[] = {GL_COLOR_ATTACHMENT0};
  glDrawBuffers(1, buffers);
  glViewport(0, 0, width_, height_);
}

Image OffscreenTarget::read() const {
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_.id());
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> rgba(static_cast<std::size_t>(width_) * height_ * 4);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_FLOAT, rgba.data());
  check("read back " + std::to_string(width_) + "x" + std::to_string(height_));
  Image image(width_, height_);
  for (int y = 0; y < height_; ++y)
    for (int x = 0; x < width_; ++x) {
      const float* p = &rgba[(static_cast<std::size_t>(height_ - 1 - y) * width_ + x) * 4];
      image.at(x, y) = glm::vec4(p[0], p[1], p[2], p[3]);
    }
  return image;
}

std::vector<float> OffscreenTarget::read_depth() const {
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_.id());
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  std::vector<float> gl_rows(static_cast<std::size_t>(width_) * height_);
  glReadPixels(0, 0, width_, height_, GL_DEPTH_COMPONENT, GL_FLOAT, gl_rows.data());
  check("read back depth " + std::to_string(width_) + "x" + std::to_string(height_));
  std::vector<float> depth(gl_rows.size());
  for (int y = 0; y < height_; ++y)
    std::copy_n(&gl_rows[static_cast<std::size_t>(height_ - 1 - y) * width_], width_,
                &depth[static_cast<std::size_t>(y) * width_]);
  return depth;
}

}  // namespace hvr::gl
