#include "core/bake/baked_rig.h"

#include "core/bake/clip_baker.h"
#include "core/bake/controller_baker.h"

namespace posecast {

namespace {
int find_name(const std::vector<std::string>& names, const std::string& name) {
  for (std::size_t i = 0; i < names.size(); ++i)
    if (names[i] == name) return static_cast<int>(i);
  return -1;
}
}  // namespace

int BakedRig::find_parameter(const std::string& param_name) const { return find_name(parameter_names, param_name); }

int BakedRig::find_clip(const std::string& clip_name) const {
  for (std::size_t i = 0; i < clips.size(); ++i)
    if (strings[clips[i].name_id] == clip_name) return static_cast<int>(i);
  return -1;
}

int BakedRig::find_state(const std::string& full_path) const {
  for (std::size_t i = 0; i < states.size(); ++i)
    if (strings[states[i].name_id] == full_path) return static_cast<int>(i);
  return -1;
}

namespace {
// Whether motion (kind, index) yields a leaf of nonzero weight whatever the parameters (see
// local_poses_memoryless). depth: frames below the state's motion, as the walk counts them.
bool always_yields_a_leaf(const BakedRig& rig, std::uint32_t kind, std::uint32_t index, std::uint32_t depth) {
  if (kind == baked::MOTION_CLIP) return index < rig.clips.size();
  if (kind != baked::MOTION_BLEND_TREE || index >= rig.blend_nodes.size() || depth >= baked::BLEND_MAX_DEPTH)
    return false;
  const baked::BakedBlendNode& node = rig.blend_nodes[index];
  if (node.type != baked::BLEND_1D || node.child_count == 0 ||
      std::size_t{node.first_child} + node.child_count > rig.blend_children.size())
    return false;
  for (std::uint32_t i = 0; i < node.child_count; ++i) {
    const baked::BakedBlendChild& c = rig.blend_children[node.first_child + i];
    if (!always_yields_a_leaf(rig, c.motion_kind, c.motion_index, depth + 1)) return false;
  }
  return true;
}
}  // namespace

bool local_poses_memoryless(const BakedRig& rig) {
  if (rig.layers.size() != 1 || rig.needs_frozen_pose || rig.states.empty()) return false;
  const baked::BakedLayer& layer = rig.layers[0];
  if (layer.blending != baked::LAYER_OVERRIDE || layer.mask != baked::PC_NONE || layer.max_contributors == 0 ||
      layer.root_machine >= rig.machines.size() || rig.machines[layer.root_machine].default_state >= rig.states.size())
    return false;
  for (const baked::BakedState& s : rig.states) {
    if ((s.flags & baked::STATE_WRITE_DEFAULTS) == 0u || !always_yields_a_leaf(rig, s.motion_kind, s.motion_index, 0))
      return false;
  }
  return true;
}

std::shared_ptr<const BakedRig> bake_rig(const Rig& rig, Diagnostics& diag) {
  auto out = std::make_shared<BakedRig>();
  out->name = rig.name;
  Diagnostics local;
  if (!bake_skeleton_and_clips(rig, *out, local) || !bake_controller(rig, *out, local)) {
    diag.append(local);
    return nullptr;
  }
  diag.append(local);
  return out;
}

}  // namespace posecast
