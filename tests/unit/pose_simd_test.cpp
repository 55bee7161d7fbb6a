// evaluate_poses (SSE2) must produce the same bits as evaluate_poses_scalar (the reference
// order that the GLSL port follows), on the benchmark workloads and on layered rigs that use
// every path (additive, masks, write defaults, frozen poses, float curves, slerp, Σw < 1).
#include <cstring>
#include <functional>
#include <random>

#include <gtest/gtest.h>

#include "core/runtime/cpu/pose_stage.h"
#include "core/workloads/pose_workloads.h"
#include "pose_test_util.h"
#include "test_paths.h"

namespace posecast {
namespace {

using namespace baked;

template <class T>
void expect_same_bits(const std::vector<T>& a, const std::vector<T>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (std::size_t i = 0; i < a.size(); ++i)
    ASSERT_EQ(std::memcmp(&a[i], &b[i], sizeof(T)), 0) << what << " element " << i;
}

void run_both_and_compare(RigInstances& r, int ticks, const std::function<void(RigInstances&, int)>& drive) {
  RigInstances s = r;
  cpu::PoseScratch fast, scalar;
  for (int t = 0; t < ticks; ++t) {
    drive(r, t);
    drive(s, t);
    cpu::evaluate_poses(r, 0, r.unit_count, fast);
    cpu::evaluate_poses_scalar(s, 0, s.unit_count, scalar);
    expect_same_bits(r.local_poses, s.local_poses, "local");
    expect_same_bits(r.model_poses, s.model_poses, "model");
    expect_same_bits(r.skinning, s.skinning, "skinning");
    expect_same_bits(r.float_curves, s.float_curves, "float curves");
    expect_same_bits(r.frozen_poses, s.frozen_poses, "frozen");
  }
}

TEST(PoseSimd, Dense64BitIdenticalToScalar) {
  Diagnostics d;
  auto rig = workloads::bake_pose_rig(workloads::dense64_rig(), d);
  ASSERT_TRUE(rig) << d.to_string();
  RigInstances r = workloads::make_instances(rig, 37);
  run_both_and_compare(r, 20, [](RigInstances& x, int t) { workloads::fill_contributors(x, 0, x.unit_count, 0.071f * static_cast<float>(t)); });
}

TEST(PoseSimd, FoxBitIdenticalToScalar) {
  Diagnostics d;
  Rig fox;
  ASSERT_TRUE(workloads::fox_rig(test::shared_path("assets/gltf/Fox/Fox.gltf"), fox, d)) << d.to_string();
  auto rig = workloads::bake_pose_rig(fox, d);
  ASSERT_TRUE(rig) << d.to_string();
  RigInstances r = workloads::make_instances(rig, 9);
  run_both_and_compare(r, 20, [](RigInstances& x, int t) { workloads::fill_contributors(x, 0, x.unit_count, 0.13f * static_cast<float>(t)); });
}

TEST(PoseSimd, LayeredRigBitIdenticalToScalar) {
  // 7 joints (not a multiple of 4), 4 clips with partial tracks, float curves, slerp and Hermite.
  Rig rig = test::chain_rig(7);
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int c = 0; c < 4; ++c) {
    Clip clip;
    clip.name = "c" + std::to_string(c);
    clip.duration = 1.0f;
    for (int j = c % 2; j < 7; j += 1 + c % 2) {
      JointTrack tr;
      tr.joint_name = "j" + std::to_string(j);
      tr.rotation.interpolation = c == 3 ? Interpolation::kLinear : Interpolation::kHermite;
      tr.translation.interpolation = Interpolation::kHermite;
      for (int k = 0; k < 5; ++k) {
        const float t = 0.25f * static_cast<float>(k);
        tr.rotation.keys.push_back(test::key(t, glm::normalize(glm::vec4(u(rng), u(rng), u(rng), 2.0f)),
                                             glm::vec4(u(rng)), glm::vec4(u(rng))));
        if (c != 1) tr.translation.keys.push_back(test::key(t, glm::vec4(u(rng), u(rng), u(rng), 0), glm::vec4(u(rng)), glm::vec4(u(rng))));
      }
      if (c == 2) tr.scale = test::channel(Interpolation::kLinear, {test::key(0, glm::vec4(1)), test::key(1, glm::vec4(2))});
      clip.tracks.push_back(tr);
    }
    if (c % 2 == 0) {
      FloatCurve f;
      f.name = c == 0 ? "a" : "b";
      f.curve = test::channel(Interpolation::kLinear, {test::key(0, glm::vec4(u(rng))), test::key(1, glm::vec4(u(rng)))});
      clip.float_curves.push_back(f);
    }
    rig.clips.push_back(clip);
  }
  rig.clips[3].additive_reference_clip = "c0";
  rig.clips[3].additive_reference_time = 0.4f;
  auto baked = std::make_shared<BakedRig>(test::bake_or_fail(rig));
  baked->layers = {test::make_layer(LAYER_OVERRIDE, 3), test::make_layer(LAYER_OVERRIDE, 2, 0),
                   test::make_layer(LAYER_ADDITIVE, 2, 7)};
  baked->mask_weights = {1, 0, 0.5f, 1, 0.25f, 1, 0, 0.3f, 1, 1, 0, 0.7f, 1, 1};
  RigInstances r = test::make_instances(baked, 5);
  run_both_and_compare(r, 12, [&](RigInstances& x, int t) {
    std::mt19937 g(static_cast<unsigned>(t));  // same drive for both copies
    std::uniform_real_distribution<float> w(0.0f, 0.8f), tm(-0.1f, 1.1f);
    for (std::uint32_t unit = 0; unit < x.unit_count; ++unit) {
      Contributor* cs = &x.contributors[unit * baked->contributors_per_unit];
      for (std::uint32_t i = 0; i < baked->contributors_per_unit; ++i)
        cs[i] = {static_cast<std::uint32_t>(g() % 4), tm(g), w(g), (g() % 2) ? CONTRIB_WRITE_DEFAULTS : 0u};
      LayerPoseRequest* req = &x.pose_requests[unit * 3];
      req[0] = {1u + static_cast<std::uint32_t>(g() % 3), w(g), t % 3 == 0 ? LAYER_POSE_CAPTURE_FROZEN : LAYER_POSE_USE_FROZEN, 1.0f};
      req[1] = {static_cast<std::uint32_t>(g() % 3), 0.0f, 0u, w(g) + 0.3f};
      req[2] = {1u + static_cast<std::uint32_t>(g() % 2), 0.5f, t % 4 == 1 ? LAYER_POSE_CAPTURE_FROZEN : 0u, w(g)};
    }
  });
}

}  // namespace
}  // namespace posecast
