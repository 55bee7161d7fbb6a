// CPU vs Vulkan backends on the same worlds (issue 3 "Parity"): the GPU state-machine stage
// (shaders/state_machine.comp) and pose stage against cpu::update_state_machines /
// cpu::evaluate_poses, driven by randomized parameter scripts. Every tick: identical parameters,
// layer states (bit for bit, spec D4), contributors, pose requests and fired events (E6 order);
// poses within 1e-4 (quaternion components) and 1e-4 m. Rigs: the Fox blend-tree controller, the
// layered Fox (additive layer with mask, synced layer), the complete example (1D/2D simple
// directional/freeform directional/direct trees, sub-machines, Entry/Exit routing, Any State)
// and tests/data/controllers/interrupts (every interruption source, ordered interruption,
// triggers shared by layers, IfNot triggers, exit times, zero-length and fixed/normalized
// transitions, Any State to self, a reversed state, clips with events looping and clamped).
// `posecast parity` runs the same comparison at any size on any device.
#include <gtest/gtest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "core/import/rig_loader.h"
#include "test_paths.h"
#include "vulkan/gpu_state_machine.h"
#include "vulkan/parity.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

using test::load_baked;
using test::VulkanTest;

void expect_parity(vk::VulkanContext& ctx, const std::string& manifest, std::uint32_t units, std::uint64_t ticks,
                   std::uint64_t seed, bool expect_animation_events, bool expect_interruptions,
                   std::uint32_t sm_local_size = 0, std::uint32_t room = 0, bool builtin_division = false) {
  auto rig = load_baked(manifest);
  ASSERT_TRUE(rig);
  parity::RunOptions o;
  o.backend.state_machine_local_size = sm_local_size;
  o.units = units;
  o.room = room;
  o.ticks = ticks;
  o.seed = seed;
  o.tol.metres_per_unit = 0.01f;  // Fox skeleton: centimetres
  o.context = &ctx;
  const parity::RunResult r = parity::run(rig, o);
  ASSERT_TRUE(r.error.empty()) << r.error;
  ASSERT_FALSE(r.fell_back) << "the Vulkan world fell back to the CPU";
  ASSERT_FALSE(r.diverged) << manifest << ": tick " << r.tick << ", unit " << r.unit << ": " << r.what;
  EXPECT_EQ(r.ticks_run, ticks);
  if (sm_local_size != 0) {
    EXPECT_EQ(r.state_machine_local_size, sm_local_size);
  }
  EXPECT_EQ(r.state_machine_builtin_division, builtin_division) << "the state-machine shader's division";
  // The comparison must have covered something: transitions, events, interruptions.
  EXPECT_GT(r.state_enters, units) << "no transitions happened";
  if (expect_animation_events) {
    EXPECT_GT(r.animation_events, 0u);
  }
  if (expect_interruptions) {
    EXPECT_GT(r.interruptions, 0u);
  }
  std::printf("[ parity   ] %s: %u units x %llu ticks identical; %llu events (%llu state enters, %llu animation "
              "events), %llu interruptions\n",
              manifest.c_str(), units, static_cast<unsigned long long>(ticks),
              static_cast<unsigned long long>(r.events), static_cast<unsigned long long>(r.state_enters),
              static_cast<unsigned long long>(r.animation_events), static_cast<unsigned long long>(r.interruptions));
}

// CI sizes for every build (2 cores, validation on); the full size is VulkanParityFullSize below.
TEST_F(VulkanTest, StateMachineParityFoxController1000Units) {
  expect_parity(*ctx_, test::source_path("assets/fox/rig.json"), 1000, 90, 31, false, false);
}

TEST_F(VulkanTest, StateMachineParityLayeredFox) {
  expect_parity(*ctx_, test::source_path("assets/fox/rig-layers.json"), 200, 240, 32, false, true);
}

