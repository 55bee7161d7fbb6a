// CpuBackendOptions::poses_of_read_units_only: where a rig's poses are memoryless
// (local_poses_memoryless), a tick evaluates only the poses of the units the host reads
// (World::read_poses_of), and a sync the others', with the bits of a backend that evaluates every
// unit every tick (D4); the state machines run for every unit. Other rigs evaluate every unit.
#include <gtest/gtest.h>

#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "baked_rigs.h"
#include "core/runtime/cpu/cpu_backend.h"
#include "core/runtime/world.h"
#include "core/scenario/parameter_script.h"
#include "test_paths.h"

namespace posecast {
namespace {

std::shared_ptr<const BakedRig> load_fox(const char* manifest) { return test::load_baked(test::source_path(manifest)); }

// A world of `n` units driven by the rig's default parameter script (the same in every world of
// the same seed), on `backend`.
struct Driven {
  World world{WorldOptions{1}};
  std::vector<UnitId> units;
  std::unique_ptr<ScriptPlayer> player;
  Driven(std::shared_ptr<const BakedRig> rig, std::uint32_t n, std::unique_ptr<Backend> backend) {
    if (backend) world.set_backend(std::move(backend));
    const RigId id = world.add_rig(rig);
    for (std::uint32_t i = 0; i < n; ++i) units.push_back(world.create_unit(id));
    ParameterScript script = ParameterScript::default_for(*rig, 29);
    if (script.wander) script.wander->interval = 0.4f;  // busy: many transitions
    player = std::make_unique<ScriptPlayer>(std::move(script), units);
  }
  void tick(std::uint64_t t, float dt) {
    player->apply(world, static_cast<float>(t) * dt);
    world.tick(dt);
  }
};

template <typename T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

template <typename T>
bool same_unit(const std::vector<T>& a, const std::vector<T>& b, std::uint32_t slot, std::size_t per_unit) {
  return per_unit == 0 || std::memcmp(a.data() + slot * per_unit, b.data() + slot * per_unit, per_unit * sizeof(T)) == 0;
}

// Every unit's state machines and poses (and the tick's events) bit for bit.
::testing::AssertionResult same_world(const RigInstances& a, const RigInstances& b) {
  if (a.unit_count != b.unit_count) return ::testing::AssertionFailure() << "unit counts differ";
  if (!same_bytes(a.fired, b.fired)) return ::testing::AssertionFailure() << "events differ";
  if (!same_bytes(a.layer_states, b.layer_states)) return ::testing::AssertionFailure() << "layer states differ";
  if (!same_bytes(a.local_poses, b.local_poses)) return ::testing::AssertionFailure() << "local poses differ";
  if (!same_bytes(a.model_poses, b.model_poses)) return ::testing::AssertionFailure() << "model poses differ";
  if (!same_bytes(a.skinning, b.skinning)) return ::testing::AssertionFailure() << "skinning matrices differ";
  if (!same_bytes(a.float_curves, b.float_curves)) return ::testing::AssertionFailure() << "float curves differ";
  return ::testing::AssertionSuccess();
}

std::unique_ptr<CpuBackend> read_units_backend(unsigned threads) {
  return std::make_unique<CpuBackend>(CpuBackendOptions{threads, true});
}

TEST(CpuReadUnits, MemorylessRigEvaluatesOnlyReadUnitsAndTheRestAtASync) {
  auto rig = load_fox("assets/fox/rig.json");
  ASSERT_TRUE(rig);
  ASSERT_TRUE(local_poses_memoryless(*rig));
  auto owned = read_units_backend(2);  // two threads against the reference's one: D4
  CpuBackend* lazy_backend = owned.get();
  Driven ref(rig, 150, nullptr), lazy(rig, 150, std::move(owned));
  const RigInstances& a = ref.world.data().rigs[0];
  const RigInstances& b = lazy.world.data().rigs[0];
  EXPECT_TRUE(lazy_backend->poses_of_read_units_only(b));
  // Units in both halves of a chunk of 64, two of them adjacent (one run), the last slot.
  std::vector<UnitId> read = {lazy.units[3], lazy.units[70], lazy.units[71], lazy.units[149]};
  lazy.world.read_poses_of(read);
  const std::size_t joints = a.joint_count();
  const std::size_t floats = a.rig->float_curve_names.size();
  const float dt = 1.0f / 30.0f;
  std::uint64_t stale = 0, enters = 0;
  for (std::uint64_t t = 0; t < 80; ++t) {
    if (t == 25) {  // another set: the first slot, a unit destroyed below, the last slot
      read = {lazy.units[0], lazy.units[12], lazy.units[149]};
      lazy.world.read_poses_of(read);
    }
    if (t == 33) {  // destroying syncs first; the last unit, read, moves into slot 40, unread until now
      for (UnitId u : {ref.units[40], ref.units[12]}) ASSERT_TRUE(ref.world.destroy_unit(u) && lazy.world.destroy_unit(u));
      ASSERT_TRUE(same_world(a, b)) << "after destroying, tick " << t;
    }
    if (t == 41) {
      for (int i = 0; i < 3; ++i) ASSERT_EQ(ref.world.create_unit(0), lazy.world.create_unit(0));
      ASSERT_TRUE(same_world(a, b)) << "after creating, tick " << t;
    }
    if (t == 70) lazy.world.set_backend(std::make_unique<CpuBackend>(1));  // syncs, then every unit
    ref.tick(t, dt);
    lazy.tick(t, dt);
    for (const WorldEvent& e : ref.world.events()) enters += e.kind == WorldEvent::Kind::kStateEnter;
    if (t >= 70) {
      ASSERT_TRUE(same_world(a, b)) << "on a backend evaluating every unit, tick " << t;
      continue;
    }
    ASSERT_TRUE(same_bytes(a.fired, b.fired)) << "tick " << t;
    ASSERT_TRUE(same_bytes(a.layer_states, b.layer_states)) << "tick " << t;
    for (UnitId u : read) {
      const auto at = lazy.world.slot_of(u);
      if (!at) continue;  // destroyed
      const std::uint32_t s = at->slot;
      ASSERT_TRUE(same_unit(a.local_poses, b.local_poses, s, joints)) << "tick " << t << " slot " << s;
      ASSERT_TRUE(same_unit(a.model_poses, b.model_poses, s, joints)) << "tick " << t << " slot " << s;
      ASSERT_TRUE(same_unit(a.skinning, b.skinning, s, joints)) << "tick " << t << " slot " << s;
      ASSERT_TRUE(same_unit(a.float_curves, b.float_curves, s, floats)) << "tick " << t << " slot " << s;
    }
    // A unit nobody reads keeps an older pose until a sync: proof that it was not evaluated.
    stale += !same_unit(a.local_poses, b.local_poses, 5, joints);
    if (t % 10 == 9) {
      lazy.world.sync();
      ASSERT_TRUE(same_world(a, b)) << "at a sync, tick " << t;
      lazy.world.sync();  // nothing left to evaluate: the same
      ASSERT_TRUE(same_world(a, b)) << "at a second sync, tick " << t;
    }
  }
  EXPECT_GT(stale, 30u) << "an unread unit's pose was up to date after most ticks: every unit was evaluated";
  EXPECT_GT(enters, 30u) << "the script made few transitions: the comparison covered little";
}

// Subscribed slots the rig does not have, duplicates and an unsorted list: ignored, counted once.
TEST(CpuReadUnits, BackendSubscriptionIgnoresSlotsBeyondTheUnitsAndDuplicates) {
  auto rig = load_fox("assets/fox/rig.json");
  ASSERT_TRUE(rig);
  auto owned = read_units_backend(1);
  CpuBackend* backend = owned.get();
  Driven ref(rig, 10, nullptr), lazy(rig, 10, std::move(owned));
  backend->subscribe(0, std::vector<std::uint32_t>{9, 2, 2, 500, 7});
  backend->subscribe(3, std::vector<std::uint32_t>{1});  // no such rig yet
  const RigInstances& a = ref.world.data().rigs[0];
  const RigInstances& b = lazy.world.data().rigs[0];
  const std::size_t joints = a.joint_count();
  for (std::uint64_t t = 0; t < 12; ++t) {
    ref.tick(t, 1.0f / 30.0f);
    lazy.tick(t, 1.0f / 30.0f);
    for (std::uint32_t s : {2u, 7u, 9u}) ASSERT_TRUE(same_unit(a.skinning, b.skinning, s, joints)) << "tick " << t;
  }
  EXPECT_FALSE(same_unit(a.local_poses, b.local_poses, 0, joints)) << "slot 0 is not subscribed, yet evaluated";
  lazy.world.sync();
  EXPECT_TRUE(same_world(a, b));
}

// The layered Fox passes poses through (L6: a masked override layer over the base): its later
// ticks read earlier poses, so every unit is evaluated every tick and no sync is needed.
TEST(CpuReadUnits, RigWhosePosesCarryOverEvaluatesEveryUnit) {
  auto rig = load_fox("assets/fox/rig-layers.json");
  ASSERT_TRUE(rig);
  ASSERT_FALSE(local_poses_memoryless(*rig));
  auto owned = read_units_backend(2);
  CpuBackend* backend = owned.get();
  Driven ref(rig, 40, nullptr), lazy(rig, 40, std::move(owned));
  lazy.world.read_poses_of(std::vector<UnitId>{lazy.units[1]});
  EXPECT_FALSE(backend->poses_of_read_units_only(lazy.world.data().rigs[0]));
  for (std::uint64_t t = 0; t < 40; ++t) {
    ref.tick(t, 1.0f / 30.0f);
    lazy.tick(t, 1.0f / 30.0f);
    ASSERT_TRUE(same_world(ref.world.data().rigs[0], lazy.world.data().rigs[0])) << "tick " << t;
  }
}

}  // namespace
}  // namespace posecast
