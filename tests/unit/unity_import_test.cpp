// Hand-written minimal Unity assets (tests/data/unity/basic/Assets) covering every class and
// field of spec §16: cross-file guids, an external blend-tree .asset, FBX clips, a stripped
// document, unreferenced objects, synced layers, masks, Euler curves, stepped and weighted keys.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "core/import/unity/unity_clip.h"
#include "core/import/unity/unity_import.h"
#include "test_paths.h"

namespace posecast {
namespace {

std::string hero() { return test::data_path("unity/basic/Assets/Hero.controller"); }

UnityImport import_hero() {
  UnityImport u;
  Diagnostics d;
  EXPECT_TRUE(import_unity_controller(hero(), "", {}, u, d)) << d.to_string();
  return u;
}

bool has_ignored(const UnityImport& u, const std::string& part) {
  return std::any_of(u.ignored.begin(), u.ignored.end(),
                     [&](const std::string& s) { return s.find(part) != std::string::npos; });
}

const Clip* find_clip(const UnityImport& u, const std::string& name) {
  for (const Clip& c : u.clips)
    if (c.name == name) return &c;
  return nullptr;
}

TEST(UnityImport, P1_P2_ParametersWithTypesAndDefaults) {
  const UnityImport u = import_hero();
  const Controller& c = u.controller;
  EXPECT_EQ(c.name, "Hero");
  ASSERT_EQ(c.parameters.size(), 9u);
  EXPECT_EQ(c.parameters[0].type, ParameterType::kFloat);
  EXPECT_EQ(c.parameters[0].default_float, 0.5f);
  EXPECT_EQ(c.parameters[2].type, ParameterType::kInt);
  EXPECT_EQ(c.parameters[2].default_int, 2);
  EXPECT_EQ(c.parameters[3].type, ParameterType::kBool);
  EXPECT_TRUE(c.parameters[3].default_bool);
  EXPECT_EQ(c.parameters[4].type, ParameterType::kTrigger);
  EXPECT_FALSE(c.parameters[4].default_bool);
}

TEST(UnityImport, StatesAndTheirFields) {
  const UnityImport u = import_hero();
  const Layer& base = u.controller.layers.at(0);
  const StateMachine& root = base.state_machine;
  EXPECT_EQ(root.name, "Base");
  ASSERT_EQ(root.states.size(), 3u);
  EXPECT_EQ(root.default_state, "Idle");
  const State& idle = root.states[0];
  EXPECT_EQ(idle.name, "Idle");
  EXPECT_EQ(idle.motion.clip, "Idle");
  EXPECT_EQ(idle.speed_parameter, "SpeedMul");          // S1
  EXPECT_EQ(idle.cycle_offset_parameter, "Offset");     // S6
  EXPECT_FLOAT_EQ(idle.cycle_offset, 0.1f);
  EXPECT_EQ(idle.time_parameter, "");                   // m_TimeParameterActive: 0
  EXPECT_EQ(idle.tag, "rest");
  EXPECT_TRUE(idle.write_defaults);
  const State& move = root.states[1];
  EXPECT_EQ(move.speed, 1.5f);
  EXPECT_EQ(move.speed_parameter, "");  // inactive although m_SpeedParameter is set
  EXPECT_FALSE(root.states[2].write_defaults);          // L6
  const State& recover = root.machines.at(0).states.at(1);
  EXPECT_EQ(recover.name, "Recover");
  EXPECT_EQ(recover.time_parameter, "Time");            // S5
  EXPECT_TRUE(recover.motion.empty());
}

TEST(UnityImport, T1_T2_TransitionsKeepOrderTimingAndFlags) {
  const UnityImport u = import_hero();
  const StateMachine& root = u.controller.layers[0].state_machine;
  const State& idle = root.states[0];
  ASSERT_EQ(idle.transitions.size(), 2u);
  const StateTransition& to_move = idle.transitions[0];
  EXPECT_EQ(to_move.target.kind, TransitionTarget::Kind::kState);
  EXPECT_EQ(to_move.target.path, "Move");
  ASSERT_EQ(to_move.conditions.size(), 1u);
  EXPECT_EQ(to_move.conditions[0].mode, ConditionMode::kGreater);
  EXPECT_FLOAT_EQ(to_move.conditions[0].threshold, 0.1f);
  EXPECT_FALSE(to_move.has_fixed_duration);  // TT1 normalized
  EXPECT_FLOAT_EQ(to_move.duration, 0.25f);
  EXPECT_FLOAT_EQ(to_move.offset, 0.1f);
  EXPECT_FALSE(to_move.has_exit_time);
  const StateTransition& self = idle.transitions[1];
  EXPECT_EQ(self.target.path, "Idle");  // T8
  EXPECT_TRUE(self.solo);
  EXPECT_TRUE(self.has_exit_time);
  EXPECT_FLOAT_EQ(self.exit_time, 0.9f);
  EXPECT_TRUE(self.conditions.empty());
  EXPECT_EQ(root.states[1].transitions[0].conditions[0].mode, ConditionMode::kLess);
  EXPECT_EQ(root.states[1].transitions[0].interruption_source, InterruptionSource::kDestination);
  // Any State on the root (T3, T4, I1, I3).
  ASSERT_EQ(root.any_state_transitions.size(), 2u);
  const StateTransition& any = root.any_state_transitions[0];
  EXPECT_EQ(any.name, "to combat");
  EXPECT_EQ(any.target.kind, TransitionTarget::Kind::kStateMachine);
  EXPECT_EQ(any.target.path, "Combat");
  EXPECT_FALSE(any.can_transition_to_self);
  EXPECT_EQ(any.interruption_source, InterruptionSource::kSourceThenDestination);
  EXPECT_FALSE(any.ordered_interruption);
  EXPECT_EQ(any.conditions[0].mode, ConditionMode::kIf);
  EXPECT_TRUE(root.any_state_transitions[1].mute);
}

TEST(UnityImport, SM1_SM2_SM6_ChildMachineEntryExitAndCrossMachineTargets) {
  const UnityImport u = import_hero();
  const StateMachine& root = u.controller.layers[0].state_machine;
  ASSERT_EQ(root.machines.size(), 1u);
  const StateMachine& combat = root.machines[0];
  EXPECT_EQ(combat.name, "Combat");
  EXPECT_EQ(combat.default_state, "Slash");
  ASSERT_EQ(combat.entry_transitions.size(), 1u);
  EXPECT_EQ(combat.entry_transitions[0].conditions[0].mode, ConditionMode::kEquals);
  EXPECT_FLOAT_EQ(combat.entry_transitions[0].conditions[0].threshold, 2.0f);
  EXPECT_EQ(combat.entry_transitions[0].target.path, "Combat/Recover");
  ASSERT_EQ(root.exit_routing.size(), 1u);
  ASSERT_EQ(root.exit_routing[0].size(), 1u);
  EXPECT_EQ(root.exit_routing[0][0].target.path, "Idle");
  EXPECT_TRUE(combat.exit_routing.empty());
  const State& slash = combat.states[0];
  ASSERT_EQ(slash.transitions.size(), 2u);
  EXPECT_EQ(slash.transitions[0].target.kind, TransitionTarget::Kind::kExit);
  EXPECT_EQ(slash.transitions[1].conditions[0].mode, ConditionMode::kNotEqual);
  EXPECT_EQ(slash.transitions[1].interruption_source, InterruptionSource::kDestinationThenSource);
  const State& recover = combat.states[1];
  EXPECT_EQ(recover.transitions[0].target.path, "Idle");  // a root state from inside Combat
  EXPECT_EQ(recover.transitions[0].interruption_source, InterruptionSource::kSource);
  // T3: Any State list of a child machine is kept as it is but reported as ignored.
  EXPECT_EQ(combat.any_state_transitions.size(), 1u);
  EXPECT_TRUE(has_ignored(u, "Base/Combat m_AnyStateTransitions"));
  EXPECT_TRUE(has_ignored(u, "Base/Combat m_StateMachineBehaviours"));
}

TEST(UnityImport, B7_BlendTreesEmbeddedExternalNestedAndDirect) {
  const UnityImport u = import_hero();
  const StateMachine& root = u.controller.layers[0].state_machine;
  // External .asset (guid), 2D freeform cartesian.
  ASSERT_TRUE(root.states[1].motion.tree);
  const BlendTree& loco = *root.states[1].motion.tree;
  EXPECT_EQ(loco.name, "Locomotion");
  EXPECT_EQ(loco.type, BlendTreeType::kFreeformCartesian2D);
  EXPECT_EQ(loco.parameter, "Speed");
  EXPECT_EQ(loco.parameter_y, "Turn");
  ASSERT_EQ(loco.children.size(), 3u);
  EXPECT_EQ(loco.children[0].motion.clip, "Idle");
  EXPECT_EQ(loco.children[1].motion.clip, "Lean");
  EXPECT_EQ(loco.children[1].position_y, 1.0f);
  EXPECT_EQ(loco.children[1].time_scale, -1.0f);
  EXPECT_EQ(loco.children[1].cycle_offset, 0.25f);
  EXPECT_EQ(loco.children[1].threshold, 0.7f);
  EXPECT_EQ(loco.children[2].position_x, 1.0f);
  // Nested 1D tree in the same .asset, with an FBX clip named by the model's .meta.
  ASSERT_TRUE(loco.children[2].motion.tree);
  const BlendTree& inner = *loco.children[2].motion.tree;
  EXPECT_EQ(inner.type, BlendTreeType::kSimple1D);
  EXPECT_EQ(inner.parameter, "Turn");
  EXPECT_EQ(inner.parameter_y, "");
  EXPECT_EQ(inner.children[0].motion.clip, "Kick");
  EXPECT_EQ(inner.children[0].threshold, -1.0f);
  EXPECT_EQ(inner.children[1].time_scale, 2.0f);
  // Embedded Direct tree.
  ASSERT_TRUE(root.states[2].motion.tree);
  const BlendTree& punches = *root.states[2].motion.tree;
  EXPECT_EQ(punches.type, BlendTreeType::kDirect);
  EXPECT_TRUE(punches.normalized_blend_values);
  EXPECT_EQ(punches.parameter, "");  // stale on Direct trees
  EXPECT_EQ(punches.children[0].direct_parameter, "PunchWeight");
  EXPECT_EQ(punches.children[1].direct_parameter, "Speed");
  EXPECT_EQ(punches.children[0].motion.clip, "Punch");
}

TEST(UnityImport, L5_L7_L8_LayersMasksAndSyncedLayers) {
  const UnityImport u = import_hero();
  ASSERT_EQ(u.controller.layers.size(), 3u);
  const Layer& upper = u.controller.layers[1];
  EXPECT_EQ(upper.blending, LayerBlending::kAdditive);
  EXPECT_EQ(upper.default_weight, 0.5f);
  ASSERT_TRUE(upper.mask.has_value());
  EXPECT_EQ(upper.mask->name, "UpperBody");
  ASSERT_EQ(upper.mask->joints.size(), 4u);
  EXPECT_EQ(upper.mask->joints[0].joint, "Root");
  EXPECT_EQ(upper.mask->joints[0].weight, 0.0f);
  EXPECT_EQ(upper.mask->joints[2].joint, "Spine");
  EXPECT_EQ(upper.mask->joints[2].weight, 1.0f);
  EXPECT_EQ(upper.mask->joints[3].weight, 0.5f);
  EXPECT_EQ(upper.mask->default_weight, 0.0f);
  EXPECT_TRUE(upper.state_machine.exit_routing.empty());  // `m_StateMachineTransitions: {}`
  EXPECT_TRUE(has_ignored(u, "m_IKPass"));
  EXPECT_TRUE(has_ignored(u, "humanoid body-part"));
  const Layer& synced = u.controller.layers[2];
  EXPECT_EQ(synced.synced_layer_index, 0);
  EXPECT_TRUE(synced.synced_affects_timing);
  ASSERT_EQ(synced.synced_motions.size(), 1u);
  EXPECT_EQ(synced.synced_motions[0].state_path, "Idle");
  EXPECT_EQ(synced.synced_motions[0].motion.clip, "Lean");
}

TEST(UnityImport, ClipsFollowedOnceAndUnresolvedFbxClipsNamed) {
  const UnityImport u = import_hero();
  ASSERT_EQ(u.clips.size(), 2u);  // Idle and Lean, each read once however often referenced
  ASSERT_NE(find_clip(u, "Idle"), nullptr);
  ASSERT_NE(find_clip(u, "Lean"), nullptr);
  ASSERT_EQ(u.unresolved.size(), 3u);
  std::vector<std::string> names;
  for (const auto& c : u.unresolved) names.push_back(c.name);
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"Kick", "Punch", "Slash"}));
  for (const auto& c : u.unresolved) {
    if (c.name == "Punch") {
      EXPECT_EQ(c.guid, "66666666666666666666666666666666");
      EXPECT_EQ(c.file_id, -203655887218126122LL);
      EXPECT_NE(c.source.find("Models/Hero.fbx"), std::string::npos);
      EXPECT_EQ(c.used_by, std::vector<std::string>{"Attack[0]"});
    }
    if (c.name == "Slash") {
      EXPECT_EQ(c.source, "");  // guid not in the folder: named after the state
      EXPECT_EQ(c.used_by, std::vector<std::string>{"Combat/Slash"});
    }
  }
  // Leftovers (orphan state + transition, stripped stub, behaviour, orphan tree) are not followed.
  EXPECT_TRUE(has_ignored(u, "not referenced by the controller"));
  for (const Clip& c : u.clips) EXPECT_NE(c.name, "Orphan");
}

