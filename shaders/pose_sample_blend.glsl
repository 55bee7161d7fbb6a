// Sampling and blending of one joint of one unit: the per-joint transcription of
// cpu::evaluate_poses (server/core/runtime/cpu/pose_stage.cpp) up to the local pose: for each
// layer, sample its contributors at this joint (K2 bucket lookup, K4 Hermite, slerp without
// acos/sin, K7 normalize), accumulate them (Q1-Q3, L6 pass-through of unwritten properties, I6
// frozen pose, L5 additive deltas), fill and normalize, then composite onto the unit's pose
// (L4 override / L5 additive, L7 mask). Float curves: pose_float_curves.comp.
// Included by pose_sample_blend.comp and pose_fused.comp after pose_common.glsl.
#include "pose_math.glsl"
#include "pose_accumulate.glsl"

// Specialized by GpuPoseEvaluator for the fused and sample_blend pipelines (the same bits in every
// form). kChannelModes: the modes of the rig's animated channels (bit 0 Hermite, bit 1 slerp), so
// that a rig with one mode compiles without the other's path (dense64: Hermite only).
// kChannelLoop: a contributor's translation, rotation and scale go through one channel evaluation
// in a loop the compiler keeps instead of unrolled into three copies. On lavapipe the two made
// sample_blend 0.49x as long for dense64 and 0.69x for the Fox; on an H200 the loop made the pose
// pass 1.08-1.17x as long and the modes changed nothing beyond the runs' spread, so GPUs keep the
// general, unrolled form (docs/performance.md, 2026-12-24).
layout(constant_id = 5) const uint kChannelModes = 3u;
layout(constant_id = 6) const bool kChannelLoop = false;

// K2: last key with time <= t through the uniform bucket index (cost independent of key count);
// as cpu::locate_segment.
uint find_key(BakedTimeGroup g, float t) {
  uint k = buckets[g.first_bucket + bucket_index(t, g.t0, g.bucket_scale, g.bucket_count)];
  while (k + 1u < g.key_count && key_times[g.first_time + k + 1u] <= t) ++k;
  return k;
}

vec4 load4(uint i) { return coeffs4[i >> 2u]; }  // i: a multiple of 4

// The segment of time group tg at time t (K2): key k, the key after it k1 (k at the last key)
// and the parameter s in [0, 1], as cpu::locate_segment; stride: the group's coeff_stride.
struct Segment {
  uint k;
  uint k1;
  float s;
  uint stride;
};
Segment locate_segment(uint tg, float t) {
  BakedTimeGroup g = time_groups[tg];
  Segment seg;
  seg.k = find_key(g, t);
  seg.k1 = seg.k + 1u < g.key_count ? seg.k + 1u : seg.k;
  seg.s = segment_param(t, key_times[g.first_time + seg.k], key_inv_dt[g.first_time + seg.k]);
  seg.stride = g.coeff_stride;
  return seg;
}

// One animated channel on its segment (4 components), as cpu::eval_channel.
vec4 eval_segment(BakedChannel ch, Segment seg) {
  precise vec4 y;
  bool hermite_keys = kChannelModes == 1u || (kChannelModes != 2u && ch.mode == CHANNEL_MODE_HERMITE);
  if (hermite_keys) {
    // Planes a, b, m0, v0 of key k, seg.stride vec4s apart (baked_layout.h, CHANNEL_MODE_HERMITE).
    uint base = (ch.first_coeff >> 2u) + 4u * seg.stride * seg.k;
    vec4 a = coeffs4[base], b = coeffs4[base + seg.stride], m0 = coeffs4[base + 2u * seg.stride],
         v0 = coeffs4[base + 3u * seg.stride];
    for (uint i = 0u; i < 4u; ++i) y[i] = hermite(a[i], b[i], m0[i], v0[i], seg.s);
  } else {
    y = quat_slerp(load4(ch.first_coeff + 4u * seg.k), load4(ch.first_coeff + 4u * seg.k1), seg.s);
  }
  // K7 for Hermite rotations; slerp keys are baked normalized and stay unit (cpu::eval_channel).
  if (hermite_keys && (ch.flags & CHANNEL_FLAG_ROTATION) != 0u) y = quat_normalize(y);
  return y;
}

// One channel at clip time t (4 components), as cpu::eval_channel.
vec4 eval_channel(uint ci, float t) {
  BakedChannel ch = channels[ci];
  if (ch.mode == CHANNEL_MODE_CONSTANT) return load4(ch.first_coeff);  // constants are baked normalized
  return eval_segment(ch, locate_segment(ch.time_group, t));
}

