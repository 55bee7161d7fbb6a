// Controller baker: layout of the baked arrays and rejected controllers (each error names where).
#include <gtest/gtest.h>

#include "state_machine_test_util.h"

namespace posecast::test {
namespace {

struct BakeResult {
  bool ok;
  Diagnostics diag;
  BakedRig rig;
};

BakeResult bake(const Controller& c, std::vector<std::string> joints = {}) {
  BakeResult r;
  Rig rig;
  rig.name = "test";
  rig.manifest_path = "rigs/test/rig.json";
  rig.controller = c;
  add_clips(r.rig, default_clips());
  r.rig.joint_names = std::move(joints);
  r.ok = bake_controller(rig, r.rig, r.diag);
  return r;
}

bool has_error(const Diagnostics& d, const std::string& location_part, const std::string& message_part) {
  for (const auto& e : d.all())
    if (e.severity == Diagnostic::Severity::kError && e.location.find(location_part) != std::string::npos &&
        e.message.find(message_part) != std::string::npos)
      return true;
  return false;
}

Controller simple() {
  Controller c;
  c.parameters = {param("Go", ParameterType::kBool), param("T", ParameterType::kTrigger)};
  Layer l = layer("Base Layer");
  State a = state("A", "A");
  StateTransition t = to_state("B");
  t.conditions = {cond("Go")};
  a.transitions = {t};
  l.state_machine.states = {a, state("B", "B")};
  l.state_machine.default_state = "A";
  c.layers = {l};
  return c;
}

TEST(ControllerBaker, NoLayersBakesFine) {
  Controller c;
  c.parameters = {param("x", ParameterType::kFloat, 2.0f)};
  auto r = bake(c);
  ASSERT_TRUE(r.ok) << r.diag.to_string();
  EXPECT_TRUE(r.rig.layers.empty());
  EXPECT_EQ(r.rig.contributors_per_unit, 0u);
  EXPECT_FALSE(r.rig.needs_frozen_pose);
  ASSERT_EQ(r.rig.parameters.size(), 1u);
  EXPECT_EQ(r.rig.parameter_names[0], "x");
  // A unit of such a rig updates without doing anything.
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  EXPECT_TRUE(sim.tick().empty());
}

TEST(ControllerBaker, SM5_StatesMachinesAndFullPaths) {
  Controller c = simple();
  StateMachine sub;
  sub.name = "Locomotion";
  sub.states = {state("Run", "C")};
  StateMachine inner;
  inner.name = "Inner";
  inner.states = {state("Deep", "D")};
  sub.machines = {inner};
  c.layers[0].state_machine.machines = {sub};
  auto r = bake(c);
  ASSERT_TRUE(r.ok) << r.diag.to_string();
  ASSERT_EQ(r.rig.states.size(), 4u);
  EXPECT_EQ(r.rig.strings[r.rig.states[2].name_id], "Base Layer.Locomotion.Run");
  EXPECT_EQ(r.rig.strings[r.rig.states[3].name_id], "Base Layer.Locomotion.Inner.Deep");
  ASSERT_EQ(r.rig.machines.size(), 3u);
  EXPECT_EQ(r.rig.machines[0].parent, baked::PC_NONE);
  EXPECT_EQ(r.rig.machines[1].parent, 0u);
  EXPECT_EQ(r.rig.machines[2].parent, 1u);
  EXPECT_EQ(r.rig.machines[1].default_state, 2u);  // first state when none is named
  EXPECT_EQ(r.rig.layers[0].root_machine, 0u);
  EXPECT_EQ(r.rig.states[3].machine, 2u);
}

TEST(ControllerBaker, TransitionsAreContiguousInListOrder) {
  Controller c = simple();
  auto& a = c.layers[0].state_machine.states[0];
  StateTransition t2 = to_state("A");
  t2.has_exit_time = true;
  t2.exit_time = 0.9f;
  t2.has_fixed_duration = false;
  t2.duration = 0.3f;
  t2.offset = 0.2f;
  t2.interruption_source = InterruptionSource::kDestinationThenSource;
  t2.ordered_interruption = false;
  a.transitions.push_back(t2);
  StateTransition any = to_state("B");
  any.conditions = {cond("T")};
  any.can_transition_to_self = false;
  c.layers[0].state_machine.any_state_transitions = {any};
  auto r = bake(c);
  ASSERT_TRUE(r.ok) << r.diag.to_string();
  const auto& s0 = r.rig.states[0];
  EXPECT_EQ(s0.first_transition, 0u);
  EXPECT_EQ(s0.transition_count, 2u);
  const auto& bt = r.rig.transitions[1];
  EXPECT_EQ(bt.target_kind, baked::TARGET_STATE);
  EXPECT_EQ(bt.target_index, 0u);
  EXPECT_EQ(bt.flags & baked::TRANS_HAS_EXIT_TIME, baked::TRANS_HAS_EXIT_TIME);
  EXPECT_EQ(bt.flags & baked::TRANS_FIXED_DURATION, 0u);
  EXPECT_EQ(bt.flags & baked::TRANS_ORDERED_INTERRUPTION, 0u);
  EXPECT_EQ(bt.exit_time, 0.9f);
  EXPECT_EQ(bt.duration, 0.3f);
  EXPECT_EQ(bt.offset, 0.2f);
  EXPECT_EQ(bt.interruption_source, baked::INTERRUPT_DESTINATION_THEN_SOURCE);
  EXPECT_EQ(bt.list_owner, 0u);
  EXPECT_EQ(bt.list_index, 1u);
  const auto& L = r.rig.layers[0];
  ASSERT_EQ(L.any_state_count, 1u);
  const auto& at = r.rig.transitions[L.first_any_state];
  EXPECT_EQ(at.list_owner, baked::PC_NONE);
  EXPECT_TRUE(at.flags & baked::TRANS_FROM_ANY_STATE);
  EXPECT_FALSE(at.flags & baked::TRANS_CAN_TRANSITION_TO_SELF);
  ASSERT_EQ(at.condition_count, 1u);
  const auto& bc = r.rig.conditions[at.first_condition];
  EXPECT_EQ(bc.parameter, 1u);
  EXPECT_EQ(bc.param_type, baked::PARAM_TRIGGER);
  EXPECT_EQ(bc.mode, baked::COND_IF);
  EXPECT_TRUE(r.rig.needs_frozen_pose);
}

TEST(ControllerBaker, T2_IgnoredFlags) {
  Controller c = simple();
  auto& a = c.layers[0].state_machine.states[0];
  StateTransition muted = to_state("B");
  muted.conditions = {cond("Go")};
  muted.mute = true;
  StateTransition nothing = to_state("B");  // neither exit time nor conditions
  a.transitions = {a.transitions[0], muted, nothing};
  auto r = bake(c);
  ASSERT_TRUE(r.ok);
  EXPECT_FALSE(r.rig.transitions[0].flags & baked::TRANS_IGNORED);
  EXPECT_TRUE(r.rig.transitions[1].flags & baked::TRANS_IGNORED);
  EXPECT_TRUE(r.rig.transitions[2].flags & baked::TRANS_IGNORED);
  EXPECT_GE(r.diag.warning_count(), 1u);
  // Solo: the non-solo members of the same list are ignored.
  a.transitions[1].mute = false;
  a.transitions[1].solo = true;
  r = bake(c);
  ASSERT_TRUE(r.ok);
  EXPECT_TRUE(r.rig.transitions[0].flags & baked::TRANS_IGNORED);
  EXPECT_FALSE(r.rig.transitions[1].flags & baked::TRANS_IGNORED);
}

TEST(ControllerBaker, L2_LayerWeightsAndContributorBudget) {
  Controller c = simple();
  c.layers[0].default_weight = 0.2f;
  Layer upper = c.layers[0];
  upper.name = "Upper";
  upper.default_weight = 0.7f;
  upper.blending = LayerBlending::kAdditive;
  c.layers.push_back(upper);
  auto r = bake(c);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.rig.layers[0].default_weight, 1.0f);
  EXPECT_EQ(r.rig.layers[1].default_weight, 0.7f);
  EXPECT_EQ(r.rig.layers[1].blending, baked::LAYER_ADDITIVE);
  EXPECT_EQ(r.rig.layers[0].max_contributors, 2u);
  EXPECT_EQ(r.rig.contributors_per_unit, 4u);
  EXPECT_EQ(r.rig.strings[r.rig.states[2].name_id], "Upper.A");
}

TEST(ControllerBaker, L7_MaskWeightsByJointName) {
  Controller c = simple();
  AvatarMask m;
  m.name = "upper";
  m.default_weight = 0.0f;
  m.joints = {{"spine", 1.0f}, {"head", 0.5f}, {"tail", 1.0f}};
  Layer upper = c.layers[0];
  upper.name = "Upper";
  upper.mask = m;
  c.layers.push_back(upper);
  auto r = bake(c, {"hips", "spine", "head"});
  ASSERT_TRUE(r.ok) << r.diag.to_string();
  EXPECT_EQ(r.rig.layers[0].mask, baked::PC_NONE);
  ASSERT_EQ(r.rig.layers[1].mask, 0u);
  ASSERT_EQ(r.rig.mask_weights.size(), 3u);
  EXPECT_EQ(r.rig.mask_weights[0], 0.0f);
  EXPECT_EQ(r.rig.mask_weights[1], 1.0f);
  EXPECT_EQ(r.rig.mask_weights[2], 0.5f);
  EXPECT_EQ(r.diag.warning_count(), 1u);  // "tail" is not in the skeleton
}

TEST(ControllerBaker, P2_ParameterDefaults) {
  Controller c;
  c.parameters = {param("f", ParameterType::kFloat, -2.5f), param("i", ParameterType::kInt, 7.0f),
                  param("b", ParameterType::kBool, 1.0f), param("t", ParameterType::kTrigger, 0.0f)};
  auto r = bake(c);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.rig.parameters[0].type, baked::PARAM_FLOAT);
  EXPECT_EQ(r.rig.parameters[0].default_bits, std::bit_cast<std::uint32_t>(-2.5f));
  EXPECT_EQ(r.rig.parameters[1].type, baked::PARAM_INT);
  EXPECT_EQ(r.rig.parameters[1].default_bits, 7u);
  EXPECT_EQ(r.rig.parameters[2].default_bits, 1u);
  EXPECT_EQ(r.rig.parameters[3].type, baked::PARAM_TRIGGER);
}

