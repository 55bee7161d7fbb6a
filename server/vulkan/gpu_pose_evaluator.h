// GpuPoseEvaluator: the pose stage (pipeline steps 3-5, cpu::evaluate_poses) on the GPU for the
// units of one rig. Uploads the BakedRig buffers once; keeps the units' local poses (L6 needs
// last tick's) and frozen poses (I6) on the GPU; per evaluate(): uploads the contributors and
// pose requests, runs the pose passes (one fused pass, or sample_blend -> hierarchy -> skinning:
// PosePasses) plus the float-curve pass in one command buffer, and copies back only the units
// asked for.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/bake/baked_rig.h"
#include "vulkan/unit_edits.h"
#include "vulkan/vulkan_context.h"

namespace posecast::vk {

// GPU time of one pass of the last evaluate(), from timestamp queries.
struct PassTiming {
  const char* name;  // "upload", then "pose" (fused) or "sample_blend", "hierarchy", "skinning"; "readback"
  double ms;
};

// Where the host's wait for one submission went, on the host's clock (ms): from the call to
// vkQueueSubmit to the GPU's first timestamp, the GPU's timestamped span, and from its last
// timestamp to wait()'s return. Measured only where the device calibrates its clock against the host's
// (VK_EXT_calibrated_timestamps) and has timestamps.
struct SubmissionLatency {
  double to_gpu_start = 0.0;
  double gpu_span = 0.0;
  double after_gpu_end = 0.0;
};

// How the pose stage is dispatched. Both give the same bits (tests/unit/vulkan_pose_test.cpp).
enum class PosePasses {
  kAuto,      // kFused on GPUs for rigs of at most 64 joints, else kSeparate (CPU devices: lavapipe)
  kFused,     // pose_fused.comp: one pass, units packed per workgroup, hierarchy in shared memory
  kSeparate,  // sample_blend -> hierarchy -> skinning, three passes through device memory
};

// Records extra commands into the evaluation's command buffer (e.g. the state-machine passes
// that produce the contributors on the GPU), so that a whole tick is one submission.
class PassRecorder {
 public:
  virtual void record(VkCommandBuffer cb) = 0;

 protected:
  ~PassRecorder() = default;
};

// Which per-unit buffers an evaluator allocates.
enum class PoseStorage {
  kPoses,       // the units' poses (local, model, skinning, frozen, float curves) and the inputs
  kInputsOnly,  // contributors and requests only: for the state machines alone (benchmarks), so a
                // world's pose buffers do not limit how many state machines fit on the device.
                // The pose passes cannot run and nothing is read back or up/downloaded.
};

// What one GpuPoseEvaluator::run() does.
struct PoseRunOptions {
  // true: copy `contributors`/`requests` (layouts as RigInstances) to the GPU first; false: they
  // are already in contributor_buffer()/request_buffer() (written by `before`).
  bool upload_inputs = true;
  std::span<const baked::Contributor> contributors;
  std::span<const baked::LayerPoseRequest> requests;
  std::span<const std::uint32_t> readback_units;  // units whose local/model/skin the host reads
  bool readback_frozen = false;                   // also copy every unit's frozen poses back
  PassRecorder* before = nullptr;                 // recorded after the upload, before sample_blend
  bool pose_passes = true;  // false: only upload and `before` (state machines alone, benchmarks)
};

// The host's per-unit arrays (RigInstances', slot-indexed) that GpuPoseEvaluator::edit_units
// copies the rows of created units from. Arrays the evaluator has no buffer for are ignored.
struct PoseUnitRows {
  std::span<const baked::Contributor> contributors;
  std::span<const baked::LayerPoseRequest> requests;
  std::span<const baked::PoseTransform> local;
  std::span<const baked::Mat3x4> model;
  std::span<const baked::Mat3x4> skin;
  std::span<const baked::PoseTransform> frozen;  // where the rig has frozen poses
  std::span<const float> float_curves;
};

class GpuPoseEvaluator {
 public:
  // unit_count units of rig (layouts as RigInstances: rig.contributors_per_unit contributor
  // slots and rig.layers.size() pose requests per unit). Local poses start at the bind pose,
  // frozen poses (allocated when rig.needs_frozen_pose) at zero. capacity: units the buffers
  // have room for (at least unit_count), so that units can be added without new buffers.
  static VkExpected<std::unique_ptr<GpuPoseEvaluator>> create(VulkanContext& ctx,
                                                              std::shared_ptr<const BakedRig> rig,
                                                              std::uint32_t unit_count,
                                                              PosePasses passes = PosePasses::kAuto,
                                                              PoseStorage storage = PoseStorage::kPoses,
                                                              std::uint32_t capacity = 0);