// What the joint loop needs of one contributor (slot: unit * contributors_per_unit + slot index,
// the contributor's index in `segments`).
struct ContribView {
  uint first_channel;
  uint reference_pose;
  float time;
  float weight;
  uint flags;
  uint slot;
  uint first_time_group;
};

ContribView view_contributor(uint unit, uint c) {
  ContribView v;
  uint slot = unit * pc.contributors_per_unit + c;
  Contributor con = contributor_at(unit, c);
  BakedClip clip = clips[con.clip];
  v.first_channel = clip.first_channel;
  v.reference_pose = clip.reference_pose;
  v.time = con.time;
  v.weight = con.weight;
  v.flags = con.flags;
  v.slot = slot;
  v.first_time_group = clip.first_time_group;
  return v;
}

// With pc.segment_groups set, the segment comes from pose_segments.comp (located once per unit,
// contributor and time group instead of once per joint and channel: the same function on the
// same inputs, so the same bits).
// seg0: the contributor's segment where every clip has one time group (kOneSegmentGroup and
// pc.segment_groups == 1: every animated channel of the clip is in its first), loaded once per
// contributor instead of once per channel, before the channel records that it no longer waits on.
vec4 eval_contributor_channel(uint ci, ContribView v, Segment seg0) {
  BakedChannel ch = channels[ci];
  if (ch.mode == CHANNEL_MODE_CONSTANT) return load4(ch.first_coeff);
  if (kOneSegmentGroup && pc.segment_groups == 1u) return eval_segment(ch, seg0);
  if (pc.segment_groups != 0u) {
    uvec4 w = segments[v.slot * pc.segment_groups + (ch.time_group - v.first_time_group)];
    Segment seg;
    seg.k = w.x;
    seg.k1 = w.y;
    seg.s = uintBitsToFloat(w.z);
    seg.stride = w.w;
    return eval_segment(ch, seg);
  }
  return eval_segment(ch, locate_segment(ch.time_group, v.time));
}

struct Acc {
  vec3 t;
  vec4 r;
  vec3 s;
};

// Whether layer 0 overwrites every property of joint j outright: an override layer without mask
// (weight 1, L2) whose contributors all write translation, rotation and scale (animated or write
// defaults). Then nothing below reads last tick's pose (L6 pass-through never happens) and the
// load, half of the pass's device-memory traffic per joint, is skipped; the result is the same.
bool layer0_overwrites_joint(uint unit, uint j) {
  BakedLayer layer = layers[0];
  if (layer.blending == LAYER_ADDITIVE || (!kOneOverrideLayer && layer.mask != PC_NONE)) return false;
  uint n = min(request_at(unit, 0u).contributor_count, layer.max_contributors);
  if (n == 0u) return false;
  for (uint c = 0u; c < n; ++c) {
    ContribView con = view_contributor(unit, c);
    if ((con.flags & CONTRIB_WRITE_DEFAULTS) != 0u) continue;
    uint ch = con.first_channel + j * CHANNELS_PER_JOINT;
    if ((channels[ch].flags & channels[ch + 1u].flags & channels[ch + 2u].flags & CHANNEL_FLAG_ANIMATED) == 0u)
      return false;
  }
  return true;
}

// Property k (0 translation, 1 rotation, 2 scale) of one contributor into the layer's
// accumulator `a`: its channel's value where animated or written by default (the contributor's
// reference pose subtracted on an additive layer, L5), else the unit's pose so far (L6
// pass-through).
void add_contributor_property(uint k, uint ch, ContribView con, Segment seg0, bool write_defaults, bool additive,
                              PoseTransform ref, float w, bool first, uint idx, inout Acc a, inout bool wr_t,
                              inout bool wr_r, inout bool wr_s, inout bool lp_read, inout vec3 out_t,
                              inout vec4 out_r, inout vec3 out_s) {
  if ((channels[ch + k].flags & CHANNEL_FLAG_ANIMATED) != 0u || write_defaults) {
    vec4 v = eval_contributor_channel(ch + k, con, seg0);
    if (k == 0u) {
      wr_t = true;
      if (additive) {
        precise vec3 d = v.xyz - v3(ref.t);
        a.t = add_linear(a.t, d, w, first);
      } else {
        a.t = add_linear(a.t, v.xyz, w, first);
      }
    } else if (k == 1u) {
      wr_r = true;
      if (additive) {
        a.r = add_rotation(a.r, quat_mul(quat_conjugate(v4(ref.r)), v), w, first);
      } else {
        a.r = add_rotation(a.r, v, w, first);
      }
    } else {
      wr_s = true;
      if (additive) {
        precise vec3 d = v.xyz - v3(ref.s);
        a.s = add_linear(a.s, d, w, first);
      } else {
        a.s = add_linear(a.s, v.xyz, w, first);
      }
    }
    return;
  }
  if (kOneOverrideLayer) read_pass_through(lp_read, idx, out_t, out_r, out_s);
  if (k == 0u) {
    a.t = add_linear(a.t, additive ? vec3(0.0) : out_t, w, first);
  } else if (k == 1u) {
    a.r = add_rotation(a.r, additive ? vec4(0.0, 0.0, 0.0, 1.0) : out_r, w, first);
  } else {
    a.s = add_linear(a.s, additive ? vec3(0.0) : out_s, w, first);
  }
}

