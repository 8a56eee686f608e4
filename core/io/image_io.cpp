// Image files through OpenImageIO: PNG (8-bit) and TIFF (16-bit) hold straight alpha, EXR holds
// float associated alpha; in memory an Image is always associated (premultiplied) linear RGBA.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>

#include "core/io/readers.h"
#include "core/io/volume_io.h"

namespace hvr::io {

namespace fs = std::filesystem;

namespace {

enum class ImageFormat { kPng, kTiff, kExr };

ImageFormat image_format(const fs::path& path) {
  const std::string ext = detail::to_lower(path.extension().string());
  if (ext == ".png") return ImageFormat::kPng;
  if (ext == ".tif" || ext == ".tiff") return ImageFormat::kTiff;
  if (ext == ".exr") return ImageFormat::kExr;
  detail::fail(path, "unknown image format (expected .png, .tif, .tiff or .exr)");
}

// Quantising is where [0, 1] is enforced: an 8/16-bit code has no other values. NaN (which no
// renderer may produce) becomes 0 rather than undefined behaviour.
template <class T>
T quantise(float v) {
  constexpr float kMax = static_cast<float>(std::numeric_limits<T>::max());
  if (!(v > 0.0f)) return 0;
  if (v >= 1.0f) return std::numeric_limits<T>::max();
  return static_cast<T>(std::lround(v * kMax));
}

// Straight (unassociated) colour: associated rgb / a. Where a == 0 the colour is kept as it is:
// straight alpha cannot represent it, and it multiplies back to 0 on read either way.
glm::vec4 straight(const glm::vec4& p) {
  if (p.a > 0.0f) return glm::vec4(glm::vec3(p) / p.a, p.a);
  return p;
}

template <class T>
std::vector<T> quantised_straight(const Image& image) {
  std::vector<T> out;
  out.reserve(image.pixels().size() * 4);
  for (const glm::vec4& p : image.pixels()) {
    const glm::vec4 s = straight(p);
    for (int c = 0; c < 4; ++c) out.push_back(quantise<T>(s[c]));
  }
  return out;
}

}  // namespace

void write_image(const Image& image, const fs::path& path) {
  const ImageFormat format = image_format(path);
  HVR_CHECK(image.width() > 0 && image.height() > 0);
  OIIO::TypeDesc type = OIIO::TypeDesc::FLOAT;
  std::vector<std::uint8_t> pixels8;
  std::vector<std::uint16_t> pixels16;
  const void* data = image.pixels().data();  // glm::vec4 is 4 packed floats
  static_assert(sizeof(glm::vec4) == 4 * sizeof(float));
  if (format == ImageFormat::kPng) {
    type = OIIO::TypeDesc::UINT8;
    pixels8 = quantised_straight<std::uint8_t>(image);
    data = pixels8.data();
  } else if (format == ImageFormat::kTiff) {
    type = OIIO::TypeDesc::UINT16;
    pixels16 = quantised_straight<std::uint16_t>(image);
    data = pixels16.data();
  }
  OIIO::ImageSpec spec(image.width(), image.height(), 4, type);
  spec.alpha_channel = 3;
  // The pixels are already straight: OIIO must not divide by alpha again.
  if (format != ImageFormat::kExr) spec.attribute("oiio:UnassociatedAlpha", 1);

  detail::write_atomically(path, true, [&](const fs::path& temp) {
    auto out = OIIO::ImageOutput::create(temp.string());
    if (!out) detail::write_failed(path, "OpenImageIO: " + OIIO::geterror());
    if (!out->open(temp.string(), spec) || !out->write_image(type, data) || !out->close()) {
      std::string message = out->geterror();
      std::replace(message.begin(), message.end(), '\n', ' ');
      detail::write_failed(path, "OpenImageIO: " + message);
    }
  });
}

Image read_image(const fs::path& path) {
  const ImageFormat format = image_format(path);
  detail::require_file(path, path, "");
  OIIO::ImageSpec config;
  // Ask for the stored straight values; premultiplying here keeps the rule in one place.
  if (format != ImageFormat::kExr) config.attribute("oiio:UnassociatedAlpha", 1);
  auto in = OIIO::ImageInput::open(path.string(), &config);
  if (!in) {
    std::string message = OIIO::geterror();
    std::replace(message.begin(), message.end(), '\n', ' ');
    detail::fail(path, "cannot read image: ", message);
  }
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.deep) detail::fail(path, "deep images are not supported");
  if (spec.nchannels < 1 || spec.nchannels > 4) {
    detail::fail(path, spec.nchannels, " channels; expected 1 (grey), 2 (grey, alpha), 3 (RGB) or 4 (RGBA)");
  }
  if (spec.width < 1 || spec.height < 1 || spec.depth != 1) {
    detail::fail(path, "image size ", spec.width, "x", spec.height, "x", spec.depth, " is not 2-D");
  }
  // The header's size is checked before the float buffer it implies (16 bytes a pixel) exists.
  constexpr std::int64_t kMaxPixels = std::int64_t{1} << 28;
  if (spec.width > kMaxVolumeExtent || spec.height > kMaxVolumeExtent ||
      std::int64_t{spec.width} * spec.height > kMaxPixels) {
    detail::fail(path, "image size ", spec.width, "x", spec.height, " is over the limit of ", kMaxVolumeExtent,
                 " a side and ", kMaxPixels, " pixels");
  }
  const int channels = spec.nchannels;
  const int alpha = spec.alpha_channel >= 0 ? spec.alpha_channel : (channels == 2 || channels == 4 ? channels - 1 : -1);
  // PNG is straight by definition; TIFF says so per file (EXTRASAMPLES), which OIIO reports.
  const bool straight_alpha =
      alpha >= 0 && (format == ImageFormat::kPng || spec.get_int_attribute("oiio:UnassociatedAlpha", 0) != 0);

  const std::size_t count = static_cast<std::size_t>(spec.width) * spec.height;
  std::vector<float> values(count * channels);
  if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, values.data())) {
    std::string message = in->geterror();
    std::replace(message.begin(), message.end(), '\n', ' ');
    detail::fail(path, "cannot read image: ", message);
  }
  Image image(spec.width, spec.height);
  for (std::size_t i = 0; i < count; ++i) {
    const float* v = values.data() + i * channels;
    glm::vec4 p;
    if (channels <= 2) {
      p = glm::vec4(v[0], v[0], v[0], 1.0f);
    } else {
      p = glm::vec4(v[0], v[1], v[2], 1.0f);
    }
    if (alpha >= 0) p.a = v[alpha];
    if (straight_alpha) p = glm::vec4(glm::vec3(p) * p.a, p.a);
    image.pixels()[i] = p;
  }
  return image;
}

}  // namespace hvr::io