  ~GpuPoseEvaluator();  // waits for a submission still in flight (its buffers are in use)
  GpuPoseEvaluator(const GpuPoseEvaluator&) = delete;
  GpuPoseEvaluator& operator=(const GpuPoseEvaluator&) = delete;

  // Replaces the units' persistent state: local (unit_count * joints) and, when the rig has
  // frozen poses, frozen (unit_count * layers * joints; empty = leave as is).
  // float_curves: unit_count * rig.float_curve_names.size() values (empty = leave as is).
  VkStatus upload_state(std::span<const baked::PoseTransform> local, std::span<const baked::PoseTransform> frozen,
                        std::span<const float> float_curves = {});

  // contributors: unit_count * rig.contributors_per_unit; requests: unit_count * layer_count
  // (as RigInstances). readback_units: the units whose results the host reads (each
  // < unit_count); their poses are then available through local()/model()/skin() in that order.
  // Fails (nothing read back, nothing run) on bad arguments; device loss or out of memory are
  // reported as such.
  VkStatus evaluate(std::span<const baked::Contributor> contributors,
                    std::span<const baked::LayerPoseRequest> requests,
                    std::span<const std::uint32_t> readback_units);
  // The general form of evaluate(): see PoseRunOptions. Inputs produced on the GPU are trusted
  // (the state-machine pass writes only baked clip indices).
  VkStatus run(const PoseRunOptions& options);
  // run() in two halves, so the host can work while the GPU evaluates: submit() records and
  // submits (the spans in `options` are read before it returns, except readback_units' size);
  // wait() blocks until the evaluation completed and makes its results readable. A submit()
  // while one is in flight waits for that one first. wait() without one in flight does nothing.
  VkStatus submit(const PoseRunOptions& options);
  VkStatus wait();
  bool in_flight() const { return in_flight_; }

  // Copies the units' poses back (unit_count * joints each, frozen unit_count * layers * joints;
  // empty spans are skipped): the inverse of upload_state plus the last model/skinning output.
  VkStatus download_state(std::span<baked::PoseTransform> local, std::span<baked::Mat3x4> model,
                          std::span<baked::Mat3x4> skin, std::span<baked::PoseTransform> frozen,
                          std::span<float> float_curves = {});

  // Units created or destroyed since: the moves replayed on every per-unit buffer (poses,
  // contributors, requests), then the rows of edits.host_slots copied from `rows`; the unit
  // count becomes edits.unit_count (at most capacity()). Waits for a run in flight first.
  VkStatus edit_units(const UnitEdits& edits, const PoseUnitRows& rows);
  // The state of `old`'s units (an evaluator of the same rig and storage, with fewer units than
  // this one has room for) copied into this one, on the device: how a rig moves to larger buffers.
  VkStatus copy_units_from(GpuPoseEvaluator& old);

  // The per-tick input buffers of sample_blend (for passes that write them on the GPU).
  const Buffer& contributor_buffer() const { return buffers_[kContributors]; }
  const Buffer& request_buffer() const { return buffers_[kRequests]; }
  // The units' local poses in device memory as the passes left them (tests: which units a run
  // evaluated; download_state is what completes them).
  const Buffer& local_buffer() const { return buffers_[kLocal]; }

