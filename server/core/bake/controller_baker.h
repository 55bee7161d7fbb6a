// Bakes a rig's controller (parameters, layers, machines, states, transitions, conditions,
// blend trees, masks) into `out`. Needs the clips already baked (motions refer to clip indices).
// Part of bake_rig. A controller with no layers bakes to a rig whose units hold the bind pose.
#pragma once

#include <span>

#include "core/asset/rig.h"
#include "core/bake/baked_rig.h"

namespace posecast {

bool bake_controller(const Rig& rig, BakedRig& out, Diagnostics& diag);

// BakedBlendChild::fixed_length and inv_gap of one node's children (`one_d`: a 1D node, children
// sorted by threshold), from their clips' durations (`clips`: the rig's baked clips), time scales
// and thresholds: the same float operations the update did per unit before.
void bake_child_constants(std::span<baked::BakedBlendChild> children, bool one_d, std::span<const baked::BakedClip> clips);

}  // namespace posecast
