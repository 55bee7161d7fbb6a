// Clip sampling (pipeline step 3): evaluates every channel of a baked clip at one time.
#pragma once

#include <cstdint>
#include <span>

#include "core/bake/baked_rig.h"

namespace posecast::cpu {

// Samples clip `clip` of `rig` at clip-local time `time` (seconds; clamped to the keys per K2)
// into out[0 .. joint_count). Channels the clip does not animate hold their default (bind) value.
void sample_clip(const BakedRig& rig, std::uint32_t clip, float time, std::span<baked::PoseTransform> out);

// Float curves of the clip at `time` into out[0 .. float_curve_count).
void sample_float_curves(const BakedRig& rig, std::uint32_t clip, float time, std::span<float> out);

}  // namespace posecast::cpu