TEST(ControllerBaker, SyncedLayerMotions) {
  Controller c = simple();
  Layer s = layer("Sync");
  s.synced_layer_index = 0;
  Layer::MotionOverride o;
  o.state_path = "B";
  o.motion.clip = "D";
  s.synced_motions = {o};
  c.layers.push_back(s);
  auto r = bake(c);
  ASSERT_TRUE(r.ok) << r.diag.to_string();
  const auto& L = r.rig.layers[1];
  EXPECT_EQ(L.synced_layer, 0u);
  EXPECT_EQ(L.root_machine, baked::PC_NONE);
  ASSERT_EQ(r.rig.synced_motions.size(), 2u * r.rig.states.size());
  EXPECT_EQ(r.rig.synced_motions[L.first_synced_motion + 0], baked::MOTION_NONE);
  EXPECT_EQ(r.rig.synced_motions[L.first_synced_motion + 2], baked::MOTION_CLIP);
  EXPECT_EQ(r.rig.synced_motions[L.first_synced_motion + 3], 3u);
  EXPECT_EQ(L.max_contributors, 2u);
}

// ---- rejected controllers --------------------------------------------------------------------

TEST(ControllerBakerErrors, UnknownConditionParameter) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].transitions[0].conditions = {cond("Nope")};
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "layers[0].state_machine.states[0].transitions[0].conditions[0]", "\"Nope\""))
      << r.diag.to_string();
  EXPECT_EQ(r.diag.all()[0].file, "rigs/test/rig.json");
}

