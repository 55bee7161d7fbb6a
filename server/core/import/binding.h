// Binding clips to a skeleton by joint name (with a NameMap). Tracks whose joint is not in the
// skeleton are reported, never silently dropped.
#pragma once

#include <string>
#include <vector>

#include "core/asset/clip.h"
#include "core/asset/rig.h"
#include "core/asset/skeleton.h"
#include "core/base/diagnostics.h"

namespace posecast {

struct ClipBinding {
  // joint_track[j] = index into clip.tracks animating joint j, or -1.
  std::vector<int> joint_track;
  std::vector<std::string> unmatched;  // track names (after mapping) with no joint
};

ClipBinding bind_clip(const Clip& clip, const Skeleton& skeleton, const NameMap& names);

}  // namespace posecast
