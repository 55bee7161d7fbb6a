#include "vulkan/gpu_pose_evaluator.h"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "vulkan/spirv_shaders.h"

namespace posecast::vk {

namespace {

std::uint64_t monotonic_ns() {  // the host clock of VK_TIME_DOMAIN_CLOCK_MONOTONIC_EXT
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  return static_cast<std::uint64_t>(t.tv_sec) * 1000000000u + static_cast<std::uint64_t>(t.tv_nsec);
}

// Mirrors `Push` in shaders/pose_common.glsl.
struct PushConstants {
  std::uint32_t unit_count;
  std::uint32_t joint_count;
  std::uint32_t contributors_per_unit;
  std::uint32_t layer_count;
  std::uint32_t row_invocations;
  std::uint32_t has_frozen;
  std::uint32_t float_curve_count;
  std::uint32_t segment_groups;
  std::uint32_t unit_stride;
  std::uint32_t read_units_only;
  std::uint32_t read_unit_count;
};

constexpr std::uint32_t kLocalSize = 64;  // local_size_x of every pose shader

template <class T>
VkDeviceSize bytes_of(const std::vector<T>& v) {
  return static_cast<VkDeviceSize>(v.size() * sizeof(T));
}

// Whether environment variable `name` is "0": how benchmarks turn off one form of the pose passes
// (POSECAST_GPU_POSE_SEGMENTS, _HOIST, _STORE64) to compare it with the default in one binary.
bool env_off(const char* name) {
  const char* env = std::getenv(name);
  return env != nullptr && std::string(env) == "0";
}
bool env_on(const char* name) {
  const char* env = std::getenv(name);
  return env != nullptr && std::string(env) == "1";
}

// The modes of the rig's animated channels as pose_sample_blend.glsl's kChannelModes: bit 0
// Hermite, bit 1 slerp (0: none).
std::uint32_t animated_channel_modes(const BakedRig& r) {
  std::uint32_t modes = 0;
  for (const baked::BakedChannel& ch : r.channels) {
    if (ch.mode == baked::CHANNEL_MODE_HERMITE) modes |= 1u;
    if (ch.mode == baked::CHANNEL_MODE_SLERP) modes |= 2u;
  }
  return modes;
}

// joint_channels (baked_layout.h, JOINT_CHANNEL_*): clip c's joint j at c * joints + j, its
// translation, rotation and scale records packed. False where a record does not fit the word
// (a coefficient index beyond the mask, a rotation flag off its slot, an unknown flag or mode):
// the rig then keeps pose_fused.comp, which reads `channels`.
bool pack_joint_channels(const BakedRig& r, std::uint32_t joints, std::vector<std::array<std::uint32_t, 4>>& out) {
  out.assign(r.clips.size() * std::size_t{joints}, std::array<std::uint32_t, 4>{});
  bool fits = true;
  for (std::size_t c = 0; c < r.clips.size(); ++c) {
    const std::size_t first = r.clips[c].first_channel;
    if (first + std::size_t{joints} * baked::CHANNELS_PER_JOINT > r.channels.size()) return false;
    for (std::uint32_t j = 0; j < joints; ++j) {
      for (std::uint32_t k = 0; k < baked::CHANNELS_PER_JOINT; ++k) {
        const baked::BakedChannel& ch = r.channels[first + std::size_t{j} * baked::CHANNELS_PER_JOINT + k];
        const bool rotation = (ch.flags & baked::CHANNEL_FLAG_ROTATION) != 0;
        fits = fits && ch.first_coeff % 4 == 0 && ch.first_coeff / 4 <= baked::JOINT_CHANNEL_COEFF_MASK &&
               ch.mode <= baked::CHANNEL_MODE_SLERP && rotation == (k == baked::CHANNEL_SLOT_ROTATION) &&
               (ch.flags & ~(baked::CHANNEL_FLAG_ANIMATED | baked::CHANNEL_FLAG_ROTATION)) == 0;
        out[c * joints + j][k] = (ch.first_coeff / 4) | (ch.mode << baked::JOINT_CHANNEL_MODE_SHIFT) |
                                 ((ch.flags & baked::CHANNEL_FLAG_ANIMATED) != 0 ? baked::JOINT_CHANNEL_ANIMATED : 0u);
      }
    }
  }
  return fits;
}

// pose_one_layer.comp's kPropertyModes from the packed records: per slot (translation, rotation,
// scale) 2 bits, bit 0 where a record of that slot is Hermite, bit 1 where one is slerp.
std::uint32_t property_modes_of(const std::vector<std::array<std::uint32_t, 4>>& joint_channels) {
  std::uint32_t modes = 0;
  for (const std::array<std::uint32_t, 4>& w : joint_channels) {
    for (std::uint32_t k = 0; k < baked::CHANNELS_PER_JOINT; ++k) {
      const std::uint32_t mode = w[k] >> baked::JOINT_CHANNEL_MODE_SHIFT;
      if (mode == baked::CHANNEL_MODE_HERMITE) modes |= 1u << (2 * k);
      if (mode == baked::CHANNEL_MODE_SLERP) modes |= 2u << (2 * k);
    }
  }
  return modes;
}

}  // namespace

std::uint32_t GpuPoseEvaluator::fused_local_size_for(std::uint32_t joints, std::uint32_t subgroup_size) {
  constexpr std::uint32_t kMaxInvocations = 128;  // Vulkan's minimum maxComputeWorkGroupInvocations
  // A device that reports no subgroup size is taken as 32 wide (NVIDIA's warp).
  const std::uint32_t subgroup = subgroup_size == 0 ? 32u : std::min(subgroup_size, kMaxInvocations);
  if (joints == 0 || joints > kLocalSize) return kLocalSize;
  std::uint32_t best = joints;
  std::uint32_t best_idle = 0, best_lanes = 1;
  for (std::uint32_t n = joints; n <= kMaxInvocations; n += joints) {
    const std::uint32_t lanes = (n + subgroup - 1) / subgroup * subgroup;
    const std::uint32_t idle = lanes - n;
    if (n == joints || std::uint64_t{idle} * best_lanes < std::uint64_t{best_idle} * lanes) {
      best = n;
      best_idle = idle;
      best_lanes = lanes;
    }
  }
  return best;
}

std::uint32_t GpuPoseEvaluator::fitting_width(const DeviceInfo& device) {
  return device.type == VK_PHYSICAL_DEVICE_TYPE_CPU ? 32u : device.subgroup_size;
}

VkExpected<std::unique_ptr<GpuPoseEvaluator>> GpuPoseEvaluator::create(VulkanContext& ctx,
                                                                       std::shared_ptr<const BakedRig> rig,
                                                                       std::uint32_t unit_count,
                                                                       PosePasses passes, PoseStorage storage,
                                                                       std::uint32_t capacity) {
  std::unique_ptr<GpuPoseEvaluator> e(new GpuPoseEvaluator(ctx));
  VkStatus s = e->init(std::move(rig), unit_count, passes, storage, std::max(capacity, unit_count));
  if (!s.ok()) return s;
  return e;
}

VkStatus GpuPoseEvaluator::init(std::shared_ptr<const BakedRig> rig, std::uint32_t unit_count, PosePasses passes,
                                PoseStorage pose_storage, std::uint32_t capacity) {
  if (!rig || rig->joint_count() == 0 || capacity == 0) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator: empty rig or zero units");
  }
  rig_ = std::move(rig);
  unit_count_ = unit_count;
  capacity_ = capacity;
  joint_count_ = rig_->joint_count();
  contributors_per_unit_ = rig_->contributors_per_unit;
  layer_count_ = static_cast<std::uint32_t>(rig_->layers.size());
  has_frozen_ = rig_->needs_frozen_pose && layer_count_ > 0;
  float_count_ = static_cast<std::uint32_t>(rig_->float_curve_names.size());
  poses_ = pose_storage == PoseStorage::kPoses;
  if (passes == PosePasses::kFused && joint_count_ > kLocalSize) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                             "GpuPoseEvaluator: the fused pose pass takes rigs of at most 64 joints");
  }
  // kAuto: fused on GPUs. On CPU implementations (lavapipe) workgroup barriers cost more than
  // the device-memory round trips they save (pose_fused.comp measured 2.2x slower there, Fox, 10k
  // units), so there only where the one-layer pass, which has none, takes its place (decided below,
  // once the segments are known): 3,000 units per tick 0.41x the separate passes' time for dense64
  // and 0.50x for the Fox on this project's 2-core VM (2026-12-24).
  const bool cpu_device = ctx_.info().type == VK_PHYSICAL_DEVICE_TYPE_CPU;
  const bool cpu_auto = passes == PosePasses::kAuto && cpu_device;
  fused_ = passes == PosePasses::kFused || (passes == PosePasses::kAuto && joint_count_ <= kLocalSize);
  for (const baked::BakedChannel& ch : rig_->channels) {
    if (ch.first_coeff % 4 != 0) {  // the shaders read coefficients as vec4 (pose_common.glsl)
      return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator: a channel's coefficients are not 16-byte aligned");
    }
  }
  // The segments pass (pose_segments.comp) locates each (unit, contributor, time group) segment
  // once for the fused pass. POSECAST_GPU_POSE_SEGMENTS=0 turns it off: every joint then locates
  // its own, as in the separate sample_blend pass (benchmarks compare both; the same bits). Not
  // for the separate passes: on lavapipe, their default, locating per joint measured faster
  // (dense64 sample_blend 194 ms against 206 ms with the segments, 3,000 units).
  segment_groups_ = 0;
  if (fused_) {
    std::uint32_t groups = 1;
    bool contained = true;  // the baker's layout: a clip's channels use only its own time groups
    for (const baked::BakedClip& c : rig_->clips) {
      groups = std::max(groups, c.time_group_count);
      for (std::uint32_t i = 0; i < joint_count_ * baked::CHANNELS_PER_JOINT; ++i) {
        const std::size_t ci = std::size_t{c.first_channel} + i;
        if (ci >= rig_->channels.size()) break;  // rejected by the rig's own validation
        const baked::BakedChannel& ch = rig_->channels[ci];
        if (ch.mode != baked::CHANNEL_MODE_CONSTANT &&
            (ch.time_group < c.first_time_group || ch.time_group - c.first_time_group >= c.time_group_count))
          contained = false;
      }
    }
    const bool off = env_off("POSECAST_GPU_POSE_SEGMENTS");
    // (16 bytes per entry, bound whole: where that exceeds one descriptor range, joints locate.)
    const std::uint64_t bytes = std::uint64_t{capacity_} * contributors_per_unit_ * groups * 16u;
    if (contained && contributors_per_unit_ > 0 && !off && bytes <= ctx_.limits().maxStorageBufferRange)
      segment_groups_ = groups;
  }
  // pose_one_layer.comp's conditions (init, below): one override layer without mask or frozen pose,
  // one segment per contributor (the segments pass, one time group per clip), and every channel
  // record packed into joint_channels.
  std::vector<std::array<std::uint32_t, 4>> joint_channels;
  const bool channels_pack = pack_joint_channels(*rig_, joint_count_, joint_channels);
  const bool one_layer = layer_count_ == 1 && rig_->layers[0].blending == baked::LAYER_OVERRIDE &&
                         rig_->layers[0].mask == baked::PC_NONE && !has_frozen_;
  const bool hoist = segment_groups_ == 1 && !env_off("POSECAST_GPU_POSE_HOIST");
  const bool one_layer_fits = one_layer && hoist && channels_pack && !env_off("POSECAST_GPU_POSE_ONE_LAYER");
  const std::uint32_t rig_modes = animated_channel_modes(*rig_);  // kChannelModes where specialized
  if (cpu_auto && fused_ && !one_layer_fits) {  // lavapipe: the separate passes, which locate per joint
    fused_ = false;
    segment_groups_ = 0;
  }
  if (fused_) {
    fused_local_size_ = fused_local_size_for(joint_count_, fitting_width(ctx_.info()));
    // For measuring workgroup shapes: n / joints whole units, the rest of the lanes idle (the Fox
    // at 64: 2 units, 16 lanes idle, the one-layer pass's shape before it took the fitted size).
    // Ignored unless one unit fits and n is within Vulkan's minimum of 128 invocations.
    if (const char* env = std::getenv("POSECAST_GPU_POSE_LOCAL_SIZE"); env != nullptr) {
      const auto n = static_cast<std::uint32_t>(std::strtoul(env, nullptr, 10));
      if (n >= joint_count_ && n <= 128) fused_local_size_ = n;
    }
  }
  // A persistent grid by default: on an H100 1M dense64 units' pose pass measured ~1.17x faster
  // with 3,696-14,784 workgroups walking the groups than with one workgroup per unit (2026-12-14),
  // and since the pass stores in pairs and loads fewer segments (fewer registers: 18 resident
  // workgroups per SM in its CUDA transcription), 65,536 0.94x of 8,192 (2026-12-22;
  // docs/performance.md): the default is 65,535, the most one dispatch row holds on every device.
  // On a smaller GPU it is more waves of workgroups, each still walking many groups (not measured).
  if (const char* env = std::getenv("POSECAST_GPU_POSE_WORKGROUPS"); env != nullptr)
    fused_workgroup_cap_ = static_cast<std::uint32_t>(std::strtoul(env, nullptr, 10));
  {
    std::uint32_t slots = 0;
    for (const baked::BakedLayer& l : rig_->layers) {
      slots += l.max_contributors;
      if (l.mask != baked::PC_NONE && std::size_t{l.mask} + joint_count_ > rig_->mask_weights.size()) {
        return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator: a layer mask is out of range");
      }
    }
    if (slots > contributors_per_unit_) {
      return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                               "GpuPoseEvaluator: layers need more contributor slots than contributors_per_unit");
    }
  }

  const VkBufferUsageFlags storage =
      VK_BUFFER_USAGE_STORAGE_BUFFER_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT | VK_BUFFER_USAGE_TRANSFER_SRC_BIT;
  const BakedRig& r = *rig_;
  struct Source {
    const void* data;
    VkDeviceSize bytes;
    const char* what;
  };
  // Every per-unit buffer has room for capacity_ units (unit_count_ of them in use).
  const VkDeviceSize units = capacity_;
  // kInputsOnly: the per-unit pose buffers shrink to the 16 bytes a binding needs.
  const VkDeviceSize pose_units = poses_ ? units : 0;
  const VkDeviceSize per_unit_joints = pose_units * joint_count_;
  const Source sources[kBindingCount] = {
      {r.joints.data(), bytes_of(r.joints), "joints"},
      {r.inverse_bind.data(), bytes_of(r.inverse_bind), "inverse_bind"},
      {r.clips.data(), bytes_of(r.clips), "clips"},
      {r.channels.data(), bytes_of(r.channels), "channels"},
      {r.time_groups.data(), bytes_of(r.time_groups), "time_groups"},
      {r.key_times.data(), bytes_of(r.key_times), "key_times"},
      {r.key_inv_dt.data(), bytes_of(r.key_inv_dt), "key_inv_dt"},
      {r.buckets.data(), bytes_of(r.buckets), "buckets"},
      {r.coeffs.data(), bytes_of(r.coeffs), "coeffs"},
      {nullptr, units * contributors_per_unit_ * sizeof(baked::Contributor), "contributors"},
      {nullptr, units * layer_count_ * sizeof(baked::LayerPoseRequest), "pose_requests"},
      {nullptr, per_unit_joints * sizeof(baked::PoseTransform), "local_poses"},
      {nullptr, per_unit_joints * sizeof(baked::Mat3x4), "model_poses"},
      {nullptr, per_unit_joints * sizeof(baked::Mat3x4), "skinning"},
      {r.layers.data(), bytes_of(r.layers), "layers"},
      {r.mask_weights.data(), bytes_of(r.mask_weights), "mask_weights"},
      {r.reference_poses.data(), bytes_of(r.reference_poses), "reference_poses"},
      {nullptr, has_frozen_ ? per_unit_joints * layer_count_ * sizeof(baked::PoseTransform) : 0, "frozen_poses"},
      // A flag per unit, then the flagged units as a list (the passes of a lazy run go over it).
      {nullptr, 2 * pose_units * sizeof(std::uint32_t), "matrix_units"},
      {nullptr, pose_units * float_count_ * sizeof(float), "float_curves"},
      {nullptr, pose_units * contributors_per_unit_ * segment_groups_ * sizeof(std::uint32_t[4]), "segments"},
      {joint_channels.data(), bytes_of(joint_channels), "joint_channels"},
  };
  if (r.inverse_bind.size() != r.joints.size()) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator: inverse_bind size != joint count");
  }
  for (std::uint32_t i = 0; i < kBindingCount; ++i) {
    // Empty arrays (a rig without time groups) still need a valid buffer.
    const VkDeviceSize size = std::max<VkDeviceSize>(sources[i].bytes, 16);
    if (size > ctx_.limits().maxStorageBufferRange) {  // bound whole: must fit one descriptor range
      return VkStatus::failure(VK_ERROR_OUT_OF_DEVICE_MEMORY,
                               std::string("GpuPoseEvaluator: ") + sources[i].what + " needs " + std::to_string(size) +
                                   " bytes, more than maxStorageBufferRange " +
                                   std::to_string(ctx_.limits().maxStorageBufferRange));
    }
    VkExpected<Buffer> b = ctx_.create_buffer(size, storage, MemoryKind::kDevice, sources[i].what);
    if (!b.ok()) return b.status();
    buffers_[i] = b.take();
    if (sources[i].data != nullptr && sources[i].bytes > 0) {
      VkStatus s = ctx_.upload(buffers_[i], 0, sources[i].data, sources[i].bytes, sources[i].what);
      if (!s.ok()) return s;
    }
  }

  if (poses_) {
    // Local poses start at the bind pose (as World::init_unit); frozen poses at zero.
    std::vector<baked::PoseTransform> bind(joint_count_);
    for (std::uint32_t j = 0; j < joint_count_; ++j) {
      const baked::BakedJoint& bj = r.joints[j];
      std::copy_n(bj.bind_t, 3, bind[j].t);
      std::copy_n(bj.bind_r, 4, bind[j].r);
      std::copy_n(bj.bind_s, 3, bind[j].s);
    }
    std::vector<baked::PoseTransform> all;
    all.reserve(static_cast<std::size_t>(per_unit_joints));
    for (std::uint32_t u = 0; u < capacity_; ++u) all.insert(all.end(), bind.begin(), bind.end());
    VkStatus s = ctx_.upload(buffers_[kLocal], 0, all.data(), sources[kLocal].bytes, "initial local poses");
    if (!s.ok()) return s;
    if (float_count_ > 0) {  // float curves start at 0 (as RigInstances::float_curves)
      const std::vector<float> zero(static_cast<std::size_t>(units) * float_count_, 0.0f);
      s = ctx_.upload(buffers_[kFloatCurves], 0, zero.data(), sources[kFloatCurves].bytes, "initial float curves");
      if (!s.ok()) return s;
    }
    if (has_frozen_) {
      std::vector<baked::PoseTransform> zero(static_cast<std::size_t>(per_unit_joints) * layer_count_,
                                             baked::PoseTransform{});
      s = ctx_.upload(buffers_[kFrozen], 0, zero.data(), sources[kFrozen].bytes, "initial frozen poses");
      if (!s.ok()) return s;
    }
  }
  if (poses_) {
    // No unit's matrices are written by the fused pass until it is read back.
    VkExpected<Buffer> b = ctx_.create_buffer(sources[kMatrixUnits].bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT,
                                              MemoryKind::kUpload, "matrix unit flags");
    if (!b.ok()) return b.status();
    matrix_staging_ = b.take();
    std::memset(matrix_staging_.mapped(), 0, static_cast<std::size_t>(sources[kMatrixUnits].bytes));
    VkStatus s = ctx_.upload(buffers_[kMatrixUnits], 0, matrix_staging_.mapped(), sources[kMatrixUnits].bytes,
                             "matrix unit flags");
    if (!s.ok()) return s;
  }
  {
    VkExpected<Buffer> b = ctx_.create_buffer(std::max<VkDeviceSize>(sources[kContributors].bytes + sources[kRequests].bytes, 16),
                                              VK_BUFFER_USAGE_TRANSFER_SRC_BIT, MemoryKind::kUpload, "pose staging");
    if (!b.ok()) return b.status();
    staging_ = b.take();
  }

  auto layout = ctx_.create_storage_set_layout(kBindingCount, "pose set layout");
  if (!layout.ok()) return layout.status();
  set_layout_ = layout.take();
  auto pool = ctx_.create_descriptor_pool(1, kBindingCount, "pose descriptor pool");
  if (!pool.ok()) return pool.status();
  descriptor_pool_ = pool.take();
  auto set = ctx_.allocate_descriptor_set(descriptor_pool_, set_layout_, "pose set");
  if (!set.ok()) return set.status();
  set_ = set.value();
  VkBuffer handles[kBindingCount];
  for (std::uint32_t i = 0; i < kBindingCount; ++i) handles[i] = buffers_[i].get();
  ctx_.write_storage_set(set_, handles);

  auto pl = ctx_.create_pipeline_layout(set_layout_, sizeof(PushConstants), "pose pipeline layout");
  if (!pl.ok()) return pl.status();
  pipeline_layout_ = pl.take();
  auto p0 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_segments_code(), "pose_segments");
  if (!p0.ok()) return p0.status();
  segments_ = p0.take();
  // pose_sample_blend.glsl's kChannelModes and kChannelLoop (constants 5, 6), for both sampling
  // pipelines: on CPU devices (lavapipe) together 0.49x sample_blend's time for dense64 and 0.69x
  // for the Fox; on an H200 the loop cost the pose pass 1.08-1.17x and the modes were within the
  // spread, so GPUs keep the general, unrolled form (2026-12-24). POSECAST_GPU_POSE_CHANNEL_MODES=0|1
  // and POSECAST_GPU_POSE_CHANNEL_LOOP=0|1 choose either on any device (the same bits).
  {
    const bool specialize_modes = env_on("POSECAST_GPU_POSE_CHANNEL_MODES") ||
                                  (cpu_device && !env_off("POSECAST_GPU_POSE_CHANNEL_MODES"));
    channel_modes_ = specialize_modes && rig_modes != 0 ? rig_modes : 3u;
    channel_loop_ = env_on("POSECAST_GPU_POSE_CHANNEL_LOOP") || (cpu_device && !env_off("POSECAST_GPU_POSE_CHANNEL_LOOP"));
  }
  // By constant ID (0-4 are the fused pass's; sample_blend has none of them).
  const std::uint32_t sample_spec[] = {0u, kLocalSize, 0u, 0u, 0u, channel_modes_, channel_loop_ ? 1u : 0u};
  auto p1 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_sample_blend_code(), "pose_sample_blend",
                                         sample_spec);
  if (!p1.ok()) return p1.status();
  sample_blend_ = p1.take();
  if (fused_) {
    // pose_fused.comp's kOneOverrideLayer (one_layer, above): the layer loop's common case,
    // specialized. Its kOneSegmentGroup (hoist): every clip has one time group, so a contributor's
    // segment is loaded once per contributor. POSECAST_GPU_POSE_HOIST=0 turns it off (the same bits).
    // kStorePairs: the local pose stored with 64-bit stores; POSECAST_GPU_POSE_STORE64=0: 32-bit.
    const bool pairs = !env_off("POSECAST_GPU_POSE_STORE64");
    // kJointCount: the rig's joint count compiled in; POSECAST_GPU_POSE_JOINTS_SPEC=0: from the push constant.
    const std::uint32_t joints = env_off("POSECAST_GPU_POSE_JOINTS_SPEC") ? 0u : joint_count_;
    const std::uint32_t spec[] = {one_layer ? 1u : 0u, fused_local_size_, hoist ? 1u : 0u, pairs ? 1u : 0u, joints,
                                  channel_modes_, channel_loop_ ? 1u : 0u};
    one_override_layer_ = one_layer;
    segment_per_contributor_ = hoist;
    auto p4 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_fused_code(), "pose_fused", spec);
    if (!p4.ok()) return p4.status();
    fused_pipeline_ = p4.take();
    // pose_one_layer.comp in its place where the rig allows it: 0.80x the pass's time on an H200,
    // 0.71x with the rig's channel modes compiled in (2026-12-24); POSECAST_GPU_POSE_ONE_LAYER=0:
    // pose_fused.comp. Workgroups of fused_local_size_ invocations, whole units.
    if (one_layer_fits) {
      // Each property's modes compiled in, so that a rig mixing Hermite and slerp channels (the
      // Fox) compiles one path per property: on an H100 the Fox's pass took 0.90x the time. On GPUs
      // a rig of one mode keeps it for every property: dense64's constant scales compiled as
      // constants cost it 1.04x there (the driver fit the module into 56 registers and 1,280 B of
      // shared memory, against 64 and none), where lavapipe took 0.92x (docs/performance.md,
      // 2026-12-25). POSECAST_GPU_POSE_PROPERTY_MODES=0|1: either form on any device (the same
      // bits).
      const std::uint32_t rig_each = (rig_modes != 0 ? rig_modes : 3u) * 0x15u;
      const bool by_property = env_on("POSECAST_GPU_POSE_PROPERTY_MODES") ||
                               ((cpu_device || rig_modes == 3u) && !env_off("POSECAST_GPU_POSE_PROPERTY_MODES"));
      property_modes_ = by_property ? property_modes_of(joint_channels) : rig_each;
      // Modes added to those (benchmarks: which property's paths cost what); only more paths, so
      // the same bits.
      if (const char* add = std::getenv("POSECAST_GPU_POSE_PROPERTY_MODES_ADD"); add != nullptr)
        property_modes_ |= static_cast<std::uint32_t>(std::strtoul(add, nullptr, 0)) & 0x3Fu;
      const std::uint32_t one_layer_spec[] = {0u, fused_local_size_, 0u, 0u, joints, property_modes_};
      auto p6 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_one_layer_code(), "pose_one_layer",
                                             one_layer_spec);
      if (!p6.ok()) return p6.status();
      // The read units' matrices from the local poses it stored: pose_fused.comp's kFromLocalPoses,
      // one dispatch with the hierarchy level by level in shared memory, where the hierarchy pass
      // has one invocation walk each unit's joints. Not on CPU devices, whose barriers made
      // pose_fused.comp 2.2x slower than the separate passes (docs/performance.md).
      if (env_on("POSECAST_GPU_POSE_LIST_MATRICES") || (!cpu_device && !env_off("POSECAST_GPU_POSE_LIST_MATRICES"))) {
        const std::uint32_t list_spec[] = {one_layer ? 1u : 0u, fused_local_size_, hoist ? 1u : 0u, pairs ? 1u : 0u,
                                           joints, channel_modes_, channel_loop_ ? 1u : 0u, 1u};
        auto p7 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_fused_code(), "pose_list_matrices",
                                               list_spec);
        if (!p7.ok()) return p7.status();
        list_matrices_ = p7.take();
      }
      fused_pipeline_ = p6.take();
      one_layer_pass_ = true;
    }
  }
  if (float_count_ > 0) {
    auto p5 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_float_curves_code(), "pose_float_curves");
    if (!p5.ok()) return p5.status();
    float_curves_pipeline_ = p5.take();
  }
  // Where no later tick reads a local pose, a run evaluates only the units it reads back.
  memoryless_ = local_poses_memoryless(*rig_);
  every_unit_ = env_on("POSECAST_GPU_POSE_EVERY_UNIT");
  auto p2 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_hierarchy_code(), "pose_hierarchy");
  if (!p2.ok()) return p2.status();
  hierarchy_ = p2.take();
  auto p3 = ctx_.create_compute_pipeline(pipeline_layout_, spirv::pose_skinning_code(), "pose_skinning");
  if (!p3.ok()) return p3.status();
  skinning_ = p3.take();

  auto slot = CommandSlot::create(ctx_, kTimestampCount, "pose commands");
  if (!slot.ok()) return slot.status();
  slot_ = slot.take();
  timings_.reserve(kTimestampCount - 1);
  return {};
}