TEST_F(VulkanTest, StateMachineParityCompleteExampleTrees) {
  expect_parity(*ctx_, test::data_path("controllers/complete/rig.json"), 200, 240, 33, false, true);
}

TEST_F(VulkanTest, StateMachineParityInterruptionsTriggersEvents) {
  expect_parity(*ctx_, test::data_path("controllers/interrupts/rig.json"), 200, 300, 34, true, true);
}

// The rigs above are specialized on the features they use (SM_FEATURE_*: the Fox on none, the
// interruption rig without synced layers or 2D/direct trees, ...); the general shader gives the
// same results. The Fox and the interruption rig with every feature compiled in, against the CPU.
TEST_F(VulkanTest, StateMachineParityWithEveryFeatureCompiledIn) {
  const std::string fox = test::source_path("assets/fox/rig.json");
  const std::string interrupts = test::data_path("controllers/interrupts/rig.json");
  {
    test::ScopedEnv all("POSECAST_GPU_SM_ALL_FEATURES", "1");
    auto rig = load_baked(fox);
    ASSERT_TRUE(rig);
    EXPECT_EQ(vk::state_machine_shape(*rig).features, baked::SM_FEATURE_ALL);
    expect_parity(*ctx_, fox, 300, 90, 36, false, false);
    expect_parity(*ctx_, interrupts, 101, 120, 37, true, true);
  }
  auto rig = load_baked(interrupts);
  ASSERT_TRUE(rig);
  EXPECT_NE(vk::state_machine_shape(*rig).features, baked::SM_FEATURE_ALL);
}

// Units are independent invocations, so the workgroup size changes nothing but the packing: a
// size that divides neither the unit count nor a subgroup (7: a partial last workgroup), the
// earlier default (64) and one larger than the unit count (256, the default) give the same
// results as the CPU.
TEST_F(VulkanTest, StateMachineParityAtAnyWorkgroupSize) {
  for (std::uint32_t size : {7u, 64u, 256u}) {
    SCOPED_TRACE("state-machine workgroup size " + std::to_string(size));
    expect_parity(*ctx_, test::data_path("controllers/interrupts/rig.json"), 101, 120, 35, true, true, size);
  }
}

// Layer states, contributors and pose requests lie in record planes as wide as the buffers'
// room (word w of unit u at w * capacity + u), which the host's uploads, downloads and unit edits
// and every shader must agree on. With room for more units than the world has, a side that used
// the unit count as the stride would read other units' words. Against the CPU, on rigs of one
// layer (the interruption rig) and of several (the layered Fox: layer states of 6 words' planes).
TEST_F(VulkanTest, StateMachineParityWithRecordPlanesWiderThanTheWorld) {
  expect_parity(*ctx_, test::data_path("controllers/interrupts/rig.json"), 101, 120, 38, true, true, 0, 317);
  expect_parity(*ctx_, test::source_path("assets/fox/rig-layers.json"), 101, 120, 39, false, true, 0, 250);
}

// As a server reads the world back (parity::RunOptions::sync_every, `posecast parity
// --sync-every`): events every tick, three units' poses, the whole world at a sync every 7
// ticks. The Fox's poses are memoryless, so on either pose-pass form the ticks evaluate only the
// three units' and the syncs everyone's (docs/vulkan-backend.md); the layered Fox's are not.
TEST_F(VulkanTest, ParityAsAServerReadsTheWorldSyncedEverySevenTicks) {
  for (const char* manifest : {"assets/fox/rig.json", "assets/fox/rig-layers.json"}) {
    for (vk::PosePasses passes : {vk::PosePasses::kFused, vk::PosePasses::kSeparate}) {
      SCOPED_TRACE(std::string(manifest) + (passes == vk::PosePasses::kFused ? " fused" : " separate"));
      auto rig = load_baked(test::source_path(manifest));
      ASSERT_TRUE(rig);
      parity::RunOptions o;
      o.units = 120;
      o.ticks = 60;
      o.seed = 41;
      o.sync_every = 7;
      o.backend.pose_passes = passes;
      o.tol.metres_per_unit = 0.01f;
      o.context = ctx_.get();
      const parity::RunResult r = parity::run(rig, o);
      ASSERT_TRUE(r.error.empty()) << r.error;
      EXPECT_FALSE(r.diverged) << "tick " << r.tick << ", unit " << r.unit << ": " << r.what;
      EXPECT_EQ(r.ticks_run, o.ticks);
      EXPECT_GT(r.state_enters, o.units) << "no transitions happened";
    }
  }
}

