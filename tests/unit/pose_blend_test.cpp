// Pose stage: Q2/Q3 contributor blending, L4/L5 layers, L6 write defaults, L7 masks, I6 frozen.
#include <cmath>
#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "core/runtime/cpu/hierarchy.h"
#include "core/runtime/cpu/pose_simd.h"
#include "core/runtime/cpu/pose_stage.h"
#include "core/runtime/math/pose_math.h"
#include "pose_test_util.h"

namespace posecast {
namespace {

using namespace test;
using namespace baked;

glm::vec4 rz(float a) { return axis_angle({0, 0, 1}, a); }
glm::vec4 rx(float a) { return axis_angle({1, 0, 0}, a); }

void expect_quat(const float* q, glm::vec4 e, float tol = 2e-6f) {
  const float d = q[0] * e.x + q[1] * e.y + q[2] * e.z + q[3] * e.w;
  EXPECT_NEAR(std::fabs(d), 1.0f, tol) << q[0] << " " << q[1] << " " << q[2] << " " << q[3];
}

// Clip animating `joints` with a constant translation/rotation (2 keys, so the channels are
// animated), optionally a float curve.
Clip const_clip(const std::string& name, const std::vector<std::string>& joints, glm::vec3 t, glm::vec4 q) {
  return pose_clip(name, joints, q, t);
}

struct Fixture {
  std::shared_ptr<BakedRig> rig;
  RigInstances r;
  cpu::PoseScratch scratch;
  Fixture(const Rig& authoring, std::vector<BakedLayer> layers, std::vector<float> masks = {}) {
    rig = std::make_shared<BakedRig>(bake_or_fail(authoring));
    rig->layers = std::move(layers);
    rig->mask_weights = std::move(masks);
    r = make_instances(rig, 1);
  }
  // Sets layer l's contributors.
  void set(std::uint32_t l, std::vector<Contributor> cs, float layer_weight = 1.0f, std::uint32_t flags = 0,
           float frozen_weight = 0.0f) {
    std::size_t base = 0;
    for (std::uint32_t k = 0; k < l; ++k) base += rig->layers[k].max_contributors;
    for (std::size_t i = 0; i < cs.size(); ++i) r.contributors[base + i] = cs[i];
    r.pose_requests[l] = LayerPoseRequest{static_cast<std::uint32_t>(cs.size()), frozen_weight, flags, layer_weight};
  }
  void run() { cpu::evaluate_poses(r, 0, 1, scratch); }
  const PoseTransform& pose(std::uint32_t j) const { return r.local_poses[j]; }
};

Contributor contrib(std::uint32_t clip, float w, std::uint32_t flags = 0, float time = 0.5f) { return {clip, time, w, flags}; }

// D2: the pose math's one root, pmath::inv_sqrt (+, -, * and integer operations only, so every
// device gives its bits), within 1 ulp of 1/sqrt(x) over the range normalization meets, and
// exact where the root is a power of two, so K7 leaves an identity quaternion as it is. The SSE
// form (simd::inv_sqrt, the CPU pose stage's) gives the same bits.
TEST(PoseBlend, D2_InverseSquareRootWithinOneUlpExactAtPowersOfFour) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> wide(-24.0f, 24.0f);
  std::uniform_real_distribution<float> near_one(0.99f, 1.01f);
  std::uint64_t exact = 0, n = 0;
  for (int i = 0; i < 400000; ++i) {
    const float x = i % 2 ? std::exp2(wide(rng)) : near_one(rng);
    const float y = pmath::inv_sqrt(x);
    const float ref = static_cast<float>(1.0 / std::sqrt(static_cast<double>(x)));
    ASSERT_LE(std::fabs(static_cast<double>(y) - ref), std::nextafter(ref, INFINITY) - ref) << "x = " << x;
    exact += y == ref;
    ++n;
    alignas(16) float lanes[4];
    _mm_store_ps(lanes, cpu::simd::inv_sqrt(_mm_set1_ps(x)));
    ASSERT_EQ(std::memcmp(&lanes[0], &y, sizeof y), 0) << "x = " << x;
  }
  EXPECT_GT(static_cast<double>(exact) / static_cast<double>(n), 0.8) << "correctly rounded for most x";
  for (int k = -20; k <= 20; ++k) {
    const float x = std::ldexp(1.0f, 2 * k);
    EXPECT_EQ(pmath::inv_sqrt(x), std::ldexp(1.0f, -k)) << "x = 4^" << k;
  }
  float q[4] = {0.0f, 0.0f, 0.0f, 1.0f};
  pmath::quat_normalize(q);
  EXPECT_EQ(q[3], 1.0f);
  EXPECT_EQ(q[0], 0.0f);
}

TEST(PoseBlend, Q2_WeightSumBelowOneFillsWithDefault) {
  Rig rig = chain_rig(1);  // bind t = (1,2,3)
  rig.clips = {const_clip("a", {"j0"}, {2, 0, 0}, rz(0)), const_clip("b", {"j0"}, {4, 0, 0}, rz(0))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 2)});
  f.set(0, {contrib(0, 0.25f), contrib(1, 0.25f)});  // Direct-style weights, Σw = 0.5
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 0.25f * 2 + 0.25f * 4 + 0.5f * 1);
  EXPECT_FLOAT_EQ(f.pose(0).t[1], 0.5f * 2);
  EXPECT_FLOAT_EQ(f.pose(0).t[2], 0.5f * 3);
  EXPECT_FLOAT_EQ(f.pose(0).s[0], 1.0f);  // scale: bind in clips and fill
}