void GpuPoseEvaluator::add_copies(VkCommandBuffer cb, const Buffer& src, VkDeviceSize unit_bytes,
                                  VkDeviceSize dst_base, std::span<const std::uint32_t> units) {
  copies_.clear();
  for (std::size_t i = 0; i < units.size(); ++i) {
    const VkDeviceSize from = units[i] * unit_bytes;
    const VkDeviceSize to = dst_base + i * unit_bytes;
    if (!copies_.empty() && copies_.back().srcOffset + copies_.back().size == from &&
        copies_.back().dstOffset + copies_.back().size == to) {
      copies_.back().size += unit_bytes;  // consecutive units: one region
    } else {
      copies_.push_back({from, to, unit_bytes});
    }
  }
  if (!copies_.empty())
    vkCmdCopyBuffer(cb, src.get(), readback_.get(), static_cast<std::uint32_t>(copies_.size()), copies_.data());
}

void GpuPoseEvaluator::record_dispatch(VkCommandBuffer cb, const Pipeline& pipeline, std::uint64_t invocations) {
  if (invocations == 0) return;  // a lazy run that reads no unit back
  const std::uint32_t max_x = std::max<std::uint32_t>(ctx_.limits().maxComputeWorkGroupCount[0], 1u);
  // Both run workgroups of whole units and walk them on a persistent grid.
  const bool fused = pipeline.get() == fused_pipeline_.get() || pipeline.get() == list_matrices_.get();
  const std::uint32_t local_size = fused ? fused_local_size_ : kLocalSize;
  std::uint64_t groups = (invocations + local_size - 1) / local_size;
  if (fused && fused_workgroup_cap_ > 0) groups = std::min<std::uint64_t>(groups, fused_workgroup_cap_);
  const std::uint32_t gx = static_cast<std::uint32_t>(std::min<std::uint64_t>(groups, max_x));
  const std::uint32_t gy = static_cast<std::uint32_t>((groups + gx - 1) / gx);
  // The float-curve and separate passes locate their own segments.
  const bool segments = fused || pipeline.get() == segments_.get();
  const PushConstants push{unit_count_,
                           joint_count_,
                           contributors_per_unit_,
                           layer_count_,
                           gx * local_size,
                           has_frozen_ ? 1u : 0u,
                           float_count_,
                           segments ? segment_groups_ : 0u,
                           capacity_,
                           read_units_only_ ? 1u : 0u,
                           read_units_only_ ? static_cast<std::uint32_t>(matrix_units_.size()) : 0u};
  vkCmdBindPipeline(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline.get());
  vkCmdPushConstants(cb, pipeline_layout_.get(), VK_SHADER_STAGE_COMPUTE_BIT, 0, sizeof(push), &push);
  vkCmdDispatch(cb, gx, gy, 1);
}

