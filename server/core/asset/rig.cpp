#include "core/asset/rig.h"

namespace posecast {

std::string NameMap::map(const std::string& source_name) const {
  std::string name = source_name;
  for (const auto& [from, to] : rename) {
    if (from == name) {
      name = to;
      break;
    }
  }
  for (const auto& prefix : strip_prefixes) {
    if (!prefix.empty() && name.size() >= prefix.size() && name.compare(0, prefix.size(), prefix) == 0) {
      name.erase(0, prefix.size());
      break;
    }
  }
  return name;
}

int Rig::find_clip(const std::string& clip_name) const {
  for (std::size_t i = 0; i < clips.size(); ++i)
    if (clips[i].name == clip_name) return static_cast<int>(i);
  return -1;
}

}  // namespace posecast
