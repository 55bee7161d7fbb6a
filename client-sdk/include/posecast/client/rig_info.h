// What a client knows about a rig: the server's skeleton (joint names, parents, inverse bind
// matrices) and, per format, the stream layout its packets are decoded with. A client checks
// that its mesh's skin matches the rig before it skins with the streamed palette.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "posecast/client/types.h"

namespace posecast::client {

struct RigInfo {
  std::uint32_t id = 0;                  // the server's rig id
  std::string name;                      // the rig's name on the server
  std::vector<std::string> joint_names;  // per joint, in the server's joint order (parents first)
  std::vector<std::uint32_t> parents;    // per joint, codec::kNoParent for a root; parent < child
  std::vector<Mat34> inverse_bind;       // per joint: rig (model) space -> the joint's bind space
  float metres_per_unit = 1.0f;          // rig units in metres (the Fox: 0.01)
  std::uint32_t joint_count() const { return static_cast<std::uint32_t>(parents.size()); }
};

// Sizes agree, parents come before their children, inverse binds are finite and invertible.
Status validate_rig(const RigInfo& rig);

// How a mesh's skin joints map onto the rig's joints: the mesh may list the joints in another
// order, or only some of them.
struct MeshMatch {
  std::vector<std::uint32_t> rig_joint;  // per mesh joint: the rig joint of the same name
  // Remaps per-vertex joint indices of the mesh (into its own joint list) to rig joint indices,
  // so that the vertices index the streamed palette directly. False on an index out of range.
  bool remap(std::span<std::uint32_t> joint_indices) const;
};

// Matches a mesh skin (joint names and inverse bind matrices, in the mesh's order) against the
// rig: every mesh joint must exist in the rig by name, and its inverse bind must equal the rig's
// within `tolerance` (per element, relative to max(1, |rig value|)), since the server's skinning
// matrices already contain the rig's inverse binds. The error names the first joint at fault.
Status match_mesh(const RigInfo& rig, std::span<const std::string> joint_names,
                  std::span<const Mat34> inverse_bind, float tolerance, MeshMatch& out);

}  // namespace posecast::client
