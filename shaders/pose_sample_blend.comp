#version 450
// Pass "sample_blend": one invocation per (unit, joint). Samples every contributor of the unit's
// layer 0 at that joint (K2 bucket lookup, K4 Hermite, glTF slerp without acos/sin, K7
// normalize) and blends them (Q2 translations/scales, Q3 hemisphere-corrected rotation sum,
// default fill when sum w < 1). Layers, masks and additive blending are not on the GPU yet.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

#include "pose_math.glsl"

// K2: last key with time <= t through the uniform bucket index (cost independent of key count);
// as cpu::locate_segment.
uint find_key(BakedTimeGroup g, float t) {
  uint k = buckets[g.first_bucket + bucket_index(t, g.t0, g.bucket_scale, g.bucket_count)];
  while (k + 1u < g.key_count && key_times[g.first_time + k + 1u] <= t) ++k;
  return k;
}

vec4 load4(uint i) { return vec4(coeffs[i], coeffs[i + 1u], coeffs[i + 2u], coeffs[i + 3u]); }

// One channel at clip time t (4 components), as cpu::eval_channel.
vec4 eval_channel(uint ci, float t) {
  BakedChannel ch = channels[ci];
  if (ch.mode == CHANNEL_MODE_CONSTANT) return load4(ch.first_coeff);  // constants are baked normalized
  BakedTimeGroup g = time_groups[ch.time_group];
  uint k = find_key(g, t);
  float s = segment_param(t, key_times[g.first_time + k], key_inv_dt[g.first_time + k]);
  precise vec4 y;
  if (ch.mode == CHANNEL_MODE_HERMITE) {
    uint base = ch.first_coeff + 16u * k;
    for (uint i = 0u; i < 4u; ++i) {
      y[i] = hermite(coeffs[base + i], coeffs[base + 4u + i], coeffs[base + 8u + i], coeffs[base + 12u + i], s);
    }
  } else {
    uint k1 = k + 1u < g.key_count ? k + 1u : k;
    y = quat_slerp(load4(ch.first_coeff + 4u * k), load4(ch.first_coeff + 4u * k1), s);
  }
  if ((ch.flags & CHANNEL_FLAG_ROTATION) != 0u) y = quat_normalize(y);  // K7
  return y;
}

void main() {
  uint idx = invocation_index();
  if (idx >= pc.unit_count * pc.joint_count) return;
  uint unit = idx / pc.joint_count;
  uint joint = idx - unit * pc.joint_count;
  BakedJoint bj = joints[joint];

  uint count = pose_requests[unit * pc.layer_count].contributor_count;
  uint first = unit * pc.contributors_per_unit;
  precise vec3 acc_t = vec3(0.0);
  precise vec3 acc_s = vec3(0.0);
  precise vec4 acc_r = vec4(0.0);
  precise float sum_w = 0.0;
  for (uint c = 0u; c < count; ++c) {
    Contributor con = contributors[first + c];
    uint ch = clips[con.clip].first_channel + joint * CHANNELS_PER_JOINT;
    vec4 t = eval_channel(ch + CHANNEL_SLOT_TRANSLATION, con.time);
    vec4 r = eval_channel(ch + CHANNEL_SLOT_ROTATION, con.time);
    vec4 s = eval_channel(ch + CHANNEL_SLOT_SCALE, con.time);
    float w = con.weight;
    acc_t = acc_t + t.xyz * w;
    acc_s = acc_s + s.xyz * w;
    acc_r = acc_r + (quat_dot(acc_r, r) < 0.0 ? -r : r) * w;  // Q3
    sum_w = sum_w + w;
  }
  if (sum_w < 1.0) {  // Q2/Q3: the missing weight goes to the default (bind) pose
    precise float m = 1.0 - sum_w;
    vec4 r = vec4(bj.bind_r[0], bj.bind_r[1], bj.bind_r[2], bj.bind_r[3]);
    acc_t = acc_t + vec3(bj.bind_t[0], bj.bind_t[1], bj.bind_t[2]) * m;
    acc_s = acc_s + vec3(bj.bind_s[0], bj.bind_s[1], bj.bind_s[2]) * m;
    acc_r = acc_r + (quat_dot(acc_r, r) < 0.0 ? -r : r) * m;
  }
  vec4 q = quat_normalize(acc_r);

  PoseTransform p;
  p.t[0] = acc_t.x; p.t[1] = acc_t.y; p.t[2] = acc_t.z;
  p.r[0] = q.x; p.r[1] = q.y; p.r[2] = q.z; p.r[3] = q.w;
  p.s[0] = acc_s.x; p.s[1] = acc_s.y; p.s[2] = acc_s.z;
  local_poses[idx] = p;
}
