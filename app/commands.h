// The subcommands of `hvr`; each adds itself to the CLI11 app and runs from its callback.
#pragma once

#include <CLI/CLI.hpp>

namespace hvr::app {

void add_render_command(CLI::App& app);
void add_compare_command(CLI::App& app);
void add_info_command(CLI::App& app);
void add_demo_command(CLI::App& app);
void add_slice_command(CLI::App& app);
void add_pack_command(CLI::App& app);
void add_stress_command(CLI::App& app);
void add_bench_command(CLI::App& app);

// hvr render FILE.hvrl (app/pack.cpp): the file's voxel lists through shearwarp, the stored settings
// with `sets` applied; `preview` reads no gradient blocks and estimates the codes from the positions.
void render_packed(const std::string& path, const std::string& output, const std::vector<std::string>& sets,
                   const std::string& method, int threads, int frames, bool stats, bool preview);

}  // namespace hvr::app
