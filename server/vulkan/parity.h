// Parity between two runs of the same world (CPU reference vs Vulkan): the first place where
// their per-tick results differ. Discrete results (states, transitions, flags, contributor
// clips and counts, fired events) must be identical; float state (normalized times, progress,
// weights, contributor times) identical bit for bit when `bitwise`, else within `float_tol`;
// poses within issue 3's bounds (1e-4 on quaternion components and matrix basis entries
// relative to the joint's scale, 1e-4 m on translations in rig units, or 8 ulp of a translation
// far from the origin, where fp32 cannot hold 1e-4 m), or exactly (`exact_poses`, D4).
#pragma once

#include <cstdint>
#include <string>

#include "core/runtime/world_data.h"

namespace posecast::parity {

struct Tolerance {
  bool bitwise = true;          // float state bit for bit (spec D4)
  float float_tol = 1e-5f;      // else |a - b| <= float_tol * max(1, |a|)
  float rotation = 1e-4f;       // quaternion components, matrix basis entries (relative to scale)
  float metres = 1e-4f;         // translations (or 8 ulp of the value, whichever is coarser)
  float metres_per_unit = 1.0f; // the rig's length unit in metres (the Fox: 0.01)
  // Poses as D4 asks, instead of within the bounds above: local poses bit for bit, model and
  // skinning matrices equal in value (a zero's sign may differ: the hierarchy's forms multiply a
  // root's identity parent differently). Float curves keep their bound.
  bool exact_poses = false;
};

struct Divergence {
  bool found = false;
  std::uint32_t slot = 0;  // unit slot within the rig
  std::string what;        // e.g. "layer 0 current_state: 3 vs 4"
};

// Compares the state and outputs of the last tick of `a` and `b` (same rig, same unit count).
Divergence compare(const RigInstances& a, const RigInstances& b, const Tolerance& tol);

}  // namespace posecast::parity

#include <functional>
#include <memory>

#include "core/scenario/parameter_script.h"
#include "vulkan/vulkan_backend.h"

namespace posecast::parity {

// A randomized parameter script for any rig (fixed seed => same writes every run): floats
// wander over [-0.5, 2] (negative speeds play backwards), triggers fire often, and every 0.25 s
// a random fifth of the units gets new int values in [0, 4] and bools flipped.
ParameterScript randomized_script(const BakedRig& rig, std::uint32_t units, float seconds, std::uint64_t seed);

struct RunOptions {
  std::uint32_t units = 1000;
  // Units the Vulkan world's buffers have room for (World::reserve_units; at least `units`): the
  // record planes' stride then differs from the unit count.
  std::uint32_t room = 0;
  std::uint64_t ticks = 1000;
  std::uint64_t seed = 1;
  float dt = 1.0f / 30.0f;
  Tolerance tol;
  vk::VulkanBackendOptions backend;  // state_machines / device; readback: see sync_every
  // 0: the Vulkan world reads everything back every tick (Readback::kEverything) and the worlds
  // are compared whole every tick. N: it reads back only the events and three units' poses, as a
  // server does (Readback::kEvents), is synced every N ticks and compared whole then, and by its
  // events in between: the form in which the poses of memoryless rigs are evaluated only for the
  // units read back, and for the rest at the sync.
  std::uint32_t sync_every = 0;
  vk::VulkanContext* context = nullptr;  // run on this context (else the backend creates one)
};

struct RunResult {
  std::string error;          // non-empty: could not run (no device, ...)
  bool diverged = false;
  std::uint64_t tick = 0;     // the first divergent tick
  std::uint32_t unit = 0;     // its unit slot
  std::string what;
  std::uint64_t ticks_run = 0;
  // What the comparison covered (a run that fires nothing proves little).
  std::uint64_t events = 0, state_enters = 0, animation_events = 0, interruptions = 0;
  std::string device;         // the Vulkan device used
  std::uint32_t state_machine_local_size = 0;  // the state-machine shader's workgroup size used
  bool state_machine_builtin_division = false;  // its divisions by the built-in `/` (not D2's search)
  bool fell_back = false;     // the Vulkan world fell back to the CPU (counts as a failure)
};

// Two worlds of `rig` (CPU backend vs Vulkan backend) driven by the same randomized script,
// compared after every tick; stops at the first divergence.
RunResult run(std::shared_ptr<const BakedRig> rig, const RunOptions& options);

}  // namespace posecast::parity
