// State machine: time, exit time, conditions, triggers, transition timing (spec §2-§7, W1, W2).
#include <gtest/gtest.h>

#include "state_machine_test_util.h"

namespace posecast::test {
namespace {

using baked::Contributor;

Controller chain(std::vector<Parameter> params, std::vector<State> states) {
  Controller c;
  c.parameters = std::move(params);
  Layer l = layer("Base Layer");
  l.state_machine.states = std::move(states);
  l.state_machine.default_state = l.state_machine.states.empty() ? "" : l.state_machine.states[0].name;
  c.layers = {l};
  return c;
}

StateTransition exit_time_to(const std::string& dst, float exit_time, float duration = 0.25f) {
  StateTransition t = to_state(dst);
  t.has_exit_time = true;
  t.exit_time = exit_time;
  t.has_fixed_duration = true;
  t.duration = duration;
  return t;
}

StateTransition cond_to(const std::string& dst, std::vector<Condition> conds, float duration = 0.25f) {
  StateTransition t = to_state(dst);
  t.conditions = std::move(conds);
  t.duration = duration;
  return t;
}

// Runs until a transition starts; returns the update index (0 = first update) or -1.
int first_transition_update(Sim& sim, int max_updates) {
  for (int i = 0; i < max_updates; ++i) {
    sim.tick();
    if (sim.in_transition() || sim.current() != "Base Layer.A") return i;
  }
  return -1;
}

TEST(StateMachine, W1_ExitTimeOnLoopingState) {
  State a = state("A", "A");
  a.transitions = {exit_time_to("B", 0.75f, 0.25f)};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick();  // u0: create A
  EXPECT_EQ(sim.current(), "Base Layer.A");
  EXPECT_EQ(sim.ls().tau, 0.0f);
  sim.tick();  // u1: first evaluation
  EXPECT_FLOAT_EQ(sim.ls().tau, 0.1f);
  for (int u = 2; u <= 7; ++u) {
    sim.tick();
    EXPECT_FALSE(sim.in_transition()) << "u" << u;
  }
  sim.tick();  // u8: window (0.7, 0.8] contains 0.75
  ASSERT_TRUE(sim.in_transition());
  EXPECT_EQ(sim.next(), "Base Layer.B");
  EXPECT_EQ(sim.ls().dst_tau, 0.0f);
  EXPECT_EQ(sim.ls().progress, 0.0f);
  sim.tick();  // u9
  EXPECT_NEAR(sim.ls().tau, 0.9f, 1e-6f);
  EXPECT_NEAR(sim.ls().dst_tau, 0.1f, 1e-6f);
  EXPECT_NEAR(sim.ls().progress, 0.4f, 1e-6f);
  sim.tick();  // u10
  EXPECT_NEAR(sim.ls().tau, 1.0f, 1e-6f);
  EXPECT_NEAR(sim.ls().dst_tau, 0.2f, 1e-6f);
  EXPECT_NEAR(sim.ls().progress, 0.8f, 1e-6f);
  sim.tick();  // u11: complete
  EXPECT_FALSE(sim.in_transition());
  EXPECT_EQ(sim.current(), "Base Layer.B");
  EXPECT_NEAR(sim.ls().tau, 0.3f, 1e-6f);
  EXPECT_NEAR(sim.ls().tau_prev, 0.2f, 1e-6f);
}

TEST(StateMachine, W1_ExitTimeZeroFiresAtLoopBoundary) {
  State a = state("A", "A");
  a.transitions = {exit_time_to("B", 0.0f)};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(first_transition_update(sim, 30), 10);
}

TEST(StateMachine, W1_BStateTransitionsEvaluatedInCompletingUpdate) {
  // B -> C with exit time 0.25: B has tau' = 0.2, tau = 0.3 in u11, so it fires in u11.
  State a = state("A", "A");
  a.transitions = {exit_time_to("B", 0.75f, 0.25f)};
  State b = state("B", "B");
  b.transitions = {exit_time_to("C", 0.25f)};
  Sim sim(chain({}, {a, b, state("C", "C")}));
  ASSERT_TRUE(sim.ok());
  sim.ticks(11);
  EXPECT_EQ(sim.current(), "Base Layer.A");
  sim.tick();  // u11
  EXPECT_EQ(sim.current(), "Base Layer.B");
  EXPECT_EQ(sim.next(), "Base Layer.C");
}

TEST(StateMachine, W2_StickyTriggerFiresWhenBlendEnds) {
  State a = state("A", "A");
  StateTransition ab = cond_to("B", {cond("Go")}, 0.5f);
  a.transitions = {ab};
  State b = state("B", "B");
  b.transitions = {cond_to("C", {cond("T")})};
  Sim sim(chain({param("Go", ParameterType::kBool), param("T", ParameterType::kTrigger)}, {a, b, state("C", "C")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();  // u0
  sim.set_bool("Go", true);
  sim.tick();  // u1
  ASSERT_TRUE(sim.in_transition());
  EXPECT_EQ(sim.next(), "Base Layer.B");
  sim.set_trigger("T");
  for (int u = 2; u <= 5; ++u) {
    sim.tick();
    EXPECT_TRUE(sim.in_transition()) << "u" << u;
    EXPECT_EQ(sim.next(), "Base Layer.B") << "u" << u;
    EXPECT_TRUE(sim.trigger_set("T")) << "u" << u;  // TT8 + P5
  }
  sim.tick();  // u6
  EXPECT_EQ(sim.current(), "Base Layer.B");
  EXPECT_EQ(sim.next(), "Base Layer.C");
  EXPECT_FALSE(sim.trigger_set("T"));
}

TEST(StateMachine, T5_ExitTimeFiresOncePerLoop) {
  State a = state("A", "A");
  StateTransition t = exit_time_to("B", 0.5f);
  t.conditions = {cond("Go")};
  a.transitions = {t};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  // Without Go the crossing passes every loop; set Go after the first crossing (u5) -> waits for u15.
  sim.ticks(6);
  sim.set_bool("Go", true);
  int fired = -1;
  for (int u = 6; u < 30 && fired < 0; ++u) {
    sim.tick();
    if (sim.in_transition()) fired = u;
  }
  EXPECT_EQ(fired, 15);  // window (1.4, 1.5]
}

TEST(StateMachine, T5_BigStepSpanningLoopsFiresOnce) {
  State a = state("A", "A");
  StateTransition t = exit_time_to("B", 0.5f);
  a.transitions = {t};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick(0.1f);
  sim.tick(0.1f);  // first evaluation
  sim.tick(2.5f);  // tau 0.1 -> 2.6 spans marks 0.5, 1.5, 2.5
  EXPECT_TRUE(sim.in_transition());
}

TEST(StateMachine, T5_ExitTimeAboveOneEvaluatedOnce) {
  State a = state("A", "A");
  a.transitions = {exit_time_to("B", 2.5f)};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  // fp32 accumulation of 0.1 (D1): the first update whose tau reaches 2.5.
  float tau = 0.0f;
  int expected = 0;
  while (tau < 2.5f) {
    tau += 0.1f;
    ++expected;
  }
  EXPECT_EQ(first_transition_update(sim, 40), expected);
}

TEST(StateMachine, T5_NonLoopingStateFiresOnlyOnce) {
  State a = state("A", "A");
  StateTransition t = exit_time_to("B", 0.5f);
  t.conditions = {cond("Go")};
  a.transitions = {t};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, state("B", "B")}), {{"A", 1.0f, false, {}}, {"B", 1.0f, true, {}}});
  ASSERT_TRUE(sim.ok());
  EXPECT_FALSE(sim.rig().states[0].flags & baked::STATE_LOOPING);
  sim.ticks(7);  // past 0.5 without Go
  sim.set_bool("Go", true);
  sim.ticks(30);
  EXPECT_FALSE(sim.in_transition());
  EXPECT_EQ(sim.current(), "Base Layer.A");
}

TEST(StateMachine, T5_NegativeSpeedUsesMirroredWindow) {
  State a = state("A", "A");
  a.speed = -1.0f;
  a.transitions = {exit_time_to("B", 0.75f)};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  // tau: 0, -0.1 (first), -0.2 ... the mark -1 + 0.75 = -0.25 lies in [-0.3, -0.2) at u3.
  EXPECT_EQ(first_transition_update(sim, 20), 3);
}

TEST(StateMachine, T6_ExitTimeNeverFiresOnFirstEvaluation) {
  State a = state("A", "A");
  a.transitions = {exit_time_to("B", 0.05f)};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  // 0.05 is inside the first step (0, 0.1] -> missed; next crossing at tau 1.05 (u11).
  EXPECT_EQ(first_transition_update(sim, 30), 11);
}

TEST(StateMachine, T7_ConditionLateWaitsForNextCrossing) {
  State a = state("A", "A");
  StateTransition t = exit_time_to("B", 0.5f);
  t.conditions = {cond("Go")};
  a.transitions = {t};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.ticks(7);  // u0..u6: tau 0.6, crossing at u5 passed
  sim.set_bool("Go", true);
  sim.ticks(8);  // u7..u14
  EXPECT_FALSE(sim.in_transition());
  sim.tick();  // u15: (1.4, 1.5]
  EXPECT_TRUE(sim.in_transition());
}

TEST(StateMachine, T2_NoExitTimeNoConditionsIsIgnored) {
  State a = state("A", "A");
  a.transitions = {to_state("B")};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  EXPECT_TRUE(sim.rig().transitions[0].flags & baked::TRANS_IGNORED);
  sim.ticks(20);
  EXPECT_EQ(sim.current(), "Base Layer.A");
  EXPECT_FALSE(sim.in_transition());
}

TEST(StateMachine, T2_MuteAndSolo) {
  State a = state("A", "A");
  StateTransition muted = cond_to("B", {cond("Go")});
  muted.mute = true;
  StateTransition plain = cond_to("C", {cond("Go")});
  StateTransition solo = cond_to("D", {cond("Go")});
  solo.solo = true;
  a.transitions = {muted, plain, solo};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, state("B", "B"), state("C", "C"), state("D", "D")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.D");
}

TEST(StateMachine, T1_FirstPassingTransitionInListOrderWins) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("X")}), cond_to("C", {cond("Go")}), cond_to("D", {cond("Go")})};
  Sim sim(chain({param("Go", ParameterType::kBool), param("X", ParameterType::kTrigger)},
                {a, state("B", "B"), state("C", "C"), state("D", "D")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.C");
}

TEST(StateMachine, T1_AnyStateBeforeOwnTransitions) {
  Controller c = chain({param("Go", ParameterType::kBool)}, {state("A", "A"), state("B", "B"), state("C", "C")});
  auto& sm = c.layers[0].state_machine;
  sm.states[0].transitions = {cond_to("B", {cond("Go")})};
  sm.any_state_transitions = {cond_to("C", {cond("Go")})};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.C");
}

TEST(StateMachine, T8_SelfTransitionStartsSecondInstance) {
  State a = state("A", "A");
  StateTransition t = exit_time_to("A", 0.5f, 0.2f);
  t.offset = 0.1f;
  a.transitions = {t};
  Sim sim(chain({}, {a}));
  ASSERT_TRUE(sim.ok());
  sim.ticks(6);  // u5: (0.4, 0.5]
  ASSERT_TRUE(sim.in_transition());
  EXPECT_EQ(sim.next(), "Base Layer.A");
  EXPECT_NEAR(sim.ls().tau, 0.5f, 1e-6f);
  EXPECT_EQ(sim.ls().dst_tau, 0.1f);
  sim.tick();
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 2u);  // both instances sampled at their own times
  EXPECT_NEAR(cs[0].time, 0.6f, 1e-6f);
  EXPECT_NEAR(cs[1].time, 0.2f, 1e-6f);
  EXPECT_NEAR(cs[0].weight, 0.5f, 1e-6f);
  EXPECT_NEAR(cs[1].weight, 0.5f, 1e-6f);
}

TEST(StateMachine, T4_AnyStateCanTransitionToSelfFalseSkipsCurrent) {
  Controller c = chain({param("H", ParameterType::kTrigger)}, {state("Idle", "A"), state("Hit", "B")});
  StateTransition any = cond_to("Hit", {cond("H")}, 0.2f);
  any.can_transition_to_self = false;
  c.layers[0].state_machine.any_state_transitions = {any};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("H");
  sim.tick();
  EXPECT_EQ(sim.next(), "Base Layer.Hit");
  EXPECT_FALSE(sim.trigger_set("H"));
  sim.ticks(3);
  EXPECT_EQ(sim.current(), "Base Layer.Hit");
  EXPECT_FALSE(sim.in_transition());
  sim.set_trigger("H");  // W4: does nothing, stays set
  sim.ticks(5);
  EXPECT_FALSE(sim.in_transition());
  EXPECT_TRUE(sim.trigger_set("H"));
}

TEST(StateMachine, W4_AnyStateToSelfRestartsWithTrigger) {
  Controller c = chain({param("H", ParameterType::kTrigger)}, {state("Hit", "B")});
  StateTransition any = cond_to("Hit", {cond("H")}, 0.2f);
  any.can_transition_to_self = true;
  c.layers[0].state_machine.any_state_transitions = {any};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.ticks(3);
  sim.set_trigger("H");
  sim.tick();
  EXPECT_TRUE(sim.in_transition());
  EXPECT_EQ(sim.next(), "Base Layer.Hit");
  EXPECT_EQ(sim.ls().dst_tau, 0.0f);
  EXPECT_FALSE(sim.trigger_set("H"));
}

TEST(StateMachine, W4_AnyStateToSelfWithBoolRestartsOncePerBlend) {
  Controller c = chain({param("Hold", ParameterType::kBool)}, {state("Hit", "B")});
  StateTransition any = cond_to("Hit", {cond("Hold")}, 0.2f);
  any.can_transition_to_self = true;  // interruption None: nothing interrupts the running blend (I4)
  c.layers[0].state_machine.any_state_transitions = {any};
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Hold", true);
  int starts = 0;
  for (int i = 0; i < 12; ++i) {
    const auto& ev = sim.tick();
    for (const auto& e : ev) starts += e.kind == baked::FIRED_STATE_ENTER ? 1 : 0;
  }
  // Blend of 0.2 s = 2 updates, restarted in the update it completes: a start every 2 updates.
  EXPECT_EQ(starts, 6);
}

TEST(StateMachine, U3_ZeroDurationCompletesInStartingUpdate) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("Go")}, 0.0f)};
  State b = state("B", "B");
  b.transitions = {cond_to("C", {cond("Go")}, 0.0f)};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, b, state("C", "C")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.B");
  EXPECT_FALSE(sim.in_transition());
  EXPECT_EQ(sim.ls().tau, 0.0f);
  sim.tick();  // Z12: one transition per update
  EXPECT_EQ(sim.current(), "Base Layer.C");
}

