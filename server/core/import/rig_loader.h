// Rig packages: a manifest (rig.json, docs/rig-package.md) naming the skeleton source, clip
// sources, name map and controller. load_rig reads and validates everything; nothing partial is
// ever returned.
#pragma once

#include <string>
#include <vector>

#include "core/asset/rig.h"
#include "core/base/diagnostics.h"

namespace posecast {

bool load_rig(const std::string& manifest_path, Rig& out, Diagnostics& diag);

// A folder that holds a Unity .controller directly (posecastd --rigs): the folder's one
// .gltf/.glb gives the skeleton and the stand-ins for clips Unity keeps in FBX files, as if a
// rig.json said {"skeleton": {"gltf": F}, "clips": [{"gltf": F}], "controller": "X.controller"}.
bool load_unity_folder_rig(const std::string& controller_path, Rig& out, Diagnostics& diag);

// What a rigs folder holds, sorted: in the folder and in each direct sub-folder, its manifests
// (*.json objects with "skeleton" and "controller"), or, where there is none, its .controller
// files (each a folder rig, load_unity_folder_rig).
std::vector<std::string> find_rig_sources(const std::string& folder);

// load_rig for a manifest, load_unity_folder_rig for a .controller.
bool load_rig_source(const std::string& path, Rig& out, Diagnostics& diag);

// Cross-checks a controller against the rig's parameters, clips and skeleton: unknown
// parameters / clips / joints / state paths, bad thresholds, condition modes that do not fit the
// parameter type, transitions with neither exit time nor conditions, and so on.
bool validate_controller(const Controller& controller, const Rig& rig, const std::string& file,
                         Diagnostics& diag);

}  // namespace posecast
