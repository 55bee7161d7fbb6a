// VulkanBackend: posecast::Backend on a Vulkan device. Per rig, the state-machine stage
// (GpuStateMachine, or the CPU reference when asked) feeds the GPU pose stage
// (GpuPoseEvaluator) inside one command buffer per rig and tick. Unit state lives on the GPU;
// WorldData is brought up to date every tick (Readback::kEverything) or only on
// sync_to_world() (Readback::kEvents: events and the subscribed units' poses per tick).
// A failed GPU operation (device loss, out of memory, or the test hook) switches the backend to
// the CPU reference for good, logs why, and computes the failed tick on the CPU.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/runtime/backend.h"
#include "core/runtime/cpu/cpu_backend.h"
#include "core/runtime/cpu/pose_stage.h"
#include "vulkan/gpu_pose_evaluator.h"
#include "vulkan/unit_edits.h"
#include "vulkan/vulkan_context.h"

namespace posecast {
class ThreadPool;
}

namespace posecast::vk {

class GpuStateMachine;
struct GpuStateMachinePipelines;

enum class StateMachineStage : std::uint8_t {
  kGpu,  // shaders/state_machine.comp
  kCpu,  // cpu::update_state_machines on the host, contributors uploaded each tick
};

enum class Readback : std::uint8_t {
  kEverything,  // after every tick WorldData holds all state and poses (World getters are exact)
  kEvents,      // per tick only fired events and the subscribed units' poses come back
};

struct VulkanBackendOptions {
  std::string device_selector;  // see ContextOptions (used when the backend creates its context)
  bool validation = false;      // ditto
  bool shader_statistics = false;  // ditto (ContextOptions::shader_statistics; benchmarks)
  std::int32_t fence_poll_us = ContextOptions::kAutoFencePoll;  // ditto (ContextOptions::fence_poll_us)
  StateMachineStage state_machines = StateMachineStage::kGpu;
  Readback readback = Readback::kEvents;  // never the whole world unless asked for
  // false: state machines only (benchmarks): no pose passes and no pose buffers on the device;
  // WorldData's poses keep their last values.
  bool evaluate_poses = true;
  unsigned fallback_threads = 0;  // worker threads of the CPU backend after a fallback (0 = all)
  // Threads, the caller's included, that copy the subscribed units' poses from the readback
  // buffer into WorldData where at least kParallelReadbackUnits are subscribed (0: up to 16, as
  // the host has cores). One thread copies ~6-8 GB/s: 1,000 streamed 64-joint units cost
  // 0.75-1.1 ms per tick on the H100 hosts measured; on a 16-core GPU host 16 threads made the
  // tick of 4,000 streamed units 0.59x of 4 threads' (docs/performance.md).
  unsigned readback_threads = 0;
  // Initial size of each rig's compact event list (0: max(1024, units)); it grows, re-running the
  // tick's state-machine pass, when a tick fires more (tests use a tiny list to exercise that).
  std::uint32_t initial_event_capacity = 0;
  // The state-machine shader's workgroup size (GpuStateMachinePipelines::create; 0: the
  // POSECAST_GPU_SM_LOCAL_SIZE environment variable or the default). The same results at any size.
  std::uint32_t state_machine_local_size = 0;
  // Units created or destroyed on a live world are applied to the GPU's copies in place
  // (on_units_created); false, or POSECAST_GPU_UNIT_EDITS=0: every such edit syncs every unit
  // back and the next tick rebuilds the rig's GPU state, as before (benchmarks compare the two;
  // the same results).
  bool units_in_place = true;
  // How the pose stage is dispatched (PosePasses: kAuto is fused on GPUs and separate on CPU
  // devices); the tests run the fused pass on lavapipe with kFused.
  PosePasses pose_passes = PosePasses::kAuto;
  // Every unit's pose evaluated every tick even where nothing reads it: with the fused pass, a rig
  // whose local poses no later tick reads (local_poses_memoryless) otherwise has only its
  // subscribed units' poses evaluated each tick, and the others' at a sync (the same results;
  // GpuPoseEvaluator::evaluates_read_units_only). For benchmarks of the pose pass.
  bool evaluate_every_pose = false;
  // Where fallback reasons go; default: one line on stderr.
  std::function<void(const std::string&)> log;
};

class VulkanBackend final : public Backend {
 public:
  // Fewer subscribed units than this are copied on the calling thread (waking workers costs more).
  static constexpr std::uint32_t kParallelReadbackUnits = 128;
  // Creates its own VulkanContext from options.device_selector / validation.
  static VkExpected<std::unique_ptr<VulkanBackend>> create(VulkanBackendOptions options);
  // Runs on an existing context that outlives the backend (tests share theirs).
  static std::unique_ptr<VulkanBackend> create(VulkanContext& ctx, VulkanBackendOptions options);
  ~VulkanBackend() override;

