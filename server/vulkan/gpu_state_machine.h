// GpuStateMachine: the state-machine stage (cpu::update_state_machines) on the GPU for the units
// of one rig: shaders/state_machine.comp, one invocation per unit, a line-by-line port of
// state_machine_stage.cpp + motion_eval.cpp + blend_tree_weights.cpp. It writes the contributors
// and pose requests straight into the GpuPoseEvaluator's buffers, and records its passes into the
// evaluator's command buffer (PassRecorder), so a tick is one submission:
//   upload    - the parameter and layer-weight writes of this tick (deduplicated, last wins, P8)
//   state_machine - U2 per unit and layer; consumed triggers cleared (P7); fired events appended
//               to a compact list in host-visible memory (atomic counter + array + per-unit
//               sequence numbers), which the host reads after the fence: no copy follows
// Layer states and parameters are double buffered (read `in`, write `out`, swapped per tick), so
// an event list that overflows its capacity is regenerated exactly by re-running the pass on the
// same inputs with a larger list.
#pragma once

#include <array>
#include <compare>
#include <cstdint>
#include <map>
#include <memory>
#include <span>
#include <vector>

#include "core/bake/baked_rig.h"
#include "core/runtime/world_data.h"
#include "vulkan/gpu_pose_evaluator.h"
#include "vulkan/vulkan_context.h"

namespace posecast::vk {

// The compiled state-machine pipelines of one context, shared by all GpuStateMachines on it (the
// state_machine shader takes a while to compile on lavapipe; units come and go more often).
// The sizes of state_machine.comp's per-invocation arrays for one rig (its specialization
// constants 0..3): largest blend node, most clip leaves of one motion, deepest blend tree (frames)
// and layers. Smaller arrays keep the invocation's private memory small (see the shader).
struct StateMachineShape {
  std::uint32_t max_children = 1, max_leaves = 1, max_frames = 1, max_layers = 1;
  // baked::SM_FEATURE_* the rig uses (state_machine.comp's kFeatures). POSECAST_GPU_SM_ALL_FEATURES=1
  // compiles every feature in (the general shader: benchmarks compare the two; results are the same).
  std::uint32_t features = baked::SM_FEATURE_ALL;
  // The per-unit scratch in private memory (constants 7, 8): the rig's blend children
  // (kPrivateWeightsMax at most) and its parameters' consumed bits in 32-bit words
  // (kPrivateConsumedWordsMax at most); 0: in the blend_weights / consumed buffers, as for larger
  // rigs. POSECAST_GPU_SM_PRIVATE_SCRATCH=0 keeps both in the buffers (the same results).
  std::uint32_t private_weights = 0, private_consumed_words = 0;
  static constexpr std::uint32_t kPrivateWeightsMax = 64, kPrivateConsumedWordsMax = 4;
  // Private arrays of at most this many elements are reached through constant indices only (a
  // select per element: constant 9), larger ones by run-time index. NVIDIA's compiler keeps the
  // first in registers and puts the second in local memory: 0.96x the state-machine time of 1M
  // dense64 units on an H100, 0.92x on an H200 (docs/performance.md). POSECAST_GPU_SM_SELECT=0:
  // every array by run-time index (the same results).
  static constexpr std::uint32_t kDefaultSelectMax = 8;
  std::uint32_t select_max = kDefaultSelectMax;
  // 1 (constant 10, POSECAST_GPU_SM_LAZY_WEIGHTS=1, rigs of at most kLazyWeightsMaxNodes nodes:
  // one bit each): a blend node's child weights are computed where the update's tree walk first
  // enters it, as the CPU's push_frame, instead of every node's up front; the same results. Off by
  // default: on dense64 (two trees) it measured 1.7x the pass's time on an H200 and on an H100
  // (119 registers against 80) and 1.17x on lavapipe, 2026-12-24 (docs/performance.md).
  static constexpr std::uint32_t kLazyWeightsMaxNodes = 32;
  std::uint32_t lazy_weights = 0;
  auto operator<=>(const StateMachineShape&) const = default;
};
StateMachineShape state_machine_shape(const BakedRig& rig);
// The baked::SM_FEATURE_* bits of the controller features `rig` uses.
std::uint32_t rig_features(const BakedRig& rig);

struct GpuStateMachinePipelines {
  DescriptorSetLayout set_layout;
  PipelineLayout pipeline_layout;
  Pipeline apply_writes;
  // state_machine.comp's workgroup size (its specialization constant 4). Units are independent,
  // so the results do not depend on it; on NVIDIA it bounds the registers per invocation (65,536
  // per SM / size), which trades occupancy against spills. `local_size` 0: POSECAST_GPU_SM_LOCAL_SIZE
  // if set (benchmarks compare sizes), else kDefaultLocalSize; clamped to the device's limits.
  // 256: on the H100 (1M dense64 units, docs/performance.md) 0.93x the state-machine time of 64,
  // where the compiler takes 168 registers (128 at 256); 768 and 1,024 spill and are slower.
  static constexpr std::uint32_t kDefaultLocalSize = 256;
  std::uint32_t local_size = kDefaultLocalSize;
  // state_machine.comp's kBuiltinDivision (specialization constant 6): the update divides with
  // `/` instead of the correctly rounded search (D2), for devices whose `/` is correctly rounded
  // (llvmpipe's). POSECAST_GPU_SM_BUILTIN_DIVISION=1; off by default.
  bool builtin_division = false;
  static VkExpected<std::shared_ptr<GpuStateMachinePipelines>> create(VulkanContext& ctx, std::uint32_t local_size = 0);
  // The state_machine pipeline specialized for `shape`, compiled on first use and kept.
  VkExpected<VkPipeline> state_machine(VulkanContext& ctx, const StateMachineShape& shape) const;

