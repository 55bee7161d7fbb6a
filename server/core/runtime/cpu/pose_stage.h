// Pose stage of the CPU tick (pipeline steps 3–5): sample every contributor (Hermite / slerp),
// blend contributors and layers (Q1–Q3, L4–L7, frozen poses I6), local -> model space
// (hierarchy), and skinning matrices (model x inverse bind).
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/runtime/cpu/sampling.h"
#include "core/runtime/world_data.h"

namespace posecast::cpu {

// Per-thread scratch, sized once for the largest rig; never reallocated during a tick.
// A joint's blend accumulator, 4 floats per property so that SSE2 can work on whole vectors.
struct alignas(16) JointAccum {
  float t[4];
  float r[4];
  float s[4];
};

struct alignas(16) Vec4 {
  float v[4];
};

// Rotation accumulators of 4 joints, SoA (lane = joint).
struct alignas(16) RotBlock {
  float x[4];
  float y[4];
  float z[4];
  float w[4];
};

// Instruction set of evaluate_poses' hierarchy and skinning (units in vector lanes): SSE2 (4
// units per vector, any x86-64) or AVX2 (8 units, chosen at run time where the CPU has it).
// Both give the same bits.
enum class PoseIsa : std::uint8_t { kSse2, kAvx2 };
PoseIsa best_pose_isa();  // kAvx2 where the CPU (and OS) support it, else kSse2

// The fused path's per-rig channel plan (built by evaluate_poses on first use of a rig, cached
// per scratch for the last 4 rigs): every clip's channels sorted by evaluation kind, so that
// sampling runs branch-free lists. Building one allocates (once per rig and scratch, like
// reserve); evaluating with it does not.
struct PlanChannel {
  std::uint32_t slot;   // joint * 3 + CHANNEL_SLOT_*
  std::uint32_t coeff;  // into rig.coeffs
  std::uint32_t group;  // time group - clip.first_time_group (Hermite, slerp)
  std::uint32_t extra;  // bit 0: animated (L6); slerp: key_count << 1
};
struct PlanClip {
  std::uint32_t first;     // into PosePlan::channels: hermite, then constant, then slerp entries
  std::uint32_t hermite;   // counts
  std::uint32_t constant;
  std::uint32_t slerp;
  bool fused;              // false: a channel the fused path does not handle (general path)
};
struct PosePlan {
  std::weak_ptr<const BakedRig> rig;  // identity of the planned rig (the control block outlives it)
  std::uint32_t joints = 0;
  std::uint32_t padded = 0;                 // joints rounded up to 4
  std::vector<PlanClip> clips;
  std::vector<PlanChannel> channels;
  std::vector<std::uint32_t> norm_wd;       // clip * padded + joint: ~0 if the rotation is normalized (K7), write defaults on
  std::vector<std::uint32_t> norm_anim;     // the same, write defaults off (only animated channels are evaluated)
  std::vector<std::uint16_t> animated;      // clip * (padded / 4) + block: bit lane*3 + slot = animated
  // Per clip, padded * 3 sampled values whose constant channels (and padding joints) are filled
  // once here: a write-defaults contributor only evaluates its Hermite / slerp lists into them.
  // Empty when too large (kMaxClipSampleBytes); then every contributor uses PoseScratch::samples.
  std::vector<Vec4> clip_samples;
  std::uint64_t last_use = 0;               // PoseScratch::plan_clock when last used (cache replacement)
};

struct PoseScratch {
  std::vector<baked::PoseTransform> sample;  // one contributor's sampled local pose
  std::vector<float> accum;                  // float-curve blend accumulators (the layer's floats)
  std::vector<baked::PoseTransform> layer;   // a layer's pose (blend accumulator) before compositing
  std::vector<float> float_ref;              // additive layers: reference float curve values
  std::vector<std::uint8_t> written;         // per property (joint*3 + slot, then floats): L6
  std::vector<SegmentRef> segments;          // one K2 lookup per time group of the sampled clip
  std::vector<JointAccum> joint_accum;       // evaluate_poses' layer accumulators (t, s; r at the end)
  std::vector<RotBlock> rot_accum;           // evaluate_poses' rotation accumulators, (joints+3)/4
  std::vector<float> model_soa;              // model matrices of 8 units, SoA (+ alignment slack)
  PoseIsa isa = best_pose_isa();             // tests set kSse2 to compare the two paths
  PosePlan plans[4];                         // fused path: channel plans of the last rigs used (LRU)
  std::uint64_t plan_clock = 0;
  std::vector<Vec4> samples;                 // fused path: sampled values, [contributor][padded joint][slot]
  // Grows only (no-op when already large enough), so calling it every tick allocates nothing.
  void reserve(std::uint32_t joint_count, std::uint32_t float_curve_count);
};

// Evaluates units [begin, end) from r.contributors / r.pose_requests into r.local_poses,
// r.model_poses, r.skinning and r.float_curves. Safe to run concurrently on disjoint ranges.
void evaluate_poses(RigInstances& r, std::uint32_t begin, std::uint32_t end, PoseScratch& scratch);

// The scalar reference implementation (pose_stage_scalar.cpp): same contract and bit-identical
// results; it defines the evaluation order that evaluate_poses (SSE2 / AVX2) and the GLSL port follow.
void evaluate_poses_scalar(RigInstances& r, std::uint32_t begin, std::uint32_t end, PoseScratch& scratch);

}  // namespace posecast::cpu
