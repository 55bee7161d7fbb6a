// Subcommands of the `posecast` tool. Each registers itself on the CLI11 app; the callback it
// sets stores an exit code in `exit_code`.
#pragma once

#include <CLI/CLI.hpp>
#include <filesystem>
#include <string>

namespace posecast::tool {

// A file of this repository (e.g. "assets/fox/rig.json") as a default argument: in the source tree
// the binary was built from, or, where that is not on this machine (a binary copied to a GPU
// host), relative to the working directory (the repository root there).
inline std::string repo_file(const std::string& relative) {
  std::string built = std::string(POSECAST_SOURCE_DIR) + "/" + relative;
  std::error_code ec;
  return std::filesystem::exists(built, ec) ? built : relative;
}

void add_inspect_command(CLI::App& app, int& exit_code);
void add_validate_command(CLI::App& app, int& exit_code);
void add_sample_command(CLI::App& app, int& exit_code);
void add_simulate_command(CLI::App& app, int& exit_code);
void add_bench_command(CLI::App& app, int& exit_code);
void add_stream_stats_command(CLI::App& app, int& exit_code);
void add_import_unity_command(CLI::App& app, int& exit_code);
void add_devices_command(CLI::App& app, int& exit_code);
void add_parity_command(CLI::App& app, int& exit_code);
// `posecast bench vulkan`, registered under `bench` by add_bench_command.
void add_bench_vulkan_command(CLI::App* bench, int& exit_code);
void add_watch_command(CLI::App& app, int& exit_code);

}  // namespace posecast::tool