  // Results of the i-th unit of the last evaluate()'s readback_units (joint_count entries).
  std::span<const baked::PoseTransform> local(std::uint32_t i) const;
  std::span<const baked::Mat3x4> model(std::uint32_t i) const;
  std::span<const baked::Mat3x4> skin(std::uint32_t i) const;
  std::span<const float> float_curves(std::uint32_t i) const;  // rig.float_curve_names.size() values
  // Every unit's frozen poses of the last run() with readback_frozen (unit_count * layers * joints).
  std::span<const baked::PoseTransform> frozen() const;

  // Per-pass GPU times of the last evaluate(); empty if the queue has no timestamps. In order:
  // "upload", kBeforeInterval (the commands of PoseRunOptions::before, if any), "segments" (if
  // used), then "pose" or "sample_blend", "hierarchy", "skinning", and "readback".
  const std::vector<PassTiming>& timings() const { return timings_; }
  static constexpr const char* kBeforeInterval = "before";
  // The last completed submission's latency; nullopt without calibration or timestamps.
  const std::optional<SubmissionLatency>& latency() const { return latency_; }

  std::uint32_t unit_count() const { return unit_count_; }
  std::uint32_t capacity() const { return capacity_; }
  bool fused() const { return fused_; }
  // Time groups per contributor slot located by the segments pass (0: not used, every joint
  // locates its own segments; see docs/vulkan-backend.md).
  std::uint32_t segment_groups() const { return segment_groups_; }
  // Whether the fused pass loads each contributor's segment once, not once per channel: every
  // clip has one time group (pose_fused.comp's kOneSegmentGroup; POSECAST_GPU_POSE_HOIST=0: off).
  bool segment_per_contributor() const { return segment_per_contributor_; }
  // Whether pose_one_layer.comp takes the fused pass's place: one override layer, a segment per
  // contributor, and every channel record fits the packed word of joint_channels (baked_layout.h,
  // JOINT_CHANNEL_*). It writes local poses only; the read units' matrices come from
  // pose_fused.comp over their list, built from those local poses (list_matrices_pass), or from
  // the hierarchy and skinning passes over it. POSECAST_GPU_POSE_ONE_LAYER=0: pose_fused.comp.
  bool one_layer_pass() const { return one_layer_pass_; }
  // Whether the read units' matrices after the one-layer pass come from pose_fused.comp's
  // kFromLocalPoses form (workgroups of whole units, the hierarchy level by level): by default on GPUs;
  // on CPU devices (lavapipe) and with POSECAST_GPU_POSE_LIST_MATRICES=0 the hierarchy and skinning
  // passes. The same bits either way.
  bool list_matrices_pass() const { return list_matrices_.get() != VK_NULL_HANDLE; }
  // Invocations per workgroup of the fused or one-layer pass: whole units, few idle lanes (0 unless
  // fused). POSECAST_GPU_POSE_LOCAL_SIZE=N sets it (N / joints whole units, N at most 128).
  std::uint32_t fused_local_size() const { return fused_ ? fused_local_size_ : 0; }
  // The fused local size for a rig of `joints` (1..64): units per workgroup such that the fewest
  // lanes of subgroups of `subgroup_size` idle (32 wide on NVIDIA, 64 on AMD's GCN, 8 on lavapipe;
  // 0 = not reported: 32), at most 128 invocations.
  static std::uint32_t fused_local_size_for(std::uint32_t joints, std::uint32_t subgroup_size);
  // The lane width a device's fused and one-layer workgroups are fitted to (fused_local_size_for):
  // its subgroup size, except on CPU devices, 32. Lavapipe runs a workgroup on one thread, its
  // invocations 8 to a vector, and more of them amortize its cost per workgroup: the Fox's
  // one-layer pass took 0.92x the time at 96 invocations than at 24 (docs/performance.md).
  static std::uint32_t fitting_width(const DeviceInfo& device);
  // At most `groups` workgroups per fused dispatch (0: one per group of units): each walks the
  // groups dispatch-size apart (a persistent grid; the same results). Default
  // kDefaultFusedWorkgroupCap; POSECAST_GPU_POSE_WORKGROUPS sets the initial value (benchmarks
  // compare grid sizes). 65535: one dispatch row on every device (maxComputeWorkGroupCount[0]).
  static constexpr std::uint32_t kDefaultFusedWorkgroupCap = 65535;
  void set_fused_workgroup_cap(std::uint32_t groups) { fused_workgroup_cap_ = groups; }
  std::uint32_t fused_workgroup_cap() const { return fused_workgroup_cap_; }
  // Whether the fused pipeline is specialized for one override layer without mask or frozen pose.
  bool one_override_layer() const { return one_override_layer_; }
  // The sampling pipelines' forms (pose_sample_blend.glsl): the animated channel modes compiled in
  // (bit 0 Hermite, bit 1 slerp; 3: both, the general form) and whether a contributor's three
  // properties go through one channel evaluation in a loop. By default specialized on CPU devices.
  std::uint32_t channel_modes() const { return channel_modes_; }
  // The one-layer pass's modes per property (pose_one_layer.comp's kPropertyModes: 2 bits each for
  // translation, rotation and scale, as channel_modes; the Fox 0x09: Hermite translations, slerp
  // rotations, constant scales). Each property's own on CPU devices and for rigs that mix Hermite
  // and slerp channels; on GPUs a rig of one mode keeps it for each (dense64: 0x15).
  // POSECAST_GPU_POSE_PROPERTY_MODES=0|1 chooses either form. 0 unless one_layer_pass().
  std::uint32_t one_layer_property_modes() const { return one_layer_pass_ ? property_modes_ : 0u; }
  bool channel_loop() const { return channel_loop_; }
  // Where the rig's local poses are memoryless (local_poses_memoryless: no later tick reads
  // them), a run evaluates only the units it reads back (fused or separate passes); the others' are
  // evaluated, from the inputs still in the buffers, when download_state asks for them: the same
  // bits, so the world cannot tell, except by its GPU time. A 1M-unit world streaming a few
  // thousand units does a few thousand units' pose work. set_evaluate_every_unit(true) (or
  // POSECAST_GPU_POSE_EVERY_UNIT=1) evaluates every unit every run: benchmarks of the pose pass.
  bool evaluates_read_units_only() const { return poses_ && memoryless_ && !every_unit_; }
  void set_evaluate_every_unit(bool every) { every_unit_ = every; }
  std::uint32_t layer_count() const { return layer_count_; }

