// Backend: runs one tick of the whole pipeline over WorldData. Two implementations: the CPU
// reference (runtime/cpu) and Vulkan (server/vulkan). They read the same baked buffers and
// must agree exactly on discrete results (spec §17).
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <span>
#include <string_view>
#include <vector>

#include "core/runtime/world_data.h"

namespace posecast {

// A backend's copy of a subscription (Backend::subscribe): ascending and unique, so that threads
// working on different slots never meet; keeps its capacity (no allocation per tick), and does
// no sorting where the slots come so (posecastd passes them so).
inline void keep_subscription(std::vector<std::uint32_t>& kept, std::span<const std::uint32_t> slots) {
  kept.assign(slots.begin(), slots.end());
  if (std::adjacent_find(kept.begin(), kept.end(), std::greater_equal<>()) != kept.end()) {
    std::sort(kept.begin(), kept.end());
    kept.erase(std::unique(kept.begin(), kept.end()), kept.end());
  }
}

class Backend {
 public:
  virtual ~Backend() = default;
  virtual std::string_view name() const = 0;

  // One update of every unit (U1): apply pending writes, state machines, sampling, blending,
  // hierarchy, skinning; fills `fired` with what happened. dt >= 0 seconds.
  virtual void tick(WorldData& world, float dt) = 0;

  // tick() in two halves, so the host can work while a device computes the tick (double
  // buffering): begin_tick() takes the pending writes of this tick and starts it; the host may
  // queue writes for the next tick meanwhile; finish_tick() completes it and brings its results
  // into `world` (until then `world` holds the last completed tick). Every begin_tick() is
  // followed by one finish_tick() before anything else touches the backend. The default runs
  // the whole tick in begin_tick().
  virtual void begin_tick(WorldData& world, float dt) { tick(world, dt); }
  virtual void finish_tick(WorldData& /*world*/) {}

  // Called after a rig was added (and, by default, after units were created or destroyed), and
  // before the first tick after a switch to this backend, so a backend holding copies (the GPU)
  // can resynchronise.
  virtual void on_world_changed(WorldData& /*world*/) {}

  // Units created or destroyed on a live world (World::create_unit / destroy_unit). By default
  // the world is synced before (before_units_change) and rebuilt after (on_world_changed); a
  // backend holding copies may instead apply the edit to them itself: before_units_change then
  // only finishes a tick in flight, and the two calls after the edit say what changed.
  // units_after: rig `rig`'s unit count once the edit is made (one more for a creation).
  virtual void before_units_change(WorldData& world, std::uint32_t /*rig*/, std::uint32_t /*units_after*/) {
    sync_to_world(world);
  }
  // Slots [first, first + count) of rig `rig` are new units; WorldData holds their initial state.
  virtual void on_units_created(WorldData& world, std::uint32_t /*rig*/, std::uint32_t /*first*/,
                                std::uint32_t /*count*/) {
    on_world_changed(world);
  }
  // The unit at `slot` of rig `rig` was destroyed and the rig's last unit (at `last`, now its unit
  // count) moved into its slot; slot == last: the last unit was destroyed, nothing moved.
  virtual void on_unit_destroyed(WorldData& world, std::uint32_t /*rig*/, std::uint32_t /*slot*/,
                                 std::uint32_t /*last*/) {
    on_world_changed(world);
  }

  // The slots of rig `rig` whose poses (local, model, skinning, float curves) the host reads after
  // each tick from now on: the units a client streams; duplicates count once, slots beyond the
  // rig's units are ignored. A backend may then bring only these units' poses into WorldData each
  // tick (VulkanBackend with Readback::kEvents reads back only theirs; where a rig's poses are
  // memoryless, both backends evaluate only theirs), and the others' at sync_to_world. By default
  // every unit's poses are exact after every tick.
  virtual void subscribe(std::uint32_t /*rig*/, std::span<const std::uint32_t> /*slots*/) {}

  // Writes back into `world` every piece of unit state the backend keeps only in its own copies
  // (the GPU's layer states, parameters, poses), so WorldData is complete; a tick in flight is
  // finished first. Called before a rig is added, before the world switches to another backend,
  // on World::sync(), and by the default before_units_change.
  virtual void sync_to_world(WorldData& /*world*/) {}
};

}  // namespace posecast