// The update's scratch (every blend node's weights, the consumed triggers) lives in private memory
// for rigs that fit (StateMachineShape::private_weights / private_consumed_words);
// POSECAST_GPU_SM_PRIVATE_SCRATCH=0 keeps it in device memory, as for larger rigs. Both against the
// CPU, on the rigs with triggers (the interruption rig) and with the most blend trees (2D and
// direct: the complete example).
TEST_F(VulkanTest, StateMachineParityWithScratchInDeviceMemory) {
  const std::string interrupts = test::data_path("controllers/interrupts/rig.json");
  const std::string complete = test::data_path("controllers/complete/rig.json");
  for (const std::string& manifest : {interrupts, complete}) {
    auto rig = load_baked(manifest);
    ASSERT_TRUE(rig);
    const vk::StateMachineShape shape = vk::state_machine_shape(*rig);
    EXPECT_EQ(shape.private_weights, rig->blend_children.size()) << manifest;
    EXPECT_EQ(shape.private_consumed_words, 1u) << manifest;
  }
  test::ScopedEnv off("POSECAST_GPU_SM_PRIVATE_SCRATCH", "0");
  for (const std::string& manifest : {interrupts, complete}) {
    auto rig = load_baked(manifest);
    ASSERT_TRUE(rig);
    EXPECT_EQ(vk::state_machine_shape(*rig).private_weights, 0u);
    EXPECT_EQ(vk::state_machine_shape(*rig).private_consumed_words, 0u);
  }
  expect_parity(*ctx_, interrupts, 101, 120, 40, true, true);
  expect_parity(*ctx_, complete, 101, 120, 41, false, true);
}

// POSECAST_GPU_SM_BUILTIN_DIVISION=1 divides with the built-in `/` instead of D2's correctly
// rounded search (GpuStateMachinePipelines::builtin_division), for devices whose `/` is correctly
// rounded: llvmpipe's (LLVM's fdiv). There the results are the CPU's bit for bit, on the rigs with
// the most divisions per update (2D and direct trees: the complete example; interruptions and
// normalized transitions: the interruption rig).
TEST_F(VulkanTest, StateMachineParityWithBuiltinDivisionOnLlvmpipe) {
  if (ctx_->info().driver_name != "llvmpipe" && ctx_->info().name.find("llvmpipe") == std::string::npos)
    GTEST_SKIP() << ctx_->info().name << ": division not known to be correctly rounded";
  test::ScopedEnv on("POSECAST_GPU_SM_BUILTIN_DIVISION", "1");
  expect_parity(*ctx_, test::data_path("controllers/interrupts/rig.json"), 101, 120, 42, true, true, 0, 0, true);
  expect_parity(*ctx_, test::data_path("controllers/complete/rig.json"), 101, 120, 43, false, true, 0, 0, true);
}

// Small private arrays (motion slots and leaves, blend weights, a node's child weights) are
// reached through constant indices (StateMachineShape::select_max); POSECAST_GPU_SM_SELECT=0
// indexes every one at run time. Both against the CPU, on the rigs whose arrays are all small by
// default: the Fox (blend trees) and the interruption rig (triggers, events, interruptions).
// GpuStateMachineShape.ParityRigsCoverBothIndexingForms says which rig takes which form.
TEST_F(VulkanTest, StateMachineParityWithPrivateArraysIndexedAtRunTime) {
  const std::string fox = test::source_path("assets/fox/rig.json");
  const std::string interrupts = test::data_path("controllers/interrupts/rig.json");
  test::ScopedEnv off("POSECAST_GPU_SM_SELECT", "0");
  for (const std::string& manifest : {fox, interrupts}) {
    auto rig = load_baked(manifest);
    ASSERT_TRUE(rig);
    EXPECT_EQ(vk::state_machine_shape(*rig).select_max, 0u) << manifest;
  }
  expect_parity(*ctx_, fox, 300, 90, 42, false, false);
  expect_parity(*ctx_, interrupts, 101, 120, 43, true, true);
}

