// World: unit life cycle, queued writes (P8), input validation, determinism and threading.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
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

}  // namespace
}  // namespace posecast
