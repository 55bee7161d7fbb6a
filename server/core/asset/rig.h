// Rig: everything the server loads as one unit: a skeleton, its clips and a controller.
// A rig package on disk is a manifest (rig.json, see docs/rig-package.md) naming the sources.
#pragma once

#include <string>
#include <vector>

#include "core/asset/clip.h"
#include "core/asset/controller.h"
#include "core/asset/skeleton.h"

namespace posecast {

// How clip track names map onto skeleton joint names (e.g. strip "mixamorig:").
struct NameMap {
  std::vector<std::string> strip_prefixes;
  std::vector<std::pair<std::string, std::string>> rename;  // exact source name -> joint name
  // Applies rename, then the first matching prefix strip.
  std::string map(const std::string& source_name) const;
};

struct Rig {
  std::string name;
  Skeleton skeleton;
  std::vector<Clip> clips;  // unique names
  Controller controller;
  NameMap name_map;
  float metres_per_unit = 1.0f;  // rig units in metres (manifest "metresPerUnit"; the Fox sample: 0.01)
  std::string manifest_path;  // file it was loaded from ("" when built in code)

  int find_clip(const std::string& clip_name) const;  // -1 if absent
};

}  // namespace posecast
