// Benchmark / test workloads shared by `posecast bench cpu` and the tests.
//   dense64: a synthetic 64-joint tree (7 chains of 9 under a root, depth up to 9) with 4 clips of
//            1–2 s, 30 Hermite keys/s on every rotation track and on the root translation
//            (scale and other translations constant): the reference measurement of issue 2.
//   fox:     the real Fox glTF (24 joints, Survey/Walk/Run).
// Each unit samples 2 clips and blends them (one override layer with 2 contributors), then runs
// the hierarchy and the skinning multiply.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "core/asset/rig.h"
#include "core/base/diagnostics.h"
#include "core/bake/baked_rig.h"
#include "core/runtime/world_data.h"

namespace posecast::workloads {

// The dense64 authoring rig (deterministic).
Rig dense64_rig();

// The Fox rig from a glTF file (skeleton + its clips). False + diagnostics on error.
bool fox_rig(const std::string& gltf_path, Rig& out, Diagnostics& diag);

// Bakes skeleton and clips and adds one override layer with 2 contributor slots, so that the
// pose stage can run without a controller (contributors filled by fill_contributors).
std::shared_ptr<BakedRig> bake_pose_rig(const Rig& rig, Diagnostics& diag);

// Units sized for the rig, local poses at bind.
RigInstances make_instances(std::shared_ptr<const BakedRig> rig, std::uint32_t units);

// What a 1D blend tree of 2 clips produces at `seconds` for units [begin, end): unit u plays
// clips (u % clip_count, (u + 1) % clip_count) at its own phase, both looped, weights w and
// 1 - w with w varying per unit and over time.
void fill_contributors(RigInstances& r, std::uint32_t begin, std::uint32_t end, float seconds);

}  // namespace posecast::workloads
