// posecast: the developer tool. Inspect and validate assets, sample clips, simulate units and
// benchmark backends.
#include <iostream>

#include "commands.h"

int main(int argc, char** argv) {
  CLI::App app{"posecast: animation state machines and poses, headless"};
  app.require_subcommand(1);
  int exit_code = 0;
  posecast::tool::add_inspect_command(app, exit_code);
  posecast::tool::add_validate_command(app, exit_code);
  posecast::tool::add_sample_command(app, exit_code);
  posecast::tool::add_simulate_command(app, exit_code);
  posecast::tool::add_bench_command(app, exit_code);
  posecast::tool::add_stream_stats_command(app, exit_code);
  posecast::tool::add_import_unity_command(app, exit_code);
  posecast::tool::add_devices_command(app, exit_code);
  posecast::tool::add_parity_command(app, exit_code);
  posecast::tool::add_watch_command(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  return exit_code;
}
