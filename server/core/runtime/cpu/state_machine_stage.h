// State-machine stage of the CPU tick (pipeline steps 1, 2 and 6): parameters, layer state
// machines (spec §4–§10), blend-tree weights (§13), the contributor list per unit and layer,
// trigger consumption (P4, P7) and fired events (§12, state enter/exit).
#pragma once

#include <cstdint>
#include <vector>

#include "core/runtime/world_data.h"

namespace posecast::cpu {

// Applies r.pending_writes in order (last write wins, P8) and clears the queue. Serial.
void apply_pending_writes(RigInstances& r);

// Puts a new unit's runtime state in place: parameters at defaults, layer weights at their
// defaults, no state entered yet (the first tick enters the root machine, SM7).
void init_unit(RigInstances& r, std::uint32_t slot);

// Updates units [begin, end): U2 for every layer, then clears consumed triggers (P7).
// Writes r.contributors / r.pose_requests for those units and appends fired events to `fired`
// in E6 order (units ascending). Safe to run concurrently on disjoint ranges.
void update_state_machines(RigInstances& r, std::uint32_t begin, std::uint32_t end, float dt,
                           std::vector<baked::FiredEvent>& fired);

}  // namespace posecast::cpu
