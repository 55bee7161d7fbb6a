#version 450
// Pass "hierarchy": one invocation per unit walks its joints in order (parents come first), so
// model[j] = model[parent(j)] * local[j] reads a parent this invocation has already written.
#extension GL_GOOGLE_include_directive : require
#include "pose_common.glsl"

layout(local_size_x = 64) in;

void main() {
  uint i = invocation_index();
  if (i >= pass_unit_count()) return;
  uint unit = pass_unit(i);
  uint base = unit * pc.joint_count;
  for (uint j = 0u; j < pc.joint_count; ++j) {
    Mat3x4 local = to_mat3x4(local_poses[base + j]);
    uint parent = joints[j].parent;
    model_poses[base + j] = parent == PC_NONE ? local : mul(model_poses[base + parent], local);
  }
}