TEST(PoseBlend, Q2_WeightSumAboveOneIsNotRenormalized) {
  Rig rig = chain_rig(1);
  rig.clips = {const_clip("a", {"j0"}, {2, 0, 0}, rz(0)), const_clip("b", {"j0"}, {4, 0, 0}, rz(0))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 2)});
  f.set(0, {contrib(0, 1.0f), contrib(1, 1.0f)});
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 6.0f);
}

TEST(PoseBlend, Q3_HemisphereCorrectedAccumulation) {
  Rig rig = chain_rig(1);
  // b is stored in the opposite hemisphere: without correction the sum nearly cancels.
  rig.clips = {const_clip("a", {"j0"}, {0, 0, 0}, rz(0.2f)), const_clip("b", {"j0"}, {0, 0, 0}, -rz(0.6f))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 2)});
  f.set(0, {contrib(0, 0.5f), contrib(1, 0.5f)});
  f.run();
  expect_quat(f.pose(0).r, rz(0.4f));
  EXPECT_GT(f.pose(0).r[3], 0.0f);  // the first contributor's hemisphere
}

TEST(PoseBlend, Q3_MissingWeightAccumulatesDefaultRotation) {
  Rig rig = chain_rig(1);  // bind rotation identity
  rig.clips = {const_clip("a", {"j0"}, {0, 0, 0}, -rz(1.0f))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1)});
  f.set(0, {contrib(0, 0.5f)});
  f.run();
  expect_quat(f.pose(0).r, rz(0.5f));
}

TEST(PoseBlend, L4_OverrideLayerWithWeightAndMask) {
  Rig rig = chain_rig(2);
  rig.clips = {const_clip("base", {"j0", "j1"}, {2, 0, 0}, rz(0)), const_clip("over", {"j0", "j1"}, {4, 0, 0}, rz(1.0f))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1), make_layer(LAYER_OVERRIDE, 1, 0)}, {1.0f, 0.0f});
  f.set(0, {contrib(0, 1.0f)});
  f.set(1, {contrib(1, 1.0f)}, 0.5f);
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 3.0f);  // lerp(2, 4, 0.5 * mask 1)
  expect_quat(f.pose(0).r, rz(0.5f));     // nlerp(identity, rz(1), 0.5)
  EXPECT_FLOAT_EQ(f.pose(1).t[0], 2.0f);  // mask 0: the base layer
  expect_quat(f.pose(1).r, rz(0.0f));
}

TEST(PoseBlend, L2_LayerZeroWeightIsAlwaysOne) {
  Rig rig = chain_rig(1);
  rig.clips = {const_clip("a", {"j0"}, {2, 0, 0}, rz(0))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1)});
  f.set(0, {contrib(0, 1.0f)}, 0.0f);
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 2.0f);
}

