// Shared declarations of the pose passes: the baked rig buffers (baked_layout.h, unchanged from
// the CPU's BakedRig vectors), the per-tick buffers, and the math both sides do in the same order.
// Every pass binds the same set 0 (bindings listed below); see docs/vulkan-backend.md.
#extension GL_EXT_control_flow_attributes : require  // [[unroll]], [[dont_unroll]]
#include "core/bake/baked_layout.h"

layout(std430, set = 0, binding = 0) readonly buffer JointsBuf { BakedJoint joints[]; };
layout(std430, set = 0, binding = 1) readonly buffer InverseBindBuf { Mat3x4 inverse_bind[]; };
layout(std430, set = 0, binding = 2) readonly buffer ClipsBuf { BakedClip clips[]; };
layout(std430, set = 0, binding = 3) readonly buffer ChannelsBuf { BakedChannel channels[]; };
layout(std430, set = 0, binding = 4) readonly buffer TimeGroupsBuf { BakedTimeGroup time_groups[]; };
layout(std430, set = 0, binding = 5) readonly buffer KeyTimesBuf { float key_times[]; };
layout(std430, set = 0, binding = 6) readonly buffer KeyInvDtBuf { float key_inv_dt[]; };
layout(std430, set = 0, binding = 7) readonly buffer BucketsBuf { uint buckets[]; };
layout(std430, set = 0, binding = 8) readonly buffer CoeffsBuf { float coeffs[]; };
// The same buffer read 4 floats at a time: every channel's first_coeff is a multiple of 4
// (checked by GpuPoseEvaluator), so one 16-byte load replaces four.
layout(std430, set = 0, binding = 8) readonly buffer Coeffs4Buf { vec4 coeffs4[]; };
// Record planes (docs/vulkan-backend.md): contributor slot c of unit u at c * unit_stride + u,
// the pose request of layer l at l * unit_stride + u. Use contributor_at / request_at.
layout(std430, set = 0, binding = 9) readonly buffer ContributorsBuf { Contributor contributors[]; };
layout(std430, set = 0, binding = 10) readonly buffer RequestsBuf { LayerPoseRequest pose_requests[]; };
layout(std430, set = 0, binding = 11) buffer LocalBuf { PoseTransform local_poses[]; };
// The same buffer 8 bytes at a time: a PoseTransform is 40 bytes (5 pairs), so pose_fused.comp
// stores it with 5 64-bit stores instead of 10 32-bit ones.
layout(std430, set = 0, binding = 11) buffer LocalPairsBuf { uvec2 local_pairs[]; };
layout(std430, set = 0, binding = 12) buffer ModelBuf { Mat3x4 model_poses[]; };
layout(std430, set = 0, binding = 13) buffer SkinBuf { Mat3x4 skinning[]; };
layout(std430, set = 0, binding = 14) readonly buffer LayersBuf { BakedLayer layers[]; };
layout(std430, set = 0, binding = 15) readonly buffer MaskBuf { float mask_weights[]; };
layout(std430, set = 0, binding = 16) readonly buffer RefPoseBuf { PoseTransform reference_poses[]; };
layout(std430, set = 0, binding = 17) buffer FrozenBuf { PoseTransform frozen_poses[]; };  // (unit*layers+layer)*joints+joint
// Per unit: nonzero = the fused pass writes its model and skinning matrices (the host reads them).
// After the unit_stride flags, the same units as a list, ascending (pass_unit).
layout(std430, set = 0, binding = 18) readonly buffer MatrixUnitsBuf { uint matrix_units[]; };
layout(std430, set = 0, binding = 19) buffer FloatCurvesBuf { float float_curves[]; };  // unit*float_curve_count+slot
// K2 segments located once per (unit, contributor slot, time group) by pose_segments.comp:
// (k, k1, bits of s, coeff_stride) at (unit * contributors_per_unit + slot) * segment_groups + group.
#ifdef POSE_SEGMENTS_WRITER
layout(std430, set = 0, binding = 20) buffer SegmentsBuf { uvec4 segments[]; };
#else
layout(std430, set = 0, binding = 20) readonly buffer SegmentsBuf { uvec4 segments[]; };
#endif
// Each (clip, joint)'s three channel records packed in one word (baked_layout.h, JOINT_CHANNEL_*),
// derived from `channels` at upload: read by pose_one_layer.comp.
layout(std430, set = 0, binding = 21) readonly buffer JointChannelsBuf { uvec4 joint_channels[]; };

