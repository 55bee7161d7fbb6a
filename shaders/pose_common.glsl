// Shared declarations of the pose passes: the baked rig buffers (baked_layout.h, unchanged from
// the CPU's BakedRig vectors), the per-tick buffers, and the math both sides do in the same order.
// Every pass binds the same set 0 (bindings listed below); see docs/vulkan-backend.md.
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
layout(std430, set = 0, binding = 9) readonly buffer ContributorsBuf { Contributor contributors[]; };
layout(std430, set = 0, binding = 10) readonly buffer RequestsBuf { LayerPoseRequest pose_requests[]; };
layout(std430, set = 0, binding = 11) buffer LocalBuf { PoseTransform local_poses[]; };
layout(std430, set = 0, binding = 12) buffer ModelBuf { Mat3x4 model_poses[]; };
layout(std430, set = 0, binding = 13) buffer SkinBuf { Mat3x4 skinning[]; };

layout(push_constant) uniform Push {
  uint unit_count;
  uint joint_count;
  uint contributors_per_unit;  // stride of a unit's contributor slots
  uint layer_count;            // stride of a unit's pose requests
  uint row_invocations;        // invocations per dispatch row (2D dispatch, see invocation_index)
} pc;

// Dispatches are 2D when one row would exceed maxComputeWorkGroupCount[0].
uint invocation_index() { return gl_GlobalInvocationID.y * pc.row_invocations + gl_GlobalInvocationID.x; }

// Affine 3x4 rows from TRS (T * R * S), as cpu::to_mat3x4.
Mat3x4 to_mat3x4(PoseTransform p) {
  precise float x = p.r[0], y = p.r[1], z = p.r[2], w = p.r[3];
  precise float r00 = 1.0 - 2.0 * (y * y + z * z);
  precise float r01 = 2.0 * (x * y - w * z);
  precise float r02 = 2.0 * (x * z + w * y);
  precise float r10 = 2.0 * (x * y + w * z);
  precise float r11 = 1.0 - 2.0 * (x * x + z * z);
  precise float r12 = 2.0 * (y * z - w * x);
  precise float r20 = 2.0 * (x * z - w * y);
  precise float r21 = 2.0 * (y * z + w * x);
  precise float r22 = 1.0 - 2.0 * (x * x + y * y);
  Mat3x4 m;
  m.m[0] = r00 * p.s[0]; m.m[1] = r01 * p.s[1]; m.m[2] = r02 * p.s[2]; m.m[3] = p.t[0];
  m.m[4] = r10 * p.s[0]; m.m[5] = r11 * p.s[1]; m.m[6] = r12 * p.s[2]; m.m[7] = p.t[1];
  m.m[8] = r20 * p.s[0]; m.m[9] = r21 * p.s[1]; m.m[10] = r22 * p.s[2]; m.m[11] = p.t[2];
  return m;
}

// a * b for affine 3x4 matrices (implicit last row 0,0,0,1), as cpu::mul.
Mat3x4 mul(Mat3x4 a, Mat3x4 b) {
  Mat3x4 o;
  for (uint r = 0u; r < 3u; ++r) {
    for (uint c = 0u; c < 4u; ++c) {
      precise float v = a.m[r * 4u + 0u] * b.m[0u * 4u + c] + a.m[r * 4u + 1u] * b.m[1u * 4u + c] +
                        a.m[r * 4u + 2u] * b.m[2u * 4u + c];
      if (c == 3u) v = v + a.m[r * 4u + 3u];
      o.m[r * 4u + c] = v;
    }
  }
  return o;
}
