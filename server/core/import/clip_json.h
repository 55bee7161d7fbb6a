// posecast's own clip file (clips.json, docs/clip-format.md): clips with per-joint channels,
// keys, tangents and events, as written by `posecast import-unity` and readable by rig manifests.
#pragma once

#include <string>
#include <vector>

#include "core/asset/clip.h"
#include "core/base/diagnostics.h"

namespace posecast {

bool parse_clips_json(const std::string& text, const std::string& file, std::vector<Clip>& out, Diagnostics& diag);
bool load_clips_json(const std::string& path, std::vector<Clip>& out, Diagnostics& diag);
std::string clips_to_json(const std::vector<Clip>& clips);

}  // namespace posecast
