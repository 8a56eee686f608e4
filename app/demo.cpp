// hvr demo: the built-in Marschner–Lobb phantom through every method and quality setting,
// measured against the analytic ground truth: images, a contact sheet and a table.
#include <cstdio>
#include <filesystem>
#include <optional>
#include <iostream>

#include "app/bench_suite.h"
#include "app/commands.h"
#include "app/common.h"
#include "app/sheet.h"
#include "core/errors.h"
#include "core/io/volume_io.h"
#include "gl/errors.h"

namespace hvr::app {

namespace {

// A sheet tile: the image at 128 pixels or so, its label, and its time and error.
Tile tile_of(const Image& image, int factor, const std::string& label, const std::string& figures) {
  Tile t{downsample(image, factor), {}};
  // 6 pixels per character: wrap the label to the tile's width.
  const std::size_t per_line = static_cast<std::size_t>(std::max(1, t.image.width() / 6));
  std::string rest = label;
  while (!rest.empty() && t.lines.size() < 2) {
    std::size_t cut = rest.size() <= per_line ? rest.size() : rest.rfind(' ', per_line);
    if (cut == std::string::npos || cut == 0) cut = std::min(per_line, rest.size());
    t.lines.push_back(rest.substr(0, cut));
    rest = rest.substr(std::min(rest.size(), cut + 1));
  }
  while (t.lines.size() < 2) t.lines.emplace_back();
  t.lines.push_back(figures);
  return t;
}

std::string figures_of(const ComparisonRow& row) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.1f ms  %.2f LSB", row.result.median_ms, row.error.rmse_lsb);
  return buf;
}

}  // namespace