TEST(PoseBlend, L5_AdditiveRotationIsPowOfDelta) {
  Rig rig = chain_rig(1);
  Clip add;
  add.name = "add";
  add.duration = 1.0f;
  JointTrack tr;
  tr.joint_name = "j0";
  tr.rotation = channel(Interpolation::kLinear, {key(0, rz(0.3f)), key(1, rz(1.3f))});  // ref = start = rz(0.3)
  tr.translation = channel(Interpolation::kLinear, {key(0, glm::vec4(1, 0, 0, 0)), key(1, glm::vec4(3, 0, 0, 0))});
  add.tracks = {tr};
  rig.clips = {const_clip("base", {"j0"}, {5, 0, 0}, rx(0.7f)), add};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1), make_layer(LAYER_ADDITIVE, 1)});
  f.set(0, {contrib(0, 1.0f)});
  f.set(1, {contrib(1, 1.0f, 0, 1.0f)}, 0.5f);  // at t = 1: delta = rz(1.0), translation delta 2
  f.run();
  float delta[4], p[4], e[4];
  const glm::vec4 d = rz(1.0f);
  delta[0] = d.x, delta[1] = d.y, delta[2] = d.z, delta[3] = d.w;
  pmath::quat_pow_nlerp(delta, 0.5f, p);
  const glm::vec4 b = rx(0.7f);
  const float below[4] = {b.x, b.y, b.z, b.w};
  pmath::quat_mul(below, p, e);
  expect_quat(f.pose(0).r, glm::vec4(e[0], e[1], e[2], e[3]));
  // nlerp(identity, rz(1), 0.5) is rz(0.5) exactly for this pair.
  const glm::vec4 r05 = rz(0.5f);
  const float rr[4] = {r05.x, r05.y, r05.z, r05.w};
  pmath::quat_mul(below, rr, e);
  expect_quat(f.pose(0).r, glm::vec4(e[0], e[1], e[2], e[3]));
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 5.0f + 0.5f * 2.0f);  // below + w·(value − ref)
  EXPECT_FLOAT_EQ(f.pose(0).s[0], 1.0f);                // scale delta 0
}

TEST(PoseBlend, L5_AdditiveDeltasArePerLeafAgainstOwnReference) {
  Rig rig = chain_rig(1);
  auto ramp = [](const std::string& n, float x0, float x1) {
    Clip c;
    c.name = n;
    c.duration = 1.0f;
    JointTrack tr;
    tr.joint_name = "j0";
    tr.translation = channel(Interpolation::kLinear, {key(0, glm::vec4(x0, 0, 0, 0)), key(1, glm::vec4(x1, 0, 0, 0))});
    c.tracks = {tr};
    return c;
  };
  rig.clips = {const_clip("base", {"j0"}, {5, 0, 0}, rz(0)), ramp("a", 10, 12), ramp("b", -3, 1)};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1), make_layer(LAYER_ADDITIVE, 2)});
  f.set(0, {contrib(0, 1.0f)});
  f.set(1, {contrib(1, 0.5f, 0, 1.0f), contrib(2, 0.5f, 0, 1.0f)});  // deltas 2 and 4
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 5.0f + 3.0f);
}

TEST(PoseBlend, L6_UnwrittenPropertyKeepsPreviousOutputOnLayerZero) {
  Rig rig = chain_rig(2);
  rig.clips = {const_clip("a", {"j0"}, {2, 0, 0}, rz(0.5f))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1)});
  f.r.local_poses[1].t[0] = 42.0f;  // last output of j1
  f.set(0, {contrib(0, 1.0f)});
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 2.0f);
  EXPECT_EQ(f.pose(1).t[0], 42.0f);  // not animated, no write defaults: untouched
  f.set(0, {contrib(0, 1.0f, CONTRIB_WRITE_DEFAULTS)});
  f.run();
  EXPECT_EQ(f.pose(1).t[0], 0.0f);  // write defaults: the bind value
}

