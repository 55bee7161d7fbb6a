#version 450
// Pass "pose" for rigs of one override layer without mask or frozen pose whose clips have one time
// group each (dense64, the Fox, most crowds): the local poses only, in a module of its own without
// shared memory or barriers. The operations of sample_blend_joint (pose_sample_blend.glsl) for such
// rigs, in the same order, so the same bits: each contributor's segment from the segments pass,
// a joint's three channel records from one joint_channels word, last tick's pose read only where a
// property passes through (L6). The read units' model and skinning matrices follow over their
// list, from pose_fused.comp built on these local poses (kFromLocalPoses) or, on CPU devices, the
// hierarchy and skinning passes (GpuPoseEvaluator::record). Against pose_fused.comp
// on an H200, 1M dense64 units' `pose` took 0.80x the time, 0.71x with the slerp code compiled out
// (kChannelModes, now kPropertyModes); the same packing inside pose_fused.comp gained nothing
// (docs/performance.md, 2026-12-24). Transcribed from the CUDA probe's pose_lean
// (bench/probes/cuda-pose).
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

// Whole units per workgroup: GpuPoseEvaluator::fused_local_size, as for pose_fused.comp (the Fox's
// 24 joints: 96 invocations, 4 units, no lane idle in 32-wide subgroups; dense64: 64).
layout(local_size_x = 64, local_size_x_id = 1) in;
layout(constant_id = 4) const uint kJointCount = 0u;
// The modes of each property's channel records over the rig's clips, 2 bits a property (bits 0-1
// translation, 2-3 rotation, 4-5 scale; bit 0 Hermite, bit 1 slerp, 0: constant only), so that
// each lean_eval holds only the paths its property can take: the Fox's translations Hermite, its
// rotations slerp, its scales constant (GpuPoseEvaluator::one_layer_property_modes).
layout(constant_id = 5) const uint kPropertyModes = 0x3Fu;
const uint kTranslationModes = kPropertyModes & 3u;
const uint kRotationModes = (kPropertyModes >> 2u) & 3u;
const uint kScaleModes = (kPropertyModes >> 4u) & 3u;

#include "pose_math.glsl"
#include "pose_accumulate.glsl"

// eval_segment's operations (pose_sample_blend.glsl) for a joint_channels word and its
// contributor's segment (k, k1, bits of s, coeff_stride): constant, Hermite (K4; then K7 for a
// rotation) or slerp.
// `modes`: the property's modes (kPropertyModes), a constant after specialization.
vec4 lean_eval(uint word, uvec4 seg, bool rotation, uint modes) {
  uint i = word & JOINT_CHANNEL_COEFF_MASK;
  uint mode = word >> JOINT_CHANNEL_MODE_SHIFT;
  if (modes == 0u || mode == CHANNEL_MODE_CONSTANT) return coeffs4[i];
  precise vec4 y;
  if (modes == 1u || (modes != 2u && mode == CHANNEL_MODE_HERMITE)) {
    uint stride = seg.w;
    uint base = i + 4u * stride * seg.x;
    vec4 a = coeffs4[base], b = coeffs4[base + stride], m0 = coeffs4[base + 2u * stride],
         v0 = coeffs4[base + 3u * stride];
    float s = uintBitsToFloat(seg.z);
    for (uint c = 0u; c < 4u; ++c) y[c] = hermite(a[c], b[c], m0[c], v0[c], s);
    if (rotation) y = quat_normalize(y);  // K7
  } else {
    // Not normalized: keys baked normalized stay unit (cpu::eval_channel).
    y = quat_slerp(coeffs4[i + seg.x], coeffs4[i + seg.y], uintBitsToFloat(seg.z));
  }
  return y;
}

