#include "core/runtime/cpu/hierarchy.h"

namespace posecast::cpu {

using namespace baked;

// c[r][j] = a[r][0]*b[0][j] + a[r][1]*b[1][j] + a[r][2]*b[2][j] + a[r][3]*e[j], e = (0,0,0,1):
// the same four products per lane for every column, so a 4-wide row version is bit-identical.
Mat3x4 mul(const Mat3x4& a, const Mat3x4& b) {
  Mat3x4 c;
  for (int r = 0; r < 3; ++r) {
    const float* ar = a.m + r * 4;
    for (int j = 0; j < 4; ++j) {
      const float e = j == 3 ? 1.0f : 0.0f;
      c.m[r * 4 + j] = ar[0] * b.m[j] + ar[1] * b.m[4 + j] + ar[2] * b.m[8 + j] + ar[3] * e;
    }
  }
  return c;
}

void local_to_model(const BakedRig& rig, std::span<const PoseTransform> local, std::span<Mat3x4> model) {
  const std::uint32_t n = rig.joint_count();
  for (std::uint32_t j = 0; j < n; ++j) {
    const Mat3x4 l = to_mat3x4(local[j]);
    const std::uint32_t p = rig.joints[j].parent;
    model[j] = p == PC_NONE ? l : mul(model[p], l);
  }
}

void skinning_matrices(const BakedRig& rig, std::span<const Mat3x4> model, std::span<Mat3x4> skin) {
  const std::uint32_t n = rig.joint_count();
  for (std::uint32_t j = 0; j < n; ++j) skin[j] = mul(model[j], rig.inverse_bind[j]);
}

}  // namespace posecast::cpu
