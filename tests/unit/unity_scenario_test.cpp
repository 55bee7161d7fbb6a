// Behaviour of the real Unity controllers (open project 1) once imported, baked and run by the
// World: their FBX / missing clips are bound to stand-in clips by name (issue 5).
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <set>

#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"
#include "core/import/unity/unity_import.h"
#include "core/runtime/world.h"
#include "test_paths.h"

namespace posecast {
namespace {

std::string asset(const std::string& name) { return test::shared_path("assets/unity/open-project-1/" + name); }

// A 1 s looping stand-in clip turning `joint` about Y by `angle`.
Clip stand_in(const std::string& name, const std::string& joint, float angle) {
  Clip c;
  c.name = name;
  c.duration = 1.0f;
  c.loop = true;
  JointTrack t;
  t.joint_name = joint;
  t.rotation.interpolation = Interpolation::kLinear;
  for (int k = 0; k <= 2; ++k) {
    Key key;
    key.time = 0.5f * static_cast<float>(k);
    const float a = angle * static_cast<float>(k % 2);
    key.value = {0.0f, std::sin(a / 2), 0.0f, std::cos(a / 2)};
    t.rotation.keys.push_back(key);
  }
  c.tracks.push_back(t);
  return c;
}

// Rig from an imported controller: skeleton from joint paths, one stand-in per unresolved clip.
std::shared_ptr<const BakedRig> bake(const UnityImport& u, const std::vector<std::string>& paths) {
  Rig rig;
  rig.name = u.controller.name;
  rig.skeleton.name = rig.name;
  std::map<std::string, int> index;
  for (const std::string& p : paths) {
    const auto slash = p.rfind('/');
    const std::string name = slash == std::string::npos ? p : p.substr(slash + 1);
    const int parent = slash == std::string::npos ? -1 : index.at(p.substr(0, slash));
    index[p] = static_cast<int>(rig.skeleton.joint_names.size());
    rig.skeleton.joint_names.push_back(name);
    rig.skeleton.parents.push_back(parent);
    rig.skeleton.bind_pose.emplace_back();
    rig.skeleton.inverse_bind.emplace_back(1.0f);
  }
  float angle = 0.1f;
  for (const auto& c : u.unresolved) rig.clips.push_back(stand_in(c.name, rig.skeleton.joint_names[0], angle += 0.1f));
  for (const auto& c : u.clips) rig.clips.push_back(c);
  rig.controller = u.controller;
  Diagnostics d;
  EXPECT_TRUE(validate_controller(rig.controller, rig, "test", d)) << d.to_string();
  auto baked = bake_rig(rig, d);
  EXPECT_TRUE(baked) << d.to_string();
  return baked;
}

UnityImport import(const std::string& file) {
  UnityImport u;
  Diagnostics d;
  EXPECT_TRUE(import_unity_controller(asset(file), "", {}, u, d)) << d.to_string();
  return u;
}

std::vector<std::string> pigchef_joints() {
  std::vector<std::string> p = {"Root", "Root/Hips", "Root/Hips/LeftApron", "Root/Hips/LeftApron/LeftApronEnd",
                                "Root/Hips/LeftUpLeg", "Root/Hips/LeftUpLeg/LeftLeg", "Root/Hips/RightApron",
                                "Root/Hips/RightApron/RightApronEnd", "Root/Hips/RightUpLeg",
                                "Root/Hips/RightUpLeg/RightLeg", "Root/Hips/Spine", "Root/Hips/Spine/Spine1",
                                "Root/Hips/Spine/Spine1/Chest", "Root/Hips/Spine/Spine1/Chest/Neck",
                                "Root/Hips/Spine/Spine1/Chest/Neck/Head"};
  return p;
}

std::map<std::string, float> clip_weights(const LayerDebugView& l) {
  std::map<std::string, float> w;
  for (const auto& c : l.clips) w[c.clip] += c.weight;
  return w;
}

class PigChef : public ::testing::Test {
 protected:
  void SetUp() override {
    UnityImport u = import("PigChef.controller");
    // The mask names joints of the real pig; keep only those of the stand-in skeleton.
    auto& mask = *u.controller.layers[1].mask;
    std::vector<AvatarMask::Entry> kept;
    std::set<std::string> names;
    for (const auto& p : pigchef_joints()) names.insert(p.substr(p.rfind('/') + 1));
    for (const auto& e : mask.joints)
      if (names.count(e.joint)) kept.push_back(e);
    mask.joints = kept;
    baked_ = bake(u, pigchef_joints());
    ASSERT_TRUE(baked_);
    rig_ = world_.add_rig(baked_);
    unit_ = world_.create_unit(rig_);
  }
  LayerDebugView layer(std::uint32_t i) { return world_.debug_view(unit_)->layers.at(i); }

