// World: unit life cycle, queued writes (P8), input validation, determinism and threading.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "core/bake/baked_rig.h"
#include "core/runtime/cpu/cpu_backend.h"
#include "core/runtime/world.h"
#include "support_rigs.h"

namespace posecast {
namespace {

std::shared_ptr<const BakedRig> baked_chain() {
  Diagnostics diag;
  auto rig = bake_rig(test::make_chain_rig(), diag);
  EXPECT_TRUE(rig) << diag.to_string();
  return rig;
}

bool same_bits(std::span<const baked::Mat3x4> a, std::span<const baked::Mat3x4> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}

std::string current_state(const World& w, UnitId u) {
  auto v = w.debug_view(u);
  return v ? v->layers.at(0).current_state : "";
}

TEST(World, CreateStartsAtBindPoseAndEntersDefaultStateOnFirstTick) {
  World world;
  const RigId rig = world.add_rig(baked_chain());
  const UnitId u = world.create_unit(rig);
  ASSERT_NE(u, kInvalidUnit);
  ASSERT_EQ(world.local_pose(u).size(), 3u);
  EXPECT_FLOAT_EQ(world.local_pose(u)[1].t[1], 1.0f);  // bind pose
  EXPECT_FLOAT_EQ(world.model_pose(u)[2].m[7], 2.0f);  // tip at y = 2 (row 1, column 3)
  world.tick(0.1f);
  EXPECT_EQ(current_state(world, u), "Base Layer.A");  // SM7
  EXPECT_EQ(world.tick_count(), 1u);
}

// reserve_units makes room once: the units created up to that count move no per-unit array (the
// poses' storage stays where it was), start as any unit does, and tick as units created without it.
TEST(World, ReservedUnitsAllocateNothingMoreAndTickAsOthers) {
  auto rig = baked_chain();
  World world, reference;
  const RigId wr = world.add_rig(rig), rr = reference.add_rig(rig);
  std::vector<UnitId> units, refs;
  units.push_back(world.create_unit(wr));
  world.reserve_units(wr, 50);  // 1 live + 49 more
  world.reserve_units(wr, 10);  // smaller than reserved: changes nothing
  world.reserve_units(7, 10);   // no such rig: changes nothing
  const baked::PoseTransform* local = world.local_pose(units[0]).data();
  const baked::Mat3x4* model = world.model_pose(units[0]).data();
  for (int i = 1; i < 50; ++i) units.push_back(world.create_unit(wr));
  for (int i = 0; i < 50; ++i) refs.push_back(reference.create_unit(rr));
  EXPECT_EQ(world.local_pose(units[0]).data(), local);
  EXPECT_EQ(world.model_pose(units[0]).data(), model);
  EXPECT_EQ(world.unit_count(), 50u);
  units.push_back(world.create_unit(wr));  // beyond the reservation: grows as usual
  EXPECT_EQ(world.unit_count(), 51u);
  // Reserving one more unit before each creation (posecastd's CreateUnits of one unit) grows
  // geometrically, as create_unit alone does: a few moves for 1,000 units, not one each.
  World one_by_one;
  const RigId orr = one_by_one.add_rig(rig);
  const baked::PoseTransform* at = nullptr;
  int moves = 0;
  for (std::uint32_t i = 0; i < 1000; ++i) {
    one_by_one.reserve_units(orr, i + 1);
    const UnitId u = one_by_one.create_unit(orr);
    const baked::PoseTransform* first = one_by_one.local_pose(u).data() - std::size_t{i} * 3;  // 3 joints
    if (first != at) ++moves;
    at = first;
  }
  EXPECT_LE(moves, 12);
  for (int t = 0; t < 30; ++t) {
    for (int i = 0; i < 50; ++i) {
      const float speed = 0.2f + 0.02f * static_cast<float>(i) + 0.1f * std::sin(0.3f * static_cast<float>(t));
      world.set_parameter(units[static_cast<std::size_t>(i)], "speed", ParameterValue::from_float(speed));
      reference.set_parameter(refs[static_cast<std::size_t>(i)], "speed", ParameterValue::from_float(speed));
    }
    world.tick(1.0f / 30.0f);
    reference.tick(1.0f / 30.0f);
  }
  for (int i = 0; i < 50; ++i)
    ASSERT_TRUE(same_bits(world.model_pose(units[static_cast<std::size_t>(i)]),
                          reference.model_pose(refs[static_cast<std::size_t>(i)])))
        << "unit " << i;
}

TEST(World, P8_WritesApplyAtTheNextTickAndLastWriteWins) {
  World world;
  const UnitId u = world.create_unit(world.add_rig(baked_chain()));
  world.tick(0.1f);
  ASSERT_TRUE(world.set_parameter(u, "go", ParameterValue::from_bool(true)));
  ASSERT_TRUE(world.set_parameter(u, "go", ParameterValue::from_bool(false)));
  ASSERT_TRUE(world.set_parameter(u, "go", ParameterValue::from_bool(true)));
  EXPECT_EQ(world.parameter_bits(u, 0), 0u);  // not applied before the tick boundary
  world.tick(0.1f);
  EXPECT_EQ(world.parameter_bits(u, 0), 1u);
  auto view = world.debug_view(u);
  ASSERT_TRUE(view);
  EXPECT_EQ(view->layers[0].next_state, "Base Layer.B");
}

TEST(World, RejectedWritesChangeNothing) {
  World world;
  const UnitId u = world.create_unit(world.add_rig(baked_chain()));
  world.tick(0.1f);
  EXPECT_FALSE(world.set_parameter(u + 100, "go", ParameterValue::from_bool(true)));    // unknown unit
  EXPECT_FALSE(world.set_parameter(u, "nope", ParameterValue::from_bool(true)));        // unknown parameter
  EXPECT_FALSE(world.set_parameter(u, 99u, ParameterValue::from_bool(true)));           // index out of range
  EXPECT_FALSE(world.set_parameter(u, "speed", ParameterValue::from_float(NAN)));        // not finite
  EXPECT_FALSE(world.set_parameter(u, "speed", ParameterValue::from_float(INFINITY)));
  EXPECT_FALSE(world.set_parameter(u, "go", ParameterValue::from_float(1.0f)));          // type mismatch
  EXPECT_FALSE(world.set_trigger(u, "go"));                                             // not a trigger
  EXPECT_FALSE(world.set_layer_weight(u, 0, 0.5f));                                     // L2: layer 0 fixed
  EXPECT_FALSE(world.set_layer_weight(u, 7, 0.5f));
  baked::Mat3x4 bad{};
  bad.m[3] = NAN;
  EXPECT_FALSE(world.set_root_transform(u, bad));
  World reference;
  const UnitId r = reference.create_unit(reference.add_rig(baked_chain()));
  reference.tick(0.1f);
  for (int i = 0; i < 20; ++i) {
    world.tick(0.1f);
    reference.tick(0.1f);
    ASSERT_TRUE(same_bits(world.model_pose(u), reference.model_pose(r))) << "tick " << i;
  }
}

TEST(World, DestroyKeepsOtherUnitsExactlyOnTrack) {
  auto rig = baked_chain();
  World world, reference;
  const RigId wr = world.add_rig(rig), rr = reference.add_rig(rig);
  const UnitId a = world.create_unit(wr), b = world.create_unit(wr), c = world.create_unit(wr);
  const UnitId rb = reference.create_unit(rr), rc = reference.create_unit(rr);
  for (int t = 0; t < 60; ++t) {
    const float speed = 0.5f + 0.5f * std::sin(0.3f * static_cast<float>(t));
    for (World* w : {&world, &reference}) {
      const bool is_ref = w == &reference;
      const UnitId ub = is_ref ? rb : b, uc = is_ref ? rc : c;
      w->set_parameter(ub, "speed", ParameterValue::from_float(speed));
      w->set_parameter(uc, "go", ParameterValue::from_bool(t % 20 > 10));
    }
    if (t < 30) world.set_parameter(a, "go", ParameterValue::from_bool(true));
    if (t == 30) {
      world.set_parameter(a, "go", ParameterValue::from_bool(false));  // queued, then dropped
      ASSERT_TRUE(world.destroy_unit(a));
      EXPECT_FALSE(world.alive(a));
      EXPECT_FALSE(world.destroy_unit(a));
    }
    world.tick(1.0f / 30.0f);
    reference.tick(1.0f / 30.0f);
    ASSERT_TRUE(same_bits(world.model_pose(b), reference.model_pose(rb))) << "tick " << t;
    ASSERT_TRUE(same_bits(world.model_pose(c), reference.model_pose(rc))) << "tick " << t;
    EXPECT_EQ(current_state(world, c), current_state(reference, rc));
  }
  EXPECT_EQ(world.unit_count(), 2u);
}

TEST(World, D4_SameInputsGiveBitIdenticalOutputsOnAnyThreadCount) {
  auto rig = baked_chain();
  World one(WorldOptions{1}), two(WorldOptions{2});
  std::vector<UnitId> u1, u2;
  for (int i = 0; i < 300; ++i) {
    u1.push_back(one.create_unit(one.add_rig(rig)));
    u2.push_back(two.create_unit(two.add_rig(rig)));
  }
  for (int t = 0; t < 90; ++t) {
    for (std::size_t i = 0; i < u1.size(); ++i) {
      const bool go = ((static_cast<int>(i) * 7 + t) / 13) % 2 == 0;
      const float speed = 0.2f + 0.01f * static_cast<float>((static_cast<int>(i) + t) % 100);
      for (auto [w, u] : {std::pair{&one, u1[i]}, std::pair{&two, u2[i]}}) {
        w->set_parameter(u, "go", ParameterValue::from_bool(go));
        w->set_parameter(u, "speed", ParameterValue::from_float(speed));
        if ((static_cast<int>(i) + t) % 37 == 0) w->set_trigger(u, "hit");
      }
    }
    one.tick(1.0f / 30.0f);
    two.tick(1.0f / 30.0f);
    for (std::size_t i = 0; i < u1.size(); ++i)
      ASSERT_TRUE(same_bits(one.skinning_matrices(u1[i]), two.skinning_matrices(u2[i]))) << "unit " << i << " tick " << t;
    ASSERT_EQ(one.events().size(), two.events().size());
  }
}

TEST(World, EventsReportStableUnitIds) {
  World world;
  const RigId rig = world.add_rig(baked_chain());
  const UnitId a = world.create_unit(rig), b = world.create_unit(rig);
  world.tick(0.1f);
  ASSERT_TRUE(world.destroy_unit(a));  // b moves into slot 0
  world.set_parameter(b, "go", ParameterValue::from_bool(true));
  // State enter fires in the update whose transition creates the instance (A->B starts here).
  bool saw_enter_b = false;
  for (int i = 0; i < 5 && !saw_enter_b; ++i) {
    world.tick(0.1f);
    for (const WorldEvent& e : world.events())
      if (e.kind == WorldEvent::Kind::kStateEnter && e.state == "Base Layer.B") {
        EXPECT_EQ(e.unit, b);
        saw_enter_b = true;
      }
  }
  EXPECT_TRUE(saw_enter_b);
}

TEST(World, SwitchingBackendKeepsTheSimulationOnTrack) {
  auto rig = baked_chain();
  World switched, reference;
  const UnitId s = switched.create_unit(switched.add_rig(rig));
  const UnitId r = reference.create_unit(reference.add_rig(rig));
  for (int t = 0; t < 60; ++t) {
    if (t == 25) switched.set_backend(std::make_unique<CpuBackend>(1));
    for (auto [w, u] : {std::pair{&switched, s}, std::pair{&reference, r}})
      w->set_parameter(u, "go", ParameterValue::from_bool(t % 16 < 8));
    switched.tick(1.0f / 30.0f);
    reference.tick(1.0f / 30.0f);
    ASSERT_TRUE(same_bits(switched.model_pose(s), reference.model_pose(r))) << "tick " << t;
  }
}

// What the World tells its backend about unit edits (Backend::before_units_change,
// on_units_created, on_unit_destroyed): a backend holding copies of the units' state replays
// them from these calls alone, so the slots must be the ones the World used.
class RecordingBackend final : public Backend {
 public:
  std::vector<std::string> calls;
  std::string_view name() const override { return "recording"; }
  void tick(WorldData& world, float dt) override { cpu_.tick(world, dt); }
  void before_units_change(WorldData& /*world*/, std::uint32_t rig, std::uint32_t units_after) override {
    calls.push_back("before " + std::to_string(rig) + " " + std::to_string(units_after));
  }
  void on_units_created(WorldData& world, std::uint32_t rig, std::uint32_t first, std::uint32_t count) override {
    calls.push_back("created " + std::to_string(rig) + " " + std::to_string(first) + " " + std::to_string(count) +
                    " of " + std::to_string(world.rigs[rig].unit_count));
  }
  void on_unit_destroyed(WorldData& world, std::uint32_t rig, std::uint32_t slot, std::uint32_t last) override {
    calls.push_back("destroyed " + std::to_string(rig) + " " + std::to_string(slot) + " " + std::to_string(last) +
                    " of " + std::to_string(world.rigs[rig].unit_count));
  }
  void sync_to_world(WorldData& /*world*/) override { calls.push_back("sync"); }
  void on_world_changed(WorldData& /*world*/) override { calls.push_back("changed"); }

