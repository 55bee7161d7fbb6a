// Options of posecastd (command line, or --config with the same keys in YAML or JSON).
// No gRPC here: tests and the daemon both fill this struct.
#pragma once

#include <cstdint>
#include <string>

namespace posecast::service {

struct ServiceOptions {
  std::string listen = "0.0.0.0:50051";  // gRPC listening address; port 0 picks a free one
  std::string rigs;                      // folder of rig packages loaded at start ("" = none)
  double tick_hz = 30.0;                 // world ticks per second
  std::string backend = "cpu";           // "cpu" or "vulkan"
  std::string device;                    // --backend vulkan: device index or name substring ("" = best)
  unsigned threads = 0;                  // CPU backend worker threads; 0 = all cores
  std::uint32_t demo_units = 0;          // --demo N: N wandering Fox units
  std::string demo_rig;                  // rig manifest for --demo ("" = assets/fox/rig.json)
  std::uint32_t max_message_bytes = 4u << 20;   // largest message received
  std::uint32_t max_units_per_request = 4096;   // units per request / batch / explicit interest
  std::uint32_t max_subscribers = 256;          // concurrent Subscribe streams
  std::uint32_t max_event_streams = 64;         // concurrent StreamEvents streams
  double history_seconds = 1.0;                 // QueryPose history (at least this much)
  // --backend vulkan: which poses the GPU sends back each tick. "streamed": the units some
  // subscription's interest holds (QueryPose history keeps those); "all": the whole world.
  std::string gpu_readback = "streamed";
  // --backend cpu: which poses each tick evaluates. "all": every unit's; "streamed": where a
  // rig's poses are memoryless (local_poses_memoryless), only those of the units some
  // subscription's interest holds (QueryPose history keeps those), as the GPU does.
  std::string cpu_poses = "all";
  // --backend vulkan: how long, in microseconds, a tick's wait polls the GPU's fence around its
  // expected end instead of blocking (vk::ContextOptions::fence_poll_us): -1 (auto) 300 on GPUs
  // and 0 on CPU devices; 0 always blocks. Each tick then ends up to ~0.1 ms sooner, for about
  // this long of one core's time per tick.
  std::int32_t gpu_fence_poll_us = -1;
};

// Reads a YAML or JSON file (chosen by content: JSON if it starts with '{') holding any of the
// keys above (listen, rigs, tick_hz, backend, device, threads, demo, demo_rig, max_message_bytes,
// max_units_per_request, max_subscribers, max_event_streams, history_seconds, gpu_readback,
// cpu_poses, gpu_fence_poll_us) into `out`.
// On error returns false with a message naming the file and key; `out` is then unchanged.
bool load_config(const std::string& path, ServiceOptions& out, std::string& error);

// The rig --demo uses when demo_rig is empty: the Fox installed beside the executable
// (<prefix>/share/posecast/assets/fox/rig.json, from `cmake --install`), else the source tree's.
std::string default_demo_rig();

// Checks ranges (tick rate, limits, backend name); names the option at fault.
bool validate_options(const ServiceOptions& options, std::string& error);

}  // namespace posecast::service