  std::shared_ptr<const BakedRig> baked_;
  World world_{WorldOptions{1}};
  RigId rig_ = 0;
  UnitId unit_ = kInvalidUnit;
};

TEST_F(PigChef, SM7_StartsInTheRootDefaultInsideIdleMachine) {
  world_.tick(0.1f);
  EXPECT_EQ(layer(0).current_state, "Base Layer.Idle(s).Idle2_withStaff");
  EXPECT_EQ(layer(1).current_state, "Upper-body attack.DoNothing");
}

TEST_F(PigChef, SM2_BoolLeavesThroughExitToWalkAtThePredictedTick) {
  for (int i = 0; i < 3; ++i) world_.tick(0.1f);
  ASSERT_TRUE(world_.set_parameter(unit_, "IsWalking", ParameterValue::from_bool(true)));
  // P8: applied at the start of the next tick; Idle2 -> Exit -> (Idle(s) routing: IsWalking) Walk
  // starts in that tick (SM3) with the 0.1 s duration of the Exit transition.
  world_.tick(0.1f);
  EXPECT_EQ(layer(0).current_state, "Base Layer.Idle(s).Idle2_withStaff");
  EXPECT_EQ(layer(0).next_state, "Base Layer.Walk");
  world_.tick(0.1f);  // p = 0.1 / 0.1 = 1: complete
  EXPECT_EQ(layer(0).current_state, "Base Layer.Walk");
  EXPECT_EQ(layer(0).next_state, "");
}

TEST_F(PigChef, B11_WalkBlendTreeWeightsFollowMovingSpeed) {
  world_.tick(0.1f);
  world_.set_parameter(unit_, "IsWalking", ParameterValue::from_bool(true));
  for (int i = 0; i < 3; ++i) world_.tick(0.1f);
  ASSERT_EQ(layer(0).current_state, "Base Layer.Walk");
  // Thresholds 0, 0.5, 1 over clips Walk[0], Walk[0], Walk[2].
  const std::pair<float, std::pair<float, float>> cases[] = {
      {0.0f, {1.0f, 0.0f}}, {0.25f, {1.0f, 0.0f}}, {0.75f, {0.5f, 0.5f}}, {0.9f, {0.2f, 0.8f}}, {1.0f, {0.0f, 1.0f}}};
  for (const auto& [speed, w] : cases) {
    world_.set_parameter(unit_, "MovingSpeed", ParameterValue::from_float(speed));
    world_.tick(0.1f);
    auto weights = clip_weights(layer(0));
    EXPECT_NEAR(weights["Walk[0]"], w.first, 1e-5f) << speed;
    EXPECT_NEAR(weights["Walk[2]"], w.second, 1e-5f) << speed;
  }
}

TEST_F(PigChef, P4_P7_T4_ReceiveHitThroughAnyStateInBothLayers) {
  for (int i = 0; i < 3; ++i) world_.tick(0.1f);
  ASSERT_TRUE(world_.set_trigger(unit_, "ReceiveHit"));
  world_.tick(0.1f);
  // Base: Any State -> Surprised is taken and consumes the trigger.
  EXPECT_EQ(layer(0).next_state, "Base Layer.Surprised");
  // Upper: Any State -> DoNothing while in DoNothing with can-transition-to-self off: skipped.
  EXPECT_EQ(layer(1).next_state, "");
  EXPECT_EQ(layer(1).current_state, "Upper-body attack.DoNothing");
  const int p = baked_->find_parameter("ReceiveHit");
  ASSERT_GE(p, 0);
  EXPECT_EQ(world_.parameter_bits(unit_, static_cast<std::uint32_t>(p)).value_or(99u), 0u);  // consumed once
  world_.tick(0.1f);
  world_.tick(0.1f);
  EXPECT_EQ(layer(0).current_state, "Base Layer.Surprised");
  EXPECT_EQ(layer(0).next_state, "");  // not restarted: the trigger is gone
}

TEST(UnityScenario, SlimeCritterTriggerThroughAnyStateConsumedOnce) {
  const UnityImport u = import("SlimeCritter.controller");
  auto baked = bake(u, {"Body"});
  ASSERT_TRUE(baked);
  World world(WorldOptions{1});
  const UnitId unit = world.create_unit(world.add_rig(baked));
  for (int i = 0; i < 3; ++i) world.tick(0.1f);
  EXPECT_EQ(world.debug_view(unit)->layers[0].current_state, "Base Layer.MovingCritter_Idle");
  ASSERT_TRUE(world.set_trigger(unit, "Attack"));
  int enters = 0;
  for (int i = 0; i < 8; ++i) {
    world.tick(0.1f);
    for (const auto& e : world.events())
      if (e.kind == WorldEvent::Kind::kStateEnter && e.state == "Base Layer.MovingCritter_Attack") ++enters;
    if (i == 0) {
      EXPECT_EQ(world.debug_view(unit)->layers[0].next_state, "Base Layer.MovingCritter_Attack");
    }
  }
  // With can-transition-to-self on, a trigger left set would restart Attack every blend; it is
  // consumed by the first transition, so Attack is entered once.
  EXPECT_EQ(enters, 1);
  EXPECT_EQ(world.debug_view(unit)->layers[0].current_state, "Base Layer.MovingCritter_Attack");
  // U3: GetHit's zero-duration Any State transition completes in the tick it starts.
  ASSERT_TRUE(world.set_trigger(unit, "GetHit"));
  world.tick(0.1f);
  EXPECT_EQ(world.debug_view(unit)->layers[0].current_state, "Base Layer.MovingCritter_Hit");
  EXPECT_EQ(world.debug_view(unit)->layers[0].next_state, "");
}

}  // namespace
}  // namespace posecast