VkStatus GpuPoseEvaluator::record(const PoseRunOptions& o, bool upload_inputs) {
  std::span<const std::uint32_t> readback_units = o.readback_units;
  read_units_only_ = evaluates_read_units_only();
  VkCommandBuffer cb = slot_.cmd.handle;
  if (VkStatus b = slot_.begin("pose"); !b.ok()) return b;

  std::uint32_t ts = 0;
  const bool timestamps = slot_.has_timestamps();
  // Each timestamp after the first ends the interval it names.
  auto stamp = [&](VkPipelineStageFlagBits stage, const char* ends) {
    if (!timestamps) return;
    if (ts > 0) interval_names_[ts - 1] = ends;
    vkCmdWriteTimestamp(cb, stage, slot_.timestamps.get(), ts++);
  };
  if (timestamps) vkCmdResetQueryPool(cb, slot_.timestamps.get(), 0, kTimestampCount);
  stamp(VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, nullptr);

  // Pass "upload": this tick's contributors and requests, staging (compact planes) -> device.
  if (upload_inputs) {
    const std::array<UnitArray, 2> inputs = input_arrays();
    record_copy_from_compact(cb, staging_, 0, inputs[0], unit_count_);
    record_copy_from_compact(cb, staging_, VkDeviceSize{unit_count_} * inputs[0].unit_bytes, inputs[1], unit_count_);
  }
  if (matrix_upload_) {
    // The flags, then as much of the list as is in use. From the staging's size, not the device
    // buffer's: that is at least 16 bytes, so for fewer than 2 units larger.
    const VkDeviceSize used = (VkDeviceSize{capacity_} + matrix_units_.size()) * sizeof(std::uint32_t);
    const VkBufferCopy flags{0, 0, std::min(used, matrix_staging_.size())};
    vkCmdCopyBuffer(cb, matrix_staging_.get(), buffers_[kMatrixUnits].get(), 1, &flags);
  }
  stamp(VK_PIPELINE_STAGE_TRANSFER_BIT, "upload");
  memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT,
                 VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
  if (o.before != nullptr) {
    o.before->record(cb);  // ends with its writes made visible to compute reads
    // Its own timestamps time it; this interval keeps its commands out of the pose passes'.
    // Bottom of pipe: its last commands may be copies (the state, with readback_state), not dispatches.
    stamp(VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, kBeforeInterval);
  }

  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout_.get(), 0, 1, &set_, 0, nullptr);
  auto dispatch = [&](const Pipeline& pipeline, std::uint64_t invocations) { record_dispatch(cb, pipeline, invocations); };
  // A lazy run's pose passes go over the list of the units read back (pose_common.glsl, pass_unit).
  const std::uint64_t pass_units = read_units_only_ ? matrix_units_.size() : unit_count_;
  const std::uint64_t unit_joints = pass_units * joint_count_;
  const std::uint64_t unit_floats = static_cast<std::uint64_t>(unit_count_) * float_count_;
  if (o.pose_passes && segment_groups_ > 0) {
    dispatch(segments_, pass_units * contributors_per_unit_ * segment_groups_);
    stamp(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, "segments");
    memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
  }
  if (fused_) {
    // Workgroups of fused_local_size_ / joints whole units (pose_fused.comp).
    const std::uint64_t units_per_group = fused_local_size_ / joint_count_;
    if (o.pose_passes)
      dispatch(fused_pipeline_, (pass_units + units_per_group - 1) / units_per_group * fused_local_size_);
    if (o.pose_passes && float_count_ > 0) dispatch(float_curves_pipeline_, unit_floats);  // timed with "pose"
    if (o.pose_passes && one_layer_pass_ && !matrix_units_.empty()) {
      // pose_one_layer.comp writes local poses only: the read units' matrices over their list, by
      // pose_fused.comp from those poses or by the hierarchy and skinning passes (the fused pass's
      // operations, so the same bits).
      const bool listed = read_units_only_;
      read_units_only_ = true;
      memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                     VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
      if (list_matrices_pass()) {
        const std::uint64_t read = matrix_units_.size();
        dispatch(list_matrices_, (read + units_per_group - 1) / units_per_group * fused_local_size_);
      } else {
        dispatch(hierarchy_, matrix_units_.size());
        memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                       VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
        dispatch(skinning_, matrix_units_.size() * joint_count_);
      }
      read_units_only_ = listed;
    }
    stamp(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, "pose");
  } else {
    // Each pass reads what the previous wrote: shader write -> shader read barriers between them.
    if (o.pose_passes) dispatch(sample_blend_, unit_joints);
    if (o.pose_passes && float_count_ > 0) dispatch(float_curves_pipeline_, unit_floats);  // timed with "sample_blend"
    stamp(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, "sample_blend");
    memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
    if (o.pose_passes) dispatch(hierarchy_, pass_units);
    stamp(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, "hierarchy");
    memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
    if (o.pose_passes) dispatch(skinning_, unit_joints);
    stamp(VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, "skinning");
  }

  // Pass "readback": only the requested units, into their slots of the readback buffer.
  memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                 VK_ACCESS_TRANSFER_READ_BIT);
  if (!readback_units.empty()) {
    const VkDeviceSize local_unit = VkDeviceSize{joint_count_} * sizeof(baked::PoseTransform);
    const VkDeviceSize mat_unit = VkDeviceSize{joint_count_} * sizeof(baked::Mat3x4);
    const VkDeviceSize model_base = VkDeviceSize{readback_capacity_} * local_unit;
    const VkDeviceSize skin_base = model_base + VkDeviceSize{readback_capacity_} * mat_unit;
    add_copies(cb, buffers_[kLocal], local_unit, 0, readback_units);
    add_copies(cb, buffers_[kModel], mat_unit, model_base, readback_units);
    add_copies(cb, buffers_[kSkin], mat_unit, skin_base, readback_units);
    if (float_count_ > 0) {
      const VkDeviceSize floats_base = skin_base + VkDeviceSize{readback_capacity_} * mat_unit;
      add_copies(cb, buffers_[kFloatCurves], VkDeviceSize{float_count_} * sizeof(float), floats_base, readback_units);
    }
  }
  if (o.readback_frozen && has_frozen_) {
    const VkBufferCopy all{0, 0, buffers_[kFrozen].size()};
    vkCmdCopyBuffer(cb, buffers_[kFrozen].get(), frozen_readback_.get(), 1, &all);
  }
  stamp(VK_PIPELINE_STAGE_TRANSFER_BIT, "readback");
  stamps_written_ = ts;
  read_units_only_ = false;
  memory_barrier(cb, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_ACCESS_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_HOST_BIT,
                 VK_ACCESS_HOST_READ_BIT);
  return slot_.end("pose");
}

