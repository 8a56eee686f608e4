// hvr: the command line. Exit codes: 0 success, 1 runtime failure, 2 bad input.
#include <cstdio>
#include <exception>

#include "app/commands.h"
#include "app/common.h"
#include "core/errors.h"
#include "core/io/volume_io.h"
#include "core/memory_budget.h"

int main(int argc, char** argv) {
  hvr::io::remove_partial_files_on_signals();
  CLI::App app{"hvr — headless hybrid volume renderer: every method, one scene, one reference"};
  app.require_subcommand(1);
  app.add_option("--gl", hvr::app::gl_backend(), "OpenGL context for GL methods: auto (EGL, then OSMesa), egl, osmesa")
      ->check(CLI::IsMember({"auto", "egl", "osmesa"}));
  app.add_option_function<std::string>(
         "--memory-budget",
         [](const std::string& v) { hvr::set_memory_budget(hvr::parse_memory_size(v, "--memory-budget")); },
         "Largest allocation sized by input (bytes, K/M/G suffix; default HVR_MEMORY_BUDGET or half the RAM)");
  app.fallthrough();  // so that `hvr render ... --gl egl` reaches the options above
  hvr::app::register_all_methods();
  hvr::app::add_render_command(app);
  hvr::app::add_compare_command(app);
  hvr::app::add_info_command(app);
  hvr::app::add_demo_command(app);
  hvr::app::add_pack_command(app);
  hvr::app::add_slice_command(app);
  hvr::app::add_stress_command(app);
  hvr::app::add_bench_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::fprintf(stderr, "hvr: %s\n", e.what());
    return 2;
  } catch (const hvr::InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "hvr: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
