// Pose stage of the CPU tick (pipeline steps 3–5): sample every contributor (Hermite / slerp),
// blend contributors and layers (Q1–Q3, L4–L7, frozen poses I6), local -> model space
// (hierarchy), and skinning matrices (model x inverse bind).
#pragma once

#include <cstdint>
#include <vector>

#include "core/runtime/cpu/sampling.h"
#include "core/runtime/world_data.h"

namespace posecast::cpu {

// Per-thread scratch, sized once for the largest rig; never reallocated during a tick.
struct PoseScratch {
  std::vector<baked::PoseTransform> sample;  // one contributor's sampled local pose
  std::vector<float> accum;                  // float-curve blend accumulators (the layer's floats)
  std::vector<baked::PoseTransform> layer;   // a layer's pose (blend accumulator) before compositing
  std::vector<float> float_ref;              // additive layers: reference float curve values
  std::vector<std::uint8_t> written;         // per property (joint*3 + slot, then floats): L6
  std::vector<SegmentRef> segments;          // one K2 lookup per time group of the sampled clip
  // Grows only (no-op when already large enough), so calling it every tick allocates nothing.
  void reserve(std::uint32_t joint_count, std::uint32_t float_curve_count);
};

// Evaluates units [begin, end) from r.contributors / r.pose_requests into r.local_poses,
// r.model_poses, r.skinning and r.float_curves. Safe to run concurrently on disjoint ranges.
void evaluate_poses(RigInstances& r, std::uint32_t begin, std::uint32_t end, PoseScratch& scratch);

}  // namespace posecast::cpu