// The local pose of joint j of `unit` (idx = unit * joint_count + j) after every layer;
// writes frozen poses when a layer captures one. The caller stores the result (L6: the next
// tick reads it back as `local_poses[idx]`).
PoseTransform sample_blend_joint(uint unit, uint j, uint idx) {
  // The unit's pose so far: last tick's output, composited in place layer by layer (L6). With one
  // override layer it is read only where it is used: where a property passes through or no
  // contributor writes (read_pass_through), which spares the chain of loads that
  // layer0_overwrites_joint would make first (measured 0.92x on an H100, bench/probes/cuda-pose).
  PoseTransform lp;
  bool lp_read = true;
  if (kOneOverrideLayer) {
    lp_read = false;
    lp.t = float[3](0.0, 0.0, 0.0); lp.r = float[4](0.0, 0.0, 0.0, 1.0); lp.s = float[3](1.0, 1.0, 1.0);
  } else if (layer0_overwrites_joint(unit, j)) {
    lp.t = float[3](0.0, 0.0, 0.0); lp.r = float[4](0.0, 0.0, 0.0, 1.0); lp.s = float[3](1.0, 1.0, 1.0);
  } else {
    lp = local_poses[idx];
  }
  vec3 out_t = v3(lp.t);
  vec4 out_r = v4(lp.r);
  vec3 out_s = v3(lp.s);

  uint slot = 0u;  // the layer's first contributor slot within the unit
  uint layer_count = kOneOverrideLayer ? 1u : pc.layer_count;
  for (uint l = 0u; l < layer_count; ++l) {
    BakedLayer layer = layers[l];
    LayerPoseRequest req = request_at(unit, l);
    uint first_contrib = slot;
    slot += layer.max_contributors;
    uint n = min(req.contributor_count, layer.max_contributors);
    bool has_frozen = !kOneOverrideLayer && pc.has_frozen != 0u && (req.flags & (LAYER_POSE_USE_FROZEN | LAYER_POSE_CAPTURE_FROZEN)) != 0u;
    uint frozen_idx = (unit * pc.layer_count + l) * pc.joint_count + j;
    bool use_frozen = has_frozen && (req.flags & LAYER_POSE_USE_FROZEN) != 0u;
    bool capture = has_frozen && (req.flags & LAYER_POSE_CAPTURE_FROZEN) != 0u;
    bool additive = !kOneOverrideLayer && layer.blending == LAYER_ADDITIVE;
    bool wr_t = false, wr_r = false, wr_s = false;

    if (n == 0u && !use_frozen) {
      if (kOneOverrideLayer) read_pass_through(lp_read, idx, out_t, out_r, out_s);
      // Nothing written: the layer leaves every property untouched (L6); a capture stores the
      // pass-through pose.
      if (capture) {
        PoseTransform f;
        if (additive) {
          f.t = float[3](0.0, 0.0, 0.0); f.r = float[4](0.0, 0.0, 0.0, 1.0); f.s = float[3](0.0, 0.0, 0.0);
        } else {
          f.t = float[3](out_t.x, out_t.y, out_t.z); f.r = float[4](out_r.x, out_r.y, out_r.z, out_r.w);
          f.s = float[3](out_s.x, out_s.y, out_s.z);
        }
        frozen_poses[frozen_idx] = f;
      }
      continue;
    }

    Acc a;
    a.t = vec3(0.0); a.r = vec4(0.0); a.s = vec3(0.0);
    precise float wsum = 0.0;
    bool first = true;
    if (use_frozen) {  // I6: the frozen pose X writes every joint property
      PoseTransform f = frozen_poses[frozen_idx];
      a.t = add_linear(a.t, v3(f.t), req.frozen_weight, first);
      a.r = add_rotation(a.r, v4(f.r), req.frozen_weight, first);
      a.s = add_linear(a.s, v3(f.s), req.frozen_weight, first);
      wr_t = wr_r = wr_s = true;
      wsum = wsum + req.frozen_weight;
      first = false;
    }
    for (uint c = 0u; c < n; ++c) {
      ContribView con = view_contributor(unit, first_contrib + c);
      Segment seg0 = Segment(0u, 0u, 0.0, 0u);
      if (kOneSegmentGroup && pc.segment_groups == 1u) {
        uvec4 w = segments[con.slot];
        seg0.k = w.x;
        seg0.k1 = w.y;
        seg0.s = uintBitsToFloat(w.z);
        seg0.stride = w.w;
      }
      uint ch = con.first_channel + j * CHANNELS_PER_JOINT;
      bool write_defaults = (con.flags & CONTRIB_WRITE_DEFAULTS) != 0u;
      PoseTransform ref;
      if (additive) ref = reference_poses[con.reference_pose + j];
      float w = con.weight;
      // Translation, rotation, scale (k = 0, 1, 2): on CPU devices in a loop, on GPUs unrolled
      // (each property's code inlined with its k folded; docs/performance.md, "The sampling forms").
      if (kChannelLoop) {
        [[dont_unroll]] for (uint k = 0u; k < 3u; ++k)
          add_contributor_property(k, ch, con, seg0, write_defaults, additive, ref, w, first, idx, a, wr_t, wr_r,
                                   wr_s, lp_read, out_t, out_r, out_s);
      } else {
        [[unroll]] for (uint k = 0u; k < 3u; ++k)
          add_contributor_property(k, ch, con, seg0, write_defaults, additive, ref, w, first, idx, a, wr_t, wr_r,
                                   wr_s, lp_read, out_t, out_r, out_s);
      }
      wsum = wsum + w;
      first = false;
    }

    // Q2/Q3 default fill with the missing weight, then normalize (K7 rule for |acc| ~ 0).
    if (wsum < 1.0) {
      // Loaded here, not up front: blends whose weights sum to 1 never read it, and a value held
      // across the layer loop may cost registers (the change measured within noise on an H100).
      BakedJoint bj = joints[j];
      precise float missing = 1.0 - wsum;
      a.t = add_linear(a.t, additive ? vec3(0.0) : v3(bj.bind_t), missing, false);
      a.r = add_rotation(a.r, additive ? vec4(0.0, 0.0, 0.0, 1.0) : v4(bj.bind_r), missing, false);
      a.s = add_linear(a.s, additive ? vec3(0.0) : v3(bj.bind_s), missing, false);
    }
    a.r = quat_normalize(a.r);
    if (capture) {
      PoseTransform f;
      f.t = float[3](a.t.x, a.t.y, a.t.z); f.r = float[4](a.r.x, a.r.y, a.r.z, a.r.w);
      f.s = float[3](a.s.x, a.s.y, a.s.z);
      frozen_poses[frozen_idx] = f;
    }

    // L4 / L5 compositing onto the unit's pose, written properties only; L7 mask per joint.
    float w_layer = l == 0u ? 1.0 : req.layer_weight;  // L2
    if (!(w_layer > 0.0)) continue;
    precise float aw = kOneOverrideLayer || layer.mask == PC_NONE ? w_layer : w_layer * mask_weights[layer.mask + j];
    if (additive) {
      if (wr_t) out_t = out_t + aw * a.t;
      if (wr_r) out_r = quat_normalize(quat_mul(out_r, quat_pow_nlerp(a.r, aw)));
      if (wr_s) out_s = out_s + aw * a.s;
    } else if (aw >= 1.0) {  // full override: the layer value exactly
      if (wr_t) out_t = a.t;
      if (wr_r) out_r = a.r;
      if (wr_s) out_s = a.s;
    } else {
      if (wr_t) out_t = vec3(pc_lerp(out_t.x, a.t.x, aw), pc_lerp(out_t.y, a.t.y, aw), pc_lerp(out_t.z, a.t.z, aw));
      if (wr_r) out_r = quat_nlerp(out_r, a.r, aw);
      if (wr_s) out_s = vec3(pc_lerp(out_s.x, a.s.x, aw), pc_lerp(out_s.y, a.s.y, aw), pc_lerp(out_s.z, a.s.z, aw));
    }
  }

  PoseTransform p;
  p.t = float[3](out_t.x, out_t.y, out_t.z);
  p.r = float[4](out_r.x, out_r.y, out_r.z, out_r.w);
  p.s = float[3](out_s.x, out_s.y, out_s.z);
  return p;
}
