// Pose stage of the CPU tick (pipeline steps 3–5): sample every contributor (Hermite / slerp),
// blend contributors and layers (Q1–Q3, L4–L7, frozen poses I6), local -> model space
// (hierarchy), and skinning matrices (model x inverse bind).
#pragma once

#include <cstdint>
#include <vector>

#include "core/runtime/world_data.h"

namespace posecast::cpu {

// Per-thread scratch, sized once for the largest rig; never reallocated during a tick.
struct PoseScratch {
  std::vector<baked::PoseTransform> sample;  // one contributor's sampled local pose
  std::vector<float> accum;                  // blend accumulators
  std::vector<baked::PoseTransform> layer;   // a layer's pose before compositing
  void reserve(std::uint32_t joint_count, std::uint32_t float_curve_count);
};

// Evaluates units [begin, end) from r.contributors / r.pose_requests into r.local_poses,
// r.model_poses, r.skinning and r.float_curves. Safe to run concurrently on disjoint ranges.
void evaluate_poses(RigInstances& r, std::uint32_t begin, std::uint32_t end, PoseScratch& scratch);

}  // namespace posecast::cpu
