// Issue 3's parity at full size: every parity rig, 1000 units x 1000 ticks of a randomized
// parameter script, CPU backend vs Vulkan backend (lavapipe in CI), compared after every tick:
// identical states, transitions, fired events and float state bit for bit; poses within 1e-4.
// Minutes on lavapipe, so CI runs these in the release build only (scripts/test); the smaller
// runs in vulkan_state_machine_parity_test.cpp also run under the sanitizers.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "core/import/rig_loader.h"
#include "test_paths.h"
#include "vulkan/parity.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

class VulkanParityFullSize : public test::VulkanTest {};

void expect_full_parity(vk::VulkanContext& ctx, const std::string& manifest, std::uint64_t seed,
                        bool expect_animation_events, bool expect_interruptions) {
  Diagnostics diag;
  Rig rig;
  ASSERT_TRUE(load_rig(manifest, rig, diag)) << diag.to_string();
  auto baked = bake_rig(rig, diag);
  ASSERT_TRUE(baked) << diag.to_string();
  parity::RunOptions o;
  o.units = 1000;
  o.ticks = 1000;
  o.seed = seed;
  o.tol.metres_per_unit = 0.01f;  // all four rigs use the Fox skeleton (centimetres)
  o.context = &ctx;
  const parity::RunResult r = parity::run(baked, o);
  ASSERT_TRUE(r.error.empty()) << r.error;
  ASSERT_FALSE(r.fell_back) << "the Vulkan world fell back to the CPU";
  ASSERT_FALSE(r.diverged) << manifest << ": first divergence at tick " << r.tick << ", unit " << r.unit << ": "
                           << r.what;
  EXPECT_EQ(r.ticks_run, 1000u);
  EXPECT_GT(r.state_enters, 1000u) << "no transitions happened";
  if (expect_animation_events) {
    EXPECT_GT(r.animation_events, 0u);
  }
  if (expect_interruptions) {
    EXPECT_GT(r.interruptions, 0u);
  }
  std::printf("[ parity   ] %s: 1000 units x 1000 ticks identical; %llu events (%llu state enters, %llu animation "
              "events), %llu interruptions\n",
              manifest.c_str(), static_cast<unsigned long long>(r.events),
              static_cast<unsigned long long>(r.state_enters), static_cast<unsigned long long>(r.animation_events),
              static_cast<unsigned long long>(r.interruptions));
}

TEST_F(VulkanParityFullSize, FoxBlendTreeController) {
  expect_full_parity(*ctx_, test::source_path("assets/fox/rig.json"), 1, false, false);
}

TEST_F(VulkanParityFullSize, LayersWithMasksAndAdditive) {
  expect_full_parity(*ctx_, test::source_path("assets/fox/rig-layers.json"), 1, false, true);
}

TEST_F(VulkanParityFullSize, EveryTransitionInterruptionAndTriggerRule) {
  expect_full_parity(*ctx_, test::data_path("controllers/interrupts/rig.json"), 1, true, true);
}

TEST_F(VulkanParityFullSize, TwoDimensionalAndDirectBlendTrees) {
  expect_full_parity(*ctx_, test::data_path("controllers/complete/rig.json"), 1, false, true);
}

}  // namespace
}  // namespace posecast
