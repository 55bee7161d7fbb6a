#version 450
// Pass "sample_blend": one invocation per (unit, joint). Samples every contributor of the unit's
// layer 0 at that joint (K2 bucket lookup, K4 Hermite / glTF slerp, K7 normalize) and blends them
// (Q2 translations/scales, Q3 hemisphere-corrected rotation sum, default fill when sum w < 1).
// Layers, masks and additive blending are not on the GPU yet (override-only, no mask).
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

// K2: last key with time <= t through the uniform bucket index (cost independent of key count).
uint find_key(BakedTimeGroup g, float t) {
  precise float f = (t - g.t0) * g.bucket_scale;
  f = min(max(f, 0.0), float(g.bucket_count - 1u));  // clamp in float: uint() of a negative is undefined
  uint k = buckets[g.first_bucket + uint(f)];
  while (k + 1u < g.key_count && key_times[g.first_time + k + 1u] <= t) ++k;
  return k;
}

vec4 load4(uint i) { return vec4(coeffs[i], coeffs[i + 1u], coeffs[i + 2u], coeffs[i + 3u]); }

// Spherical interpolation along the shorter arc (glTF LINEAR rotations).
// TODO(D2): acos/sin must come from the shared polynomial implementation of the CPU side.
vec4 slerp(vec4 a, vec4 b, float s) {
  precise float d = dot(a, b);
  if (d < 0.0) { b = -b; d = -d; }
  if (d > 0.9995) {
    precise vec4 l = a + (b - a) * s;
    return l;
  }
  precise float theta = acos(d);
  precise float inv_sin = 1.0 / sin(theta);
  precise float wa = sin((1.0 - s) * theta) * inv_sin;
  precise float wb = sin(s * theta) * inv_sin;
  precise vec4 q = a * wa + b * wb;
  return q;
}

vec4 eval_channel(uint ci, float t) {
  BakedChannel ch = channels[ci];
  precise vec4 y;
  if (ch.mode == CHANNEL_MODE_CONSTANT) {
    y = load4(ch.first_coeff);
  } else {
    BakedTimeGroup g = time_groups[ch.time_group];
    uint k = find_key(g, t);
    precise float s = max((t - key_times[g.first_time + k]) * key_inv_dt[g.first_time + k], 0.0);
    if (ch.mode == CHANNEL_MODE_HERMITE) {
      uint base = ch.first_coeff + 16u * k;
      vec4 a = load4(base), b = load4(base + 4u), m0 = load4(base + 8u), v0 = load4(base + 12u);
      y = ((a * s + b) * s + m0) * s + v0;  // K4
    } else {
      uint k1 = min(k + 1u, g.key_count - 1u);
      y = slerp(load4(ch.first_coeff + 4u * k), load4(ch.first_coeff + 4u * k1), s);
    }
  }
  if ((ch.flags & CHANNEL_FLAG_ROTATION) != 0u) {  // K7
    precise float len = sqrt(dot(y, y));
    y = len > 1e-12 ? y / len : vec4(0.0, 0.0, 0.0, 1.0);
  }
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
    acc_r = acc_r + (dot(acc_r, r) < 0.0 ? -r : r) * w;  // Q3
    sum_w = sum_w + w;
  }
  if (sum_w < 1.0) {  // Q2/Q3: the missing weight goes to the default (bind) pose
    precise float m = 1.0 - sum_w;
    vec4 r = vec4(bj.bind_r[0], bj.bind_r[1], bj.bind_r[2], bj.bind_r[3]);
    acc_t = acc_t + vec3(bj.bind_t[0], bj.bind_t[1], bj.bind_t[2]) * m;
    acc_s = acc_s + vec3(bj.bind_s[0], bj.bind_s[1], bj.bind_s[2]) * m;
    acc_r = acc_r + (dot(acc_r, r) < 0.0 ? -r : r) * m;
  }
  precise float len = sqrt(dot(acc_r, acc_r));
  precise vec4 q = len > 1e-12 ? acc_r / len : vec4(0.0, 0.0, 0.0, 1.0);

  PoseTransform p;
  p.t[0] = acc_t.x; p.t[1] = acc_t.y; p.t[2] = acc_t.z;
  p.r[0] = q.x; p.r[1] = q.y; p.r[2] = q.z; p.r[3] = q.w;
  p.s[0] = acc_s.x; p.s[1] = acc_s.y; p.s[2] = acc_s.z;
  local_poses[idx] = p;
}
