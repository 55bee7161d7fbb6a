// Bakes a rig's controller (parameters, layers, machines, states, transitions, conditions,
// blend trees, masks) into `out`. Needs the clips already baked (motions refer to clip indices).
// Part of bake_rig. A controller with no layers bakes to a rig whose units hold the bind pose.
#pragma once

#include "core/asset/rig.h"
#include "core/bake/baked_rig.h"

namespace posecast {

bool bake_controller(const Rig& rig, BakedRig& out, Diagnostics& diag);

}  // namespace posecast