 private:
  CpuBackend cpu_{1};
};

class SyncingBackend final : public Backend {
 public:
  std::vector<std::string> calls;
  std::string_view name() const override { return "syncing"; }
  void tick(WorldData& world, float dt) override { cpu_.tick(world, dt); }
  void sync_to_world(WorldData& /*world*/) override { calls.push_back("sync"); }
  void on_world_changed(WorldData& /*world*/) override { calls.push_back("changed"); }

 private:
  CpuBackend cpu_{1};
};

TEST(World, TellsItsBackendWhichSlotsUnitEditsChanged) {
  auto rig = baked_chain();
  World world;
  auto owned = std::make_unique<RecordingBackend>();
  RecordingBackend* b = owned.get();
  world.set_backend(std::move(owned));
  const RigId other = world.add_rig(rig);
  const RigId id = world.add_rig(rig);
  world.create_unit(other);
  const UnitId u0 = world.create_unit(id), u1 = world.create_unit(id), u2 = world.create_unit(id);
  world.tick(1.0f / 30.0f);
  b->calls.clear();
  ASSERT_TRUE(world.destroy_unit(u0));  // the last unit (u2, slot 2) moves into slot 0
  EXPECT_EQ(world.slot_of(u2)->slot, 0u);
  ASSERT_TRUE(world.destroy_unit(u1));  // the last unit itself: nothing moves
  const UnitId u3 = world.create_unit(id);
  EXPECT_EQ(world.slot_of(u3)->slot, 1u);
  const std::vector<std::string> want = {"before 1 2", "destroyed 1 0 2 of 2", "before 1 1", "destroyed 1 1 1 of 1",
                                         "before 1 2", "created 1 1 1 of 2"};
  EXPECT_EQ(b->calls, want);
  // A backend that does not override them gets the sync before and the rebuild after.
  World plain;
  auto owned_plain = std::make_unique<SyncingBackend>();
  SyncingBackend* p = owned_plain.get();
  plain.set_backend(std::move(owned_plain));
  const UnitId a = plain.create_unit(plain.add_rig(rig));
  p->calls.clear();
  plain.create_unit(0);
  ASSERT_TRUE(plain.destroy_unit(a));
  EXPECT_EQ(p->calls, (std::vector<std::string>{"sync", "changed", "sync", "changed"}));
}

}  // namespace
}  // namespace posecast