 private:
  explicit GpuPoseEvaluator(VulkanContext& ctx) : ctx_(ctx) {}
  VkStatus init(std::shared_ptr<const BakedRig> rig, std::uint32_t unit_count, PosePasses passes, PoseStorage storage,
                std::uint32_t capacity);
  // The per-unit buffers with their bytes per unit, and where `rows` holds each one's host rows.
  std::vector<UnitArray> unit_arrays(const PoseUnitRows& rows) const;
  std::array<UnitArray, 2> input_arrays(const PoseUnitRows& rows = {}) const;  // contributors, requests
  VkStatus record(const PoseRunOptions& o, bool upload_inputs);
  void record_dispatch(VkCommandBuffer cb, const Pipeline& pipeline, std::uint64_t invocations);
  VkStatus ensure_readback(std::uint32_t units, bool frozen);
  void add_copies(VkCommandBuffer cb, const Buffer& src, VkDeviceSize unit_bytes, VkDeviceSize dst_base,
                  std::span<const std::uint32_t> units);

  enum Binding : std::uint32_t {
    kJoints, kInverseBind, kClips, kChannels, kTimeGroups, kKeyTimes, kKeyInvDt, kBuckets, kCoeffs,
    kContributors, kRequests, kLocal, kModel, kSkin, kLayers, kMaskWeights, kReferencePoses, kFrozen,
    kMatrixUnits, kFloatCurves, kSegments, kJointChannels, kBindingCount
  };
  // Top, upload, before, segments, sample_blend, hierarchy, skinning, readback (at most).
  static constexpr std::uint32_t kTimestampCount = 8;
  const char* interval_names_[kTimestampCount - 1] = {};  // of the last record(), by interval

