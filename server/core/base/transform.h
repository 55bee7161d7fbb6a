// Transform: a joint's local translation / rotation / scale (TRS), applied as T * R * S.
#pragma once

#include <glm/glm.hpp>
#include <glm/gtc/quaternion.hpp>

namespace posecast {

struct Transform {
  glm::vec3 translation{0.0f};
  glm::quat rotation{1.0f, 0.0f, 0.0f, 0.0f};  // glm::quat(w, x, y, z): identity
  glm::vec3 scale{1.0f};
};

// Column-major 4x4 matrix of T * R * S.
glm::mat4 to_matrix(const Transform& t);

}  // namespace posecast
