#include "core/runtime/cpu/sampling.h"

#include "core/runtime/math/pose_math.h"

namespace posecast::cpu {

using namespace baked;

SegmentRef locate_segment(const BakedRig& rig, const BakedTimeGroup& g, float time) {
  const float* times = rig.key_times.data() + g.first_time;
  std::uint32_t k = rig.buckets[g.first_bucket + pmath::bucket_index(time, g.t0, g.bucket_scale, g.bucket_count)];
  while (k + 1 < g.key_count && times[k + 1] <= time) ++k;
  return {k, pmath::segment_param(time, times[k], rig.key_inv_dt[g.first_time + k]), g.coeff_stride};
}

void locate_clip_segments(const BakedRig& rig, const BakedClip& clip, float time, std::span<SegmentRef> out) {
  for (std::uint32_t i = 0; i < clip.time_group_count; ++i)
    out[i] = locate_segment(rig, rig.time_groups[clip.first_time_group + i], time);
}

namespace {

void eval_at(const BakedRig& rig, const BakedChannel& ch, SegmentRef seg, float out[4]) {
  const float* c = rig.coeffs.data() + ch.first_coeff;
  if (ch.mode == CHANNEL_MODE_HERMITE) {
    const float* k = c + seg.hermite_offset();
    const std::uint32_t p = seg.hermite_plane();
    for (int i = 0; i < 4; ++i) out[i] = pmath::hermite(k[i], k[p + i], k[2 * p + i], k[3 * p + i], seg.s);
  } else if (ch.mode == CHANNEL_MODE_SLERP) {
    const std::uint32_t n = rig.time_groups[ch.time_group].key_count;
    const std::uint32_t k1 = seg.key + 1 < n ? seg.key + 1 : seg.key;
    pmath::quat_slerp(c + 4u * seg.key, c + 4u * k1, seg.s, out);
    return;  // of keys baked normalized, unit within 3e-7: not normalized again (docs/pipeline.md)
  } else {
    for (int i = 0; i < 4; ++i) out[i] = c[i];
    return;  // constants are baked normalized
  }
  if (ch.flags & CHANNEL_FLAG_ROTATION) pmath::quat_normalize(out);  // K7: component-wise Hermite
}

void eval_channel_direct(const BakedRig& rig, const BakedChannel& ch, float time, float out[4]) {
  SegmentRef seg{0, 0.0f, 1};
  if (ch.mode != CHANNEL_MODE_CONSTANT) seg = locate_segment(rig, rig.time_groups[ch.time_group], time);
  eval_at(rig, ch, seg, out);
}

}  // namespace

void eval_channel(const BakedRig& rig, const BakedChannel& ch, const BakedClip& clip, const SegmentRef* clip_segments,
                  float out[4]) {
  SegmentRef seg{0, 0.0f, 1};
  if (ch.mode != CHANNEL_MODE_CONSTANT) seg = clip_segments[ch.time_group - clip.first_time_group];
  eval_at(rig, ch, seg, out);
}

void sample_clip(const BakedRig& rig, std::uint32_t clip, float time, std::span<PoseTransform> out) {
  const BakedClip& c = rig.clips[clip];
  const std::uint32_t n = rig.joint_count();
  for (std::uint32_t j = 0; j < n; ++j) {
    const BakedChannel* ch = rig.channels.data() + c.first_channel + j * CHANNELS_PER_JOINT;
    float v[4];
    eval_channel_direct(rig, ch[CHANNEL_SLOT_TRANSLATION], time, v);
    for (int i = 0; i < 3; ++i) out[j].t[i] = v[i];
    eval_channel_direct(rig, ch[CHANNEL_SLOT_ROTATION], time, v);
    for (int i = 0; i < 4; ++i) out[j].r[i] = v[i];
    eval_channel_direct(rig, ch[CHANNEL_SLOT_SCALE], time, v);
    for (int i = 0; i < 3; ++i) out[j].s[i] = v[i];
  }
}

void sample_float_curves(const BakedRig& rig, std::uint32_t clip, float time, std::span<float> out) {
  const BakedClip& c = rig.clips[clip];
  for (std::uint32_t i = 0; i < c.float_curve_count; ++i) {
    float v[4];
    eval_channel_direct(rig, rig.channels[c.first_float_curve + i], time, v);
    out[i] = v[0];
  }
}

}  // namespace posecast::cpu
