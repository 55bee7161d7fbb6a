// The real controllers of Unity's open project 1 (../shared/assets/unity/open-project-1) import
// with their structure intact (spec §16; issue 5).
#include <gtest/gtest.h>

#include <algorithm>

#include "core/import/unity/unity_import.h"
#include "test_paths.h"

namespace posecast {
namespace {

std::string asset(const std::string& name) { return test::shared_path("assets/unity/open-project-1/" + name); }

const State* find_state(const StateMachine& sm, const std::string& name) {
  for (const State& s : sm.states)
    if (s.name == name) return &s;
  return nullptr;
}
const StateMachine* find_machine(const StateMachine& sm, const std::string& name) {
  for (const StateMachine& m : sm.machines)
    if (m.name == name) return &m;
  return nullptr;
}
const UnityUnresolvedClip* find_unresolved(const UnityImport& u, const std::string& name) {
  for (const auto& c : u.unresolved)
    if (c.name == name) return &c;
  return nullptr;
}

UnityImport import_ok(const std::string& file) {
  UnityImport u;
  Diagnostics d;
  EXPECT_TRUE(import_unity_controller(asset(file), "", {}, u, d)) << d.to_string();
  return u;
}

TEST(UnityReal, PigChefLayersParametersAndMask) {
  const UnityImport u = import_ok("PigChef.controller");
  const Controller& c = u.controller;
  EXPECT_EQ(c.name, "PigChef");
  ASSERT_EQ(c.parameters.size(), 10u);
  EXPECT_EQ(c.parameters[0].name, "IsWalking");
  EXPECT_EQ(c.parameters[0].type, ParameterType::kBool);
  EXPECT_EQ(c.parameters[5].name, "PickUp");
  EXPECT_EQ(c.parameters[5].type, ParameterType::kTrigger);
  EXPECT_EQ(c.parameters[6].type, ParameterType::kFloat);
  EXPECT_EQ(c.parameters[7].name, "RandomIdle");
  EXPECT_EQ(c.parameters[7].type, ParameterType::kInt);
  ASSERT_EQ(c.layers.size(), 2u);
  EXPECT_EQ(c.layers[0].name, "Base Layer");
  EXPECT_FALSE(c.layers[0].mask.has_value());
  EXPECT_EQ(c.layers[1].name, "Upper-body attack");
  EXPECT_EQ(c.layers[1].default_weight, 1.0f);
  EXPECT_EQ(c.layers[1].blending, LayerBlending::kOverride);
  ASSERT_TRUE(c.layers[1].mask.has_value());
  const AvatarMask& m = *c.layers[1].mask;
  EXPECT_EQ(m.name, "PigChef attack avatar mask");
  EXPECT_EQ(m.default_weight, 0.0f);
  auto weight = [&](const std::string& j) {
    for (const auto& e : m.joints)
      if (e.joint == j) return e.weight;
    return -1.0f;
  };
  EXPECT_EQ(weight("Hips"), 0.0f);
  EXPECT_EQ(weight("LeftUpLeg"), 0.0f);
  EXPECT_EQ(weight("LeftLeg"), 1.0f);
  EXPECT_EQ(weight("Spine"), 1.0f);
  EXPECT_EQ(weight("Head"), 1.0f);
  EXPECT_EQ(weight(""), -1.0f);  // the root element is not a joint
}

TEST(UnityReal, PigChefBaseLayerSubMachineEntryAndExit) {
  const UnityImport u = import_ok("PigChef.controller");
  const StateMachine& root = u.controller.layers[0].state_machine;
  ASSERT_EQ(root.states.size(), 7u);
  EXPECT_EQ(root.states[0].name, "Jump");
  EXPECT_EQ(root.default_state, "Idle(s)/Idle2_withStaff");
  ASSERT_EQ(root.machines.size(), 1u);
  const StateMachine& idles = root.machines[0];
  EXPECT_EQ(idles.name, "Idle(s)");
  ASSERT_EQ(idles.states.size(), 2u);
  EXPECT_EQ(idles.default_state, "Idle_withStaff");
  // SM1: entry transitions with int Equals on RandomIdle.
  ASSERT_EQ(idles.entry_transitions.size(), 2u);
  const RoutingTransition& e0 = idles.entry_transitions[0];
  ASSERT_EQ(e0.conditions.size(), 1u);
  EXPECT_EQ(e0.conditions[0].mode, ConditionMode::kEquals);
  EXPECT_EQ(e0.conditions[0].parameter, "RandomIdle");
  EXPECT_EQ(e0.conditions[0].threshold, 0.0f);
  EXPECT_EQ(e0.target.kind, TransitionTarget::Kind::kState);
  EXPECT_EQ(e0.target.path, "Idle(s)/Idle_withStaff");
  EXPECT_EQ(idles.entry_transitions[1].conditions[0].threshold, 1.0f);
  EXPECT_EQ(idles.entry_transitions[1].target.path, "Idle(s)/Idle2_withStaff");
  // SM2: the Idle(s) node's routing when it exits, in order.
  ASSERT_EQ(root.exit_routing.size(), 1u);
  ASSERT_EQ(root.exit_routing[0].size(), 4u);
  EXPECT_EQ(root.exit_routing[0][0].target.path, "Walk");
  EXPECT_EQ(root.exit_routing[0][1].target.path, "Jump");
  EXPECT_EQ(root.exit_routing[0][2].target.path, "Talk");
  EXPECT_EQ(root.exit_routing[0][3].target.path, "Collect");
  EXPECT_EQ(root.exit_routing[0][3].conditions[0].parameter, "PickUp");
  // Exit transitions out of the sub-machine's states.
  const State* idle2 = find_state(idles, "Idle2_withStaff");
  ASSERT_NE(idle2, nullptr);
  ASSERT_EQ(idle2->transitions.size(), 5u);
  EXPECT_EQ(idle2->transitions[0].target.kind, TransitionTarget::Kind::kExit);
  EXPECT_EQ(idle2->transitions[0].conditions[0].parameter, "IsWalking");
  EXPECT_EQ(idle2->transitions[4].target.path, "Idle(s)/Idle_withStaff");
  EXPECT_TRUE(idle2->transitions[4].has_exit_time);
  EXPECT_TRUE(idle2->transitions[4].conditions.empty());
  // Transitions into the machine go through its Entry.
  const State* walk = find_state(root, "Walk");
  ASSERT_NE(walk, nullptr);
  ASSERT_EQ(walk->transitions.size(), 4u);
  EXPECT_EQ(walk->transitions[3].target.kind, TransitionTarget::Kind::kStateMachine);
  EXPECT_EQ(walk->transitions[3].target.path, "Idle(s)");
  // Any State on the root: ReceiveHit -> Surprised.
  ASSERT_EQ(root.any_state_transitions.size(), 1u);
  EXPECT_EQ(root.any_state_transitions[0].target.path, "Surprised");
  EXPECT_EQ(root.any_state_transitions[0].conditions[0].parameter, "ReceiveHit");
  EXPECT_TRUE(root.any_state_transitions[0].can_transition_to_self);
}

TEST(UnityReal, PigChefStatesBlendTreeAndTimings) {
  const UnityImport u = import_ok("PigChef.controller");
  const StateMachine& root = u.controller.layers[0].state_machine;
  const State* walk = find_state(root, "Walk");
  ASSERT_NE(walk, nullptr);
  ASSERT_TRUE(walk->motion.tree);
  const BlendTree& t = *walk->motion.tree;
  EXPECT_EQ(t.type, BlendTreeType::kSimple1D);
  EXPECT_EQ(t.parameter, "MovingSpeed");
  EXPECT_EQ(t.parameter_y, "");  // stale m_BlendParameterY dropped (B7)
  ASSERT_EQ(t.children.size(), 3u);
  EXPECT_EQ(t.children[0].threshold, 0.0f);
  EXPECT_EQ(t.children[1].threshold, 0.5f);
  EXPECT_EQ(t.children[2].threshold, 1.0f);
  EXPECT_EQ(t.children[0].time_scale, 0.5f);
  EXPECT_EQ(t.children[1].time_scale, 1.2f);
  EXPECT_EQ(t.children[0].direct_parameter, "");  // stale (B7)
  // Two children use the same missing .anim: one unresolved clip.
  EXPECT_EQ(t.children[0].motion.clip, t.children[1].motion.clip);
  EXPECT_NE(t.children[0].motion.clip, t.children[2].motion.clip);
  const State* surprised = find_state(root, "Surprised");
  ASSERT_NE(surprised, nullptr);
  EXPECT_EQ(surprised->speed, 2.0f);
  EXPECT_EQ(surprised->speed_parameter, "");  // m_SpeedParameterActive: 0
  EXPECT_EQ(surprised->time_parameter, "");
  // Exit time with a condition (Surprised -> Idle(s): IfNot IsSurprised, exit 0.905).
  ASSERT_EQ(surprised->transitions.size(), 2u);
  const StateTransition& s1 = surprised->transitions[1];
  EXPECT_TRUE(s1.has_exit_time);
  EXPECT_FLOAT_EQ(s1.exit_time, 0.9050633f);
  EXPECT_EQ(s1.conditions[0].mode, ConditionMode::kIfNot);
  EXPECT_EQ(s1.target.kind, TransitionTarget::Kind::kStateMachine);
  EXPECT_TRUE(s1.has_fixed_duration);
  EXPECT_FLOAT_EQ(s1.duration, 0.1f);

  const StateMachine& upper = u.controller.layers[1].state_machine;
  EXPECT_EQ(upper.default_state, "DoNothing");
  const State* nothing = find_state(upper, "DoNothing");
  ASSERT_NE(nothing, nullptr);
  EXPECT_TRUE(nothing->motion.empty());
  ASSERT_EQ(upper.any_state_transitions.size(), 1u);
  EXPECT_FALSE(upper.any_state_transitions[0].can_transition_to_self);  // T4
  EXPECT_EQ(upper.any_state_transitions[0].target.path, "DoNothing");
  ASSERT_EQ(nothing->transitions.size(), 1u);
  EXPECT_EQ(nothing->transitions[0].target.path, "CaneHit(s)/CaneHit");
  EXPECT_EQ(nothing->transitions[0].conditions.size(), 3u);
  const StateMachine* canes = find_machine(upper, "CaneHit(s)");
  ASSERT_NE(canes, nullptr);
  const State* cane = find_state(*canes, "CaneHit");
  ASSERT_NE(cane, nullptr);
  EXPECT_FALSE(cane->write_defaults);
  EXPECT_EQ(cane->speed, 1.5f);
  ASSERT_EQ(cane->transitions.size(), 3u);
  const StateTransition& early = cane->transitions[0];
  EXPECT_EQ(early.name, "Early exit");
  EXPECT_TRUE(early.has_exit_time);
  EXPECT_FLOAT_EQ(early.exit_time, 0.39091942f);
  EXPECT_FLOAT_EQ(early.offset, 0.22402006f);
  EXPECT_FALSE(early.ordered_interruption);
  EXPECT_EQ(early.interruption_source, InterruptionSource::kNone);
  EXPECT_EQ(early.target.path, "CaneHit(s)/CaneHit2");
  EXPECT_TRUE(cane->transitions[1].ordered_interruption);
  EXPECT_EQ(cane->transitions[2].target.kind, TransitionTarget::Kind::kExit);
  EXPECT_TRUE(cane->transitions[2].has_exit_time);
  ASSERT_EQ(upper.exit_routing.size(), 1u);
  ASSERT_EQ(upper.exit_routing[0].size(), 1u);
  EXPECT_EQ(upper.exit_routing[0][0].target.path, "DoNothing");
  EXPECT_EQ(upper.exit_routing[0][0].conditions[0].mode, ConditionMode::kIfNot);
}

TEST(UnityReal, PigChefUnresolvedClipsAndLeftovers) {
  const UnityImport u = import_ok("PigChef.controller");
  EXPECT_TRUE(u.clips.empty());  // none of its .anim files are in the sample folder
  const UnityUnresolvedClip* talk = find_unresolved(u, "Talk");
  ASSERT_NE(talk, nullptr);
  EXPECT_EQ(talk->guid, "478b95a001ebb1244880c127a7c37590");
  EXPECT_EQ(talk->file_id, 1720936854327583921LL);
  ASSERT_NE(find_unresolved(u, "Faint"), nullptr);
  ASSERT_NE(find_unresolved(u, "Walk[0]"), nullptr);
  EXPECT_EQ(find_unresolved(u, "Walk[0]")->used_by.size(), 2u);
  ASSERT_NE(find_unresolved(u, "Walk[2]"), nullptr);
  EXPECT_EQ(u.unresolved.size(), 12u);  // 10 single-clip states + 2 distinct tree clips
  const bool leftovers = std::any_of(u.ignored.begin(), u.ignored.end(), [](const std::string& s) {
    return s.find("not referenced by the controller") != std::string::npos;
  });
  EXPECT_TRUE(leftovers);
  const bool behaviours = std::any_of(u.ignored.begin(), u.ignored.end(), [](const std::string& s) {
    return s.find("Idle(s) m_StateMachineBehaviours") != std::string::npos;
  });
  EXPECT_TRUE(behaviours);
}

TEST(UnityReal, SlimeCritterAnyStateTriggersAndRootExits) {
  const UnityImport u = import_ok("SlimeCritter.controller");
  const Controller& c = u.controller;
  ASSERT_EQ(c.layers.size(), 1u);
  const StateMachine& root = c.layers[0].state_machine;
  EXPECT_EQ(root.default_state, "MovingCritter_Idle");
  ASSERT_EQ(root.states.size(), 7u);
  // Any State, in priority order: Attack, IsAlert, GetHit (zero duration).
  ASSERT_EQ(root.any_state_transitions.size(), 3u);
  EXPECT_EQ(root.any_state_transitions[0].conditions[0].parameter, "Attack");
  EXPECT_EQ(root.any_state_transitions[1].conditions[0].parameter, "IsAlert");
  EXPECT_EQ(root.any_state_transitions[2].conditions[0].parameter, "GetHit");
  EXPECT_EQ(root.any_state_transitions[2].duration, 0.0f);
  EXPECT_EQ(root.any_state_transitions[2].target.path, "MovingCritter_Hit");
  for (const auto& p : c.parameters)
    if (p.name != "IsMoving") {
      EXPECT_EQ(p.type, ParameterType::kTrigger) << p.name;
    }
  // Root Exit transitions (exit time, no conditions) re-enter the root (SM2).
  const State* attack = find_state(root, "MovingCritter_Attack");
  ASSERT_NE(attack, nullptr);
  ASSERT_EQ(attack->transitions.size(), 1u);
  EXPECT_EQ(attack->transitions[0].target.kind, TransitionTarget::Kind::kExit);
  EXPECT_TRUE(attack->transitions[0].has_exit_time);
  EXPECT_FLOAT_EQ(attack->transitions[0].exit_time, 0.9f);
  // Trigger plus exit time: Idle -> IdleBr on idlebr at 0.9.
  const State* idle = find_state(root, "MovingCritter_Idle");
  ASSERT_NE(idle, nullptr);
  ASSERT_EQ(idle->transitions.size(), 2u);
  EXPECT_TRUE(idle->transitions[1].has_exit_time);
  EXPECT_EQ(idle->transitions[1].conditions[0].parameter, "idlebr");
  EXPECT_EQ(idle->transitions[1].target.path, "MovingCritter_IdleBr");
  // FBX-held clips are unresolved, named after their states.
  ASSERT_NE(find_unresolved(u, "MovingCritter_Idle"), nullptr);
  // The FBX's .meta is not in the sample: the guid is unknown, the name comes from the state.
  EXPECT_NE(find_unresolved(u, "MovingCritter_Idle")->reason.find("FBX"), std::string::npos);
  EXPECT_EQ(find_unresolved(u, "MovingCritter_Idle")->source, "");
  EXPECT_EQ(idle->motion.clip, "MovingCritter_Idle");
}

TEST(UnityReal, CameraSwerveEulerAndPositionClip) {
  const UnityImport u = import_ok("CameraSwerve.controller");
  ASSERT_EQ(u.clips.size(), 1u);
  EXPECT_TRUE(u.unresolved.empty());
  const Clip& clip = u.clips[0];
  EXPECT_EQ(clip.name, "Camera");
  EXPECT_TRUE(clip.loop);
  EXPECT_FLOAT_EQ(clip.duration, 6.25f);
  EXPECT_EQ(clip.sample_rate, 60.0f);
  ASSERT_EQ(clip.tracks.size(), 1u);
  EXPECT_EQ(clip.tracks[0].joint_name, "(root)");  // the animated object itself
  EXPECT_EQ(u.track_paths.at("Camera"), std::vector<std::string>{""});
  EXPECT_EQ(clip.tracks[0].translation.keys.size(), 5u);
  EXPECT_FALSE(clip.tracks[0].rotation.empty());
  EXPECT_EQ(u.controller.layers[0].state_machine.states[0].motion.clip, "Camera");
}

}  // namespace
}  // namespace posecast
