// Motion evaluation for one state instance: the clip leaves of its motion with their effective
// weights (B4), time-scale signs and cycle offsets (B3), and the motion's duration L (S2, B2).
// Nested blend trees are walked with an explicit stack of BLEND_MAX_DEPTH frames (no recursion),
// so the same code ports to a GLSL compute shader.
#pragma once

#include <cstdint>

#include "core/bake/baked_rig.h"

namespace posecast::cpu {

struct MotionLeaf {
  std::uint32_t clip;  // clip index
  float weight;        // product of blend weights on the path (B4); never 0 (B6)
  float sign;          // sign of the product of time scales on the path (B3)
  float offset;        // sum of child cycle offsets on the path (B3)
};

struct MotionEval {
  MotionLeaf leaves[baked::STATE_MAX_LEAVES];  // depth-first child order (Q1, E6)
  std::uint32_t count = 0;
  float duration = 1.0f;  // seconds, > 0
};

// Value of parameter p as a float: floats as is, ints converted (C5), bools/triggers 0 or 1.
float parameter_value(const BakedRig& rig, const std::uint32_t* params, std::uint32_t p);

// Evaluates a motion (MOTION_* kind and index) at the unit's parameter values.
void evaluate_motion(const BakedRig& rig, const std::uint32_t* params, std::uint32_t kind, std::uint32_t index,
                     MotionEval& out);

}  // namespace posecast::cpu