 private:
  mutable std::map<StateMachineShape, Pipeline> state_machines_;
};

class GpuStateMachine final : public PassRecorder {
 public:
  // contributors / requests: the GpuPoseEvaluator's input buffers (written here, read there).
  // pipelines: shared compiled pipelines (null: compiled for this object). capacity: units the
  // per-unit buffers have room for (at least unit_count); the evaluator's capacity must be the
  // same (its buffers hold record planes of that many units; checked by their sizes).
  static VkExpected<std::unique_ptr<GpuStateMachine>> create(VulkanContext& ctx,
                                                             std::shared_ptr<const GpuStateMachinePipelines> pipelines,
                                                             std::shared_ptr<const BakedRig> rig,
                                                             std::uint32_t unit_count, const Buffer& contributors,
                                                             const Buffer& requests,
                                                             std::uint32_t initial_event_capacity = 0,
                                                             std::uint32_t capacity = 0);
  ~GpuStateMachine();

  // Replaces the units' parameters (unit_count * parameter_count) and layer states.
  VkStatus upload_state(std::span<const std::uint32_t> params, std::span<const baked::LayerState> layer_states);
  // Units created or destroyed since (as GpuPoseEvaluator::edit_units): the moves replayed on the
  // parameters and layer states, then edits.host_slots' rows copied from the host's arrays
  // (slot-indexed, as RigInstances). Call between ticks.
  VkStatus edit_units(const UnitEdits& edits, std::span<const std::uint32_t> params,
                      std::span<const baked::LayerState> layer_states);
  // `old`'s units' parameters and layer states copied into this one on the device (same rig, at
  // most capacity() units), the tick's inputs to the tick's inputs.
  VkStatus copy_units_from(const GpuStateMachine& old);
  std::uint32_t unit_count() const { return unit_count_; }
  std::uint32_t capacity() const { return capacity_; }

  // Reads them back, with the last tick's contributors and pose requests (empty spans skipped).
  VkStatus download_state(std::span<std::uint32_t> params, std::span<baked::LayerState> layer_states,
                          std::span<baked::Contributor> contributors, std::span<baked::LayerPoseRequest> requests);

  // Before recording a tick: this tick's writes (in host order) and dt. readback_state: also copy
  // the new parameters, layer states, contributors and requests back (copy_state after finish).
  VkStatus prepare(std::span<const ParameterWrite> writes, std::span<const LayerWeightWrite> weights, float dt,
                   bool readback_state);
  // Records the upload and state_machine passes (PassRecorder), ending with a barrier that makes
  // their writes visible to the pose passes and the host.
  void record(VkCommandBuffer cb) override;
  // After the submission completed: the fired events in E6 order (units ascending, each unit's in
  // the order the CPU stage appends them); swaps the double buffers.
  VkStatus finish(std::vector<baked::FiredEvent>& fired);
  // After finish(), with prepare(readback_state = true): the tick's state as the CPU holds it.
  void copy_state(std::span<std::uint32_t> params, std::span<baked::LayerState> layer_states,
                  std::span<baked::Contributor> contributors, std::span<baked::LayerPoseRequest> requests) const;