// POSECAST_GPU_SM_LAZY_WEIGHTS=1 (StateMachineShape::lazy_weights) computes a blend node's child
// weights where the update's walk first enters the node, as the CPU does; by default every node's
// are computed up front. The lazy form against the CPU, on the rigs with the most trees (nested,
// 2D and direct: the complete example; the Fox's locomotion tree beside clip states).
TEST_F(VulkanTest, StateMachineParityWithBlendWeightsComputedWhereTheWalkEntersANode) {
  const std::string fox = test::source_path("assets/fox/rig.json");
  const std::string complete = test::data_path("controllers/complete/rig.json");
  for (const std::string& manifest : {fox, complete}) {
    auto rig = load_baked(manifest);
    ASSERT_TRUE(rig);
    EXPECT_EQ(vk::state_machine_shape(*rig).lazy_weights, 0u) << manifest;
  }
  test::ScopedEnv on("POSECAST_GPU_SM_LAZY_WEIGHTS", "1");
  for (const std::string& manifest : {fox, complete}) {
    auto rig = load_baked(manifest);
    ASSERT_TRUE(rig);
    EXPECT_EQ(vk::state_machine_shape(*rig).lazy_weights, 1u) << manifest;
  }
  expect_parity(*ctx_, fox, 300, 90, 44, false, false);
  expect_parity(*ctx_, complete, 101, 120, 45, false, true);
}

// The full size for every parity rig: 1000 units x 1000 ticks. Minutes on lavapipe, so CI
// runs these in the release build only (scripts/test); the runs above also run under the
// sanitizers.
class VulkanParityFullSize : public VulkanTest {};

TEST_F(VulkanParityFullSize, FoxBlendTreeController) {
  expect_parity(*ctx_, test::source_path("assets/fox/rig.json"), 1000, 1000, 1, false, false);
}

TEST_F(VulkanParityFullSize, LayersWithMasksAndAdditive) {
  expect_parity(*ctx_, test::source_path("assets/fox/rig-layers.json"), 1000, 1000, 1, false, true);
}

TEST_F(VulkanParityFullSize, EveryTransitionInterruptionAndTriggerRule) {
  expect_parity(*ctx_, test::data_path("controllers/interrupts/rig.json"), 1000, 1000, 1, true, true);
}

TEST_F(VulkanParityFullSize, TwoDimensionalAndDirectBlendTrees) {
  expect_parity(*ctx_, test::data_path("controllers/complete/rig.json"), 1000, 1000, 1, false, true);
}

}  // namespace
}  // namespace posecast