TEST(UnityImport, BindUnresolvedClipsByNameAndMapping) {
  UnityImport u = import_hero();
  std::map<std::string, std::string> mapping{{"Kick", "kick_gltf"},
                                             {"99999999999999999999999999999999:4300000", "slash_gltf"}};
  bind_unresolved_clips(u.controller, u.unresolved, mapping, {"Punch", "kick_gltf", "slash_gltf", "Idle", "Lean"});
  EXPECT_TRUE(u.unresolved.empty());
  const StateMachine& root = u.controller.layers[0].state_machine;
  EXPECT_EQ(root.states[1].motion.tree->children[2].motion.tree->children[0].motion.clip, "kick_gltf");
  EXPECT_EQ(root.machines[0].states[0].motion.clip, "slash_gltf");
  EXPECT_EQ(root.states[2].motion.tree->children[0].motion.clip, "Punch");
  // A mapping to a clip that is not available leaves the clip unresolved.
  UnityImport v = import_hero();
  bind_unresolved_clips(v.controller, v.unresolved, {{"Kick", "nope"}}, {});
  EXPECT_EQ(v.unresolved.size(), 3u);
}

TEST(UnityImport, K1_K3_K5_K9_E1_ClipCurvesSettingsAndEvents) {
  const UnityImport u = import_hero();
  const Clip& c = *find_clip(u, "Idle");
  EXPECT_FLOAT_EQ(c.start_time, 0.1f);
  EXPECT_FLOAT_EQ(c.duration, 1.0f);
  EXPECT_TRUE(c.loop);
  EXPECT_FLOAT_EQ(c.cycle_offset, 0.5f);
  EXPECT_EQ(c.sample_rate, 24.0f);
  ASSERT_TRUE(c.additive_reference_clip.has_value());
  EXPECT_EQ(*c.additive_reference_clip, "Lean");  // L5, cross-file
  EXPECT_FLOAT_EQ(c.additive_reference_time, 0.2f);
  ASSERT_EQ(c.tracks.size(), 3u);
  EXPECT_EQ(u.track_paths.at("Idle"), (std::vector<std::string>{"Root/Hips", "Root", "Root/Hips/Spine"}));
  const JointTrack& hips = c.tracks[0];
  EXPECT_EQ(hips.joint_name, "Hips");  // last path component
  ASSERT_EQ(hips.rotation.keys.size(), 3u);
  EXPECT_EQ(hips.rotation.interpolation, Interpolation::kHermite);
  EXPECT_TRUE(std::isinf(hips.rotation.keys[0].out_tangent.x));  // K3 stepped
  EXPECT_GT(hips.rotation.keys[0].out_tangent.x, 0.0f);
  EXPECT_TRUE(std::isinf(hips.rotation.keys[1].in_tangent.w));
  EXPECT_LT(hips.rotation.keys[1].in_tangent.w, 0.0f);
  const Key& wk = hips.rotation.keys[1];  // K5 weighted
  EXPECT_EQ(wk.weighted_mode, 3);
  EXPECT_FLOAT_EQ(wk.in_weight.y, 0.25f);
  EXPECT_FLOAT_EQ(wk.in_weight.w, 0.1f);
  EXPECT_FLOAT_EQ(wk.out_weight.x, 0.5f);
  EXPECT_FLOAT_EQ(wk.out_weight.y, 0.75f);
  EXPECT_FLOAT_EQ(wk.out_tangent.y, 0.5f);
  EXPECT_FLOAT_EQ(wk.value.y, 0.70710677f);
  const Key& old = hips.rotation.keys[2];  // serializedVersion 2 key: default weights
  EXPECT_EQ(old.weighted_mode, 0);
  EXPECT_FLOAT_EQ(old.in_weight.x, 1.0f / 3.0f);
  EXPECT_EQ(c.tracks[1].joint_name, "Root");
  ASSERT_EQ(c.tracks[1].translation.keys.size(), 2u);
  EXPECT_FLOAT_EQ(c.tracks[1].translation.keys[0].out_tangent.z, -2.0f);
  EXPECT_EQ(c.tracks[2].joint_name, "Spine");
  EXPECT_EQ(c.tracks[2].scale.keys.size(), 1u);
  // Float curves are named "path/attribute" (K10: m_EditorCurves are not read).
  ASSERT_EQ(c.float_curves.size(), 2u);
  EXPECT_EQ(c.float_curves[0].name, "Root/Hips/Spine/Chest/Head/blendShape.Smile");
  EXPECT_EQ(c.float_curves[0].curve.keys[1].weighted_mode, 1);
  EXPECT_FLOAT_EQ(c.float_curves[0].curve.keys[1].in_weight.x, 0.6f);
  EXPECT_FLOAT_EQ(c.float_curves[0].curve.keys[1].value.x, 100.0f);
  EXPECT_EQ(c.float_curves[1].name, "MotionSpeed");
  // Events, sorted by time.
  ASSERT_EQ(c.events.size(), 2u);
  EXPECT_EQ(c.events[0].name, "Breathe");
  EXPECT_EQ(c.events[1].name, "FootDown");
  EXPECT_FLOAT_EQ(c.events[1].time, 0.75f);
  EXPECT_EQ(c.events[1].int_value, 2);
  EXPECT_EQ(c.events[1].float_value, 0.5f);
  EXPECT_EQ(c.events[1].string_value, "left");
  EXPECT_TRUE(has_ignored(u, "m_PPtrCurves"));
  EXPECT_TRUE(has_ignored(u, "m_LoopBlend"));
}

}  // namespace
}  // namespace posecast