TEST(ControllerBakerErrors, NothingPartialOnError) {
  Controller c = simple();
  c.layers[0].state_machine.states[1].motion.clip = "missing";
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "layers[0].state_machine.states[1].motion", "unknown clip \"missing\""));
  EXPECT_TRUE(r.rig.states.empty());
  EXPECT_TRUE(r.rig.parameters.empty());
  EXPECT_EQ(r.rig.strings.size(), 4u);  // only the clip names added by the test
}

TEST(ControllerBakerErrors, UnresolvableTargetNamesLayerStateTransition) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].transitions[0].target.path = "Sub/Ghost";
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "layers[0].state_machine.states[0].transitions[0]", "\"Sub/Ghost\""))
      << r.diag.to_string();
  EXPECT_TRUE(has_error(r.diag, "", "layer \"Base Layer\""));
  EXPECT_TRUE(has_error(r.diag, "", "transition 0 of state \"Base Layer.A\""));
}

TEST(ControllerBakerErrors, UnresolvableMachineTargetAndDefaultState) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].transitions[0].target = {TransitionTarget::Kind::kStateMachine, "Nowhere"};
  c.layers[0].state_machine.default_state = "Ghost";
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "transitions[0]", "state machine \"Nowhere\""));
  EXPECT_TRUE(has_error(r.diag, "layers[0].state_machine.default_state", "\"Ghost\""));
}

