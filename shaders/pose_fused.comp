#version 450
// Pass "pose": sample_blend -> hierarchy -> skinning in one pass, for rigs of at most 64 joints.
// A workgroup holds floor(64 / joint_count) whole units, one invocation per joint, so that every
// buffer access of a workgroup is one contiguous range (coalesced), and the model matrices never
// leave shared memory between the hierarchy and the skinning multiply. The hierarchy runs level
// by level (BakedJoint::depth = number of ancestors): level d reads only level d-1's matrices, with
// a barrier between levels. Each joint does exactly the operations of the separate passes
// (to_mat3x4, mul by the parent's model matrix, mul by the inverse bind), so results are the same
// bits as sample_blend + hierarchy + skinning. Model and skinning matrices are written for the
// units flagged in matrix_units (those read back); GpuPoseEvaluator::complete_matrices runs the
// separate hierarchy + skinning passes when every unit's are wanted.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

#include "pose_sample_blend.glsl"

shared Mat3x4 s_model[64];
shared uint s_max_depth;

void main() {
  uint t = gl_LocalInvocationID.x;
  uint jc = pc.joint_count;  // 1..64 (the host uses the separate passes above that)
  uint units_per_group = 64u / jc;
  uint group = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
  uint lu = t / jc;
  uint j = t - lu * jc;
  uint unit = group * units_per_group + lu;
  bool live = lu < units_per_group && unit < pc.unit_count;
  uint idx = unit * jc + j;

  if (t == 0u) s_max_depth = 0u;
  barrier();
  uint depth = 0u;
  uint parent = PC_NONE;
  if (live) {
    PoseTransform p = sample_blend_joint(unit, j, idx);
    local_poses[idx] = p;
    s_model[t] = to_mat3x4(p);
    parent = joints[j].parent;
    depth = joints[j].depth;  // baked: parent's depth + 1, parents first
    atomicMax(s_max_depth, depth);
  }
  barrier();
  uint levels = s_max_depth;
  for (uint d = 1u; d <= levels && d < jc; ++d) {
    if (live && depth == d) s_model[t] = mul(s_model[t - j + parent], s_model[t]);
    barrier();
  }
  // Only the units the host reads this tick leave the chip with their matrices (96 of the 176
  // bytes per joint); the others keep just their local pose (L6).
  if (live && matrix_units[unit] != 0u) {
    Mat3x4 m = s_model[t];
    model_poses[idx] = m;
    skinning[idx] = mul(m, inverse_bind[j]);
  }
}
