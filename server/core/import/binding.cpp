#include "core/import/binding.h"

namespace posecast {

ClipBinding bind_clip(const Clip& clip, const Skeleton& skeleton, const NameMap& names) {
  ClipBinding b;
  b.joint_track.assign(skeleton.joint_count(), -1);
  for (std::size_t i = 0; i < clip.tracks.size(); ++i) {
    const std::string mapped = names.map(clip.tracks[i].joint_name);
    int joint = -1;
    for (std::size_t j = 0; j < skeleton.joint_names.size(); ++j)
      if (skeleton.joint_names[j] == mapped) {
        joint = static_cast<int>(j);
        break;
      }
    // A second track for an already bound joint is reported like an unmatched one (never merged).
    if (joint < 0 || b.joint_track[static_cast<std::size_t>(joint)] >= 0)
      b.unmatched.push_back(mapped);
    else
      b.joint_track[static_cast<std::size_t>(joint)] = static_cast<int>(i);
  }
  return b;
}

}  // namespace posecast
