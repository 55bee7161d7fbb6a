// State machine: layers and synced layers (spec §10 L2, L3, L8, L9) and events (§12 E2-E6,
// state enter/exit).
#include <gtest/gtest.h>

#include "state_machine_test_util.h"

namespace posecast::test {
namespace {

using baked::FiredEvent;

std::vector<FiredEvent> anim_events(const std::vector<FiredEvent>& all) {
  std::vector<FiredEvent> out;
  for (const FiredEvent& e : all)
    if (e.kind == baked::FIRED_ANIMATION_EVENT) out.push_back(e);
  return out;
}

int count_anim_events(Sim& sim, int updates, float dt = 0.1f) {
  int n = 0;
  for (int i = 0; i < updates; ++i) n += static_cast<int>(anim_events(sim.tick(dt)).size());
  return n;
}

StateTransition go_to(const std::string& dst, const std::string& p, float duration) {
  StateTransition t = to_state(dst);
  t.conditions = {cond(p)};
  t.duration = duration;
  return t;
}

// ---- layers -------------------------------------------------------------------------------

TEST(Layers, L2_BaseLayerWeightIsAlwaysOne) {
  Controller c = single_layer({}, {state("A", "A")});
  c.layers[0].default_weight = 0.3f;
  Layer upper = c.layers[0];
  upper.name = "Upper";
  upper.default_weight = 0.4f;
  c.layers.push_back(upper);
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(sim.ls(0).weight, 1.0f);
  EXPECT_EQ(sim.ls(1).weight, 0.4f);
  sim.tick();
  EXPECT_EQ(sim.request(0).layer_weight, 1.0f);
  EXPECT_EQ(sim.request(1).layer_weight, 0.4f);
  // Each layer writes its contributors into its own slot range.
  ASSERT_EQ(sim.contributors(1).size(), 1u);
  EXPECT_EQ(sim.contributors(1)[0].clip, sim.clip_index("A"));
}

TEST(Layers, L3_ZeroWeightLayerRunsItsStateMachine) {
  Controller c = single_layer({}, {state("A", "A"), state("B", "B")});
  StateTransition t = to_state("B");
  t.has_exit_time = true;
  t.exit_time = 0.5f;
  Layer upper = layer("Upper");
  upper.default_weight = 0.0f;
  upper.state_machine.states = {state("A", "A"), state("B", "B")};
  upper.state_machine.states[0].transitions = {t};
  c.layers.push_back(upper);
  Sim sim(c);
  ASSERT_TRUE(sim.ok());
  sim.ticks(6);
  EXPECT_EQ(sim.next(1), "Upper.B");
}

// Base: A -(Go, 0.5 s)-> B; synced layer "Sync" overrides B with clip D and A with clip C.
Controller synced_controller(bool affects_timing, bool override_a) {
  State a = state("A", "A");
  a.transitions = {go_to("B", "Go", 0.5f)};
  Controller c = single_layer({param("Go", ParameterType::kBool)}, {a, state("B", "B")});
  Layer s = layer("Sync");
  s.synced_layer_index = 0;
  s.default_weight = 0.5f;
  s.synced_affects_timing = affects_timing;
  Layer::MotionOverride ob;
  ob.state_path = "B";
  ob.motion.clip = "D";
  s.synced_motions = {ob};
  if (override_a) {
    Layer::MotionOverride oa;
    oa.state_path = "A";
    oa.motion.clip = "C";
    s.synced_motions.push_back(oa);
  }
  c.layers.push_back(s);
  return c;
}

TEST(Layers, L8_SyncedLayerMirrorsStateWithOwnMotions) {
  Sim sim(synced_controller(false, false), {{"A", 1.0f, true, {}}, {"B", 1.0f, true, {}}, {"C", 2.0f, true, {}}, {"D", 1.0f, true, {}}});
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick();
  EXPECT_EQ(sim.current(1), "Base Layer.A");
  EXPECT_TRUE(sim.contributors(1).empty());  // A has no override: no motion in the synced layer
  sim.set_bool("Go", true);
  sim.ticks(3);
  EXPECT_EQ(sim.next(1), "Base Layer.B");
  EXPECT_EQ(sim.ls(1).progress, sim.ls(0).progress);
  EXPECT_EQ(sim.ls(1).weight, 0.5f);
  const auto cs = sim.contributors(1);
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("D"));
  EXPECT_NEAR(cs[0].weight, sim.ls(0).progress, 1e-6f);
  EXPECT_EQ(sim.request(1).layer_weight, 0.5f);
}

TEST(Layers, L9_SyncedTimingUsesBaseDurationsByDefault) {
  Sim sim(synced_controller(false, true), {{"A", 1.0f, true, {}}, {"B", 1.0f, true, {}}, {"C", 2.0f, true, {}}, {"D", 1.0f, true, {}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);
  EXPECT_NEAR(sim.ls(0).tau, 0.1f, 1e-7f);
  EXPECT_NEAR(sim.contributors(1)[0].time, 0.2f, 1e-6f);  // C (2 s) stretched to A's phase
}

TEST(Layers, L9_SyncedLayerAffectsTiming) {
  Sim sim(synced_controller(true, true), {{"A", 1.0f, true, {}}, {"B", 1.0f, true, {}}, {"C", 2.0f, true, {}}, {"D", 1.0f, true, {}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);
  // L = (1 - 0.5)*1 + 0.5*2 = 1.5 s
  EXPECT_NEAR(sim.ls(0).tau, 0.1f / 1.5f, 1e-7f);
  EXPECT_EQ(sim.ls(1).tau, sim.ls(0).tau);
}


TEST(Layers, L8_SyncedLayerMirrorsInterruptionWithItsOwnFrozenPose) {
  State a = state("A", "A");
  StateTransition ab = go_to("B", "Y", 1.0f);
  ab.interruption_source = InterruptionSource::kSource;
  a.transitions = {go_to("B", "X", 0.5f), ab};
  // A->B (X) has the same destination as the active A->B (Y): skipped (I5). Use C instead.
  a.transitions[0].target.path = "C";
  Controller c = single_layer({param("X", ParameterType::kTrigger), param("Y", ParameterType::kTrigger)},
                        {a, state("B", "B"), state("C", "C")});
  Layer s = layer("Sync");
  s.synced_layer_index = 0;
  Layer::MotionOverride oa, ob;
  oa.state_path = "A";
  oa.motion.clip = "D";
  ob.state_path = "B";
  ob.motion.clip = "D";
  s.synced_motions = {oa, ob};
  c.layers.push_back(s);
  Sim sim(c);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick();
  sim.set_trigger("Y");
  sim.ticks(3);
  sim.set_trigger("X");
  sim.tick();
  ASSERT_TRUE(sim.from_frozen(0));
  EXPECT_TRUE(sim.from_frozen(1));
  EXPECT_EQ(sim.request(1).flags, baked::LAYER_POSE_CAPTURE_FROZEN);
  const auto cs = sim.contributors(1);  // the synced layer's own pre-interruption blend: D and D
  ASSERT_EQ(cs.size(), 2u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("D"));
  EXPECT_EQ(cs[1].clip, sim.clip_index("D"));
  EXPECT_NEAR(cs[0].weight + cs[1].weight, 1.0f, 1e-6f);
  sim.tick();
  EXPECT_EQ(sim.request(1).flags, baked::LAYER_POSE_USE_FROZEN);
  EXPECT_TRUE(sim.contributors(1).empty());  // C has no override
}

// ---- events -------------------------------------------------------------------------------

TEST(Events, E2_LoopingClipFiresOncePerLoop) {
  Sim sim(single_layer({}, {state("A", "A")}), {{"A", 1.0f, true, {0.5f}}});
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(count_anim_events(sim, 25), 2);  // tau up to 2.4: marks 0.5 and 1.5
}

TEST(Events, E3_EventAtStartFiresOnFirstEvaluation) {
  Sim sim(single_layer({}, {state("A", "A")}), {{"A", 1.0f, true, {0.0f}}});
  ASSERT_TRUE(sim.ok());
  EXPECT_TRUE(anim_events(sim.tick()).empty());  // creation update: not advanced
  const auto ev = anim_events(sim.tick());
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].event_index, 0u);
  EXPECT_EQ(count_anim_events(sim, 8), 0);  // tau 0.2 .. 0.9
  EXPECT_EQ(count_anim_events(sim, 2), 1);  // wraps at 1.0
}

TEST(Events, E3_LargeStepFiresEveryWholeLoop) {
  Sim sim(single_layer({}, {state("A", "A")}), {{"A", 1.0f, true, {0.5f}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);  // tau 0.1
  EXPECT_EQ(anim_events(sim.tick(2.5f)).size(), 3u);  // (0.1, 2.6]: 0.5, 1.5, 2.5
}

TEST(Events, E3_NonLoopingClipStopsAtEnd) {
  Sim sim(single_layer({}, {state("A", "A")}), {{"A", 1.0f, false, {0.5f, 1.0f}}});
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(count_anim_events(sim, 40), 2);  // each once, none after clamping
}

TEST(Events, E3_BackwardPlayMirrorsIntervals) {
  State a = state("A", "A");
  a.speed = -1.0f;
  Sim sim(single_layer({}, {a}), {{"A", 1.0f, true, {0.25f, 0.5f}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(5);  // tau -0.4: crossed 0.75-1 (no event), -0.5 + ... 
  // Collect the order over a full backwards loop: 0.5 (at -0.5) comes before 0.25 (at -0.75).
  std::vector<std::uint32_t> order;
  for (int i = 0; i < 5; ++i)
    for (const auto& e : anim_events(sim.tick())) order.push_back(e.event_index);
  ASSERT_EQ(order.size(), 2u);
  EXPECT_EQ(order[0], 1u);
  EXPECT_EQ(order[1], 0u);
}

TEST(Events, E3_BackwardLargeStepOrderedInPlayDirection) {
  State a = state("A", "A");
  a.speed = -1.0f;
  Sim sim(single_layer({}, {a}), {{"A", 1.0f, true, {0.25f, 0.5f}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);                             // tau -0.1
  const auto ev = anim_events(sim.tick(1.0f));  // [-1.1, -0.1): 0.5 at -0.5 then 0.25 at -0.75
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].event_index, 1u);
  EXPECT_EQ(ev[1].event_index, 0u);
}

TEST(Events, E4_BlendLeavesWithPositiveWeightFire) {
  auto t = std::make_shared<BlendTree>();
  t->parameter = "x";
  ChildMotion w, r;
  w.motion.clip = "walk";
  r.motion.clip = "run";
  r.threshold = 1.0f;
  t->children = {w, r};
  State s = state("Move");
  s.motion.tree = t;
  Sim sim(single_layer({param("x", ParameterType::kFloat, 0.5f)}, {s}),
          {{"walk", 1.0f, true, {0.5f}}, {"run", 1.0f, true, {0.5f}}});
  ASSERT_TRUE(sim.ok());
  std::vector<FiredEvent> all;
  for (int i = 0; i < 8; ++i)
    for (const auto& e : anim_events(sim.tick())) all.push_back(e);
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0].clip, sim.clip_index("walk"));  // leaf order (E6)
  EXPECT_EQ(all[1].clip, sim.clip_index("run"));
  EXPECT_FLOAT_EQ(all[0].weight, 0.5f);
  EXPECT_FLOAT_EQ(all[1].weight, 0.5f);
  sim.set_float("x", 0.0f);
  int run_events = 0;
  for (int i = 0; i < 10; ++i)
    for (const auto& e : anim_events(sim.tick())) run_events += e.clip == sim.clip_index("run") ? 1 : 0;
  EXPECT_EQ(run_events, 0);  // weight 0 fires nothing
}

TEST(Events, E4_FrozenPoseFiresNothing) {
  State a = state("A", "A");
  StateTransition ab = go_to("B", "Y", 1.0f);
  ab.interruption_source = InterruptionSource::kSource;
  a.transitions = {go_to("C", "X", 2.0f), ab};
  Controller c = single_layer({param("X", ParameterType::kTrigger), param("Y", ParameterType::kTrigger)},
                        {a, state("B", "B"), state("C", "C")});
  Sim sim(c, {{"A", 1.0f, true, {0.5f}}, {"B", 1.0f, true, {0.5f}}, {"C", 1.0f, true, {}}});
  ASSERT_TRUE(sim.ok());
  sim.tick();
  sim.set_trigger("Y");
  sim.tick();
  sim.set_trigger("X");
  sim.tick();
  ASSERT_TRUE(sim.from_frozen());
  EXPECT_EQ(count_anim_events(sim, 15), 0);
}

TEST(Events, E5_EventsFireRegardlessOfLayerWeight) {
  Controller c = single_layer({}, {state("A")});
  Layer upper = layer("Upper");
  upper.default_weight = 0.0f;
  upper.state_machine.states = {state("A", "A")};
  c.layers.push_back(upper);
  Sim sim(c, {{"A", 1.0f, true, {0.5f}}});
  ASSERT_TRUE(sim.ok());
  std::vector<FiredEvent> all;
  for (int i = 0; i < 8; ++i)
    for (const auto& e : anim_events(sim.tick())) all.push_back(e);
  ASSERT_EQ(all.size(), 1u);
  EXPECT_EQ(all[0].layer, 1u);
  EXPECT_EQ(all[0].layer_weight, 0.0f);
  EXPECT_EQ(all[0].weight, 1.0f);
}

TEST(Events, E6_OrderLayerThenSourceThenDestination) {
  Controller c = single_layer({}, {state("A", "A")});
  Layer upper = layer("Upper");
  upper.state_machine.states = {state("U", "C")};
  c.layers.insert(c.layers.begin() + 1, upper);
  Sim sim(c, {{"A", 1.0f, true, {0.45f}}, {"C", 1.0f, true, {0.45f}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(5);
  const auto ev = anim_events(sim.tick());  // (0.4, 0.5] in both layers
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].layer, 0u);
  EXPECT_EQ(ev[0].clip, sim.clip_index("A"));
  EXPECT_EQ(ev[1].layer, 1u);
  EXPECT_EQ(ev[1].clip, sim.clip_index("C"));
}

TEST(Events, E6_SourceBeforeDestinationInOneUpdate) {
  State a = state("A", "A");
  a.transitions = {go_to("B", "Go", 1.0f)};
  Sim sim(single_layer({param("Go", ParameterType::kBool)}, {a, state("B", "B")}),
          {{"A", 1.0f, true, {0.55f}}, {"B", 1.0f, true, {0.15f}}});
  ASSERT_TRUE(sim.ok());
  sim.ticks(4);  // A tau 0.3
  sim.set_bool("Go", true);
  sim.tick();    // A 0.4, B created
  sim.tick();    // A 0.5, B 0.1 (first evaluation [0, 0.1])
  const auto ev = anim_events(sim.tick());  // A (0.5, 0.6] has 0.55, B (0.1, 0.2] has 0.15
  ASSERT_EQ(ev.size(), 2u);
  EXPECT_EQ(ev[0].clip, sim.clip_index("A"));
  EXPECT_NEAR(ev[0].weight, 0.8f, 1e-5f);
  EXPECT_EQ(ev[1].clip, sim.clip_index("B"));
  EXPECT_NEAR(ev[1].weight, 0.2f, 1e-5f);
  EXPECT_EQ(ev[0].state, sim.state_index("Base Layer.A"));
  EXPECT_EQ(ev[1].state, sim.state_index("Base Layer.B"));
}

TEST(Events, StateEnterAndExitEvents) {
  State a = state("A", "A");
  a.transitions = {go_to("B", "Go", 0.2f)};
  Sim sim(single_layer({param("Go", ParameterType::kBool)}, {a, state("B", "B")}));
  ASSERT_TRUE(sim.ok());
  auto ev = sim.tick();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, baked::FIRED_STATE_ENTER);
  EXPECT_EQ(ev[0].state, sim.state_index("Base Layer.A"));
  sim.set_bool("Go", true);
  ev = sim.tick();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, baked::FIRED_STATE_ENTER);
  EXPECT_EQ(ev[0].state, sim.state_index("Base Layer.B"));
  EXPECT_EQ(ev[0].clip, baked::PC_NONE);
  sim.tick();
  ev = sim.tick();  // p = 1: A exits
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].kind, baked::FIRED_STATE_EXIT);
  EXPECT_EQ(ev[0].state, sim.state_index("Base Layer.A"));
}

TEST(Events, E4_ReportsUnitSlot) {
  Sim sim(single_layer({}, {state("A", "A")}), {{"A", 1.0f, true, {0.5f}}}, 3);
  ASSERT_TRUE(sim.ok());
  sim.ticks(5);
  const auto ev = anim_events(sim.tick());
  ASSERT_EQ(ev.size(), 3u);
  for (std::uint32_t u = 0; u < 3; ++u) EXPECT_EQ(ev[u].unit, u);  // units ascending
}

}  // namespace
}  // namespace posecast::test
