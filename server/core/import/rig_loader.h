// Rig packages: a manifest (rig.json, docs/rig-package.md) naming the skeleton source, clip
// sources, name map and controller. load_rig reads and validates everything; nothing partial is
// ever returned.
#pragma once

#include <string>

#include "core/asset/rig.h"
#include "core/base/diagnostics.h"

namespace posecast {

bool load_rig(const std::string& manifest_path, Rig& out, Diagnostics& diag);

// Cross-checks a controller against the rig's parameters, clips and skeleton: unknown
// parameters / clips / joints / state paths, bad thresholds, condition modes that do not fit the
// parameter type, transitions with neither exit time nor conditions, and so on.
bool validate_controller(const Controller& controller, const Rig& rig, const std::string& file,
                         Diagnostics& diag);

}  // namespace posecast
