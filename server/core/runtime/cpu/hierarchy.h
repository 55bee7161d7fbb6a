// Hierarchy and skinning (pipeline step 5).
#pragma once

#include <span>

#include "core/bake/baked_rig.h"

namespace posecast::cpu {

// Local TRS -> 3x4 affine matrix. Inline: it runs once per joint per tick in the pose stage.
inline baked::Mat3x4 to_mat3x4(const baked::PoseTransform& p) {
  const float x = p.r[0], y = p.r[1], z = p.r[2], w = p.r[3];
  const float xx = x * x, yy = y * y, zz = z * z;
  const float xy = x * y, xz = x * z, yz = y * z;
  const float wx = w * x, wy = w * y, wz = w * z;
  baked::Mat3x4 m;
  m.m[0] = (1.0f - 2.0f * (yy + zz)) * p.s[0];
  m.m[1] = (2.0f * (xy - wz)) * p.s[1];
  m.m[2] = (2.0f * (xz + wy)) * p.s[2];
  m.m[3] = p.t[0];
  m.m[4] = (2.0f * (xy + wz)) * p.s[0];
  m.m[5] = (1.0f - 2.0f * (xx + zz)) * p.s[1];
  m.m[6] = (2.0f * (yz - wx)) * p.s[2];
  m.m[7] = p.t[1];
  m.m[8] = (2.0f * (xz - wy)) * p.s[0];
  m.m[9] = (2.0f * (yz + wx)) * p.s[1];
  m.m[10] = (1.0f - 2.0f * (xx + yy)) * p.s[2];
  m.m[11] = p.t[2];
  return m;
}

// a * b for affine 3x4 matrices.
baked::Mat3x4 mul(const baked::Mat3x4& a, const baked::Mat3x4& b);

// model[j] = model[parent(j)] * local[j] (roots: local[j]), one forward loop.
void local_to_model(const BakedRig& rig, std::span<const baked::PoseTransform> local,
                    std::span<baked::Mat3x4> model);
// skin[j] = model[j] * inverse_bind[j].
void skinning_matrices(const BakedRig& rig, std::span<const baked::Mat3x4> model,
                       std::span<baked::Mat3x4> skin);

}  // namespace posecast::cpu
