#version 450
// Pass "skinning": one invocation per (unit, joint): skin = model * inverse_bind.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

void main() {
  uint idx = invocation_index();
  if (idx >= pc.unit_count * pc.joint_count) return;
  uint joint = idx % pc.joint_count;
  if (pc.read_units_only != 0u && matrix_units[idx / pc.joint_count] == 0u) return;  // see pose_fused.comp
  skinning[idx] = mul(model_poses[idx], inverse_bind[joint]);
}
