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
