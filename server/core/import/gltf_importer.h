// glTF 2.0 importer (.gltf and .glb, through tinygltf): skins -> Skeleton, animations -> Clips.
#pragma once

#include <string>
#include <vector>

#include "core/asset/clip.h"
#include "core/asset/skeleton.h"
#include "core/base/diagnostics.h"

namespace posecast {

struct GltfImportOptions {
  int skin = 0;  // which skin becomes the skeleton
};

struct GltfAsset {
  Skeleton skeleton;        // joint order = the skin's `joints` array (a file where a parent
                            // follows its child there is rejected; see docs/gltf-import.md)
  std::vector<Clip> clips;  // one per animation; tracks named after the joint nodes
  // Animation channels not imported, one line each ("animations[0].channels[3]: nodes[1] 'Armature'.rotation
  // (not a joint of skins[0])"): targets outside the skin, morph weights, unsupported paths.
  std::vector<std::string> unbound;
};

// On error, `out` is left untouched and every problem is in diag (file + glTF index).
bool import_gltf(const std::string& path, const GltfImportOptions& options, GltfAsset& out,
                 Diagnostics& diag);

}  // namespace posecast
