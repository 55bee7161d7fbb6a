// Bakes a rig's skeleton and clips (joints, inverse bind, channels, key times, coefficients,
// events, reference poses) into `out`. Part of bake_rig.
#pragma once

#include "core/asset/rig.h"
#include "core/bake/baked_rig.h"

namespace posecast {

bool bake_skeleton_and_clips(const Rig& rig, BakedRig& out, Diagnostics& diag);

}  // namespace posecast
