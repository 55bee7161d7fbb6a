# posecastd configuration: every key with its default (posecastd --config deploy/posecastd.yaml).
# Command-line options win over these. Keys and ranges: server/service/options.h; each limit is
# explained in docs/protocol.md#limits. A test (ServiceOptions.DeployExampleConfigHoldsTheDefaults)
# keeps this file equal to the built-in defaults.

# gRPC address. A sidecar next to one game server: "127.0.0.1:50051". A shared pool: all
# interfaces, behind the pool's load balancer or service address.
listen: "0.0.0.0:50051"

# Folder of rig packages (manifests, or Unity .controller folders) loaded at start; "" = none
# (gameplay servers may still LoadRig over RPC).
rigs: ""

# World ticks per second (0.1 to 1000). Subscribers get every Nth tick (their rate_hz).
tick_hz: 30

# "cpu" or "vulkan". Where Vulkan finds no device, or loses it, the world runs on the CPU.
backend: "cpu"
# With backend vulkan: device index or name substring ("" = the best: a discrete GPU first).
device: ""
# With backend vulkan: "streamed" reads back the poses of subscribed units only; "all" the world.
gpu_readback: "streamed"
# With backend vulkan: microseconds each tick polls the GPU's fence around its expected end instead
# of blocking, for a tick up to ~0.1 ms shorter (-1 = auto: 300 on GPUs, 0 on CPU devices; 0 = block).
gpu_fence_poll_us: -1
# CPU backend worker threads (0 = every core, at most 1024).
threads: 0
# With backend cpu: "all" evaluates every unit's poses each tick (QueryPose answers for any unit);
# "streamed" only the subscribed units' where a rig's poses are memoryless (QueryPose: those only).
cpu_poses: "all"

# Wandering Fox units spawned at start (0 = none) and their rig ("" = assets/fox/rig.json).
demo: 0
demo_rig: ""

# Limits (docs/protocol.md#limits).
max_message_bytes: 4194304
max_units_per_request: 4096
max_subscribers: 256
max_event_streams: 64
history_seconds: 1.0