namespace posecast {
namespace {

// The shader's private arrays are sized from the rig (specialization constants): the sizes must
// cover every motion evaluate_motion can walk, and follow its limits (BLEND_MAX_DEPTH frames,
// STATE_MAX_LEAVES leaves), or the shader would drop leaves the CPU keeps.
TEST(GpuStateMachineShape, CoversTheLargestNodeDeepestTreeAndMostLeaves) {
  BakedRig rig;
  rig.layers.resize(3);
  auto node = [&](std::vector<std::pair<std::uint32_t, std::uint32_t>> kids) {  // (motion_kind, index)
    baked::BakedBlendNode n{};
    n.first_child = static_cast<std::uint32_t>(rig.blend_children.size());
    n.child_count = static_cast<std::uint32_t>(kids.size());
    for (auto [kind, index] : kids) {
      baked::BakedBlendChild c{};
      c.motion_kind = kind;
      c.motion_index = index;
      rig.blend_children.push_back(c);
    }
    rig.blend_nodes.push_back(n);
  };
  const std::uint32_t clip = baked::MOTION_CLIP, tree = baked::MOTION_BLEND_TREE;
  node({{clip, 0}, {tree, 1}, {clip, 0}});             // 0: 1 + leaves(1) + 1
  node({{clip, 0}, {clip, 0}, {tree, 2}});             // 1: 2 + leaves(2)
  node({{clip, 0}, {clip, 0}, {clip, 0}, {clip, 0}, {clip, 0}});  // 2: 5 children
  vk::StateMachineShape s = vk::state_machine_shape(rig);
  EXPECT_EQ(s.max_layers, 3u);
  EXPECT_EQ(s.max_children, 5u);
  EXPECT_EQ(s.max_frames, 3u);   // 0 -> 1 -> 2
  EXPECT_EQ(s.max_leaves, 9u);   // 1 + (2 + 5) + 1

  // A tree that contains itself: the walk stops at BLEND_MAX_DEPTH frames, as the shader does.
  node({{clip, 0}, {clip, 0}, {tree, 3}});  // 3
  s = vk::state_machine_shape(rig);
  EXPECT_EQ(s.max_frames, baked::BLEND_MAX_DEPTH);
  EXPECT_EQ(s.max_leaves, 2 * baked::BLEND_MAX_DEPTH);  // two clips per level
  // Wide and deep: capped at STATE_MAX_LEAVES (the shader keeps no more).
  std::vector<std::pair<std::uint32_t, std::uint32_t>> wide(20, {clip, 0});
  wide.push_back({tree, 4});
  wide.push_back({tree, 4});
  node(wide);  // 4: 20 clips + itself twice
  s = vk::state_machine_shape(rig);
  EXPECT_EQ(s.max_leaves, baked::STATE_MAX_LEAVES);
  EXPECT_EQ(s.max_children, 22u);

  // No blend trees at all: one clip leaf, one frame.
  const vk::StateMachineShape none = vk::state_machine_shape(BakedRig{});
  EXPECT_EQ(none.max_leaves, 1u);
  EXPECT_EQ(none.max_frames, 1u);
  EXPECT_EQ(none.max_layers, 1u);
  EXPECT_EQ(none.features, 0u);
}

// Private scratch up to its limits, one 32-bit word per 32 parameters; device memory beyond them.
TEST(GpuStateMachineShape, ScratchIsPrivateWhereTheRigFits) {
  BakedRig rig;
  rig.layers.resize(1);
  rig.blend_children.resize(vk::StateMachineShape::kPrivateWeightsMax);
  rig.parameters.resize(33);
  vk::StateMachineShape s = vk::state_machine_shape(rig);
  EXPECT_EQ(s.private_weights, vk::StateMachineShape::kPrivateWeightsMax);
  EXPECT_EQ(s.private_consumed_words, 2u);
  rig.parameters.resize(32 * vk::StateMachineShape::kPrivateConsumedWordsMax);
  EXPECT_EQ(vk::state_machine_shape(rig).private_consumed_words, vk::StateMachineShape::kPrivateConsumedWordsMax);
  rig.blend_children.resize(vk::StateMachineShape::kPrivateWeightsMax + 1);
  rig.parameters.resize(32 * vk::StateMachineShape::kPrivateConsumedWordsMax + 1);
  s = vk::state_machine_shape(rig);
  EXPECT_EQ(s.private_weights, 0u);
  EXPECT_EQ(s.private_consumed_words, 0u);
  rig.blend_children.clear();
  rig.parameters.clear();
  s = vk::state_machine_shape(rig);  // nothing to hold: 0, the buffer form (with empty buffers)
  EXPECT_EQ(s.private_weights, 0u);
  EXPECT_EQ(s.private_consumed_words, 0u);
}

// Lazy blend weights, where asked for, take one bit per node: rigs of at most
// kLazyWeightsMaxNodes nodes.
TEST(GpuStateMachineShape, BlendWeightsAreLazyOnRequestWhereEveryNodeHasABit) {
  BakedRig rig;
  rig.layers.resize(1);
  rig.blend_nodes.resize(vk::StateMachineShape::kLazyWeightsMaxNodes);
  EXPECT_EQ(vk::state_machine_shape(rig).lazy_weights, 0u);  // the default: up front
  test::ScopedEnv on("POSECAST_GPU_SM_LAZY_WEIGHTS", "1");
  EXPECT_EQ(vk::state_machine_shape(rig).lazy_weights, 1u);
  rig.blend_nodes.resize(vk::StateMachineShape::kLazyWeightsMaxNodes + 1);
  EXPECT_EQ(vk::state_machine_shape(rig).lazy_weights, 0u);
}

// Which indexing form (state_machine.comp, kSelectMax) each array of the parity rigs takes by
// default, so that their parity tests run both: an array of one element is indexed by 0; one of
// at most select_max elements by selects; a larger one at run time. (A node's child weights are
// small in every rig; their run-time form runs with POSECAST_GPU_SM_SELECT=0.)
TEST(GpuStateMachineShape, ParityRigsCoverBothIndexingForms) {
  struct Shape {
    std::string manifest;
    vk::StateMachineShape s;
  };
  std::vector<Shape> rigs;
  for (const std::string& manifest :
       {test::source_path("assets/fox/rig.json"), test::source_path("assets/fox/rig-layers.json"),
        test::data_path("controllers/complete/rig.json"), test::data_path("controllers/interrupts/rig.json")}) {
    auto rig = load_baked(manifest);
    ASSERT_TRUE(rig) << manifest;
    rigs.push_back({manifest, vk::state_machine_shape(*rig)});
    EXPECT_EQ(rigs.back().s.select_max, vk::StateMachineShape::kDefaultSelectMax) << manifest;
  }
  auto count = [&](auto&& pred) {
    return std::count_if(rigs.begin(), rigs.end(), [&](const Shape& r) { return pred(r.s); });
  };
  const std::uint32_t sel = vk::StateMachineShape::kDefaultSelectMax;
  // The motion slots' leaves (3 slots of max_leaves each).
  EXPECT_GT(count([&](const vk::StateMachineShape& s) { return 3 * s.max_leaves <= sel; }), 0);
  EXPECT_GT(count([&](const vk::StateMachineShape& s) { return 3 * s.max_leaves > sel; }), 0);
  // The blend weights held privately.
  EXPECT_GT(count([&](const vk::StateMachineShape& s) { return s.private_weights > 0 && s.private_weights <= sel; }), 0);
  EXPECT_GT(count([&](const vk::StateMachineShape& s) { return s.private_weights > sel; }), 0);
  // Layer states and tree frames: one (index 0) or several (run time).
  EXPECT_GT(count([](const vk::StateMachineShape& s) { return s.max_layers == 1; }), 0);
  EXPECT_GT(count([](const vk::StateMachineShape& s) { return s.max_layers > 1; }), 0);
  EXPECT_GT(count([](const vk::StateMachineShape& s) { return s.max_frames == 1; }), 0);
  EXPECT_GT(count([](const vk::StateMachineShape& s) { return s.max_frames > 1; }), 0);
  EXPECT_EQ(count([&](const vk::StateMachineShape& s) { return s.max_children <= sel; }), 4);

  test::ScopedEnv off("POSECAST_GPU_SM_SELECT", "0");
  auto rig = load_baked(rigs[0].manifest);
  ASSERT_TRUE(rig);
  EXPECT_EQ(vk::state_machine_shape(*rig).select_max, 0u);
}

// Each controller feature the shader can leave out is detected from the baked rig, one at a time.
TEST(GpuStateMachineShape, FeaturesAreTheOnesTheRigUses) {
  auto features_with = [](auto&& edit) {
    BakedRig rig;
    rig.layers.resize(1);
    rig.layers[0].synced_layer = baked::PC_NONE;
    rig.transitions.resize(1);  // target_kind TARGET_STATE, interruption_source INTERRUPT_NONE
    rig.blend_nodes.resize(1);  // BLEND_1D
    rig.clips.resize(1);        // no events
    edit(rig);
    return vk::rig_features(rig);
  };
  EXPECT_EQ(features_with([](BakedRig&) {}), 0u);
  for (std::uint32_t source = baked::INTERRUPT_SOURCE; source <= baked::INTERRUPT_DESTINATION_THEN_SOURCE; ++source)
    EXPECT_EQ(features_with([&](BakedRig& r) { r.transitions[0].interruption_source = source; }),
              baked::SM_FEATURE_INTERRUPTIONS);
  EXPECT_EQ(features_with([](BakedRig& r) { r.layers[0].flags = baked::LAYER_FLAG_ANY_STATE_IGNORES_INTERRUPTION_SOURCE; }),
            baked::SM_FEATURE_INTERRUPTIONS);
  for (std::uint32_t kind : {baked::TARGET_MACHINE, baked::TARGET_EXIT})
    EXPECT_EQ(features_with([&](BakedRig& r) { r.transitions[0].target_kind = kind; }), baked::SM_FEATURE_SUB_MACHINES);
  EXPECT_EQ(features_with([](BakedRig& r) { r.layers.resize(2); r.layers[1].synced_layer = 0; }),
            baked::SM_FEATURE_SYNCED_LAYERS);
  for (std::uint32_t type : {baked::BLEND_SIMPLE_DIRECTIONAL_2D, baked::BLEND_FREEFORM_DIRECTIONAL_2D,
                             baked::BLEND_FREEFORM_CARTESIAN_2D})
    EXPECT_EQ(features_with([&](BakedRig& r) { r.blend_nodes[0].type = type; }), baked::SM_FEATURE_BLEND_2D);
  for (std::uint32_t type : {baked::BLEND_DIRECT, 99u})  // a type of no other case takes the direct one's path
    EXPECT_EQ(features_with([&](BakedRig& r) { r.blend_nodes[0].type = type; }), baked::SM_FEATURE_BLEND_DIRECT);
  EXPECT_EQ(features_with([](BakedRig& r) { r.clips[0].event_count = 1; }), baked::SM_FEATURE_CLIP_EVENTS);
  EXPECT_EQ(features_with([](BakedRig& r) {
              r.transitions[0].interruption_source = baked::INTERRUPT_SOURCE;
              r.clips[0].event_count = 2;
            }),
            baked::SM_FEATURE_INTERRUPTIONS | baked::SM_FEATURE_CLIP_EVENTS);

  // The parity rigs: what each exercises of the specialized shader.
  auto of = [](const std::string& manifest) {
    auto rig = load_baked(manifest);
    return rig ? vk::rig_features(*rig) : baked::SM_FEATURE_ALL + 1;
  };
  EXPECT_EQ(of(test::source_path("assets/fox/rig.json")), 0u);
  EXPECT_EQ(of(test::source_path("assets/fox/rig-layers.json")), baked::SM_FEATURE_ALL & ~baked::SM_FEATURE_CLIP_EVENTS);
  EXPECT_EQ(of(test::data_path("controllers/complete/rig.json")), baked::SM_FEATURE_ALL & ~baked::SM_FEATURE_CLIP_EVENTS);
  EXPECT_EQ(of(test::data_path("controllers/interrupts/rig.json")),
            baked::SM_FEATURE_INTERRUPTIONS | baked::SM_FEATURE_SUB_MACHINES | baked::SM_FEATURE_CLIP_EVENTS);
}

}  // namespace
}  // namespace posecast
