// posecastd: the posecast animation server. Gameplay servers drive it over gRPC (Control);
// thin clients subscribe to pose streams (Stream). docs/protocol.md.
#include <CLI/CLI.hpp>

#include <csignal>
#include <cstdio>
#include <iostream>

#include "service/engine.h"
#include "service/options.h"
#include "service/server.h"

int main(int argc, char** argv) {
  using posecast::service::ServiceOptions;
  CLI::App app{"posecastd: headless animation server (gRPC)"};
  ServiceOptions o;
  std::string config;
  app.add_option("--config", config, "YAML or JSON file with the same keys (command-line options override it)");
  app.add_option("--listen", o.listen, "address to listen on (port 0: any free port)");
  app.add_option("--rigs", o.rigs, "folder of rig packages (or one rig manifest) loaded at start");
  app.add_option("--tick-hz", o.tick_hz, "world ticks per second");
  app.add_option("--backend", o.backend, "cpu or vulkan");
  app.add_option("--device", o.device, "with --backend vulkan: device index or name substring (see posecast devices)");
  app.add_option("--threads", o.threads, "CPU backend worker threads (0: all cores)");
  app.add_option("--demo", o.demo_units, "spawn N wandering Fox units");
  app.add_option("--demo-rig", o.demo_rig, "rig manifest for --demo (default: assets/fox/rig.json)");
  app.add_option("--max-message-bytes", o.max_message_bytes, "largest message received");
  app.add_option("--max-units-per-request", o.max_units_per_request, "units per request, batch or explicit interest");
  app.add_option("--max-subscribers", o.max_subscribers, "concurrent Subscribe streams");
  app.add_option("--max-event-streams", o.max_event_streams, "concurrent StreamEvents streams");
  app.add_option("--history-seconds", o.history_seconds, "QueryPose history");
  app.add_option("--gpu-readback", o.gpu_readback,
                 "with --backend vulkan: streamed (poses of the units subscriptions hold) or all (the whole world)");
  app.add_option("--cpu-poses", o.cpu_poses,
                 "with --backend cpu: all (every unit's poses each tick) or streamed (where a rig's poses are "
                 "memoryless, only the units subscriptions hold)");
  app.add_option("--gpu-fence-poll-us", o.gpu_fence_poll_us,
                 "with --backend vulkan: microseconds each tick polls the GPU's fence around its expected end "
                 "instead of blocking (-1: auto, 300 on GPUs and 0 on CPU devices; 0: always block)");
  // Parse once for --config, then apply the file and parse the command line again over it.
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!config.empty()) {
    ServiceOptions from_file;
    std::string error;
    if (!posecast::service::load_config(config, from_file, error)) {
      std::fprintf(stderr, "posecastd: --config %s\n", error.c_str());
      return 2;
    }
    o = from_file;
    try {
      app.parse(argc, argv);  // command-line values win
    } catch (const CLI::ParseError& e) {
      return app.exit(e);
    }
  }

  // SIGTERM / SIGINT are taken by sigwait below: block them before any thread starts.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  std::string error;
  std::unique_ptr<posecast::service::Server> server = posecast::service::Server::start(o, error);
  if (!server) {
    std::fprintf(stderr, "posecastd: %s\n", error.c_str());
    return 1;
  }
  const std::string demo = o.demo_units == 0 ? std::string()
                                             : ", demo: " + std::to_string(o.demo_units) + " units of " +
                                                   (o.demo_rig.empty() ? posecast::service::default_demo_rig() : o.demo_rig);
  std::printf("posecastd: listening on %s (port %d), %.4g Hz, backend %s%s\n", o.listen.c_str(), server->port(), o.tick_hz,
              o.backend.c_str(), demo.c_str());
  std::fflush(stdout);
  int sig = 0;
  sigwait(&signals, &sig);
  std::printf("posecastd: %s, shutting down\n", sig == SIGTERM ? "SIGTERM" : "SIGINT");
  std::fflush(stdout);
  server->shutdown();
  std::printf("posecastd: stopped\n");
  return 0;
}
