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

#include <string>

#include "core/import/rig_loader.h"
#include "test_paths.h"
#include "vulkan/parity.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

using test::load_baked;
using test::VulkanTest;

void expect_parity(vk::VulkanContext& ctx, const std::string& manifest, std::uint32_t units, std::uint64_t ticks,
                   std::uint64_t seed, bool expect_animation_events, bool expect_interruptions) {
  auto rig = load_baked(manifest);
  ASSERT_TRUE(rig);
  parity::RunOptions o;
  o.units = units;
  o.ticks = ticks;
  o.seed = seed;
  o.tol.metres_per_unit = 0.01f;  // Fox skeleton: centimetres
  o.context = &ctx;
  const parity::RunResult r = parity::run(rig, o);
  ASSERT_TRUE(r.error.empty()) << r.error;
  ASSERT_FALSE(r.fell_back) << "the Vulkan world fell back to the CPU";
  ASSERT_FALSE(r.diverged) << manifest << ": tick " << r.tick << ", unit " << r.unit << ": " << r.what;
  EXPECT_EQ(r.ticks_run, ticks);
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
