// VulkanBackend in a World: switching backends on a live world keeps the simulation exactly on
// track (states, transitions, events identical; poses within issue 3's bounds), and a failing
// GPU makes the world fall back to the CPU backend without losing a tick.
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "core/import/rig_loader.h"
#include "core/runtime/cpu/cpu_backend.h"
#include "core/runtime/world.h"
#include "core/scenario/parameter_script.h"
#include "support_rigs.h"
#include "test_paths.h"
#include "vulkan/parity.h"
#include "vulkan/vulkan_backend.h"
#include "vulkan_test_support.h"

namespace posecast {
namespace {

using test::VulkanTest;

std::shared_ptr<const BakedRig> load_baked(const std::string& manifest) {
  Diagnostics diag;
  Rig rig;
  if (!load_rig(manifest, rig, diag)) {
    ADD_FAILURE() << diag.to_string();
    return nullptr;
  }
  auto baked = bake_rig(rig, diag);
  EXPECT_TRUE(baked) << diag.to_string();
  return baked;
}

// One world driven by a randomized parameter script.
struct Driven {
  World world{WorldOptions{1}};
  std::vector<UnitId> units;
  std::unique_ptr<ScriptPlayer> player;
  Driven(std::shared_ptr<const BakedRig> rig, std::uint32_t n, std::uint64_t seed) {
    const RigId id = world.add_rig(rig);
    for (std::uint32_t i = 0; i < n; ++i) units.push_back(world.create_unit(id));
    ParameterScript script = ParameterScript::default_for(*rig, seed);
    if (script.wander) script.wander->interval = 0.4f;  // busier than the default: more transitions
    player = std::make_unique<ScriptPlayer>(std::move(script), units);
  }
  void tick(std::uint64_t t, float dt) {
    player->apply(world, static_cast<float>(t) * dt);
    world.tick(dt);
  }
};

vk::VulkanBackendOptions options(vk::StateMachineStage stage, std::vector<std::string>* log = nullptr) {
  vk::VulkanBackendOptions o;
  o.state_machines = stage;
  o.readback = vk::Readback::kEverything;
  o.fallback_threads = 1;
  if (log) o.log = [log](const std::string& line) { log->push_back(line); };
  return o;
}

// Reference world on the CPU throughout vs a world switched cpu -> vulkan at tick k and
// vulkan -> cpu at tick m (or, with `fail_at`, failing on the GPU at that tick).
void run_switch(vk::VulkanContext& ctx, std::shared_ptr<const BakedRig> rig, float metres_per_unit,
                vk::StateMachineStage stage, std::uint32_t units, std::uint64_t ticks, std::uint64_t k,
                std::uint64_t m) {
  ASSERT_TRUE(rig);
  Driven ref(rig, units, 5), sw(rig, units, 5);
  parity::Tolerance tol;
  tol.metres_per_unit = metres_per_unit;
  const float dt = 1.0f / 30.0f;
  for (std::uint64_t t = 0; t < ticks; ++t) {
    if (t == k) {
      sw.world.set_backend(vk::VulkanBackend::create(ctx, options(stage)));
      ASSERT_EQ(sw.world.backend_name(), "vulkan");
    }
    if (t == m) sw.world.set_backend(std::make_unique<CpuBackend>(1));
    ref.tick(t, dt);
    sw.tick(t, dt);
    ASSERT_EQ(sw.world.backend_name(), t >= k && t < m ? "vulkan" : "cpu") << "tick " << t;
    const parity::Divergence d = parity::compare(ref.world.data().rigs[0], sw.world.data().rigs[0], tol);
    ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
  }
}

TEST_F(VulkanTest, BackendSwitchCpuVulkanCpuContinuesExactlyFoxCpuStateMachines) {
  run_switch(*ctx_, load_baked(test::source_path("assets/fox/rig.json")), 0.01f, vk::StateMachineStage::kCpu, 40,
             90, 20, 60);
}

TEST_F(VulkanTest, BackendSwitchCpuVulkanCpuContinuesExactlyLayeredFoxCpuStateMachines) {
  run_switch(*ctx_, load_baked(test::source_path("assets/fox/rig-layers.json")), 0.01f, vk::StateMachineStage::kCpu,
             40, 90, 20, 60);
}

TEST_F(VulkanTest, BackendSwitchCpuVulkanCpuContinuesExactlyFox) {
  run_switch(*ctx_, load_baked(test::source_path("assets/fox/rig.json")), 0.01f, vk::StateMachineStage::kGpu, 40,
             90, 20, 60);
}

TEST_F(VulkanTest, BackendSwitchCpuVulkanCpuContinuesExactlyLayeredFox) {
  run_switch(*ctx_, load_baked(test::source_path("assets/fox/rig-layers.json")), 0.01f, vk::StateMachineStage::kGpu,
             40, 90, 20, 60);
}

// Device loss / allocation failure (through the injection hook): the world logs why, switches
// to the CPU backend and continues as if nothing happened.
void run_fallback(vk::VulkanContext& ctx, vk::StateMachineStage stage, const char* failing_step,
                  std::uint64_t fail_tick) {
  auto rig = load_baked(test::source_path("assets/fox/rig-layers.json"));
  ASSERT_TRUE(rig);
  Driven ref(rig, 24, 9), sw(rig, 24, 9);
  std::vector<std::string> log;
  auto backend = vk::VulkanBackend::create(ctx, options(stage, &log));
  vk::VulkanBackend* vb = backend.get();
  std::uint64_t now = 0;
  vb->set_failure_hook([&](std::string_view step) {
    if (now == fail_tick && step == failing_step)
      return std::string(failing_step) == "resync" ? VK_ERROR_OUT_OF_DEVICE_MEMORY : VK_ERROR_DEVICE_LOST;
    return VK_SUCCESS;
  });
  sw.world.set_backend(std::move(backend));
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const float dt = 1.0f / 30.0f;
  for (now = 0; now < 60; ++now) {
    if (std::string(failing_step) == "resync" && now == fail_tick) {
      sw.world.create_unit(0);  // a new unit makes the backend reallocate
      ref.world.create_unit(0);
    }
    ref.tick(now, dt);
    sw.tick(now, dt);
    ASSERT_EQ(sw.world.backend_name(), now < fail_tick ? "vulkan" : "cpu") << "tick " << now;
    const parity::Divergence d = parity::compare(ref.world.data().rigs[0], sw.world.data().rigs[0], tol);
    ASSERT_FALSE(d.found) << "tick " << now << " unit slot " << d.slot << ": " << d.what;
  }
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log[0].find(std::string("injected failure at ") + failing_step), std::string::npos) << log[0];
  EXPECT_TRUE(vb->fell_back());
}

TEST_F(VulkanTest, BackendDeviceLossFallsBackToCpuAndKeepsTickingCpuStateMachines) {
  run_fallback(*ctx_, vk::StateMachineStage::kCpu, "tick", 25);
}

TEST_F(VulkanTest, BackendDeviceLossFallsBackToCpuAndKeepsTicking) {
  run_fallback(*ctx_, vk::StateMachineStage::kGpu, "tick", 25);
}

TEST_F(VulkanTest, BackendAllocationFailureFallsBackToCpuAndKeepsTicking) {
  run_fallback(*ctx_, vk::StateMachineStage::kGpu, "resync", 30);
}

}  // namespace
}  // namespace posecast