void add_demo_command(CLI::App& app) {
  struct Args {
    std::string output = "demo-out";
    int size = 41, image = 512, threads = 0, frames = 3;
  };
  auto args = std::make_shared<Args>();
  auto* cmd = app.add_subcommand("demo", "The built-in phantom through every method: images, sheet and table");
  cmd->add_option("-o,--output", args->output, "Output folder (default demo-out)");
  cmd->add_option("--size", args->size, "Phantom grid size per axis (default 41)")->check(CLI::Range(2, 1024));
  cmd->add_option("--image", args->image, "Image width and height (default 512)")->check(CLI::Range(16, 4096));
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")->check(CLI::Range(0, 1024));
  cmd->add_option("--frames", args->frames, "Timed frames per method (after 2 warm-ups)")->check(CLI::Range(1, 100));
  cmd->callback([args] {
    const std::filesystem::path dir = args->output;
    std::filesystem::create_directories(dir);
    struct Case {
      std::string file, mode;
      nlohmann::json extra;
    };
    // The modes of the same phantom; DVR is the speed-versus-error sweep.
    const std::vector<Case> cases = {
        {"dvr", "dvr", nlohmann::json::object()},
        {"mip", "mip", nlohmann::json::object()},
        {"iso", "iso", {{"iso", {{"value", 0.5}}}, {"shading", {{"model", "phong"}}}}},
        {"lmip", "lmip", {{"lmip", {{"threshold", 0.6}}}}},
        {"dmip", "dmip", nlohmann::json::object()},
    };
    struct Setting {
      std::string label;
      std::string method;
      nlohmann::json options;
    };
    const std::vector<Setting> settings = {
        {"raycast step 1", "raycast", {{"step", 1.0}}},
        {"raycast step 0.5", "raycast", {{"step", 0.5}}},
        {"raycast step 0.25", "raycast", {{"step", 0.25}}},
        {"raycast step 0.25 ert 0.998 ess", "raycast",
         {{"step", 0.25}, {"early_termination", 0.998}, {"empty_space_skipping", true}}},
        {"raycast step 0.1", "raycast", {{"step", 0.1}}},
        {"slice3d step 0.5 rgba8", "slice3d", {{"step", 0.5}, {"precision", "rgba8"}}},
        {"slice3d step 0.5 rgba16f", "slice3d", {{"step", 0.5}, {"precision", "rgba16f"}}},
        {"slice3d step 0.25 rgba16f", "slice3d", {{"step", 0.25}, {"precision", "rgba16f"}}},
        {"slice3d step 0.25 rgba32f", "slice3d", {{"step", 0.25}, {"precision", "rgba32f"}}},
        {"slice2d step 0.25 plain", "slice2d", {{"step", 0.25}, {"interpolate", false}}},
        {"slice2d step 0.25 interpolated", "slice2d", {{"step", 0.25}}},
        {"hybrid step 0.25", "hybrid", {{"step", 0.25}}},
        {"hybrid step 0.25 paper culling", "hybrid", {{"step", 0.25}, {"culling", "transfer_function"}}},
        {"hybrid preview", "hybrid", {{"preview", true}}},
        {"sweep step 0.25", "sweep", {{"step", 0.25}}},
        {"sweep step 0.25 cpu resampling", "sweep", {{"step", 0.25}, {"resampling", "cpu"}}},
        {"sweep step 0.25 buffer normals", "sweep", {{"step", 0.25}, {"normals", "buffer"}}},
        {"shearwarp", "shearwarp", nlohmann::json::object()},
        {"shearwarp 14-bit gradients", "shearwarp", {{"gradient_bits", 14}}},
        {"shearwarp view-set elimination", "shearwarp", {{"elimination", "view_sets"}}},
        {"mipcells", "mipcells", nlohmann::json::object()},
        {"gl-iso step 0.5 gradient", "gl-iso", {{"step", 0.5}, {"shading", "gradient"}}},
        {"gl-iso step 0.25 gradient", "gl-iso", {{"step", 0.25}, {"shading", "gradient"}}},
        {"gl-iso step 0.25 gradientless", "gl-iso", {{"step", 0.25}, {"shading", "gradientless"}}},
    };
    // Which settings draw which mode (the others refuse it: hvr render says why).
    auto applies = [](const Setting& s, const std::string& mode) {
      const bool local = mode == "lmip" || mode == "dmip";
      if (local) return (s.method == "raycast" && !s.options.contains("empty_space_skipping")) ||
                        (s.method == "shearwarp" && s.options.empty());
      if (s.method == "gl-iso") return mode == "iso";
      if (s.method == "mipcells" || s.options.contains("elimination")) return mode == "mip";
      if (s.method.starts_with("slice") && mode == "iso") return false;  // iso-surfaces are gl-iso's
      if ((s.method == "hybrid" || s.method == "sweep") && mode == "mip") return false;  // dvr and iso only
      if (s.options.contains("normals") && mode != "iso") return false;                 // normals are iso's
      if (s.options.contains("gradient_bits") && mode != "iso") return false;           // shading's
      return true;
    };
    std::string skipped;  // methods this machine cannot run (no GL context), said in the README
    // One setting against its reference: timed, checked for NaN, written with its difference image;
    // nothing when this machine has no GL context for the method (said in the README).
    auto run = [&](const Scene& scene, const TimedRender& ref, const Setting& s,
                   const std::string& stem) -> std::optional<ComparisonRow> {
      std::cerr << "demo " << stem << ": " << s.label << " ...\n";
      TimedRender r;
      try {
        r = render_timed(scene, s.method, s.options, args->threads, args->frames, 2);
      } catch (const gl::GlError& e) {
        if (skipped.find(s.method) == std::string::npos) skipped += "- " + s.method + ": " + e.what() + "\n";
        std::cerr << "demo: skipping " << s.label << ": " << e.what() << "\n";
        return std::nullopt;
      }
      if (r.image.non_finite_count() != 0) throw RuntimeError("demo: " + s.label + " produced non-finite pixels");
      ImageError e = compare_images(r.image, ref.image);
      io::write_image(r.image, dir / (stem + ".png"));
      io::write_image(difference_image(r.image, ref.image), dir / (stem + "_diff_x10.png"));
      return ComparisonRow{s.label, std::move(r), e};
    };
    std::vector<Tile> tiles;
    // The same figures as hvr bench writes them (results.csv/json/md) and its speed/error plot:
    // one curve per method, one scene per mode.
    std::vector<bench::Measurement> measured;
    bench::RunInfo run_info = bench::describe_run(args->threads);
    run_info.command = "hvr demo --size " + std::to_string(args->size) + " --image " + std::to_string(args->image) +
                       " --frames " + std::to_string(args->frames);
    run_info.frames = args->frames;
    run_info.warmups = 2;
    auto measure = [&](const std::string& scene, const Setting& s, const ComparisonRow& row) {
      // The plot labels a point "series setting": the setting is the label less its method.
      std::string setting = s.label.starts_with(s.method) ? s.label.substr(s.method.size()) : s.label;
      if (!setting.empty() && setting.front() == ' ') setting.erase(0, 1);
      measured.push_back(bench::measurement_of(scene, s.method, s.method, setting.empty() ? "default" : setting,
                                               row.result, row.error, row.result.memory_bytes));
    };
    const int factor = std::max(1, args->image / 128);
    nlohmann::json all = nlohmann::json::object();
    std::string markdown = "# hvr demo\n\nMarschner–Lobb " + std::to_string(args->size) + "^3, " +
                           std::to_string(args->image) + "^2, errors against raycast-analytic step 0.05.\n";
    for (const auto& c : cases) {
      nlohmann::json doc = default_scene_json(args->size);
      doc["mode"] = c.mode;
      doc["image"] = {{"width", args->image}, {"height", args->image}};
      for (auto it = c.extra.begin(); it != c.extra.end(); ++it) doc[it.key()] = it.value();
      const Scene scene = parse_scene(doc, "<demo " + c.file + ">", dir);
      std::cerr << "demo " << c.file << ": reference (raycast-analytic step 0.05) ...\n";
      const TimedRender ref = render_timed(scene, "raycast-analytic", {{"step", 0.05}}, args->threads, 1, 0);
      run_info.references.emplace_back(c.file, "raycast-analytic step=0.05");
      io::write_image(ref.image, dir / (c.file + "_reference.png"));
      tiles.push_back(tile_of(ref.image, factor, c.file + " reference", "raycast-analytic 0.05"));
      std::vector<ComparisonRow> rows;
      for (std::size_t i = 0; i < settings.size(); ++i) {
        const auto& s = settings[i];
        if (!applies(s, c.mode)) continue;
        std::optional<ComparisonRow> row = run(scene, ref, s, c.file + "_" + std::to_string(i));
        if (!row) continue;
        tiles.push_back(tile_of(row->result.image, factor, c.file + " " + row->label, figures_of(*row)));
        measure(c.file, s, *row);
        rows.push_back(std::move(*row));
      }
      const std::string table = format_table(rows, "raycast-analytic step 0.05");
      std::cout << "\n== " << c.file << " ==\n" << table;
      markdown += "\n## " + c.file + "\n\n```\n" + table + "```\n";
      io::write_text_atomic(dir / (c.file + "_table.csv"), rows_to_csv(rows));
      all[c.file] = rows_to_json(rows);
    }
    // The same phantom as a tetrahedral mesh (the structured mesh phantom sampling Marschner-Lobb
    // at the grid's points, six tetrahedra per cube), through the tet methods against tet-raycast.
    struct MeshCase {
      std::string file, mode;
      nlohmann::json extra;
      std::vector<Setting> settings;
    };
    const std::vector<MeshCase> mesh_cases = {
        {"mesh_dvr", "dvr", nlohmann::json::object(),
         {{"tet-slice step 0.5", "tet-slice", {{"step", 0.5}}},
          {"tet-slice step 0.25", "tet-slice", {{"step", 0.25}}},
          {"tet-slice step 0.25 rgba8", "tet-slice", {{"step", 0.25}, {"precision", "rgba8"}}}}},
        {"mesh_iso", "iso", {{"iso", {{"value", 0.5}}}, {"shading", {{"model", "phong"}}}},
         {{"tet-iso interpolated weights", "tet-iso", nlohmann::json::object()},
          {"tet-iso equal weights", "tet-iso", {{"weights", "equal"}}}}},
    };
    const int mesh_size = std::min(args->size, 25);  // 6 * 24^3 = 83k tetrahedra at most
    for (const auto& c : mesh_cases) {
      nlohmann::json doc = default_scene_json(args->size);
      doc.erase("volume");
      doc["mesh"] = {{"phantom", "structured"}, {"size", mesh_size}, {"split", 6}, {"field", "marschner-lobb"}};
      doc["mode"] = c.mode;
      doc["image"] = {{"width", args->image}, {"height", args->image}};
      for (auto it = c.extra.begin(); it != c.extra.end(); ++it) doc[it.key()] = it.value();
      const Scene scene = parse_scene(doc, "<demo " + c.file + ">", dir);
      std::cerr << "demo " << c.file << ": reference (tet-raycast) ...\n";
      const TimedRender ref = render_timed(scene, "tet-raycast", nlohmann::json::object(), args->threads, 1, 0);
      run_info.references.emplace_back(c.file, "tet-raycast (exact)");
      io::write_image(ref.image, dir / (c.file + "_reference.png"));
      tiles.push_back(tile_of(ref.image, factor, c.file + " reference", "tet-raycast (exact)"));
      std::vector<ComparisonRow> rows;
      for (std::size_t i = 0; i < c.settings.size(); ++i) {
        const auto& s = c.settings[i];
        std::optional<ComparisonRow> row = run(scene, ref, s, c.file + "_" + std::to_string(i));
        if (!row) continue;
        tiles.push_back(tile_of(row->result.image, factor, c.file + " " + row->label, figures_of(*row)));
        measure(c.file, s, *row);
        rows.push_back(std::move(*row));
      }
      const std::string table = format_table(rows, "tet-raycast (exact)");
      std::cout << "\n== " << c.file << " ==\n" << table;
      markdown += "\n## " + c.file + " (structured mesh phantom " + std::to_string(mesh_size) + "^3 points, " +
                  std::to_string(scene.mesh->tets.size()) + " tetrahedra)\n\n```\n" + table + "```\n";
      io::write_text_atomic(dir / (c.file + "_table.csv"), rows_to_csv(rows));
      all[c.file] = rows_to_json(rows);
    }
    if (!skipped.empty()) markdown += "\n## Skipped on this machine\n\n" + skipped;
    io::write_image(contact_sheet(tiles, 8), dir / "sheet.png");
    markdown += "\n`sheet.png`: one labelled tile per setting, mode by mode (each mode's reference first), with "
                "its median frame time and RMSE against the reference.\n";
    io::write_text_atomic(dir / "table.json", all.dump(2) + "\n");
    bench::write_results(dir, run_info, measured);
    const bool plotted = bench::run_plot_script(dir);
    if (plotted)
      markdown += "\n`error_vs_time_<mode>.png`: RMSE against the median frame time per mode, one curve per method, the "
                  "Pareto front highlighted; `results.csv`, `results.json` and `results.md` hold the figures as `hvr "
                  "bench` writes them.\n";
    io::write_text_atomic(dir / "README.md", markdown);
    std::cout << "\nwrote " << (dir / "sheet.png").string() << ", tables and images in " << dir.string() << "\n";
  });
}

}  // namespace hvr::app