VkStatus GpuPoseEvaluator::evaluate(std::span<const baked::Contributor> contributors,
                                    std::span<const baked::LayerPoseRequest> requests,
                                    std::span<const std::uint32_t> readback_units) {
  PoseRunOptions o;
  o.contributors = contributors;
  o.requests = requests;
  o.readback_units = readback_units;
  return run(o);
}

VkStatus GpuPoseEvaluator::ensure_readback(std::uint32_t units, bool frozen) {
  if (units > readback_capacity_) {
    const VkDeviceSize per_unit =
        VkDeviceSize{joint_count_} * (sizeof(baked::PoseTransform) + 2 * sizeof(baked::Mat3x4)) +
        VkDeviceSize{float_count_} * sizeof(float);
    readback_ = Buffer();
    readback_capacity_ = 0;
    VkExpected<Buffer> rb = ctx_.create_buffer(per_unit * units, VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                                               MemoryKind::kReadback, "pose readback");
    if (!rb.ok()) return rb.status();
    readback_ = rb.take();
    readback_capacity_ = units;
  }
  if (frozen && has_frozen_ && !frozen_readback_.get()) {
    VkExpected<Buffer> rb = ctx_.create_buffer(buffers_[kFrozen].size(), VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                                               MemoryKind::kReadback, "frozen pose readback");
    if (!rb.ok()) return rb.status();
    frozen_readback_ = rb.take();
  }
  return {};
}

