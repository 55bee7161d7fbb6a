// WorldData: every unit's inputs, runtime state and outputs, in flat arrays grouped by rig.
// The World owns it; a Backend reads and writes it during tick(). Switching backends moves
// nothing but this data, so a world continues exactly where it was.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/bake/baked_layout.h"
#include "core/bake/baked_rig.h"

namespace posecast {

// A parameter write queued by the host, applied at the start of the next tick (P8, U1).
struct ParameterWrite {
  std::uint32_t slot;       // unit slot within the rig
  std::uint32_t parameter;  // parameter index
  std::uint32_t bits;       // value word (see BakedParameter)
};

// A layer weight write queued by the host (applied with the parameter writes).
struct LayerWeightWrite {
  std::uint32_t slot;
  std::uint32_t layer;
  float weight;
};

// All units of one rig. Arrays are indexed by slot (0..unit_count-1), dense: destroying a unit
// moves the last unit into its slot.
struct RigInstances {
  std::shared_ptr<const BakedRig> rig;
  std::uint32_t unit_count = 0;
  // Units World::reserve_units made room for: a backend's copies may size for as many.
  std::uint32_t reserved_units = 0;

  // Inputs
  std::vector<std::uint32_t> params;             // unit_count * parameter_count words
  std::vector<ParameterWrite> pending_writes;    // applied at the start of tick, in order
  std::vector<LayerWeightWrite> pending_layer_weights;  // applied at the start of tick, in order
  std::vector<baked::Mat3x4> root_transforms;    // unit_count; world placement of each unit

  // Runtime state
  std::vector<baked::LayerState> layer_states;   // unit_count * layer_count
  std::vector<baked::PoseTransform> frozen_poses;// unit_count * layer_count * joint_count (if needed)

  // Per-tick intermediates (sized once; never allocated in tick)
  std::vector<baked::Contributor> contributors;  // unit_count * rig->contributors_per_unit
  std::vector<baked::LayerPoseRequest> pose_requests;  // unit_count * layer_count
  std::vector<std::uint32_t> consumed_triggers;  // scratch, unit_count * parameter_count words

  // Outputs
  std::vector<baked::PoseTransform> local_poses; // unit_count * joint_count; persists (L6 layer 0)
  std::vector<baked::Mat3x4> model_poses;        // unit_count * joint_count, model space
  std::vector<baked::Mat3x4> skinning;           // unit_count * joint_count, model * inverse bind
  std::vector<baked::FiredEvent> fired;          // events of the last tick (unit = slot)
  std::vector<float> float_curves;               // unit_count * float curve count (K: m_FloatCurves)

  std::uint32_t parameter_count() const { return static_cast<std::uint32_t>(rig->parameters.size()); }
  std::uint32_t layer_count() const { return static_cast<std::uint32_t>(rig->layers.size()); }
  std::uint32_t joint_count() const { return rig->joint_count(); }
};

struct WorldData {
  std::vector<RigInstances> rigs;
  std::uint64_t tick = 0;  // number of completed ticks
};

}  // namespace posecast
