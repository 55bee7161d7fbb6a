#include "posecast/client/skinning.h"

#include <cmath>
#include <string>

namespace posecast::client {

Status SkinningJob::validate() const {
  if (instance.joint_count == 0) return Status::error("skinning: instance joint_count is 0");
  if (static_cast<std::uint64_t>(instance.palette_offset) + instance.joint_count > palette.size())
    return Status::error("skinning: palette [" + std::to_string(instance.palette_offset) + ", +" +
                         std::to_string(instance.joint_count) + ") exceeds the palette of " +
                         std::to_string(palette.size()) + " matrices");
  if (positions.size() != vertices.size() * 3)
    return Status::error("skinning: positions must hold 3 floats per vertex");
  if (!normals.empty() && normals.size() != vertices.size() * 3)
    return Status::error("skinning: normals must be empty or hold 3 floats per vertex");
  return {};
}

Status SkinningJob::run() const {
  if (Status s = validate(); !s.ok()) return s;
  const Mat34* p = palette.data() + instance.palette_offset;
  const std::uint32_t last = instance.joint_count - 1;
  const float* r = instance.root;
  for (std::size_t v = 0; v < vertices.size(); ++v) {
    const SkinVertex& in = vertices[v];
    // Blend the four matrices element by element, in joint slot order (skinning.vert: blend()).
    float s[12];
    for (int k = 0; k < 12; ++k) s[k] = 0.0f;
    for (int i = 0; i < 4; ++i) {
      const std::uint32_t j = in.joints[i] < last ? in.joints[i] : last;
      const float w = in.weights[i];
      for (int k = 0; k < 12; ++k) s[k] = s[k] + w * p[j].m[k];
    }
    const float* x = in.position;
    float m[3], w[3];
    for (int row = 0; row < 3; ++row)
      m[row] = s[row * 4 + 0] * x[0] + s[row * 4 + 1] * x[1] + s[row * 4 + 2] * x[2] + s[row * 4 + 3];
    for (int row = 0; row < 3; ++row)
      w[row] = r[row * 4 + 0] * m[0] + r[row * 4 + 1] * m[1] + r[row * 4 + 2] * m[2] + r[row * 4 + 3];
    for (int row = 0; row < 3; ++row) positions[v * 3 + static_cast<std::size_t>(row)] = w[row];
    if (normals.empty()) continue;
    const float* n = in.normal;
    float nm[3], nw[3];
    for (int row = 0; row < 3; ++row) nm[row] = s[row * 4 + 0] * n[0] + s[row * 4 + 1] * n[1] + s[row * 4 + 2] * n[2];
    for (int row = 0; row < 3; ++row) nw[row] = r[row * 4 + 0] * nm[0] + r[row * 4 + 1] * nm[1] + r[row * 4 + 2] * nm[2];
    const float len2 = nw[0] * nw[0] + nw[1] * nw[1] + nw[2] * nw[2];
    const float inv = len2 > 0.0f ? 1.0f / std::sqrt(len2) : 0.0f;
    for (int row = 0; row < 3; ++row) normals[v * 3 + static_cast<std::size_t>(row)] = nw[row] * inv;
  }
  return {};
}

}  // namespace posecast::client
