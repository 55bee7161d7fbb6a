// GpuPoseEvaluator: the pose stage (pipeline steps 3-5, cpu::evaluate_poses) on the GPU for the
// units of one rig. Uploads the BakedRig buffers once; keeps the units' local poses (L6 needs
// last tick's) and frozen poses (I6) on the GPU; per evaluate(): uploads the contributors and
// pose requests, runs the pose passes (one fused pass, or sample_blend -> hierarchy -> skinning:
// PosePasses) in one command buffer, and copies back
// only the units asked for. Float curves are not evaluated on the GPU yet.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "core/bake/baked_rig.h"
#include "vulkan/vulkan_context.h"

namespace posecast::vk {

// GPU time of one pass of the last evaluate(), from timestamp queries.
struct PassTiming {
  const char* name;  // "upload", then "pose" (fused) or "sample_blend", "hierarchy", "skinning"; "readback"
  double ms;
};

// How the pose stage is dispatched. Both give the same bits (tests/unit/vulkan_pose_test.cpp).
enum class PosePasses {
  kAuto,      // kFused on GPUs for rigs of at most 64 joints, else kSeparate (CPU devices: lavapipe)
  kFused,     // pose_fused.comp: one pass, units packed per workgroup, hierarchy in shared memory
  kSeparate,  // sample_blend -> hierarchy -> skinning, three passes through device memory
};

class GpuPoseEvaluator {
 public:
  // unit_count units of rig (layouts as RigInstances: rig.contributors_per_unit contributor
  // slots and rig.layers.size() pose requests per unit). Local poses start at the bind pose,
  // frozen poses (allocated when rig.needs_frozen_pose) at zero.
  static VkExpected<std::unique_ptr<GpuPoseEvaluator>> create(VulkanContext& ctx,
                                                              std::shared_ptr<const BakedRig> rig,
                                                              std::uint32_t unit_count,
                                                              PosePasses passes = PosePasses::kAuto);

  // Replaces the units' persistent state: local (unit_count * joints) and, when the rig has
  // frozen poses, frozen (unit_count * layers * joints; empty = leave as is).
  VkStatus upload_state(std::span<const baked::PoseTransform> local, std::span<const baked::PoseTransform> frozen);

  // contributors: unit_count * rig.contributors_per_unit; requests: unit_count * layer_count
  // (as RigInstances). readback_units: the units whose results the host reads (each
  // < unit_count); their poses are then available through local()/model()/skin() in that order.
  // Fails (nothing read back, nothing run) on bad arguments; device loss or out of memory are
  // reported as such.
  VkStatus evaluate(std::span<const baked::Contributor> contributors,
                    std::span<const baked::LayerPoseRequest> requests,
                    std::span<const std::uint32_t> readback_units);

  // Results of the i-th unit of the last evaluate()'s readback_units (joint_count entries).
  std::span<const baked::PoseTransform> local(std::uint32_t i) const;
  std::span<const baked::Mat3x4> model(std::uint32_t i) const;
  std::span<const baked::Mat3x4> skin(std::uint32_t i) const;

  // Per-pass GPU times of the last evaluate(); empty if the queue has no timestamps.
  const std::vector<PassTiming>& timings() const { return timings_; }

  std::uint32_t unit_count() const { return unit_count_; }
  bool fused() const { return fused_; }
  std::uint32_t layer_count() const { return layer_count_; }

 private:
  explicit GpuPoseEvaluator(VulkanContext& ctx) : ctx_(ctx) {}
  VkStatus init(std::shared_ptr<const BakedRig> rig, std::uint32_t unit_count, PosePasses passes);
  VkStatus reserve_readback(std::uint32_t units);
  VkStatus record(std::span<const std::uint32_t> readback_units, VkDeviceSize contributor_bytes,
                  VkDeviceSize request_bytes);

  enum Binding : std::uint32_t {
    kJoints, kInverseBind, kClips, kChannels, kTimeGroups, kKeyTimes, kKeyInvDt, kBuckets, kCoeffs,
    kContributors, kRequests, kLocal, kModel, kSkin, kLayers, kMaskWeights, kReferencePoses, kFrozen,
    kBindingCount
  };
  static constexpr std::uint32_t kTimestampCount = 6;

  VulkanContext& ctx_;
  std::shared_ptr<const BakedRig> rig_;
  std::uint32_t unit_count_ = 0;
  std::uint32_t joint_count_ = 0;
  std::uint32_t contributors_per_unit_ = 0;
  std::uint32_t layer_count_ = 0;
  bool has_frozen_ = false;
  std::array<Buffer, kBindingCount> buffers_;
  Buffer staging_;   // contributors then requests, host-written every evaluate()
  Buffer readback_;  // local, model, skin of the requested units, GPU-written; grows on demand
  std::uint32_t readback_capacity_ = 0;  // units readback_ holds
  std::uint32_t readback_count_ = 0;
  bool fused_ = false;
  std::uint32_t stamps_written_ = 0;
  DescriptorSetLayout set_layout_;
  DescriptorPool descriptor_pool_;
  VkDescriptorSet set_ = VK_NULL_HANDLE;
  PipelineLayout pipeline_layout_;
  Pipeline sample_blend_, hierarchy_, skinning_, fused_pipeline_;
  CommandPool command_pool_;
  CommandBuffer cmd_;
  Fence fence_;
  QueryPool queries_;
  bool timestamps_ = false;
  std::vector<PassTiming> timings_;
  std::vector<VkBufferCopy> copies_;  // scratch for readback regions, reserved for unit_count * 3
};

}  // namespace posecast::vk
