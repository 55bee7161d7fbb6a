// The demo Fox rig (assets/fox/rig.json) end to end: loaded from its manifest, baked and ticked
// in a World. Weights follow `speed` (B11), the Any State trigger and the exit-time return
// happen at the ticks the spec gives (P4, T1, T4, T5, T6, TT1, TT2, U4), and poses stay
// continuous across the transitions.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "core/bake/baked_rig.h"
#include "core/import/rig_loader.h"
#include "core/runtime/world.h"
#include "test_paths.h"

namespace posecast {
namespace {

constexpr float kDt = 1.0f / 30.0f;

struct FoxWorld {
  Rig rig;
  std::shared_ptr<const BakedRig> baked;
  World world{WorldOptions{1}};
  RigId rig_id = 0;

  FoxWorld() {
    Diagnostics diag;
    EXPECT_TRUE(load_rig(test::source_path("assets/fox/rig.json"), rig, diag)) << diag.to_string();
    baked = bake_rig(rig, diag);
    EXPECT_TRUE(baked) << diag.to_string();
    if (baked) rig_id = world.add_rig(baked);
  }
  float clip_duration(const std::string& name) const { return rig.clips[static_cast<std::size_t>(rig.find_clip(name))].duration; }
};

float clip_weight(const LayerDebugView& v, const std::string& clip) {
  float w = 0.0f;
  for (const auto& c : v.clips) {
    if (c.clip == clip) w += c.weight;
  }
  return w;
}

LayerDebugView base_view(const World& w, UnitId u) {
  auto v = w.debug_view(u);
  EXPECT_TRUE(v.has_value());
  return v ? v->layers.at(0) : LayerDebugView{};
}

TEST(FoxDemo, B11_LocomotionWeightsFollowSpeed) {
  FoxWorld fox;
  ASSERT_TRUE(fox.baked);
  const UnitId u = fox.world.create_unit(fox.rig_id);
  for (float speed : {0.0f, 0.25f, 0.5f, 0.8f, 1.0f, 2.0f, -1.0f, 0.1f}) {
    ASSERT_TRUE(fox.world.set_parameter(u, "speed", ParameterValue::from_float(speed)));
    fox.world.tick(kDt);
    const LayerDebugView v = base_view(fox.world, u);
    EXPECT_EQ(v.current_state, "Base.Locomotion");
    const float x = std::clamp(speed, 0.0f, 1.0f);
    EXPECT_NEAR(clip_weight(v, "Walk"), 1.0f - x, 1e-6f) << "speed " << speed;
    EXPECT_NEAR(clip_weight(v, "Run"), x, 1e-6f) << "speed " << speed;
    EXPECT_EQ(clip_weight(v, "Survey"), 0.0f);
  }
}

// Ticks until `done` holds; returns the number of ticks taken (or -1 after `limit`).
template <typename F>
int ticks_until(World& w, int limit, F done) {
  for (int n = 1; n <= limit; ++n) {
    w.tick(kDt);
    if (done()) return n;
  }
  return -1;
}

// Ticks a fixed-duration blend of `duration` seconds takes (TT2: p += dt / D in fp32, done at p >= 1).
int blend_ticks(float duration) {
  float p = 0.0f;
  int n = 0;
  while (p < 1.0f) {
    p += kDt / duration;
    ++n;
  }
  return n;
}

TEST(FoxDemo, SurveyTriggerAndExitTimeReturnHappenAtTheSpecifiedTicks) {
  FoxWorld fox;
  ASSERT_TRUE(fox.baked);
  World& w = fox.world;
  const UnitId u = w.create_unit(fox.rig_id);
  w.set_parameter(u, "speed", ParameterValue::from_float(0.5f));
  for (int i = 0; i < 10; ++i) w.tick(kDt);
  EXPECT_EQ(base_view(w, u).current_state, "Base.Locomotion");

  // P8 + T1: the trigger set before a tick is seen by that tick's Any State check.
  ASSERT_TRUE(w.set_trigger(u, "survey"));
  w.tick(kDt);
  LayerDebugView v = base_view(w, u);
  EXPECT_EQ(v.current_state, "Base.Locomotion");
  EXPECT_EQ(v.next_state, "Base.Survey");
  EXPECT_EQ(v.transition_progress, 0.0f);
  EXPECT_EQ(v.next_normalized_time, 0.0f);  // U4/TT3: created at offset 0, not advanced yet
  // P4: taking the transition consumed the trigger.
  const std::uint32_t survey_index = static_cast<std::uint32_t>(fox.rig.controller.find_parameter("survey"));
  ASSERT_TRUE(w.parameter_bits(u, survey_index).has_value());
  EXPECT_EQ(*w.parameter_bits(u, survey_index), 0u);

  // TT1/TT2: fixed 0.2 s blend.
  const int blend_in = ticks_until(w, 100, [&] { return base_view(w, u).next_state.empty(); });
  EXPECT_EQ(blend_in, blend_ticks(0.2f));
  v = base_view(w, u);
  EXPECT_EQ(v.current_state, "Base.Survey");
  EXPECT_NEAR(clip_weight(v, "Survey"), 1.0f, 1e-6f);

  // T5/T6: Survey (looping, L = clip length) returns at normalized time 0.9. Its time has
  // advanced once per tick since the tick after the transition started (U4, TT4).
  const double step = static_cast<double>(kDt) / static_cast<double>(fox.clip_duration("Survey"));
  int crossing = 1;
  while (crossing * step < 0.9) ++crossing;
  ASSERT_GT(std::fabs(crossing * step - 0.9), 1e-4) << "scenario too close to a tick boundary to be exact";
  ASSERT_GT(std::fabs((crossing - 1) * step - 0.9), 1e-4);
  const int to_exit = ticks_until(w, 1000, [&] { return base_view(w, u).next_state == "Base.Locomotion"; });
  EXPECT_EQ(blend_in + to_exit, crossing);

  // The return blend: fixed 0.25 s.
  const int blend_out = ticks_until(w, 100, [&] { return base_view(w, u).next_state.empty(); });
  EXPECT_EQ(blend_out, blend_ticks(0.25f));
  EXPECT_EQ(base_view(w, u).current_state, "Base.Locomotion");

  // T4: with canTransitionToSelf false, a trigger set while in Survey does not restart it and
  // stays set (P5) until Survey is left.
  w.set_trigger(u, "survey");
  w.tick(kDt);
  EXPECT_EQ(base_view(w, u).next_state, "Base.Survey");
  ticks_until(w, 100, [&] { return base_view(w, u).next_state.empty(); });
  w.set_trigger(u, "survey");
  w.tick(kDt);
  EXPECT_EQ(base_view(w, u).current_state, "Base.Survey");
  EXPECT_EQ(base_view(w, u).next_state, "");
  EXPECT_EQ(*w.parameter_bits(u, survey_index), 1u);
}

// Largest model-space joint displacement between two poses.
float max_jump(const std::vector<baked::Mat3x4>& a, std::span<const baked::Mat3x4> b) {
  float m = 0.0f;
  for (std::size_t j = 0; j < a.size(); ++j) {
    const float dx = a[j].m[3] - b[j].m[3], dy = a[j].m[7] - b[j].m[7], dz = a[j].m[11] - b[j].m[11];
    m = std::max(m, std::sqrt(dx * dx + dy * dy + dz * dz));
  }
  return m;
}

TEST(FoxDemo, PosesStayContinuousAcrossTransitions) {
  FoxWorld fox;
  ASSERT_TRUE(fox.baked);
  World& w = fox.world;
  // Reference units: one per clip motion, never transitioning, give the clips' own per-tick motion.
  const UnitId walk = w.create_unit(fox.rig_id);
  const UnitId run = w.create_unit(fox.rig_id);
  const UnitId u = w.create_unit(fox.rig_id);
  w.set_parameter(walk, "speed", ParameterValue::from_float(0.0f));
  w.set_parameter(run, "speed", ParameterValue::from_float(1.0f));
  std::vector<baked::Mat3x4> prev_u, prev_walk, prev_run;
  float clip_jump = 0.0f, blend_jump = 0.0f, max_apart = 0.0f;
  bool saw_survey = false;
  for (int tick = 0; tick < 300; ++tick) {
    w.set_parameter(u, "speed", ParameterValue::from_float(std::min(1.0f, static_cast<float>(tick) / 60.0f)));
    if (tick == 45 || tick == 200) w.set_trigger(u, "survey");
    w.tick(kDt);
    auto pu = w.model_pose(u), pw = w.model_pose(walk), pr = w.model_pose(run);
    if (!prev_u.empty()) {
      clip_jump = std::max({clip_jump, max_jump(prev_walk, pw), max_jump(prev_run, pr)});
      blend_jump = std::max(blend_jump, max_jump(prev_u, pu));
    }
    max_apart = std::max(max_apart, max_jump(std::vector<baked::Mat3x4>(pu.begin(), pu.end()), pr));
    saw_survey = saw_survey || base_view(w, u).current_state == "Base.Survey";
    prev_u.assign(pu.begin(), pu.end());
    prev_walk.assign(pw.begin(), pw.end());
    prev_run.assign(pr.begin(), pr.end());
  }
  EXPECT_TRUE(saw_survey);
  ASSERT_GT(clip_jump, 0.0f);
  std::printf("fox per-tick joint jump: clips %.4f, with transitions %.4f; Survey-vs-Run pose distance up to %.4f\n",
              static_cast<double>(clip_jump), static_cast<double>(blend_jump), static_cast<double>(max_apart));
  // A snap would move joints by up to the distance between the Survey and Run poses in one tick;
  // a blend spreads it over the 6- and 8-tick transitions on top of the clips' own motion.
  EXPECT_LE(blend_jump, clip_jump + max_apart / 4.0f) << "clip " << clip_jump << " apart " << max_apart;
  EXPECT_LT(blend_jump, max_apart / 2.0f);
}

}  // namespace
}  // namespace posecast
