#version 450
// Pass "sample_blend": one invocation per (unit, joint); see pose_sample_blend.glsl. The
// separate-pass form of the pose stage (sample_blend -> hierarchy -> skinning), used for rigs of
// more than 64 joints; pose_fused.comp does all three in one pass otherwise.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

const bool kOneOverrideLayer = false;  // see pose_fused.comp
const bool kOneSegmentGroup = false;

#include "pose_sample_blend.glsl"

void main() {
  uint i = invocation_index();
  if (i >= pass_unit_count() * pc.joint_count) return;
  uint n = i / pc.joint_count;
  uint j = i - n * pc.joint_count;
  uint unit = pass_unit(n);
  uint idx = unit * pc.joint_count + j;
  local_poses[idx] = sample_blend_joint(unit, j, idx);
}
