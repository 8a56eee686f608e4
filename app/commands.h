// The subcommands of `hvr`; each adds itself to the CLI11 app and runs from its callback.
#pragma once

#include <CLI/CLI.hpp>

namespace hvr::app {

void add_render_command(CLI::App& app);
void add_compare_command(CLI::App& app);
void add_info_command(CLI::App& app);
void add_demo_command(CLI::App& app);

}  // namespace hvr::app
