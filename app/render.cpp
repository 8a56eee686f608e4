// hvr render: one scene, one method, one image (plus optional timing and statistics).
#include <cstdio>
#include <iostream>

#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/io/volume_io.h"

namespace hvr::app {

void add_render_command(CLI::App& app) {
  struct Args {
    std::string scene, output, method, help_method;
    std::vector<std::string> sets;
    int threads = 0, frames = 1;
    bool stats = false, preview = false;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("render", "Render a scene with one method");
  cmd->add_option("scene", args->scene, "Scene JSON file, or a .hvrl file (omit for the built-in Marschner–Lobb scene)");
  cmd->add_option("-o,--output", args->output, "Output image (.png 8-bit, .tif 16-bit, .exr float)");
  cmd->add_option("--method", args->method, "Method name (overrides the scene's method.name)");
  cmd->add_option("--set", args->sets, "Override a scene key: key.path=value (JSON value); repeatable")
      ->allow_extra_args(false);
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_option("--frames", args->frames, "Timed frames (after 2 warm-ups when > 1); median reported")
      ->check(CLI::Range(1, 1000));
  cmd->add_flag("--stats", args->stats, "Print frame statistics as JSON on stdout");
  cmd->add_option("--help-method", args->help_method, "Describe a method's options and exit");
  cmd->add_flag("--preview", args->preview, ".hvrl: render from the positions alone (gradients estimated, no gradient blocks read)");
  cmd->callback([args] {
    if (!args->help_method.empty()) {
      std::cout << args->help_method << ":\n" << method_help(args->help_method);
      return;
    }
    if (args->output.empty() && !args->stats) throw InputError("render: give -o OUTPUT or --stats");
    if (std::filesystem::path(args->scene).extension() == ".hvrl") {
      render_packed(args->scene, args->output, args->sets, args->method, args->threads, args->frames, args->stats, args->preview);
      return;
    }
    if (args->preview) throw InputError("render: --preview is for .hvrl files");
    Scene scene = load_scene_or_default(args->scene, args->sets);
    if (!args->method.empty()) scene.method_name = args->method;
    const int warmups = args->frames > 1 ? 2 : 0;
    TimedRender r = render_timed(scene, scene.method_name, scene.method_options, args->threads, args->frames, warmups);
    if (r.image.non_finite_count() != 0)
      throw RuntimeError(scene.method_name + ": produced " + std::to_string(r.image.non_finite_count()) +
                         " non-finite pixels (a bug; nothing written)");
    if (!args->output.empty()) io::write_image(r.image, args->output);
    if (args->stats) {
      nlohmann::json phases = nlohmann::json::object(), prepared = nlohmann::json::object();
      for (const auto& [name, ms] : r.stats.phases_ms) phases[name] = ms;
      for (const auto& [name, value] : r.prepare_stats) prepared[name] = value;
      const View v = scene.view();
      nlohmann::json j = {{"method", scene.method_name},
                          {"prepare_ms", r.prepare_ms},
                          {"prepare", prepared},
                          {"frame_ms_median", r.median_ms},
                          {"frame_ms", r.frame_ms},
                          {"phases_ms", phases},
                          {"samples", r.stats.samples},
                          {"voxels", r.stats.voxels},
                          {"rays", r.stats.rays},
                          {"fragments", r.stats.fragments},
                          {"slices", r.stats.slices},
                          {"width", v.width},
                          {"height", v.height},
                          {"view", {{"eye", {v.eye.x, v.eye.y, v.eye.z}},
                                    {"forward", {v.forward.x, v.forward.y, v.forward.z}},
                                    {"up", {v.up.x, v.up.y, v.up.z}},
                                    {"half_height", v.half_height},
                                    {"projection", v.projection == Projection::kOrthographic ? "orthographic" : "perspective"}}}};
      std::cout << j.dump() << "\n";
    }
  });
}

}  // namespace hvr::app
