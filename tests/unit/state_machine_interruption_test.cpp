// State machine: interruption and frozen poses (spec §8, W3) and routing through Entry / Exit /
// child state machines (§9).
#include <gtest/gtest.h>

#include "state_machine_test_util.h"

namespace posecast::test {
namespace {

StateTransition trig(const std::string& dst, const std::string& trigger, float duration,
                     InterruptionSource src = InterruptionSource::kNone, bool ordered = true) {
  StateTransition t = to_state(dst);
  t.conditions = {cond(trigger)};
  t.duration = duration;
  t.interruption_source = src;
  t.ordered_interruption = ordered;
  return t;
}

std::vector<Parameter> triggers(std::initializer_list<const char*> names) {
  std::vector<Parameter> p;
  for (const char* n : names) p.push_back(param(n, ParameterType::kTrigger));
  return p;
}

// W3 controller: A's list [A->C (X), A->B (Y, Source, ordered, 1 s), A->D (Z)].
Controller w3(bool ordered = true) {
  State a = state("A", "A");
  a.transitions = {trig("C", "X", 0.5f), trig("B", "Y", 1.0f, InterruptionSource::kSource, ordered), trig("D", "Z", 0.5f)};
  return single_layer(triggers({"X", "Y", "Z"}), {a, state("B", "B"), state("C", "C"), state("D", "D")});
}

TEST(Interruption, W3_OrderedInterruption) {
  Sim sim(w3());
  ASSERT_TRUE(sim.ok());
  EXPECT_TRUE(sim.rig().needs_frozen_pose);
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  ASSERT_EQ(sim.next(), "Base Layer.B");
  sim.ticks(4);
  EXPECT_NEAR(sim.ls().progress, 0.4f, 1e-5f);
  sim.set_trigger("Z");
  sim.tick();  // p = 0.5
  EXPECT_NEAR(sim.ls().progress, 0.5f, 1e-5f);
  EXPECT_EQ(sim.next(), "Base Layer.B");  // A->D is after A->B: not allowed (I3)
  EXPECT_TRUE(sim.trigger_set("Z"));
  sim.set_trigger("X");
  sim.tick();  // p = 0.6: A->C interrupts
  EXPECT_EQ(sim.next(), "Base Layer.C");
  EXPECT_TRUE(sim.from_frozen());
  EXPECT_FALSE(sim.trigger_set("X"));
  EXPECT_TRUE(sim.trigger_set("Z"));
  // The captured pose is blend(A, B, 0.6).
  const auto& req = sim.request();
  EXPECT_EQ(req.flags, baked::LAYER_POSE_CAPTURE_FROZEN);
  auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 2u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("A"));
  EXPECT_NEAR(cs[0].weight, 0.4f, 1e-5f);
  EXPECT_EQ(cs[1].clip, sim.clip_index("B"));
  EXPECT_NEAR(cs[1].weight, 0.6f, 1e-5f);
  // Next update: X -> C with A->C's 0.5 s: p2 = 0.2.
  const float tau_a = sim.ls().tau;
  sim.tick();
  EXPECT_EQ(sim.request().flags, baked::LAYER_POSE_USE_FROZEN);
  EXPECT_NEAR(sim.request().frozen_weight, 0.8f, 1e-5f);
  cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("C"));
  EXPECT_NEAR(cs[0].weight, 0.2f, 1e-5f);
  EXPECT_EQ(sim.ls().tau, tau_a);  // I6: A stopped
  sim.ticks(4);
  EXPECT_EQ(sim.current(), "Base Layer.C");
  EXPECT_FALSE(sim.from_frozen());
  EXPECT_EQ(sim.request().flags, 0u);
  EXPECT_TRUE(sim.trigger_set("Z"));  // still set: the classic bug
}

TEST(Interruption, I3_OrderedInterruptionOnlyEarlierTransitions) {
  Sim sim(w3());
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("Z");
  sim.ticks(3);
  EXPECT_EQ(sim.next(), "Base Layer.B");
}

TEST(Interruption, I3_UnorderedAllowsAnyOtherSourceTransition) {
  Sim sim(w3(false));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("Z");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.D");
  EXPECT_TRUE(sim.from_frozen());
}

