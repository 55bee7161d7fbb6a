// Parity between two runs of the same world (CPU reference vs Vulkan): the first place where
// their per-tick results differ. Discrete results (states, transitions, flags, contributor
// clips and counts, fired events) must be identical; float state (normalized times, progress,
// weights, contributor times) identical bit for bit when `bitwise`, else within `float_tol`;
// poses within issue 3's bounds (1e-4 on quaternion components and matrix basis entries
// relative to the joint's scale, 1e-4 m on translations in rig units).
#pragma once

#include <cstdint>
#include <string>

#include "core/runtime/world_data.h"

namespace posecast::parity {

struct Tolerance {
  bool bitwise = true;          // float state bit for bit (spec D4)
  float float_tol = 1e-5f;      // else |a - b| <= float_tol * max(1, |a|)
  float rotation = 1e-4f;       // quaternion components, matrix basis entries (relative to scale)
  float metres = 1e-4f;         // translations
  float metres_per_unit = 1.0f; // the rig's length unit in metres (the Fox: 0.01)
};

struct Divergence {
  bool found = false;
  std::uint32_t slot = 0;  // unit slot within the rig
  std::string what;        // e.g. "layer 0 current_state: 3 vs 4"
};

// Compares the state and outputs of the last tick of `a` and `b` (same rig, same unit count).
Divergence compare(const RigInstances& a, const RigInstances& b, const Tolerance& tol);

}  // namespace posecast::parity
