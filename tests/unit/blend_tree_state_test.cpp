// Blend trees inside states: durations, phases, nesting and contributors (spec §13.1, W5).
#include <gtest/gtest.h>

#include <utility>
#include <vector>

#include "core/runtime/cpu/motion_eval.h"
#include "state_machine_test_util.h"

namespace posecast::test {
namespace {

ChildMotion child(const std::string& clip, float threshold, float ts = 1.0f) {
  ChildMotion m;
  m.motion.clip = clip;
  m.threshold = threshold;
  m.time_scale = ts;
  return m;
}

std::shared_ptr<BlendTree> tree1d(const std::string& p, std::vector<ChildMotion> children) {
  auto t = std::make_shared<BlendTree>();
  t->name = "tree";
  t->type = BlendTreeType::kSimple1D;
  t->parameter = p;
  t->children = std::move(children);
  return t;
}

Controller tree_state(std::shared_ptr<BlendTree> tree, std::vector<Parameter> params) {
  Controller c;
  c.parameters = std::move(params);
  Layer l = layer("Base Layer");
  State s = state("Move");
  s.motion.tree = std::move(tree);
  l.state_machine.states = {s};
  c.layers = {l};
  return c;
}

const std::vector<ClipSpec> kWalkRun = {{"walk", 1.0f, true, {}}, {"run", 0.5f, true, {}}, {"idle", 2.0f, true, {}}};

TEST(BlendTreeState, W5_DurationAndPhase) {
  Sim sim(tree_state(tree1d("speed", {child("walk", 0.0f), child("run", 1.0f)}), {param("speed", ParameterType::kFloat, 0.5f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick(0.1f);     // create
  sim.tick(0.375f);   // L = 0.5*1 + 0.5*0.5 = 0.75 s -> tau 0.5
  EXPECT_FLOAT_EQ(sim.ls().tau, 0.5f);
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 2u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("walk"));
  EXPECT_FLOAT_EQ(cs[0].weight, 0.5f);
  EXPECT_FLOAT_EQ(cs[0].time, 0.5f);
  EXPECT_EQ(cs[1].clip, sim.clip_index("run"));
  EXPECT_FLOAT_EQ(cs[1].weight, 0.5f);
  EXPECT_FLOAT_EQ(cs[1].time, 0.25f);
}

TEST(BlendTreeState, B2_TimeScaleDividesDurationAndZeroBecomesHundredth) {
  Sim sim(tree_state(tree1d("speed", {child("walk", 0.0f, 2.0f), child("run", 1.0f, 0.0f)}),
                     {param("speed", ParameterType::kFloat, 0.0f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok());
  EXPECT_EQ(sim.rig().blend_children[1].time_scale, 0.01f);
  cpu::MotionEval me;
  const std::uint32_t params[1] = {std::bit_cast<std::uint32_t>(0.0f)};
  cpu::evaluate_motion(sim.rig(), params, baked::MOTION_BLEND_TREE, 0, me);
  EXPECT_FLOAT_EQ(me.duration, 0.5f);  // walk 1 s / ts 2
  const std::uint32_t params1[1] = {std::bit_cast<std::uint32_t>(1.0f)};
  cpu::evaluate_motion(sim.rig(), params1, baked::MOTION_BLEND_TREE, 0, me);
  EXPECT_FLOAT_EQ(me.duration, 50.0f);  // run 0.5 s / 0.01
}

// The baker leaves each child's length (B2) and a 1D node's inverse threshold gaps (B12) in the
// child, computed with the divisions the update made per unit before; an empty child counts 1 s.
TEST(BlendTreeState, B2_B12_ChildLengthsAndGapsAreBakedAsTheUpdatesDivisions) {
  ChildMotion empty;
  empty.threshold = 3.0f;
  empty.time_scale = -4.0f;
  Sim sim(tree_state(tree1d("speed", {child("walk", 0.0f, 2.0f), child("run", 1.0f, 0.0f), empty}),
                     {param("speed", ParameterType::kFloat, 0.0f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  const auto& ch = sim.rig().blend_children;
  ASSERT_EQ(ch.size(), 3u);
  const float walk = sim.rig().clips[sim.clip_index("walk")].duration;
  const float run = sim.rig().clips[sim.clip_index("run")].duration;
  EXPECT_EQ(ch[0].fixed_length, walk / 2.0f);
  EXPECT_EQ(ch[1].fixed_length, run / 0.01f);
  EXPECT_EQ(ch[2].fixed_length, 1.0f / 4.0f);
  EXPECT_EQ(ch[0].inv_gap, 1.0f / (1.0f - 0.0f));
  EXPECT_EQ(ch[1].inv_gap, 1.0f / (3.0f - 1.0f));
  EXPECT_EQ(ch[2].inv_gap, 0.0f);  // the last child has no gap above it
  // Between thresholds 1 and 3: run 1/2, empty 1/2, so the tree lasts 0.5 * 50 s + 0.5 * 0.25 s.
  cpu::MotionEval me;
  const std::uint32_t params[1] = {std::bit_cast<std::uint32_t>(2.0f)};
  cpu::evaluate_motion(sim.rig(), params, baked::MOTION_BLEND_TREE, 0, me);
  EXPECT_FLOAT_EQ(me.duration, 0.5f * 50.0f + 0.5f * 0.25f);
}

TEST(BlendTreeState, B3_NegativeTimeScalePlaysBackwardAndChildOffset) {
  ChildMotion back = child("walk", 0.0f, -1.0f);
  back.cycle_offset = 0.1f;
  Sim sim(tree_state(tree1d("speed", {back, child("run", 1.0f)}), {param("speed", ParameterType::kFloat, 0.0f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok());
  sim.ticks(3);  // tau 0.2
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_NEAR(cs[0].time, 0.9f, 1e-6f);  // frac(-0.2 + 0.1)
}

TEST(BlendTreeState, B4_NestedTreesMultiplyWeights) {
  auto inner = tree1d("y", {child("run", 0.0f), child("idle", 1.0f)});
  ChildMotion nested;
  nested.motion.tree = inner;
  nested.threshold = 1.0f;
  Sim sim(tree_state(tree1d("x", {child("walk", 0.0f), nested}),
                     {param("x", ParameterType::kFloat, 0.75f), param("y", ParameterType::kFloat, 0.5f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  EXPECT_EQ(sim.rig().states[0].leaf_count, 3u);
  EXPECT_EQ(sim.rig().layers[0].max_contributors, 6u);
  sim.tick();
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 3u);  // depth-first order: walk, run, idle
  EXPECT_EQ(cs[0].clip, sim.clip_index("walk"));
  EXPECT_FLOAT_EQ(cs[0].weight, 0.25f);
  EXPECT_EQ(cs[1].clip, sim.clip_index("run"));
  EXPECT_FLOAT_EQ(cs[1].weight, 0.375f);
  EXPECT_EQ(cs[2].clip, sim.clip_index("idle"));
  EXPECT_FLOAT_EQ(cs[2].weight, 0.375f);
  // B2 recursively: L = 0.25*1 + 0.75*(0.5*0.5 + 0.5*2) = 1.1875
  cpu::MotionEval me;
  cpu::evaluate_motion(sim.rig(), sim.inst().params.data(), baked::MOTION_BLEND_TREE, sim.rig().states[0].motion_index, me);
  EXPECT_FLOAT_EQ(me.duration, 0.25f * 1.0f + 0.75f * (0.5f * 0.5f + 0.5f * 2.0f));
}

TEST(BlendTreeState, B6_ZeroWeightChildrenNotEmitted) {
  Sim sim(tree_state(tree1d("speed", {child("walk", 0.0f), child("run", 1.0f), child("idle", 2.0f)}),
                     {param("speed", ParameterType::kFloat, 1.0f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok());
  sim.tick();
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("run"));
}

TEST(BlendTreeState, B10_ChildrenSortedByThresholdStable) {
  Sim sim(tree_state(tree1d("speed", {child("idle", 2.0f), child("walk", 0.0f), child("run", 0.0f)}),
                     {param("speed", ParameterType::kFloat, 1.0f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok());
  const auto& ch = sim.rig().blend_children;
  ASSERT_EQ(ch.size(), 3u);
  EXPECT_EQ(ch[0].motion_index, sim.clip_index("walk"));
  EXPECT_EQ(ch[1].motion_index, sim.clip_index("run"));
  EXPECT_EQ(ch[2].motion_index, sim.clip_index("idle"));
}

TEST(BlendTreeState, B50_DirectTreeWeightsAndDuration) {
  auto t = std::make_shared<BlendTree>();
  t->type = BlendTreeType::kDirect;
  ChildMotion a = child("walk", 0.0f), b = child("idle", 0.0f);
  a.direct_parameter = "wa";
  b.direct_parameter = "wb";
  t->children = {a, b};
  Sim sim(tree_state(t, {param("wa", ParameterType::kFloat, 0.5f), param("wb", ParameterType::kFloat, 1.5f)}), kWalkRun);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick();
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 2u);
  EXPECT_EQ(cs[0].weight, 0.5f);  // B51: need not sum to 1
  EXPECT_EQ(cs[1].weight, 1.5f);
  cpu::MotionEval me;
  cpu::evaluate_motion(sim.rig(), sim.inst().params.data(), baked::MOTION_BLEND_TREE, 0, me);
  EXPECT_FLOAT_EQ(me.duration, (0.5f * 1.0f + 1.5f * 2.0f) / 2.0f);  // B2: divided by the weight sum
}

TEST(BlendTreeState, B2_DirectTreeWithZeroWeightsUsesFirstChildDuration) {
  auto t = std::make_shared<BlendTree>();
  t->type = BlendTreeType::kDirect;
  ChildMotion a = child("idle", 0.0f), b = child("walk", 0.0f);
  a.direct_parameter = "wa";
  b.direct_parameter = "wb";
  t->children = {a, b};
  Sim sim(tree_state(t, {param("wa", ParameterType::kFloat), param("wb", ParameterType::kFloat)}), kWalkRun);
  ASSERT_TRUE(sim.ok());
  cpu::MotionEval me;
  cpu::evaluate_motion(sim.rig(), sim.inst().params.data(), baked::MOTION_BLEND_TREE, 0, me);
  EXPECT_EQ(me.count, 0u);
  EXPECT_FLOAT_EQ(me.duration, 2.0f);
}

TEST(BlendTreeState, B20_TwoDimensionalTreeInState) {
  auto t = std::make_shared<BlendTree>();
  t->type = BlendTreeType::kFreeformCartesian2D;
  t->parameter = "x";
  t->parameter_y = "y";
  auto at = [](const std::string& clip, float x, float y) {
    ChildMotion m;
    m.motion.clip = clip;
    m.position_x = x;
    m.position_y = y;
    return m;
  };
  t->children = {at("idle", 0, 0), at("walk", 1, 0), at("run", 0, 1)};
  Sim sim(tree_state(t, {param("x", ParameterType::kFloat, 1.0f), param("y", ParameterType::kFloat, 0.0f)}), kWalkRun);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  sim.tick();
  const auto cs = sim.contributors();
  ASSERT_EQ(cs.size(), 1u);
  EXPECT_EQ(cs[0].clip, sim.clip_index("walk"));
  EXPECT_FLOAT_EQ(cs[0].weight, 1.0f);
}

TEST(BlendTreeState, S3_TreeLengthFollowsWeightsEveryUpdate) {
  Sim sim(tree_state(tree1d("speed", {child("walk", 0.0f), child("run", 1.0f)}), {param("speed", ParameterType::kFloat, 0.0f)}),
          kWalkRun);
  ASSERT_TRUE(sim.ok());
  sim.ticks(2);
  EXPECT_NEAR(sim.ls().tau, 0.1f, 1e-7f);  // walk only: 1 s
  sim.set_float("speed", 1.0f);
  sim.tick();
  EXPECT_NEAR(sim.ls().tau, 0.3f, 1e-6f);  // run only: 0.5 s
}

// The stage reuses an update's tree evaluations by motion (MotionSlots, as the GPU's
// motion_slot): the contributors must still be each state's own tree, whether its state's
// evaluation came from the advance (source, destination) or was made for the pose (a state
// entered this update). Move and Idle blend different clips on the same parameter.
TEST(BlendTreeState, Q1_ContributorsComeFromEachStatesOwnTreeAcrossTransitions) {
  Controller c = tree_state(tree1d("speed", {child("walk", 0.0f), child("run", 1.0f)}),
                            {param("speed", ParameterType::kFloat, 0.25f), param("Go", ParameterType::kBool),
                             param("Now", ParameterType::kBool)});
  State idle = state("Idle");
  idle.motion.tree = tree1d("speed", {child("idle", 0.0f), child("walk", 1.0f)});
  StateTransition go = to_state("Idle");
  go.conditions = {cond("Go")};
  go.has_fixed_duration = true;
  go.duration = 0.5f;
  StateTransition now = to_state("Move");
  now.conditions = {cond("Now")};
  now.duration = 0.0f;  // completes in the update it starts (T9)
  c.layers[0].state_machine.states[0].transitions = {go};
  idle.transitions = {now};
  c.layers[0].state_machine.states.push_back(idle);
  Sim sim(c, kWalkRun);
  ASSERT_TRUE(sim.ok()) << sim.diag().to_string();
  const std::uint32_t walk = sim.clip_index("walk"), run = sim.clip_index("run"), idle_clip = sim.clip_index("idle");
  // The layer's contributors this update, in Q1 order: (clip, weight) each.
  auto expect_contributors = [&](const std::vector<std::pair<std::uint32_t, float>>& want, const char* when) {
    SCOPED_TRACE(when);
    const auto cs = sim.contributors();
    ASSERT_EQ(cs.size(), want.size());
    for (std::size_t i = 0; i < want.size(); ++i) {
      EXPECT_EQ(cs[i].clip, want[i].first) << "contributor " << i;
      EXPECT_FLOAT_EQ(cs[i].weight, want[i].second) << "contributor " << i;
    }
  };
  sim.ticks(2);
  expect_contributors({{walk, 0.75f}, {run, 0.25f}}, "Move");

  sim.set_bool("Go", true);
  sim.tick();  // Move -> Idle starts: the destination's leaves at weight 0 are not emitted (B6)
  ASSERT_TRUE(sim.in_transition());
  sim.set_bool("Go", false);
  sim.tick();  // progress 0.2: Move's tree at 0.8, then Idle's own tree at 0.2
  expect_contributors({{walk, 0.8f * 0.75f}, {run, 0.8f * 0.25f}, {idle_clip, 0.2f * 0.75f}, {walk, 0.2f * 0.25f}},
                      "Move -> Idle at progress 0.2");

  for (int i = 0; i < 10 && sim.in_transition(); ++i) sim.tick();
  ASSERT_FALSE(sim.in_transition());
  ASSERT_EQ(sim.current(), "Base Layer.Idle");
  expect_contributors({{idle_clip, 0.75f}, {walk, 0.25f}}, "Idle, from the destination's evaluation");

  sim.set_bool("Now", true);
  sim.tick();  // Idle -> Move in one update: Move's tree, evaluated for the pose only
  sim.set_bool("Now", false);
  ASSERT_EQ(sim.current(), "Base Layer.Move");
  expect_contributors({{walk, 0.75f}, {run, 0.25f}}, "Move, entered this update");
}

}  // namespace
}  // namespace posecast::test