TEST(StateMachine, U4_CreationUpdateDoesNotAdvance) {
  Sim sim(chain({}, {state("A", "A")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  EXPECT_EQ(sim.ls().tau, 0.0f);
  EXPECT_TRUE(sim.ls().flags & baked::LAYER_STATE_CUR_NEW);
  sim.tick();
  EXPECT_FLOAT_EQ(sim.ls().tau, 0.1f);
  EXPECT_FALSE(sim.ls().flags & baked::LAYER_STATE_CUR_HAS_PREV);
  sim.tick();
  EXPECT_TRUE(sim.ls().flags & baked::LAYER_STATE_CUR_HAS_PREV);
}

TEST(StateMachine, SM7_FirstTickEntersDefaultState) {
  Controller c = chain({}, {state("A", "A"), state("B", "B")});
  c.layers[0].state_machine.default_state = "B";
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(sim.ls().current_state, baked::PC_NONE);
  const auto& ev = sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.B");
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, baked::FIRED_STATE_ENTER);
}

TEST(StateMachine, TT1_NormalizedDurationFollowsSourceLength) {
  State a = state("A", "A");
  StateTransition t = cond_to("B", {cond("Go")}, 0.5f);
  t.has_fixed_duration = false;
  a.transitions = {t};
  // A is 2 s long: normalized 0.5 = 1 s; each update advances tau_A by 0.05 -> p += 0.1.
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, state("B", "B")}), {{"A", 2.0f, true, {}}, {"B", 1.0f, true, {}}});
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.tick();
  ASSERT_TRUE(sim.in_transition());
  sim.tick();
  EXPECT_NEAR(sim.ls().progress, 0.1f, 1e-6f);
}