void main() {
  uint t = gl_LocalInvocationID.x;
  uint jc = kJointCount != 0u ? kJointCount : pc.joint_count;
  uint units_per_group = gl_WorkGroupSize.x / jc;
  // Where one unit fills the workgroup exactly (both sizes compiled in) every invocation's unit
  // is its first, uniformly; otherwise lanes past the last whole unit get lu = units_per_group
  // and idle (a workgroup size of one unit and some lanes, POSECAST_GPU_POSE_LOCAL_SIZE).
  uint lu = kJointCount != 0u && gl_WorkGroupSize.x == kJointCount ? 0u : t / jc;
  uint j = t - lu * jc;
  uint units = pass_unit_count();
  uint group_count = (units + units_per_group - 1u) / units_per_group;
  uint dispatched = gl_NumWorkGroups.x * gl_NumWorkGroups.y;
  for (uint group = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x; group < group_count;
       group += dispatched) {
    uint first_unit = group * units_per_group;
    if (lu >= units_per_group || first_unit + lu >= units) continue;
    uint unit = pass_unit(first_unit + lu);
    uint idx = unit * jc + j;
    uint n = min(request_at(unit, 0u).contributor_count, layers[0].max_contributors);
    vec3 out_t = vec3(0.0), out_s = vec3(1.0);
    vec4 out_r = vec4(0.0, 0.0, 0.0, 1.0);
    bool lp_read = false;
    if (n == 0u) {
      read_pass_through(lp_read, idx, out_t, out_r, out_s);
    } else {
      vec3 at = vec3(0.0), as = vec3(0.0);
      vec4 ar = vec4(0.0);
      bool wr_t = false, wr_r = false, wr_s = false, first = true;
      precise float wsum = 0.0;
      for (uint c = 0u; c < n; ++c) {
        Contributor con = contributor_at(unit, c);
        uvec4 seg = segments[unit * pc.contributors_per_unit + c];
        uvec4 words = joint_channels[con.clip * jc + j];
        bool wd = (con.flags & CONTRIB_WRITE_DEFAULTS) != 0u;
        float w = con.weight;
        if ((words.x & JOINT_CHANNEL_ANIMATED) != 0u || wd) {
          vec4 v = lean_eval(words.x, seg, false, kTranslationModes);
          wr_t = true;
          at = add_linear(at, v.xyz, w, first);
        } else {
          read_pass_through(lp_read, idx, out_t, out_r, out_s);
          at = add_linear(at, out_t, w, first);
        }
        if ((words.y & JOINT_CHANNEL_ANIMATED) != 0u || wd) {
          vec4 v = lean_eval(words.y, seg, true, kRotationModes);
          wr_r = true;
          ar = add_rotation(ar, v, w, first);
        } else {
          read_pass_through(lp_read, idx, out_t, out_r, out_s);
          ar = add_rotation(ar, out_r, w, first);
        }
        if ((words.z & JOINT_CHANNEL_ANIMATED) != 0u || wd) {
          vec4 v = lean_eval(words.z, seg, false, kScaleModes);
          wr_s = true;
          as = add_linear(as, v.xyz, w, first);
        } else {
          read_pass_through(lp_read, idx, out_t, out_r, out_s);
          as = add_linear(as, out_s, w, first);
        }
        wsum = wsum + w;
        first = false;
      }
      if (wsum < 1.0) {
        BakedJoint bj = joints[j];
        precise float missing = 1.0 - wsum;
        at = add_linear(at, vec3(bj.bind_t[0], bj.bind_t[1], bj.bind_t[2]), missing, false);
        ar = add_rotation(ar, vec4(bj.bind_r[0], bj.bind_r[1], bj.bind_r[2], bj.bind_r[3]), missing, false);
        as = add_linear(as, vec3(bj.bind_s[0], bj.bind_s[1], bj.bind_s[2]), missing, false);
      }
      ar = quat_normalize(ar);
      if (wr_t) out_t = at;
      if (wr_r) out_r = ar;
      if (wr_s) out_s = as;
    }
    uint b = idx * 5u;
    local_pairs[b] = uvec2(floatBitsToUint(out_t.x), floatBitsToUint(out_t.y));
    local_pairs[b + 1u] = uvec2(floatBitsToUint(out_t.z), floatBitsToUint(out_r.x));
    local_pairs[b + 2u] = uvec2(floatBitsToUint(out_r.y), floatBitsToUint(out_r.z));
    local_pairs[b + 3u] = uvec2(floatBitsToUint(out_r.w), floatBitsToUint(out_s.x));
    local_pairs[b + 4u] = uvec2(floatBitsToUint(out_s.y), floatBitsToUint(out_s.z));
  }
}