layout(push_constant) uniform Push {
  uint unit_count;
  uint joint_count;
  uint contributors_per_unit;  // stride of a unit's contributor slots
  uint layer_count;            // stride of a unit's pose requests
  uint row_invocations;        // invocations per dispatch row (2D dispatch, see invocation_index)
  uint has_frozen;             // frozen_poses holds unit_count * layer_count * joint_count poses (I6)
  uint float_curve_count;      // float curve slots per unit (float_curves stride)
  uint segment_groups;         // time groups per contributor slot in `segments` (0: every joint locates its own)
  uint unit_stride;            // units per record plane of contributors and requests (the buffers' capacity)
  // 1: the pose passes evaluate only the units flagged in matrix_units (those the host reads),
  // for rigs whose local poses no later tick reads (GpuPoseEvaluator, memoryless): each pass is
  // then dispatched over the read_unit_count units of the list (pass_unit), not over every unit.
  uint read_units_only;
  uint read_unit_count;
} pc;

// The units a pass covers: with pc.read_units_only the i-th of the read units' list (stored after
// the flags), else unit i. A few thousand of a million units read back cost a few thousand
// invocations, not a million that each load a flag and return (a third of the passes' time on
// lavapipe, 2026-12-24).
uint pass_unit_count() { return pc.read_units_only != 0u ? pc.read_unit_count : pc.unit_count; }
uint pass_unit(uint i) { return pc.read_units_only != 0u ? matrix_units[pc.unit_stride + i] : i; }

Contributor contributor_at(uint unit, uint c) { return contributors[c * pc.unit_stride + unit]; }
LayerPoseRequest request_at(uint unit, uint l) { return pose_requests[l * pc.unit_stride + unit]; }

// Whether contributor slot c of unit holds one of its layer's contributors this tick.
bool contributor_live(uint unit, uint c) {
  uint first = 0u;
  for (uint l = 0u; l < pc.layer_count; ++l) {
    uint m = layers[l].max_contributors;
    if (c < first + m) return c - first < min(request_at(unit, l).contributor_count, m);
    first += m;
  }
  return false;
}

// Dispatches are 2D when one row would exceed maxComputeWorkGroupCount[0].
uint invocation_index() { return gl_GlobalInvocationID.y * pc.row_invocations + gl_GlobalInvocationID.x; }

// Affine 3x4 rows from TRS (T * R * S), as cpu::to_mat3x4 (same products, same order).
Mat3x4 to_mat3x4(PoseTransform p) {
  float x = p.r[0], y = p.r[1], z = p.r[2], w = p.r[3];
  precise float xx = x * x, yy = y * y, zz = z * z;
  precise float xy = x * y, xz = x * z, yz = y * z;
  precise float wx = w * x, wy = w * y, wz = w * z;
  precise Mat3x4 m;
  m.m[0] = (1.0 - 2.0 * (yy + zz)) * p.s[0];
  m.m[1] = (2.0 * (xy - wz)) * p.s[1];
  m.m[2] = (2.0 * (xz + wy)) * p.s[2];
  m.m[3] = p.t[0];
  m.m[4] = (2.0 * (xy + wz)) * p.s[0];
  m.m[5] = (1.0 - 2.0 * (xx + zz)) * p.s[1];
  m.m[6] = (2.0 * (yz - wx)) * p.s[2];
  m.m[7] = p.t[1];
  m.m[8] = (2.0 * (xz - wy)) * p.s[0];
  m.m[9] = (2.0 * (yz + wx)) * p.s[1];
  m.m[10] = (1.0 - 2.0 * (xx + yy)) * p.s[2];
  m.m[11] = p.t[2];
  return m;
}

// a * b for affine 3x4 matrices, as cpu::mul:
// c[r][j] = a[r][0]*b[0][j] + a[r][1]*b[1][j] + a[r][2]*b[2][j] + a[r][3]*e[j], e = (0,0,0,1).
Mat3x4 mul(Mat3x4 a, Mat3x4 b) {
  precise Mat3x4 c;
  for (uint r = 0u; r < 3u; ++r) {
    for (uint j = 0u; j < 4u; ++j) {
      float e = j == 3u ? 1.0 : 0.0;
      c.m[r * 4u + j] = a.m[r * 4u] * b.m[j] + a.m[r * 4u + 1u] * b.m[4u + j] + a.m[r * 4u + 2u] * b.m[8u + j] +
                        a.m[r * 4u + 3u] * e;
    }
  }
  return c;
}
