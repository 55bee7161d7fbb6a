// The state-machine stage on a real rig: the Fox glTF (Survey, Walk, Run) under a small
// controller, baked with bake_rig and driven through the World and the CPU backend.
#include <gtest/gtest.h>

#include <cmath>

#include "core/bake/baked_rig.h"
#include "core/import/gltf_importer.h"
#include "core/runtime/world.h"
#include "state_machine_test_util.h"
#include "test_paths.h"

namespace posecast::test {
namespace {

Rig fox_rig() {
  GltfAsset fox;
  Diagnostics diag;
  EXPECT_TRUE(import_gltf(shared_path("assets/gltf/Fox/Fox.gltf"), {}, fox, diag)) << diag.to_string();
  Rig rig;
  rig.name = "fox";
  rig.skeleton = fox.skeleton;
  rig.clips = fox.clips;
  for (Clip& c : rig.clips) c.loop = true;
  Controller& c = rig.controller;
  c.parameters = {param("speed", ParameterType::kFloat, 0.5f), param("Look", ParameterType::kTrigger)};
  Layer l = layer("Base Layer");
  auto tree = std::make_shared<BlendTree>();
  tree->parameter = "speed";
  ChildMotion walk, run;
  walk.motion.clip = "Walk";
  run.motion.clip = "Run";
  run.threshold = 1.0f;
  tree->children = {walk, run};
  State loco = state("Locomotion");
  loco.motion.tree = tree;
  StateTransition look = to_state("Survey");
  look.conditions = {cond("Look")};
  look.duration = 0.25f;
  loco.transitions = {look};
  State survey = state("Survey", "Survey");
  StateTransition back = to_state("Locomotion");
  back.has_exit_time = true;
  back.exit_time = 0.9f;
  survey.transitions = {back};
  l.state_machine.states = {loco, survey};
  l.state_machine.default_state = "Locomotion";
  c.layers = {l};
  return rig;
}

TEST(StateMachineFox, BakesAndBlendsRealClips) {
  Diagnostics diag;
  auto baked = bake_rig(fox_rig(), diag);
  ASSERT_TRUE(baked) << diag.to_string();
  ASSERT_EQ(baked->states.size(), 2u);
  EXPECT_EQ(baked->strings[baked->states[0].name_id], "Base Layer.Locomotion");
  const float walk_len = baked->clips[static_cast<std::size_t>(baked->find_clip("Walk"))].duration;
  const float run_len = baked->clips[static_cast<std::size_t>(baked->find_clip("Run"))].duration;

  World world(WorldOptions{1});
  const RigId rig = world.add_rig(baked);
  const UnitId unit = world.create_unit(rig);
  world.tick(0.1f);  // enters Locomotion
  world.tick(0.1f);
  auto view = world.debug_view(unit);
  ASSERT_TRUE(view);
  ASSERT_EQ(view->layers.size(), 1u);
  EXPECT_EQ(view->layers[0].current_state, "Base Layer.Locomotion");
  // W5 on real clips: L = 0.5 walk + 0.5 run; both sampled at the same phase.
  const float len = 0.5f * walk_len + 0.5f * run_len;
  EXPECT_NEAR(view->layers[0].normalized_time, 0.1f / len, 1e-6f);
  ASSERT_EQ(view->layers[0].clips.size(), 2u);
  EXPECT_NEAR(view->layers[0].clips[0].time / walk_len, view->layers[0].clips[1].time / run_len, 1e-5f);
  EXPECT_FLOAT_EQ(view->layers[0].clips[0].weight, 0.5f);

  const auto bind = std::vector<baked::PoseTransform>(world.local_pose(unit).begin(), world.local_pose(unit).end());
  ASSERT_TRUE(world.set_trigger(unit, "Look"));
  world.tick(0.1f);
  view = world.debug_view(unit);
  EXPECT_EQ(view->layers[0].next_state, "Base Layer.Survey");
  for (int i = 0; i < 5; ++i) world.tick(0.1f);
  view = world.debug_view(unit);
  EXPECT_EQ(view->layers[0].current_state, "Base Layer.Survey");
  ASSERT_EQ(view->layers[0].clips.size(), 1u);
  EXPECT_EQ(view->layers[0].clips[0].clip, "Survey");
  // The pose moved and stays finite.
  bool changed = false;
  for (std::size_t j = 0; j < bind.size(); ++j) {
    const auto& p = world.local_pose(unit)[j];
    for (int k = 0; k < 4; ++k) {
      EXPECT_TRUE(std::isfinite(p.r[k]));
      changed = changed || p.r[k] != bind[j].r[k];
    }
  }
  EXPECT_TRUE(changed);
}

}  // namespace
}  // namespace posecast::test
