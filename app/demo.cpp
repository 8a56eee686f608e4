// hvr demo: the built-in Marschner–Lobb phantom through every method and quality setting,
// measured against the analytic ground truth: images, a contact sheet and a table.
#include <cstdio>
#include <filesystem>
#include <optional>
#include <iostream>

#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/io/volume_io.h"
#include "gl/errors.h"

namespace hvr::app {

namespace {

// Box-filtered downsample by an integer factor (for the contact sheet).
Image downsample(const Image& in, int factor) {
  Image out(in.width() / factor, in.height() / factor);
  for (int y = 0; y < out.height(); ++y)
    for (int x = 0; x < out.width(); ++x) {
      glm::vec4 s(0.0f);
      for (int j = 0; j < factor; ++j)
        for (int i = 0; i < factor; ++i) s += in.at(x * factor + i, y * factor + j);
      out.at(x, y) = s / static_cast<float>(factor * factor);
    }
  return out;
}

Image contact_sheet(const std::vector<Image>& images, int columns) {
  const int w = images.front().width(), h = images.front().height(), gap = 4;
  const int rows = (static_cast<int>(images.size()) + columns - 1) / columns;
  Image sheet(columns * (w + gap) + gap, rows * (h + gap) + gap, glm::vec4(0.25f, 0.25f, 0.25f, 1.0f));
  for (std::size_t n = 0; n < images.size(); ++n) {
    const int ox = gap + static_cast<int>(n % columns) * (w + gap), oy = gap + static_cast<int>(n / columns) * (h + gap);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const glm::vec4 p = images[n].at(x, y);
        sheet.at(ox + x, oy + y) = glm::vec4(glm::vec3(p), 1.0f);  // over black, opaque
      }
  }
  return sheet;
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
    // Three modes of the same phantom; DVR is the speed-versus-error sweep.
    const std::vector<Case> cases = {
        {"dvr", "dvr", nlohmann::json::object()},
        {"mip", "mip", nlohmann::json::object()},
        {"iso", "iso", {{"iso", {{"value", 0.5}}}, {"shading", {{"model", "phong"}}}}},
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
    std::vector<Image> sheet_images;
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
      io::write_image(ref.image, dir / (c.file + "_reference.png"));
      sheet_images.push_back(downsample(ref.image, std::max(1, args->image / 256)));
      std::vector<ComparisonRow> rows;
      for (std::size_t i = 0; i < settings.size(); ++i) {
        const auto& s = settings[i];
        if (s.method.starts_with("slice") && c.mode == "iso") continue;  // iso-surfaces are gl-iso's
        if ((s.method == "hybrid" || s.method == "sweep") && c.mode == "mip") continue;  // dvr and iso only
        if (s.options.contains("normals") && c.mode != "iso") continue;                 // normals are iso's
        if (s.options.contains("gradient_bits") && c.mode != "iso") continue;           // shading's
        std::optional<ComparisonRow> row = run(scene, ref, s, c.file + "_" + std::to_string(i));
        if (!row) continue;
        if (i == 2) sheet_images.push_back(downsample(row->result.image, std::max(1, args->image / 256)));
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
      io::write_image(ref.image, dir / (c.file + "_reference.png"));
      sheet_images.push_back(downsample(ref.image, std::max(1, args->image / 256)));
      std::vector<ComparisonRow> rows;
      bool tile = false;
      for (std::size_t i = 0; i < c.settings.size(); ++i) {
        const auto& s = c.settings[i];
        std::optional<ComparisonRow> row = run(scene, ref, s, c.file + "_" + std::to_string(i));
        if (!row) continue;
        if (!tile && (i == 1 || c.settings.size() <= 2)) {
          sheet_images.push_back(downsample(row->result.image, std::max(1, args->image / 256)));
          tile = true;
        }
        rows.push_back(std::move(*row));
      }
      if (!tile) sheet_images.push_back(Image(sheet_images.back().width(), sheet_images.back().height(), glm::vec4(0.0f)));
      const std::string table = format_table(rows, "tet-raycast (exact)");
      std::cout << "\n== " << c.file << " ==\n" << table;
      markdown += "\n## " + c.file + " (structured mesh phantom " + std::to_string(mesh_size) + "^3 points, " +
                  std::to_string(scene.mesh->tets.size()) + " tetrahedra)\n\n```\n" + table + "```\n";
      io::write_text_atomic(dir / (c.file + "_table.csv"), rows_to_csv(rows));
      all[c.file] = rows_to_json(rows);
    }
    if (!skipped.empty()) markdown += "\n## Skipped on this machine\n\n" + skipped;
    io::write_image(contact_sheet(sheet_images, 2), dir / "sheet.png");
    markdown += "\n`sheet.png`: one row per mode (dvr, mip, iso, mesh dvr, mesh iso); left the reference "
                "(raycast-analytic; tet-raycast for the mesh), right raycast step 0.25 (tet-slice step 0.25; "
                "tet-iso).\n";
    io::write_text_atomic(dir / "table.json", all.dump(2) + "\n");
    io::write_text_atomic(dir / "README.md", markdown);
    std::cout << "\nwrote " << (dir / "sheet.png").string() << ", tables and images in " << dir.string() << "\n";
  });
}

}  // namespace hvr::app