VkStatus GpuPoseEvaluator::submit(const PoseRunOptions& o) {
  if (in_flight_) {
    VkStatus w = wait();  // one evaluation in flight at a time: the buffers are single
    if (!w.ok()) return w;
  }
  readback_count_ = 0;  // until this evaluation has completed, nothing is readable
  frozen_valid_ = false;
  std::span<const baked::Contributor> contributors = o.contributors;
  std::span<const baked::LayerPoseRequest> requests = o.requests;
  std::span<const std::uint32_t> readback_units = o.readback_units;
  if (!poses_ && (o.pose_passes || !readback_units.empty() || o.readback_frozen)) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                             "GpuPoseEvaluator::evaluate: created without pose buffers (PoseStorage::kInputsOnly): "
                             "no pose passes, no readback");
  }
  const std::size_t want_contrib = std::size_t{unit_count_} * contributors_per_unit_;
  const std::size_t want_requests = std::size_t{unit_count_} * layer_count_;
  if ((o.upload_inputs && (contributors.size() != want_contrib || requests.size() != want_requests)) ||
      readback_units.size() > unit_count_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                             "GpuPoseEvaluator::evaluate: expected " + std::to_string(want_contrib) +
                                 " contributors, " + std::to_string(want_requests) + " requests, at most " +
                                 std::to_string(unit_count_) + " readback units");
  }
  // Validate what the shaders index with, so bad input cannot read out of bounds on the GPU.
  const std::uint32_t clip_count = static_cast<std::uint32_t>(rig_->clips.size());
  for (std::uint32_t u = 0; o.upload_inputs && u < unit_count_; ++u) {
    std::size_t slot = std::size_t{u} * contributors_per_unit_;
    for (std::uint32_t l = 0; l < layer_count_; ++l) {
      const baked::BakedLayer& layer = rig_->layers[l];
      const std::uint32_t n = std::min(requests[std::size_t{u} * layer_count_ + l].contributor_count,
                                       layer.max_contributors);
      for (std::uint32_t c = 0; c < n; ++c) {
        const std::uint32_t clip = contributors[slot + c].clip;
        const bool bad_ref = layer.blending == baked::LAYER_ADDITIVE && clip < clip_count &&
                             (rig_->clips[clip].reference_pose == baked::PC_NONE ||
                              std::size_t{rig_->clips[clip].reference_pose} + joint_count_ > rig_->reference_poses.size());
        if (clip >= clip_count || bad_ref) {
          return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                                   "GpuPoseEvaluator::evaluate: unit " + std::to_string(u) + " layer " +
                                       std::to_string(l) + " contributor " + std::to_string(c) +
                                       (bad_ref ? " has no reference pose" : " names a clip out of range"));
        }
      }
      slot += layer.max_contributors;
    }
  }
  for (std::uint32_t unit : readback_units) {
    if (unit >= unit_count_) {
      return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                               "GpuPoseEvaluator::evaluate: readback unit " + std::to_string(unit) + " out of range");
    }
  }

  VkStatus s = ensure_readback(static_cast<std::uint32_t>(readback_units.size()), o.readback_frozen);
  if (!s.ok()) return s;
  matrix_upload_ = false;
  const bool lazy = evaluates_read_units_only();
  if ((fused_ || lazy) && poses_) {
    // The fused pass writes model/skinning matrices only for the units read back: a world of a
    // million units streams a few thousand, and the rest never leave the chip (176 -> 80 bytes
    // per joint and tick). complete_matrices() fills in the others when the host asks for all.
    // The same flags name the units whose poses a lazy run evaluates (evaluates_read_units_only).
    matrix_scratch_.assign(readback_units.begin(), readback_units.end());
    std::sort(matrix_scratch_.begin(), matrix_scratch_.end());
    matrix_scratch_.erase(std::unique(matrix_scratch_.begin(), matrix_scratch_.end()), matrix_scratch_.end());
    if (matrix_scratch_ != matrix_units_) {
      auto* flags = static_cast<std::uint32_t*>(matrix_staging_.mapped());
      for (std::uint32_t u : matrix_units_) flags[u] = 0;
      for (std::uint32_t u : matrix_scratch_) flags[u] = 1;
      std::copy(matrix_scratch_.begin(), matrix_scratch_.end(), flags + capacity_);  // the list after the flags
      matrix_units_.swap(matrix_scratch_);
      matrix_upload_ = true;
    }
  }
  if (poses_ && o.pose_passes) {
    const bool all_read = (fused_ || lazy) && matrix_units_.size() == unit_count_;
    matrices_complete_ = fused_ ? all_read : !lazy || all_read;  // the separate passes: every unit evaluated
    locals_complete_ = !lazy || all_read;
  }
  if (o.upload_inputs) {
    const std::array<UnitArray, 2> inputs = input_arrays();
    auto* staging = static_cast<unsigned char*>(staging_.mapped());
    compact_from_rows(inputs[0], contributors.data(), unit_count_, staging);
    compact_from_rows(inputs[1], requests.data(), unit_count_,
                      staging + VkDeviceSize{unit_count_} * inputs[0].unit_bytes);
  }

  s = record(o, o.upload_inputs);
  if (!s.ok()) return s;
  // Taken before the call: a CPU device (lavapipe) may start the work, and write its first
  // timestamp, before vkQueueSubmit returns (1.3 ms before, under AddressSanitizer).
  submitted_host_ns_ = monotonic_ns();
  s = ctx_.submit(slot_.cmd, slot_.fence, "pose");
  if (!s.ok()) return s;
  in_flight_ = true;
  submitted_readback_count_ = static_cast<std::uint32_t>(readback_units.size());
  submitted_frozen_ = o.readback_frozen;
  return {};
}

