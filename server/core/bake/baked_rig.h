// BakedRig: the immutable, flat, index-addressed runtime form of a Rig. Both backends read only
// this (the Vulkan backend uploads these vectors as storage buffers unchanged).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/asset/rig.h"
#include "core/base/diagnostics.h"
#include "core/bake/baked_layout.h"

namespace posecast {

struct BakedRig {
  std::string name;

  // Skeleton
  std::vector<baked::BakedJoint> joints;      // parents before children
  std::vector<baked::Mat3x4> inverse_bind;    // per joint
  std::vector<std::string> joint_names;

  // Clips
  std::vector<baked::BakedClip> clips;
  std::vector<baked::BakedChannel> channels;
  std::vector<baked::BakedTimeGroup> time_groups;
  std::vector<float> key_times;
  std::vector<float> key_inv_dt;               // 1/(t[k+1]-t[k]), 0 for the last key and jumps
  std::vector<std::uint32_t> buckets;
  std::vector<float> coeffs;
  std::vector<baked::BakedEvent> events;
  std::vector<baked::PoseTransform> reference_poses;
  // Rig-wide float curve slots (unique names, first-seen order). Every clip has float_curve_count
  // = float_curve_names.size() float channels, slot i naming float_curve_names[i]; a clip that
  // does not animate slot i holds a CONSTANT 0 without CHANNEL_FLAG_ANIMATED.
  std::vector<std::string> float_curve_names;

  // Controller
  std::vector<baked::BakedParameter> parameters;
  std::vector<std::string> parameter_names;
  std::vector<baked::BakedCondition> conditions;
  std::vector<baked::BakedTransition> transitions;
  std::vector<baked::BakedRouting> routings;
  std::vector<baked::BakedState> states;
  std::vector<baked::BakedMachine> machines;
  std::vector<baked::BakedLayer> layers;
  std::vector<baked::BakedBlendNode> blend_nodes;
  std::vector<baked::BakedBlendChild> blend_children;
  std::vector<float> mask_weights;              // joint_count floats per mask
  std::vector<std::uint32_t> synced_motions;    // (motion_kind, motion_index) pairs

  // Host-side string table (names of clips, states, events, transitions...).
  std::vector<std::string> strings;

  // Derived sizes.
  std::uint32_t joint_count() const { return static_cast<std::uint32_t>(joints.size()); }
  std::uint32_t contributors_per_unit = 0;  // sum of layers' max_contributors
  bool needs_frozen_pose = false;           // some transition can be interrupted (I6)

  const std::string& string(std::uint32_t id) const { return strings.at(id); }
  int find_parameter(const std::string& name) const;  // -1 if absent
  int find_clip(const std::string& name) const;
  int find_state(const std::string& full_path) const;
};

// Whether every tick's local poses are a function of that tick's contributors alone, so that no
// later tick reads them (L6 never passes last tick's pose through): one override layer without
// mask or frozen poses (I6), whose every state writes defaults (L6) and has a motion that yields
// a leaf of nonzero weight at every parameter value: a clip, or a 1D blend tree (B10-B12: the
// weights of the bracketing children sum to 1) of such motions. Empty states, 2D and direct
// trees can leave the layer without a contributor (then last tick's pose passes through).
// The Vulkan backend then stores only the poses the host reads (GpuPoseEvaluator).
bool local_poses_memoryless(const BakedRig& rig);

// Bakes a validated rig. Errors (e.g. a clip the controller names but the rig lacks) go to diag
// and return nullptr; nothing partial is returned.
std::shared_ptr<const BakedRig> bake_rig(const Rig& rig, Diagnostics& diag);

}  // namespace posecast
