// hvr slice: a clip plane through the volume sampled orthogonally, filtered with the toolbox of
// 002 §4 (gl/convolution.h), written as a grey image; optionally also embedded in the scene's 3D
// view with the volume cut away in front of the plane.
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/image_filters.h"
#include "core/io/volume_io.h"
#include "gl/context.h"
#include "gl/convolution.h"

namespace hvr::app {

namespace {

std::string lower_extension(const std::string& path) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

void require_image_extension(const std::string& path, const std::string& option, bool float_only) {
  const std::string ext = lower_extension(path);
  if (float_only && ext != ".exr")
    throw InputError(option + " " + path + ": the raw response is float and signed: give a .exr file");
  if (!float_only && ext != ".png" && ext != ".tif" && ext != ".tiff" && ext != ".exr")
    throw InputError(option + " " + path + ": unknown image format (expected .png, .tif, .tiff or .exr)");
}

bool parse_double(const std::string& text, double& out) {
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  return ec == std::errc() && end == text.data() + text.size() && std::isfinite(out);
}

glm::ivec2 parse_size(const std::string& text) {
  const auto x = text.find('x');
  int w = 0, h = 0;
  const auto read = [&](std::string_view s, int& v) {
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    return !s.empty() && ec == std::errc() && end == s.data() + s.size();
  };
  if (x == std::string::npos || !read(std::string_view(text).substr(0, x), w) ||
      !read(std::string_view(text).substr(x + 1), h))
    throw InputError("--size \"" + text + "\": expected WxH, e.g. 256x256");
  if (w < 1 || h < 1 || w > gl::kMaxPlaneImageSide || h > gl::kMaxPlaneImageSide)
    throw InputError("--size \"" + text + "\": each side must be in 1.." + std::to_string(gl::kMaxPlaneImageSide));
  return {w, h};
}

gl::GreyRange parse_range(const std::string& text) {
  const auto comma = text.find(',');
  double lo = 0.0, hi = 0.0;
  if (comma == std::string::npos || !parse_double(text.substr(0, comma), lo) ||
      !parse_double(text.substr(comma + 1), hi))
    throw InputError("--range \"" + text + "\": expected LO,HI (two finite numbers)");
  if (!(lo < hi)) throw InputError("--range \"" + text + "\": LO must be below HI");
  return {static_cast<float>(lo), static_cast<float>(hi)};
}

}  // namespace

void add_slice_command(CLI::App& app) {
  struct Args {
    std::string scene, output, raw, embed, plane, size, filter = "none", range;
    std::vector<std::string> sets;
    double sigma = 1.0, threshold = 0.0;
    int radius = 1;
    bool zero_crossings = false;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("slice", "Sample a clip plane through the volume, filter it, write it (002 §4)");
  cmd->add_option("scene", args->scene, "Scene JSON file (omit for the built-in Marschner–Lobb scene)");
  cmd->add_option("--plane", args->plane,
                  "x=F, y=F or z=F (F in [0, 1] across the domain box, normal +axis), or px,py,pz,nx,ny,nz "
                  "(world point and normal); the image is seen from the normal's side")
      ->required();
  cmd->add_option("-o,--output", args->output,
                  "The filtered plane as grey (.png 8-bit, .tif 16-bit, .exr); "
                  "alpha 0 outside the volume");
  cmd->add_option("--raw", args->raw,
                  "The filter response itself, float (.exr; alpha: 1 inside the volume, 0 outside)");
  cmd->add_option("--embed", args->embed,
                  "The scene's 3D view (slice3d) cut open in front of the plane, "
                  "the filtered plane drawn on the cut");
  cmd->add_option("--size", args->size, "Plane image WxH (default: one pixel per smallest voxel spacing)");
  cmd->add_option("--filter", args->filter, "none (default), sobel, median, laplacian, log, blur, box");
  auto* sigma = cmd->add_option("--sigma", args->sigma, "blur, log: Gaussian sigma in pixels (default 1, at most 16)");
  auto* radius =
      cmd->add_option("--radius", args->radius, "median: 1 (3x3, default) or 2 (5x5); box: half width (1..48)");
  cmd->add_flag("--zero-crossings", args->zero_crossings, "laplacian, log: mark the response's zero crossings");
  auto* threshold = cmd->add_option("--threshold", args->threshold,
                                    "--zero-crossings: least response step across a marked crossing (default 0)");
  cmd->add_option("--range", args->range,
                  "LO,HI: response mapped to grey 0..1 (default: automatic, see docs/convolution.md)");
  cmd->add_option("--set", args->sets, "Override a scene key: key.path=value (JSON value); repeatable")
      ->allow_extra_args(false);
  cmd->callback([args, sigma, radius, threshold] {
    if (args->output.empty() && args->raw.empty() && args->embed.empty())
      throw InputError("slice: give -o OUTPUT, --raw OUTPUT.exr or --embed OUTPUT");
    if (!args->output.empty()) require_image_extension(args->output, "-o", false);
    if (!args->raw.empty()) require_image_extension(args->raw, "--raw", true);
    if (!args->embed.empty()) require_image_extension(args->embed, "--embed", false);
    FilterSpec spec;
    spec.kind = parse_filter_kind(args->filter, "--filter");
    const std::string name(to_string(spec.kind));
    if (sigma->count() > 0 && spec.kind != FilterKind::kBlur && spec.kind != FilterKind::kLog)
      throw InputError("--sigma: filter " + name + " has no sigma (blur and log do)");
    if (radius->count() > 0 && spec.kind != FilterKind::kMedian && spec.kind != FilterKind::kBox)
      throw InputError("--radius: filter " + name + " has no radius (median and box do)");
    if (threshold->count() > 0 && !args->zero_crossings)
      throw InputError("--threshold: applies to --zero-crossings only");
    spec.sigma = args->sigma;
    spec.radius = args->radius;
    spec.zero_crossings = args->zero_crossings;
    spec.threshold = static_cast<float>(args->threshold);
    validate(spec, "--filter " + name);
    const std::optional<glm::ivec2> size = args->size.empty() ? std::nullopt : std::optional(parse_size(args->size));
    const bool user_range = !args->range.empty();
    const gl::GreyRange range = user_range ? parse_range(args->range) : gl::GreyRange{};

    const Scene scene = load_scene_or_default(args->scene, args->sets);
    if (!scene.volume)
      throw InputError(scene.file + ": slice samples volumes, and the scene has a mesh (give \"volume\")");
    if (!args->embed.empty() && scene.clip)
      throw InputError(scene.file +
                       ": clip: --embed cuts the volume open with its own clip geometry, and the scene "
                       "already has one (remove \"clip\" or leave out --embed)");
    const Volume& volume = *scene.volume;
    const gl::SlicePlane plane = gl::parse_plane(args->plane, volume.world_min(), volume.world_max(), "--plane");
    const gl::PlaneGrid grid = gl::make_plane_grid(plane, volume, size, "--plane");
    // The cut is checked before any GL work, so a view along the plane fails fast.
    const View view = scene.view();
    std::optional<ClipGeometry> cut;
    if (!args->embed.empty()) cut = gl::front_cut(plane, view, volume);

    gl::PlaneConvolver convolver(gl::parse_context_kind(gl_backend()));
    convolver.prepare(scene);
    FrameStats stats;
    const GreyImage response = convolver.sample_and_filter(grid, spec, stats);
    const std::vector<std::uint8_t> mask = gl::plane_mask(grid, volume);
    const gl::GreyRange grey = user_range ? range : gl::auto_range(response, mask, spec);

    // Everything is made before anything is written, so a failure leaves no partial set of outputs.
    std::optional<Image> embedded;
    if (cut) {
      Scene cut_scene = scene;
      cut_scene.clip = std::move(cut);
      MethodOptions options;
      options.json = scene.method_name == "slice3d" ? scene.method_options : nlohmann::json::object();
      options.file = scene.file;
      options.gl = gl_backend();
      auto renderer = make_renderer("slice3d", options);
      renderer->prepare(cut_scene);
      FrameStats view_stats;
      embedded = gl::embed_plane(renderer->render(view, view_stats), view, grid, volume, response, grey);
      if (embedded->non_finite_count() != 0)
        throw RuntimeError("slice: the embedded view has " + std::to_string(embedded->non_finite_count()) +
                           " non-finite pixels (a bug; nothing written)");
    }
    if (!args->output.empty()) io::write_image(gl::to_display(response, mask, grey), args->output);
    if (!args->raw.empty()) {
      Image raw(grid.width, grid.height);
      for (int y = 0; y < grid.height; ++y)
        for (int x = 0; x < grid.width; ++x)
          raw.at(x, y) = glm::vec4(glm::vec3(response.at(x, y)), mask[response.index(x, y)] != 0 ? 1.0f : 0.0f);
      io::write_image(raw, args->raw);
    }
    if (embedded) io::write_image(*embedded, args->embed);
    std::printf("slice: %dx%d pixels, %g world units apart; filter %s; grey 0..1 = response %g..%g\n", grid.width,
                grid.height, grid.pixel_size, name.c_str(), static_cast<double>(grey.lo), static_cast<double>(grey.hi));
  });
}

}  // namespace hvr::app
