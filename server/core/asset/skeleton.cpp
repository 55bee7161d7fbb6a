#include "core/asset/skeleton.h"

#include <cmath>
#include <unordered_map>

#include "core/base/diagnostics.h"

namespace posecast {

int Skeleton::find_joint(const std::string& joint_name) const {
  for (std::size_t i = 0; i < joint_names.size(); ++i)
    if (joint_names[i] == joint_name) return static_cast<int>(i);
  return -1;
}

namespace {
bool finite(const glm::vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
bool finite(const glm::quat& q) {
  return std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z) && std::isfinite(q.w);
}
bool finite(const glm::mat4& m) {
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r)
      if (!std::isfinite(m[c][r])) return false;
  return true;
}
}  // namespace

bool validate_skeleton(const Skeleton& s, const std::string& file, Diagnostics& diag) {
  const std::size_t before = diag.error_count();
  const std::size_t n = s.joint_names.size();
  const std::string where = s.name.empty() ? std::string("skeleton") : "skeleton '" + s.name + "'";
  if (n == 0) diag.error(file, where, "has no joints");
  if (s.parents.size() != n || s.bind_pose.size() != n || s.inverse_bind.size() != n) {
    diag.error(file, where,
               "array sizes differ: " + std::to_string(n) + " names, " + std::to_string(s.parents.size()) +
                   " parents, " + std::to_string(s.bind_pose.size()) + " bind poses, " +
                   std::to_string(s.inverse_bind.size()) + " inverse bind matrices");
    return false;  // indexing below would be out of range
  }
  std::unordered_map<std::string, std::size_t> seen;
  for (std::size_t i = 0; i < n; ++i) {
    const std::string loc = where + ".joints[" + std::to_string(i) + "]";
    const std::string& jn = s.joint_names[i];
    if (jn.empty()) diag.error(file, loc, "joint has an empty name");
    auto [it, inserted] = seen.emplace(jn, i);
    if (!inserted && !jn.empty())
      diag.error(file, loc, "joint name '" + jn + "' is already used by joint " + std::to_string(it->second));
    const int p = s.parents[i];
    if (p < -1 || p >= static_cast<int>(i))
      diag.error(file, loc,
                 "parent index " + std::to_string(p) + " must be -1 or a joint before this one (parents precede children)");
    const Transform& t = s.bind_pose[i];
    if (!finite(t.translation) || !finite(t.rotation) || !finite(t.scale))
      diag.error(file, loc, "bind pose has a non-finite component");
    else if (is_zero_quaternion(t.rotation))
      diag.error(file, loc, "bind pose rotation is a zero quaternion");
    if (!finite(s.inverse_bind[i])) diag.error(file, loc, "inverse bind matrix has a non-finite component");
  }
  if (!finite(s.root_parent)) diag.error(file, where, "root_parent matrix has a non-finite component");
  return diag.error_count() == before;
}

}  // namespace posecast