TEST(StateMachine, TT2_NormalizedProgressIncludesSourceSpeed) {
  State a = state("A", "A");
  a.speed = 2.0f;
  StateTransition t = cond_to("B", {cond("Go")}, 0.5f);
  t.has_fixed_duration = false;
  a.transitions = {t};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.tick();
  sim.tick();
  EXPECT_NEAR(sim.ls().progress, 0.4f, 1e-6f);  // |dtau| = 0.2 / 0.5
}

TEST(StateMachine, TT3_OffsetAndTT5_LinearWeights) {
  State a = state("A", "A");
  StateTransition t = cond_to("B", {cond("Go")}, 0.4f);
  t.offset = 0.25f;
  a.transitions = {t};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.tick();
  EXPECT_EQ(sim.ls().dst_tau, 0.25f);
  auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);  // destination at p = 0 has weight 0 (B6)
  EXPECT_EQ(cs[0].weight, 1.0f);
  sim.tick();
  cs = sim.contributors();
  ASSERT_EQ(cs.size(), 2u);
  EXPECT_NEAR(cs[0].weight, 0.75f, 1e-6f);
  EXPECT_NEAR(cs[1].weight, 0.25f, 1e-6f);
  EXPECT_NEAR(cs[1].time, 0.35f, 1e-6f);
}

