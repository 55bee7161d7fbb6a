#include "posecast/client/rig_info.h"

#include <cmath>
#include <string_view>
#include <unordered_map>

namespace posecast::client {
namespace {

bool finite(const Mat34& m) {
  for (float v : m.m)
    if (!std::isfinite(v)) return false;
  return true;
}

float det3(const Mat34& m) {
  return m.m[0] * (m.m[5] * m.m[10] - m.m[6] * m.m[9]) - m.m[1] * (m.m[4] * m.m[10] - m.m[6] * m.m[8]) +
         m.m[2] * (m.m[4] * m.m[9] - m.m[5] * m.m[8]);
}

std::string joint_label(const RigInfo& rig, std::size_t j) {
  std::string s = "joint " + std::to_string(j);
  if (j < rig.joint_names.size()) s += " \"" + rig.joint_names[j] + "\"";
  return s;
}

}  // namespace

Status validate_rig(const RigInfo& rig) {
  const std::size_t n = rig.parents.size();
  const std::string where = "rig \"" + rig.name + "\": ";
  if (n == 0) return Status::error(where + "no joints");
  if (rig.joint_names.size() != n)
    return Status::error(where + std::to_string(rig.joint_names.size()) + " joint names for " + std::to_string(n) + " joints");
  if (rig.inverse_bind.size() != n)
    return Status::error(where + std::to_string(rig.inverse_bind.size()) + " inverse bind matrices for " +
                         std::to_string(n) + " joints");
  if (!(rig.metres_per_unit > 0.0f) || !std::isfinite(rig.metres_per_unit))
    return Status::error(where + "metres_per_unit must be positive and finite");
  for (std::size_t j = 0; j < n; ++j) {
    if (rig.parents[j] != codec::kNoParent && rig.parents[j] >= j)
      return Status::error(where + joint_label(rig, j) + ": parent " + std::to_string(rig.parents[j]) +
                           " does not come before the joint");
    if (!finite(rig.inverse_bind[j])) return Status::error(where + joint_label(rig, j) + ": inverse bind is not finite");
    if (det3(rig.inverse_bind[j]) == 0.0f) return Status::error(where + joint_label(rig, j) + ": inverse bind is singular");
  }
  return {};
}

bool MeshMatch::remap(std::span<std::uint32_t> joint_indices) const {
  for (std::uint32_t i : joint_indices)
    if (i >= rig_joint.size()) return false;
  for (std::uint32_t& i : joint_indices) i = rig_joint[i];
  return true;
}

Status match_mesh(const RigInfo& rig, std::span<const std::string> joint_names, std::span<const Mat34> inverse_bind,
                  float tolerance, MeshMatch& out) {
  if (Status s = validate_rig(rig); !s.ok()) return s;
  if (joint_names.size() != inverse_bind.size())
    return Status::error("mesh: " + std::to_string(joint_names.size()) + " joint names for " +
                         std::to_string(inverse_bind.size()) + " inverse bind matrices");
  std::unordered_map<std::string_view, std::uint32_t> by_name;
  for (std::uint32_t j = 0; j < rig.joint_count(); ++j) by_name.emplace(rig.joint_names[j], j);
  MeshMatch match;
  match.rig_joint.reserve(joint_names.size());
  for (std::size_t i = 0; i < joint_names.size(); ++i) {
    const auto it = by_name.find(joint_names[i]);
    const std::string mesh_joint = "mesh joint " + std::to_string(i) + " \"" + joint_names[i] + "\"";
    if (it == by_name.end()) return Status::error(mesh_joint + ": no joint of that name in rig \"" + rig.name + "\"");
    const Mat34& want = rig.inverse_bind[it->second];
    for (int k = 0; k < 12; ++k) {
      const float a = want.m[k], b = inverse_bind[i].m[k];
      if (!(std::fabs(a - b) <= tolerance * std::fmax(1.0f, std::fabs(a))))
        return Status::error(mesh_joint + ": inverse bind differs from rig \"" + rig.name + "\" " +
                             joint_label(rig, it->second) + " at element " + std::to_string(k) + " (" +
                             std::to_string(b) + " vs " + std::to_string(a) + ")");
    }
    match.rig_joint.push_back(it->second);
  }
  out = std::move(match);
  return {};
}

}  // namespace posecast::client