  // "vulkan", or "cpu" once the backend has fallen back.
  std::string_view name() const override;
  void tick(WorldData& world, float dt) override;
  // Double buffering: begin_tick() records and submits the tick of every rig and returns while
  // the GPU runs it; finish_tick() waits, reads back events (and what readback asks for) and
  // brings WorldData up to date. With StateMachineStage::kCpu, begin_tick() runs the state
  // machines on the host, so their state in WorldData is already the new tick's.
  void begin_tick(WorldData& world, float dt) override;
  void finish_tick(WorldData& world) override;
  void on_world_changed(WorldData& world) override;
  void sync_to_world(WorldData& world) override;
  // Units created or destroyed on a live world: recorded, and applied to the GPU's copies at the
  // next tick or sync (moves on the device, the new units' rows from WorldData), without a sync
  // of the other units or a rebuild. A unit created beyond the buffers' room first moves the
  // rig into larger ones on the device (twice the room, or RigInstances::reserved_units); where
  // they cannot be had, the world is synced and the rig rebuilt from it.
  void before_units_change(WorldData& world, std::uint32_t rig, std::uint32_t units_after) override;
  void on_units_created(WorldData& world, std::uint32_t rig, std::uint32_t first, std::uint32_t count) override;
  void on_unit_destroyed(WorldData& world, std::uint32_t rig, std::uint32_t slot, std::uint32_t last) override;

  // What the backend did to keep its GPU copies in step with WorldData, since creation.
  struct Stats {
    std::uint64_t rebuilds = 0;    // a rig's GPU copies created from WorldData (first tick, new rig, switch)
    std::uint64_t regrows = 0;     // a rig's GPU copies moved into larger buffers on the device
    std::uint64_t unit_edits = 0;  // a rig's unit edits applied in place
    std::uint64_t downloads = 0;   // every unit's state copied back into WorldData (sync_to_world)
  };
  const Stats& stats() const { return stats_; }
  bool units_in_place() const { return options_.units_in_place; }

  bool fell_back() const { return fell_back_; }
  const std::string& fallback_reason() const { return fallback_reason_; }

  // Readback::kEvents: the slots of rig `rig` whose local/model/skinning poses are copied into
  // WorldData every tick (the units a client subscribes to); duplicates count once. After a
  // fallback, the CPU backend evaluates only theirs where the rig's poses are memoryless.
  void subscribe(std::uint32_t rig, std::span<const std::uint32_t> slots) override;

  // Test hook: called before each GPU step with its name ("resync", "tick", "finish", "sync",
  // "grow": larger buffers for created units); a result
  // other than VK_SUCCESS is treated as if that step had failed with it.
  using FailureHook = std::function<VkResult(std::string_view step)>;
  void set_failure_hook(FailureHook hook) { failure_hook_ = std::move(hook); }