TEST(PoseBlend, L6_NonWritingContributorPassesBelowValueThrough) {
  Rig rig = chain_rig(2);
  rig.clips = {const_clip("a", {"j0", "j1"}, {4, 0, 0}, rz(0)), const_clip("b", {"j0"}, {8, 0, 0}, rz(0))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 2)});
  f.r.local_poses[1].t[0] = 10.0f;
  f.set(0, {contrib(0, 0.5f), contrib(1, 0.5f)});
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 6.0f);
  EXPECT_FLOAT_EQ(f.pose(1).t[0], 0.5f * 4.0f + 0.5f * 10.0f);  // b passes the old value through
}

TEST(PoseBlend, L6_OverrideLayerLeavesUnwrittenPropertiesUntouched) {
  Rig rig = chain_rig(2);
  rig.clips = {const_clip("base", {"j0", "j1"}, {2, 0, 0}, rz(0)), const_clip("top", {"j0"}, {9, 0, 0}, rz(1))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1), make_layer(LAYER_OVERRIDE, 1)});
  f.set(0, {contrib(0, 1.0f)});
  f.set(1, {contrib(1, 1.0f)});
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 9.0f);
  EXPECT_FLOAT_EQ(f.pose(1).t[0], 2.0f);
  expect_quat(f.pose(1).r, rz(0));
}

TEST(PoseBlend, L7_FloatCurvesAreNotMasked) {
  Rig rig = chain_rig(1);
  Clip c = const_clip("a", {"j0"}, {2, 0, 0}, rz(0));
  FloatCurve fc;
  fc.name = "smile";
  fc.curve = channel(Interpolation::kLinear, {key(0, glm::vec4(0)), key(1, glm::vec4(1))});
  c.float_curves = {fc};
  rig.clips = {const_clip("base", {"j0"}, {1, 0, 0}, rz(0)), c};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1), make_layer(LAYER_OVERRIDE, 1, 0)}, {0.0f});
  f.set(0, {contrib(0, 1.0f)});
  f.set(1, {contrib(1, 1.0f, 0, 0.75f)});
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 1.0f);        // masked out
  EXPECT_FLOAT_EQ(f.r.float_curves[0], 0.75f);  // not masked
}

TEST(PoseBlend, I6_FrozenPoseCaptureAndUse) {
  Rig rig = chain_rig(1);
  rig.clips = {const_clip("a", {"j0"}, {2, 0, 0}, rz(0.2f)), const_clip("b", {"j0"}, {6, 0, 0}, rz(1.0f))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1)});
  f.set(0, {contrib(0, 1.0f)}, 1.0f, LAYER_POSE_CAPTURE_FROZEN);
  f.run();
  EXPECT_FLOAT_EQ(f.r.frozen_poses[0].t[0], 2.0f);
  expect_quat(f.r.frozen_poses[0].r, rz(0.2f));
  // Next update: X (frozen, weight 0.25) first, then b (0.75).
  f.set(0, {contrib(1, 0.75f)}, 1.0f, LAYER_POSE_USE_FROZEN, 0.25f);
  f.run();
  EXPECT_FLOAT_EQ(f.pose(0).t[0], 0.25f * 2.0f + 0.75f * 6.0f);
  expect_quat(f.pose(0).r, rz(0.8f), 1e-3f);  // nlerp ≈ slerp for close angles
  EXPECT_FLOAT_EQ(f.r.frozen_poses[0].t[0], 2.0f);  // using does not overwrite
}

TEST(PoseBlend, OutputsModelAndSkinningMatrices) {
  Rig rig = chain_rig(3);
  rig.clips = {const_clip("a", {"j0", "j1", "j2"}, {0, 1, 0}, rz(0.3f))};
  Fixture f(rig, {make_layer(LAYER_OVERRIDE, 1)});
  f.set(0, {contrib(0, 1.0f)});
  f.run();
  std::vector<Mat3x4> model(3), skin(3);
  cpu::local_to_model(*f.rig, std::span<const PoseTransform>(f.r.local_poses.data(), 3), model);
  cpu::skinning_matrices(*f.rig, model, skin);
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 12; ++i) {
      EXPECT_EQ(f.r.model_poses[j].m[i], model[j].m[i]);
      EXPECT_EQ(f.r.skinning[j].m[i], skin[j].m[i]);
    }
}

}  // namespace
}  // namespace posecast
