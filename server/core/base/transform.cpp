#include "core/base/transform.h"

#include <glm/gtc/matrix_transform.hpp>

namespace posecast {

glm::mat4 to_matrix(const Transform& t) {
  glm::mat4 m = glm::mat4_cast(t.rotation);
  m[0] *= t.scale.x;
  m[1] *= t.scale.y;
  m[2] *= t.scale.z;
  m[3] = glm::vec4(t.translation, 1.0f);
  return m;
}

}  // namespace posecast
