#include "core/import/binding.h"

namespace posecast {

ClipBinding bind_clip(const Clip& clip, const Skeleton& skeleton, const NameMap& names) {
  ClipBinding b;
  b.joint_track.assign(skeleton.joint_count(), -1);
  for (std::size_t t = 0; t < clip.tracks.size(); ++t) {
    const std::string mapped = names.map(clip.tracks[t].joint_name);
    const int j = skeleton.find_joint(mapped);
    if (j < 0) {
      b.unmatched.push_back(mapped);
      continue;
    }
    // Two tracks mapping onto one joint: the first wins, the second is reported rather than
    // silently overriding it.
    if (b.joint_track[static_cast<std::size_t>(j)] >= 0) {
      b.unmatched.push_back(mapped + " (duplicate of track " +
                            std::to_string(b.joint_track[static_cast<std::size_t>(j)]) + ")");
      continue;
    }
    b.joint_track[static_cast<std::size_t>(j)] = static_cast<int>(t);
  }
  return b;
}

}  // namespace posecast