VkStatus GpuPoseEvaluator::run(const PoseRunOptions& o) {
  VkStatus s = submit(o);
  return s.ok() ? wait() : s;
}

VkStatus GpuPoseEvaluator::wait() {
  if (!in_flight_) return {};
  in_flight_ = false;
  VkStatus s = ctx_.wait_and_reset(slot_.fence, UINT64_MAX, "pose");
  if (!s.ok()) return s;
  const std::uint64_t waited_host_ns = monotonic_ns();
  if (readback_.get()) {
    s = readback_.invalidate();
    if (!s.ok()) return s;
  }
  if (submitted_frozen_ && frozen_readback_.get()) {
    s = frozen_readback_.invalidate();
    if (!s.ok()) return s;
    frozen_valid_ = true;
  }
  readback_count_ = submitted_readback_count_;

  timings_.clear();
  if (slot_.has_timestamps()) {
    std::uint64_t stamps[kTimestampCount] = {};
    VkResult r = vkGetQueryPoolResults(ctx_.device(), slot_.timestamps.get(), 0, stamps_written_, sizeof(stamps), stamps,
                                       sizeof(std::uint64_t), VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT);
    if (r != VK_SUCCESS) return VkStatus::failure(r, "vkGetQueryPoolResults (pose)");
    const double ns_per_tick = static_cast<double>(ctx_.info().timestamp_period_ns);
    for (std::uint32_t i = 0; i + 1 < stamps_written_; ++i) {
      const double dt = static_cast<double>(stamps[i + 1] - stamps[i]) * ns_per_tick;
      timings_.push_back({interval_names_[i], dt * 1e-6});
    }
    latency_.reset();
    if (const std::optional<VulkanContext::ClockPair> now = ctx_.calibrate(); now && stamps_written_ >= 2) {
      // A stamp's host time (ms after the submission): the calibration's, less the device ticks
      // since the stamp.
      const std::uint32_t bits = ctx_.info().timestamp_valid_bits;
      const std::uint64_t mask = bits >= 64 ? ~std::uint64_t{0} : (std::uint64_t{1} << bits) - 1u;
      auto host_ms = [&](std::uint64_t stamp) {
        // Ticks from the stamp to the calibration, modulo the counter's wrap; a stamp the clocks'
        // deviation puts after the calibration counts negative.
        const std::uint64_t ahead = (now->device_ticks - stamp) & mask;
        const double ticks = ahead <= mask / 2 ? static_cast<double>(ahead)
                                               : -static_cast<double>((stamp - now->device_ticks) & mask);
        // Relative to the submission, so that no absolute clock value goes through a double.
        const auto since_submit = static_cast<double>(static_cast<std::int64_t>(now->host_ns - submitted_host_ns_));
        return (since_submit - ticks * ns_per_tick) * 1e-6;
      };
      const double first = host_ms(stamps[0]), last = host_ms(stamps[stamps_written_ - 1]);
      const double waited = static_cast<double>(static_cast<std::int64_t>(waited_host_ns - submitted_host_ns_)) * 1e-6;
      latency_ = SubmissionLatency{first, last - first, waited - last};
    }
  }
  return {};
}