  VulkanContext& ctx_;
  std::shared_ptr<const BakedRig> rig_;
  std::uint32_t unit_count_ = 0;
  std::uint32_t capacity_ = 0;  // units the per-unit buffers have room for
  std::uint32_t joint_count_ = 0;
  std::uint32_t contributors_per_unit_ = 0;
  std::uint32_t layer_count_ = 0;
  bool has_frozen_ = false;
  bool poses_ = true;  // PoseStorage::kPoses
  std::array<Buffer, kBindingCount> buffers_;
  Buffer staging_;   // contributors then requests, host-written every evaluate()
  Buffer edit_staging_;  // created units' rows (edit_units), kept for the next edits
  Buffer readback_;  // local, model, skin of up to readback_capacity_ requested units, GPU-written
  std::uint32_t readback_capacity_ = 0;  // grows on demand (a 1M-unit world rarely reads all)
  std::uint32_t readback_count_ = 0;
  bool in_flight_ = false;                      // submitted, not yet waited for
  std::uint32_t submitted_readback_count_ = 0;  // readback_count_ once the submission completes
  bool submitted_frozen_ = false;
  Buffer frozen_readback_;  // every unit's frozen poses, allocated on the first request
  bool frozen_valid_ = false;
  DescriptorSetLayout set_layout_;
  DescriptorPool descriptor_pool_;
  VkDescriptorSet set_ = VK_NULL_HANDLE;
  PipelineLayout pipeline_layout_;
  Pipeline segments_, sample_blend_, hierarchy_, skinning_, fused_pipeline_, float_curves_pipeline_;
  Pipeline list_matrices_;  // pose_fused.comp, kFromLocalPoses: see list_matrices_pass()
  std::uint32_t float_count_ = 0;  // float curve slots per unit
  bool fused_ = false;
  std::uint32_t fused_local_size_ = 64;
  std::uint32_t fused_workgroup_cap_ = kDefaultFusedWorkgroupCap;  // set_fused_workgroup_cap
  std::uint32_t segment_groups_ = 0;  // time groups per contributor slot in kSegments, 0 = off
  bool one_override_layer_ = false;  // the fused pipeline is specialized for one plain layer
  std::uint32_t channel_modes_ = 3;  // kChannelModes of the sampling pipelines
  std::uint32_t property_modes_ = 0x3F;  // kPropertyModes of pose_one_layer.comp
  bool channel_loop_ = false;        // kChannelLoop of the sampling pipelines
  bool segment_per_contributor_ = false;  // the fused pipeline is specialized for one time group
  bool one_layer_pass_ = false;           // fused_pipeline_ is pose_one_layer.comp
  std::uint32_t stamps_written_ = 0;
  CommandSlot slot_;
  std::vector<PassTiming> timings_;
  std::uint64_t submitted_host_ns_ = 0;  // CLOCK_MONOTONIC just before vkQueueSubmit
  std::optional<SubmissionLatency> latency_;
  std::vector<VkBufferCopy> copies_;  // scratch for readback regions (adjacent units merged)
  // Fused pass: the units whose model and skinning matrices it writes to device memory (the
  // readback units; flags in kMatrixUnits, mirrored in matrix_staging_ and copied on change).
  Buffer matrix_staging_;
  std::vector<std::uint32_t> matrix_units_;    // ascending, unique: flags set now
  std::vector<std::uint32_t> matrix_scratch_;  // this run's readback units, sorted
  bool matrix_upload_ = false;                 // the staging flags changed: copy them this run
  bool matrices_complete_ = false;             // every unit's model/skin in device memory is current
  VkStatus complete_matrices();
  bool memoryless_ = false;        // local_poses_memoryless(rig)
  bool every_unit_ = false;        // set_evaluate_every_unit
  bool locals_complete_ = true;    // every unit's local pose in device memory is current
  bool read_units_only_ = false;   // the dispatches being recorded: pc.read_units_only
  VkStatus complete_local_poses();
};

}  // namespace posecast::vk