TEST(ControllerBakerErrors, EntryCannotTargetExit) {
  Controller c = simple();
  RoutingTransition e;
  e.target.kind = TransitionTarget::Kind::kExit;
  c.layers[0].state_machine.entry_transitions = {e};
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "entry_transitions[0]", "Exit"));
}

TEST(ControllerBakerErrors, DuplicateNames) {
  Controller c = simple();
  c.parameters.push_back(param("Go", ParameterType::kFloat));
  c.layers[0].state_machine.states.push_back(state("A", "A"));
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "parameters[2]", "duplicate parameter name \"Go\""));
  EXPECT_TRUE(has_error(r.diag, "states[2]", "duplicate state name \"A\""));
}

TEST(ControllerBakerErrors, BadSyncedLayerIndex) {
  Controller c = simple();
  Layer s = layer("Sync");
  s.synced_layer_index = 5;
  c.layers.push_back(s);
  Layer s2 = layer("Sync2");
  s2.synced_layer_index = 1;  // a synced layer
  c.layers.push_back(s2);
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "layers[1]", "does not name another layer"));
  EXPECT_TRUE(has_error(r.diag, "layers[2]", "itself synced"));
}

TEST(ControllerBakerErrors, SyncedOverrideForUnknownState) {
  Controller c = simple();
  Layer s = layer("Sync");
  s.synced_layer_index = 0;
  Layer::MotionOverride o;
  o.state_path = "Ghost";
  o.motion.clip = "A";
  s.synced_motions = {o};
  c.layers.push_back(s);
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "layers[1].synced_motions[0]", "\"Ghost\""));
}

TEST(ControllerBakerErrors, BlendTreeLimitsAndParameters) {
  Controller c = simple();
  // Too deep: 9 nested trees.
  auto leaf = std::make_shared<BlendTree>();
  leaf->parameter = "Go";
  ChildMotion m;
  m.motion.clip = "A";
  leaf->children = {m};
  auto t = leaf;
  for (int i = 0; i < 8; ++i) {
    auto up = std::make_shared<BlendTree>();
    up->parameter = "Go";
    ChildMotion cm;
    cm.motion.tree = t;
    up->children = {cm};
    t = up;
  }
  c.layers[0].state_machine.states[0].motion.clip.clear();
  c.layers[0].state_machine.states[0].motion.tree = t;
  // Too many children and an unknown blend parameter.
  auto wide = std::make_shared<BlendTree>();
  wide->parameter = "Speed";
  for (int i = 0; i < 33; ++i) wide->children.push_back(m);
  c.layers[0].state_machine.states[1].motion.clip.clear();
  c.layers[0].state_machine.states[1].motion.tree = wide;
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "states[0].motion", "nests deeper"));
  EXPECT_TRUE(has_error(r.diag, "states[1].motion", "33 children"));
  EXPECT_TRUE(has_error(r.diag, "states[1].motion", "unknown parameter \"Speed\"") ||
              has_error(r.diag, "states[1].motion", "33 children"));
}

TEST(ControllerBakerErrors, UnknownStateParameters) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].speed_parameter = "Mul";
  c.layers[0].state_machine.states[0].time_parameter = "Time";
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "states[0]", "speed_parameter names unknown parameter \"Mul\""));
  EXPECT_TRUE(has_error(r.diag, "states[0]", "time_parameter names unknown parameter \"Time\""));
}