  // GPU times of "upload" and "state_machine" of the last tick (timestamps; empty without). The
  // pass writes the fired events straight into host-visible memory: no copy follows it.
  const std::vector<PassTiming>& timings() const { return timings_; }
  std::uint32_t event_capacity() const { return event_capacity_; }
  std::uint32_t overflow_reruns() const { return overflow_reruns_; }  // how often the list was too small

 private:
  explicit GpuStateMachine(VulkanContext& ctx) : ctx_(ctx) {}
  VkStatus init(std::shared_ptr<const BakedRig> rig, std::uint32_t unit_count, std::uint32_t capacity,
                const Buffer& contributors, const Buffer& requests, std::uint32_t initial_event_capacity);
  void set_unit_count(std::uint32_t units);
  std::array<UnitArray, 2> unit_arrays(std::span<const std::uint32_t> params,
                                       std::span<const baked::LayerState> layer_states) const;
  std::array<UnitArray, 2> pose_input_arrays() const;  // the evaluator's contributors, requests
  std::array<UnitArray, 4> readback_arrays() const;    // what prepare(readback_state) copies back
  friend struct GpuStateMachinePipelines;
  VkStatus grow_events(std::uint32_t capacity);
  std::uint32_t listed_events() const;  // entries of the list up to its first rank of 0
  void dispatch(VkCommandBuffer cb, VkPipeline p, std::uint32_t local_size, std::uint32_t invocations,
                std::uint32_t param_writes, std::uint32_t weight_writes);
  void record_state_machine(VkCommandBuffer cb);
  void write_sets();

  enum Binding : std::uint32_t {
    kParameters, kConditions, kTransitions, kRoutings, kStates, kMachines, kLayers, kBlendNodes, kBlendChildren,
    kSyncedMotions, kClips, kEvents, kParamsIn, kParamsOut, kStatesIn, kStatesOut, kConsumed, kContributors,
    kRequests, kFired, kFiredSeq, kCounter, kWrites, kBlendWeights, kBindingCount
  };
  static constexpr std::uint32_t kTimestampCount = 3;

  VulkanContext& ctx_;
  std::shared_ptr<const BakedRig> rig_;
  std::uint32_t unit_count_ = 0;
  std::uint32_t capacity_ = 0;  // units the per-unit buffers have room for
  std::uint32_t param_count_ = 0;
  std::uint32_t layer_count_ = 0;
  float dt_ = 0.0f;
  std::vector<Buffer> owned_;           // rig constants, in binding order up to kEvents
  Buffer params_[2], states_[2];        // double buffered: [cur_] is this tick's input
  Buffer consumed_;
  Buffer blend_weights_;                // per unit: every blend child's weight this update
  // The compact event list, host-visible (the shader appends, the host reads and zeroes the ranks
  // it read), and its device-local append counter.
  Buffer fired_, fired_seq_, counter_;
  Buffer writes_;                       // host-visible upload of the deduplicated writes
  Buffer edit_staging_;                 // created units' rows (edit_units), kept for the next edits
  std::uint32_t writes_capacity_ = 0;   // (index, bits) pairs
  std::uint32_t param_write_count_ = 0, weight_write_count_ = 0;
  std::uint32_t event_capacity_ = 0;
  std::uint32_t overflow_reruns_ = 0;
  int cur_ = 0;
  const Buffer* contributors_ = nullptr;  // the pose evaluator's (outlives this object)
  const Buffer* requests_ = nullptr;
  VkDeviceSize contributor_bytes_ = 0, request_bytes_ = 0;
  bool readback_state_ = false;
  Buffer state_readback_;  // params, layer states, contributors, requests after the tick
  std::shared_ptr<const GpuStateMachinePipelines> pipelines_;
  VkPipeline state_machine_ = VK_NULL_HANDLE;  // owned by pipelines_, specialized for rig_
  DescriptorPool descriptor_pool_;
  VkDescriptorSet sets_[2] = {VK_NULL_HANDLE, VK_NULL_HANDLE};  // [cur_] reads in = cur_
  std::uint32_t recorded_writes_[2] = {0, 0};  // param / weight writes of the recorded tick
  CommandSlot slot_;  // overflow re-runs; timestamps of the tick's passes
  std::vector<PassTiming> timings_;
  // Host scratch, reserved once and reused (no allocation per tick in steady state).
  std::vector<std::uint32_t> last_param_write_;   // per parameter word: 1 + index of its last write (dedupe)
  std::vector<std::uint32_t> last_weight_write_;  // per layer-weight word: ditto
  std::vector<std::pair<std::uint64_t, std::uint32_t>> order_;  // ((unit << 32 | rank), event) to sort
};

}  // namespace posecast::vk