  // GPU time per pass of rig `rig` in the last tick (timestamp queries; empty without them).
  std::vector<PassTiming> timings(std::uint32_t rig) const;
  // Where the host's wait for rig `rig`'s last tick went (GpuPoseEvaluator::latency).
  std::optional<SubmissionLatency> submission_latency(std::uint32_t rig) const;
  // Workgroups per dispatch of rig `rig`'s fused pose pass (GpuPoseEvaluator::fused_workgroup_cap;
  // 0: not fused, or one workgroup per group of units), for benchmark records.
  std::uint32_t fused_workgroup_cap(std::uint32_t rig) const;
  // Which pose shaders rig `rig` runs, for benchmark records: `shader` "pose_one_layer",
  // "pose_fused" or "separate" (empty: no pose evaluator), its workgroup size where fused, and
  // whether the read units' matrices after the one-layer pass come from pose_fused.comp over
  // their list (GpuPoseEvaluator::list_matrices_pass) rather than the hierarchy and skinning passes,
  // and the one-layer pass's modes per property (GpuPoseEvaluator::one_layer_property_modes).
  struct PosePassForm {
    const char* shader = "";
    std::uint32_t local_size = 0;
    bool list_matrices = false;
    std::uint32_t property_modes = 0;
  };
  PosePassForm pose_pass_form(std::uint32_t rig) const;
  // Whether rig `rig`'s ticks evaluate only its read-back units' poses
  // (GpuPoseEvaluator::evaluates_read_units_only), for benchmark records.
  bool poses_of_read_units_only(std::uint32_t rig) const;
  // The state-machine shader's workgroup size (GpuStateMachinePipelines::local_size; 0: the state
  // machines run on the CPU or no rig has been added yet), for benchmark records.
  std::uint32_t state_machine_local_size() const;
  // Whether the state-machine shader divides with the built-in `/` instead of the correctly
  // rounded search (GpuStateMachinePipelines::builtin_division; false where no GPU state machines run).
  bool state_machine_builtin_division() const;
  // How often rig `rig`'s event list overflowed and its state-machine pass was re-run.
  std::uint32_t event_overflow_reruns(std::uint32_t rig) const;
  // Entries rig `rig`'s event list holds (it grows on overflow).
  std::uint32_t event_capacity(std::uint32_t rig) const;

  const VulkanContext& context() const { return *ctx_; }

 private:
  struct RigGpu;
  VulkanBackend(std::unique_ptr<VulkanContext> owned, VulkanContext& ctx, VulkanBackendOptions options);
  VkStatus hook(std::string_view step) const;
  VkStatus resync(WorldData& world);
  VkStatus build_rig(RigGpu& g, std::uint32_t units, std::uint32_t capacity);
  VkStatus build_copies(const RigGpu& g, std::uint32_t units, std::uint32_t capacity,
                        std::unique_ptr<GpuPoseEvaluator>& pose, std::unique_ptr<GpuStateMachine>& sm);
  VkStatus grow_rig(RigGpu& g, std::uint32_t capacity);
  static void set_units(RigGpu& g, std::uint32_t units);
  RigGpu* edit_target(WorldData& world, std::uint32_t rig);
  VkStatus apply_unit_edits(WorldData& world);
  VkStatus begin_rig(std::size_t index, RigGpu& g, RigInstances& r, float dt);
  VkStatus finish_rig(RigGpu& g, RigInstances& r);
  void recover(WorldData& world, const VkStatus& why);
  void wait_idle() const;
  ThreadPool* readback_pool();  // null where one thread copies (readback_threads 1, one core)
  VkStatus download(WorldData& world);
  void fall_back(const VkStatus& why);
  void log(const std::string& line) const;

  std::unique_ptr<VulkanContext> owned_ctx_;
  VulkanContext* ctx_;
  VulkanBackendOptions options_;
  std::vector<std::unique_ptr<RigGpu>> rigs_;  // parallel to WorldData::rigs
  std::shared_ptr<const GpuStateMachinePipelines> sm_pipelines_;  // compiled once per backend
  bool dirty_ = true;        // WorldData changed: GPU copies must be rebuilt / re-uploaded
  bool host_stale_ = false;  // the GPU holds state WorldData lacks (Readback::kEvents)
  bool fell_back_ = false;
  bool in_flight_ = false;                 // between begin_tick and finish_tick
  float tick_dt_ = 0.0f;                   // dt of the tick in flight
  std::vector<unsigned char> tick_started_;  // per rig: handled by the GPU in the tick in flight
  std::string fallback_reason_;
  std::unique_ptr<CpuBackend> cpu_;  // created on fallback
  std::unique_ptr<ThreadPool> readback_pool_;  // created when enough units are subscribed
  FailureHook failure_hook_;
  std::vector<std::vector<std::uint32_t>> subscribed_;  // per rig, Readback::kEvents
  cpu::PoseScratch scratch_;
  Stats stats_;
  std::vector<std::uint32_t> host_slots_;  // apply_unit_edits' scratch
};

}  // namespace posecast::vk