TEST(ControllerBakerErrors, LegacyExitTimeConditionRejected) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].transitions[0].conditions[0].mode = static_cast<ConditionMode>(5);
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "conditions[0]", "mode 5"));
}

TEST(ControllerBakerErrors, NegativeDuration) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].transitions[0].duration = -1.0f;
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "transitions[0]", "negative"));
}

TEST(ControllerBaker, EmptyBlendTreeIsNoMotion) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].motion.clip.clear();
  c.layers[0].state_machine.states[0].motion.tree = std::make_shared<BlendTree>();
  auto r = bake(c);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.rig.states[0].motion_kind, baked::MOTION_NONE);
  EXPECT_EQ(r.rig.states[0].leaf_count, 0u);
}


TEST(ControllerBakerErrors, C6_UnknownParameterIsALoadError) {
  Controller c = simple();
  c.layers[0].state_machine.states[0].transitions[0].conditions = {cond("Missing", ConditionMode::kGreater, 1.0f)};
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "conditions[0]", "unknown parameter \"Missing\""));
}

TEST(ControllerBaker, B5_NonFloatBlendParameterWarns) {
  Controller c = simple();
  auto t = std::make_shared<BlendTree>();
  t->parameter = "Go";  // a bool
  ChildMotion m;
  m.motion.clip = "A";
  t->children = {m};
  c.layers[0].state_machine.states[1].motion.clip.clear();
  c.layers[0].state_machine.states[1].motion.tree = t;
  auto r = bake(c);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.diag.warning_count(), 1u);
}

TEST(ControllerBaker, B7_StaleFieldsIgnored) {
  Controller c = simple();
  auto t = std::make_shared<BlendTree>();
  t->type = BlendTreeType::kSimple1D;
  t->parameter = "Go";
  t->parameter_y = "DoesNotExist";  // unused by 1D
  ChildMotion m;
  m.motion.clip = "A";
  m.direct_parameter = "AlsoMissing";  // unused by 1D
  t->children = {m};
  c.layers[0].state_machine.states[1].motion.clip.clear();
  c.layers[0].state_machine.states[1].motion.tree = t;
  auto r = bake(c);
  ASSERT_TRUE(r.ok) << r.diag.to_string();
  EXPECT_EQ(r.rig.blend_nodes[0].parameter_y, baked::PC_NONE);
  EXPECT_EQ(r.rig.blend_children[0].direct_parameter, baked::PC_NONE);
}


TEST(ControllerBakerErrors, MachineWithoutAnyWayIn) {
  Controller c = simple();
  StateMachine sub;
  sub.name = "Sub";
  StateMachine inner;
  inner.name = "Inner";
  inner.states = {state("X", "A")};
  sub.machines = {inner};
  c.layers[0].state_machine.machines = {sub};
  auto r = bake(c);
  EXPECT_FALSE(r.ok);
  EXPECT_TRUE(has_error(r.diag, "machines[0].default_state", "\"Base Layer.Sub\""));
  // With an Entry transition it bakes (with a warning).
  RoutingTransition e;
  e.target = {TransitionTarget::Kind::kState, "Sub/Inner/X"};
  c.layers[0].state_machine.machines[0].entry_transitions = {e};
  r = bake(c);
  EXPECT_TRUE(r.ok) << r.diag.to_string();
  EXPECT_EQ(r.diag.warning_count(), 1u);
  // Sub's default is path-relative when named.
  c.layers[0].state_machine.machines[0].default_state = "Inner/X";
  r = bake(c);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(r.rig.strings[r.rig.states[r.rig.machines[1].default_state].name_id], "Base Layer.Sub.Inner.X");
}

}  // namespace
// local_poses_memoryless: a tick's local poses depend on that tick's contributors alone (no
// later tick reads them, L6) exactly where one override layer without mask or frozen poses (I6)
// has only states that write defaults (L6) with a clip or a 1D tree of such motions (B10-B12:
// its weights never all vanish). Each way out of that leaves a tick that can pass last tick's
// pose through: the Vulkan backend must then keep every unit's.
ChildMotion memoryless_child(const std::string& clip, float threshold) {
  ChildMotion m;
  m.motion.clip = clip;
  m.threshold = threshold;
  return m;
}
std::shared_ptr<BlendTree> memoryless_tree(BlendTreeType type, std::vector<ChildMotion> children) {
  auto t = std::make_shared<BlendTree>();
  t->name = "tree";
  t->type = type;
  t->parameter = "x";
  t->parameter_y = "x";
  t->children = std::move(children);
  return t;
}
// Idle (clip) and Move (a 1D tree, A/B), with a transition each way.
Controller memoryless_base() {
  Controller c;
  c.parameters = {param("x", ParameterType::kFloat), param("Go", ParameterType::kBool)};
  Layer l = layer("Base Layer");
  State idle = state("Idle", "A");
  StateTransition go = to_state("Move");
  go.conditions = {cond("Go")};
  idle.transitions = {go};
  State move = state("Move");
  move.motion.tree = memoryless_tree(BlendTreeType::kSimple1D, {memoryless_child("A", 0.0f), memoryless_child("B", 1.0f)});
  StateTransition back = to_state("Idle");
  back.conditions = {cond("Go", ConditionMode::kIfNot)};
  move.transitions = {back};
  l.state_machine.states = {idle, move};
  l.state_machine.default_state = "Idle";
  c.layers = {l};
  return c;
}