GpuPoseEvaluator::~GpuPoseEvaluator() {
  if (in_flight_) {
    VkFence f = slot_.fence.get();
    vkWaitForFences(ctx_.device(), 1, &f, VK_TRUE, UINT64_MAX);  // a lost device returns at once
  }
}

VkStatus GpuPoseEvaluator::upload_state(std::span<const baked::PoseTransform> local,
                                        std::span<const baked::PoseTransform> frozen, std::span<const float> floats) {
  if (!poses_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                             "GpuPoseEvaluator::upload_state: created without pose buffers (PoseStorage::kInputsOnly)");
  }
  const std::size_t unit_joints = std::size_t{unit_count_} * joint_count_;
  if (local.size() != unit_joints || (!frozen.empty() && (!has_frozen_ || frozen.size() != unit_joints * layer_count_)) ||
      (!floats.empty() && floats.size() != std::size_t{unit_count_} * float_count_)) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator::upload_state: wrong sizes");
  }
  if (VkStatus w = wait(); !w.ok()) return w;
  matrices_complete_ = false;  // the new local poses' matrices are computed by the next run
  // Current for every unit; and until the next run, whose state machines write every unit's
  // contributors, there are none to evaluate them from (complete_local_poses).
  locals_complete_ = true;
  VkStatus s = ctx_.upload(buffers_[kLocal], 0, local.data(), local.size_bytes(), "local poses");
  if (s.ok() && !floats.empty())
    s = ctx_.upload(buffers_[kFloatCurves], 0, floats.data(), floats.size_bytes(), "float curves");
  if (!s.ok() || frozen.empty()) return s;
  return ctx_.upload(buffers_[kFrozen], 0, frozen.data(), frozen.size_bytes(), "frozen poses");
}

VkStatus GpuPoseEvaluator::download_state(std::span<baked::PoseTransform> local, std::span<baked::Mat3x4> model,
                                          std::span<baked::Mat3x4> skin, std::span<baked::PoseTransform> frozen,
                                          std::span<float> floats) {
  if (!poses_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                             "GpuPoseEvaluator::download_state: created without pose buffers (PoseStorage::kInputsOnly)");
  }
  const std::size_t unit_joints = std::size_t{unit_count_} * joint_count_;
  auto bad = [&](std::size_t n, std::size_t want) { return n != 0 && n != want; };
  if (bad(local.size(), unit_joints) || bad(model.size(), unit_joints) || bad(skin.size(), unit_joints) ||
      bad(floats.size(), std::size_t{unit_count_} * float_count_) ||
      (!frozen.empty() && (!has_frozen_ || frozen.size() != unit_joints * layer_count_))) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator::download_state: wrong sizes");
  }
  if (VkStatus w = wait(); !w.ok()) return w;
  if (!local.empty() || !model.empty() || !skin.empty()) {
    if (VkStatus c = complete_local_poses(); !c.ok()) return c;
  }
  if (!model.empty() || !skin.empty()) {
    if (VkStatus c = complete_matrices(); !c.ok()) return c;
  }
  VkStatus s = ctx_.download(buffers_[kLocal], 0, local.data(), local.size_bytes(), "local poses");
  if (s.ok()) s = ctx_.download(buffers_[kModel], 0, model.data(), model.size_bytes(), "model poses");
  if (s.ok()) s = ctx_.download(buffers_[kSkin], 0, skin.data(), skin.size_bytes(), "skinning matrices");
  if (s.ok()) s = ctx_.download(buffers_[kFrozen], 0, frozen.data(), frozen.size_bytes(), "frozen poses");
  if (s.ok()) s = ctx_.download(buffers_[kFloatCurves], 0, floats.data(), floats.size_bytes(), "float curves");
  return s;
}

std::array<UnitArray, 2> GpuPoseEvaluator::input_arrays(const PoseUnitRows& rows) const {
  // In record planes of capacity_ units (the shaders' unit_stride).
  return {UnitArray{&buffers_[kContributors], VkDeviceSize{contributors_per_unit_} * sizeof(baked::Contributor),
                    rows.contributors.data(), rows.contributors.size_bytes(), capacity_},
          UnitArray{&buffers_[kRequests], VkDeviceSize{layer_count_} * sizeof(baked::LayerPoseRequest),
                    rows.requests.data(), rows.requests.size_bytes(), capacity_}};
}

std::vector<UnitArray> GpuPoseEvaluator::unit_arrays(const PoseUnitRows& rows) const {
  auto array = [&](Binding b, VkDeviceSize unit_bytes, const void* host, VkDeviceSize host_bytes) {
    return UnitArray{&buffers_[b], unit_bytes, host, host_bytes};
  };
  const VkDeviceSize j = joint_count_;
  const std::array<UnitArray, 2> inputs = input_arrays(rows);
  std::vector<UnitArray> a(inputs.begin(), inputs.end());
  if (!poses_) return a;  // kInputsOnly: no pose buffers
  a.push_back(array(kLocal, j * sizeof(baked::PoseTransform), rows.local.data(), rows.local.size_bytes()));
  a.push_back(array(kModel, j * sizeof(baked::Mat3x4), rows.model.data(), rows.model.size_bytes()));
  a.push_back(array(kSkin, j * sizeof(baked::Mat3x4), rows.skin.data(), rows.skin.size_bytes()));
  if (has_frozen_)
    a.push_back(array(kFrozen, j * layer_count_ * sizeof(baked::PoseTransform), rows.frozen.data(),
                      rows.frozen.size_bytes()));
  if (float_count_ > 0)
    a.push_back(array(kFloatCurves, VkDeviceSize{float_count_} * sizeof(float), rows.float_curves.data(),
                      rows.float_curves.size_bytes()));
  return a;
}

