// Skeleton: the authoring description of a joint hierarchy (what importers produce).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "core/base/transform.h"

namespace posecast {

struct Skeleton {
  std::string name;
  // Joint names, in joint order. Names are unique within a skeleton.
  std::vector<std::string> joint_names;
  // parents[i] is the index of joint i's parent, or -1 for a root. Invariant (checked by
  // validate_skeleton): parents[i] < i, so a forward loop visits parents before children.
  std::vector<int> parents;
  // Local bind pose of every joint (for glTF: the joint node's TRS).
  std::vector<Transform> bind_pose;
  // Inverse bind matrices (model space -> joint space), column-major; identity if the source has none.
  std::vector<glm::mat4> inverse_bind;
  // Transform of the skeleton root's parent in the source scene (e.g. the glTF nodes above the
  // skin's root joints). Poses are reported relative to it; `posecast sample` applies it.
  glm::mat4 root_parent{1.0f};

  std::size_t joint_count() const { return joint_names.size(); }
  int find_joint(const std::string& joint_name) const;  // -1 if absent
};

class Diagnostics;
// Checks sizes, parent order (parents before children, no cycles), finite bind pose and unique names.
bool validate_skeleton(const Skeleton& s, const std::string& file, Diagnostics& diag);

}  // namespace posecast
