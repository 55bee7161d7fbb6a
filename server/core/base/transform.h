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

// A rotation whose squared length is below this has no direction: nothing can normalize it (K7),
// so importers and the baker reject it as a key or bind rotation (our threshold).
inline constexpr double kMinQuaternionLength2 = 1e-12;

// x*x + y*y + z*z + w*w < kMinQuaternionLength2, in T (float for keys, double where an importer
// reads doubles). A non-finite component never counts as zero: callers report those themselves.
template <class T>
constexpr bool is_zero_quaternion(T x, T y, T z, T w) {
  return x * x + y * y + z * z + w * w < static_cast<T>(kMinQuaternionLength2);
}
inline bool is_zero_quaternion(const glm::vec4& q) { return is_zero_quaternion(q.x, q.y, q.z, q.w); }
inline bool is_zero_quaternion(const glm::quat& q) { return is_zero_quaternion(q.x, q.y, q.z, q.w); }

}  // namespace posecast