VkStatus GpuPoseEvaluator::edit_units(const UnitEdits& edits, const PoseUnitRows& rows) {
  if (edits.unit_count > capacity_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator::edit_units: " +
                                                                 std::to_string(edits.unit_count) + " units, room for " +
                                                                 std::to_string(capacity_));
  }
  for (std::uint32_t s : edits.host_slots) {
    if (s >= edits.unit_count)
      return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED, "GpuPoseEvaluator::edit_units: unit " +
                                                                   std::to_string(s) + " out of range");
  }
  if (VkStatus w = wait(); !w.ok()) return w;
  const std::vector<UnitArray> arrays = unit_arrays(rows);
  VkStatus s = apply_unit_edits(ctx_, slot_, edit_staging_, arrays, edits, "unit edits (poses)");
  if (!s.ok()) return s;
  unit_count_ = edits.unit_count;
  // The last run's read-back rows and matrices no longer match the slots.
  readback_count_ = 0;
  frozen_valid_ = false;
  matrices_complete_ = false;
  return {};
}

VkStatus GpuPoseEvaluator::copy_units_from(GpuPoseEvaluator& old) {
  if (old.rig_ != rig_ || old.poses_ != poses_ || old.unit_count_ > capacity_) {
    return VkStatus::failure(VK_ERROR_INITIALIZATION_FAILED,
                             "GpuPoseEvaluator::copy_units_from: another rig, storage or too many units");
  }
  if (VkStatus w = old.wait(); !w.ok()) return w;
  if (VkStatus w = wait(); !w.ok()) return w;
  const PoseUnitRows none;
  VkStatus s = copy_unit_rows(ctx_, slot_, old.unit_arrays(none), unit_arrays(none), old.unit_count_,
                              "unit rows into larger buffers (poses)");
  if (!s.ok()) return s;
  unit_count_ = old.unit_count_;
  matrices_complete_ = false;
  // The inputs came along (contributors and requests are unit arrays), so poses the old buffers
  // had not evaluated can still be, here.
  locals_complete_ = old.locals_complete_;
  return {};
}

// After runs that evaluated only the read-back units (evaluates_read_units_only): the segments
// and fused passes (or sample_blend) over every unit from the inputs still in their buffers, the
// last run's (the same bits as if it had evaluated them). Units created since carry their rows:
// a World's new unit has no contributors, so its uploaded local pose passes through (L6).
VkStatus GpuPoseEvaluator::complete_local_poses() {
  if (locals_complete_) return {};
  VkCommandBuffer cb = slot_.cmd.handle;
  if (VkStatus b = slot_.begin("pose local poses"); !b.ok()) return b;
  read_units_only_ = false;
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout_.get(), 0, 1, &set_, 0, nullptr);
  if (segment_groups_ > 0) {  // (fused only)
    record_dispatch(cb, segments_, std::uint64_t{unit_count_} * contributors_per_unit_ * segment_groups_);
    memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                   VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
  }
  if (fused_) {
    const std::uint64_t units_per_group = fused_local_size_ / joint_count_;
    record_dispatch(cb, fused_pipeline_, (unit_count_ + units_per_group - 1) / units_per_group * fused_local_size_);
  } else {
    record_dispatch(cb, sample_blend_, std::uint64_t{unit_count_} * joint_count_);
  }
  memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                 VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT,
                 VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_TRANSFER_READ_BIT);
  VkStatus s = slot_.end("pose local poses");
  if (s.ok()) s = ctx_.submit(slot_.cmd, slot_.fence, "pose local poses");
  if (s.ok()) s = ctx_.wait_and_reset(slot_.fence, UINT64_MAX, "pose local poses");
  if (s.ok()) locals_complete_ = true;
  return s;
}

// After runs that wrote only the read-back units' matrices (fused, or lazy): the hierarchy and
// skinning passes over every unit from the current local poses (the same bits as the fused pass).
VkStatus GpuPoseEvaluator::complete_matrices() {
  if (matrices_complete_) return {};
  VkCommandBuffer cb = slot_.cmd.handle;
  if (VkStatus b = slot_.begin("pose matrices"); !b.ok()) return b;
  vkCmdBindDescriptorSets(cb, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_layout_.get(), 0, 1, &set_, 0, nullptr);
  record_dispatch(cb, hierarchy_, unit_count_);
  memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT,
                 VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_READ_BIT);
  record_dispatch(cb, skinning_, static_cast<std::uint64_t>(unit_count_) * joint_count_);
  memory_barrier(cb, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, VK_ACCESS_SHADER_WRITE_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT,
                 VK_ACCESS_TRANSFER_READ_BIT);
  VkStatus s = slot_.end("pose matrices");
  if (s.ok()) s = ctx_.submit(slot_.cmd, slot_.fence, "pose matrices");
  if (s.ok()) s = ctx_.wait_and_reset(slot_.fence, UINT64_MAX, "pose matrices");
  if (s.ok()) matrices_complete_ = true;
  return s;
}

std::span<const baked::PoseTransform> GpuPoseEvaluator::frozen() const {
  if (!frozen_valid_) return {};
  return {static_cast<const baked::PoseTransform*>(frozen_readback_.mapped()),
          std::size_t{unit_count_} * layer_count_ * joint_count_};
}

std::span<const baked::PoseTransform> GpuPoseEvaluator::local(std::uint32_t i) const {
  if (i >= readback_count_) return {};
  const auto* base = static_cast<const baked::PoseTransform*>(readback_.mapped());
  return {base + std::size_t{i} * joint_count_, joint_count_};
}

std::span<const baked::Mat3x4> GpuPoseEvaluator::model(std::uint32_t i) const {
  if (i >= readback_count_) return {};
  const auto* bytes = static_cast<const unsigned char*>(readback_.mapped());
  const std::size_t model_base = std::size_t{readback_capacity_} * joint_count_ * sizeof(baked::PoseTransform);
  const auto* base = reinterpret_cast<const baked::Mat3x4*>(bytes + model_base);
  return {base + std::size_t{i} * joint_count_, joint_count_};
}

std::span<const baked::Mat3x4> GpuPoseEvaluator::skin(std::uint32_t i) const {
  if (i >= readback_count_) return {};
  const auto* bytes = static_cast<const unsigned char*>(readback_.mapped());
  const std::size_t skin_base = std::size_t{readback_capacity_} * joint_count_ *
                                (sizeof(baked::PoseTransform) + sizeof(baked::Mat3x4));
  const auto* base = reinterpret_cast<const baked::Mat3x4*>(bytes + skin_base);
  return {base + std::size_t{i} * joint_count_, joint_count_};
}

std::span<const float> GpuPoseEvaluator::float_curves(std::uint32_t i) const {
  if (i >= readback_count_ || float_count_ == 0) return {};
  const auto* bytes = static_cast<const unsigned char*>(readback_.mapped());
  const std::size_t base = std::size_t{readback_capacity_} * joint_count_ *
                           (sizeof(baked::PoseTransform) + 2 * sizeof(baked::Mat3x4));
  const auto* f = reinterpret_cast<const float*>(bytes + base);
  return {f + std::size_t{i} * float_count_, float_count_};
}

}  // namespace posecast::vk