TEST(Interruption, I1_NoneCannotBeInterrupted) {
  State a = state("A", "A");
  a.transitions = {trig("C", "X", 0.5f), trig("B", "Y", 1.0f)};
  State b = state("B", "B");
  b.transitions = {trig("D", "X", 0.5f)};
  Controller c = single_layer(triggers({"X", "Y"}), {a, b, state("C", "C"), state("D", "D")});
  c.layers[0].state_machine.any_state_transitions = {trig("D", "X", 0.5f)};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  EXPECT_FALSE(sim.rig().needs_frozen_pose);
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.ticks(5);
  EXPECT_EQ(sim.next(), "Base Layer.B");
  EXPECT_TRUE(sim.trigger_set("X"));
}

TEST(Interruption, I2_DestinationListUsesDestinationTime) {
  State a = state("A", "A");
  a.transitions = {trig("B", "Y", 1.0f, InterruptionSource::kDestination)};
  State b = state("B", "B");
  StateTransition bc = to_state("C");
  bc.has_exit_time = true;
  bc.exit_time = 0.3f;
  bc.duration = 0.2f;
  b.transitions = {bc};
  Sim sim(single_layer(triggers({"Y"}), {a, b, state("C", "C")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();  // B created (tau 0)
  sim.ticks(2);  // B: 0.1 (first evaluation), 0.2
  EXPECT_EQ(sim.next(), "Base Layer.B");
  sim.tick();  // B: (0.2, 0.3]
  EXPECT_EQ(sim.next(), "Base Layer.C");
  EXPECT_TRUE(sim.from_frozen());
}

TEST(Interruption, I2_SourceThenDestinationPriority) {
  State a = state("A", "A");
  a.transitions = {trig("C", "X", 0.5f), trig("B", "Y", 1.0f, InterruptionSource::kSourceThenDestination)};
  State b = state("B", "B");
  b.transitions = {trig("D", "X", 0.5f)};
  Sim sim(single_layer(triggers({"X", "Y"}), {a, b, state("C", "C"), state("D", "D")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.C");
}

TEST(Interruption, I2_DestinationThenSourcePriority) {
  State a = state("A", "A");
  a.transitions = {trig("C", "X", 0.5f), trig("B", "Y", 1.0f, InterruptionSource::kDestinationThenSource)};
  State b = state("B", "B");
  b.transitions = {trig("D", "X", 0.5f)};
  Sim sim(single_layer(triggers({"X", "Y"}), {a, b, state("C", "C"), state("D", "D")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.D");
}

TEST(Interruption, I4_AnyStateCheckedFirstWhenInterruptible) {
  State a = state("A", "A");
  a.transitions = {trig("C", "X", 0.5f), trig("B", "Y", 1.0f, InterruptionSource::kSource)};
  Controller c = single_layer(triggers({"X", "Y"}), {a, state("B", "B"), state("C", "C"), state("D", "D")});
  c.layers[0].state_machine.any_state_transitions = {trig("D", "X", 0.5f)};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.D");
}

TEST(Interruption, I4_AnyStateIgnoresInterruptionSourceOption) {
  State a = state("A", "A");
  a.transitions = {trig("B", "Y", 1.0f)};
  Controller c = single_layer(triggers({"X", "Y"}), {a, state("B", "B"), state("D", "D")});
  c.layers[0].state_machine.any_state_transitions = {trig("D", "X", 0.5f)};
  c.options.any_state_ignores_interruption_source = true;
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  EXPECT_TRUE(sim.rig().needs_frozen_pose);
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.D");
}

TEST(Interruption, I5_SameDestinationIsSkipped) {
  State a = state("A", "A");
  a.transitions = {trig("B", "X", 0.5f), trig("B", "Y", 1.0f, InterruptionSource::kSource)};
  Sim sim(single_layer(triggers({"X", "Y"}), {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  EXPECT_FALSE(sim.from_frozen());
  EXPECT_TRUE(sim.trigger_set("X"));
}

TEST(Interruption, I7_InterruptedAgainCapturesFrozenBlend) {
  State a = state("A", "A");
  a.transitions = {trig("B", "Y", 1.0f, InterruptionSource::kDestination)};
  State b = state("B", "B");
  b.transitions = {trig("C", "X", 1.0f, InterruptionSource::kDestination)};
  State cst = state("C", "C");
  cst.transitions = {trig("D", "Z", 1.0f)};
  Sim sim(single_layer(triggers({"X", "Y", "Z"}), {a, b, cst, state("D", "D")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.ticks(2);
  sim.set_trigger("X");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.C");
  sim.ticks(3);  // p2 = 0.3
  sim.set_trigger("Z");
  sim.tick();  // B->C's source list is B's (stopped); destination list C's: C->D interrupts
  EXPECT_EQ(sim.next(), "Base Layer.D");
  EXPECT_EQ(sim.request().flags, baked::LAYER_POSE_CAPTURE_FROZEN | baked::LAYER_POSE_USE_FROZEN);
  EXPECT_NEAR(sim.request().frozen_weight, 0.6f, 1e-5f);
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("C"));
  EXPECT_NEAR(cs[0].weight, 0.4f, 1e-5f);
}

TEST(Interruption, I6_FrozenSourcesStopAndExitTimeCannotFire) {
  State a = state("A", "A");
  StateTransition ab = trig("B", "Y", 1.0f, InterruptionSource::kSource, false);
  StateTransition ad = to_state("D");
  ad.has_exit_time = true;
  ad.exit_time = 0.9f;
  ad.duration = 0.5f;
  a.transitions = {trig("C", "X", 2.0f), ab, ad};
  Sim sim(single_layer(triggers({"X", "Y"}), {a, state("B", "B"), state("C", "C"), state("D", "D")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();  // A->C interrupts (A at tau 0.2)
  ASSERT_EQ(sim.next(), "Base Layer.C");
  // A is stopped: its tau stays and A->D's exit time (0.9) never comes while blending to C.
  const float tau_a = sim.ls().tau;
  for (int i = 0; i < 15; ++i) {
    sim.tick();
    EXPECT_EQ(sim.next(), "Base Layer.C");
    EXPECT_EQ(sim.ls().tau, tau_a);
  }
  sim.ticks(10);
  EXPECT_EQ(sim.current(), "Base Layer.C");
}

TEST(Interruption, I8_NormalizedDurationFrozenAtInterruption) {
  State a = state("A", "A");
  StateTransition ac = trig("C", "X", 0.5f);
  ac.has_fixed_duration = false;  // 0.5 x L(A) = 1 s with a 2 s clip
  a.transitions = {ac, trig("B", "Y", 1.0f, InterruptionSource::kSource)};
  Sim sim(single_layer(triggers({"X", "Y"}), {a, state("B", "B"), state("C", "C")}),
          {{"A", 2.0f, true, {}}, {"B", 1.0f, true, {}}, {"C", 1.0f, true, {}}});
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  ASSERT_TRUE(sim.from_frozen());
  EXPECT_NEAR(sim.ls().frozen_duration, 1.0f, 1e-6f);
  sim.tick();
  EXPECT_NEAR(sim.ls().progress, 0.1f, 1e-6f);
}

TEST(Interruption, I9_FrozenBlendReportsNoCurrentClips) {
  Sim sim(w3());
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  sim.tick();
  // Only the destination's clip contributes; the rest comes from the frozen pose.
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("C"));
  EXPECT_EQ(sim.next(), "Base Layer.C");
}

TEST(Interruption, I6_ZeroDurationInterruptionNeedsNoFrozenPose) {
  State a = state("A", "A");
  a.transitions = {trig("C", "X", 0.0f), trig("B", "Y", 1.0f, InterruptionSource::kSource)};
  Sim sim(single_layer(triggers({"X", "Y"}), {a, state("B", "B"), state("C", "C")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.C");
  EXPECT_FALSE(sim.in_transition());
  EXPECT_EQ(sim.request().flags, 0u);
}

// ---- routing (§9) ---------------------------------------------------------------------------

// Base Layer: Idle, machine "Loco" {Walk, Run; entry: Fast -> Run; default Walk}, machine "Empty".
Controller routing_controller() {
  Controller c;
  c.parameters = {param("Go", ParameterType::kTrigger), param("Fast", ParameterType::kBool),
                  param("Leave", ParameterType::kTrigger), param("Back", ParameterType::kBool)};
  Layer l = layer("Base Layer");
  StateMachine& root = l.state_machine;
  State idle = state("Idle", "A");
  StateTransition go = to_machine("Loco");
  go.conditions = {cond("Go")};
  go.duration = 0.0f;
  idle.transitions = {go};
  root.states = {idle};
  StateMachine loco;
  loco.name = "Loco";
  State walk = state("Walk", "B");
  StateTransition leave = to_exit();
  leave.conditions = {cond("Leave")};
  leave.duration = 0.0f;
  walk.transitions = {leave};
  State run = state("Run", "C");
  run.transitions = {leave};
  loco.states = {walk, run};
  RoutingTransition fast;
  fast.target = {TransitionTarget::Kind::kState, "Loco/Run"};
  fast.conditions = {cond("Fast")};
  loco.entry_transitions = {fast};
  loco.default_state = "Walk";
  root.machines = {loco};
  RoutingTransition back;
  back.target = {TransitionTarget::Kind::kState, "Loco/Walk"};
  back.conditions = {cond("Back")};
  root.exit_routing = {{back}};
  root.default_state = "Idle";
  c.layers = {l};
  return c;
}

TEST(Routing, SM5_FullPathNames) {
  Sim sim(routing_controller());
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  EXPECT_NE(sim.state_index("Base Layer.Idle"), baked::PC_NONE);
  EXPECT_NE(sim.state_index("Base Layer.Loco.Walk"), baked::PC_NONE);
  EXPECT_NE(sim.state_index("Base Layer.Loco.Run"), baked::PC_NONE);
}

TEST(Routing, SM1_EntryDefaultState) {
  Sim sim(routing_controller());
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Loco.Walk");
}

TEST(Routing, SM1_EntryTransitionWins) {
  Sim sim(routing_controller());
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Fast", true);
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Loco.Run");
}

TEST(Routing, SM2_ExitUsesMachineNodeTransitions) {
  Sim sim(routing_controller());
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Fast", true);
  sim.set_trigger("Go");
  sim.tick();
  ASSERT_EQ(sim.current(), "Base Layer.Loco.Run");
  sim.set_bool("Back", true);
  sim.set_trigger("Leave");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Loco.Walk");
}

TEST(Routing, SM2_ExitFallsBackToParentEntry) {
  Sim sim(routing_controller());
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Go");
  sim.tick();
  ASSERT_EQ(sim.current(), "Base Layer.Loco.Walk");
  sim.set_trigger("Leave");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Idle");  // root Entry -> default Idle
}

TEST(Routing, SM2_ExitFromRootReentersRoot) {
  Controller c;
  c.parameters = {param("Go", ParameterType::kTrigger)};
  Layer l = layer("Base Layer");
  State a = state("A", "A");
  State b = state("B", "B");
  StateTransition ex = to_exit();
  ex.conditions = {cond("Go")};
  ex.duration = 0.0f;
  b.transitions = {ex};
  l.state_machine.states = {a, b};
  l.state_machine.default_state = "B";
  RoutingTransition e;
  e.target = {TransitionTarget::Kind::kState, "A"};
  e.conditions = {cond("Go")};
  l.state_machine.entry_transitions = {e};
  c.layers = {l};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.B");
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.A");  // Entry routing saw the same snapshot (SM3)
  EXPECT_FALSE(sim.trigger_set("Go"));
}

TEST(Routing, P4_RoutingTriggersConsumed) {
  Controller c = routing_controller();
  auto& loco = c.layers[0].state_machine.machines[0];
  c.parameters.push_back(param("Tr", ParameterType::kTrigger));
  loco.entry_transitions[0].conditions = {cond("Tr")};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Tr");
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Loco.Run");
  EXPECT_FALSE(sim.trigger_set("Tr"));
  EXPECT_FALSE(sim.trigger_set("Go"));
}

TEST(Routing, SM3_RoutingUsesOriginatingTransitionTiming) {
  Controller c = routing_controller();
  c.layers[0].state_machine.states[0].transitions[0].duration = 0.5f;
  c.layers[0].state_machine.states[0].transitions[0].offset = 0.2f;
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.Loco.Walk");
  EXPECT_EQ(sim.ls().dst_tau, 0.2f);
  sim.tick();
  EXPECT_NEAR(sim.ls().progress, 0.2f, 1e-6f);
}

TEST(Routing, SM4_RoutingLoopIsCut) {
  // Entry of M1 routes to M2 whose Entry routes back to M1: the transition is ignored.
  Controller c;
  c.parameters = {param("Go", ParameterType::kTrigger)};
  Layer l = layer("Base Layer");
  State a = state("A", "A");
  StateTransition t = to_machine("M1");
  t.conditions = {cond("Go")};
  a.transitions = {t};
  l.state_machine.states = {a};
  StateMachine m1, m2;
  m1.name = "M1";
  m2.name = "M2";
  m1.states = {state("S1", "B")};
  m2.states = {state("S2", "C")};
  RoutingTransition r1, r2;
  r1.target = {TransitionTarget::Kind::kStateMachine, "M2"};
  r2.target = {TransitionTarget::Kind::kStateMachine, "M1"};
  m1.entry_transitions = {r1};
  m2.entry_transitions = {r2};
  l.state_machine.machines = {m1, m2};
  l.state_machine.default_state = "A";
  c.layers = {l};
  Sim sim(c);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick();
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.A");
  EXPECT_FALSE(sim.in_transition());
  EXPECT_TRUE(sim.trigger_set("Go"));  // nothing was taken, nothing consumed
}

TEST(Routing, SM6_DirectTransitionIntoChildMachineState) {
  Controller c = routing_controller();
  StateTransition direct = to_state("Loco/Run");
  direct.conditions = {cond("Go")};
  direct.duration = 0.0f;
  c.layers[0].state_machine.states[0].transitions = {direct};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Loco.Run");
}

TEST(Routing, T3_AnyStateAppliesInsideChildMachines) {
  Controller c = routing_controller();
  c.parameters.push_back(param("Hit", ParameterType::kTrigger));
  StateTransition any = to_state("Idle");
  any.conditions = {cond("Hit")};
  any.duration = 0.0f;
  c.layers[0].state_machine.any_state_transitions = {any};
  // A child machine's Any State list is ignored (with a warning).
  c.layers[0].state_machine.machines[0].any_state_transitions = {any};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(sim.diag().warning_count(), 1u);
  EXPECT_EQ(sim.rig().layers[0].any_state_count, 1u);
  sim.tick();
  sim.set_trigger("Go");
  sim.tick();
  ASSERT_EQ(sim.current(), "Base Layer.Loco.Walk");
  sim.set_trigger("Hit");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Idle");
}

TEST(Routing, SM1_StartupEntryUsesEntryTransitions) {
  Controller c = routing_controller();
  RoutingTransition e;
  e.target = {TransitionTarget::Kind::kStateMachine, "Loco"};
  e.conditions = {cond("Back")};
  c.layers[0].state_machine.entry_transitions = {e};
  c.parameters[3].default_bool = true;  // Back
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Loco.Walk");
}


TEST(Routing, SM2_ExitRoutingToExitLeavesTheParentToo) {
  // Root { Idle, Outer { Inner { Deep } } }: Deep exits Inner; the Inner node's routing in Outer
  // targets Exit, so Outer is left as well and the root Entry gives Idle.
  Controller c;
  c.parameters = {param("Go", ParameterType::kTrigger)};
  Layer l = layer("Base Layer");
  l.state_machine.states = {state("Idle", "A")};
  StateMachine outer, inner;
  outer.name = "Outer";
  inner.name = "Inner";
  State deep = state("Deep", "B");
  StateTransition ex = to_exit();
  ex.conditions = {cond("Go")};
  ex.duration = 0.0f;
  deep.transitions = {ex};
  inner.states = {deep};
  outer.states = {state("Stay", "C")};
  outer.machines = {inner};
  RoutingTransition up;
  up.target.kind = TransitionTarget::Kind::kExit;
  outer.exit_routing = {{up}};
  l.state_machine.machines = {outer};
  RoutingTransition start;
  start.target = {TransitionTarget::Kind::kState, "Outer/Inner/Deep"};
  start.conditions = {cond("Go", ConditionMode::kIfNot)};
  l.state_machine.entry_transitions = {start};
  c.layers = {l};
  Sim sim(c);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick();
  ASSERT_EQ(sim.current(), "Base Layer.Outer.Inner.Deep");
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.Idle");  // not Outer's default "Stay"
}

}  // namespace
}  // namespace posecast::test