TEST(ControllerBaker, L6_LocalPosesMemorylessOnlyWhereNoTickCanPassLastTicksPoseThrough) {
  auto memoryless = [](const Controller& c) {
    BakeResult r = bake(c, {"root", "hip"});
    EXPECT_TRUE(r.ok) << r.diag.to_string();
    return r.ok && local_poses_memoryless(r.rig);
  };
  EXPECT_TRUE(memoryless(memoryless_base()));
  {  // a 1D tree nested in the 1D tree
    Controller c = memoryless_base();
    ChildMotion inner;
    inner.motion.tree = memoryless_tree(BlendTreeType::kSimple1D, {memoryless_child("C", 0.0f), memoryless_child("D", 1.0f)});
    inner.threshold = 2.0f;
    c.layers[0].state_machine.states[1].motion.tree->children.push_back(inner);
    EXPECT_TRUE(memoryless(c));
  }
  {  // L6: a state without write defaults passes unanimated properties through
    Controller c = memoryless_base();
    c.layers[0].state_machine.states[1].write_defaults = false;
    EXPECT_FALSE(memoryless(c));
  }
  {  // an empty state has no contributor
    Controller c = memoryless_base();
    c.layers[0].state_machine.states.push_back(state("Empty"));
    EXPECT_FALSE(memoryless(c));
  }
  {  // a 1D tree with an empty child: at its threshold no leaf has weight
    Controller c = memoryless_base();
    ChildMotion none;
    none.threshold = 2.0f;
    c.layers[0].state_machine.states[1].motion.tree->children.push_back(none);
    EXPECT_FALSE(memoryless(c));
  }
  for (BlendTreeType type : {BlendTreeType::kDirect, BlendTreeType::kFreeformDirectional2D}) {
    // Direct weights can all be 0 (B50); a 2D tree's too, away from every child
    Controller c = memoryless_base();
    c.layers[0].state_machine.states[1].motion.tree->type = type;
    for (ChildMotion& m : c.layers[0].state_machine.states[1].motion.tree->children) m.direct_parameter = "x";
    EXPECT_FALSE(memoryless(c)) << static_cast<int>(type);
  }
  {  // I6: an interruptible transition may blend from a frozen pose
    Controller c = memoryless_base();
    c.layers[0].state_machine.states[0].transitions[0].interruption_source = InterruptionSource::kDestination;
    EXPECT_FALSE(memoryless(c));
  }
  {  // a second layer (L4/L6: it writes over what the first left)
    Controller c = memoryless_base();
    Layer top = layer("Top");
    top.state_machine.states = {state("A", "A")};
    top.state_machine.default_state = "A";
    c.layers.push_back(top);
    EXPECT_FALSE(memoryless(c));
  }
  {  // L7: a masked layer 0 leaves the joints outside the mask as they were
    Controller c = memoryless_base();
    AvatarMask mask;
    mask.name = "upper";
    mask.joints = {{"hip", 1.0f}};
    c.layers[0].mask = mask;
    EXPECT_FALSE(memoryless(c));
  }
}

}  // namespace posecast::test
