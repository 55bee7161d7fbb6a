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

// The segment of a time group at one time (K2): key index and normalized parameter in [0,1].
struct SegmentRef {
  std::uint32_t key;  // last key with time <= t (0 before the first key)
  float s;            // (t - t_key) * inv_dt[key], clamped to [0,1]; 0 on the last key / jumps
  std::uint32_t coeff_stride = 1;  // the group's BakedTimeGroup::coeff_stride

  // Offset of key `key`'s first Hermite plane from a channel's first_coeff; the planes follow
  // hermite_plane() floats apart (baked_layout.h, CHANNEL_MODE_HERMITE).
  std::uint32_t hermite_offset() const { return 16u * coeff_stride * key; }
  std::uint32_t hermite_plane() const { return 4u * coeff_stride; }
};

// K2 lookup through the group's uniform buckets; cost independent of the key count.
SegmentRef locate_segment(const BakedRig& rig, const baked::BakedTimeGroup& g, float time);

// One lookup per time group of the clip: out[i] for group clip.first_time_group + i
// (out.size() >= clip.time_group_count).
void locate_clip_segments(const BakedRig& rig, const baked::BakedClip& clip, float time, std::span<SegmentRef> out);

// Evaluates one channel (4 components; rotation channels normalized, K7) given its clip's
// segments from locate_clip_segments. Bit-identical to sample_clip.
void eval_channel(const BakedRig& rig, const baked::BakedChannel& ch, const baked::BakedClip& clip,
                  const SegmentRef* clip_segments, float out[4]);

}  // namespace posecast::cpu