TEST(StateMachine, TT8_NoOwnTransitionsDuringBlend) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("Go")}, 1.0f)};
  State b = state("B", "B");
  b.transitions = {cond_to("C", {cond("Go")}, 0.1f)};
  Sim sim(chain({param("Go", ParameterType::kBool)}, {a, b, state("C", "C")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_bool("Go", true);
  sim.ticks(5);
  EXPECT_EQ(sim.next(), "Base Layer.B");
}

TEST(StateMachine, S1_SpeedMultiplierParameter) {
  State a = state("A", "A");
  a.speed = 2.0f;
  a.speed_parameter = "Mul";
  Sim sim(chain({param("Mul", ParameterType::kFloat, 0.5f)}, {a}));
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);
  EXPECT_NEAR(sim.ls().tau, 0.1f, 1e-6f);
  sim.set_float("Mul", 0.0f);
  sim.tick();
  EXPECT_NEAR(sim.ls().tau, 0.1f, 1e-6f);  // 0 freezes
}

TEST(StateMachine, S2_EmptyStateLastsOneSecond) {
  State a = state("A");
  a.transitions = {exit_time_to("B", 0.5f)};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(first_transition_update(sim, 20), 5);
  EXPECT_TRUE(sim.contributors().size() <= 1u);
}

TEST(StateMachine, S3_ClipLengthScalesTau) {
  Sim sim(chain({}, {state("A", "A")}), {{"A", 2.0f, true, {}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);
  EXPECT_NEAR(sim.ls().tau, 0.05f, 1e-7f);
}

TEST(StateMachine, S4_TauKeepsGrowingAfterNonLoopingEnd) {
  Sim sim(chain({}, {state("A", "A")}), {{"A", 1.0f, false, {}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(16);
  EXPECT_NEAR(sim.ls().tau, 1.5f, 1e-5f);
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].time, 1.0f);  // S7 clamp
}

TEST(StateMachine, S5_MotionTimeParameterDrivesTauAndExitTime) {
  State a = state("A", "A");
  a.time_parameter = "T";
  a.transitions = {exit_time_to("B", 0.5f)};
  Sim sim(chain({param("T", ParameterType::kFloat)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.ticks(3);
  EXPECT_EQ(sim.ls().tau, 0.0f);
  sim.set_float("T", 0.4f);
  sim.tick();
  EXPECT_EQ(sim.ls().tau, 0.4f);
  EXPECT_FALSE(sim.in_transition());
  sim.set_float("T", 0.6f);
  sim.tick();
  EXPECT_TRUE(sim.in_transition());
}

TEST(StateMachine, S6_CycleOffsetShiftsSamplingNotTau) {
  State a = state("A", "A");
  a.cycle_offset = 0.25f;
  Sim sim(chain({}, {a}));
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);
  EXPECT_NEAR(sim.ls().tau, 0.1f, 1e-7f);
  EXPECT_NEAR(sim.contributors()[0].time, 0.35f, 1e-6f);
}

TEST(StateMachine, S6_CycleOffsetParameter) {
  State a = state("A", "A");
  a.cycle_offset = 0.25f;
  a.cycle_offset_parameter = "Off";
  Sim sim(chain({param("Off", ParameterType::kFloat, 0.5f)}, {a}));
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);
  EXPECT_NEAR(sim.contributors()[0].time, 0.6f, 1e-6f);
}

TEST(StateMachine, S7_LoopingClipWrapsAndRespectsStartTime) {
  Sim sim(chain({}, {state("A", "A")}), {{"A", 1.0f, true, {}, 2.0f}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(14);  // tau 1.3
  EXPECT_NEAR(sim.contributors()[0].time, 2.3f, 1e-5f);
}

TEST(StateMachine, S8_LoopFlagFromClipsAndTrees) {
  Controller c = chain({param("x", ParameterType::kFloat)}, {state("A", "A"), state("N", "N"), state("T1"), state("T2")});
  auto tree = [](const std::string& c1, const std::string& c2) {
    auto t = std::make_shared<BlendTree>();
    t->parameter = "x";
    ChildMotion m1, m2;
    m1.motion.clip = c1;
    m2.motion.clip = c2;
    m2.threshold = 1.0f;
    t->children = {m1, m2};
    return t;
  };
  c.layers[0].state_machine.states[2].motion.tree = tree("A", "B");
  c.layers[0].state_machine.states[3].motion.tree = tree("A", "N");
  Sim sim(c, {{"A", 1.0f, true, {}}, {"B", 1.0f, true, {}}, {"N", 1.0f, false, {}}});
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  EXPECT_TRUE(sim.rig().states[0].flags & baked::STATE_LOOPING);
  EXPECT_FALSE(sim.rig().states[1].flags & baked::STATE_LOOPING);
  EXPECT_TRUE(sim.rig().states[2].flags & baked::STATE_LOOPING);
  EXPECT_FALSE(sim.rig().states[3].flags & baked::STATE_LOOPING);
}

// ---- parameters, triggers, conditions -------------------------------------------------------------

TEST(Parameters, P2_DefaultsApplied) {
  Controller c = chain({param("f", ParameterType::kFloat, 1.5f), param("i", ParameterType::kInt, -3.0f),
                        param("b", ParameterType::kBool, 1.0f), param("t", ParameterType::kTrigger)},
                       {state("A", "A")});
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(sim.param_bits("f"), std::bit_cast<std::uint32_t>(1.5f));
  EXPECT_EQ(static_cast<std::int32_t>(sim.param_bits("i")), -3);
  EXPECT_EQ(sim.param_bits("b"), 1u);
  EXPECT_EQ(sim.param_bits("t"), 0u);
}

TEST(Parameters, P8_LastWriteWins) {
  Sim sim(chain({param("f", ParameterType::kFloat)}, {state("A", "A")}));
  ASSERT_TRUE(sim.ok());
  sim.set_float("f", 1.0f);
  sim.set_float("f", 2.0f);
  sim.tick();
  EXPECT_EQ(sim.param_bits("f"), std::bit_cast<std::uint32_t>(2.0f));
  EXPECT_TRUE(sim.inst().pending_writes.empty());
}

TEST(Parameters, P4_TriggerConsumedOnlyWhenTaken) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("T"), cond("Go")})};
  Sim sim(chain({param("T", ParameterType::kTrigger), param("Go", ParameterType::kBool)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("T");
  sim.ticks(5);  // P5(a): other condition false -> not consumed
  EXPECT_TRUE(sim.trigger_set("T"));
  sim.set_bool("Go", true);
  sim.tick();
  EXPECT_TRUE(sim.in_transition());
  EXPECT_FALSE(sim.trigger_set("T"));
}

TEST(Parameters, P4_AllTriggersOfTakenTransitionCleared) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("T1"), cond("T2")})};
  Sim sim(chain({param("T1", ParameterType::kTrigger), param("T2", ParameterType::kTrigger),
                 param("T3", ParameterType::kTrigger)},
                {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("T1");
  sim.set_trigger("T2");
  sim.set_trigger("T3");
  sim.tick();
  EXPECT_TRUE(sim.in_transition());
  EXPECT_FALSE(sim.trigger_set("T1"));
  EXPECT_FALSE(sim.trigger_set("T2"));
  EXPECT_TRUE(sim.trigger_set("T3"));
}

TEST(Parameters, P5_TriggerForExitTimeTransitionWaitsForMark) {
  State a = state("A", "A");
  StateTransition t = exit_time_to("B", 0.5f);
  t.conditions = {cond("T")};
  a.transitions = {t};
  Sim sim(chain({param("T", ParameterType::kTrigger)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("T");
  sim.ticks(4);  // u1..u4
  EXPECT_FALSE(sim.in_transition());
  EXPECT_TRUE(sim.trigger_set("T"));
  sim.tick();  // u5
  EXPECT_TRUE(sim.in_transition());
  EXPECT_FALSE(sim.trigger_set("T"));
}

TEST(Parameters, P6_SettingSetTriggerTwiceDoesNotQueue) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("T")}, 0.0f)};
  State b = state("B", "B");
  b.transitions = {cond_to("A", {cond("T")}, 0.0f)};
  Sim sim(chain({param("T", ParameterType::kTrigger)}, {a, b}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("T");
  sim.set_trigger("T");
  sim.tick();
  EXPECT_EQ(sim.current(), "Base Layer.B");
  sim.ticks(3);
  EXPECT_EQ(sim.current(), "Base Layer.B");
}

TEST(Parameters, P7_TwoLayersConsumeSameTrigger) {
  Controller c = chain({param("T", ParameterType::kTrigger)}, {state("A", "A"), state("B", "B")});
  c.layers[0].state_machine.states[0].transitions = {cond_to("B", {cond("T")})};
  Layer l1 = c.layers[0];
  l1.name = "Upper";
  l1.default_weight = 0.0f;
  c.layers.push_back(l1);
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("T");
  sim.tick();
  EXPECT_EQ(sim.next(0), "Base Layer.B");
  EXPECT_EQ(sim.next(1), "Upper.B");  // L3: weight 0 still runs
  EXPECT_FALSE(sim.trigger_set("T"));
}

TEST(Conditions, C1_EmptyConditionListWithExitTimeIsTrue) {
  State a = state("A", "A");
  a.transitions = {exit_time_to("B", 0.5f)};
  Sim sim(chain({}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(first_transition_update(sim, 10), 5);
}

struct CondCase {
  ParameterType type;
  ConditionMode mode;
  float threshold;
  std::uint32_t bits;
  bool expect;
};

bool condition_result(const CondCase& k) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("p", k.mode, k.threshold)}, 0.0f)};
  Sim sim(chain({param("p", k.type)}, {a, state("B", "B")}));
  EXPECT_TRUE(sim.ok());
  sim.tick();
  sim.set_bits("p", k.bits);
  sim.tick();
  return sim.current() == "Base Layer.B";
}

TEST(Conditions, C2_ModesOnMatchingTypes) {
  const std::uint32_t f05 = std::bit_cast<std::uint32_t>(0.5f);
  const CondCase cases[] = {
      {ParameterType::kBool, ConditionMode::kIf, 0, 1, true},
      {ParameterType::kBool, ConditionMode::kIf, 0, 0, false},
      {ParameterType::kBool, ConditionMode::kIfNot, 0, 0, true},
      {ParameterType::kBool, ConditionMode::kIfNot, 0, 1, false},
      {ParameterType::kFloat, ConditionMode::kGreater, 0.5f, f05, false},  // strict
      {ParameterType::kFloat, ConditionMode::kGreater, 0.4f, f05, true},
      {ParameterType::kFloat, ConditionMode::kLess, 0.5f, f05, false},
      {ParameterType::kFloat, ConditionMode::kLess, 0.6f, f05, true},
      {ParameterType::kInt, ConditionMode::kEquals, 3.0f, 3u, true},
      {ParameterType::kInt, ConditionMode::kEquals, 3.0f, 4u, false},
      {ParameterType::kInt, ConditionMode::kNotEqual, 3.0f, 4u, true},
      {ParameterType::kInt, ConditionMode::kNotEqual, 3.0f, 3u, false},
      {ParameterType::kTrigger, ConditionMode::kIf, 0, 1, true},
  };
  for (const CondCase& k : cases)
    EXPECT_EQ(condition_result(k), k.expect) << "type " << int(k.type) << " mode " << int(k.mode) << " bits " << k.bits;
}

TEST(Conditions, C4_OffLabelCombinations) {
  const std::uint32_t f0 = std::bit_cast<std::uint32_t>(0.0f);
  const std::uint32_t f2 = std::bit_cast<std::uint32_t>(2.0f);
  const CondCase cases[] = {
      {ParameterType::kFloat, ConditionMode::kIf, 0, f2, true},
      {ParameterType::kFloat, ConditionMode::kIf, 0, f0, false},
      {ParameterType::kFloat, ConditionMode::kIfNot, 0, f0, true},
      {ParameterType::kInt, ConditionMode::kIf, 0, 5u, true},
      {ParameterType::kTrigger, ConditionMode::kIfNot, 0, 0u, true},
      {ParameterType::kBool, ConditionMode::kGreater, 0.5f, 1u, true},
      {ParameterType::kBool, ConditionMode::kEquals, 1.0f, 1u, true},
      {ParameterType::kTrigger, ConditionMode::kLess, 0.5f, 0u, true},
  };
  for (const CondCase& k : cases)
    EXPECT_EQ(condition_result(k), k.expect) << "type " << int(k.type) << " mode " << int(k.mode) << " bits " << k.bits;
}

TEST(Conditions, C4_IfNotNeverConsumesTrigger) {
  State a = state("A", "A");
  a.transitions = {cond_to("B", {cond("T", ConditionMode::kIfNot), cond("Go")})};
  Sim sim(chain({param("T", ParameterType::kTrigger), param("Go", ParameterType::kTrigger)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Go");
  sim.tick();
  EXPECT_TRUE(sim.in_transition());
  EXPECT_FALSE(sim.trigger_set("Go"));
}

TEST(Conditions, C5_IntComparedAsFloatExactly) {
  EXPECT_TRUE(condition_result({ParameterType::kInt, ConditionMode::kGreater, 2.5f, 3u, true}));
  EXPECT_FALSE(condition_result({ParameterType::kInt, ConditionMode::kEquals, 2.5f, 2u, false}));
  EXPECT_TRUE(condition_result({ParameterType::kInt, ConditionMode::kLess, -1.5f, static_cast<std::uint32_t>(-2), true}));
}

}  // namespace
}  // namespace posecast::test
