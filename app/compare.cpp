// hvr compare: render a scene with several methods and measure each against the reference.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/io/volume_io.h"

namespace hvr::app {

namespace {
std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, ','))
    if (!item.empty()) out.push_back(item);
  return out;
}
}  // namespace

void add_compare_command(CLI::App& app) {
  struct Args {
    std::string scene, methods, reference, output;
    std::vector<std::string> sets;
    double reference_step = 0.0;
    int threads = 0, frames = 3;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("compare", "Render with each method and measure against the reference");
  cmd->add_option("scene", args->scene, "Scene JSON file (omit for the built-in Marschner–Lobb scene)");
  cmd->add_option("--methods", args->methods,
                  "Comma-separated methods (default: raycast; mip: raycast,shearwarp,mipcells; lmip, dmip: raycast,shearwarp;\n"
                  "for a mesh scene tet-slice, or tet-iso in iso mode)");
  cmd->add_option("--reference", args->reference,
                  "Reference method (default: raycast-analytic for phantoms, else raycast at a fine step; "
                  "tet-raycast for mesh scenes)");
  cmd->add_option("--reference-step", args->reference_step, "Reference step in reference lengths (default 0.05)")
      ->check(CLI::Range(1e-3, 1.0));
  cmd->add_option("--set", args->sets, "Override a scene key: key.path=value; repeatable")->allow_extra_args(false);
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_option("--frames", args->frames, "Timed frames per method (after 2 warm-ups)")->check(CLI::Range(1, 1000));
  cmd->add_option("-o,--output", args->output, "Folder for the images, table.csv and table.json");
  cmd->callback([args] {
    const Scene scene = load_scene_or_default(args->scene, args->sets);
    std::string reference = args->reference;
    const bool mesh = scene.mesh != nullptr;
    if (reference.empty()) reference = mesh ? "tet-raycast" : scene.analytic ? "raycast-analytic" : "raycast";
    std::string methods = args->methods;
    if (methods.empty()) {
      // The MIP family by default for its modes, so that a MIP scene is compared across methods.
      if (mesh) methods = scene.mode == Mode::kIso ? "tet-iso" : "tet-slice";
      else if (scene.mode == Mode::kMip) methods = "raycast,shearwarp,mipcells";
      else if (scene.mode == Mode::kLmip || scene.mode == Mode::kDmip) methods = "raycast,shearwarp";
      else methods = "raycast";
    }
    // tet-raycast integrates each cell exactly and has no step; the structured casters take one.
    const bool stepped = reference != "tet-raycast";
    if (!stepped && args->reference_step > 0)
      throw InputError("--reference-step: " + reference + " integrates exactly and takes no step");
    const double ref_step = args->reference_step > 0 ? args->reference_step : 0.05;
    const nlohmann::json ref_options = stepped ? nlohmann::json{{"step", ref_step}} : nlohmann::json::object();
    const std::string ref_label = stepped ? reference + " step " + std::to_string(ref_step) : reference + " (exact)";
    std::cerr << "reference: " << ref_label << " ...\n";
    const TimedRender ref = render_timed(scene, reference, ref_options, args->threads, 1, 0);
    std::vector<ComparisonRow> rows;
    for (const auto& m : split(methods)) {
      // A method listed by name uses the scene's options when it is the scene's method.
      const nlohmann::json options = m == scene.method_name ? scene.method_options : nlohmann::json::object();
      TimedRender r = render_timed(scene, m, options, args->threads, args->frames, 2);
      ImageError e = compare_images(r.image, ref.image);
      rows.push_back({m + (options.empty() ? "" : " " + options.dump()), std::move(r), e});
    }
    std::cout << format_table(rows, ref_label);
    if (!args->output.empty()) {
      std::filesystem::create_directories(args->output);
      const std::filesystem::path dir = args->output;
      io::write_image(ref.image, dir / "reference.png");
      io::write_image(ref.image, dir / "reference.exr");
      for (std::size_t i = 0; i < rows.size(); ++i) {
        const std::string stem = std::to_string(i) + "_" + split(methods)[i];
        io::write_image(rows[i].result.image, dir / (stem + ".png"));
        io::write_image(difference_image(rows[i].result.image, ref.image), dir / (stem + "_diff_x10.png"));
      }
      io::write_text_atomic(dir / "table.csv", rows_to_csv(rows));
      io::write_text_atomic(dir / "table.json", rows_to_json(rows).dump(2) + "\n");
    }
  });
}

}  // namespace hvr::app
