#version 450
// Pass "skinning": one invocation per (unit, joint): skin = model * inverse_bind.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

void main() {
  uint i = invocation_index();
  if (i >= pass_unit_count() * pc.joint_count) return;
  uint n = i / pc.joint_count;
  uint joint = i - n * pc.joint_count;
  uint idx = pass_unit(n) * pc.joint_count + joint;
  skinning[idx] = mul(model_poses[idx], inverse_bind[joint]);
}
