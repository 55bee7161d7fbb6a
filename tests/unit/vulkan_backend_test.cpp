// VulkanBackend in a World: switching backends on a live world keeps the simulation exactly on
// track (states, transitions, events identical; poses within issue 3's bounds), and a failing
// GPU makes the world fall back to the CPU backend without losing a tick.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <memory>
#include <optional>
#include <random>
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

using test::load_baked;
using test::VulkanTest;

// One world driven by a randomized parameter script.
struct Driven {
  World world{WorldOptions{1}};
  std::vector<UnitId> units;
  std::unique_ptr<ScriptPlayer> player;
  // reserve: room for that many units (World::reserve_units), more than n leaves the GPU's
  // record planes wider than the world.
  Driven(std::shared_ptr<const BakedRig> rig, std::uint32_t n, std::uint64_t seed, std::uint32_t reserve = 0) {
    const RigId id = world.add_rig(rig);
    if (reserve > 0) world.reserve_units(id, reserve);
    for (std::uint32_t i = 0; i < n; ++i) units.push_back(world.create_unit(id));
    ParameterScript script = ParameterScript::default_for(*rig, seed);
    if (script.wander) script.wander->interval = 0.4f;  // busier than the default: more transitions
    player = std::make_unique<ScriptPlayer>(std::move(script), units);
  }
  void tick(std::uint64_t t, float dt) {
    player->apply(world, static_cast<float>(t) * dt);
    world.tick(dt);
  }
  // Double buffered: the writes of tick t+1 are made while tick t is in flight (those of tick 0
  // before it), so every tick sees the same writes as with tick().
  void tick_pipelined(std::uint64_t t, float dt) {
    if (t == 0) player->apply(world, 0.0f);
    world.begin_tick(dt);
    player->apply(world, static_cast<float>(t + 1) * dt);
    world.finish_tick();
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

// Double buffering: a world whose writes for tick t+1 are made while the GPU runs tick t ticks
// exactly like the CPU reference ticking serially, and while a tick is in flight the world still
// shows the last completed one.
void run_double_buffered(vk::VulkanContext& ctx, const std::string& manifest, vk::StateMachineStage stage) {
  auto rig = load_baked(manifest);
  ASSERT_TRUE(rig);
  Driven ref(rig, 40, 11), gpu(rig, 40, 11);
  gpu.world.set_backend(vk::VulkanBackend::create(ctx, options(stage)));
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const float dt = 1.0f / 30.0f;
  std::uint64_t enters = 0;
  for (std::uint64_t t = 0; t < 90; ++t) {
    ref.tick(t, dt);
    if (t == 0) gpu.player->apply(gpu.world, 0.0f);
    const std::vector<baked::PoseTransform> before(gpu.world.local_pose(gpu.units[3]).begin(),
                                                   gpu.world.local_pose(gpu.units[3]).end());
    gpu.world.begin_tick(dt);
    ASSERT_EQ(gpu.world.tick_count(), t) << "a tick in flight is not complete";
    gpu.player->apply(gpu.world, static_cast<float>(t + 1) * dt);  // queued for tick t+1
    const auto during = gpu.world.local_pose(gpu.units[3]);
    ASSERT_TRUE(std::equal(during.begin(), during.end(), before.begin(), before.end(),
                           [](const baked::PoseTransform& a, const baked::PoseTransform& b) {
                             return std::memcmp(&a, &b, sizeof a) == 0;
                           }))
        << "tick " << t << ": poses changed before finish_tick";
    gpu.world.finish_tick();
    ASSERT_EQ(gpu.world.tick_count(), t + 1);
    ASSERT_EQ(gpu.world.backend_name(), "vulkan");
    const parity::Divergence d = parity::compare(ref.world.data().rigs[0], gpu.world.data().rigs[0], tol);
    ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
    for (const WorldEvent& e : gpu.world.events()) enters += e.kind == WorldEvent::Kind::kStateEnter;
  }
  EXPECT_GT(enters, 40u) << "the script made no transitions: the comparison covered nothing";
}

TEST_F(VulkanTest, BackendDoubleBufferedTicksMatchCpuTickForTick) {
  run_double_buffered(*ctx_, test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kGpu);
}

TEST_F(VulkanTest, BackendDoubleBufferedTicksMatchCpuTickForTickCpuStateMachines) {
  run_double_buffered(*ctx_, test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kCpu);
}

// The tick's fences polled around their expected end (ContextOptions::fence_poll_us, on by
// default on GPUs; here forced on lavapipe, whose own default is to block): the same ticks.
TEST_F(VulkanTest, BackendDoubleBufferedTicksMatchCpuTickForTickWithPolledFences) {
  vk::ContextOptions o;
  o.validation = true;
  o.fence_poll_us = 300;
  auto polled = vk::VulkanContext::create(o);
  ASSERT_TRUE(polled.ok()) << polled.status().message;
  ASSERT_EQ(polled.value()->fence_poll_us(), 300u);
  run_double_buffered(*polled.value(), test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kGpu);
  for (const std::string& m : polled.value()->validation_messages()) ADD_FAILURE() << m;
}

// L2: layer weights set by the host (World::set_layer_weight, posecastd's UpdateUnits) reach the
// GPU's layer states through sm_apply_writes, into their record planes (word 2 of the layer's
// state, planes as wide as the buffers' room), and the world ticks as the CPU's: states, events,
// contributors, requests and poses. Several writes per unit and tick, the last one winning (P8).
TEST_F(VulkanTest, BackendAppliesLayerWeightWritesExactly) {
  auto rig = load_baked(test::source_path("assets/fox/rig-layers.json"));
  ASSERT_TRUE(rig);
  ASSERT_GE(rig->layers.size(), 3u);
  Driven ref(rig, 37, 12), gpu(rig, 37, 12, 100);
  gpu.world.set_backend(vk::VulkanBackend::create(*ctx_, options(vk::StateMachineStage::kGpu)));
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const float dt = 1.0f / 30.0f;
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> weight(0.0f, 1.0f);
  std::uint64_t changed = 0;
  for (std::uint64_t t = 0; t < 60; ++t) {
    for (std::uint32_t k = 0; k < 12; ++k) {
      const std::size_t u = rng() % ref.units.size();
      const std::uint32_t layer = 1 + static_cast<std::uint32_t>(rng() % (rig->layers.size() - 1));
      const float w = rng() % 4 == 0 ? 0.0f : weight(rng);
      ASSERT_TRUE(ref.world.set_layer_weight(ref.units[u], layer, w));
      ASSERT_TRUE(gpu.world.set_layer_weight(gpu.units[u], layer, w));
    }
    ref.tick(t, dt);
    gpu.tick(t, dt);
    ASSERT_EQ(gpu.world.backend_name(), "vulkan");
    const RigInstances& a = ref.world.data().rigs[0];
    const RigInstances& b = gpu.world.data().rigs[0];
    const parity::Divergence d = parity::compare(a, b, tol);
    ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
    for (std::size_t i = 0; i < b.layer_states.size(); ++i) changed += b.layer_states[i].weight != 1.0f;
  }
  EXPECT_GT(changed, 1000u) << "the writes changed no layer weight: the comparison covered nothing";
}

// evaluate_poses = false (`bench vulkan --state-machines-only`): the state machines run on the
// GPU exactly as in a full tick (states, contributors, events bit for bit the CPU's, in both
// readback modes), while no pose pass runs and WorldData's poses keep their last values.
void run_state_machines_only(vk::VulkanContext& ctx, vk::Readback readback) {
  auto rig = load_baked(test::source_path("assets/fox/rig-layers.json"));
  ASSERT_TRUE(rig);
  Driven ref(rig, 40, 19), gpu(rig, 40, 19);
  vk::VulkanBackendOptions o = options(vk::StateMachineStage::kGpu);
  o.readback = readback;
  o.evaluate_poses = false;
  auto backend = vk::VulkanBackend::create(ctx, o);
  const std::vector<std::uint32_t> subscribed = {2, 7};  // ignored: no poses to read back
  backend->subscribe(0, subscribed);
  gpu.world.set_backend(std::move(backend));
  const RigInstances& a = ref.world.data().rigs[0];
  const std::vector<baked::PoseTransform> initial = gpu.world.data().rigs[0].local_poses;
  const float dt = 1.0f / 30.0f;
  std::uint64_t enters = 0;
  for (std::uint64_t t = 0; t < 90; ++t) {
    ref.tick(t, dt);
    gpu.tick(t, dt);
    ASSERT_EQ(gpu.world.backend_name(), "vulkan");
    if (readback == vk::Readback::kEvents) {
      gpu.world.create_unit(0);  // applied on the GPU in place: WorldData stays as it was
      gpu.world.sync();          // the GPU's state comes back
    }
    RigInstances b = gpu.world.data().rigs[0];
    ASSERT_EQ(std::memcmp(b.local_poses.data(), initial.data(), std::min(initial.size(), b.local_poses.size()) *
                                                                    sizeof(baked::PoseTransform)),
              0)
        << "tick " << t << ": a pose changed";
    if (readback == vk::Readback::kEvents) {
      ref.world.create_unit(0);
      ASSERT_EQ(b.unit_count, a.unit_count);
    }
    // Everything but the poses must be the reference's, bit for bit.
    b.local_poses = a.local_poses;
    b.model_poses = a.model_poses;
    b.skinning = a.skinning;
    b.float_curves = a.float_curves;
    const parity::Divergence d = parity::compare(a, b, parity::Tolerance{});
    ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
    for (const WorldEvent& e : gpu.world.events()) enters += e.kind == WorldEvent::Kind::kStateEnter;
  }
  EXPECT_GT(enters, 40u) << "the script made no transitions: the comparison covered nothing";
}

TEST_F(VulkanTest, BackendStateMachinesOnlyMatchCpuAndLeavePoses) {
  run_state_machines_only(*ctx_, vk::Readback::kEverything);
}

TEST_F(VulkanTest, BackendStateMachinesOnlyMatchCpuAndLeavePosesEventsReadback) {
  run_state_machines_only(*ctx_, vk::Readback::kEvents);
}

// Every GPU pass of a tick is timed once, under its own name: the state machines' commands are
// recorded into the pose command buffer, and its interval around them is not counted as a pose
// pass (it was, until the pose evaluator named its intervals: "pose" included the state machines).
TEST_F(VulkanTest, BackendTimesEachPassOnceByName) {
  if (!ctx_->info().timestamps) GTEST_SKIP() << "no timestamps on this queue";
  auto rig = load_baked(test::source_path("assets/fox/rig.json"));
  ASSERT_TRUE(rig);
  for (bool poses : {true, false}) {
    SCOPED_TRACE(poses ? "full tick" : "state machines only");
    Driven gpu(rig, 20, 5);
    vk::VulkanBackendOptions o = options(vk::StateMachineStage::kGpu);
    o.evaluate_poses = poses;
    auto backend = vk::VulkanBackend::create(*ctx_, o);
    vk::VulkanBackend* vb = backend.get();
    gpu.world.set_backend(std::move(backend));
    for (std::uint64_t t = 0; t < 2; ++t) gpu.tick(t, 1.0f / 30.0f);
    const auto t0 = std::chrono::steady_clock::now();
    gpu.tick(2, 1.0f / 30.0f);
    const double tick_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    std::vector<std::string> got;
    for (const vk::PassTiming& p : vb->timings(0)) {
      EXPECT_GE(p.ms, 0.0) << p.name;
      got.emplace_back(p.name);
    }
    // Submit -> first timestamp -> last timestamp -> the host's return lie inside the tick.
    const std::optional<vk::SubmissionLatency> l = vb->submission_latency(0);
    EXPECT_EQ(l.has_value(), ctx_->calibrate().has_value());
    if (l) {
      EXPECT_GE(l->gpu_span, 0.0);
      const double total = l->to_gpu_start + l->gpu_span + l->after_gpu_end;
      EXPECT_GT(total, 0.0);
      EXPECT_LE(total, tick_ms + 0.1) << "the submission's latency exceeds the tick it belongs to";
      EXPECT_GE(l->to_gpu_start, -0.5);  // the calibration's own deviation, a few microseconds
      EXPECT_LE(l->to_gpu_start, total);
      EXPECT_GE(l->after_gpu_end, -0.5);
    }
    // The Fox's poses take the fused form on every device: pose_fused.comp on GPUs, the one-layer
    // pass (one override layer, one time group per clip) on CPU devices as well.
    std::vector<std::string> want = {"upload", "state_machine"};  // no event copy: see GpuStateMachine
    if (poses) want.insert(want.end(), {"segments", "pose"});
    want.push_back("readback");
    EXPECT_EQ(got, want);
    // The fused form dispatches a persistent grid by default (its evaluator exists without poses too).
    EXPECT_EQ(vb->fused_workgroup_cap(0), vk::GpuPoseEvaluator::kDefaultFusedWorkgroupCap);
    EXPECT_EQ(vb->fused_workgroup_cap(1), 0u);  // no such rig
  }
}

// Readback::kEvents (the default): per tick only the fired events and the subscribed units'
// poses come back; the other units' poses in WorldData are left as they were until a sync
// (here: a unit is added), after which the whole world matches the CPU reference again.
TEST_F(VulkanTest, BackendReadsBackOnlyEventsAndSubscribedUnits) {
  auto rig = load_baked(test::source_path("assets/fox/rig-layers.json"));
  ASSERT_TRUE(rig);
  Driven ref(rig, 30, 13), gpu(rig, 30, 13);
  vk::VulkanBackendOptions o = options(vk::StateMachineStage::kGpu);
  o.readback = vk::Readback::kEvents;
  EXPECT_EQ(vk::VulkanBackendOptions{}.readback, vk::Readback::kEvents) << "the whole world is read back by default";
  auto backend = vk::VulkanBackend::create(*ctx_, o);
  const std::vector<std::uint32_t> subscribed = {3, 17, 99};  // slot 99 does not exist: ignored
  backend->subscribe(0, subscribed);
  gpu.world.set_backend(std::move(backend));
  const RigInstances& a = ref.world.data().rigs[0];
  const RigInstances& b = gpu.world.data().rigs[0];
  const std::size_t joints = a.joint_count();
  const std::vector<baked::PoseTransform> unsubscribed_before(b.local_poses.begin() + 5 * joints,
                                                              b.local_poses.begin() + 6 * joints);
  const float dt = 1.0f / 30.0f;
  std::uint64_t events = 0;
  for (std::uint64_t t = 0; t < 60; ++t) {
    ref.tick(t, dt);
    gpu.tick(t, dt);
    ASSERT_EQ(a.fired.size(), b.fired.size()) << "tick " << t;
    for (std::size_t i = 0; i < a.fired.size(); ++i)
      ASSERT_EQ(std::memcmp(&a.fired[i], &b.fired[i], sizeof(baked::FiredEvent)), 0) << "tick " << t << " event " << i;
    events += a.fired.size();
    for (std::uint32_t slot : {3u, 17u}) {
      for (std::size_t j = slot * joints; j < (slot + 1) * joints; ++j) {
        for (int k = 0; k < 4; ++k) ASSERT_NEAR(a.local_poses[j].r[k], b.local_poses[j].r[k], 1e-4f) << "tick " << t;
        for (int k = 0; k < 3; ++k) ASSERT_NEAR(a.local_poses[j].t[k], b.local_poses[j].t[k], 1e-2f) << "tick " << t;  // cm
        for (int k = 0; k < 12; ++k) ASSERT_NEAR(a.skinning[j].m[k], b.skinning[j].m[k], 1e-2f) << "tick " << t;
      }
    }
    // Parameters the host writes stay exact in WorldData without a readback.
    const std::uint32_t pc = a.parameter_count();
    for (std::uint32_t p = 0; p < pc; ++p) {
      if (rig->parameters[p].type != baked::PARAM_FLOAT) continue;
      for (std::uint32_t u = 0; u < a.unit_count; ++u)
        ASSERT_EQ(a.params[u * pc + p], b.params[u * pc + p]) << "tick " << t << " unit " << u << " parameter " << p;
    }
    ASSERT_EQ(std::memcmp(b.local_poses.data() + 5 * joints, unsubscribed_before.data(),
                          joints * sizeof(baked::PoseTransform)),
              0)
        << "tick " << t << ": an unsubscribed unit's pose was read back";
  }
  EXPECT_GT(events, 30u);
  ref.world.create_unit(0);  // added on the GPU in place: no sync
  gpu.world.create_unit(0);
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  ref.tick(60, dt);
  gpu.tick(60, dt);
  gpu.world.sync();  // the GPU's state into WorldData
  const parity::Divergence d = parity::compare(ref.world.data().rigs[0], gpu.world.data().rigs[0], tol);
  EXPECT_FALSE(d.found) << "after a sync, unit slot " << d.slot << ": " << d.what;
}

// The Fox on the fused or separate passes: its local poses are memoryless (local_poses_memoryless), so each
// tick evaluates only the subscribed units' poses and a sync the others', from the tick's inputs.
// The world cannot tell: the subscribed units match the CPU reference every tick, and the whole
// world at each sync — after ticks, right after units outgrew their buffers (moved into larger
// ones on the device), right after units were destroyed — and after a switch to the CPU backend.
void run_memoryless_world(vk::VulkanContext& ctx, vk::PosePasses passes) {
  auto rig = load_baked(test::source_path("assets/fox/rig.json"));
  ASSERT_TRUE(rig);
  Driven ref(rig, 30, 17), gpu(rig, 30, 17, 32);
  vk::VulkanBackendOptions o = options(vk::StateMachineStage::kGpu);
  o.readback = vk::Readback::kEvents;
  o.pose_passes = passes;
  auto backend = vk::VulkanBackend::create(ctx, o);
  vk::VulkanBackend* vb = backend.get();
  backend->subscribe(0, std::vector<std::uint32_t>{3, 17});
  gpu.world.set_backend(std::move(backend));
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const RigInstances& a = ref.world.data().rigs[0];
  const RigInstances& b = gpu.world.data().rigs[0];
  const std::size_t joints = a.joint_count();
  auto whole_world = [&](const char* when, std::uint64_t t) {
    const parity::Divergence d = parity::compare(a, b, tol);
    ASSERT_FALSE(d.found) << when << ", tick " << t << " unit slot " << d.slot << ": " << d.what;
  };
  const float dt = 1.0f / 30.0f;
  std::uint64_t enters = 0;
  for (std::uint64_t t = 0; t < 70; ++t) {
    if (t == 45) {  // beyond the room for 32: larger buffers, then a sync before any tick
      for (int i = 0; i < 5; ++i) ASSERT_EQ(ref.world.create_unit(0), gpu.world.create_unit(0));
      gpu.world.sync();
      whole_world("after growing", t);
    }
    if (t == 53) {  // (no sync since the tick before either: the poses of unread units are due)
      for (UnitId u : {ref.units[4], ref.units[20]}) ASSERT_TRUE(ref.world.destroy_unit(u) && gpu.world.destroy_unit(u));
      gpu.world.sync();
      whole_world("after destroying", t);
    }
    if (t == 60) gpu.world.set_backend(std::make_unique<CpuBackend>(1));
    ref.tick(t, dt);
    gpu.tick(t, dt);
    if (t < 60) {
      ASSERT_EQ(gpu.world.backend_name(), "vulkan");
      ASSERT_TRUE(vb->poses_of_read_units_only(0)) << "tick " << t;
      ASSERT_EQ(a.fired.size(), b.fired.size()) << "tick " << t;
      for (std::uint32_t slot : {3u, 17u}) {
        for (std::size_t j = slot * joints; j < (slot + 1) * joints; ++j) {
          for (int k = 0; k < 4; ++k) ASSERT_NEAR(a.local_poses[j].r[k], b.local_poses[j].r[k], 1e-4f) << "tick " << t;
          for (int k = 0; k < 3; ++k) ASSERT_NEAR(a.local_poses[j].t[k], b.local_poses[j].t[k], 1e-2f) << "tick " << t;
          for (int k = 0; k < 12; ++k) ASSERT_NEAR(a.skinning[j].m[k], b.skinning[j].m[k], 1e-2f) << "tick " << t;
        }
      }
      if (t % 10 == 9) {
        gpu.world.sync();
        whole_world("at a sync", t);
      }
    } else {
      whole_world("on the CPU backend", t);
    }
    for (const WorldEvent& e : ref.world.events()) enters += e.kind == WorldEvent::Kind::kStateEnter;
  }
  EXPECT_GT(enters, 20u) << "the script made few transitions: the comparison covered little";
}

TEST_F(VulkanTest, BackendEvaluatesOnlySubscribedPosesOfAMemorylessRigAndTheRestAtASync) {
  run_memoryless_world(*ctx_, vk::PosePasses::kFused);
}

TEST_F(VulkanTest, BackendEvaluatesOnlySubscribedPosesOfAMemorylessRigAndTheRestAtASyncSeparatePasses) {
  run_memoryless_world(*ctx_, vk::PosePasses::kSeparate);
}

// Enough subscribed units that worker threads copy their poses into WorldData: the same bytes as
// one thread, and still only the subscribed units (duplicates in the subscription count once).
TEST_F(VulkanTest, BackendCopiesManySubscribedUnitsOnThreadsExactly) {
  auto rig = load_baked(test::source_path("assets/fox/rig-layers.json"));
  ASSERT_TRUE(rig);
  const std::uint32_t units = 2 * vk::VulkanBackend::kParallelReadbackUnits + 40;
  std::vector<std::uint32_t> subscribed;
  for (std::uint32_t s = units; s-- > 0;)
    if (s % 5 != 1) subscribed.push_back(s);  // descending, every fifth left out
  subscribed.push_back(7);                    // a duplicate
  ASSERT_GE(subscribed.size(), vk::VulkanBackend::kParallelReadbackUnits);
  Driven one(rig, units, 31), many(rig, units, 31);
  for (auto [d, threads] : {std::pair<Driven*, unsigned>{&one, 1u}, {&many, 3u}}) {
    vk::VulkanBackendOptions o = options(vk::StateMachineStage::kGpu);
    o.readback = vk::Readback::kEvents;
    o.readback_threads = threads;
    auto backend = vk::VulkanBackend::create(*ctx_, o);
    backend->subscribe(0, subscribed);
    d->world.set_backend(std::move(backend));
  }
  const RigInstances& a = one.world.data().rigs[0];
  const RigInstances& b = many.world.data().rigs[0];
  const std::size_t joints = a.joint_count();
  const std::vector<baked::PoseTransform> left_out(b.local_poses.begin() + joints, b.local_poses.begin() + 2 * joints);
  auto same = [](const auto& x, const auto& y) {  // empty vectors' data() may be null: no memcmp then
    return x.size() == y.size() && (x.empty() || std::memcmp(x.data(), y.data(), x.size() * sizeof(x[0])) == 0);
  };
  for (std::uint64_t t = 0; t < 20; ++t) {
    one.tick(t, 1.0f / 30.0f);
    many.tick(t, 1.0f / 30.0f);
    ASSERT_TRUE(same(a.local_poses, b.local_poses)) << "tick " << t;
    ASSERT_TRUE(same(a.model_poses, b.model_poses)) << "tick " << t;
    ASSERT_TRUE(same(a.skinning, b.skinning)) << "tick " << t;
    ASSERT_TRUE(same(a.float_curves, b.float_curves)) << "tick " << t;
    ASSERT_EQ(std::memcmp(b.local_poses.data() + joints, left_out.data(), joints * sizeof(baked::PoseTransform)), 0)
        << "tick " << t << ": unit slot 1 is not subscribed, yet its pose was read back";
  }
  EXPECT_NE(std::memcmp(b.local_poses.data(), b.local_poses.data() + 2 * joints, joints * sizeof(baked::PoseTransform)), 0)
      << "two subscribed units hold the same pose: nothing was copied";
}

// Puts `gpu`'s world on a backend with the state machines on the GPU and an event list (and
// smallest event copy) of 4 entries, so that a few hundred units overflow it and change its size.
vk::VulkanBackend* install_small_event_list(vk::VulkanContext& ctx, Driven& gpu) {
  vk::VulkanBackendOptions o = options(vk::StateMachineStage::kGpu);
  o.initial_event_capacity = 4;
  auto backend = vk::VulkanBackend::create(ctx, o);
  vk::VulkanBackend* vb = backend.get();
  gpu.world.set_backend(std::move(backend));
  return vb;
}

// A tick that fires more events than the compact list holds: the list grows, the state-machine
// pass re-runs on the same (double-buffered) inputs, and events and state stay exactly the CPU's.
TEST_F(VulkanTest, BackendEventListOverflowRerunsTheTickExactly) {
  auto rig = load_baked(test::data_path("controllers/interrupts/rig.json"));
  ASSERT_TRUE(rig);
  Driven ref(rig, 120, 17), gpu(rig, 120, 17);
  vk::VulkanBackend* vb = install_small_event_list(*ctx_, gpu);
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const float dt = 1.0f / 30.0f;
  std::size_t most = 0;
  for (std::uint64_t t = 0; t < 60; ++t) {
    ref.tick(t, dt);
    gpu.tick(t, dt);
    most = std::max(most, ref.world.data().rigs[0].fired.size());
    const parity::Divergence d = parity::compare(ref.world.data().rigs[0], gpu.world.data().rigs[0], tol);
    ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
  }
  EXPECT_GT(most, 4u) << "no tick fired more events than the initial list holds";
  EXPECT_GT(vb->event_overflow_reruns(0), 0u);
  EXPECT_EQ(gpu.world.backend_name(), "vulkan");
}

// The event list lives in host-visible memory, where the state machines write it, and ends at
// the first zero rank: the host zeroes the ranks it read, so that a tick firing fewer events than
// the one before reads none of the earlier tick's. Counts rise and fall here (a burst past the
// initial list of 4, which grows, then quieter ticks), and events and state stay exactly the CPU's
// throughout (E6 order included).
TEST_F(VulkanTest, BackendEventListEndsWithTheTicksOwnEventsExactly) {
  auto rig = load_baked(test::data_path("controllers/interrupts/rig.json"));
  ASSERT_TRUE(rig);
  Driven ref(rig, 200, 23), gpu(rig, 200, 23);
  vk::VulkanBackend* vb = install_small_event_list(*ctx_, gpu);
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const float dt = 1.0f / 30.0f;
  std::size_t burst = 0, previous = 0, drops = 0;
  for (std::uint64_t t = 0; t < 240; ++t) {
    ref.tick(t, dt);
    gpu.tick(t, dt);
    const parity::Divergence d = parity::compare(ref.world.data().rigs[0], gpu.world.data().rigs[0], tol);
    ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
    const std::size_t fired = ref.world.data().rigs[0].fired.size();
    ASSERT_EQ(gpu.world.data().rigs[0].fired.size(), fired) << "tick " << t;
    burst = std::max(burst, fired);
    drops += fired < previous;
    previous = fired;
  }
  EXPECT_GT(burst, 4u) << "no tick fired more events than the initial list holds";
  EXPECT_GE(vb->event_capacity(0), burst);
  EXPECT_GT(vb->event_overflow_reruns(0), 0u);
  EXPECT_GT(drops, 10u) << "the counts never fell: stale entries went untested";
  EXPECT_EQ(gpu.world.backend_name(), "vulkan");
}

// Units created and destroyed on a live world go to the GPU's copies in place: no unit's state
// is synced back (VulkanBackend::Stats::downloads) and nothing is rebuilt from WorldData; the rig
// moves into larger buffers on the device when its units outgrow the room, and the world ticks
// exactly as the CPU reference making the same edits (states, events, poses).
// in_place false: the form before (VulkanBackendOptions::units_in_place): every edit syncs every
// unit back and the next tick re-uploads or rebuilds; the same results. fail_grow: the larger
// buffers cannot be had (as when device memory runs out): the world is synced and the rig rebuilt
// at its size, still on the GPU, losing nothing.
void run_unit_churn(vk::VulkanContext& ctx, const std::string& manifest, vk::StateMachineStage stage,
                    vk::Readback readback, bool in_place = true, bool fail_grow = false) {
  auto rig = load_baked(manifest);
  ASSERT_TRUE(rig);
  World ref{WorldOptions{1}}, gpu{WorldOptions{1}};
  vk::VulkanBackendOptions o = options(stage);
  o.readback = readback;
  o.units_in_place = in_place;
  auto owned = vk::VulkanBackend::create(ctx, o);
  vk::VulkanBackend* vb = owned.get();
  ASSERT_EQ(vb->units_in_place(), in_place);
  std::uint32_t grow_attempts = 0;
  vb->set_failure_hook([&](std::string_view step) {
    if (step != "grow") return VK_SUCCESS;
    ++grow_attempts;
    return fail_grow ? VK_ERROR_OUT_OF_DEVICE_MEMORY : VK_SUCCESS;
  });
  gpu.set_backend(std::move(owned));
  for (World* w : {&ref, &gpu}) {
    w->add_rig(rig);
    w->reserve_units(0, 32);  // the GPU's first buffers: room for 32
  }
  // Unit ids are handed out in creation order, so both worlds give the same ids to the same
  // creations and the script can name every unit that will ever exist (writes to dead or
  // not-yet-created ones are refused alike).
  std::vector<UnitId> ids(200);
  for (std::uint32_t i = 0; i < ids.size(); ++i) ids[i] = i;
  ParameterScript script = ParameterScript::default_for(*rig, 23);
  if (script.wander) script.wander->interval = 0.4f;
  ScriptPlayer ref_player(script, ids), gpu_player(script, ids);
  std::vector<UnitId> live;
  auto create = [&](std::uint32_t n) {
    for (std::uint32_t i = 0; i < n; ++i) {
      const UnitId a = ref.create_unit(0), b = gpu.create_unit(0);
      ASSERT_EQ(a, b);
      live.push_back(a);
    }
  };
  auto destroy = [&](std::size_t index) {  // by position in `live`
    const UnitId u = live[index];
    ASSERT_TRUE(ref.destroy_unit(u));
    ASSERT_TRUE(gpu.destroy_unit(u));
    live.erase(live.begin() + static_cast<std::ptrdiff_t>(index));
  };
  create(24);
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const float dt = 1.0f / 30.0f;
  std::uint64_t syncs = 0, events = 0;
  for (std::uint64_t t = 0; t < 70; ++t) {
    switch (t) {
      case 5: create(4); break;  // 28 of room for 32
      case 10:                   // moves of units on the GPU, and the last unit destroyed
        destroy(3);
        destroy(live.size() - 1);
        destroy(0);
        break;
      case 12:  // new units moved before they ever ticked, old ones into their slots
        create(3);
        destroy(live.size() - 2);
        destroy(1);
        destroy(live.size() - 1);
        break;
      case 20: create(20); break;  // beyond the room: larger buffers, copied on the device
      case 30:
        for (std::size_t k : {7u, 0u, 30u, 12u, 2u}) destroy(std::min(k, live.size() - 1));
        break;
      case 40:
        while (live.size() > 2) destroy(live.size() % 3);
        create(5);
        break;
      case 50:
        while (!live.empty()) destroy(0);
        break;
      case 52: create(6); break;  // a rig of no units gets units again
      default: break;
    }
    ref_player.apply(ref, static_cast<float>(t) * dt);
    gpu_player.apply(gpu, static_cast<float>(t) * dt);
    ref.tick(dt);
    gpu.tick(dt);
    ASSERT_EQ(gpu.backend_name(), "vulkan") << "tick " << t;
    const RigInstances& a = ref.data().rigs[0];
    ASSERT_EQ(gpu.data().rigs[0].unit_count, a.unit_count) << "tick " << t;
    if (readback == vk::Readback::kEvents && t % 7 != 6) {
      RigInstances b = a;  // the events come back every tick; the rest only at a sync
      b.fired = gpu.data().rigs[0].fired;
      const parity::Divergence d = parity::compare(a, b, tol);
      ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
    } else {
      if (readback == vk::Readback::kEvents) {
        gpu.sync();
        ++syncs;
      }
      const parity::Divergence d = parity::compare(a, gpu.data().rigs[0], tol);
      ASSERT_FALSE(d.found) << "tick " << t << " unit slot " << d.slot << ": " << d.what;
    }
    events += a.fired.size();
  }
  EXPECT_GT(events, 100u) << "the script fired little: the comparison covered little";
  const vk::VulkanBackend::Stats& st = vb->stats();
  if (!in_place) {
    EXPECT_EQ(st.unit_edits, 0u);
    EXPECT_EQ(st.regrows, 0u);
    EXPECT_GT(st.downloads, syncs) << "the edits synced the world";
    EXPECT_GT(st.rebuilds, 1u) << "new unit counts rebuilt the rig's GPU copies";
    return;
  }
  EXPECT_EQ(grow_attempts, 1u) << "44 units outgrew room for 32 once (twice the room: 64)";
  if (fail_grow) {
    EXPECT_EQ(st.regrows, 0u);
    EXPECT_EQ(st.rebuilds, 2u) << "the rig rebuilt from WorldData once the larger buffers failed";
    EXPECT_EQ(st.downloads, syncs + (readback == vk::Readback::kEvents ? 1u : 0u)) << "one sync for the failure";
    return;
  }
  EXPECT_EQ(st.rebuilds, 1u) << "the rig's GPU copies were rebuilt from WorldData after the first tick";
  EXPECT_EQ(st.regrows, 1u) << "44 units outgrew room for 32 once (twice the room: 64)";
  EXPECT_GE(st.unit_edits, 7u);
  EXPECT_EQ(st.downloads, readback == vk::Readback::kEvents ? syncs : 0u) << "a unit edit synced the world";
}

TEST_F(VulkanTest, BackendCreatesAndDestroysUnitsInPlaceExactlyEventsReadback) {
  run_unit_churn(*ctx_, test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kGpu,
                 vk::Readback::kEvents);
}

TEST_F(VulkanTest, BackendCreatesAndDestroysUnitsInPlaceExactlyFullReadback) {
  run_unit_churn(*ctx_, test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kGpu,
                 vk::Readback::kEverything);
}

TEST_F(VulkanTest, BackendCreatesAndDestroysUnitsBySyncAndRebuildExactly) {
  run_unit_churn(*ctx_, test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kGpu,
                 vk::Readback::kEvents, false);
}

TEST_F(VulkanTest, BackendCreatesUnitsWhereLargerBuffersFailBySyncAndRebuildExactly) {
  run_unit_churn(*ctx_, test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kGpu,
                 vk::Readback::kEvents, true, true);
}

TEST_F(VulkanTest, BackendCreatesAndDestroysUnitsInPlaceExactlyCpuStateMachines) {
  run_unit_churn(*ctx_, test::source_path("assets/fox/rig-layers.json"), vk::StateMachineStage::kCpu,
                 vk::Readback::kEvents);
}

// Device loss / allocation failure (through the injection hook): the world logs why, switches
// to the CPU backend and continues as if nothing happened. `pipelined`: the world is driven
// double buffered, so a failure in finish_tick() happens with the next tick's writes queued.
void run_fallback(vk::VulkanContext& ctx, vk::StateMachineStage stage, const char* failing_step,
                  std::uint64_t fail_tick, bool pipelined = false) {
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
      sw.world.create_unit(0);  // a new unit: the backend brings its GPU copies up to date
      ref.world.create_unit(0);
    }
    ref.tick(now, dt);
    if (pipelined) {
      sw.tick_pipelined(now, dt);
    } else {
      sw.tick(now, dt);
    }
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

TEST_F(VulkanTest, BackendDeviceLossWhileTickInFlightKeepsTheQueuedWrites) {
  run_fallback(*ctx_, vk::StateMachineStage::kGpu, "finish", 25, true);
}

TEST_F(VulkanTest, BackendDeviceLossWhileTickInFlightKeepsTheQueuedWritesCpuStateMachines) {
  run_fallback(*ctx_, vk::StateMachineStage::kCpu, "finish", 25, true);
}

TEST_F(VulkanTest, BackendAllocationFailureFallsBackToCpuAndKeepsTicking) {
  run_fallback(*ctx_, vk::StateMachineStage::kGpu, "resync", 30);
}

// With Readback::kEvents the host reads only the subscribed units' poses, so after a fallback the
// CPU evaluates only theirs for a memoryless rig (the Fox), and the rest at a sync, as the GPU did:
// a million dense64 units took 162 ms per tick with every pose on a 16-core host, 6.4 ms with
// the 1,000 read ones only. The world is synced before the failing tick, so nothing the GPU held
// is lost.
TEST_F(VulkanTest, BackendFallbackKeepsEvaluatingOnlyTheReadUnitsOfAMemorylessRig) {
  auto rig = load_baked(test::source_path("assets/fox/rig.json"));
  ASSERT_TRUE(rig);
  Driven ref(rig, 30, 13), sw(rig, 30, 13);
  std::vector<std::string> log;
  vk::VulkanBackendOptions o = options(vk::StateMachineStage::kGpu, &log);
  o.readback = vk::Readback::kEvents;
  auto backend = vk::VulkanBackend::create(*ctx_, o);
  vk::VulkanBackend* vb = backend.get();
  constexpr std::uint64_t kFail = 20;
  std::uint64_t now = 0;
  vb->set_failure_hook([&](std::string_view step) { return now == kFail && step == "tick" ? VK_ERROR_DEVICE_LOST : VK_SUCCESS; });
  sw.world.set_backend(std::move(backend));
  sw.world.read_poses_of(std::vector<UnitId>{sw.units[3], sw.units[17]});
  parity::Tolerance tol;
  tol.metres_per_unit = 0.01f;
  const RigInstances& a = ref.world.data().rigs[0];
  const RigInstances& b = sw.world.data().rigs[0];
  const std::size_t joints = a.joint_count();
  const float dt = 1.0f / 30.0f;
  std::vector<baked::PoseTransform> unread;  // slot 5's local pose after the previous tick
  std::uint64_t unchanged = 0;
  for (now = 0; now < 45; ++now) {
    if (now == kFail) sw.world.sync();  // WorldData complete: the CPU continues exactly from it
    ref.tick(now, dt);
    sw.tick(now, dt);
    ASSERT_EQ(sw.world.backend_name(), now < kFail ? "vulkan" : "cpu") << "tick " << now;
    for (std::uint32_t slot : {3u, 17u}) {
      for (std::size_t j = slot * joints; j < (slot + 1) * joints; ++j) {
        for (int k = 0; k < 4; ++k) ASSERT_NEAR(a.local_poses[j].r[k], b.local_poses[j].r[k], 1e-4f) << "tick " << now;
        for (int k = 0; k < 12; ++k) ASSERT_NEAR(a.skinning[j].m[k], b.skinning[j].m[k], 1e-2f) << "tick " << now;
      }
    }
    const std::vector<baked::PoseTransform> slot5(b.local_poses.begin() + 5 * joints, b.local_poses.begin() + 6 * joints);
    if (now > kFail && now % 8 != 0 && !unread.empty())
      unchanged += std::memcmp(unread.data(), slot5.data(), joints * sizeof(baked::PoseTransform)) == 0;
    unread = slot5;
    if (now % 8 == 7) {
      sw.world.sync();
      const parity::Divergence d = parity::compare(a, b, tol);
      ASSERT_FALSE(d.found) << "at a sync, tick " << now << " unit slot " << d.slot << ": " << d.what;
      unread.clear();
    }
  }
  EXPECT_TRUE(vb->fell_back());
  ASSERT_EQ(log.size(), 1u);
  EXPECT_GT(unchanged, 12u) << "an unread unit's pose changed from tick to tick after the fallback: every unit was evaluated";
}

// A controller without layers is valid (its units hold the bind pose). The GPU state machines
// refused such a rig and the world fell back to the CPU (found by
// VulkanTest.ParityOnMutatedInterruptionRigs); the backend runs it without them now.
TEST_F(VulkanTest, BackendRunsARigWithoutLayers) {
  Rig rig = test::make_chain_rig();
  rig.controller.layers.clear();
  Diagnostics diag;
  auto baked = bake_rig(rig, diag);
  ASSERT_TRUE(baked) << diag.to_string();
  ASSERT_TRUE(baked->layers.empty());
  for (const auto stage : {vk::StateMachineStage::kGpu, vk::StateMachineStage::kCpu}) {
    parity::RunOptions o;
    o.units = 5;
    o.ticks = 10;
    o.backend.state_machines = stage;
    o.context = ctx_.get();
    const parity::RunResult r = parity::run(baked, o);
    ASSERT_TRUE(r.error.empty()) << r.error;
    EXPECT_FALSE(r.fell_back) << "the Vulkan world fell back to the CPU";
    EXPECT_FALSE(r.diverged) << "tick " << r.tick << ", unit " << r.unit << ": " << r.what;
    EXPECT_EQ(r.ticks_run, 10u);
  }
}

}  // namespace
}  // namespace posecast
